//! Palmgren–Miner linear damage accumulation, damage rate and life.

use serde::{Deserialize, Serialize};

use super::error::{FatigueError, Result};
use super::matrix::RangeMeanMatrix;
use super::mean_stress::MeanStress;
use super::rainflow::{Cycle, CycleSink, RainflowParams, count_with};
use super::sn_curve::SnCurve;

/// An S–N curve plus the mean-stress correction applied before looking a cycle up.
#[derive(Debug, Clone, PartialEq)]
pub struct DamageModel {
    /// The S–N curve.
    pub curve: SnCurve,
    /// Mean-stress correction (use [`MeanStress::default`] for none).
    pub mean_stress: MeanStress,
}

impl DamageModel {
    /// Checked model.
    pub fn new(curve: SnCurve, mean_stress: MeanStress) -> Result<Self> {
        mean_stress.check()?;
        Ok(DamageModel { curve, mean_stress })
    }

    /// Damage of `count` cycles of amplitude \[Pa\] and mean \[Pa\].
    #[inline]
    pub fn damage_of(&self, count: f64, amplitude: f64, mean: f64) -> Result<f64> {
        if amplitude.is_nan() || amplitude <= 0.0 || count == 0.0 {
            return Ok(0.0);
        }
        let sa = self.mean_stress.equivalent_amplitude(amplitude, mean)?;
        let n = self.curve.cycles_to_failure(sa);
        Ok(if n.is_infinite() { 0.0 } else { count / n })
    }

    /// Damage of one counted cycle (range/mean in Pa).
    #[inline]
    pub fn cycle_damage(&self, c: &Cycle) -> Result<f64> {
        self.damage_of(c.count, 0.5 * c.range, c.mean)
    }

    /// Palmgren–Miner sum over `cycles`. Zero (not NaN) for no cycles.
    pub fn damage(&self, cycles: &[Cycle]) -> Result<f64> {
        cycles.iter().try_fold(0.0, |d, c| Ok(d + self.cycle_damage(c)?))
    }

    /// Miner sum over a binned spectrum, each cell taken at its bin centres (range → amplitude
    /// = centre/2). Cycles outside the bins are not included: check
    /// [`RangeMeanMatrix::outside`] first. Coarse bins bias the result; prefer
    /// [`accumulator`](Self::accumulator) when the cycles are at hand.
    pub fn damage_from_matrix(&self, m: &RangeMeanMatrix) -> Result<f64> {
        m.cells().try_fold(0.0, |d, (range, mean, count)| Ok(d + self.damage_of(count, 0.5 * range, mean)?))
    }

    /// Counts `stress` \[Pa\] (a history lasting `duration_s` seconds) and returns its damage
    /// rate and life, without materialising the cycles.
    pub fn assess(&self, stress: &[f64], duration_s: f64, params: RainflowParams) -> Result<DamageSummary> {
        let mut acc = self.accumulator();
        count_with(stress, params, &mut acc)?;
        DamageSummary::new(acc.finish()?, duration_s)
    }

    /// Sink that accumulates damage while counting (no `Vec<Cycle>`).
    pub fn accumulator(&self) -> DamageAccumulator<'_> {
        DamageAccumulator { model: self, damage: 0.0, error: None }
    }
}

/// Palmgren–Miner sum of `cycles` with `curve` and `mean_stress`.
pub fn miner_damage(cycles: &[Cycle], curve: &SnCurve, mean_stress: &MeanStress) -> Result<f64> {
    DamageModel::new(curve.clone(), *mean_stress)?.damage(cycles)
}

/// [`CycleSink`] that sums damage; keeps the first error (later cycles are then ignored).
#[derive(Debug, Clone)]
pub struct DamageAccumulator<'a> {
    model: &'a DamageModel,
    damage: f64,
    error: Option<FatigueError>,
}

