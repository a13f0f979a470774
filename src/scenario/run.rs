//! One labelled run of the twin: simulate a scenario sample, sample the surface sensors, keep the
//! downhole truth and the interface loads at the output rate, and measure the run's label from
//! that truth. The `simulate` stage and the design studies run this same code path.

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError};
use super::label::{Label, LabelThresholds, measure_label};
use super::metrics::{DownholeWindow, MetricSettings, SeverityMetrics, lateral_shock_rms};
use super::sensors::{ChannelNoise, SensorConfig, SurfaceChannels, SurfaceTruth, differentiate, synthesize_surface};
use super::spec::ScenarioSample;
use super::twin::{Twin, TwinRecord, TwinSettings};
use crate::physics::{IntegrationParams, InterfaceLoads, StringSpec};

/// Dense (simulation output) rate as a multiple of the sample rate: room for the anti-alias filter
/// of the surface sensors, and the rate at which wall impacts (a few ms long) are measured.
pub const OVERSAMPLE: usize = 4;

/// Default discarded start transient, s.
pub const DEFAULT_WARMUP_S: f64 = 1.0;
/// Default output sample rate, Hz.
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 1000.0;
/// Highest output sample rate accepted, Hz (the dense rate is [`OVERSAMPLE`] times it).
pub const MAX_SAMPLE_RATE_HZ: f64 = 20_000.0;

/// How long a run is simulated and how densely it is sampled.
///
/// Every configuration that simulates (`simulate`, `study`, `fluid_study`) carries these three
/// keys at its top level and hands them over as one `RunTiming`; the keys are not nested in a
/// sub-table because serde cannot combine `flatten` with the `deny_unknown_fields` the stage
/// configurations rely on to name a mistyped key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunTiming {
    /// Recorded duration, s (> 0).
    pub duration_s: f64,
    /// Discarded start transient, s (≥ 0).
    pub warmup_s: f64,
    /// Output sample rate, Hz (in (0, [`MAX_SAMPLE_RATE_HZ`]]).
    pub sample_rate_hz: f64,
}

impl RunTiming {
    /// Checks the durations and the rate; the error names the key and says what is required.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &str, value: f64, reason: &str| {
            Err(ScenarioError::InvalidParameter { name: name.into(), value, reason: reason.into() })
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return bad("duration_s", self.duration_s, "must be a positive number of seconds");
        }
        if !(self.warmup_s.is_finite() && self.warmup_s >= 0.0) {
            return bad("warmup_s", self.warmup_s, "must be >= 0 s");
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0 && self.sample_rate_hz <= MAX_SAMPLE_RATE_HZ)
        {
            return bad("sample_rate_hz", self.sample_rate_hz, "must be in (0, 20000] Hz");
        }
        if self.duration_s * self.sample_rate_hz < 3.0 {
            return bad("duration_s", self.duration_s, "must hold at least 3 samples at sample_rate_hz");
        }
        Ok(())
    }

    /// Number of recorded output samples.
    pub fn samples(&self) -> usize {
        ((self.duration_s * self.sample_rate_hz) + 1e-9).floor() as usize
    }
}

/// Everything besides the string and the sample that shapes one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Duration, warm-up and rate.
    pub timing: RunTiming,
    /// Divergence guard: largest total mechanical energy (J) before the run fails (`None`: none).
    pub max_energy_j: Option<f64>,
    /// Seeded additive sensor noise per surface channel.
    pub sensor_noise: ChannelNoise,
    /// Twin assembly settings.
    pub settings: TwinSettings,
    /// Settings of the severity metrics measured from the downhole truth.
    pub metric_settings: MetricSettings,
    /// Bands and fractions that turn those metrics into the run's label.
    pub label_thresholds: LabelThresholds,
}

/// Downhole truth at the output sample times.
#[derive(Debug, Default, Clone)]
pub struct Downhole {
    /// Time from the start of the recorded part, s.
    pub t: Vec<f64>,
    /// Bit angular speed, rad/s.
    pub bit_speed: Vec<f64>,
    /// Weight on bit (bottom contact force), N.
    pub wob: Vec<f64>,
    /// Bit–rock resisting torque, N·m.
    pub bit_torque: Vec<f64>,
    /// x displacement of the whirl segment, m.
    pub lat_x: Vec<f64>,
    /// y displacement of the whirl segment, m.
    pub lat_y: Vec<f64>,
    /// Whirl segment in wall contact.
    pub contact: Vec<bool>,
}

/// What one simulated run produced.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Label measured from the downhole truth.
    pub label: Label,
    /// The severity metrics the label was measured from.
    pub metrics: SeverityMetrics,
    /// Sampled (noisy) surface channels.
    pub surface: SurfaceChannels,
    /// Downhole truth.
    pub downhole: Downhole,
    /// Loads per requested interface, at the output sample times.
    pub loads: Vec<Vec<InterfaceLoads>>,
}

