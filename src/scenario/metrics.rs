//! Severity metrics computed from downhole-truth slices (bit speed, WOB, lateral displacement, contact).
//!
//! All functions are pure and assume uniformly sampled input where a sample interval is needed.

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_finite_slice, require_len, require_positive, require_same_len};

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

fn min_max(xs: &[f64]) -> (f64, f64) {
    xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// Stick-slip index SSI = (ω_max − ω_min)/(2 ω_mean) of the bit speed over the window (REFERENCE P9).
///
/// `bit_speed`: bit angular speed samples (rad/s). For a sine ω̄ + A sin(·) it equals A/ω̄; SSI ≥ 1
/// means the bit (nearly) stops. Errors if the slice is empty, non-finite, or its mean is not > 0
/// (the index is undefined for a bit that does not rotate forward on average).
pub fn stick_slip_index(bit_speed: &[f64]) -> Result<f64> {
    require_len("bit_speed", bit_speed.len(), 1)?;
    require_finite_slice("bit_speed", bit_speed)?;
    let m = mean(bit_speed);
    if m <= 0.0 {
        return Err(ScenarioError::InvalidParameter {
            name: "bit_speed (mean)".into(),
            value: m,
            reason: "SSI needs a positive mean bit speed; check the sign convention or the window".into(),
        });
    }
    let (lo, hi) = min_max(bit_speed);
    Ok((hi - lo) / (2.0 * m))
}

/// Fraction (0–1) of samples with |ω| < `stick_speed` (rad/s): the time share the bit is stuck.
///
/// A regularised friction law never reaches exactly zero speed, hence the threshold; a few percent of
/// the mean speed is a sensible choice.
pub fn sticking_fraction(bit_speed: &[f64], stick_speed: f64) -> Result<f64> {
    require_len("bit_speed", bit_speed.len(), 1)?;
    require_finite_slice("bit_speed", bit_speed)?;
    require_positive("stick_speed", stick_speed)?;
    let n = bit_speed.iter().filter(|w| w.abs() < stick_speed).count();
    Ok(n as f64 / bit_speed.len() as f64)
}

/// WOB fluctuation index (W_max − W_min)/(2 W_mean) (dimensionless), the axial analogue of SSI.
///
/// `wob`: weight-on-bit samples (N, compression positive). 1 means the WOB swings to zero. Errors if the
/// mean WOB is not > 0 (off-bottom).
pub fn wob_fluctuation(wob: &[f64]) -> Result<f64> {
    require_len("wob", wob.len(), 1)?;
    require_finite_slice("wob", wob)?;
    let m = mean(wob);
    require_positive("wob (mean)", m)?;
    let (lo, hi) = min_max(wob);
    Ok((hi - lo) / (2.0 * m))
}

/// Coefficient of variation std/mean of the WOB (dimensionless, population std); less sensitive to
/// single impact spikes than [`wob_fluctuation`]. For a sine it is amplitude/(√2·mean).
pub fn wob_cv(wob: &[f64]) -> Result<f64> {
    require_len("wob", wob.len(), 1)?;
    require_finite_slice("wob", wob)?;
    let m = mean(wob);
    require_positive("wob (mean)", m)?;
    let var = wob.iter().map(|w| (w - m).powi(2)).sum::<f64>() / wob.len() as f64;
    Ok(var.sqrt() / m)
}

/// Fraction (0–1) of samples with WOB ≤ 0 (bit off bottom). `wob` in N.
pub fn lift_off_fraction(wob: &[f64]) -> Result<f64> {
    require_len("wob", wob.len(), 1)?;
    require_finite_slice("wob", wob)?;
    Ok(wob.iter().filter(|w| **w <= 0.0).count() as f64 / wob.len() as f64)
}

/// Fraction (0–1) of samples in wall contact.
pub fn contact_fraction(contact: &[bool]) -> Result<f64> {
    require_len("contact", contact.len(), 1)?;
    Ok(contact.iter().filter(|c| **c).count() as f64 / contact.len() as f64)
}

/// Contact events per second: rising edges of `contact` (a contact already present at the first
/// sample counts as one) divided by the window length `n·dt`. `dt`: sample interval (s).
pub fn contacts_per_second(contact: &[bool], dt: f64) -> Result<f64> {
    require_len("contact", contact.len(), 1)?;
    require_positive("dt", dt)?;
    let mut events = usize::from(contact[0]);
    events += contact.windows(2).filter(|w| !w[0] && w[1]).count();
    Ok(events as f64 / (contact.len() as f64 * dt))
}

/// Whirl direction relative to the spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WhirlDirection {
    /// Precession in the same sense as the spin.
    Forward,
    /// Precession opposite to the spin (rolling on the wall).
    Backward,
    /// No lateral motion large enough to tell.
    None,
}

