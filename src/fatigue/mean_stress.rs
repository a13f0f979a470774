//! Mean-stress correction: equivalent fully reversed amplitude of a cycle.

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result, check_positive};

/// Mean-stress correction rule. Strengths are in Pa.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeanStressMethod {
    /// No correction: σ_ar = σ_a.
    #[default]
    None,
    /// Goodman: σ_ar = σ_a / (1 − σ_m/S_ut).
    Goodman {
        /// Ultimate tensile strength S_ut \[Pa\].
        ultimate_strength: f64,
    },
    /// Gerber: σ_ar = σ_a / (1 − (σ_m/S_ut)²).
    Gerber {
        /// Ultimate tensile strength S_ut \[Pa\].
        ultimate_strength: f64,
    },
    /// Soderberg: σ_ar = σ_a / (1 − σ_m/S_y).
    Soderberg {
        /// Yield strength S_y \[Pa\].
        yield_strength: f64,
    },
    /// Smith–Watson–Topper: σ_ar = √(σ_max·σ_a) with σ_max = σ_m + σ_a; 0 when σ_max ≤ 0 (a cycle
    /// that never goes into tension does no SWT damage).
    Swt,
}

/// What to do with a compressive (negative) mean stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompressiveMean {
    /// Treat σ_m < 0 as σ_m = 0: no credit for compression (Shigley's recommendation; conservative).
    #[default]
    NoCredit,
    /// Apply the formula as written: Goodman/Soderberg/SWT then reduce σ_ar, Gerber penalises
    /// compression exactly like tension (its parabola is symmetric).
    Formula,
}

impl CompressiveMean {
    /// The snake_case name (`no_credit`, `formula`), as in the settings datasets.
    pub fn name(self) -> &'static str {
        match self {
            CompressiveMean::NoCredit => "no_credit",
            CompressiveMean::Formula => "formula",
        }
    }
}

/// A mean-stress correction with its compressive-mean policy.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanStress {
    /// The correction rule.
    pub method: MeanStressMethod,
    /// Compressive-mean policy. Default [`CompressiveMean::NoCredit`].
    #[serde(default)]
    pub compressive_mean: CompressiveMean,
}

impl MeanStress {
    /// Correction with the default compressive policy (no credit).
    pub fn new(method: MeanStressMethod) -> Self {
        MeanStress { method, compressive_mean: CompressiveMean::NoCredit }
    }

    /// Same correction with the formula applied to compressive means too (Code_Aster behaviour).
    pub fn with_compressive_mean(self, compressive_mean: CompressiveMean) -> Self {
        MeanStress { compressive_mean, ..self }
    }

    /// Checks the strengths are finite and positive.
    pub fn check(&self) -> Result<()> {
        const HINT: &str = "give a finite, positive strength in Pa (e.g. 460e6 for 460 MPa)";
        match self.method {
            MeanStressMethod::Goodman { ultimate_strength } | MeanStressMethod::Gerber { ultimate_strength } => {
                check_positive("ultimate_strength", ultimate_strength, HINT)
            }
            MeanStressMethod::Soderberg { yield_strength } => check_positive("yield_strength", yield_strength, HINT),
            MeanStressMethod::None | MeanStressMethod::Swt => Ok(()),
        }
    }

