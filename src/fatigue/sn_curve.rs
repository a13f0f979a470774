//! S–N curves in one canonical form.
//!
//! Every curve, whatever its source, is stored as a chain of power-law segments
//! `log10 N = log10 a_i − m_i · log10 S` with S in **Pa** and an explicit [`StressMeasure`]
//! (amplitude or range). Segments are ordered from high to low stress; segment `i` holds for
//! `S ≥ lower_i` (and below the previous segment's lower bound). The first segment is extended to
//! higher stresses; below the last lower bound (the knee) a [`TailRule`] applies.
//!
//! Sources are converted at the edge: Shigley's `S = a·N^b` (Pa), Code_Aster's per-cycle
//! `D = A·S_alt^β` (S_alt in MPa, amplitude), DNV-RP-C203 `log N = log a − m log Δσ` (Δσ in MPa,
//! range) and point tables with log–log interpolation.

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result, check_positive};
use super::unit::StressUnit;

/// What the stress axis of a curve means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StressMeasure {
    /// Stress amplitude σ_a = range/2 (Shigley, Code_Aster, most material data).
    Amplitude,
    /// Stress range Δσ (DNV-RP-C203 and welded-joint standards).
    Range,
}

impl StressMeasure {
    /// The snake_case name (`amplitude`, `range`), as in the settings datasets.
    pub fn name(self) -> &'static str {
        match self {
            StressMeasure::Amplitude => "amplitude",
            StressMeasure::Range => "range",
        }
    }
}

/// Behaviour below the knee (the lowest stress of the defined curve).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TailRule {
    /// Endurance cut-off: no damage below the knee stress (N = ∞).
    #[default]
    Cutoff,
    /// Haibach: continue below the knee with slope 2m − 1 (m = inverse slope of the last segment).
    Haibach,
    /// Extend the last segment ("Miner elementary"; also how DNV's second slope continues).
    Extrapolate,
}

impl TailRule {
    /// The snake_case name (`cutoff`, `haibach`, `extrapolate`), as in the settings datasets.
    pub fn name(self) -> &'static str {
        match self {
            TailRule::Cutoff => "cutoff",
            TailRule::Haibach => "haibach",
            TailRule::Extrapolate => "extrapolate",
        }
    }
}

/// One point of an S–N table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnPoint {
    /// Stress \[Pa\] in the curve's [`StressMeasure`].
    pub stress: f64,
    /// Cycles to failure at that stress.
    pub cycles: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct Segment {
    /// Lower stress bound of the segment \[Pa\].
    lower: f64,
    /// log10 of a in N = a·S^-m with S in Pa.
    log_a: f64,
    /// Inverse slope m > 0.
    m: f64,
}

/// An S–N curve in canonical form (stress in Pa, explicit amplitude/range).
///
/// Built only through the checked constructors (or [`SnCurveSpec::build`]), so it is always valid;
/// it serialises for provenance but does not deserialise (deserialise an [`SnCurveSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SnCurve {
    measure: StressMeasure,
    segments: Vec<Segment>,
    tail: TailRule,
}

/// DNV-RP-C203 (2016) S–N curves in air (two slopes, knee at 10^7 cycles, stress range).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DnvCurve {
    /// B1: m1 = 4, log a1 = 15.117, log a2 = 17.146.
    B1,
    /// D: m1 = 3, log a1 = 12.164, log a2 = 15.606.
    D,
    /// F1: m1 = 3, log a1 = 11.699, log a2 = 14.832.
    F1,
    /// W3: m1 = 3, log a1 = 10.970, log a2 = 13.617.
    W3,
}

impl DnvCurve {
    /// (m1, log10 a1, log10 a2) with Δσ in MPa; m2 = 5.
    pub fn constants(self) -> (f64, f64, f64) {
        match self {
            DnvCurve::B1 => (4.0, 15.117, 17.146),
            DnvCurve::D => (3.0, 12.164, 15.606),
            DnvCurve::F1 => (3.0, 11.699, 14.832),
            DnvCurve::W3 => (3.0, 10.970, 13.617),
        }
    }
}

fn invalid(name: &'static str, value: f64, hint: &'static str) -> FatigueError {
    FatigueError::InvalidParameter { name, value, hint }
}

impl SnCurve {
    fn single(measure: StressMeasure, log_a: f64, m: f64) -> Self {
        SnCurve { measure, segments: vec![Segment { lower: 0.0, log_a, m }], tail: TailRule::Extrapolate }
    }

    /// Basquin curve in Shigley's form `S = a·N^b` (S in Pa in `measure`; b < 0), valid at every
    /// stress (no knee) until [`with_knee_cycles`](Self::with_knee_cycles) is called.
    ///
    /// # Errors
    /// `a` not finite and positive, or `b` not finite and negative.
    pub fn basquin(a: f64, b: f64, measure: StressMeasure) -> Result<Self> {
        check_positive("a", a, "Basquin coefficient a is the stress at N = 1, in Pa (e.g. 910.2e6)")?;
        if !(b.is_finite() && b < 0.0) {
            return Err(invalid("b", b, "Basquin exponent b must be negative (e.g. −0.085)"));
        }
        let m = -1.0 / b;
        Ok(Self::single(measure, m * a.log10(), m))
    }

