//! Level-free windows: what a window says about vibration, not about the operating point.
//!
//! A surface channel's window mean is set by the operating point, not by the vibration: the
//! rotary speed's mean is the top-drive setpoint, the hook load's is the string weight minus
//! the weight on bit, the torque's and the motor current's follow the bit's friction torque
//! at that weight. A classifier that sees those levels can learn which operating points the
//! scenario set drew each label at instead of the vibration itself, and then fails on a rig
//! that drills the same vibration at another speed or weight (docs/stages/ml.md, "Features").
//!
//! [`LevelMode::Relative`] removes the levels window by window, the same way in training and in
//! classification:
//!
//! - rotary speed `Ω` becomes `Ω / Ω̄ − 1`, the relative speed fluctuation. Stick-slip severity
//!   is defined relative to the mean speed (the stick-slip index `(max − min) / (2 mean)`), so
//!   the relative fluctuation carries the severity at any speed. `Ω̄` is floored at
//!   [`SPEED_FLOOR_RAD_S`] so a stalled window stays finite;
//! - the speed derivative becomes `Ω' / Ω̄`, in 1/s, for the same reason;
//! - hook load, surface torque, motor current and axial acceleration lose their window mean
//!   (they keep their unit: their fluctuation amplitude is the vibration's);
//! - the other derived channels (rolling RMS, detrended hook load) already describe vibration
//!   and are kept.

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::window::{AXIAL_ACCEL, HOOK_LOAD, MOTOR_CURRENT, ROTARY_SPEED, ROTARY_SPEED_DERIVATIVE, SURFACE_TORQUE};

/// Smallest mean rotary speed a window's speed is divided by, rad/s (≈ 9.5 rpm): below any
/// drilling speed of the built-in rigs (lab 60–120 rpm, field 60–200 rpm), so it only matters
/// for a window where the string has stopped, which it keeps finite.
pub const SPEED_FLOOR_RAD_S: f64 = 1.0;

/// Whether windows keep the channels' levels (window means).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LevelMode {
    /// The channels as recorded (the thesis's features).
    #[default]
    Absolute,
    /// Window means removed, rotary speed and its derivative divided by the mean speed (see
    /// the module docs).
    Relative,
}

impl LevelMode {
    /// True for [`LevelMode::Absolute`] (serde skips the default when writing a window contract,
    /// so contracts written before the mode existed read back unchanged).
    pub fn is_absolute(&self) -> bool {
        matches!(self, Self::Absolute)
    }

    /// Checks that windows with `channels` (output order) can be made level-free: the speed
    /// derivative is divided by the window's mean speed, so it needs the rotary speed too.
    pub fn check(self, channels: &[String]) -> Result<()> {
        let has = |c: &str| channels.iter().any(|n| n == c);
        if self == Self::Relative && has(ROTARY_SPEED_DERIVATIVE) && !has(ROTARY_SPEED) {
            return Err(FeatureError::InvalidParam {
                param: "levels",
                reason: format!(
                    "`relative` divides `{ROTARY_SPEED_DERIVATIVE}` by the window's mean speed, so `{ROTARY_SPEED}` must be \
                     a window channel too"
                ),
            });
        }
        Ok(())
    }

    /// Removes the levels of one window in place (`data`: one row per channel of `names`).
    /// A no-op for [`LevelMode::Absolute`]. Call [`LevelMode::check`] on the names first.
    pub fn apply(self, names: &[String], data: &mut [Vec<f64>]) {
        if self == Self::Absolute {
            return;
        }
        let mean = |row: &[f64]| if row.is_empty() { 0.0 } else { row.iter().sum::<f64>() / row.len() as f64 };
        let speed_mean = names
            .iter()
            .position(|n| n == ROTARY_SPEED)
            .map(|i| mean(&data[i]).abs().max(SPEED_FLOOR_RAD_S))
            .unwrap_or(SPEED_FLOOR_RAD_S);
        for (name, row) in names.iter().zip(data.iter_mut()) {
            match name.as_str() {
                ROTARY_SPEED => {
                    let m = mean(row);
                    row.iter_mut().for_each(|v| *v = (*v - m) / speed_mean);
                }
                ROTARY_SPEED_DERIVATIVE => row.iter_mut().for_each(|v| *v /= speed_mean),
                HOOK_LOAD | SURFACE_TORQUE | MOTOR_CURRENT | AXIAL_ACCEL => {
                    let m = mean(row);
                    row.iter_mut().for_each(|v| *v -= m);
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{AXIAL_ACCEL_RMS, HOOK_LOAD_DETRENDED};

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn relative_removes_levels_and_keeps_vibration_descriptors() {
        let n = names(&[ROTARY_SPEED, ROTARY_SPEED_DERIVATIVE, HOOK_LOAD, AXIAL_ACCEL_RMS, HOOK_LOAD_DETRENDED]);
        // Speed 10 ± 2 rad/s: relative fluctuation ±0.2; derivative 40 rad/s² → 4 1/s.
        let mut d = vec![
            vec![8.0, 12.0, 8.0, 12.0],
            vec![40.0, -40.0, 40.0, -40.0],
            vec![1000.0, 1010.0, 990.0, 1000.0],
            vec![3.0, 3.0, 3.0, 3.0],
            vec![-1.0, 1.0, -1.0, 1.0],
        ];
        LevelMode::Relative.apply(&n, &mut d);
        assert_eq!(d[0], vec![-0.2, 0.2, -0.2, 0.2]);
        assert_eq!(d[1], vec![4.0, -4.0, 4.0, -4.0]);
        assert_eq!(d[2], vec![0.0, 10.0, -10.0, 0.0]);
        assert_eq!(d[3], vec![3.0; 4]);
        assert_eq!(d[4], vec![-1.0, 1.0, -1.0, 1.0]);
    }

    #[test]
    fn the_same_vibration_at_two_speeds_gives_the_same_relative_window() {
        // Stick-slip of index 0.5 at 6 and at 12 rad/s: identical after the mode.
        let n = names(&[ROTARY_SPEED]);
        let at = |m: f64| vec![(0..8).map(|k| m * (1.0 + 0.5 * (k as f64 * 0.7).sin())).collect::<Vec<f64>>()];
        let (mut a, mut b) = (at(6.0), at(12.0));
        LevelMode::Relative.apply(&n, &mut a);
        LevelMode::Relative.apply(&n, &mut b);
        for (x, y) in a[0].iter().zip(&b[0]) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }

    #[test]
    fn a_stalled_window_is_divided_by_the_floor() {
        let n = names(&[ROTARY_SPEED]);
        let mut d = vec![vec![0.0, 0.5, 0.0, 0.5]];
        LevelMode::Relative.apply(&n, &mut d);
        assert_eq!(d[0], vec![-0.25, 0.25, -0.25, 0.25]);
    }

    #[test]
    fn absolute_is_a_no_op_and_relative_needs_the_speed_for_its_derivative() {
        let n = names(&[HOOK_LOAD]);
        let mut d = vec![vec![5.0, 7.0]];
        LevelMode::Absolute.apply(&n, &mut d);
        assert_eq!(d[0], vec![5.0, 7.0]);
        assert!(LevelMode::Relative.check(&names(&[ROTARY_SPEED_DERIVATIVE])).is_err());
        assert!(LevelMode::Relative.check(&names(&[ROTARY_SPEED, ROTARY_SPEED_DERIVATIVE])).is_ok());
        assert!(LevelMode::Absolute.check(&names(&[ROTARY_SPEED_DERIVATIVE])).is_ok());
    }
}
