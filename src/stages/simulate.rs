//! The `simulate` stage: scenario sets → labelled `runs`, `surface`, `loads` and `downhole` datasets.
//!
//! Each run samples its scenario ([`ScenarioSpec::sample`]), runs the [`Twin`] (top drive, hoist, bit–rock
//! law, cam/formation, imbalance on the mechanics), measures its label from downhole truth and records it
//! with the intended one. Runs are independent and simulated in parallel; results are sorted by `run_id`
//! before writing so bytes do not depend on the thread count. See docs/stages/simulate.md.

use std::path::PathBuf;
use std::sync::Arc;

use arrow::array::{ArrayRef, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::hash::json_sha256;
use crate::dataset::units::{field, plain_field, si_field};
use crate::physics::{IntegrationParams, InterfaceLoads, StringSpec};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::{
    ChannelNoise, DownholeWindow, Label, LabelThresholds, MetricSettings, ScenarioSample, ScenarioSet, SensorConfig,
    SeverityMetrics, SurfaceChannels, SurfaceTruth, Twin, TwinSettings, differentiate, lateral_shock_rms,
    measure_label, named_interface, synthesize_surface,
};
use crate::stages::io::{floats, repeated};

/// `[stages.simulate]` configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulateConfig {
    /// String definition (TOML, datasets/strings/).
    pub string: PathBuf,
    /// Scenario set (TOML, datasets/scenarios/).
    pub scenarios: PathBuf,
    /// Runs per scenario (≥ 1).
    pub runs_per_scenario: u64,
    /// Recorded duration per run (s, > 0).
    pub duration_s: f64,
    /// Discarded start transient (s, ≥ 0). Default 1.
    #[serde(default = "default_warmup")]
    pub warmup_s: f64,
    /// Output sample rate (Hz, > 0). Default 1000.
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
    /// Base seed (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Named interfaces whose internal loads go to `loads`.
    #[serde(default)]
    pub locations: Vec<String>,
    /// Only scenarios whose intended label is in this list (default: all).
    #[serde(default)]
    pub labels: Option<Vec<String>>,
    /// Divergence guard: largest total mechanical energy (J) before a run is declared failed (default none).
    #[serde(default)]
    pub max_energy_j: Option<f64>,
    /// Seeded additive sensor noise per surface channel (default: none). Real
    /// sensors are never noise-free, and noise-free training windows make the
    /// per-label models collapse onto near-deterministic signals.
    #[serde(default)]
    pub sensor_noise: ChannelNoise,
}

/// Default warm-up (s) of every stage that simulates.
pub(crate) fn default_warmup() -> f64 {
    1.0
}
/// Default output sample rate (Hz) of every stage that simulates.
pub(crate) fn default_rate() -> f64 {
    1000.0
}

/// Row order of the outputs, for `drilltwin merge`: every dataset is sorted by `run_id` (a run's
/// rows stay together, in time and location order); see [`crate::stages::merge_order`].
pub(crate) const MERGE_ORDER: &[(&str, &[&str])] =
    &[("runs", &["run_id"]), ("surface", &["run_id"]), ("loads", &["run_id"]), ("downhole", &["run_id"])];

/// Dense (simulation output) rate as a multiple of the sample rate: room for the anti-alias filter.
const OVERSAMPLE: usize = 4;

/// The stage.
pub struct SimulateStage {
    cfg: SimulateConfig,
    seed: u64,
    spec: StringSpec,
    set: ScenarioSet,
    locations: Vec<(String, usize)>,
    /// `string` and `scenarios` as read (see [`resolve`]).
    files: [PathBuf; 2],
    /// SHA-256 of the content of `files`: what a run's identity depends on, not their paths.
    file_hashes: [String; 2],
}

/// A relative input path that is missing from the working directory falls back to the source checkout
/// the binary was built from, so the built-in quickstart (`datasets/...` paths) runs from any directory.
pub(crate) fn resolve(path: &std::path::Path) -> PathBuf {
    if path.is_relative() && !path.exists() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
        if p.exists() {
            return p;
        }
    }
    path.to_path_buf()
}