    /// Inverse power law `N = 1/(ε·S^β)` with S in `unit` (amplitude or range as `measure`), no
    /// knee. With S in MPa and amplitude this is Code_Aster's `D = A·S_alt^β` (A = ε).
    ///
    /// In Pa: N = 1/(ε·(S_Pa/u)^β) ⇒ log10 N = −log10 ε + β·log10 u − β·log10 S_Pa, u = Pa per unit.
    ///
    /// # Errors
    /// ε or β not finite and positive.
    pub fn inverse_power(epsilon: f64, beta: f64, measure: StressMeasure, unit: StressUnit) -> Result<Self> {
        check_positive("epsilon", epsilon, "ε of N = 1/(ε·S^β) is positive (damage per cycle at S = 1 unit)")?;
        check_positive("beta", beta, "β of N = 1/(ε·S^β) is a positive exponent (e.g. 3 to 12)")?;
        let log_a = -epsilon.log10() + beta * unit.pa().log10();
        Self::finite_log_a(log_a, "epsilon", epsilon)?;
        Ok(Self::single(measure, log_a, beta))
    }

    /// `N·S^m = K` with S in `unit` (amplitude or range as `measure`), no knee. DNV-RP-C203 and
    /// IIW write their curves this way (S the range in MPa, log10 K = log a).
    ///
    /// In Pa: N = K·(u/S_Pa)^m ⇒ log10 N = log10 K + m·log10 u − m·log10 S_Pa, u = Pa per unit.
    ///
    /// # Errors
    /// m or K not finite and positive.
    pub fn nsmk(m: f64, k: f64, measure: StressMeasure, unit: StressUnit) -> Result<Self> {
        check_positive(
            "m",
            m,
            "m of N·S^m = K is a positive inverse slope (e.g. 3 for welds, 5 to 12 for base metal)",
        )?;
        check_positive("K", k, "K of N·S^m = K is positive (e.g. 1.46e12 for DNV D, S range in MPa)")?;
        let log_a = k.log10() + m * unit.pa().log10();
        Self::finite_log_a(log_a, "K", k)?;
        Ok(Self::single(measure, log_a, m))
    }

    fn finite_log_a(log_a: f64, name: &'static str, value: f64) -> Result<()> {
        if log_a.is_finite() {
            Ok(())
        } else {
            Err(invalid(name, value, "the curve constant overflows; check its unit"))
        }
    }

    /// Code_Aster's Basquin law: the damage of one cycle is `D = A·S_alt^β` with S_alt the
    /// amplitude **in MPa** (`DEFI_MATERIAU/FATIGUE/A_BASQUIN, BETA_BASQUIN`). No knee.
    pub fn code_aster_basquin(a_mpa: f64, beta: f64) -> Result<Self> {
        check_positive("A_BASQUIN", a_mpa, "Code_Aster A (per-cycle damage coefficient, MPa^-β) must be positive")?;
        check_positive("BETA_BASQUIN", beta, "Code_Aster β must be positive (e.g. 4.065)")?;
        // N = 1/(A·(S/1e6)^β)  ⇒  log N = (−log A + 6β) − β log S_Pa.
        Ok(Self::single(StressMeasure::Amplitude, -a_mpa.log10() + 6.0 * beta, beta))
    }

    /// Shigley's high-cycle curve through (f·S_ut, 10³) and (S_e, 10⁶):
    /// a = (f·S_ut)²/S_e, b = −⅓·log10(f·S_ut/S_e); amplitude; endurance cut-off below S_e.
    /// Stresses in Pa.
    pub fn shigley(ultimate_strength: f64, endurance_limit: f64, f: f64) -> Result<Self> {
        check_positive("ultimate_strength", ultimate_strength, "S_ut in Pa (e.g. 460e6)")?;
        check_positive("endurance_limit", endurance_limit, "S_e in Pa (e.g. 188e6)")?;
        if !(f.is_finite() && f > 0.0 && f * ultimate_strength > endurance_limit) {
            return Err(invalid(
                "f",
                f,
                "fatigue strength fraction f must be positive with f·S_ut > S_e (typically 0.77–0.9)",
            ));
        }
        let fs = f * ultimate_strength;
        let a = fs * fs / endurance_limit;
        let b = -(fs / endurance_limit).log10() / 3.0;
        Self::basquin(a, b, StressMeasure::Amplitude)?.with_knee_cycles(1e6, TailRule::Cutoff)
    }