    /// Equivalent fully reversed amplitude \[Pa\] of a cycle with amplitude `amplitude` \[Pa\] (≥ 0) and
    /// mean `mean` \[Pa\].
    ///
    /// # Errors
    /// [`FatigueError::MeanStressAtStrength`] when the (policy-adjusted) mean reaches the strength
    /// of a Goodman/Gerber/Soderberg correction (|σ_m| for Gerber with the `Formula` policy):
    /// the cycle would fail statically, and an infinite amplitude would silently turn into
    /// infinite damage, so the caller has to decide.
    #[inline]
    pub fn equivalent_amplitude(&self, amplitude: f64, mean: f64) -> Result<f64> {
        let m = match self.compressive_mean {
            CompressiveMean::NoCredit => mean.max(0.0),
            CompressiveMean::Formula => mean,
        };
        let at_strength = |method, limit_name, limit_pa| FatigueError::MeanStressAtStrength {
            method,
            mean_pa: mean,
            limit_name,
            limit_pa,
        };
        match self.method {
            MeanStressMethod::None => Ok(amplitude),
            MeanStressMethod::Goodman { ultimate_strength: su } => {
                let d = 1.0 - m / su;
                if d <= 0.0 {
                    return Err(at_strength("Goodman", "ultimate strength S_ut", su));
                }
                Ok(amplitude / d)
            }
            MeanStressMethod::Gerber { ultimate_strength: su } => {
                let d = 1.0 - (m / su) * (m / su);
                if d <= 0.0 {
                    return Err(at_strength("Gerber", "ultimate strength S_ut", su));
                }
                Ok(amplitude / d)
            }
            MeanStressMethod::Soderberg { yield_strength: sy } => {
                let d = 1.0 - m / sy;
                if d <= 0.0 {
                    return Err(at_strength("Soderberg", "yield strength S_y", sy));
                }
                Ok(amplitude / d)
            }
            MeanStressMethod::Swt => {
                let smax = m + amplitude;
                Ok(if smax > 0.0 { (smax * amplitude).sqrt() } else { 0.0 })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const SU: f64 = 850e6;

    #[test]
    fn formulas() {
        let g = MeanStress::new(MeanStressMethod::Goodman { ultimate_strength: SU });
        assert_relative_eq!(g.equivalent_amplitude(550e6, 50e6).unwrap(), 550e6 / (1.0 - 50.0 / 850.0));
        let ge = MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: SU });
        assert_relative_eq!(ge.equivalent_amplitude(550e6, 50e6).unwrap(), 550e6 / (1.0 - (50.0f64 / 850.0).powi(2)));
        let s = MeanStress::new(MeanStressMethod::Soderberg { yield_strength: 400e6 });
        assert_relative_eq!(s.equivalent_amplitude(100e6, 200e6).unwrap(), 200e6);
        let swt = MeanStress::new(MeanStressMethod::Swt);
        assert_relative_eq!(swt.equivalent_amplitude(100e6, 0.0).unwrap(), 100e6);
        assert_relative_eq!(swt.equivalent_amplitude(100e6, 300e6).unwrap(), 200e6);
        assert_eq!(MeanStress::default().equivalent_amplitude(7.0, 1e9).unwrap(), 7.0);
    }

    #[test]
    fn compressive_mean_policy() {
        let g = MeanStress::new(MeanStressMethod::Goodman { ultimate_strength: SU });
        assert_eq!(g.equivalent_amplitude(100e6, -200e6).unwrap(), 100e6);
        let gf = g.with_compressive_mean(CompressiveMean::Formula);
        assert!(gf.equivalent_amplitude(100e6, -200e6).unwrap() < 100e6);
        let ger = MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: SU })
            .with_compressive_mean(CompressiveMean::Formula);
        assert!(ger.equivalent_amplitude(100e6, -200e6).unwrap() > 100e6);
        let swt = MeanStress::new(MeanStressMethod::Swt).with_compressive_mean(CompressiveMean::Formula);
        assert_eq!(swt.equivalent_amplitude(100e6, -200e6).unwrap(), 0.0);
    }

    #[test]
    fn mean_at_or_above_strength_is_an_error() {
        for m in [
            MeanStressMethod::Goodman { ultimate_strength: SU },
            MeanStressMethod::Gerber { ultimate_strength: SU },
            MeanStressMethod::Soderberg { yield_strength: SU },
        ] {
            let err = MeanStress::new(m).equivalent_amplitude(1e6, SU).unwrap_err();
            assert!(matches!(err, FatigueError::MeanStressAtStrength { .. }), "{err}");
            assert!(err.to_string().contains("static failure"));
        }
    }

    #[test]
    fn invalid_strength() {
        let m = MeanStress::new(MeanStressMethod::Goodman { ultimate_strength: -1.0 });
        assert!(matches!(m.check(), Err(FatigueError::InvalidParameter { name: "ultimate_strength", .. })));
    }
}