fn read_toml<T: serde::de::DeserializeOwned>(
    spec: &StageSpec,
    key: &str,
    path: &std::path::Path,
) -> Result<T, PipelineError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| spec.problem(&[key], format!("cannot read `{}`: {e}", path.display())))?;
    toml::from_str(&text).map_err(|e| spec.problem(&[key], format!("invalid file `{}`: {e}", path.display())))
}

/// Checks the durations and the sample rate of a simulation configuration, naming the key: shared
/// by `simulate` and the design studies, which run the same simulations.
pub(crate) fn check_timing(spec: &StageSpec, cfg: &SimulateConfig) -> Result<(), PipelineError> {
    if !(cfg.duration_s.is_finite() && cfg.duration_s > 0.0) {
        return Err(
            spec.problem(&["duration_s"], format!("must be a positive number of seconds, got {}", cfg.duration_s))
        );
    }
    if !(cfg.warmup_s.is_finite() && cfg.warmup_s >= 0.0) {
        return Err(spec.problem(&["warmup_s"], format!("must be >= 0 s, got {}", cfg.warmup_s)));
    }
    if !(cfg.sample_rate_hz.is_finite() && cfg.sample_rate_hz > 0.0 && cfg.sample_rate_hz <= 20_000.0) {
        return Err(spec.problem(&["sample_rate_hz"], format!("must be in (0, 20000] Hz, got {}", cfg.sample_rate_hz)));
    }
    if cfg.duration_s * cfg.sample_rate_hz < 3.0 {
        return Err(spec.problem(&["duration_s"], "must hold at least 3 samples at sample_rate_hz"));
    }
    Ok(())
}

impl SimulateStage {
    /// Factory for the registry: checks the configuration and both input files.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: SimulateConfig = spec.config()?;
        if cfg.runs_per_scenario == 0 {
            return Err(spec.problem(&["runs_per_scenario"], "must be at least 1"));
        }
        check_timing(spec, &cfg)?;
        if let Some(e) = cfg.max_energy_j
            && !(e.is_finite() && e > 0.0)
        {
            return Err(spec.problem(&["max_energy_j"], format!("must be a positive energy in J, got {e}")));
        }
        let files = [resolve(&cfg.string), resolve(&cfg.scenarios)];
        let sspec: StringSpec = read_toml(spec, "string", &files[0])?;
        let string =
            sspec.build().map_err(|e| spec.problem(&["string"], format!("`{}`: {e}", cfg.string.display())))?;
        let set: ScenarioSet = read_toml(spec, "scenarios", &files[1])?;
        set.check().map_err(|e| spec.problem(&["scenarios"], format!("`{}`: {e}", cfg.scenarios.display())))?;
        if let Some(labels) = &cfg.labels {
            for l in labels {
                l.parse::<Label>().map_err(|e| spec.problem(&["labels"], e.to_string()))?;
            }
        }
        let mut locations = Vec::new();
        for name in &cfg.locations {
            let i = named_interface(&string, name).ok_or_else(|| {
                spec.problem(&["locations"], format!("unknown location `{name}` on string `{}`", sspec.name))
            })?;
            locations.push((name.clone(), i));
        }
        let seed = cfg.seed.unwrap_or(spec.meta.seed);
        let hash = |key: &str, f: &PathBuf| {
            crate::dataset::hash::file_sha256(f).map_err(|e| spec.problem(&[key], e.to_string()))
        };
        let file_hashes = [hash("string", &files[0])?, hash("scenarios", &files[1])?];
        Ok(Box::new(SimulateStage { cfg, seed, spec: sspec, set, locations, files, file_hashes }))
    }

    fn samples(&self) -> Result<Vec<ScenarioSample>, StageError> {
        let mut out = Vec::new();
        for s in &self.set.scenarios {
            if let Some(labels) = &self.cfg.labels
                && !labels.iter().any(|l| l == s.intended_label.as_str())
            {
                continue;
            }
            for i in 0..self.cfg.runs_per_scenario {
                out.push(s.sample(self.seed, i)?);
            }
        }
        Ok(out)
    }

    /// Content-derived run id: the configuration with the `string` and `scenarios` paths replaced
    /// by the SHA-256 of those files, the seed, the scenario and the run index. The same inputs
    /// give the same id (and so the same noise seeds and row order downstream) from any
    /// directory, checkout or machine.
    fn run_id(&self, sample: &ScenarioSample) -> String {
        let mut config = self.config();
        config["string"] = serde_json::json!({ "sha256": self.file_hashes[0] });
        config["scenarios"] = serde_json::json!({ "sha256": self.file_hashes[1] });
        let v = serde_json::json!({
            "config": config, "seed": self.seed, "scenario": sample.scenario, "run_index": sample.run_index,
        });
        json_sha256(&v)[..16].to_string()
    }
}