    /// DNV-RP-C203 curve in air: slope m1 above 10^7 cycles, m2 = 5 below, stress range.
    /// The second slope continues indefinitely ([`TailRule::Extrapolate`]), as the standard does for
    /// variable-amplitude loading.
    pub fn dnv(curve: DnvCurve) -> Self {
        let (m1, la1, la2) = curve.constants();
        let knee_mpa = 10f64.powf((la1 - 7.0) / m1);
        SnCurve {
            measure: StressMeasure::Range,
            segments: vec![
                Segment { lower: knee_mpa * 1e6, log_a: la1 + 6.0 * m1, m: m1 },
                Segment { lower: 0.0, log_a: la2 + 30.0, m: 5.0 },
            ],
            tail: TailRule::Extrapolate,
        }
    }

    /// Point table with log–log interpolation (Code_Aster `INTERPOL='LOG'`). Points must have
    /// strictly decreasing stress \[Pa\] and strictly increasing cycles, in any order given.
    /// Above the first point the first segment is extended; below the last point `tail` applies.
    pub fn table(measure: StressMeasure, points: &[SnPoint], tail: TailRule) -> Result<Self> {
        if points.len() < 2 {
            return Err(FatigueError::InvalidTable {
                what: "S–N table",
                reason: format!("need at least two points, got {}", points.len()),
            });
        }
        let mut p = points.to_vec();
        for (i, q) in p.iter().enumerate() {
            if !(q.stress.is_finite() && q.stress > 0.0 && q.cycles.is_finite() && q.cycles > 0.0) {
                return Err(FatigueError::InvalidTable {
                    what: "S–N table",
                    reason: format!(
                        "point {i} ({}, {}) must have finite positive stress [Pa] and cycles",
                        q.stress, q.cycles
                    ),
                });
            }
        }
        p.sort_by(|a, b| b.stress.total_cmp(&a.stress));
        let mut segments = Vec::with_capacity(p.len() - 1);
        for (i, w) in p.windows(2).enumerate() {
            if !(w[1].stress < w[0].stress && w[1].cycles > w[0].cycles) {
                return Err(FatigueError::InvalidTable {
                    what: "S–N table",
                    reason: format!(
                        "points {i} and {} (sorted by stress) are not strictly decreasing in stress and increasing in cycles; remove duplicates",
                        i + 1
                    ),
                });
            }
            let m = (w[1].cycles.log10() - w[0].cycles.log10()) / (w[0].stress.log10() - w[1].stress.log10());
            segments.push(Segment { lower: w[1].stress, log_a: w[0].cycles.log10() + m * w[0].stress.log10(), m });
        }
        Ok(SnCurve { measure, segments, tail })
    }

    /// Puts the knee of the last segment at `cycles` (e.g. 10⁶) and sets the rule below it.
    pub fn with_knee_cycles(mut self, cycles: f64, tail: TailRule) -> Result<Self> {
        check_positive("knee_cycles", cycles, "give the knee life in cycles (e.g. 1e6)")?;
        let last = self.segments.len() - 1;
        let s = self.segments[last];
        let knee = 10f64.powf((s.log_a - cycles.log10()) / s.m);
        if last > 0 && knee >= self.segments[last - 1].lower {
            return Err(invalid("knee_cycles", cycles, "the knee must lie on the last segment of the curve"));
        }
        self.segments[last].lower = knee;
        self.tail = tail;
        Ok(self)
    }

    /// Same curve with another rule below the knee.
    pub fn with_tail(mut self, tail: TailRule) -> Self {
        self.tail = tail;
        self
    }

    /// Amplitude or range.
    pub fn measure(&self) -> StressMeasure {
        self.measure
    }

    /// Rule below the knee.
    pub fn tail(&self) -> TailRule {
        self.tail
    }

    /// True when the curve has an endurance limit: a knee with [`TailRule::Cutoff`] below it, so
    /// cycles below [`knee_stress`](Self::knee_stress) do no damage.
    pub fn has_endurance_limit(&self) -> bool {
        self.tail == TailRule::Cutoff && self.knee_stress() > 0.0
    }

    /// Lowest slope change or endurance knee \[Pa\] in the curve's measure (for DNV the 10⁷-cycle
    /// knee); 0 when the curve is a single unbounded power law.
    pub fn knee_stress(&self) -> f64 {
        self.segments.iter().rev().map(|s| s.lower).find(|l| *l > 0.0).unwrap_or(0.0)
    }

    /// Cycles to failure at stress `s` \[Pa\] given in the curve's own measure.
    /// `f64::INFINITY` for `s ≤ 0` and, with [`TailRule::Cutoff`], below the knee.
    #[inline]
    pub fn cycles_at(&self, s: f64) -> f64 {
        if s.is_nan() || s <= 0.0 {
            return f64::INFINITY;
        }
        let ls = s.log10();
        for seg in &self.segments {
            if s >= seg.lower {
                return 10f64.powf(seg.log_a - seg.m * ls);
            }
        }
        let last = self.segments[self.segments.len() - 1];
        match self.tail {
            TailRule::Cutoff => f64::INFINITY,
            TailRule::Extrapolate => 10f64.powf(last.log_a - last.m * ls),
            TailRule::Haibach => {
                let lk = last.lower.log10();
                let log_nk = last.log_a - last.m * lk;
                10f64.powf(log_nk - (2.0 * last.m - 1.0) * (ls - lk))
            }
        }
    }

