//! The column tables of the fatigue datasets (`stress_history`, `cycles`, `run_damage`,
//! `damage_rates`, `rainflow_matrix`, `fatigue_settings`, and the `user_*` datasets of
//! `drilltwin fatigue --input`): each produces both the dataset's schema and its batches.

use arrow_schema::DataType;

use crate::dataset::units::{field, plain_field, si_field};
use crate::fatigue::{DamageRate, Location, RunResult, StressUnit, damage_rates, life_hours};
use crate::pipeline::StageError;
use crate::stages::io::{Table, floats, repeated};

/// `stress_history`: one row per sample of a (run, location).
pub fn stress_history_table() -> Table<RunResult> {
    Table::<RunResult>::new()
        .column(plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"), |r| {
            repeated(r.t.len(), &r.run_id)
        })
        .column(plain_field("location", DataType::Utf8, "monitored location name from the location file"), |r| {
            repeated(r.t.len(), &r.location)
        })
        .column(si_field("t_s", DataType::Float64, "time of the sample"), |r| floats(r.t.iter().copied()))
        .column(
            si_field("sigma_eq_pa", DataType::Float64, "the history that is rainflow counted (see equivalent_method)"),
            |r| floats(r.assessment.sigma_eq.iter().copied()),
        )
        .column(
            si_field(
                "sigma_axial_pa",
                DataType::Float64,
                "normal stress along the pipe axis at the fibre (bending + axial)",
            ),
            |r| floats(r.sigma.iter().copied()),
        )
        .column(si_field("tau_pa", DataType::Float64, "shear stress at the fibre (torsion + transverse shear)"), |r| {
            floats(r.tau.iter().copied())
        })
}

/// `cycles` (and `user_cycles`): one row per counted cycle of a (run, location).
pub fn cycles_table() -> Table<RunResult> {
    let t_at = |r: &RunResult, i: usize| r.t.get(i).copied().unwrap_or(f64::NAN);
    Table::<RunResult>::new()
        .column(plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"), |r| {
            repeated(r.assessment.cycles.len(), &r.run_id)
        })
        .column(plain_field("location", DataType::Utf8, "monitored location name"), |r| {
            repeated(r.assessment.cycles.len(), &r.location)
        })
        .column(si_field("range_pa", DataType::Float64, "cycle range |to - from| (amplitude = range/2)"), |r| {
            floats(r.assessment.cycles.iter().map(|c| c.range))
        })
        .column(si_field("mean_pa", DataType::Float64, "cycle mean (from + to)/2"), |r| {
            floats(r.assessment.cycles.iter().map(|c| c.mean))
        })
        .column(plain_field("count", DataType::Float64, "1.0 full cycle, 0.5 half cycle"), |r| {
            floats(r.assessment.cycles.iter().map(|c| c.count))
        })
        .column(si_field("start_t_s", DataType::Float64, "time of the first turning point"), move |r| {
            floats(r.assessment.cycles.iter().map(|c| t_at(r, c.start)))
        })
        .column(si_field("end_t_s", DataType::Float64, "time of the second turning point"), move |r| {
            floats(r.assessment.cycles.iter().map(|c| t_at(r, c.end)))
        })
}

/// The method columns of a damage row: S–N curve, mean-stress correction, equivalent method.
#[derive(Debug, Clone)]
pub struct Methods {
    sn_curve: String,
    mean_stress_method: &'static str,
    equivalent_method: &'static str,
}

impl Methods {
    fn of(loc: &Location, r: &RunResult) -> Methods {
        Methods {
            sn_curve: loc.sn_label.clone(),
            mean_stress_method: loc.config.mean_stress.name(),
            equivalent_method: r.equivalent_method,
        }
    }
}

/// One `run_damage` row.
#[derive(Debug, Clone)]
pub struct RunDamageRow {
    run_id: String,
    location: String,
    methods: Methods,
    duration_s: f64,
    cycles: f64,
    max_range: f64,
    damage: f64,
    damage_per_h: f64,
}