/// Downhole truth at the output sample times.
#[derive(Debug, Default)]
pub(crate) struct Downhole {
    pub(crate) t: Vec<f64>,
    pub(crate) bit_speed: Vec<f64>,
    pub(crate) wob: Vec<f64>,
    pub(crate) bit_torque: Vec<f64>,
    pub(crate) lat_x: Vec<f64>,
    pub(crate) lat_y: Vec<f64>,
    pub(crate) contact: Vec<bool>,
}

/// One finished (or failed) run.
struct RunResult {
    run_id: String,
    sample: ScenarioSample,
    outcome: Result<RunData, String>,
}

/// What one simulated run produced (shared with the `study` stages, which run the same code path).
pub(crate) struct RunData {
    pub(crate) label: Label,
    pub(crate) metrics: SeverityMetrics,
    pub(crate) surface: SurfaceChannels,
    pub(crate) downhole: Downhole,
    /// Loads per requested interface, at the output sample times.
    pub(crate) loads: Vec<Vec<InterfaceLoads>>,
}

/// Simulate one run of `sample` on `spec`; the error string is the failure reason.
pub(crate) fn simulate_run(
    spec: &StringSpec,
    sample: &ScenarioSample,
    cfg: &SimulateConfig,
    settings: &TwinSettings,
    interfaces: &[usize],
) -> Result<RunData, String> {
    let rate = cfg.sample_rate_hz;
    let params = IntegrationParams {
        output_rate: rate * OVERSAMPLE as f64,
        max_energy: cfg.max_energy_j,
        ..IntegrationParams::default()
    };
    let mut twin = Twin::build(spec, sample, settings, params).map_err(|e| e.to_string())?;
    let rec = twin.run(cfg.warmup_s, cfg.duration_s + 1.0 / rate, interfaces).map_err(|e| e.to_string())?;
    let t0 = rec.first().map(|r| r.t).ok_or("no samples recorded")?;
    let t: Vec<f64> = rec.iter().map(|r| r.t - t0).collect();
    let col = |f: fn(&crate::scenario::TwinRecord) -> f64| rec.iter().map(f).collect::<Vec<f64>>();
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
        noise: cfg.sensor_noise,
        ..SensorConfig::default()
    };
    let mut surface = synthesize_surface(&truth, &sensors).map_err(|e| e.to_string())?;
    let n_out = ((cfg.duration_s * rate) + 1e-9).floor() as usize;
    truncate_surface(&mut surface, n_out);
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
    let metrics = SeverityMetrics::from_window(&window, &MetricSettings::default()).map_err(|e| e.to_string())?;
    let label = measure_label(&metrics, &LabelThresholds::default());
    Ok(RunData { label, metrics, surface, downhole: d, loads })
}

fn truncate_surface(s: &mut SurfaceChannels, n: usize) {
    for v in [
        &mut s.t_s,
        &mut s.motor_current_a,
        &mut s.axial_accel_m_s2,
        &mut s.rotary_speed_rad_s,
        &mut s.hook_load_n,
        &mut s.surface_torque_nm,
    ] {
        v.truncate(n);
    }
}