    /// Cycles to failure for a fully reversed cycle of amplitude `amplitude` \[Pa\]
    /// (converted to a range when the curve is range-based).
    #[inline]
    pub fn cycles_to_failure(&self, amplitude: f64) -> f64 {
        match self.measure {
            StressMeasure::Amplitude => self.cycles_at(amplitude),
            StressMeasure::Range => self.cycles_at(2.0 * amplitude),
        }
    }

    /// Amplitude \[Pa\] that gives `cycles` on the curve (inverse of
    /// [`cycles_to_failure`](Self::cycles_to_failure) on the defined segments and the tail).
    pub fn amplitude_at(&self, cycles: f64) -> f64 {
        let ln = cycles.log10();
        let mut s = f64::NAN;
        for seg in &self.segments {
            let cand = 10f64.powf((seg.log_a - ln) / seg.m);
            if cand >= seg.lower {
                s = cand;
                break;
            }
        }
        if s.is_nan() {
            let last = self.segments[self.segments.len() - 1];
            s = match self.tail {
                TailRule::Cutoff => last.lower,
                TailRule::Extrapolate => 10f64.powf((last.log_a - ln) / last.m),
                TailRule::Haibach => {
                    let lk = last.lower.log10();
                    let log_nk = last.log_a - last.m * lk;
                    10f64.powf(lk - (ln - log_nk) / (2.0 * last.m - 1.0))
                }
            };
        }
        match self.measure {
            StressMeasure::Amplitude => s,
            StressMeasure::Range => 0.5 * s,
        }
    }
}

/// Converts Shigley's `S = a·N^b` (S in Pa, amplitude) to Code_Aster's per-cycle
/// `D = A·S^β` **with S in Pa**: returns `(A, β) = (a^(1/b), −1/b)`.
/// (Multiply A by 10^(6β) for S in MPa.)
pub fn code_aster_from_shigley(a: f64, b: f64) -> Result<(f64, f64)> {
    check_positive("a", a, "Basquin coefficient a in Pa")?;
    if !(b.is_finite() && b < 0.0) {
        return Err(invalid("b", b, "Basquin exponent b must be negative"));
    }
    Ok((10f64.powf(a.log10() / b), -1.0 / b))
}

/// Surface condition for Shigley's Marin surface factor k_a = a·S_ut^b (S_ut in **MPa**,
/// Shigley 9th ed. Table 6-2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceFinish {
    /// Ground: a = 1.58, b = −0.085.
    Ground,
    /// Machined or cold-drawn: a = 4.51, b = −0.265.
    MachinedOrColdDrawn,
    /// Hot-rolled: a = 57.7, b = −0.718.
    HotRolled,
    /// As-forged: a = 272, b = −0.995.
    AsForged,
}

impl SurfaceFinish {
    /// (a, b) of k_a = a·S_ut\[MPa\]^b.
    pub fn constants(self) -> (f64, f64) {
        match self {
            SurfaceFinish::Ground => (1.58, -0.085),
            SurfaceFinish::MachinedOrColdDrawn => (4.51, -0.265),
            SurfaceFinish::HotRolled => (57.7, -0.718),
            SurfaceFinish::AsForged => (272.0, -0.995),
        }
    }

    /// k_a for `ultimate_strength` \[Pa\]; converted to MPa here because the table constants need
    /// MPa. Capped at 1 (a surface never improves on the polished specimen).
    pub fn factor(self, ultimate_strength: f64) -> f64 {
        let (a, b) = self.constants();
        (a * (ultimate_strength / 1e6).powf(b)).min(1.0)
    }
}

/// Marin size factor k_b.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SizeFactor {
    /// k_b = 1 (axial loading, or size effect ignored).
    None,
    /// Rotating round in bending or torsion, diameter \[m\]: k_b = 1.24 d^−0.107 for
    /// 2.79 ≤ d ≤ 51 mm, 1.51 d^−0.157 for 51 < d ≤ 254 mm (Shigley eq. 6-20).
    Rotating {
        /// Diameter \[m\].
        diameter: f64,
    },
    /// Non-rotating round: eq. 6-20 at the effective diameter d_e = 0.37 d (eq. 6-24).
    NonRotating {
        /// Diameter \[m\].
        diameter: f64,
    },
    /// A k_b computed elsewhere.
    Explicit {
        /// The factor (0, 1].
        k_b: f64,
    },
}

