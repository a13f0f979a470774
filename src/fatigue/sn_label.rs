//! Curve naming: the short description of an S–N curve written in the `sn_curve` columns of
//! `run_damage`, `damage_rates` and the settings datasets.

use super::{SnCurve, SnCurveSpec, significant};

/// A short description of the curve built from `spec`: its source form and key numbers, what
/// its stress axis means, its knee and its tail rule, e.g.
/// `nsmk(m=3, K=1e12, S in MPa) range, tail cutoff`.
pub fn sn_label(spec: &SnCurveSpec, curve: &SnCurve) -> String {
    let tail = curve.tail().name();
    let knee = curve.knee_stress();
    let knee = if knee > 0.0 { format!(", knee {}", label_stress(knee)) } else { String::new() };
    let form = match spec {
        SnCurveSpec::Basquin { a, b, unit, .. } => format!("basquin(a={}, b={b})", label_stress(unit.to_pa(*a))),
        SnCurveSpec::InversePower { epsilon, beta, unit, .. } => {
            format!("inverse_power(epsilon={epsilon:e}, beta={beta}, S in {unit})")
        }
        SnCurveSpec::Nsmk { m, k, unit, .. } => format!("nsmk(m={m}, K={k:e}, S in {unit})"),
        SnCurveSpec::CodeAster { a_basquin, beta_basquin } => {
            format!("code_aster(A={a_basquin:e}, beta={beta_basquin})")
        }
        SnCurveSpec::Shigley { ultimate_strength, f, .. } => {
            format!("shigley(S_ut={:.0} MPa, f={f})", ultimate_strength / 1e6)
        }
        SnCurveSpec::Dnv { curve } => format!("dnv({curve:?})"),
        SnCurveSpec::Table { points, .. } => format!("table({} points)", points.len()),
    };
    let measure = curve.measure().name();
    format!("{form} {measure}{knee}, tail {tail}")
}

/// A stress in an S–N label: MPa with one decimal from 1 MPa up (the format of every existing
/// label), else four significant digits in Pa, so small curves do not print as `0.0 MPa`.
fn label_stress(pa: f64) -> String {
    if pa.abs() >= 1e6 { format!("{:.1} MPa", pa / 1e6) } else { format!("{} Pa", significant(pa, 4)) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::{StressMeasure, StressUnit, TailRule};

    fn label(spec: SnCurveSpec) -> String {
        let curve = spec.build().unwrap();
        sn_label(&spec, &curve)
    }

    #[test]
    fn power_law_without_knee() {
        // The label shown for this curve in docs/stages/fatigue.md (user_settings.sn_curve, a
        // curve from flags with the default tail). Without a knee the curve is one power law at
        // every stress, so the tail in effect is `extrapolate` whatever the spec's `tail` says.
        let spec = SnCurveSpec::Nsmk {
            m: 3.0,
            k: 1e12,
            measure: StressMeasure::Range,
            unit: StressUnit::MPa,
            knee_cycles: None,
            tail: TailRule::Cutoff,
        };
        assert_eq!(label(spec), "nsmk(m=3, K=1e12, S in MPa) range, tail extrapolate");
    }

    #[test]
    fn basquin_with_knee_in_mpa() {
        // S = a·N^b: the knee at 10⁶ cycles is 1000 MPa·(10⁶)^−0.1 = 1000·10^−0.6 = 251.19 MPa.
        let spec = SnCurveSpec::Basquin {
            a: 1000.0,
            b: -0.1,
            measure: StressMeasure::Amplitude,
            unit: StressUnit::MPa,
            knee_cycles: Some(1e6),
            tail: TailRule::Cutoff,
        };
        assert_eq!(label(spec), "basquin(a=1000.0 MPa, b=-0.1) amplitude, knee 251.2 MPa, tail cutoff");
    }

    #[test]
    fn stresses_below_one_mpa_are_in_pa() {
        // a = 500 Pa prints with four significant digits in Pa, not as "0.0 MPa"; no knee, so the
        // tail is `extrapolate` (see above).
        let spec = SnCurveSpec::Basquin {
            a: 500.0,
            b: -0.1,
            measure: StressMeasure::Amplitude,
            unit: StressUnit::Pa,
            knee_cycles: None,
            tail: TailRule::Cutoff,
        };
        assert_eq!(label(spec), "basquin(a=500.0 Pa, b=-0.1) amplitude, tail extrapolate");
    }
}