fn runs_schema() -> SchemaRef {
    let f = DataType::Float64;
    let n = |name: &str, unit: Option<&str>, d: &str| field(name, DataType::Float64, true, unit, d);
    Arc::new(Schema::new(vec![
        plain_field(
            "run_id",
            DataType::Utf8,
            "content-derived run id (SHA-256 of config with input files by content, seed, scenario, run index)",
        ),
        plain_field("string", DataType::Utf8, "string definition name"),
        plain_field("scenario", DataType::Utf8, "scenario name"),
        field("label", DataType::Utf8, true, None, "label measured from downhole truth (null if the run failed)"),
        plain_field("intended_label", DataType::Utf8, "label the scenario was designed to produce"),
        plain_field("label_agrees", DataType::Boolean, "measured label equals the intended one"),
        plain_field("seed", DataType::UInt64, "base seed of the sweep"),
        plain_field("run_index", DataType::UInt64, "run index within the scenario"),
        field("rpm_setpoint", f.clone(), false, Some("1/min"), "top-drive speed setpoint (rpm)"),
        si_field("speed_setpoint_rad_s", f.clone(), "top-drive speed setpoint"),
        si_field("wob_n", f.clone(), "nominal weight on bit"),
        plain_field("mu_static", f.clone(), "bit static friction coefficient"),
        plain_field("mu_kinetic", f.clone(), "bit kinetic friction coefficient"),
        si_field("stribeck_speed_rad_s", f.clone(), "Stribeck decay speed of the bit law"),
        field("imbalance_kg_m", f.clone(), false, Some("kg*m"), "mass imbalance m_u*e"),
        si_field("mud_density_kg_m3", f.clone(), "drilling fluid density"),
        field("mud_viscosity_pa_s", f.clone(), false, Some("Pa*s"), "drilling fluid viscosity"),
        si_field("formation_amplitude_m", f.clone(), "formation profile amplitude"),
        plain_field("formation_lobes", DataType::UInt32, "formation profile lobes per revolution"),
        si_field("cam_lift_m", f.clone(), "lab cam lift (0 = disengaged)"),
        plain_field("wall_friction", f.clone(), "wall friction coefficient"),
        plain_field("bit_torque_ripple", f.clone(), "relative bit-torque ripple amplitude (0 = none)"),
        plain_field("bit_torque_lobes", DataType::UInt32, "bit-torque ripple fluctuations per revolution"),
        si_field("duration_s", f.clone(), "recorded duration"),
        si_field("sample_rate_hz", f.clone(), "output sample rate"),
        plain_field("status", DataType::Utf8, "ok or failed"),
        field("failure_reason", DataType::Utf8, true, None, "why the run failed (null if ok)"),
        n("ssi", None, "stick-slip index of bit speed"),
        n("sticking_fraction", None, "fraction of samples with the bit stuck"),
        n("wob_fluctuation", None, "(WOB max - min)/(2 mean)"),
        n("lift_off_fraction", None, "fraction of samples with WOB <= 0"),
        n("contact_rate", None, "fraction of samples with the whirl segment in wall contact"),
        n("contact_events_per_second", Some("1/s"), "wall-contact events per second"),
        n("precession_rate_rad_s", Some("rad/s"), "whirl precession rate, positive = forward"),
        n("orbit_ratio", None, "95th-percentile radial displacement of the whirl segment over its clearance (<= 1)"),
        n(
            "whirl_index",
            None,
            "lateral shock / (bit speed² · clearance) while in wall contact, else 0: the whirl severity score",
        ),
        n(
            "lateral_shock_rms_m_s2",
            Some("m/s^2"),
            "RMS lateral acceleration of the whirl segment (truth, MWD lateral-shock analogue)",
        ),
        n("wob_mean_n", Some("N"), "mean downhole WOB over the recorded part (truth; wob_n is the setpoint)"),
        n("bit_speed_mean_rad_s", Some("rad/s"), "mean bit speed over the recorded part (truth)"),
    ]))
}

fn surface_schema() -> SchemaRef {
    let f = DataType::Float64;
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "run id"),
        si_field("t_s", f.clone(), "time from the start of the recorded part"),
        si_field("motor_current_a", f.clone(), "top-drive armature current"),
        si_field(
            "axial_accel_m_s2",
            f.clone(),
            "axial acceleration of the top (rig floor/platform), downward positive",
        ),
        si_field("rotary_speed_rad_s", f.clone(), "surface rotary speed"),
        si_field("hook_load_n", f.clone(), "hook load (negative: lab platform pushing down)"),
        si_field("surface_torque_nm", f, "torque at the top of the string"),
    ]))
}