impl SizeFactor {
    /// The factor k_b.
    ///
    /// # Errors
    /// A diameter outside 2.79–254 mm (eq. 6-20 is not defined there: give `Explicit`).
    pub fn factor(self) -> Result<f64> {
        let from_d = |d_mm: f64| {
            if !(2.79..=254.0).contains(&d_mm) {
                return Err(invalid(
                    "diameter",
                    d_mm / 1e3,
                    "Shigley eq. 6-20 holds for 2.79–254 mm (give the diameter in metres, or use SizeFactor::Explicit)",
                ));
            }
            Ok(if d_mm <= 51.0 { 1.24 * d_mm.powf(-0.107) } else { 1.51 * d_mm.powf(-0.157) })
        };
        match self {
            SizeFactor::None => Ok(1.0),
            SizeFactor::Rotating { diameter } => from_d(diameter * 1e3),
            SizeFactor::NonRotating { diameter } => from_d(0.37 * diameter * 1e3),
            SizeFactor::Explicit { k_b } => {
                if k_b.is_finite() && k_b > 0.0 && k_b <= 1.5 {
                    Ok(k_b)
                } else {
                    Err(invalid("k_b", k_b, "an explicit size factor must be in (0, 1.5]"))
                }
            }
        }
    }
}

/// Marin factors of Shigley eq. 6-18: S_e = k_a k_b k_c k_d k_e k_f S_e'.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarinFactors {
    /// Surface condition (k_a).
    pub surface: SurfaceFinish,
    /// Size (k_b).
    pub size: SizeFactor,
    /// Load factor k_c (1 bending, 0.85 axial, 0.59 torsion).
    pub load: f64,
    /// Temperature factor k_d.
    pub temperature: f64,
    /// Reliability factor k_e (1 for 50 %, 0.814 for 99 %).
    pub reliability: f64,
    /// Miscellaneous-effects factor k_f.
    pub miscellaneous: f64,
}

impl MarinFactors {
    /// Given surface, all other factors 1.
    pub fn surface_only(surface: SurfaceFinish) -> Self {
        MarinFactors {
            surface,
            size: SizeFactor::None,
            load: 1.0,
            temperature: 1.0,
            reliability: 1.0,
            miscellaneous: 1.0,
        }
    }
}

/// Shigley's endurance limit \[Pa\]: S_e' = 0.5 S_ut for S_ut ≤ 1400 MPa, else 700 MPa, times the
/// Marin factors. `ultimate_strength` in Pa.
pub fn shigley_endurance_limit(ultimate_strength: f64, marin: &MarinFactors) -> Result<f64> {
    check_positive("ultimate_strength", ultimate_strength, "S_ut in Pa (e.g. 460e6)")?;
    for (name, v) in [
        ("load", marin.load),
        ("temperature", marin.temperature),
        ("reliability", marin.reliability),
        ("miscellaneous", marin.miscellaneous),
    ] {
        check_positive(name, v, "Marin factors are positive, usually ≤ 1")?;
    }
    let se_prime = if ultimate_strength <= 1400e6 { 0.5 * ultimate_strength } else { 700e6 };
    let ka = marin.surface.factor(ultimate_strength);
    let kb = marin.size.factor()?;
    Ok(ka * kb * marin.load * marin.temperature * marin.reliability * marin.miscellaneous * se_prime)
}

/// Config-file description of an S–N curve; [`build`](Self::build) checks it and converts units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SnCurveSpec {
    /// Shigley-form Basquin `S = a·N^b`.
    Basquin {
        /// Coefficient a, in `unit` (default Pa).
        a: f64,
        /// Exponent b (< 0).
        b: f64,
        /// Amplitude or range.
        measure: StressMeasure,
        /// Unit of `a`. Default Pa.
        #[serde(default)]
        unit: StressUnit,
        /// Knee life in cycles; none = no knee.
        #[serde(default)]
        knee_cycles: Option<f64>,
        /// Rule below the knee (used only with `knee_cycles`).
        #[serde(default)]
        tail: TailRule,
    },
    /// Inverse power law `N = 1/(ε·S^β)`.
    InversePower {
        /// ε, in 1/unit^β.
        epsilon: f64,
        /// β (> 0).
        beta: f64,
        /// Amplitude or range.
        measure: StressMeasure,
        /// Unit of S in the formula (required: ε depends on it).
        unit: StressUnit,
        /// Knee life in cycles; none = no knee.
        #[serde(default)]
        knee_cycles: Option<f64>,
        /// Rule below the knee (used only with `knee_cycles`).
        #[serde(default)]
        tail: TailRule,
    },
    /// `N·S^m = K`.
    Nsmk {
        /// Inverse slope m (> 0).
        m: f64,
        /// K, in unit^m.
        k: f64,
        /// Amplitude or range.
        measure: StressMeasure,
        /// Unit of S in the formula (required: K depends on it).
        unit: StressUnit,
        /// Knee life in cycles; none = no knee.
        #[serde(default)]
        knee_cycles: Option<f64>,
        /// Rule below the knee (used only with `knee_cycles`).
        #[serde(default)]
        tail: TailRule,
    },
    /// Code_Aster `D = A·S_alt^β`, S_alt in MPa.
    CodeAster {
        /// A_BASQUIN [MPa^-β].
        a_basquin: f64,
        /// BETA_BASQUIN.
        beta_basquin: f64,
    },
    /// Shigley from S_ut and Marin factors.
    Shigley {
        /// S_ut \[Pa\].
        ultimate_strength: f64,
        /// Fatigue strength fraction f at 10³ cycles.
        f: f64,
        /// Marin factors.
        marin: MarinFactors,
    },
    /// DNV-RP-C203 curve in air.
    Dnv {
        /// Which curve.
        curve: DnvCurve,
    },
    /// Point table, log–log interpolation.
    Table {
        /// Amplitude or range.
        measure: StressMeasure,
        /// Points (stress in Pa).
        points: Vec<SnPoint>,
        /// Rule below the last point.
        #[serde(default)]
        tail: TailRule,
    },
}

