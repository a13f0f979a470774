//! A checked monitored location: how six section loads become the stress at the location, and
//! how that stress history becomes cycles and Miner damage (equivalent-stress method, rainflow
//! rule, class grid, S–N curve and mean-stress correction).

use super::{
    Assessment, ClassGrid, CountingMode, Cycle, CycleRow, DamageModel, EquivalentMethod, FatigueError, Fibre,
    FibreLocation, InfluenceMatrix, LoadAssessment, LoadHistory, LocationConfig, MatrixCell, MeanStress,
    MeanStressMethod, MeanStressName, NominalStressRoute, RainflowMatrix, RainflowParams, Residue, ShigleyLoads,
    SnCurveSpec, StressConcentration, StressUnit, TubeSection, count_classed, count_cycles_with, findley,
    shigley_combined, signed_von_mises, significant, sn_label,
};

#[derive(Debug, Clone)]
enum Route {
    Nominal(NominalStressRoute),
    Influence(InfluenceMatrix),
}

/// A checked location: stress route, damage model and counting rule.
#[derive(Debug, Clone)]
pub struct Location {
    /// Location name (the `location` column).
    pub name: String,
    /// The configuration it was built from.
    pub config: LocationConfig,
    /// `None` for a location checked for a stress history given directly ([`Location::for_history`]).
    route: Option<Route>,
    /// Class grid \[Pa\], when counting is class-based.
    pub classes: Option<ClassGrid>,
    /// S–N curve and mean-stress correction.
    pub model: DamageModel,
    /// Rainflow parameters.
    pub rainflow: RainflowParams,
    /// Human-readable S–N curve description (the `sn_curve` column).
    pub sn_label: String,
}

impl Location {
    /// Checks a location's configuration for the stage (a stress route is required).
    ///
    /// # Errors
    /// [`FatigueError::InvalidSetting`], naming the key relative to the location's table.
    pub fn new(name: &str, config: LocationConfig) -> Result<Location, FatigueError> {
        Self::build(name, config, true)
    }

    /// Checks a location's configuration for a stress history given directly (`drilltwin
    /// fatigue --column`): no stress route is needed (one that is given is checked but not used)
    /// and S_ut only when the mean-stress correction uses it.
    pub fn for_history(name: &str, config: LocationConfig) -> Result<Location, FatigueError> {
        Self::build(name, config, false)
    }

