//! `drilltwin fatigue`: without `--input`, runs the pipeline's fatigue stage; with `--input`,
//! assesses one user history (a stress column, or six load columns with a stress route) and
//! writes `user_cycles`, `user_damage`, `user_rainflow_matrix` and `user_settings` under `--out`.
//!
//! Everything a location file sets can be given by flags instead (or on top: a flag overrides
//! the location's key), so a stress history can be assessed from flags alone. Flags only build a
//! [`LocationConfig`]; the checks are the location file's (one validation path).

mod load_file;

use anyhow::{Context, bail};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use drilltwin::dataset::hash::file_sha256;
use drilltwin::dataset::{DatasetWriter, InputRef, Provenance};
use drilltwin::fatigue::{
    ClassesConfig, DurationConvention, EquivalentMethod, FatigueError, FindleyConfig, Location, LocationConfig,
    Residue, RunResult, SnCurveSpec, StressMeasure, StressUnit, TailRule, scientific, significant,
};
use drilltwin::pipeline::{OutputLock, TomlSource};
use drilltwin::stages::fatigue::tables::{
    SettingsRow, cycles_table, matrix_rows, rainflow_matrix_table, run_damage_rows, run_damage_table, settings_table,
};
use drilltwin::stages::fatigue::{LOAD_COLUMNS, location_error, parse_location_configs, setting_error};

use super::Global;
use super::stage::{PipelineArg, run_stage};
use load_file::{LoadTable, ReadOptions};

/// Unit of a `--column` stress history.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum UnitArg {
    /// Pascal.
    #[value(name = "Pa", alias = "pa")]
    Pa,
    /// Kilopascal.
    #[value(name = "kPa", alias = "kpa")]
    KPa,
    /// Megapascal (N/mm²).
    #[value(name = "MPa", alias = "mpa")]
    MPa,
    /// Gigapascal.
    #[value(name = "GPa", alias = "gpa")]
    GPa,
}

impl UnitArg {
    fn unit(self) -> StressUnit {
        match self {
            UnitArg::Pa => StressUnit::Pa,
            UnitArg::KPa => StressUnit::KPa,
            UnitArg::MPa => StressUnit::MPa,
            UnitArg::GPa => StressUnit::GPa,
        }
    }
}

/// A stress typed on the command line: a number with an optional unit (`460MPa`, `460e6Pa`,
/// `460 MPa`); a bare number is in the unit of the history (`--unit`, Pa for loads).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StressValue {
    value: f64,
    unit: Option<StressUnit>,
}

impl StressValue {
    fn pa(self, history: StressUnit) -> f64 {
        self.unit.unwrap_or(history).to_pa(self.value)
    }
}

fn parse_stress(s: &str) -> Result<StressValue, String> {
    let t = s.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E').unwrap_or(t.len());
    // `e` may start a unit only if it is not an exponent: units here start with P, k, M or G.
    let (num, unit) = t.split_at(split);
    let value: f64 = num.trim().parse().map_err(|_| {
        format!("`{s}` is not a stress: give a number with an optional unit, e.g. 460MPa, 460e6Pa or 460")
    })?;
    if !value.is_finite() {
        return Err(format!("`{s}` is not finite"));
    }
    let unit = match unit.trim() {
        "" => None,
        u => Some(
            StressUnit::from_symbol(u)
                .ok_or_else(|| format!("unknown stress unit `{u}` in `{s}`; use Pa, kPa, MPa or GPa"))?,
        ),
    };
    Ok(StressValue { value, unit })
}

/// A serde (snake_case) name checked by clap's possible values, as the domain enum.
fn named<T: DeserializeOwned>(s: &str) -> T {
    serde_json::from_value(serde_json::Value::String(s.to_string())).expect("value checked by clap")
}

/// Arguments of `fatigue`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pipeline: PipelineArg,
    /// The user-history options (boxed: they are many).
    #[command(flatten)]
    user: Box<UserArgs>,
}

