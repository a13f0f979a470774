//! Per-channel z-score scaling, fitted on the training split only.

use serde::{Deserialize, Serialize};

use super::error::{FeatureError, Result};
use super::window::{Window, WindowSet};

/// One serialised scaler entry: `(channel, mean, std)` plus the constant flag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalerRow {
    /// Channel name.
    pub channel: String,
    /// Training mean, channel units.
    pub mean: f64,
    /// Training standard deviation (population, ddof = 0), channel units; 1 if constant.
    pub std: f64,
    /// True if the channel was constant in training, so `std` was replaced by 1
    /// (dividing by ~0 would blow up the HMM covariances).
    #[serde(default)]
    pub constant: bool,
}

/// Z-score scaler: `(x − mean) / std` per channel.
///
/// Fit it on the training windows of a fold only; fitting on all windows leaks
/// the test distribution into training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<ScalerRow>", into = "Vec<ScalerRow>")]
pub struct StandardScaler {
    rows: Vec<ScalerRow>,
}

impl TryFrom<Vec<ScalerRow>> for StandardScaler {
    type Error = FeatureError;
    fn try_from(rows: Vec<ScalerRow>) -> Result<Self> {
        Self::from_rows(rows)
    }
}

impl From<StandardScaler> for Vec<ScalerRow> {
    fn from(s: StandardScaler) -> Self {
        s.rows
    }
}

impl StandardScaler {
    /// Relative tolerance under which a channel counts as constant:
    /// `std <= CONSTANT_RTOL · max(|mean|, 1)`.
    pub const CONSTANT_RTOL: f64 = 1e-12;