/// `run_damage` rows of several results; `location_of` gives each result's location.
pub fn run_damage_rows<'a>(results: &[&RunResult], location_of: impl Fn(&str) -> &'a Location) -> Vec<RunDamageRow> {
    results
        .iter()
        .map(|r| RunDamageRow {
            run_id: r.run_id.clone(),
            location: r.location.clone(),
            methods: Methods::of(location_of(&r.location), r),
            duration_s: r.duration_s,
            cycles: r.assessment.cycle_count(),
            max_range: r.assessment.max_range(),
            damage: r.assessment.damage,
            damage_per_h: r.damage_per_h(),
        })
        .collect()
}

/// `run_damage` (and `user_damage`): one row per (run, location).
pub fn run_damage_table() -> Table<[RunDamageRow]> {
    Table::<[RunDamageRow]>::new()
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"), |r| {
            &r.run_id
        })
        .add_str(plain_field("location", DataType::Utf8, "monitored location name"), |r| &r.location)
        .add_str(plain_field("sn_curve", DataType::Utf8, "S-N curve used"), |r| &r.methods.sn_curve)
        .add_str(plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"), |r| {
            r.methods.mean_stress_method
        })
        .add_str(plain_field("equivalent_method", DataType::Utf8, "equivalent-stress method"), |r| {
            r.methods.equivalent_method
        })
        .add_f64(si_field("duration_s", DataType::Float64, "duration of the history: samples x mean spacing"), |r| {
            r.duration_s
        })
        .add_f64(plain_field("cycles", DataType::Float64, "sum of cycle counts"), |r| r.cycles)
        .add_f64(si_field("max_range_pa", DataType::Float64, "largest counted range"), |r| r.max_range)
        .add_f64(plain_field("damage", DataType::Float64, "Palmgren-Miner damage of the history (failure at 1)"), |r| {
            r.damage
        })
        .add_f64(si_field("damage_per_h", DataType::Float64, "damage per hour of operation"), |r| r.damage_per_h)
        .add_f64(si_field("life_h", DataType::Float64, "1 / damage_per_h; +inf when the damage is 0"), |r| {
            life_hours(r.damage_per_h)
        })
}

/// One `damage_rates` row: a location's [`DamageRate`] with its methods.
#[derive(Debug, Clone)]
pub struct DamageRateRow {
    methods: Methods,
    rate: DamageRate,
}

/// `damage_rates` rows: the results grouped by location (each group one label's runs).
pub fn damage_rate_rows<'a>(results: &[&RunResult], location_of: impl Fn(&str) -> &'a Location) -> Vec<DamageRateRow> {
    damage_rates(results)
        .into_iter()
        .map(|rate| {
            let first = results.iter().find(|r| r.location == rate.location).expect("a rate has runs");
            DamageRateRow { methods: Methods::of(location_of(&rate.location), first), rate }
        })
        .collect()
}

/// `damage_rates`: one row per location of a label.
pub fn damage_rates_table() -> Table<[DamageRateRow]> {
    Table::<[DamageRateRow]>::new()
        .add_str(plain_field("location", DataType::Utf8, "monitored location name"), |r| &r.rate.location)
        .add_str(plain_field("sn_curve", DataType::Utf8, "S-N curve used"), |r| &r.methods.sn_curve)
        .add_str(plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"), |r| {
            r.methods.mean_stress_method
        })
        .add_str(plain_field("equivalent_method", DataType::Utf8, "equivalent-stress method"), |r| {
            r.methods.equivalent_method
        })
        .add_i64(plain_field("runs", DataType::Int64, "runs of the label at this location"), |r| r.rate.runs as i64)
        .add_f64(si_field("duration_s", DataType::Float64, "total duration of those runs"), |r| r.rate.duration_s)
        .add_f64(plain_field("cycles", DataType::Float64, "sum of cycle counts over the runs"), |r| r.rate.cycles)
        .add_f64(si_field("max_range_pa", DataType::Float64, "largest counted range over the runs"), |r| {
            r.rate.max_range
        })
        .add_f64(plain_field("damage", DataType::Float64, "total Miner damage over the runs"), |r| r.rate.damage)
        .add_f64(si_field("damage_per_h", DataType::Float64, "mean over runs of each run's damage per hour"), |r| {
            r.rate.damage_per_h
        })
        .add_f64(si_field("life_h", DataType::Float64, "1 / damage_per_h; +inf when the damage is 0"), |r| {
            r.rate.life_h()
        })
        .add_f64(si_field("damage_p10_per_h", DataType::Float64, "10th percentile of the runs' damage per hour"), |r| {
            r.rate.damage_p10_per_h
        })
        .add_f64(si_field("damage_p90_per_h", DataType::Float64, "90th percentile of the runs' damage per hour"), |r| {
            r.rate.damage_p90_per_h
        })
}