/// The options of `fatigue --input`.
#[derive(Debug, clap::Args)]
pub struct UserArgs {
    /// A user history to assess instead of running the stage: Parquet (recognised by content),
    /// a Parquet dataset directory, CSV, or whitespace-separated text (`t x` columns).
    #[arg(long)]
    input: Option<PathBuf>,
    /// Column holding an equivalent stress history; without it the six load columns are read.
    /// In a file without a header row the columns are named by position: 1, 2, 3.
    #[arg(long, requires = "input")]
    column: Option<String>,
    /// Unit of `--column` (and of bare numbers given to stress flags).
    #[arg(long, value_enum, default_value = "Pa", requires = "column")]
    unit: UnitArg,
    /// The six load columns (bending_x, bending_y, shear_x, shear_y, axial, torque; N·m and N).
    #[arg(long, value_delimiter = ',', num_args = 6, requires = "input", conflicts_with = "column",
          default_values_t = LOAD_COLUMNS.map(String::from))]
    load_columns: Vec<String>,
    /// Location file with the S–N curve, mean-stress method, counting and (for loads) the
    /// stress route. Optional with --column: flags can give everything.
    #[arg(long, requires = "input")]
    location: Option<PathBuf>,
    /// Location of that file to use (may be omitted when the file has one); without --location,
    /// the name written in the outputs (default `user`).
    #[arg(long, requires = "input")]
    location_name: Option<String>,
    /// Sample rate of the history [Hz] (sample k at t = k / rate).
    #[arg(long, requires = "input", conflicts_with = "time_column")]
    sample_rate_hz: Option<f64>,
    /// Time column [s]; it must increase from row to row.
    #[arg(long, requires = "input")]
    time_column: Option<String>,
    /// The text file has no header row: its first line is data (default: detected).
    #[arg(long, requires = "input")]
    no_header: bool,
    /// Skip blank lines inside the data (default: a blank line is an error naming it).
    #[arg(long, requires = "input")]
    skip_blank_lines: bool,
    /// Drop a row whose time equals the previous row's (the first of each repeated time is kept;
    /// the count is printed). Default: a repeated time is an error naming the row.
    #[arg(long, requires = "time_column")]
    drop_duplicate_times: bool,
    /// Duration convention for damage per hour: samples (n × mean spacing, the default) or
    /// span (t_last − t_first).
    #[arg(long, requires = "input", value_parser = ["samples", "span"])]
    duration: Option<String>,
    /// Rainflow rule (overrides the location's `counting`).
    #[arg(long, requires = "input", value_parser = ["astm", "four_point", "closed"])]
    counting: Option<String>,
    /// Residue: half (half cycles, the default), ignore, or repeat (the history repeated once,
    /// so the residue closes into full cycles).
    #[arg(long, requires = "input", value_parser = ["half", "ignore", "repeat"])]
    residue: Option<String>,
    /// Hysteresis filter: excursions of at most this are ignored (a stress: 10MPa, or a bare
    /// number in the history's unit). With classes, often one class width.
    #[arg(long, requires = "input", value_parser = parse_stress, allow_hyphen_values = true)]
    hysteresis: Option<StressValue>,
    /// Class-based counting: number of classes (with --class-width and --class-lower).
    #[arg(long, requires = "input", requires = "class_width", requires = "class_lower")]
    classes: Option<usize>,
    /// Class width (a stress).
    #[arg(long, requires = "classes", value_parser = parse_stress)]
    class_width: Option<StressValue>,
    /// Lower limit of the first class (a stress); the grid covers lower … lower + classes × width.
    #[arg(long, requires = "classes", value_parser = parse_stress, allow_hyphen_values = true)]
    class_lower: Option<StressValue>,
    /// S–N form: basquin (S = a·N^b), inverse_power (N = 1/(ε·S^β)), nsmk (N·S^m = K), dnv.
    #[arg(long, requires = "input", value_parser = ["basquin", "inverse_power", "nsmk", "dnv"])]
    sn_curve: Option<String>,
    /// Basquin a: the stress at N = 1 in --sn-unit.
    #[arg(long, requires = "sn_curve")]
    sn_a: Option<f64>,
    /// Basquin b (< 0).
    #[arg(long, requires = "sn_curve", allow_hyphen_values = true)]
    sn_b: Option<f64>,
    /// ε of N = 1/(ε·S^β), in 1/unit^β.
    #[arg(long, requires = "sn_curve")]
    sn_epsilon: Option<f64>,
    /// β of N = 1/(ε·S^β).
    #[arg(long, requires = "sn_curve")]
    sn_beta: Option<f64>,
    /// m of N·S^m = K.
    #[arg(long, requires = "sn_curve")]
    sn_m: Option<f64>,
    /// K of N·S^m = K, in unit^m.
    #[arg(long, requires = "sn_curve")]
    sn_k: Option<f64>,
    /// What S means in the formula: amplitude or range (required with basquin, inverse_power, nsmk).
    #[arg(long, requires = "sn_curve", value_parser = ["amplitude", "range"])]
    sn_measure: Option<String>,
    /// Unit of S in the formula (required with basquin, inverse_power, nsmk: the constants depend on it).
    #[arg(long, requires = "sn_curve", value_enum)]
    sn_unit: Option<UnitArg>,
    /// DNV-RP-C203 curve in air (with --sn-curve dnv).
    #[arg(long, requires = "sn_curve", value_parser = ["B1", "D", "F1", "W3"])]
    dnv_curve: Option<String>,
    /// Knee of the curve at this many cycles (with --sn-curve); none = one power law.
    #[arg(long, requires = "sn_curve")]
    knee_cycles: Option<f64>,
    /// Rule below the knee: cutoff, haibach, extrapolate (overrides the location's `tail`).
    #[arg(long, requires = "input", value_parser = ["cutoff", "haibach", "extrapolate"])]
    tail: Option<String>,
    /// Mean-stress correction (overrides the location's; required without --location).
    #[arg(long, requires = "input", value_parser = ["none", "goodman", "gerber", "soderberg", "swt"])]
    mean_stress: Option<String>,
    /// S_ut (a stress: 460MPa) for Goodman and Gerber.
    #[arg(long, requires = "input", value_parser = parse_stress)]
    ultimate_strength: Option<StressValue>,
    /// S_y (a stress) for Soderberg.
    #[arg(long, requires = "input", value_parser = parse_stress)]
    yield_strength: Option<StressValue>,
    /// Compressive means: no_credit (treated as 0, default) or formula.
    #[arg(long, requires = "input", value_parser = ["no_credit", "formula"])]
    compressive_mean: Option<String>,
    /// Dataset name for the cycles under --out.
    #[arg(long, default_value = "user_cycles", requires = "input")]
    cycles_dataset: String,
    /// Dataset name for the damage summary under --out.
    #[arg(long, default_value = "user_damage", requires = "input")]
    damage_dataset: String,
    /// Dataset name for the rainflow matrix under --out (zero rows without classes).
    #[arg(long, default_value = "user_rainflow_matrix", requires = "input")]
    matrix_dataset: String,
    /// Dataset name for the settings used under --out.
    #[arg(long, default_value = "user_settings", requires = "input")]
    settings_dataset: String,
}