impl SnCurveSpec {
    /// Checks the spec and builds the canonical curve.
    pub fn build(&self) -> Result<SnCurve> {
        match self {
            SnCurveSpec::Basquin { a, b, measure, unit, knee_cycles, tail } => {
                with_knee(SnCurve::basquin(unit.to_pa(*a), *b, *measure)?, *knee_cycles, *tail)
            }
            SnCurveSpec::InversePower { epsilon, beta, measure, unit, knee_cycles, tail } => {
                with_knee(SnCurve::inverse_power(*epsilon, *beta, *measure, *unit)?, *knee_cycles, *tail)
            }
            SnCurveSpec::Nsmk { m, k, measure, unit, knee_cycles, tail } => {
                with_knee(SnCurve::nsmk(*m, *k, *measure, *unit)?, *knee_cycles, *tail)
            }
            SnCurveSpec::CodeAster { a_basquin, beta_basquin } => {
                SnCurve::code_aster_basquin(*a_basquin, *beta_basquin)
            }
            SnCurveSpec::Shigley { ultimate_strength, f, marin } => {
                let se = shigley_endurance_limit(*ultimate_strength, marin)?;
                SnCurve::shigley(*ultimate_strength, se, *f)
            }
            SnCurveSpec::Dnv { curve } => Ok(SnCurve::dnv(*curve)),
            SnCurveSpec::Table { measure, points, tail } => SnCurve::table(*measure, points, *tail),
        }
    }
}

