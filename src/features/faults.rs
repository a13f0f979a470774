//! Sensor faults for robustness evaluation, applied to one channel's samples.
//!
//! Amplitudes are given in multiples of the channel's own standard deviation
//! (population, over the samples passed in) so one spec fits channels whose
//! units differ by six orders of magnitude (A vs N). A constant channel uses a
//! std of 1 channel unit, so the fault is still visible.

use rand::{Rng, RngExt};

fn std_or_one(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 1.0;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    if s > 0.0 { s } else { 1.0 }
}

/// Dropout / flatline: the sensor holds its last good value over a random interval.
///
/// The interval length is uniform in `1..=max(1, round(max_fraction · n))`
/// (capped at `n − 1`) and starts at a uniform sample `>= 1`, so a previous
/// value always exists. Returns `(start, length)`, or `None` if `n < 2`.
pub fn apply_dropout<R: Rng + ?Sized>(x: &mut [f64], max_fraction: f64, rng: &mut R) -> Option<(usize, usize)> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let max_len = ((max_fraction * n as f64).round() as usize).clamp(1, n - 1);
    let len = rng.random_range(1..=max_len);
    let start = rng.random_range(1..=n - len);
    let held = x[start - 1];
    x[start..start + len].iter_mut().for_each(|v| *v = held);
    Some((start, len))
}

/// Spikes: `count` impulses of `± k_std · std` at uniform positions (with
/// replacement, so two may coincide) and random sign. Returns the positions.
pub fn apply_spikes<R: Rng + ?Sized>(x: &mut [f64], count: usize, k_std: f64, rng: &mut R) -> Vec<usize> {
    if x.is_empty() {
        return Vec::new();
    }
    let amp = k_std * std_or_one(x);
    (0..count)
        .map(|_| {
            let pos = rng.random_range(0..x.len());
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            x[pos] += sign * amp;
            pos
        })
        .collect()
}

/// Drift: adds a linear ramp from 0 at the first sample to `d_std · std` at
/// the last (a calibration drift within the window). Deterministic: no RNG.
pub fn apply_drift(x: &mut [f64], d_std: f64) {
    let n = x.len();
    if n < 2 {
        return;
    }
    let end = d_std * std_or_one(x);
    for (i, v) in x.iter_mut().enumerate() {
        *v += end * i as f64 / (n - 1) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::noise_rng;
    use approx::assert_abs_diff_eq;

    #[test]
    fn dropout_holds_last_value() {
        let mut rng = noise_rng(1, 0);
        for _ in 0..50 {
            let mut x: Vec<f64> = (0..100).map(|i| i as f64).collect();
            let (s, l) = apply_dropout(&mut x, 0.2, &mut rng).unwrap();
            assert!((1..=20).contains(&l));
            assert!(s >= 1 && s + l <= 100);
            assert!(x[s..s + l].iter().all(|&v| v == (s - 1) as f64));
            if s + l < 100 {
                assert_eq!(x[s + l], (s + l) as f64);
            }
        }
        assert_eq!(apply_dropout(&mut [1.0], 0.5, &mut rng), None);
    }

    #[test]
    fn spikes_have_k_std_amplitude() {
        let mut rng = noise_rng(2, 0);
        let orig: Vec<f64> = (0..200).map(|i| (i as f64 * 0.1).sin()).collect();
        let s = std_or_one(&orig);
        let mut x = orig.clone();
        let pos = apply_spikes(&mut x, 3, 5.0, &mut rng);
        assert_eq!(pos.len(), 3);
        let mut uniq = pos.clone();
        uniq.sort();
        uniq.dedup();
        // Each impulse adds exactly ±5·std of the clean window (the amplitude is taken before any
        // spike lands), so at a position hit m times the change is k·5·std with k ≤ m and m − k even
        // (opposite signs cancel in pairs); a single hit is exactly 5·std, to rounding.
        for p in uniq {
            let d = (x[p] - orig[p]).abs();
            let m = pos.iter().filter(|&&q| q == p).count();
            let k = (d / (5.0 * s)).round();
            assert!((d - k * 5.0 * s).abs() <= 1e-12 * 5.0 * s, "position {p}: change {d}, 5σ = {}", 5.0 * s);
            assert!(k as usize <= m && (m - k as usize).is_multiple_of(2), "position {p}: {k} × 5σ from {m} hits");
            if m == 1 {
                assert_eq!(k, 1.0);
            }
        }
        let changed = x.iter().zip(&orig).filter(|(a, b)| a != b).count();
        assert!((1..=3).contains(&changed));
    }

    #[test]
    fn drift_ramp_ends_at_d_std() {
        let orig: Vec<f64> = (0..11).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let s = std_or_one(&orig);
        let mut x = orig.clone();
        apply_drift(&mut x, 2.0);
        assert_abs_diff_eq!(x[0], orig[0]);
        assert_abs_diff_eq!(x[10] - orig[10], 2.0 * s, epsilon = 1e-12);
        assert_abs_diff_eq!(x[5] - orig[5], 1.0 * s, epsilon = 1e-12);
        let mut c = vec![3.0; 5];
        apply_drift(&mut c, 1.0);
        assert_abs_diff_eq!(c[4], 4.0);
    }
}