impl DamageAccumulator<'_> {
    /// Damage so far, or the first error met.
    pub fn finish(self) -> Result<f64> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.damage),
        }
    }
}

impl CycleSink for DamageAccumulator<'_> {
    #[inline]
    fn accept(&mut self, cycle: Cycle) {
        if self.error.is_some() {
            return;
        }
        match self.model.cycle_damage(&cycle) {
            Ok(d) => self.damage += d,
            Err(e) => self.error = Some(e),
        }
    }
}

/// Damage of a history of known duration, as a rate and a life.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DamageSummary {
    /// Miner damage of the history (dimensionless; failure at 1).
    pub damage: f64,
    /// Duration of the history \[s\].
    pub duration_s: f64,
    /// Damage per hour of operation \[1/h\].
    pub damage_per_hour: f64,
    /// Life \[h\] = 1 / damage_per_hour; `f64::INFINITY` when the damage is zero (every cycle below the
    /// endurance limit, or an empty/constant history).
    pub life_hours: f64,
}

impl DamageSummary {
    /// Rate and life from the damage of a history lasting `duration_s` seconds.
    ///
    /// # Errors
    /// Negative or non-finite damage; non-positive or non-finite duration.
    pub fn new(damage: f64, duration_s: f64) -> Result<Self> {
        if !(damage.is_finite() && damage >= 0.0) {
            return Err(FatigueError::InvalidParameter {
                name: "damage",
                value: damage,
                hint: "Miner damage must be finite and ≥ 0",
            });
        }
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(FatigueError::InvalidParameter {
                name: "duration_s",
                value: duration_s,
                hint: "give the duration of the history in seconds (> 0), e.g. samples / sample rate",
            });
        }
        let damage_per_hour = damage * 3600.0 / duration_s;
        let life_hours = if damage == 0.0 { f64::INFINITY } else { 1.0 / damage_per_hour };
        Ok(DamageSummary { damage, duration_s, damage_per_hour, life_hours })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fatigue::mean_stress::{CompressiveMean, MeanStressMethod};
    use crate::fatigue::rainflow::count_cycles;
    use crate::fatigue::sn_curve::{SnPoint, StressMeasure, TailRule};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn cycle(count: f64, amplitude: f64, mean: f64) -> Cycle {
        Cycle { count, range: 2.0 * amplitude, mean, start: 0, end: 1, from: mean - amplitude, to: mean + amplitude }
    }

    /// Wöhler table of Code_Aster's szlz100a (amplitude in MPa → cycles). Only the 540/690 MPa
    /// segment is exercised by the oracle; the other points are the RCC-M-style table of the test
    /// as remembered, not re-checked against the test file.
    fn szlz100a_curve() -> SnCurve {
        let t = [
            (2900.0, 10.0),
            (2210.0, 20.0),
            (1590.0, 50.0),
            (1210.0, 100.0),
            (930.0, 200.0),
            (690.0, 500.0),
            (540.0, 1000.0),
            (430.0, 2000.0),
            (340.0, 5000.0),
            (305.0, 1e4),
            (295.0, 1.2e4),
            (250.0, 2e4),
            (200.0, 5e4),
            (180.0, 1e5),
            (165.0, 2e5),
            (152.0, 5e5),
            (138.0, 1e6),
        ];
        let pts: Vec<SnPoint> = t.iter().map(|(s, n)| SnPoint { stress: s * 1e6, cycles: *n }).collect();
        SnCurve::table(StressMeasure::Amplitude, &pts, TailRule::Cutoff).unwrap()
    }

    fn szlz100a_cycle() -> Cycle {
        // History 50, 600, 50, −500, 50 MPa: the counted cycle is (600, −500).
        let h: Vec<f64> = [50.0, 600.0, 50.0, -500.0, 50.0].iter().map(|x| x * 1e6).collect();
        let cycles = crate::fatigue::rainflow::count_closed(&h).unwrap();
        let big = cycles.iter().find(|c| c.range > 1e9).copied().unwrap();
        assert_relative_eq!(big.range, 1100e6);
        assert_relative_eq!(big.mean, 50e6);
        big
    }