    /// Fits per-channel mean and population std over all samples of `windows`.
    ///
    /// `channels` names the rows of every window. Uses Welford's update so a
    /// large offset (hook load ~1e6 N) does not destroy the variance.
    pub fn fit<'a>(channels: &[String], windows: impl IntoIterator<Item = &'a Window>) -> Result<Self> {
        let c = channels.len();
        let mut n = 0u64;
        let mut mean = vec![0.0; c];
        let mut m2 = vec![0.0; c];
        let mut counts = vec![0u64; c];
        for w in windows {
            check_shape(channels, w)?;
            for (ch, row) in w.data.iter().enumerate() {
                for &x in row {
                    counts[ch] += 1;
                    let d = x - mean[ch];
                    mean[ch] += d / counts[ch] as f64;
                    m2[ch] += d * (x - mean[ch]);
                }
            }
            n += w.len() as u64;
        }
        if n == 0 {
            return Err(FeatureError::EmptyFit);
        }
        let rows = channels
            .iter()
            .enumerate()
            .map(|(ch, name)| {
                let std = (m2[ch] / counts[ch] as f64).sqrt();
                // Written as `<=` on purpose: std is never NaN here (inputs are finite).
                let constant = std <= Self::CONSTANT_RTOL * mean[ch].abs().max(1.0);
                ScalerRow { channel: name.clone(), mean: mean[ch], std: if constant { 1.0 } else { std }, constant }
            })
            .collect();
        Ok(Self { rows })
    }

    /// Fits on the windows of `set` selected by `indices` (e.g. a fold's training indices).
    pub fn fit_indices(set: &WindowSet, indices: &[usize]) -> Result<Self> {
        Self::fit(&set.channels, indices.iter().map(|&i| &set.windows[i]))
    }

    /// Rebuilds a scaler from serialised rows, rejecting non-finite means and
    /// non-positive stds.
    pub fn from_rows(rows: Vec<ScalerRow>) -> Result<Self> {
        for r in &rows {
            if !r.mean.is_finite() {
                return Err(FeatureError::InvalidScalerRow {
                    channel: r.channel.clone(),
                    reason: format!("mean must be finite, got {}", r.mean),
                });
            }
            if !(r.std.is_finite() && r.std > 0.0) {
                return Err(FeatureError::InvalidScalerRow {
                    channel: r.channel.clone(),
                    reason: format!("std must be positive, got {}; refit the scaler", r.std),
                });
            }
        }
        Ok(Self { rows })
    }

    /// The fitted `(channel, mean, std, constant)` rows.
    pub fn rows(&self) -> &[ScalerRow] {
        &self.rows
    }

    /// The scaler of `channels` only, in the given order. Errors if one is not a fitted channel.
    pub fn select(&self, channels: &[String]) -> Result<Self> {
        let rows = channels
            .iter()
            .map(|c| {
                self.rows.iter().find(|r| r.channel == *c).cloned().ok_or_else(|| FeatureError::UnknownChannel {
                    channel: c.clone(),
                    available: self.rows.iter().map(|r| r.channel.clone()).collect(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { rows })
    }

    /// Channels that were constant in training (their std was set to 1).
    pub fn constant_channels(&self) -> Vec<&str> {
        self.rows.iter().filter(|r| r.constant).map(|r| r.channel.as_str()).collect()
    }

    /// Scales a window in place. Errors if its channel count differs.
    pub fn transform(&self, w: &mut Window) -> Result<()> {
        self.check_count(w)?;
        for (row, r) in w.data.iter_mut().zip(&self.rows) {
            row.iter_mut().for_each(|x| *x = (*x - r.mean) / r.std);
        }
        Ok(())
    }

    /// Undoes [`StandardScaler::transform`] in place.
    pub fn inverse_transform(&self, w: &mut Window) -> Result<()> {
        self.check_count(w)?;
        for (row, r) in w.data.iter_mut().zip(&self.rows) {
            row.iter_mut().for_each(|x| *x = *x * r.std + r.mean);
        }
        Ok(())
    }

    /// Scales every window of a set; its channel names must match the fit's, in order.
    pub fn transform_set(&self, set: &mut WindowSet) -> Result<()> {
        for (i, r) in self.rows.iter().enumerate() {
            if set.channels.get(i) != Some(&r.channel) {
                return Err(FeatureError::UnknownChannel {
                    channel: r.channel.clone(),
                    available: set.channels.clone(),
                });
            }
        }
        for w in &mut set.windows {
            self.transform(w)?;
        }
        Ok(())
    }

    fn check_count(&self, w: &Window) -> Result<()> {
        if w.n_channels() != self.rows.len() {
            return Err(FeatureError::ShapeMismatch {
                what: "window channels vs scaler rows".into(),
                expected: self.rows.len(),
                found: w.n_channels(),
            });
        }
        Ok(())
    }
}

fn check_shape(channels: &[String], w: &Window) -> Result<()> {
    if w.n_channels() != channels.len() {
        return Err(FeatureError::ShapeMismatch {
            what: "window channels".into(),
            expected: channels.len(),
            found: w.n_channels(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn win(data: Vec<Vec<f64>>) -> Window {
        Window { index: 0, start: 0, data }
    }

    #[test]
    fn fit_transform_inverse() {
        let names = vec!["a".to_string(), "b".to_string()];
        let w1 = win(vec![vec![1.0, 2.0], vec![5.0, 5.0]]);
        let w2 = win(vec![vec![3.0, 4.0], vec![5.0, 5.0]]);
        let s = StandardScaler::fit(&names, [&w1, &w2]).unwrap();
        assert_abs_diff_eq!(s.rows()[0].mean, 2.5);
        assert_abs_diff_eq!(s.rows()[0].std, 1.25f64.sqrt(), epsilon = 1e-12);
        assert!(s.rows()[1].constant);
        assert_eq!(s.rows()[1].std, 1.0);
        assert_eq!(s.constant_channels(), vec!["b"]);
        let mut w = w1.clone();
        s.transform(&mut w).unwrap();
        assert_abs_diff_eq!(w.data[0][0], -1.5 / 1.25f64.sqrt(), epsilon = 1e-12);
        assert_eq!(w.data[1], vec![0.0, 0.0]);
        s.inverse_transform(&mut w).unwrap();
        assert_abs_diff_eq!(w.data[0][1], 2.0, epsilon = 1e-12);
    }

    #[test]
    fn a_selected_scaler_keeps_the_chosen_rows() {
        let rows = ["a", "b", "c"].map(|c| ScalerRow { channel: c.into(), mean: 1.0, std: 2.0, constant: false });
        let s = StandardScaler::from_rows(rows.to_vec()).unwrap();
        let sel = s.select(&["c".into(), "a".into()]).unwrap();
        let names: Vec<&str> = sel.rows().iter().map(|r| r.channel.as_str()).collect();
        assert_eq!(names, ["c", "a"]);
        assert!(s.select(&["d".into()]).is_err());
    }

    #[test]
    fn large_offset_is_stable() {
        let names = vec!["hook".to_string()];
        let w = win(vec![(0..1000).map(|i| 1e9 + (i % 2) as f64).collect()]);
        let s = StandardScaler::fit(&names, [&w]).unwrap();
        assert_abs_diff_eq!(s.rows()[0].std, 0.5, epsilon = 1e-6);
        assert!(!s.rows()[0].constant);
    }

    #[test]
    fn empty_fit_is_error() {
        let names = vec!["a".to_string()];
        assert_eq!(StandardScaler::fit(&names, []).unwrap_err(), FeatureError::EmptyFit);
    }

    #[test]
    fn serde_rows_roundtrip_and_validation() {
        let names = vec!["a".to_string()];
        let s = StandardScaler::fit(&names, [&win(vec![vec![1.0, 3.0]])]).unwrap();
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.starts_with('['));
        let back: StandardScaler = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        let bad = r#"[{"channel":"a","mean":0.0,"std":0.0}]"#;
        assert!(serde_json::from_str::<StandardScaler>(bad).is_err());
    }

    #[test]
    fn autotraits() {
        fn ok<T: Send + Sync + Unpin>() {}
        ok::<StandardScaler>();
        ok::<crate::features::WindowSet>();
        ok::<crate::features::FoldAssignment>();
        ok::<crate::features::ValidNoiseSpec>();
        ok::<crate::features::FeatureError>();
    }

    #[test]
    fn shape_mismatch() {
        let names = vec!["a".to_string()];
        let s = StandardScaler::fit(&names, [&win(vec![vec![1.0, 3.0]])]).unwrap();
        let mut w = win(vec![vec![1.0], vec![2.0]]);
        assert!(matches!(s.transform(&mut w), Err(FeatureError::ShapeMismatch { .. })));
    }
}