/// Location keys and the flags that set them, for error messages.
const KEY_FLAGS: [(&str, &str); 12] = [
    ("sn_curve", "--sn-curve …"),
    ("tail", "--tail"),
    ("mean_stress", "--mean-stress"),
    ("ultimate_strength_pa", "--ultimate-strength"),
    ("yield_strength_pa", "--yield-strength"),
    ("compressive_mean", "--compressive-mean"),
    ("counting", "--counting"),
    ("residue", "--residue"),
    ("gate_pa", "--hysteresis"),
    ("classes", "--classes, --class-width, --class-lower"),
    ("duration", "--duration"),
    ("equivalent", "--column"),
];

/// Runs the stage, or assesses a user history.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let Some(input) = args.user.input.clone() else {
        return run_stage(global, args.pipeline.source()?, "fatigue");
    };
    let args = *args.user;
    let history_unit = if args.column.is_some() { args.unit.unit() } else { StressUnit::Pa };
    let display_unit = if args.column.is_some() { history_unit } else { StressUnit::MPa };
    let names = [&args.cycles_dataset, &args.damage_dataset, &args.matrix_dataset, &args.settings_dataset];
    for (i, a) in names.iter().enumerate() {
        if names[..i].contains(a) {
            bail!("the output dataset names must differ; `{a}` is given twice");
        }
    }
    let (loc, source_file) = location(&args, history_unit)?;
    let table =
        LoadTable::read(&input, ReadOptions { no_header: args.no_header, skip_blank_lines: args.skip_blank_lines })?;
    let what = input.display().to_string();
    let mut notes = table.notes.clone();

    // Time base: the rows kept and their times.
    let (t, rows): (Vec<f64>, Vec<usize>) = match (&args.time_column, args.sample_rate_hz) {
        (Some(tc), _) => {
            let t = table.column(tc)?;
            let (keep, dropped) = check_times(&table, &what, tc, &t, args.drop_duplicate_times)?;
            if let Some(first) = dropped.first() {
                notes.push(format!(
                    "dropped {} row{} with a repeated time (first at {})",
                    dropped.len(),
                    if dropped.len() == 1 { "" } else { "s" },
                    table.place(*first)
                ));
            }
            (keep.iter().map(|&k| t[k]).collect(), keep)
        }
        (None, Some(fs)) => {
            if !(fs.is_finite() && fs > 0.0) {
                bail!("--sample-rate-hz must be a positive rate in Hz, got {fs}");
            }
            ((0..table.rows()).map(|k| k as f64 / fs).collect(), (0..table.rows()).collect())
        }
        (None, None) => bail!("give --sample-rate-hz F or --time-column NAME so damage per hour can be computed"),
    };
    if !global.quiet {
        for n in &notes {
            eprintln!("note: {what}: {n}");
        }
    }
    let pick = |v: Vec<f64>| -> Vec<f64> { rows.iter().map(|&k| v[k]).collect() };
    let duration_s = loc.config.duration.duration(&t).with_context(|| {
        format!("{what}: needs at least 2 samples with increasing time to have a duration, got {}", t.len())
    })?;
    let run_id = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // Errors of the counting name the row of the file (after dropped rows).
    let at_row = |e: FatigueError| -> anyhow::Error {
        match e {
            FatigueError::OutsideClasses { index, value, lower, upper } => anyhow::anyhow!(
                "{what} {}: the counted stress {} is outside the class grid {} … {}; lower --class-lower or add classes",
                table.place(rows[index]),
                display_unit.format(value, 6),
                display_unit.format(lower, 6),
                display_unit.format(upper, 6)
            ),
            FatigueError::NonFiniteSample { index, .. } => {
                anyhow::anyhow!("{what} {}: {e}", table.place(rows.get(index).copied().unwrap_or(index)))
            }
            e => anyhow::anyhow!("{what}: location `{}`: {e}", loc.name),
        }
    };
    let result: RunResult = match &args.column {
        Some(col) => {
            let eq: Vec<f64> = pick(table.column(col)?).iter().map(|x| history_unit.to_pa(*x)).collect();
            // Unit checks before counting, so they are shown even when the count fails (a S_ut
            // typed in MPa makes Goodman fail): the largest rainflow range is max − min.
            let (lo, hi) = eq.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(*x), h.max(*x)));
            let early = loc.plausibility(&eq, if eq.is_empty() { 0.0 } else { hi - lo }, display_unit);
            if !global.quiet {
                for w in &early {
                    eprintln!("warning: {w}");
                }
            }
            let assessment = loc.assess_equivalent(eq.clone()).map_err(at_row)?;
            let n = eq.len();
            RunResult {
                run_id,
                location: loc.name.clone(),
                t,
                sigma: eq,
                tau: vec![0.0; n],
                assessment,
                duration_s,
                equivalent_method: "column",
            }
        }
        None => {
            let mut loads: [Vec<f64>; 6] = Default::default();
            for (slot, col) in loads.iter_mut().zip(&args.load_columns) {
                *slot = pick(table.column(col)?);
            }
            loc.assess_loads(&loads).map_err(at_row)?.into_run(run_id, &loc, t, duration_s)
        }
    };
    // Loads: the counted history exists only now (column histories were checked before counting).
    let warnings = match &args.column {
        Some(_) => Vec::new(),
        None => loc.plausibility(&result.assessment.sigma_eq, result.assessment.max_range(), display_unit),
    };
    // Every output is built before anything is written: a failure leaves no partial dataset.
    let matrix = matrix_rows(&result, &loc)?;
    let settings = [SettingsRow { location: loc.clone(), history_unit, equivalent_method: result.equivalent_method }];
    let batches = [
        cycles_table().batch(&result)?,
        run_damage_table().batch(&run_damage_rows(&[&result], |_| &loc))?,
        rainflow_matrix_table().batch(&matrix)?,
        settings_table().batch(&settings)?,
    ];
    write_outputs(global, &args, &input, source_file.as_deref(), &loc, batches)?;
    if !global.quiet {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        let text =
            print_summary(&args, &input, &table, &result, &loc, source_file.as_deref(), display_unit, &global.out);
        // Through `?`, so a closed pipe (`| head`) ends quietly instead of panicking in println!.
        std::io::Write::write_all(&mut std::io::stdout().lock(), text.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Rows to keep, and the rows dropped as repeated times. A decreasing time, or a repeated one
/// without `drop_duplicates`, is an error naming both rows.
fn check_times(
    table: &LoadTable,
    what: &str,
    tc: &str,
    t: &[f64],
    drop_duplicates: bool,
) -> anyhow::Result<(Vec<usize>, Vec<usize>)> {
    let mut keep: Vec<usize> = Vec::with_capacity(t.len());
    let mut dropped = Vec::new();
    for k in 0..t.len() {
        let Some(&prev) = keep.last() else {
            keep.push(k);
            continue;
        };
        if t[k] > t[prev] {
            keep.push(k);
        } else if t[k] == t[prev] && drop_duplicates {
            dropped.push(k);
        } else if t[k] == t[prev] {
            bail!(
                "{what} {}: `{tc}` = {} repeats the time of {}; time must increase (pass --drop-duplicate-times to keep the first row of each repeated time)",
                table.place(k),
                t[k],
                table.place(prev)
            );
        } else {
            bail!(
                "{what} {}: `{tc}` = {} is earlier than {} at {}; rows must be in increasing time order",
                table.place(k),
                t[k],
                t[prev],
                table.place(prev)
            );
        }
    }
    Ok((keep, dropped))
}

/// The checked location: from the location file (if any), with the flags applied on top.
fn location(args: &UserArgs, history_unit: StressUnit) -> anyhow::Result<(Location, Option<PathBuf>)> {
    let (mut config, name, source) = match &args.location {
        Some(file) => {
            let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
            let source = TomlSource { file: file.display().to_string(), text };
            let mut configs = parse_location_configs(&source)?;
            let names: Vec<String> = configs.iter().map(|(n, _)| n.clone()).collect();
            let idx = match &args.location_name {
                Some(n) => names
                    .iter()
                    .position(|x| x == n)
                    .with_context(|| format!("{}: no location `{n}`; it defines {names:?}", file.display()))?,
                None if names.len() == 1 => 0,
                None => bail!("{}: defines {names:?}; choose one with --location-name", file.display()),
            };
            let (name, config) = configs.swap_remove(idx);
            (config, name, Some(source))
        }
        None => {
            let (Some(form), Some(ms)) = (&args.sn_curve, &args.mean_stress) else {
                bail!(
                    "without --location, give the S–N curve (--sn-curve FORM with its constants) and --mean-stress; \
                     or give --location FILE --location-name NAME"
                );
            };
            let config = LocationConfig {
                description: "from command-line flags".into(),
                nominal: None,
                influence: None,
                ultimate_strength_pa: None,
                yield_strength_pa: None,
                sn_curve: sn_curve_from_flags(args, form)?,
                tail: None,
                mean_stress: named(ms),
                compressive_mean: Default::default(),
                equivalent: EquivalentMethod::default(),
                findley: FindleyConfig::default(),
                counting: Default::default(),
                residue: None,
                gate_pa: 0.0,
                classes: None,
                duration: Default::default(),
            };
            (config, args.location_name.clone().unwrap_or_else(|| "user".into()), None)
        }
    };
    if args.column.is_none() && config.nominal.is_none() && config.influence.is_none() {
        let whence = match &source {
            Some(s) => format!("location `{name}` of {} has no stress route", s.file),
            None => "flags give no stress route".into(),
        };
        bail!(
            "six load columns need a stress route: {whence}; add a `nominal` or `influence` table to the location, or give --column for a stress history"
        );
    }
    if let Some(form) = &args.sn_curve {
        config.sn_curve = sn_curve_from_flags(args, form)?;
    } else if args.knee_cycles.is_some() {
        bail!("--knee-cycles needs --sn-curve (it places the knee of the curve given by flags)");
    }
    if let Some(t) = &args.tail {
        config.tail = Some(named(t));
    }
    if let Some(m) = &args.mean_stress {
        config.mean_stress = named(m);
    }
    if let Some(v) = args.ultimate_strength {
        config.ultimate_strength_pa = Some(v.pa(history_unit));
    }
    if let Some(v) = args.yield_strength {
        config.yield_strength_pa = Some(v.pa(history_unit));
    }
    if let Some(c) = &args.compressive_mean {
        config.compressive_mean = named(c);
    }
    if let Some(c) = &args.counting {
        config.counting = named(c);
    }
    if let Some(r) = &args.residue {
        config.residue = Some(named(r));
    }
    if let Some(h) = args.hysteresis {
        config.gate_pa = h.pa(history_unit);
    }
    if let (Some(count), Some(w), Some(l)) = (args.classes, args.class_width, args.class_lower) {
        config.classes = Some(ClassesConfig { count, width_pa: w.pa(history_unit), lower_pa: l.pa(history_unit) });
    }
    if let Some(d) = &args.duration {
        config.duration = named(d);
    }
    let checked = if args.column.is_some() {
        // The column is the counted history: the location's equivalent method does not apply.
        config.equivalent = EquivalentMethod::SignedVonMises;
        Location::for_history(&name, config)
    } else {
        Location::new(&name, config)
    };
    let loc = checked.map_err(|e| {
        let (keys, message) = setting_error(e);
        let flag = KEY_FLAGS.iter().find(|(k, _)| keys.first() == Some(k)).map(|(_, f)| format!(" (flag: {f})"));
        let flag = flag.unwrap_or_default();
        match &source {
            Some(s) => anyhow::Error::from(location_error(s, &name, &keys, format!("{message}{flag}"))),
            None => anyhow::anyhow!("{}{flag}: {message}", keys.join(".")),
        }
    })?;
    Ok((loc, args.location.clone()))
}

/// The S–N curve given by `--sn-curve FORM` and its constants; a constant of another form is an
/// error, so a typo cannot be ignored.
fn sn_curve_from_flags(args: &UserArgs, form: &str) -> anyhow::Result<SnCurveSpec> {
    let given: [(&str, bool); 8] = [
        ("--sn-a", args.sn_a.is_some()),
        ("--sn-b", args.sn_b.is_some()),
        ("--sn-epsilon", args.sn_epsilon.is_some()),
        ("--sn-beta", args.sn_beta.is_some()),
        ("--sn-m", args.sn_m.is_some()),
        ("--sn-k", args.sn_k.is_some()),
        ("--sn-measure", args.sn_measure.is_some()),
        ("--dnv-curve", args.dnv_curve.is_some()),
    ];
    let (wanted, unit_needed): (&[&str], bool) = match form {
        "basquin" => (&["--sn-a", "--sn-b", "--sn-measure"], true),
        "inverse_power" => (&["--sn-epsilon", "--sn-beta", "--sn-measure"], true),
        "nsmk" => (&["--sn-m", "--sn-k", "--sn-measure"], true),
        _ => (&["--dnv-curve"], false),
    };
    for (flag, set) in given {
        if set && !wanted.contains(&flag) {
            bail!("{flag} does not belong to --sn-curve {form}, which takes {}", wanted.join(", "));
        }
        if !set && wanted.contains(&flag) {
            bail!("--sn-curve {form} needs {}", wanted.join(", ") + if unit_needed { ", --sn-unit" } else { "" });
        }
    }
    let unit = match (args.sn_unit, unit_needed) {
        (Some(u), true) => u.unit(),
        (None, true) => bail!(
            "--sn-curve {form} needs --sn-unit (Pa, kPa, MPa or GPa): the unit of S in the formula; its constants depend on it"
        ),
        (Some(_), false) => bail!("--sn-unit does not apply to --sn-curve {form} (its unit is fixed)"),
        (None, false) => StressUnit::Pa,
    };
    let measure: StressMeasure = args.sn_measure.as_deref().map(named).unwrap_or(StressMeasure::Range);
    let tail: TailRule = args.tail.as_deref().map(named).unwrap_or_default();
    let knee_cycles = args.knee_cycles;
    let v = |x: Option<f64>| x.expect("checked above");
    Ok(match form {
        "basquin" => SnCurveSpec::Basquin { a: v(args.sn_a), b: v(args.sn_b), measure, unit, knee_cycles, tail },
        "inverse_power" => SnCurveSpec::InversePower {
            epsilon: v(args.sn_epsilon),
            beta: v(args.sn_beta),
            measure,
            unit,
            knee_cycles,
            tail,
        },
        "nsmk" => SnCurveSpec::Nsmk { m: v(args.sn_m), k: v(args.sn_k), measure, unit, knee_cycles, tail },
        _ => {
            if knee_cycles.is_some() {
                bail!("--knee-cycles does not apply to --sn-curve dnv (its knee is at 10⁷ cycles)");
            }
            SnCurveSpec::Dnv { curve: named(args.dnv_curve.as_deref().expect("checked above")) }
        }
    })
}

/// The curve as a sentence, with stresses in `unit` and Pa beside.
fn describe_curve(loc: &Location, unit: StressUnit) -> String {
    let f = |pa: f64| unit.format(pa, 4);
    let c = &loc.model.curve;
    let form = match &loc.config.sn_curve {
        SnCurveSpec::Basquin { a, b, unit: u, .. } => format!("basquin S = a·N^b, a = {}, b = {b}", f(u.to_pa(*a))),
        SnCurveSpec::InversePower { epsilon, beta, unit: u, .. } => {
            format!("inverse power N = 1/(ε·S^β), ε = {epsilon:e}, β = {beta}, S in {u}")
        }
        SnCurveSpec::Nsmk { m, k, unit: u, .. } => format!("N·S^m = K, m = {m}, K = {k:e}, S in {u}"),
        SnCurveSpec::CodeAster { a_basquin, beta_basquin } => {
            format!("Code_Aster D = A·S^β per cycle (S in MPa), A = {a_basquin:e}, β = {beta_basquin}")
        }
        SnCurveSpec::Shigley { ultimate_strength, f: frac, .. } => {
            format!("Shigley from S_ut = {}, f = {frac}", f(*ultimate_strength))
        }
        SnCurveSpec::Dnv { curve } => format!("DNV-RP-C203 {curve:?} in air"),
        SnCurveSpec::Table { points, .. } => format!("table of {} points", points.len()),
    };
    let measure = match c.measure() {
        StressMeasure::Amplitude => "S is the amplitude",
        StressMeasure::Range => "S is the range",
    };
    let knee = c.knee_stress();
    let tail = match c.tail() {
        TailRule::Cutoff => "cut-off below it (endurance limit)",
        TailRule::Haibach => "Haibach slope 2m − 1 below it",
        TailRule::Extrapolate => "the last slope continued below it",
    };
    if knee > 0.0 {
        format!("{form}; {measure}; knee {} at {} cycles, {tail}", f(knee), significant(c.cycles_at(knee), 4))
    } else {
        format!("{form}; {measure}; no knee (one power law at every stress)")
    }
}

#[allow(clippy::too_many_arguments)]
fn print_summary(
    args: &UserArgs,
    input: &Path,
    table: &LoadTable,
    r: &RunResult,
    loc: &Location,
    source_file: Option<&Path>,
    unit: StressUnit,
    out: &Path,
) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let a = &r.assessment;
    let f = |pa: f64| unit.format(pa, 5);
    let what = match &args.column {
        Some(c) => format!("column `{c}` in {unit}"),
        None => format!("loads {:?} via the location's stress route, stresses shown in {unit}", args.load_columns),
    };
    let rate = r.damage_per_h();
    _ = writeln!(o, "input       {} — {what} ({})", input.display(), table.describe());
    let convention = match loc.config.duration {
        DurationConvention::Samples => "samples × mean spacing",
        DurationConvention::Span => "t_last − t_first",
    };
    _ = writeln!(o, "samples     {} over {:.6} s (duration = {convention})", r.t.len(), r.duration_s);
    let from = match source_file {
        Some(p) => format!(" from {}", p.display()),
        None => " (from flags)".into(),
    };
    _ = writeln!(o, "location    {}{from}; equivalent {}", loc.name, r.equivalent_method);
    _ = writeln!(o, "S–N         {}", describe_curve(loc, unit));
    let su = loc.config.ultimate_strength_pa.map(|s| format!(", S_ut = {}", f(s))).unwrap_or_default();
    let sy = loc.config.yield_strength_pa.map(|s| format!(", S_y = {}", f(s))).unwrap_or_default();
    _ = writeln!(o, "mean stress {}{su}{sy}", loc.config.mean_stress.name());
    let counting = loc.config.counting.name();
    let residue = match loc.residue() {
        Residue::Half => "half (each unclosed range is a half cycle)",
        Residue::Ignore => "ignore (only closed loops count)",
        Residue::Repeat => "repeat (history repeated once: the residue closes into full cycles)",
    };
    let gate = if loc.rainflow.gate > 0.0 { f(loc.rainflow.gate) } else { "none".into() };
    _ = writeln!(o, "counting    {counting}, residue {residue}, hysteresis {gate}");
    if let Some(g) = &loc.classes {
        _ = writeln!(o, "classes     {} of {} from {} to {}", g.count(), f(g.width()), f(g.lower()), f(g.upper()));
    }
    _ = writeln!(
        o,
        "cycles      {} counted ({} records), max range {}",
        a.cycle_count(),
        a.cycles.len(),
        f(a.max_range())
    );
    _ = writeln!(o, "damage      {:.6e}", a.damage);
    _ = writeln!(o, "damage/h    {} 1/h", scientific(rate, 7));
    if rate == 0.0 {
        let why = if a.cycles.is_empty() {
            "no cycle counted: the history has no reversal".to_string()
        } else if loc.model.curve.has_endurance_limit() {
            format!("every cycle is below the endurance limit, {}", f(loc.model.curve.knee_stress()))
        } else {
            "the counted cycles do no damage with this curve and mean-stress correction".to_string()
        };
        _ = writeln!(o, "life        infinite ({why})");
    } else if 1.0 / rate < 1e9 {
        _ = writeln!(o, "life        {:.6} h", 1.0 / rate);
    } else {
        _ = writeln!(o, "life        {:.6e} h", 1.0 / rate);
    }
    _ = writeln!(
        o,
        "wrote       {}, {}, {} and {} under {}",
        args.cycles_dataset,
        args.damage_dataset,
        args.matrix_dataset,
        args.settings_dataset,
        out.display()
    );
    o
}

fn write_outputs(
    global: &Global,
    args: &UserArgs,
    input: &Path,
    loc_file: Option<&Path>,
    loc: &Location,
    batches: [arrow_array::RecordBatch; 4],
) -> anyhow::Result<()> {
    let _lock = OutputLock::acquire(&global.out)?;
    let config = serde_json::json!({
        "input": input.display().to_string(),
        "column": args.column,
        "unit": args.unit,
        "load_columns": if args.column.is_some() { None } else { Some(&args.load_columns) },
        "location": loc_file.map(|p| p.display().to_string()),
        "location_name": loc.name,
        "sample_rate_hz": args.sample_rate_hz,
        "time_column": args.time_column,
        "no_header": args.no_header,
        "skip_blank_lines": args.skip_blank_lines,
        "drop_duplicate_times": args.drop_duplicate_times,
        "settings": loc.config,
    });
    let mut inputs = vec![InputRef { name: format!("file:{}", input.display()), content_hash: input_hash(input)? }];
    if let Some(f) = loc_file {
        inputs.push(InputRef { name: format!("file:{}", f.display()), content_hash: file_sha256(f)? });
    }
    let prov = Provenance::new("fatigue", config, inputs);
    let schemas = [
        cycles_table().schema(),
        run_damage_table().schema(),
        rainflow_matrix_table().schema(),
        settings_table().schema(),
    ];
    let names = [&args.cycles_dataset, &args.damage_dataset, &args.matrix_dataset, &args.settings_dataset];
    for ((name, schema), batch) in names.iter().zip(schemas).zip(batches) {
        let mut w = DatasetWriter::create(&global.out, name, schema, &[], prov.clone())?;
        w.write(&[], &batch)?;
        // A history without cycles still writes its (zero-row) file with the schema.
        w.ensure_file(&[])?;
        w.commit()?;
    }
    Ok(())
}

/// Content hash of the input: the file's, or for a dataset directory its manifest's.
fn input_hash(input: &Path) -> anyhow::Result<String> {
    if input.is_dir() {
        let m = input.join("_manifest.json");
        return Ok(if m.is_file() { file_sha256(&m)? } else { String::new() });
    }
    Ok(file_sha256(input)?)
}