/// Precession estimate from lateral displacement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Precession {
    /// Mean precession rate, signed so that positive = same sense as the spin (rad/s).
    pub rate: f64,
    /// Direction classification.
    pub direction: WhirlDirection,
    /// Fraction (0–1) of samples with radius ≥ `min_radius` that entered the mean.
    pub valid_fraction: f64,
}

/// Precession rate and direction from lateral displacement (x, y) of a section.
///
/// The instantaneous precession rate is φ̇ = (x ẏ − y ẋ)/r² (angular rate of the position vector);
/// its mean over samples with r ≥ `min_radius` (m) is multiplied by the sign of `mean_spin` (rad/s)
/// so forward whirl is positive. Both rates are right-handed about the same axis (+z of a right-handed
/// x, y, z frame; the mechanics' spin φ̇ uses that convention), so only their relative sign matters.
/// Velocities come from central differences with sample interval `dt` (s). Direction is `None` when
/// fewer than 10 % of samples pass the radius gate or |rate| < `min_rate` (rad/s); otherwise it is
/// Forward or Backward by the sign of `rate`. `min_radius` should exceed numerical noise (e.g. 10 % of
/// the radial clearance), since φ̇ is ill-defined near the centre.
pub fn precession(x: &[f64], y: &[f64], dt: f64, mean_spin: f64, min_radius: f64, min_rate: f64) -> Result<Precession> {
    require_same_len("x", x.len(), "y", y.len())?;
    require_len("x", x.len(), 3)?;
    require_finite_slice("x", x)?;
    require_finite_slice("y", y)?;
    require_positive("dt", dt)?;
    require_positive("min_radius", min_radius)?;
    if !(min_rate.is_finite() && min_rate >= 0.0) {
        return Err(ScenarioError::InvalidParameter {
            name: "min_rate".into(),
            value: min_rate,
            reason: "must be finite and >= 0".into(),
        });
    }
    let n = x.len();
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 1..n - 1 {
        let r2 = x[i] * x[i] + y[i] * y[i];
        if r2 < min_radius * min_radius {
            continue;
        }
        let xd = (x[i + 1] - x[i - 1]) / (2.0 * dt);
        let yd = (y[i + 1] - y[i - 1]) / (2.0 * dt);
        sum += (x[i] * yd - y[i] * xd) / r2;
        count += 1;
    }
    let valid_fraction = count as f64 / (n - 2) as f64;
    let sign = if mean_spin < 0.0 { -1.0 } else { 1.0 };
    let rate = if count > 0 { sign * sum / count as f64 } else { 0.0 };
    let direction = if valid_fraction < 0.1 || rate.abs() < min_rate {
        WhirlDirection::None
    } else if rate > 0.0 {
        WhirlDirection::Forward
    } else {
        WhirlDirection::Backward
    };
    Ok(Precession { rate, direction, valid_fraction })
}

/// Borrowed downhole-truth window, uniformly sampled.
#[derive(Debug, Clone, Copy)]
pub struct DownholeWindow<'a> {
    /// Sample interval (s).
    pub dt: f64,
    /// Bit angular speed (rad/s).
    pub bit_speed: &'a [f64],
    /// Weight on bit (N, compression positive).
    pub wob: &'a [f64],
    /// Lateral displacement x of the monitored section (m).
    pub lateral_x: &'a [f64],
    /// Lateral displacement y of the monitored section (m).
    pub lateral_y: &'a [f64],
    /// Wall contact flag of the monitored section.
    pub contact: &'a [bool],
    /// Radial clearance of the monitored section to the wall (m); `f64::INFINITY` without a wellbore.
    pub clearance: f64,
    /// Lateral shock of the monitored section (m/s², see [`lateral_shock_rms`]) measured at a rate that
    /// resolves wall impacts, which last a few milliseconds. `None` computes it from `lateral_x` and
    /// `lateral_y` at `dt`, which underestimates impacts when `dt` is coarser than about 1 ms.
    pub lateral_shock: Option<f64>,
}