/// One non-empty cell of a rainflow matrix, as written to `rainflow_matrix`.
#[derive(Debug, Clone)]
pub struct MatrixRow {
    run_id: String,
    location: String,
    from_class: i64,
    to_class: i64,
    from_pa: f64,
    to_pa: f64,
    range_pa: f64,
    mean_pa: f64,
    count: f64,
    damage: f64,
}

/// `rainflow_matrix` rows of one result (none when the location has no class grid); the damage
/// of each cell is at its class midpoints.
pub fn matrix_rows(r: &RunResult, loc: &Location) -> Result<Vec<MatrixRow>, StageError> {
    let cells = loc
        .matrix_damage(&r.assessment.cycles)
        .map_err(|e| StageError::item(format!("run `{}`, location `{}`", r.run_id, loc.name), e))?;
    let Some(g) = loc.classes else {
        return Ok(Vec::new());
    };
    Ok(cells
        .into_iter()
        .map(|(c, damage)| MatrixRow {
            run_id: r.run_id.clone(),
            location: r.location.clone(),
            from_class: c.from_class as i64,
            to_class: c.to_class as i64,
            from_pa: c.from_value(&g),
            to_pa: c.to_value(&g),
            range_pa: c.range(&g),
            mean_pa: c.mean(&g),
            count: c.count,
            damage,
        })
        .collect())
}

/// `rainflow_matrix` (and `user_rainflow_matrix`): the from–to rainflow matrix of each
/// (run, location) with a class grid, in long form, one row per non-empty cell. Pivot on
/// (`from_pa`, `to_pa`) for the from–to matrix; sum `count` over equal (`range_pa`, `mean_pa`)
/// for the range–mean matrix.
pub fn rainflow_matrix_table() -> Table<[MatrixRow]> {
    Table::<[MatrixRow]>::new()
        .add_str(plain_field("run_id", DataType::Utf8, "simulation run (or input file for user histories)"), |r| {
            &r.run_id
        })
        .add_str(plain_field("location", DataType::Utf8, "monitored location name"), |r| &r.location)
        .add_i64(
            plain_field(
                "from_class",
                DataType::Int64,
                "class of the first turning point, 0-based from the lower limit",
            ),
            |r| r.from_class,
        )
        .add_i64(plain_field("to_class", DataType::Int64, "class of the second turning point"), |r| r.to_class)
        .add_f64(si_field("from_pa", DataType::Float64, "midpoint of the from class"), |r| r.from_pa)
        .add_f64(si_field("to_pa", DataType::Float64, "midpoint of the to class"), |r| r.to_pa)
        .add_f64(
            si_field("range_pa", DataType::Float64, "range of the cell: |to_class - from_class| x class width"),
            |r| r.range_pa,
        )
        .add_f64(si_field("mean_pa", DataType::Float64, "mean of the cell: (from_pa + to_pa)/2"), |r| r.mean_pa)
        .add_f64(plain_field("count", DataType::Float64, "sum of cycle counts in the cell (full 1.0, half 0.5)"), |r| {
            r.count
        })
        .add_f64(
            plain_field("damage", DataType::Float64, "Miner damage of the cell's cycles (at the class midpoints)"),
            |r| r.damage,
        )
}