    #[test]
    fn code_aster_szlz100a_table_and_mean_stress() {
        let curve = szlz100a_curve();
        let c = szlz100a_cycle();
        let none = DamageModel::new(curve.clone(), MeanStress::default()).unwrap();
        assert_relative_eq!(none.cycle_damage(&c).unwrap(), 1.0532566522679e-3, max_relative = 1e-11);
        let su = 850e6;
        let gerber =
            DamageModel::new(curve.clone(), MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: su }))
                .unwrap();
        assert_relative_eq!(gerber.cycle_damage(&c).unwrap(), 1.0636310122843e-3, max_relative = 1e-11);
        let goodman =
            DamageModel::new(curve, MeanStress::new(MeanStressMethod::Goodman { ultimate_strength: su })).unwrap();
        assert_relative_eq!(goodman.cycle_damage(&c).unwrap(), 1.2502190098576e-3, max_relative = 1e-11);
    }

    #[test]
    fn code_aster_szlz101a_from_history() {
        let curve = SnCurve::code_aster_basquin(1.001730939e-14, 4.065).unwrap();
        let model = DamageModel::new(curve, MeanStress::default()).unwrap();
        let h = [0.0, 1000e6, 0.0];
        let d = model.damage(&crate::fatigue::rainflow::count_closed(&h).unwrap()).unwrap();
        assert_relative_eq!(d, 9.3770051607256e-4, max_relative = 1e-11);
    }

    fn haibach_collective() -> Vec<Cycle> {
        [(100.0, 1e6), (150.0, 1e5), (200.0, 1e4), (250.0, 1e3), (300.0, 100.0), (350.0, 10.0)]
            .iter()
            .map(|(s, n)| cycle(*n, s * 1e6, 0.0))
            .collect()
    }

    #[test]
    fn miner_elementary_haibach_p271() {
        // S_D = 125 MPa amplitude at N_D = 2e6, k = 7, slope continued below S_D ("elementary").
        let curve = SnCurve::basquin(125e6 * 2e6f64.powf(1.0 / 7.0), -1.0 / 7.0, StressMeasure::Amplitude)
            .unwrap()
            .with_knee_cycles(2e6, TailRule::Extrapolate)
            .unwrap();
        let col = haibach_collective();
        let d = miner_damage(&col, &curve, &MeanStress::default()).unwrap();
        let total: f64 = col.iter().map(|c| c.count).sum();
        // Haibach quotes ≈ 2,167,330 cycles (rounded intermediates); exact arithmetic gives 2,170,505.
        assert_relative_eq!(total / d, 2_167_330.0, max_relative = 2e-3);
        // Haibach's modification (slope 2k − 1 = 13 below S_D) must live longer; original Miner longer still.
        let dh = miner_damage(&col, &curve.clone().with_tail(TailRule::Haibach), &MeanStress::default()).unwrap();
        let dc = miner_damage(&col, &curve.with_tail(TailRule::Cutoff), &MeanStress::default()).unwrap();
        assert!(dc < dh && dh < d);
    }

    #[test]
    fn degenerate_histories_give_zero_damage() {
        let model = DamageModel::new(SnCurve::code_aster_basquin(1e-14, 4.0).unwrap(), MeanStress::default()).unwrap();
        for h in [vec![], vec![5e6], vec![5e6; 100]] {
            let d = model.damage(&count_cycles(&h).unwrap()).unwrap();
            assert_eq!(d, 0.0);
            let s = DamageSummary::new(d, 10.0).unwrap();
            assert_eq!(s.life_hours, f64::INFINITY);
            assert_eq!(s.damage_per_hour, 0.0);
        }
        assert!(DamageSummary::new(0.1, 0.0).is_err());
        assert!(DamageSummary::new(f64::NAN, 1.0).is_err());
        let s = DamageSummary::new(0.5, 1800.0).unwrap();
        assert_relative_eq!(s.life_hours, 1.0);
    }

    #[test]
    fn accumulator_matches_vec_api_and_reports_errors() {
        let model = DamageModel::new(
            SnCurve::code_aster_basquin(1e-14, 4.0).unwrap(),
            MeanStress::new(MeanStressMethod::Goodman { ultimate_strength: 500e6 })
                .with_compressive_mean(CompressiveMean::Formula),
        )
        .unwrap();
        let h: Vec<f64> = (0..500).map(|i| 1e8 * ((i as f64) * 0.37).sin() + 1e7 * (i as f64 * 0.05).cos()).collect();
        let mut acc = model.accumulator();
        count_with(&h, RainflowParams::default(), &mut acc).unwrap();
        let d1 = acc.finish().unwrap();
        let d2 = model.damage(&count_cycles(&h).unwrap()).unwrap();
        assert_relative_eq!(d1, d2, max_relative = 1e-12);
        let s = model.assess(&h, 0.5, RainflowParams::default()).unwrap();
        assert_relative_eq!(s.damage, d2, max_relative = 1e-12);
        assert_relative_eq!(s.damage_per_hour, d2 * 7200.0, max_relative = 1e-12);
        let mut acc = model.accumulator();
        count_with(&[0.0, 600e6, 500e6, 700e6], RainflowParams::default(), &mut acc).unwrap();
        assert!(matches!(acc.finish(), Err(FatigueError::MeanStressAtStrength { .. })));
    }

    #[test]
    fn matrix_damage_close_to_cycle_damage_with_fine_bins() {
        use crate::fatigue::matrix::Bins;
        let model = DamageModel::new(SnCurve::code_aster_basquin(1e-14, 4.0).unwrap(), MeanStress::default()).unwrap();
        let h: Vec<f64> =
            (0..2000).map(|i| 1e8 * ((i as f64) * 0.37).sin() * (1.0 + 0.5 * (i as f64 * 0.01).sin())).collect();
        let mut m = RangeMeanMatrix::new(Bins::uniform(0.0, 4e8, 4000).unwrap(), Bins::uniform(-2e8, 2e8, 1).unwrap());
        count_with(&h, RainflowParams::default(), &mut m).unwrap();
        assert_eq!(m.outside(), 0.0);
        let dm = model.damage_from_matrix(&m).unwrap();
        let dc = model.damage(&count_cycles(&h).unwrap()).unwrap();
        assert_relative_eq!(dm, dc, max_relative = 1e-3);
    }

    proptest! {
        #[test]
        fn miner_is_additive_and_order_independent(
            blocks in prop::collection::vec((1.0f64..1e4, 50e6f64..400e6, -50e6f64..100e6), 1..20),
            split in 0usize..20,
        ) {
            let curve = SnCurve::shigley(460e6, 188e6, 0.9).unwrap().with_tail(TailRule::Haibach);
            let ms = MeanStress::new(MeanStressMethod::Gerber { ultimate_strength: 460e6 });
            let cycles: Vec<Cycle> = blocks.iter().map(|(n, a, m)| cycle(*n, *a, *m)).collect();
            let whole = miner_damage(&cycles, &curve, &ms).unwrap();
            let k = split.min(cycles.len());
            let parts = miner_damage(&cycles[..k], &curve, &ms).unwrap() + miner_damage(&cycles[k..], &curve, &ms).unwrap();
            prop_assert!((whole - parts).abs() <= 1e-12 * whole.max(1e-300));
            let mut rev = cycles.clone();
            rev.reverse();
            let r = miner_damage(&rev, &curve, &ms).unwrap();
            prop_assert!((whole - r).abs() <= 1e-12 * whole.max(1e-300));
        }
    }
}