/// Settings of [`SeverityMetrics::from_window`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricSettings {
    /// Speed below which the bit counts as stuck, as a fraction of |mean bit speed| (–). Default 0.05.
    pub stick_speed_fraction: f64,
    /// Minimum radius for precession estimates (m). Default 1e-4 (0.1 mm).
    pub min_radius: f64,
    /// Minimum |precession rate| to call a direction (rad/s). Default 0.1.
    pub min_precession_rate: f64,
}

impl Default for MetricSettings {
    fn default() -> Self {
        Self { stick_speed_fraction: 0.05, min_radius: 1e-4, min_precession_rate: 0.1 }
    }
}

/// All severity metrics of one window; the input of [`measure_label`](super::measure_label).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeverityMetrics {
    /// Stick-slip index (–).
    pub stick_slip_index: f64,
    /// Fraction of samples stuck (–).
    pub sticking_fraction: f64,
    /// WOB fluctuation index (max − min)/(2 mean) (–).
    pub wob_fluctuation: f64,
    /// WOB coefficient of variation std/mean (–).
    pub wob_cv: f64,
    /// Fraction of samples with WOB ≤ 0 (–).
    pub lift_off_fraction: f64,
    /// Fraction of samples in wall contact (–).
    pub contact_fraction: f64,
    /// Contact events per second (1/s).
    pub contacts_per_second: f64,
    /// Precession rate, positive = forward (rad/s).
    pub precession_rate: f64,
    /// Whirl direction.
    pub whirl_direction: WhirlDirection,
    /// Orbit ratio: 95th percentile of the radial displacement over the radial clearance, capped at 1 (–).
    pub orbit_ratio: f64,
    /// Lateral shock: RMS lateral acceleration of the monitored section (m/s²).
    pub lateral_shock_rms: f64,
    /// Whirl index: lateral shock over Ω²·clearance while the section touches the wall, else 0 (–).
    /// ≈ 1 for an orbit riding smoothly on the wall, 2–12 for forward whirl bouncing off it, above
    /// 12 for backward whirl. See [`whirl_index`].
    pub whirl_index: f64,
}

/// Lateral shock (m/s²): RMS of the magnitude of the lateral acceleration of a segment whose
/// lateral displacement (`x`, `y`, m) is sampled every `dt` s, from central second differences.
///
/// The downhole analogue of an MWD tool's lateral-shock RMS (there in g, here in m/s²). A steady
/// circular orbit of radius e precessing at Ω scores its centripetal Ω²e; wall impacts add short,
/// large accelerations, so the metric separates an orbit riding on the wall from one that bounces.
/// The differences need the sampling to resolve the contact dynamics (the simulator's dense
/// output, not the decimated downhole series). Fewer than three samples give an error.
pub fn lateral_shock_rms(x: &[f64], y: &[f64], dt: f64) -> Result<f64> {
    require_same_len("lateral_x", x.len(), "lateral_y", y.len())?;
    require_len("lateral_x", x.len(), 3)?;
    require_positive("dt", dt)?;
    let inv = 1.0 / (dt * dt);
    let (sum, n) = (1..x.len() - 1)
        .map(|i| {
            let ax = (x[i + 1] - 2.0 * x[i] + x[i - 1]) * inv;
            let ay = (y[i + 1] - 2.0 * y[i] + y[i - 1]) * inv;
            ax * ax + ay * ay
        })
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    Ok(if n == 0 { 0.0 } else { (sum / n as f64).sqrt() })
}

/// Contact fraction from which a backward precession counts as backward whirl (–); the default of
/// [`LabelThresholds::backward_whirl_contact`](super::LabelThresholds::backward_whirl_contact).
pub const BACKWARD_WHIRL_CONTACT: f64 = 0.2;