/// Simulates one run of `sample` on `spec`, recording the loads at `interfaces` (interface
/// indices, e.g. from [`super::named_interface`]). The error is the failure reason a `runs` row
/// records: the twin could not be built, diverged, or produced no samples.
pub fn simulate_run(
    spec: &StringSpec,
    sample: &ScenarioSample,
    options: &RunOptions,
    interfaces: &[usize],
) -> std::result::Result<RunData, String> {
    let timing = options.timing;
    let rate = timing.sample_rate_hz;
    let params = IntegrationParams {
        output_rate: rate * OVERSAMPLE as f64,
        max_energy: options.max_energy_j,
        ..IntegrationParams::default()
    };
    let mut twin = Twin::build(spec, sample, &options.settings, params).map_err(|e| e.to_string())?;
    // One extra output sample so that the surface filter has the last recorded sample's successor.
    let rec = twin.run(timing.warmup_s, timing.duration_s + 1.0 / rate, interfaces).map_err(|e| e.to_string())?;
    let t0 = rec.first().map(|r| r.t).ok_or("no samples recorded")?;
    let t: Vec<f64> = rec.iter().map(|r| r.t - t0).collect();
    let col = |f: fn(&TwinRecord) -> f64| rec.iter().map(f).collect::<Vec<f64>>();
    let vz = col(|r| r.top_axial_velocity);
    let accel = differentiate(&t, &vz).map_err(|e| e.to_string())?;
    let (current, angle, speed, hook, torque) = (
        col(|r| r.motor_current),
        col(|r| r.top_angle),
        col(|r| r.top_speed),
        col(|r| r.hook_load),
        col(|r| r.surface_torque),
    );
    let truth = SurfaceTruth {
        t: &t,
        motor_current: &current,
        axial_accel: &accel,
        top_angle: &angle,
        top_speed: &speed,
        hook_load: &hook,
        surface_torque: &torque,
    };
    let sensors = SensorConfig {
        sample_rate_hz: rate,
        seed: sample.run_seed,
        noise: options.sensor_noise,
        ..SensorConfig::default()
    };
    let mut surface = synthesize_surface(&truth, &sensors).map_err(|e| e.to_string())?;
    let n_out = timing.samples();
    surface.truncate(n_out);
    let mut d = Downhole::default();
    let mut loads = vec![Vec::new(); interfaces.len()];
    for (k, r) in rec.iter().step_by(OVERSAMPLE).take(n_out).enumerate() {
        d.t.push(k as f64 / rate);
        d.bit_speed.push(r.bit_speed);
        d.wob.push(r.wob);
        d.bit_torque.push(r.bit_torque);
        d.lat_x.push(r.lateral[0]);
        d.lat_y.push(r.lateral[1]);
        d.contact.push(r.whirl_contact);
        for (j, l) in r.loads.iter().enumerate() {
            loads[j].push(*l);
        }
    }
    // Over the same recorded samples, at the dense rate: impacts last a few ms.
    let dense = &rec[..(n_out * OVERSAMPLE).min(rec.len())];
    let (lx, ly): (Vec<f64>, Vec<f64>) = dense.iter().map(|r| (r.lateral[0], r.lateral[1])).unzip();
    let lateral_shock = lateral_shock_rms(&lx, &ly, 1.0 / (rate * OVERSAMPLE as f64)).map_err(|e| e.to_string())?;
    let window = DownholeWindow {
        dt: 1.0 / rate,
        bit_speed: &d.bit_speed,
        wob: &d.wob,
        lateral_x: &d.lat_x,
        lateral_y: &d.lat_y,
        contact: &d.contact,
        clearance: twin.sim.string().segments()[twin.whirl_segment].clearance,
        lateral_shock: Some(lateral_shock),
    };
    let metrics = SeverityMetrics::from_window(&window, &options.metric_settings).map_err(|e| e.to_string())?;
    let label = measure_label(&metrics, &options.label_thresholds);
    Ok(RunData { label, metrics, surface, downhole: d, loads })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(duration_s: f64, warmup_s: f64, sample_rate_hz: f64) -> RunTiming {
        RunTiming { duration_s, warmup_s, sample_rate_hz }
    }

    #[test]
    fn timing_checks_name_the_key() {
        assert!(timing(2.0, 1.0, 1000.0).check().is_ok());
        for (t, key) in [
            (timing(0.0, 1.0, 1000.0), "duration_s"),
            (timing(f64::NAN, 1.0, 1000.0), "duration_s"),
            (timing(2.0, -1.0, 1000.0), "warmup_s"),
            (timing(2.0, 1.0, 0.0), "sample_rate_hz"),
            (timing(2.0, 1.0, 20_001.0), "sample_rate_hz"),
            // 2 ms at 1 kHz is 2 samples: fewer than the 3 a derivative needs.
            (timing(0.002, 1.0, 1000.0), "duration_s"),
        ] {
            let e = t.check().unwrap_err().to_string();
            assert!(e.contains(&format!("`{key}`")), "{t:?}: {e}");
        }
    }

    #[test]
    fn samples_is_duration_times_rate_rounded_down() {
        // 2 s at 1 kHz: 2000 samples; 0.0105 s at 1 kHz: 10 (the 10.5th is not recorded); the
        // guard keeps 0.3 s · 10 Hz = 2.9999999999999996 at 3.
        assert_eq!(timing(2.0, 0.0, 1000.0).samples(), 2000);
        assert_eq!(timing(0.0105, 0.0, 1000.0).samples(), 10);
        assert_eq!(timing(0.3, 0.0, 10.0).samples(), 3);
    }
}