fn with_knee(c: SnCurve, knee_cycles: Option<f64>, tail: TailRule) -> Result<SnCurve> {
    match knee_cycles {
        Some(n) => c.with_knee_cycles(n, tail),
        None => Ok(c),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const KPSI: f64 = 6.894_757_293e6;

    #[test]
    fn shigley_p324_example() {
        let c = SnCurve::shigley(80.0 * KPSI, 40.0 * KPSI, 0.9).unwrap();
        // a = 129.6 kpsi, b = −0.085091: check through two points on the curve.
        assert_relative_eq!(c.amplitude_at(1.0) / KPSI, 129.6, max_relative = 1e-9);
        let b = (c.amplitude_at(1e6).log10() - c.amplitude_at(1.0).log10()) / 6.0;
        assert_relative_eq!(b, -0.085091, max_relative = 1e-5);
        assert_relative_eq!(c.cycles_to_failure(60.0 * KPSI), 8520.0, max_relative = 0.005);
        assert_eq!(c.cycles_to_failure(39.0 * KPSI), f64::INFINITY);
    }

    #[test]
    fn code_aster_szlz101a() {
        let c = SnCurve::code_aster_basquin(1.001730939e-14, 4.065).unwrap();
        // One 0 → 1000 → 0 MPa cycle: S_alt = 500 MPa.
        let d = 1.0 / c.cycles_to_failure(500e6);
        assert_relative_eq!(d, 9.3770051607256e-4, max_relative = 1e-11);
    }

    #[test]
    fn thesis_appendix_b_pair_converted() {
        let (a, beta) = code_aster_from_shigley(1.457e9, -0.085).unwrap();
        assert_relative_eq!(beta, 11.7647, max_relative = 1e-5);
        assert_relative_eq!(a, 1.5653e-108, max_relative = 1e-3);
        // Same curve both ways.
        let shig = SnCurve::basquin(1.457e9, -0.085, StressMeasure::Amplitude).unwrap();
        let ca = SnCurve::code_aster_basquin(a * 10f64.powf(6.0 * beta), beta).unwrap();
        assert_relative_eq!(shig.cycles_to_failure(300e6), ca.cycles_to_failure(300e6), max_relative = 1e-9);
    }

    #[test]
    fn three_forms_of_one_curve_give_the_same_life() {
        // One curve, S = a·N^b with a = 910.2 MPa, b = −0.1141, amplitude. By hand:
        //   N = (S/a)^(1/b) = a^(−1/b)·S^(1/b); with m = −1/b = 8.76424...: N·S^m = a^m = K,
        //   and N = 1/(ε·S^β) with β = m, ε = 1/K = a^(−m).
        // In MPa: K = 910.2^m; in Pa: K_Pa = (910.2e6)^m = K·10^(6m).
        // As a range curve (S_r = 2·S_a): N·(S_r/2)^m = K ⇒ N·S_r^m = 2^m·K.
        let (a_mpa, b) = (910.2f64, -0.1141f64);
        let m = -1.0 / b;
        let k_mpa = a_mpa.powf(m);
        let basquin = SnCurve::basquin(a_mpa * 1e6, b, StressMeasure::Amplitude).unwrap();
        let nsmk = SnCurve::nsmk(m, k_mpa, StressMeasure::Amplitude, StressUnit::MPa).unwrap();
        let nsmk_pa = SnCurve::nsmk(m, k_mpa * 10f64.powf(6.0 * m), StressMeasure::Amplitude, StressUnit::Pa).unwrap();
        let inv = SnCurve::inverse_power(1.0 / k_mpa, m, StressMeasure::Amplitude, StressUnit::MPa).unwrap();
        let range = SnCurve::nsmk(m, 2f64.powf(m) * k_mpa, StressMeasure::Range, StressUnit::MPa).unwrap();
        for sa in [150e6, 300e6, 600e6] {
            // Direct formula in MPa, independent of the library's log form.
            let n = (sa / 1e6 / a_mpa).powf(1.0 / b);
            for c in [&basquin, &nsmk, &nsmk_pa, &inv, &range] {
                assert_relative_eq!(c.cycles_to_failure(sa), n, max_relative = 1e-10);
            }
        }
        // Code_Aster's form is the inverse power law in MPa on amplitudes.
        let ca = SnCurve::code_aster_basquin(1.001730939e-14, 4.065).unwrap();
        let ip = SnCurve::inverse_power(1.001730939e-14, 4.065, StressMeasure::Amplitude, StressUnit::MPa).unwrap();
        assert_relative_eq!(ca.cycles_to_failure(500e6), ip.cycles_to_failure(500e6), max_relative = 1e-12);
    }

    #[test]
    fn dnv_d_as_nsmk_range_in_mpa() {
        // DNV-RP-C203 D above the knee: log N = 12.164 − 3 log Δσ[MPa], i.e. N·Δσ^3 = 10^12.164.
        let c = SnCurve::nsmk(3.0, 10f64.powf(12.164), StressMeasure::Range, StressUnit::MPa).unwrap();
        assert_relative_eq!(c.cycles_at(100e6), 10f64.powf(12.164) / 1e6, max_relative = 1e-12);
        assert_relative_eq!(c.cycles_at(100e6), SnCurve::dnv(DnvCurve::D).cycles_at(100e6), max_relative = 1e-12);
        // A knee at 1e7 with cut-off: no damage below Δσ = (10^12.164/1e7)^(1/3) = 52.64 MPa.
        let k = c.with_knee_cycles(1e7, TailRule::Cutoff).unwrap();
        assert!(k.has_endurance_limit());
        assert_relative_eq!(k.knee_stress() / 1e6, (10f64.powf(12.164) / 1e7).powf(1.0 / 3.0), max_relative = 1e-12);
        assert_eq!(k.cycles_at(50e6), f64::INFINITY);
    }

    #[test]
    fn invalid_forms() {
        assert!(matches!(
            SnCurve::nsmk(0.0, 1e12, StressMeasure::Range, StressUnit::MPa),
            Err(FatigueError::InvalidParameter { name: "m", .. })
        ));
        assert!(matches!(
            SnCurve::nsmk(3.0, -1.0, StressMeasure::Range, StressUnit::MPa),
            Err(FatigueError::InvalidParameter { name: "K", .. })
        ));
        assert!(matches!(
            SnCurve::inverse_power(1e-12, f64::NAN, StressMeasure::Range, StressUnit::MPa),
            Err(FatigueError::InvalidParameter { name: "beta", .. })
        ));
        assert!(!SnCurve::basquin(1e9, -0.1, StressMeasure::Amplitude).unwrap().has_endurance_limit());
    }

    /// DNV-RP-C203 (2016) Table 2-1, S–N curves in air, typed from the standard (not from
    /// [`DnvCurve::constants`]): (curve, m1, log a1 for N ≤ 1e7, log a2 for N > 1e7 with m2 = 5,
    /// fatigue limit Δσ at 1e7 cycles in MPa). The same values appear unchanged in the 2011, 2014,
    /// 2016 and 2019 editions.
    const DNV_C203_TABLE_2_1: [(DnvCurve, f64, f64, f64, f64); 4] = [
        (DnvCurve::B1, 4.0, 15.117, 17.146, 106.97),
        (DnvCurve::D, 3.0, 12.164, 15.606, 52.63),
        (DnvCurve::F1, 3.0, 11.699, 14.832, 36.84),
        (DnvCurve::W3, 3.0, 10.970, 13.617, 21.05),
    ];

    #[test]
    fn dnv_table_values() {
        for (curve, m1, la1, la2, limit) in DNV_C203_TABLE_2_1 {
            let c = SnCurve::dnv(curve);
            assert_eq!(c.measure(), StressMeasure::Range);
            // The knee is where the a1 line reaches 1e7 cycles: Δσ = 10^((log a1 − 7)/m1). The
            // standard's tabulated limit rounds between the a1 and a2 lines (D: 52.64 vs 52.63 MPa),
            // so 5e-4 covers the table's last digit and nothing more.
            assert_relative_eq!(c.knee_stress() / 1e6, limit, max_relative = 5e-4);
            // Above the knee: log N = log a1 − m1 log Δσ[MPa], two points to pin slope and intercept.
            for s_mpa in [150.0f64, 300.0] {
                assert_relative_eq!(c.cycles_at(s_mpa * 1e6).log10(), la1 - m1 * s_mpa.log10(), epsilon = 1e-10);
            }
            // Below: log a2 with m2 = 5 (range 10 MPa = amplitude 5 MPa: the measure is the range).
            assert_relative_eq!(c.cycles_to_failure(5e6).log10(), la2 - 5.0 * 10f64.log10(), epsilon = 1e-10);
            assert_relative_eq!(c.cycles_at(15e6).log10(), la2 - 5.0 * 15f64.log10(), epsilon = 1e-10);
            // The tabulated limit gives 1e7 cycles on either line within the table's rounding.
            assert_relative_eq!(c.cycles_at(limit * 1e6).log10(), 7.0, epsilon = 2e-3);
        }
    }

    #[test]
    fn table_log_interpolation_and_tails() {
        let pts = [SnPoint { stress: 540e6, cycles: 1e3 }, SnPoint { stress: 690e6, cycles: 500.0 }];
        let c = SnCurve::table(StressMeasure::Amplitude, &pts, TailRule::Cutoff).unwrap();
        assert_relative_eq!(c.cycles_at(690e6), 500.0, max_relative = 1e-12);
        assert_relative_eq!(c.cycles_at(540e6), 1000.0, max_relative = 1e-12);
        let mid = (540e6f64 * 690e6).sqrt();
        assert_relative_eq!(c.cycles_at(mid), (500.0f64 * 1000.0).sqrt(), max_relative = 1e-12);
        assert_eq!(c.cycles_at(500e6), f64::INFINITY);
        let m = (1000f64 / 500.0).log10() / (690f64 / 540.0).log10();
        let e = c.clone().with_tail(TailRule::Extrapolate);
        assert_relative_eq!(e.cycles_at(270e6), 1000.0 * 2f64.powf(m), max_relative = 1e-10);
        let h = c.with_tail(TailRule::Haibach);
        assert_relative_eq!(h.cycles_at(270e6), 1000.0 * 2f64.powf(2.0 * m - 1.0), max_relative = 1e-10);
    }

    #[test]
    fn invalid_params() {
        assert!(matches!(
            SnCurve::basquin(-1.0, -0.1, StressMeasure::Amplitude),
            Err(FatigueError::InvalidParameter { name: "a", .. })
        ));
        assert!(matches!(
            SnCurve::basquin(1e9, 0.1, StressMeasure::Amplitude),
            Err(FatigueError::InvalidParameter { name: "b", .. })
        ));
        assert!(matches!(
            SnCurve::code_aster_basquin(1e-14, f64::NAN),
            Err(FatigueError::InvalidParameter { name: "BETA_BASQUIN", .. })
        ));
        assert!(SnCurve::shigley(460e6, 500e6, 0.9).is_err());
        assert!(
            SnCurve::table(StressMeasure::Amplitude, &[SnPoint { stress: 1.0, cycles: 1.0 }], TailRule::Cutoff)
                .is_err()
        );
        let dup = [SnPoint { stress: 2.0, cycles: 1.0 }, SnPoint { stress: 1.0, cycles: 1.0 }];
        assert!(SnCurve::table(StressMeasure::Amplitude, &dup, TailRule::Cutoff).is_err());
        assert!(SizeFactor::Rotating { diameter: 88.9 }.factor().is_err(), "diameter given in mm must be rejected");
    }

    #[test]
    fn marin_units_and_cap() {
        // Shigley: ground, S_ut = 460 MPa → k_a ≈ 0.938 (S_ut in MPa), not 0.29 (Pa).
        assert_relative_eq!(SurfaceFinish::Ground.factor(460e6), 1.58 * 460f64.powf(-0.085), max_relative = 1e-12);
        assert_relative_eq!(
            SurfaceFinish::MachinedOrColdDrawn.factor(520e6),
            4.51 * 520f64.powf(-0.265),
            max_relative = 1e-12
        );
        assert_eq!(SurfaceFinish::Ground.factor(10e6), 1.0);
        let se = shigley_endurance_limit(2000e6, &MarinFactors::surface_only(SurfaceFinish::Ground)).unwrap();
        assert_relative_eq!(se, 700e6 * SurfaceFinish::Ground.factor(2000e6), max_relative = 1e-12);
        let kb = SizeFactor::Rotating { diameter: 0.0889 }.factor().unwrap();
        assert_relative_eq!(kb, 1.51 * 88.9f64.powf(-0.157), max_relative = 1e-12);
        let kb = SizeFactor::NonRotating { diameter: 0.0889 }.factor().unwrap();
        assert_relative_eq!(kb, 1.24 * (0.37f64 * 88.9).powf(-0.107), max_relative = 1e-12);
    }
}