fn loads_schema() -> SchemaRef {
    let f = DataType::Float64;
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "run id"),
        si_field("t_s", f.clone(), "time from the start of the recorded part"),
        plain_field("location", DataType::Utf8, "named interface"),
        si_field("bending_x_nm", f.clone(), "bending moment in the x-z plane"),
        si_field("bending_y_nm", f.clone(), "bending moment in the y-z plane"),
        si_field("shear_x_n", f.clone(), "shear force in x"),
        si_field("shear_y_n", f.clone(), "shear force in y"),
        si_field("axial_n", f.clone(), "axial force, tension positive"),
        si_field("torque_nm", f, "torque"),
    ]))
}

fn downhole_schema() -> SchemaRef {
    let f = DataType::Float64;
    Arc::new(Schema::new(vec![
        plain_field("run_id", DataType::Utf8, "run id"),
        si_field("t_s", f.clone(), "time from the start of the recorded part"),
        si_field("bit_speed_rad_s", f.clone(), "bit angular speed"),
        si_field("wob_n", f.clone(), "weight on bit (bottom contact force)"),
        si_field("bit_torque_nm", f.clone(), "bit-rock resisting torque"),
        si_field("lateral_disp_m", f.clone(), "radial displacement of the whirl segment"),
        si_field("lateral_x_m", f.clone(), "x displacement of the whirl segment"),
        si_field("lateral_y_m", f, "y displacement of the whirl segment"),
        plain_field("contact", DataType::Boolean, "whirl segment in wall contact"),
    ]))
}

impl Stage for SimulateStage {
    fn name(&self) -> &str {
        "simulate"
    }
    fn inputs(&self) -> Vec<StageInput> {
        self.files.iter().map(|f| StageInput::File(f.clone())).collect()
    }
    fn outputs(&self) -> Vec<String> {
        ["runs", "surface", "loads", "downhole"].iter().map(|s| s.to_string()).collect()
    }
    fn config(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.cfg).unwrap_or_default();
        v["seed"] = serde_json::json!(self.seed);
        v
    }
    fn shardable(&self) -> bool {
        true
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let mut samples = self.samples()?;
        if let Some(shard) = ctx.shard() {
            samples.retain(|s| shard.contains(&self.run_id(s)));
        }
        let bar = crate::progress::bar(samples.len() as u64, "simulate");
        let interfaces: Vec<usize> = self.locations.iter().map(|l| l.1).collect();
        let mut results: Vec<RunResult> = samples
            .into_par_iter()
            .map(|sample| {
                let outcome = simulate_run(&self.spec, &sample, &self.cfg, &TwinSettings::default(), &interfaces);
                bar.inc(1);
                RunResult { run_id: self.run_id(&sample), sample, outcome }
            })
            .collect();
        bar.finish_and_clear();
        results.sort_by(|a, b| a.run_id.cmp(&b.run_id));
        for r in &results {
            match &r.outcome {
                Ok(d) => tracing::info!(
                    scenario = %r.sample.scenario, run = r.sample.run_index, label = %d.label,
                    agrees = d.label == r.sample.intended_label, ssi = d.metrics.stick_slip_index,
                    wob_fluct = d.metrics.wob_fluctuation, lift_off = d.metrics.lift_off_fraction,
                    contact = d.metrics.contact_fraction, precession = d.metrics.precession_rate, "run"
                ),
                Err(e) => {
                    tracing::warn!(scenario = %r.sample.scenario, run = r.sample.run_index, reason = %e, "run failed")
                }
            }
        }
        self.write_runs(ctx, &results)?;
        self.write_series(ctx, &results)?;
        Ok(())
    }
}