    fn build(name: &str, config: LocationConfig, needs_route: bool) -> Result<Location, FatigueError> {
        let err = |k: &[&'static str], message: String| FatigueError::InvalidSetting { key: k.to_vec(), message };
        let route = match (&config.nominal, &config.influence) {
            (Some(n), None) => {
                let route = NominalStressRoute {
                    section: TubeSection { outer_diameter: n.outer_diameter_m, inner_diameter: n.inner_diameter_m },
                    kf: StressConcentration { bending: n.kf_bending, axial: n.kf_axial, torsion: n.kfs_torsion },
                    shear: n.transverse_shear,
                    location: match n.fibre {
                        Fibre::MaterialPoint => FibreLocation::Angle { theta: n.fibre_angle_rad },
                        Fibre::Peak => FibreLocation::PeakFibre,
                    },
                };
                if let Err(e) = route.check() {
                    let key = match &e {
                        FatigueError::InvalidParameter { name, .. } => match *name {
                            "outer_diameter" => "outer_diameter_m",
                            "inner_diameter" => "inner_diameter_m",
                            "theta" => "fibre_angle_rad",
                            other => other,
                        },
                        _ => "nominal",
                    };
                    let msg = match &e {
                        FatigueError::InvalidParameter { value, hint, .. } => format!("got {value}: {hint}"),
                        other => other.to_string(),
                    };
                    return Err(err(&["nominal", key], msg));
                }
                Some(Route::Nominal(route))
            }
            (None, Some(i)) => {
                let m = InfluenceMatrix {
                    components: vec!["sigma".into(), "tau".into()],
                    coefficients: vec![i.sigma_pa_per_unit_load, i.tau_pa_per_unit_load],
                };
                m.check().map_err(|e| err(&["influence"], e.to_string()))?;
                Some(Route::Influence(m))
            }
            (Some(_), Some(_)) => {
                return Err(err(&[], "give either `nominal` or `influence`, not both".into()));
            }
            (None, None) if needs_route => {
                return Err(err(
                    &[],
                    "no stress route: add a `nominal` table (OD/ID in m, K_f) or an `influence` table (Pa per unit load)"
                        .into(),
                ));
            }
            (None, None) => None,
        };
        let s_ut = config.ultimate_strength_pa;
        if let Some(s_ut) = s_ut
            && !(s_ut.is_finite() && s_ut > 0.0)
        {
            return Err(err(&["ultimate_strength_pa"], format!("must be a positive stress in Pa, got {s_ut}")));
        }
        if let Some(sy) = config.yield_strength_pa
            && !(sy.is_finite() && sy > 0.0 && s_ut.is_none_or(|su| sy <= su))
        {
            return Err(err(&["yield_strength_pa"], format!("must be in Pa with 0 < S_y ≤ S_ut, got {sy}")));
        }
        if let (SnCurveSpec::Shigley { ultimate_strength, .. }, Some(s_ut)) = (&config.sn_curve, s_ut)
            && (ultimate_strength - s_ut).abs() > 1e-9 * s_ut
        {
            return Err(err(
                &["sn_curve", "ultimate_strength"],
                format!("{ultimate_strength} Pa differs from the location's ultimate_strength_pa = {s_ut} Pa"),
            ));
        }
        let needs_s_ut = |method: &str| {
            err(
                &["ultimate_strength_pa"],
                format!("mean_stress = \"{method}\" needs ultimate_strength_pa (S_ut in Pa, e.g. 460e6 for 460 MPa)"),
            )
        };
        let mut curve = config.sn_curve.build().map_err(|e| err(&["sn_curve"], e.to_string()))?;
        if let Some(tail) = config.tail {
            curve = curve.with_tail(tail);
        }
        let method = match config.mean_stress {
            MeanStressName::None => MeanStressMethod::None,
            MeanStressName::Goodman => {
                MeanStressMethod::Goodman { ultimate_strength: s_ut.ok_or_else(|| needs_s_ut("goodman"))? }
            }
            MeanStressName::Gerber => {
                MeanStressMethod::Gerber { ultimate_strength: s_ut.ok_or_else(|| needs_s_ut("gerber"))? }
            }
            MeanStressName::Soderberg => match config.yield_strength_pa {
                Some(sy) => MeanStressMethod::Soderberg { yield_strength: sy },
                None => {
                    return Err(err(&["mean_stress"], "soderberg needs `yield_strength_pa` (Pa)".into()));
                }
            },
            MeanStressName::Swt => MeanStressMethod::Swt,
        };
        let model = DamageModel::new(curve, MeanStress::new(method).with_compressive_mean(config.compressive_mean))
            .map_err(|e| err(&["mean_stress"], e.to_string()))?;
        if config.counting == CountingMode::Closed
            && let Some(r) = config.residue
            && r != Residue::Repeat
        {
            return Err(err(
                &["residue"],
                format!(
                    "counting = \"closed\" always repeats the residue; for residue = \"{}\" use counting = \"astm\" or \"four_point\"",
                    r.name()
                ),
            ));
        }
        let rainflow =
            RainflowParams::new(config.gate_pa, config.counting).with_residue(config.residue.unwrap_or_default());
        rainflow.check().map_err(|e| err(&["gate_pa"], e.to_string()))?;
        config.findley.params().check().map_err(|e| err(&["findley"], e.to_string()))?;
        let classes = match config.classes {
            None => None,
            Some(c) => Some(ClassGrid::new(c.count, c.width_pa, c.lower_pa).map_err(|e| {
                let key = match &e {
                    FatigueError::InvalidParameter { name: "classes", .. } => "count",
                    FatigueError::InvalidParameter { name: "class_width", .. } => "width_pa",
                    _ => "lower_pa",
                };
                err(&["classes", key], e.to_string())
            })?),
        };
        match config.equivalent {
            EquivalentMethod::Findley if rainflow.effective_residue() != Residue::Half || classes.is_some() => {
                return Err(err(
                    &["equivalent"],
                    "findley scans every plane with its own ASTM count (residue as half cycles, exact values): \
                     remove `residue` and `classes`, or use signed_von_mises"
                        .into(),
                ));
            }
            EquivalentMethod::Shigley if classes.is_some() => {
                return Err(err(
                    &["classes"],
                    "class-based counting applies to a counted equivalent history (signed_von_mises or a column); \
                     shigley combines each σ cycle with τ afterwards, so its cycles are not on the grid"
                        .into(),
                ));
            }
            _ => {}
        }
        let sn_label = sn_label(&config.sn_curve, &model.curve);
        Ok(Location { name: name.to_string(), config, route, classes, model, rainflow, sn_label })
    }

    /// The residue rule in effect (`closed` counting repeats it).
    pub fn residue(&self) -> Residue {
        self.rainflow.effective_residue()
    }

    /// Rainflow cycles of a counted history \[Pa\]: class-based on the location's grid when it has
    /// one, else on exact values.
    pub fn count(&self, history: &[f64]) -> Result<Vec<Cycle>, FatigueError> {
        match &self.classes {
            Some(grid) => count_classed(history, grid, self.rainflow),
            None => count_cycles_with(history, self.rainflow),
        }
    }

    /// The from–to rainflow matrix of `cycles` on the location's grid (`None` without classes).
    pub fn matrix(&self, cycles: &[CycleRow]) -> Option<RainflowMatrix> {
        let grid = self.classes?;
        let mut m = RainflowMatrix::new(grid);
        for c in cycles {
            m.add(&Cycle {
                count: c.count,
                range: c.range,
                mean: c.mean,
                start: c.start,
                end: c.end,
                from: c.from,
                to: c.to,
            });
        }
        Some(m)
    }

    /// The non-empty cells of the from–to matrix of `cycles` ([`matrix`](Self::matrix)), each
    /// with the Miner damage of its count at the class midpoints (amplitude half the cell's
    /// range, mean the cell's mean); empty without classes.
    ///
    /// # Errors
    /// A damage error, in [`FatigueError::MatrixCell`] naming the cell.
    pub fn matrix_damage(&self, cycles: &[CycleRow]) -> Result<Vec<(MatrixCell, f64)>, FatigueError> {
        let Some(m) = self.matrix(cycles) else {
            return Ok(Vec::new());
        };
        let g = *m.grid();
        m.cells()
            .map(|c| {
                let damage = self.model.damage_of(c.count, 0.5 * c.range(&g), c.mean(&g)).map_err(|e| {
                    FatigueError::MatrixCell { from_class: c.from_class, to_class: c.to_class, error: Box::new(e) }
                })?;
                Ok((c, damage))
            })
            .collect()
    }

    /// Warnings when a strength or the S–N curve looks like it is in another unit than the
    /// history \[Pa\] (a factor of 10⁶ between Pa and MPa is the usual slip). Stresses in the
    /// messages are printed in `unit` with Pa beside. Empty when everything is plausible.
    ///
    /// Rules: S_ut below the history's largest |stress|, or more than 10⁴ times it; the curve
    /// giving fewer than one cycle to failure for the largest counted amplitude; the curve's
    /// stress at 10³ cycles more than 10⁴ times the largest amplitude.
    pub fn plausibility(&self, history: &[f64], max_range: f64, unit: StressUnit) -> Vec<String> {
        let mut out = Vec::new();
        let peak = history.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let f = |pa: f64| unit.format(pa, 4);
        if let Some(su) = self.config.ultimate_strength_pa
            && peak > 0.0
        {
            if su < peak {
                out.push(format!(
                    "ultimate_strength_pa = {su} Pa is below the largest stress of the history, {}: S_ut is in Pa — was it given in MPa?",
                    f(peak)
                ));
            } else if su > 1e4 * peak {
                out.push(format!(
                    "the largest stress of the history, {}, is less than 1/10000 of S_ut = {}: is the history's unit right?",
                    f(peak),
                    f(su)
                ));
            }
        }
        let amp = 0.5 * max_range;
        if amp > 0.0 {
            let n = self.model.curve.cycles_to_failure(amp);
            if n < 1.0 {
                out.push(format!(
                    "the S–N curve gives N = {} cycles (< 1) for the largest amplitude, {}: are the curve's constants in the unit of the history?",
                    significant(n, 3),
                    f(amp)
                ));
            }
            let s3 = self.model.curve.amplitude_at(1e3);
            if s3.is_finite() && s3 > 1e4 * amp {
                out.push(format!(
                    "the largest amplitude, {}, is less than 1/10000 of the curve's amplitude at 10³ cycles, {}: is the history's unit right?",
                    f(amp),
                    f(s3)
                ));
            }
        }
        out
    }

    /// Surface plane stress (σ normal along the axis, τ shear) \[Pa\] from the six loads.
    ///
    /// # Errors
    /// A location checked with [`for_history`](Self::for_history) and no route gives
    /// [`FatigueError::InvalidTable`].
    pub fn stresses(&self, loads: &LoadHistory<'_>) -> Result<(Vec<f64>, Vec<f64>), FatigueError> {
        let ps = match &self.route {
            Some(Route::Nominal(r)) => r.stresses(loads)?,
            Some(Route::Influence(m)) => m.plane_stress(loads, "sigma", "tau")?,
            None => {
                return Err(FatigueError::InvalidTable {
                    what: "location",
                    reason: format!("`{}` has no stress route (`nominal` or `influence`) for six loads", self.name),
                });
            }
        };
        Ok((ps.sigma, ps.tau))
    }

    /// Equivalent history, cycles and damage of a plane-stress history (σ, τ) \[Pa\].
    pub fn assess(&self, sigma: &[f64], tau: &[f64]) -> Result<Assessment, FatigueError> {
        match self.config.equivalent {
            EquivalentMethod::SignedVonMises => {
                let eq = signed_von_mises(sigma, tau)?;
                self.assess_equivalent(eq)
            }
            EquivalentMethod::Shigley => {
                let eq = signed_von_mises(sigma, tau)?; // checks lengths and finiteness
                drop(eq);
                let raw = count_cycles_with(sigma, self.rainflow)?;
                let mut cycles = Vec::with_capacity(raw.len());
                let mut damage = 0.0;
                for c in &raw {
                    let (lo, hi) = if c.start <= c.end { (c.start, c.end) } else { (0, tau.len() - 1) };
                    let (tmin, tmax) = tau[lo..=hi]
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), x| (l.min(*x), u.max(*x)));
                    let combined = shigley_combined(&ShigleyLoads {
                        bending_amplitude: 0.5 * c.range,
                        bending_mean: c.mean,
                        torsion_amplitude: 0.5 * (tmax - tmin),
                        torsion_mean: 0.5 * (tmax + tmin),
                        ..ShigleyLoads::default()
                    });
                    // Eq. 4.1 has no sign; a compressive normal mean keeps its sign so that the
                    // compressive-mean policy still applies.
                    let mean = if c.mean < 0.0 { -combined.mean } else { combined.mean };
                    damage += self.model.damage_of(c.count, combined.amplitude, mean)?;
                    cycles.push(CycleRow {
                        range: 2.0 * combined.amplitude,
                        mean,
                        count: c.count,
                        start: c.start,
                        end: c.end,
                        from: c.from,
                        to: c.to,
                    });
                }
                Ok(Assessment { sigma_eq: sigma.to_vec(), cycles, damage, critical_plane_rad: None })
            }
            EquivalentMethod::Findley => {
                let params = self.config.findley.params();
                let r = findley(sigma, tau, &params, Some(&self.model.curve))?;
                let (s2, c2) = (2.0 * r.theta).sin_cos();
                let shear: Vec<f64> = sigma.iter().zip(tau).map(|(s, t)| -0.5 * s * s2 + t * c2).collect();
                let cycles = count_cycles_with(&shear, self.rainflow)?.iter().map(CycleRow::from).collect();
                Ok(Assessment { sigma_eq: shear, cycles, damage: r.damage, critical_plane_rad: Some(r.theta) })
            }
        }
    }

    /// Stresses and assessment of six section loads (the channels in the order of
    /// [`LOAD_NAMES`](super::LOAD_NAMES)): [`stresses`](Self::stresses), then [`assess`](Self::assess).
    pub fn assess_loads(&self, loads: &[Vec<f64>; 6]) -> Result<LoadAssessment, FatigueError> {
        let (sigma, tau) = self.stresses(&LoadHistory::from_columns(loads))?;
        let assessment = self.assess(&sigma, &tau)?;
        Ok(LoadAssessment { sigma, tau, assessment })
    }

    /// Cycles and damage of an equivalent-stress history \[Pa\] given directly (the user-history
    /// command's `--column`): the location's S–N curve, mean-stress method and counting apply.
    pub fn assess_equivalent(&self, eq: Vec<f64>) -> Result<Assessment, FatigueError> {
        let raw = self.count(&eq)?;
        let damage = self.model.damage(&raw)?;
        Ok(Assessment {
            cycles: raw.iter().map(CycleRow::from).collect(),
            sigma_eq: eq,
            damage,
            critical_plane_rad: None,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fatigue::{
        ClassesConfig, CompressiveMean, DurationConvention, FindleyConfig, NominalConfig, SnCurveSpec, StressMeasure,
        TailRule,
    };

    const MPA: f64 = 1e6;

    /// N·Δσ³ = 10¹² with Δσ the range in MPa, no knee (a DNV-style power law).
    pub(crate) fn nsmk() -> SnCurveSpec {
        SnCurveSpec::Nsmk {
            m: 3.0,
            k: 1e12,
            measure: StressMeasure::Range,
            unit: StressUnit::MPa,
            knee_cycles: None,
            tail: TailRule::Extrapolate,
        }
    }

    /// A location with [`nsmk`], no stress route, ASTM counting on exact values.
    pub(crate) fn config(
        mean_stress: MeanStressName,
        s_ut: Option<f64>,
        equivalent: EquivalentMethod,
    ) -> LocationConfig {
        LocationConfig {
            description: String::new(),
            nominal: None,
            influence: None,
            ultimate_strength_pa: s_ut,
            yield_strength_pa: None,
            sn_curve: nsmk(),
            tail: None,
            mean_stress,
            compressive_mean: CompressiveMean::NoCredit,
            equivalent,
            findley: FindleyConfig::default(),
            counting: CountingMode::Astm,
            residue: None,
            gate_pa: 0.0,
            classes: None,
            duration: DurationConvention::Samples,
        }
    }

    /// A tube of outer and inner diameter `od`, `id` [m], no notch, σ at the material point at 0 rad.
    pub(crate) fn nominal(od: f64, id: f64) -> NominalConfig {
        NominalConfig {
            outer_diameter_m: od,
            inner_diameter_m: id,
            kf_bending: 1.0,
            kf_axial: 1.0,
            kfs_torsion: 1.0,
            transverse_shear: Default::default(),
            fibre: Fibre::MaterialPoint,
            fibre_angle_rad: 0.0,
        }
    }

    /// `n` constant-amplitude cycles between `lo` and `hi` [Pa]: 2n + 1 turning points.
    fn constant_amplitude(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        (0..=2 * n).map(|k| if k % 2 == 0 { lo } else { hi }).collect()
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn constant_amplitude_basquin_miner_by_hand() {
        // ±100 MPa, 5 cycles, τ = 0: the signed von Mises history is σ itself. ASTM E1049 counts
        // the 11 turning points as 10 half cycles of range 200 MPa (mean 0), i.e. N = 5 cycles.
        // Miner with N·Δσ³ = 10¹²: D = N·Δσ³/K = 5·200³/10¹² = 4e-5.
        let loc =
            Location::for_history("p", config(MeanStressName::None, None, EquivalentMethod::SignedVonMises)).unwrap();
        let sigma = constant_amplitude(-100.0 * MPA, 100.0 * MPA, 5);
        let a = loc.assess(&sigma, &vec![0.0; sigma.len()]).unwrap();
        assert_eq!(a.sigma_eq, sigma);
        assert_eq!(a.cycle_count(), 5.0);
        assert!(a.cycles.iter().all(|c| c.range == 200.0 * MPA && c.mean == 0.0));
        assert_eq!(a.max_range(), 200.0 * MPA);
        assert!(rel(a.damage, 4e-5) < 1e-12, "{}", a.damage);
        assert_eq!(a.critical_plane_rad, None);
    }

    #[test]
    fn goodman_by_hand() {
        // 0 → 200 MPa, 5 cycles: σ_a = 100 MPa, σ_m = 100 MPa. Goodman with S_ut = 500 MPa:
        // σ_ar = σ_a/(1 − σ_m/S_ut) = 100/0.8 = 125 MPa, a range of 250 MPa on the curve:
        // D = 5·250³/10¹² = 7.8125e-5.
        let loc = Location::for_history(
            "p",
            config(MeanStressName::Goodman, Some(500.0 * MPA), EquivalentMethod::SignedVonMises),
        )
        .unwrap();
        let sigma = constant_amplitude(0.0, 200.0 * MPA, 5);
        let a = loc.assess(&sigma, &vec![0.0; sigma.len()]).unwrap();
        assert_eq!(a.cycle_count(), 5.0);
        assert!(rel(a.damage, 7.8125e-5) < 1e-12, "{}", a.damage);
    }

    #[test]
    fn shigley_combines_each_cycle_with_the_shear_over_its_span() {
        // σ = ±100 MPa, 5 cycles, τ = 50 MPa constant. Shigley eq. 4.1–4.2: σ'_a = √(σ_a² + 3τ_a²)
        // = 100 MPa, σ'_m = √(σ_m² + 3τ_m²) = √3·50 MPa. Goodman (S_ut = 500 MPa):
        // σ_ar = 100/(1 − √3·50/500) MPa; D = 5·(2σ_ar)³/10¹².
        let loc =
            Location::for_history("p", config(MeanStressName::Goodman, Some(500.0 * MPA), EquivalentMethod::Shigley))
                .unwrap();
        let sigma = constant_amplitude(-100.0 * MPA, 100.0 * MPA, 5);
        let tau = vec![50.0 * MPA; sigma.len()];
        let a = loc.assess(&sigma, &tau).unwrap();
        let mean = 3f64.sqrt() * 50.0;
        let sar = 100.0 / (1.0 - mean / 500.0);
        assert_eq!(a.cycle_count(), 5.0);
        for c in &a.cycles {
            assert!(rel(c.range, 200.0 * MPA) < 1e-12 && rel(c.mean, mean * MPA) < 1e-12, "{c:?}");
        }
        assert!(rel(a.damage, 5.0 * (2.0 * sar).powi(3) / 1e12) < 1e-12, "{}", a.damage);
    }

    #[test]
    fn nominal_route_axial_stress_is_force_over_area() {
        // Tube OD 0.1 m, ID 0.05 m: A = π/4·(0.1² − 0.05²) m². Axial force only: σ = F/A, τ = 0.
        let mut c = config(MeanStressName::None, None, EquivalentMethod::SignedVonMises);
        c.nominal = Some(nominal(0.1, 0.05));
        let loc = Location::new("pin", c).unwrap();
        let area = std::f64::consts::PI / 4.0 * (0.1f64.powi(2) - 0.05f64.powi(2));
        let f = [1e5, -2e5, 3e5];
        let mut loads: [Vec<f64>; 6] = Default::default();
        for ch in loads.iter_mut() {
            *ch = vec![0.0; f.len()];
        }
        loads[4] = f.to_vec();
        let s = loc.assess_loads(&loads).unwrap();
        for (got, f) in s.sigma.iter().zip(f) {
            assert!(rel(*got, f / area) < 1e-12, "{got} vs {}", f / area);
        }
        assert!(s.tau.iter().all(|t| *t == 0.0));
    }

    #[test]
    fn class_based_count_and_matrix_damage_by_hand() {
        // 5 classes of 2 MPa from 0: 0.2, 7.9, 2.1, 5.2, 0.4, 9.6 MPa fall in classes 0, 3, 1, 2,
        // 0, 4 (midpoints 1, 7, 3, 5, 1, 9 MPa). ASTM on 1, 7, 3, 5, 1, 9: a full cycle 3→5
        // (range 2), half cycles 1→7 and 7→1 (range 6), the residue 1→9 (range 8): 2.5 cycles.
        // D = (1·2³ + 0.5·6³ + 0.5·6³ + 0.5·8³)/10¹² = 480e-12, the matrix cells carry the same
        // terms: (1→2) 8e-12, (0→3) 108e-12, (3→0) 108e-12, (0→4) 256e-12.
        let mut c = config(MeanStressName::None, None, EquivalentMethod::SignedVonMises);
        c.classes = Some(ClassesConfig { count: 5, width_pa: 2.0 * MPA, lower_pa: 0.0 });
        let loc = Location::for_history("p", c).unwrap();
        let history: Vec<f64> = [0.2, 7.9, 2.1, 5.2, 0.4, 9.6].iter().map(|x| x * MPA).collect();
        let a = loc.assess_equivalent(history).unwrap();
        assert_eq!((a.cycle_count(), a.cycles.len()), (2.5, 4));
        assert!(rel(a.damage, 480e-12) < 1e-12, "{}", a.damage);
        let mut cells: Vec<(usize, usize, f64, f64)> = loc
            .matrix_damage(&a.cycles)
            .unwrap()
            .into_iter()
            .map(|(c, d)| (c.from_class, c.to_class, c.count, d))
            .collect();
        cells.sort_by_key(|x| (x.0, x.1));
        let want = [(0, 3, 0.5, 108e-12), (0, 4, 0.5, 256e-12), (1, 2, 1.0, 8e-12), (3, 0, 0.5, 108e-12)];
        assert_eq!(cells.len(), want.len());
        for (got, want) in cells.iter().zip(want) {
            assert_eq!((got.0, got.1, got.2), (want.0, want.1, want.2));
            assert!(rel(got.3, want.3) < 1e-12, "{got:?}");
        }
        // Without classes there is no matrix.
        let plain = Location::for_history("p", config(MeanStressName::None, None, EquivalentMethod::SignedVonMises));
        assert!(plain.unwrap().matrix_damage(&a.cycles).unwrap().is_empty());
    }

    #[test]
    fn goodman_without_ultimate_strength_names_the_key() {
        let e = Location::for_history("p", config(MeanStressName::Goodman, None, EquivalentMethod::SignedVonMises))
            .unwrap_err();
        match e {
            FatigueError::InvalidSetting { key, message } => {
                assert_eq!(key, ["ultimate_strength_pa"]);
                assert!(message.contains("needs ultimate_strength_pa"), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_stage_needs_a_stress_route() {
        let e = Location::new("p", config(MeanStressName::None, None, EquivalentMethod::SignedVonMises)).unwrap_err();
        assert!(matches!(&e, FatigueError::InvalidSetting { key, .. } if key.is_empty()), "{e:?}");
        assert!(e.to_string().starts_with("no stress route"), "{e}");
    }
}