/// One `fatigue_settings` row: an assessed location, the unit its history was given in and the
/// equivalent method actually used.
#[derive(Debug, Clone)]
pub struct SettingsRow {
    /// The location.
    pub location: Location,
    /// Unit of the counted history (the stage: Pa from loads).
    pub history_unit: StressUnit,
    /// What was counted, as in `run_damage.equivalent_method`.
    pub equivalent_method: &'static str,
}

/// `fatigue_settings` (and `user_settings`): one row per assessed location, the settings that
/// produced its cycles and damage.
pub fn settings_table() -> Table<[SettingsRow]> {
    let opt = |name: &str, t: DataType, unit: Option<&str>, d: &str| field(name, t, true, unit, d);
    Table::<[SettingsRow]>::new()
        .add_str(plain_field("location", DataType::Utf8, "monitored location name"), |r| &r.location.name)
        .add_str(
            plain_field(
                "equivalent_method",
                DataType::Utf8,
                "what was counted: signed_von_mises, shigley, findley or column",
            ),
            |r| r.equivalent_method,
        )
        .add_str(
            plain_field("history_unit", DataType::Utf8, "unit the counted history was given in (stage: Pa from loads)"),
            |r| r.history_unit.symbol(),
        )
        .add_str(plain_field("sn_curve", DataType::Utf8, "S-N curve used (as in run_damage.sn_curve)"), |r| {
            &r.location.sn_label
        })
        .add_str(
            plain_field("sn_measure", DataType::Utf8, "amplitude or range: what the curve's stress axis means"),
            |r| r.location.model.curve.measure().name(),
        )
        .add_opt_f64(
            opt(
                "sn_knee_pa",
                DataType::Float64,
                Some("Pa"),
                "knee stress of the curve in its measure; null without knee",
            ),
            |r| Some(r.location.model.curve.knee_stress()).filter(|k| *k > 0.0),
        )
        .add_str(plain_field("tail", DataType::Utf8, "rule below the knee: cutoff, haibach or extrapolate"), |r| {
            r.location.model.curve.tail().name()
        })
        .add_str(plain_field("mean_stress_method", DataType::Utf8, "mean-stress correction"), |r| {
            r.location.config.mean_stress.name()
        })
        .add_str(plain_field("compressive_mean", DataType::Utf8, "no_credit or formula"), |r| {
            r.location.config.compressive_mean.name()
        })
        .add_opt_f64(opt("ultimate_strength_pa", DataType::Float64, Some("Pa"), "S_ut; null when not given"), |r| {
            r.location.config.ultimate_strength_pa
        })
        .add_opt_f64(opt("yield_strength_pa", DataType::Float64, Some("Pa"), "S_y; null when not given"), |r| {
            r.location.config.yield_strength_pa
        })
        .add_str(plain_field("counting", DataType::Utf8, "rainflow rule: astm, four_point or closed"), |r| {
            r.location.config.counting.name()
        })
        .add_str(plain_field("residue", DataType::Utf8, "residue rule in effect: half, ignore or repeat"), |r| {
            r.location.residue().name()
        })
        .add_f64(
            si_field("gate_pa", DataType::Float64, "hysteresis gate: excursions of at most this are ignored"),
            |r| r.location.rainflow.gate,
        )
        .add_opt_i64(
            opt("class_count", DataType::Int64, None, "number of classes; null when counting on exact values"),
            |r| r.location.classes.map(|g| g.count() as i64),
        )
        .add_opt_f64(opt("class_width_pa", DataType::Float64, Some("Pa"), "class width; null without classes"), |r| {
            r.location.classes.map(|g| g.width())
        })
        .add_opt_f64(
            opt(
                "class_lower_pa",
                DataType::Float64,
                Some("Pa"),
                "lower limit of the first class; null without classes",
            ),
            |r| r.location.classes.map(|g| g.lower()),
        )
        .add_str(
            plain_field("duration_convention", DataType::Utf8, "samples (n x mean spacing) or span (t_last - t_first)"),
            |r| r.location.config.duration.name(),
        )
}