impl SimulateStage {
    fn write_runs(&self, ctx: &mut StageContext, results: &[RunResult]) -> Result<(), StageError> {
        let schema = runs_schema();
        let n = results.len();
        let s = |f: fn(&ScenarioSample) -> f64| floats(results.iter().map(|r| f(&r.sample)));
        let m = |f: fn(&SeverityMetrics) -> f64| -> ArrayRef {
            Arc::new(Float64Array::from(
                results.iter().map(|r| r.outcome.as_ref().ok().map(|d| f(&d.metrics))).collect::<Vec<_>>(),
            ))
        };
        let label: Vec<Option<&str>> =
            results.iter().map(|r| r.outcome.as_ref().ok().map(|d| d.label.as_str())).collect();
        let cols: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(results.iter().map(|r| r.run_id.as_str()))),
            repeated(n, &self.spec.name),
            Arc::new(StringArray::from_iter_values(results.iter().map(|r| r.sample.scenario.as_str()))),
            Arc::new(StringArray::from(label)),
            Arc::new(StringArray::from_iter_values(results.iter().map(|r| r.sample.intended_label.as_str()))),
            Arc::new(BooleanArray::from(
                results
                    .iter()
                    .map(|r| r.outcome.as_ref().map(|d| d.label == r.sample.intended_label).unwrap_or(false))
                    .collect::<Vec<_>>(),
            )),
            Arc::new(UInt64Array::from_iter_values(results.iter().map(|r| r.sample.base_seed))),
            Arc::new(UInt64Array::from_iter_values(results.iter().map(|r| r.sample.run_index))),
            s(|x| x.rpm),
            s(|x| x.rpm_rad_s()),
            s(|x| x.wob_n),
            s(|x| x.mu_static),
            s(|x| x.mu_kinetic),
            s(|x| x.stribeck_speed_rad_s),
            s(|x| x.imbalance_kg_m),
            s(|x| x.mud_density_kg_m3),
            s(|x| x.mud_viscosity_pa_s),
            s(|x| x.formation_amplitude_m),
            Arc::new(UInt32Array::from_iter_values(results.iter().map(|r| r.sample.formation_lobes))),
            s(|x| x.cam_lift_m),
            s(|x| x.wall_friction),
            s(|x| x.bit_torque_ripple),
            Arc::new(UInt32Array::from_iter_values(results.iter().map(|r| r.sample.bit_torque_lobes))),
            floats(std::iter::repeat_n(self.cfg.duration_s, n)),
            floats(std::iter::repeat_n(self.cfg.sample_rate_hz, n)),
            Arc::new(StringArray::from_iter_values(
                results.iter().map(|r| if r.outcome.is_ok() { "ok" } else { "failed" }),
            )),
            Arc::new(StringArray::from(results.iter().map(|r| r.outcome.as_ref().err().cloned()).collect::<Vec<_>>())),
            m(|x| x.stick_slip_index),
            m(|x| x.sticking_fraction),
            m(|x| x.wob_fluctuation),
            m(|x| x.lift_off_fraction),
            m(|x| x.contact_fraction),
            m(|x| x.contacts_per_second),
            m(|x| x.precession_rate),
            m(|x| x.orbit_ratio),
            m(|x| x.whirl_index),
            m(|x| x.lateral_shock_rms),
            truth_mean(results, |d| &d.downhole.wob),
            truth_mean(results, |d| &d.downhole.bit_speed),
        ];
        let mut w = ctx.writer("runs", schema.clone(), &[])?;
        w.write(&[], &RecordBatch::try_new(schema, cols)?)?;
        ctx.commit(w)?;
        Ok(())
    }

    /// Writes `surface`, `downhole` and `loads`. Every (dataset, label) partition is an independent
    /// file, so the batches are built and the Parquet encoding runs in parallel over all of them (it
    /// is the stage's serial tail after the parallel simulation otherwise); each partition still sees
    /// its runs in id order, so the bytes do not depend on the thread count.
    fn write_series(&self, ctx: &mut StageContext, results: &[RunResult]) -> Result<(), StageError> {
        let mut ws = ctx.writer("surface", surface_schema(), &["label"])?;
        let mut wl = ctx.writer("loads", loads_schema(), &["label"])?;
        let mut wd = ctx.writer("downhole", downhole_schema(), &["label"])?;
        // Partition order: labels in canonical order, runs by id within a label.
        let by_label: Vec<(Label, Vec<(&RunResult, &RunData)>)> = Label::ALL
            .into_iter()
            .map(|label| {
                let runs = results
                    .iter()
                    .filter_map(|r| match &r.outcome {
                        Ok(d) if d.label == label => Some((r, d)),
                        _ => None,
                    })
                    .collect();
                (label, runs)
            })
            .collect();
        // Each partition's batches are built on the worker that encodes it, one run at a time, so
        // the Arrow copy of a run's series lives only while that run is being encoded.
        type Batches = fn(&SimulateStage, &RunResult, &RunData) -> Result<Vec<RecordBatch>, StageError>;
        let partitions = |batches: Batches| {
            by_label
                .iter()
                .map(|(label, runs)| {
                    let lazy = runs.iter().flat_map(move |(r, d)| match batches(self, r, d) {
                        Ok(v) => v.into_iter().map(Ok).collect::<Vec<_>>(),
                        Err(e) => vec![Err(e)],
                    });
                    (vec![label.as_str().to_string()], lazy)
                })
                .collect::<Vec<_>>()
        };
        let (surface, (downhole, loads)) = rayon::join(
            || ws.write_partitions(partitions(surface_batches)),
            || {
                rayon::join(
                    || wd.write_partitions(partitions(downhole_batches)),
                    || wl.write_partitions(partitions(Self::loads_batches)),
                )
            },
        );
        surface?;
        downhole?;
        loads?;
        ctx.commit(ws)?;
        ctx.commit(wl)?;
        ctx.commit(wd)?;
        Ok(())
    }

    /// One `loads` batch per configured interface of a run.
    fn loads_batches(&self, r: &RunResult, d: &RunData) -> Result<Vec<RecordBatch>, StageError> {
        let ls = loads_schema();
        let t = &d.downhole.t;
        self.locations
            .iter()
            .zip(&d.loads)
            .map(|((name, _), l)| {
                let n = l.len();
                Ok(RecordBatch::try_new(
                    ls.clone(),
                    vec![
                        repeated(n, &r.run_id),
                        floats(t.iter().copied().take(n)),
                        repeated(n, name),
                        floats(l.iter().map(|x| x.bending_xz)),
                        floats(l.iter().map(|x| x.bending_yz)),
                        floats(l.iter().map(|x| x.shear_x)),
                        floats(l.iter().map(|x| x.shear_y)),
                        floats(l.iter().map(|x| x.axial)),
                        floats(l.iter().map(|x| x.torque)),
                    ],
                )?)
            })
            .collect()
    }
}