/// Whirl index (–): the lateral shock `lateral_shock_rms` (m/s²) over the centripetal acceleration
/// Ω²·c of an orbit on the wall, at spin rate `spin_rate` (rad/s) and radial clearance `clearance`
/// (m), and 0 when the section never touches the wall (`contact_fraction` = 0).
///
/// Whirl severity is graded by wall interaction, as the thesis grades its laboratory whirl ("the
/// number of well-bore interactions", §6.8): an orbit clear of the wall, or one riding smoothly on it,
/// leaves no trace at the surface and does little damage, while impacts send shocks up the string
/// and cycle the bending stress. Dividing by Ω²·c makes the index independent of the rig's scale: a
/// smooth forward orbit on the wall scores ≈ 1 on both the laboratory rig (6 mm clearance) and the
/// field BHA (25 mm), bouncing forward whirl 2–12, backward whirl 13–30. A stalled string in contact
/// scores +∞ for any shock; an infinite clearance (no wellbore) scores 0.
pub fn whirl_index(lateral_shock_rms: f64, spin_rate: f64, clearance: f64, contact_fraction: f64) -> f64 {
    // NaN-aware on purpose: a NaN clearance or contact fraction counts as "no wellbore interaction".
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(contact_fraction > 0.0) || !(clearance > 0.0) || clearance.is_infinite() {
        return 0.0;
    }
    let reference = spin_rate * spin_rate * clearance;
    if reference > 0.0 {
        lateral_shock_rms / reference
    } else if lateral_shock_rms > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// 95th percentile of the radial displacement √(x² + y²) over `clearance`, capped at 1 (–); 0 when the
/// clearance is infinite (no wellbore).
pub fn orbit_ratio(x: &[f64], y: &[f64], clearance: f64) -> Result<f64> {
    require_same_len("lateral_x", x.len(), "lateral_y", y.len())?;
    require_len("lateral_x", x.len(), 1)?;
    // NaN-aware on purpose: a NaN clearance (no wellbore) must take this branch too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(clearance > 0.0) || clearance.is_infinite() {
        return Ok(0.0);
    }
    let mut r: Vec<f64> = x.iter().zip(y).map(|(a, b)| a.hypot(*b)).filter(|v| v.is_finite()).collect();
    if r.is_empty() {
        return Ok(0.0);
    }
    let k = ((r.len() as f64 - 1.0) * 0.95).round() as usize;
    let (_, v, _) = r.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Ok((*v / clearance).min(1.0))
}