/// Per-run mean of a downhole truth series (null for a failed run).
fn truth_mean(results: &[RunResult], series: fn(&RunData) -> &Vec<f64>) -> ArrayRef {
    Arc::new(Float64Array::from(
        results
            .iter()
            .map(|r| {
                r.outcome
                    .as_ref()
                    .ok()
                    .map(series)
                    .filter(|x| !x.is_empty())
                    .map(|x| x.iter().sum::<f64>() / x.len() as f64)
            })
            .collect::<Vec<_>>(),
    ))
}

/// The run's `surface` batch.
fn surface_batches(_: &SimulateStage, r: &RunResult, d: &RunData) -> Result<Vec<RecordBatch>, StageError> {
    let s = &d.surface;
    let n = s.t_s.len();
    Ok(vec![RecordBatch::try_new(
        surface_schema(),
        vec![
            repeated(n, &r.run_id),
            floats(s.t_s.iter().copied()),
            floats(s.motor_current_a.iter().copied()),
            floats(s.axial_accel_m_s2.iter().copied()),
            floats(s.rotary_speed_rad_s.iter().copied()),
            floats(s.hook_load_n.iter().copied()),
            floats(s.surface_torque_nm.iter().copied()),
        ],
    )?])
}

/// The run's `downhole` batch.
fn downhole_batches(_: &SimulateStage, r: &RunResult, d: &RunData) -> Result<Vec<RecordBatch>, StageError> {
    let h = &d.downhole;
    let n = h.t.len();
    Ok(vec![RecordBatch::try_new(
        downhole_schema(),
        vec![
            repeated(n, &r.run_id),
            floats(h.t.iter().copied()),
            floats(h.bit_speed.iter().copied()),
            floats(h.wob.iter().copied()),
            floats(h.bit_torque.iter().copied()),
            floats(h.lat_x.iter().zip(&h.lat_y).map(|(x, y)| x.hypot(*y))),
            floats(h.lat_x.iter().copied()),
            floats(h.lat_y.iter().copied()),
            Arc::new(BooleanArray::from(h.contact.clone())),
        ],
    )?])
}