impl SeverityMetrics {
    /// Compute every metric of `w`. All slices must have the same length (≥ 3).
    ///
    /// A non-positive mean bit speed gives SSI = +∞ (the bit is stalled or backwards: worst case), and
    /// a non-positive mean WOB gives WOB fluctuation = +∞ (off bottom), rather than an error, so a
    /// pathological run still gets a label.
    pub fn from_window(w: &DownholeWindow<'_>, settings: &MetricSettings) -> Result<Self> {
        let n = w.bit_speed.len();
        require_len("bit_speed", n, 3)?;
        require_same_len("bit_speed", n, "wob", w.wob.len())?;
        require_same_len("bit_speed", n, "lateral_x", w.lateral_x.len())?;
        require_same_len("bit_speed", n, "lateral_y", w.lateral_y.len())?;
        require_same_len("bit_speed", n, "contact", w.contact.len())?;
        require_finite_slice("bit_speed", w.bit_speed)?;
        require_finite_slice("wob", w.wob)?;
        let mean_spin = mean(w.bit_speed);
        let ssi = if mean_spin > 0.0 { stick_slip_index(w.bit_speed)? } else { f64::INFINITY };
        let stick_speed = (settings.stick_speed_fraction * mean_spin.abs()).max(f64::MIN_POSITIVE);
        let bb = if mean(w.wob) > 0.0 { wob_fluctuation(w.wob)? } else { f64::INFINITY };
        let cv = if mean(w.wob) > 0.0 { wob_cv(w.wob)? } else { f64::INFINITY };
        let p =
            precession(w.lateral_x, w.lateral_y, w.dt, mean_spin, settings.min_radius, settings.min_precession_rate)?;
        let contact = contact_fraction(w.contact)?;
        let orbit = orbit_ratio(w.lateral_x, w.lateral_y, w.clearance)?;
        let shock = match w.lateral_shock {
            Some(a) => a,
            None => lateral_shock_rms(w.lateral_x, w.lateral_y, w.dt)?,
        };
        Ok(Self {
            orbit_ratio: orbit,
            lateral_shock_rms: shock,
            whirl_index: whirl_index(shock, mean_spin.abs(), w.clearance, contact),
            stick_slip_index: ssi,
            sticking_fraction: sticking_fraction(w.bit_speed, stick_speed)?,
            wob_fluctuation: bb,
            wob_cv: cv,
            lift_off_fraction: lift_off_fraction(w.wob)?,
            contact_fraction: contact,
            contacts_per_second: contacts_per_second(w.contact, w.dt)?,
            precession_rate: p.rate,
            whirl_direction: p.direction,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    fn sine(mean: f64, amp: f64, n: usize) -> Vec<f64> {
        // Whole number of periods sampled so max/min hit the peaks exactly.
        (0..n).map(|i| mean + amp * (2.0 * PI * i as f64 / 100.0).sin()).collect()
    }

    #[test]
    fn ssi_of_sine_is_amplitude_over_mean() {
        let w = sine(10.0, 4.0, 1000);
        assert_abs_diff_eq!(stick_slip_index(&w).unwrap(), 0.4, epsilon = 1e-9);
        let w = sine(5.0, 5.0, 1000);
        assert_abs_diff_eq!(stick_slip_index(&w).unwrap(), 1.0, epsilon = 1e-9);
        assert_abs_diff_eq!(stick_slip_index(&[3.0; 10]).unwrap(), 0.0);
    }

    #[test]
    fn orbit_ratio_and_whirl_index() {
        // A circular orbit of radius 3 mm in a 6 mm clearance: ratio 0.5.
        let (x, y): (Vec<f64>, Vec<f64>) =
            (0..200).map(|i| (i as f64 * 0.1).sin_cos()).map(|(s, c)| (0.003 * c, 0.003 * s)).unzip();
        assert_abs_diff_eq!(orbit_ratio(&x, &y, 0.006).unwrap(), 0.5, epsilon = 1e-9);
        assert_abs_diff_eq!(orbit_ratio(&x, &y, 0.001).unwrap(), 1.0);
        assert_eq!(orbit_ratio(&x, &y, f64::INFINITY).unwrap(), 0.0);
    }

    #[test]
    fn whirl_index_is_shock_over_the_wall_orbit_acceleration() {
        // A synchronous orbit riding on the wall of a 6 mm clearance at 10 rad/s: Ω²c = 0.6 m/s², so
        // its own centripetal shock scores exactly 1.
        assert_abs_diff_eq!(whirl_index(0.6, 10.0, 0.006, 1.0), 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(whirl_index(6.0, -10.0, 0.006, 0.3), 10.0, epsilon = 1e-12);
        // No wall interaction, no whirl, however large the orbit's acceleration.
        assert_eq!(whirl_index(6.0, 10.0, 0.006, 0.0), 0.0);
        assert_eq!(whirl_index(6.0, 10.0, f64::INFINITY, 1.0), 0.0);
        assert_eq!(whirl_index(6.0, 10.0, f64::NAN, 1.0), 0.0);
        // A stalled string in contact: any shock is the worst case.
        assert_eq!(whirl_index(1.0, 0.0, 0.006, 1.0), f64::INFINITY);
        assert_eq!(whirl_index(0.0, 0.0, 0.006, 1.0), 0.0);
    }

    #[test]
    fn ssi_errors() {
        assert!(matches!(stick_slip_index(&[]), Err(ScenarioError::TooShort { .. })));
        assert!(stick_slip_index(&[-1.0, -2.0]).unwrap_err().to_string().contains("bit_speed"));
        assert!(matches!(stick_slip_index(&[1.0, f64::NAN]), Err(ScenarioError::NonFinite { index: 1, .. })));
    }

    #[test]
    fn sticking_and_lift_off_fractions() {
        let w = [0.0, 0.01, 1.0, 2.0];
        assert_abs_diff_eq!(sticking_fraction(&w, 0.05).unwrap(), 0.5);
        assert_abs_diff_eq!(lift_off_fraction(&[100.0, 0.0, -5.0, 10.0]).unwrap(), 0.5);
        assert!(sticking_fraction(&w, 0.0).unwrap_err().to_string().contains("stick_speed"));
    }

    #[test]
    fn wob_indices_of_sine() {
        let w = sine(1000.0, 300.0, 1000);
        assert_abs_diff_eq!(wob_fluctuation(&w).unwrap(), 0.3, epsilon = 1e-9);
        assert_abs_diff_eq!(wob_cv(&w).unwrap(), 0.3 / 2f64.sqrt(), epsilon = 1e-6);
    }

    #[test]
    fn contact_counts() {
        let c = [false, true, true, false, true, false, false, true];
        assert_abs_diff_eq!(contact_fraction(&c).unwrap(), 0.5);
        // 3 rising edges over 8 samples of 0.5 s = 4 s.
        assert_abs_diff_eq!(contacts_per_second(&c, 0.5).unwrap(), 0.75);
        assert_abs_diff_eq!(contacts_per_second(&[true, true], 1.0).unwrap(), 0.5);
    }

    fn circle(rate: f64, r: f64, dt: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
        let x = (0..n).map(|i| r * (rate * i as f64 * dt).cos()).collect();
        let y = (0..n).map(|i| r * (rate * i as f64 * dt).sin()).collect();
        (x, y)
    }

    #[test]
    fn precession_forward_and_backward() {
        let dt = 1e-3;
        let (x, y) = circle(3.0, 0.01, dt, 5000);
        let p = precession(&x, &y, dt, 10.0, 1e-4, 0.1).unwrap();
        assert_abs_diff_eq!(p.rate, 3.0, epsilon = 1e-4);
        assert_eq!(p.direction, WhirlDirection::Forward);
        // Same orbit, string spinning clockwise → backward.
        let p = precession(&x, &y, dt, -10.0, 1e-4, 0.1).unwrap();
        assert_eq!(p.direction, WhirlDirection::Backward);
        assert_abs_diff_eq!(p.rate, -3.0, epsilon = 1e-4);
        let (x, y) = circle(-40.0, 0.01, dt, 5000);
        let p = precession(&x, &y, dt, 10.0, 1e-4, 0.1).unwrap();
        assert_eq!(p.direction, WhirlDirection::Backward);
        assert_abs_diff_eq!(p.rate, -40.0, epsilon = 0.05);
        // Centred string: no direction.
        let z = vec![0.0; 100];
        assert_eq!(precession(&z, &z, dt, 10.0, 1e-4, 0.1).unwrap().direction, WhirlDirection::None);
    }

    #[test]
    fn window_metrics_assemble() {
        let n = 2000;
        let dt = 1e-3;
        let speed = sine(10.0, 6.0, n);
        let wob = sine(1000.0, 100.0, n);
        let (x, y) = circle(-20.0, 0.01, dt, n);
        let contact: Vec<bool> = (0..n).map(|i| i % 10 == 0).collect();
        let w = DownholeWindow {
            dt,
            bit_speed: &speed,
            wob: &wob,
            lateral_x: &x,
            lateral_y: &y,
            contact: &contact,
            clearance: 0.01,
            lateral_shock: None,
        };
        let m = SeverityMetrics::from_window(&w, &MetricSettings::default()).unwrap();
        assert_abs_diff_eq!(m.stick_slip_index, 0.6, epsilon = 1e-9);
        assert_abs_diff_eq!(m.wob_fluctuation, 0.1, epsilon = 1e-9);
        assert_abs_diff_eq!(m.contact_fraction, 0.1);
        assert_abs_diff_eq!(m.contacts_per_second, 100.0, epsilon = 1e-9);
        assert_eq!(m.whirl_direction, WhirlDirection::Backward);
        // The circle's 20² · 0.01 = 4 m/s² from the window itself, over Ω²c = 10² · 0.01.
        assert_abs_diff_eq!(m.lateral_shock_rms, 4.0, epsilon = 1e-3);
        assert_abs_diff_eq!(m.whirl_index, 4.0, epsilon = 1e-3);
        let dense =
            SeverityMetrics::from_window(&DownholeWindow { lateral_shock: Some(9.0), ..w }, &MetricSettings::default());
        assert_abs_diff_eq!(dense.unwrap().whirl_index, 9.0, epsilon = 1e-12);
        let short = DownholeWindow { wob: &wob[..10], ..w };
        assert!(matches!(
            SeverityMetrics::from_window(&short, &MetricSettings::default()),
            Err(ScenarioError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn lateral_shock_of_a_circular_orbit_is_its_centripetal_acceleration() {
        // x = e cos Ωt, y = e sin Ωt: |a| = Ω² e exactly; central differences are within (Ω dt)²/12.
        let (e, omega, dt) = (0.004, 11.0, 1e-3);
        let t: Vec<f64> = (0..4000).map(|k| k as f64 * dt).collect();
        let x: Vec<f64> = t.iter().map(|t| e * (omega * t).cos()).collect();
        let y: Vec<f64> = t.iter().map(|t| e * (omega * t).sin()).collect();
        let a = lateral_shock_rms(&x, &y, dt).unwrap();
        assert!((a / (omega * omega * e) - 1.0).abs() < 1e-4, "{a}");
        // At rest: no shock. A single impact-like kick raises the RMS.
        assert_eq!(lateral_shock_rms(&[0.0; 10], &[0.0; 10], dt).unwrap(), 0.0);
        let mut kicked = x.clone();
        kicked[2000] += 1e-4;
        assert!(lateral_shock_rms(&kicked, &y, dt).unwrap() > 1.5 * a);
        assert!(lateral_shock_rms(&x[..2], &y[..2], dt).is_err());
        assert!(lateral_shock_rms(&x, &y, 0.0).is_err());
    }
}
