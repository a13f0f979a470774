//! The `simulate` stage: scenario sets → labelled `runs`, `surface`, `loads` and `downhole` datasets.
//!
//! Each run samples its scenario ([`ScenarioSpec::sample`]), runs the [`Twin`] (top drive, hoist, bit–rock
//! law, cam/formation, imbalance on the mechanics), measures its label from downhole truth and records it
//! with the intended one. Runs are independent and simulated in parallel; results are sorted by `run_id`
//! before writing so bytes do not depend on the thread count. See docs/stages/simulate.md.

use std::path::PathBuf;

use arrow_array::RecordBatch;
use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::hash::json_sha256;
use crate::dataset::units::{field, plain_field, si_field};
use crate::physics::{InterfaceLoads, StringSpec};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::{
    ChannelNoise, DEFAULT_SAMPLE_RATE_HZ, DEFAULT_WARMUP_S, Downhole, Label, LabelThresholds, MetricSettings, RigSpec,
    RunData, RunOptions, RunTiming, ScenarioError, ScenarioSample, ScenarioSet, SeverityMetrics, SurfaceChannels,
    TwinSettings, named_interface, simulate_run,
};
use crate::stages::io::{Table, bools, floats, read_rig_document, repeated};
use crate::study::{patch_value, string_length_patch};

/// `[stages.simulate]` configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulateConfig {
    /// String definition (TOML, datasets/strings/); or give `rig`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub string: Option<PathBuf>,
    /// Rig file (TOML, datasets/rigs/, docs/your_rig.md) instead of `string`: its string, drive,
    /// friction radius and sensor noise, every run started from rest as `calibrate`'s are (e.g.
    /// a calibrated rig, `<out>/calibrated_rigs/<name>.toml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<PathBuf>,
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
    /// Label bands and fractions (`[stages.<name>.label_thresholds]`, any subset of the keys;
    /// defaults in docs/stages/simulate.md). Left out of the recorded configuration while at
    /// the defaults, so the run ids of a pipeline that does not set them do not change.
    #[serde(default, skip_serializing_if = "is_default")]
    pub label_thresholds: LabelThresholds,
    /// Settings of the severity metrics (`[stages.<name>.metric_settings]`), likewise.
    #[serde(default, skip_serializing_if = "is_default")]
    pub metric_settings: MetricSettings,
    /// A drilling trip whose depth grows from run to run (`[stages.<name>.depth]`, default: every
    /// run on the string as defined). Left out of the recorded configuration when absent, so run
    /// ids of pipelines without it do not change.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<TripDepth>,
}

/// Measured depth growing over a trip: run `k` is simulated on the string lengthened to
/// `start_m + k · step_m` by drill pipe added above the same BHA (the first `drill_pipe` line's
/// count, [`string_length_patch`]; so the depth moves in whole pipe elements). `k` counts the runs
/// round-robin over the selected scenarios (run 0 of every scenario in file order, then run 1, …),
/// so every label is drilled over the whole depth range, as on a trip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TripDepth {
    /// Measured depth of the first run (m).
    pub start_m: f64,
    /// Depth added per run (m, ≥ 0), e.g. one stand of about 28 m.
    pub step_m: f64,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// Default warm-up (s) of every stage that simulates.
pub(crate) fn default_warmup() -> f64 {
    DEFAULT_WARMUP_S
}
/// Default output sample rate (Hz) of every stage that simulates.
pub(crate) fn default_rate() -> f64 {
    DEFAULT_SAMPLE_RATE_HZ
}

/// Row order of the outputs, for `drilltwin merge`: every dataset is sorted by `run_id` (a run's
/// rows stay together, in time and location order); see [`crate::stages::merge_order`].
pub(crate) const MERGE_ORDER: &[(&str, &[&str])] =
    &[("runs", &["run_id"]), ("surface", &["run_id"]), ("loads", &["run_id"]), ("downhole", &["run_id"])];

/// The stage.
pub struct SimulateStage {
    cfg: SimulateConfig,
    seed: u64,
    spec: StringSpec,
    set: ScenarioSet,
    locations: Vec<(String, usize)>,
    /// The rig, when `rig` is given.
    rig: Option<RigSpec>,
    /// The input files as found ([`StageSpec::input_file`]): `string` (or `rig` and the string
    /// file it names), then `scenarios`.
    files: Vec<PathBuf>,
    /// SHA-256 of the string's (or the rig's, string inline) and the scenarios' content: what a
    /// run's identity depends on, not their paths.
    file_hashes: [String; 2],
    /// With `depth`: the string file as TOML (patched per run) and the selected scenarios' names
    /// in file order (a run's position in the trip).
    trip: Option<(toml::Value, Vec<String>)>,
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

/// Checks a simulation timing, naming the key: shared by `simulate` and the design studies,
/// which run the same simulations.
pub(crate) fn check_timing(spec: &StageSpec, timing: &RunTiming) -> Result<(), PipelineError> {
    timing.check().map_err(|e| match e {
        ScenarioError::InvalidParameter { name, reason, .. } => spec.problem(&[name.as_str()], reason),
        other => spec.problem(&[], other.to_string()),
    })
}

impl SimulateConfig {
    /// Duration, warm-up and rate as one value.
    pub fn timing(&self) -> RunTiming {
        RunTiming { duration_s: self.duration_s, warmup_s: self.warmup_s, sample_rate_hz: self.sample_rate_hz }
    }

    /// The options of every run of this configuration (without a rig file: the built-in drives).
    pub fn run_options(&self) -> RunOptions {
        RunOptions {
            timing: self.timing(),
            max_energy_j: self.max_energy_j,
            sensor_noise: self.sensor_noise,
            settings: TwinSettings::default(),
            metric_settings: self.metric_settings,
            label_thresholds: self.label_thresholds,
        }
    }

    /// The options with a rig file: its drive, friction radius, start from rest and sensor noise.
    fn rig_run_options(&self, rig: &RigSpec) -> Result<RunOptions, ScenarioError> {
        let from_rig = rig.run_options(self.duration_s, self.warmup_s)?;
        Ok(RunOptions { sensor_noise: rig.sensors.noise, settings: from_rig.settings, ..self.run_options() })
    }
}

impl SimulateStage {
    /// Factory for the registry: checks the configuration and both input files.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: SimulateConfig = spec.config()?;
        if cfg.runs_per_scenario == 0 {
            return Err(spec.problem(&["runs_per_scenario"], "must be at least 1"));
        }
        check_timing(spec, &cfg.timing())?;
        cfg.label_thresholds.check().map_err(|e| spec.problem(&["label_thresholds"], e.to_string()))?;
        if let Some(e) = cfg.max_energy_j
            && !(e.is_finite() && e > 0.0)
        {
            return Err(spec.problem(&["max_energy_j"], format!("must be a positive energy in J, got {e}")));
        }
        let hash = |key: &str, f: &PathBuf| {
            crate::dataset::hash::file_sha256(f).map_err(|e| spec.problem(&[key], e.to_string()))
        };
        let (sspec, rig, mut files, string_hash) = match (&cfg.string, &cfg.rig) {
            (Some(path), None) => {
                let file = spec.input_file(&["string"], path)?;
                let sspec: StringSpec = read_toml(spec, "string", &file)?;
                let h = hash("string", &file)?;
                (sspec, None, vec![file], h)
            }
            (None, Some(path)) => {
                let file = spec.input_file(&["rig"], path)?;
                let (doc, files) = read_rig_document(&file).map_err(|e| spec.problem(&["rig"], e))?;
                let rig = crate::calibrate::parse_rig(doc.clone())
                    .map_err(|e| spec.problem(&["rig"], format!("`{}`: {e}", file.display())))?;
                if cfg.sensor_noise != ChannelNoise::default() {
                    return Err(spec.problem(
                        &["sensor_noise"],
                        "with a rig file the sensor noise is the rig's ([sensors.noise] in the rig file); remove it here",
                    ));
                }
                // The rig's identity is its content with the string inline, whichever file held it.
                let h = json_sha256(&serde_json::to_value(&doc).map_err(|e| spec.problem(&["rig"], e.to_string()))?);
                (rig.string.clone(), Some(rig), files, h)
            }
            (Some(_), Some(_)) => return Err(spec.problem(&["rig"], "give either `string` or `rig`, not both")),
            (None, None) => {
                return Err(spec.problem(&["string"], "give `string` (a string file) or `rig` (a rig file)"));
            }
        };
        let string_key = if rig.is_some() { "rig" } else { "string" };
        let string =
            sspec.build().map_err(|e| spec.problem(&[string_key], format!("`{}`: {e}", files[0].display())))?;
        let scenarios_file = spec.input_file(&["scenarios"], &cfg.scenarios)?;
        let set: ScenarioSet = read_toml(spec, "scenarios", &scenarios_file)?;
        set.check().map_err(|e| spec.problem(&["scenarios"], format!("`{}`: {e}", cfg.scenarios.display())))?;
        if let Some(r) = &rig
            && let Some(sc) = set.scenarios.iter().find(|sc| sc.rig != r.kind)
        {
            return Err(spec.problem(
                &["scenarios"],
                format!(
                    "scenario `{}` is for rig kind {:?} but the rig file `{}` is {:?}",
                    sc.name, sc.rig, r.name, r.kind
                ),
            ));
        }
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
        let file_hashes = [string_hash, hash("scenarios", &scenarios_file)?];
        let trip = match (&cfg.depth, &rig) {
            (None, _) => None,
            (Some(_), Some(_)) => {
                return Err(spec.problem(&["depth"], "needs `string`: a rig file's string is not lengthened"));
            }
            (Some(d), None) => {
                if !(d.start_m.is_finite() && d.start_m > 0.0 && d.step_m.is_finite() && d.step_m >= 0.0) {
                    return Err(spec.problem(
                        &["depth"],
                        format!("start_m must be a positive and step_m a non-negative length in m, got {d:?}"),
                    ));
                }
                let raw: toml::Value = read_toml(spec, "string", &files[0])?;
                let names: Vec<String> = set
                    .scenarios
                    .iter()
                    .filter(|s| cfg.labels.as_ref().is_none_or(|l| l.iter().any(|l| l == s.intended_label.as_str())))
                    .map(|s| s.name.clone())
                    .collect();
                let last = (names.len() as u64 * cfg.runs_per_scenario).saturating_sub(1) as f64;
                for depth in [d.start_m, d.start_m + last * d.step_m] {
                    string_at_depth(&raw, depth).map_err(|e| spec.problem(&["depth"], e))?;
                }
                Some((raw, names))
            }
        };
        files.push(scenarios_file);
        Ok(Box::new(SimulateStage { cfg, seed, spec: sspec, set, locations, rig, files, file_hashes, trip }))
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
        let key = if self.rig.is_some() { "rig" } else { "string" };
        config[key] = serde_json::json!({ "sha256": self.file_hashes[0] });
        config["scenarios"] = serde_json::json!({ "sha256": self.file_hashes[1] });
        let v = serde_json::json!({
            "config": config, "seed": self.seed, "scenario": sample.scenario, "run_index": sample.run_index,
        });
        json_sha256(&v)[..16].to_string()
    }
}

/// The string file `raw` lengthened (or shortened) to `depth_m` by its first drill-pipe line.
fn string_at_depth(raw: &toml::Value, depth_m: f64) -> Result<StringSpec, String> {
    let (path, value) = string_length_patch(raw, depth_m).map_err(|e| e.to_string())?;
    let mut v = raw.clone();
    patch_value(&mut v, &path, &value).map_err(|e| e.to_string())?;
    let spec: StringSpec = v.try_into().map_err(|e: toml::de::Error| e.to_string())?;
    spec.build().map_err(|e| format!("string at {depth_m} m: {e}"))?;
    Ok(spec)
}

impl SimulateStage {
    /// The trip depth of `sample` (m), with `depth`.
    fn depth_of(&self, sample: &ScenarioSample) -> Option<f64> {
        let (d, (_, names)) = (self.cfg.depth?, self.trip.as_ref()?);
        let pos = names.iter().position(|n| *n == sample.scenario)? as u64;
        Some(d.start_m + (sample.run_index * names.len() as u64 + pos) as f64 * d.step_m)
    }

    /// Simulates one run on its string (lengthened to its trip depth with `depth`), recording the
    /// configured locations, which are looked up on that string (a longer pipe moves the BHA's
    /// interface indices). Returns the outcome and the built string's length.
    fn simulate(&self, sample: &ScenarioSample, options: &RunOptions) -> (Result<RunData, String>, f64) {
        let spec = match (self.depth_of(sample), &self.trip) {
            (Some(depth), Some((raw, _))) => match string_at_depth(raw, depth) {
                Ok(s) => std::borrow::Cow::Owned(s),
                Err(e) => return (Err(e), f64::NAN),
            },
            _ => std::borrow::Cow::Borrowed(&self.spec),
        };
        let string = match spec.build() {
            Ok(s) => s,
            Err(e) => return (Err(e.to_string()), f64::NAN),
        };
        let interfaces: Option<Vec<usize>> =
            self.locations.iter().map(|(name, _)| named_interface(&string, name)).collect();
        let Some(interfaces) = interfaces else {
            return (Err("a location is missing on the lengthened string".into()), string.length());
        };
        (simulate_run(&spec, sample, options, &interfaces), string.length())
    }
}

/// One finished (or failed) run.
struct RunResult {
    run_id: String,
    sample: ScenarioSample,
    outcome: Result<RunData, String>,
    /// Length of the run's built string: its measured depth (m).
    length_m: f64,
}

/// The `runs` columns, one row per run: identity, setpoints, timing, outcome, truth metrics.
fn runs_table(string: &str, timing: RunTiming) -> Table<[RunResult]> {
    let f = DataType::Float64;
    let string = string.to_string();
    let metric = |r: &RunResult, m: fn(&SeverityMetrics) -> f64| r.outcome.as_ref().ok().map(|d| m(&d.metrics));
    let n = |name: &str, unit: Option<&str>, d: &str| field(name, DataType::Float64, true, unit, d);
    Table::<[RunResult]>::new()
        .add_str(
            plain_field(
                "run_id",
                DataType::Utf8,
                "content-derived run id (SHA-256 of config with input files by content, seed, scenario, run index)",
            ),
            |r| &r.run_id,
        )
        .column(plain_field("string", DataType::Utf8, "string definition name"), move |rows| {
            repeated(rows.len(), &string)
        })
        .add_f64(
            si_field("string_length_m", f.clone(), "length of the built string: the measured depth of the run"),
            |r| r.length_m,
        )
        .add_str(plain_field("scenario", DataType::Utf8, "scenario name"), |r| &r.sample.scenario)
        .add_opt_str(
            field("label", DataType::Utf8, true, None, "label measured from downhole truth (null if the run failed)"),
            |r| r.outcome.as_ref().ok().map(|d| d.label.as_str()),
        )
        .add_str(plain_field("intended_label", DataType::Utf8, "label the scenario was designed to produce"), |r| {
            r.sample.intended_label.as_str()
        })
        .add_bool(plain_field("label_agrees", DataType::Boolean, "measured label equals the intended one"), |r| {
            r.outcome.as_ref().is_ok_and(|d| d.label == r.sample.intended_label)
        })
        .add_u64(plain_field("seed", DataType::UInt64, "base seed of the sweep"), |r| r.sample.base_seed)
        .add_u64(plain_field("run_index", DataType::UInt64, "run index within the scenario"), |r| r.sample.run_index)
        .add_f64(field("rpm_setpoint", f.clone(), false, Some("1/min"), "top-drive speed setpoint (rpm)"), |r| {
            r.sample.rpm
        })
        .add_f64(si_field("speed_setpoint_rad_s", f.clone(), "top-drive speed setpoint"), |r| r.sample.rpm_rad_s())
        .add_f64(si_field("wob_n", f.clone(), "nominal weight on bit"), |r| r.sample.wob_n)
        .add_f64(plain_field("mu_static", f.clone(), "bit static friction coefficient"), |r| r.sample.mu_static)
        .add_f64(plain_field("mu_kinetic", f.clone(), "bit kinetic friction coefficient"), |r| r.sample.mu_kinetic)
        .add_f64(si_field("stribeck_speed_rad_s", f.clone(), "Stribeck decay speed of the bit law"), |r| {
            r.sample.stribeck_speed_rad_s
        })
        .add_f64(field("imbalance_kg_m", f.clone(), false, Some("kg*m"), "mass imbalance m_u*e"), |r| {
            r.sample.imbalance_kg_m
        })
        .add_f64(si_field("mud_density_kg_m3", f.clone(), "drilling fluid density"), |r| r.sample.mud_density_kg_m3)
        .add_f64(field("mud_viscosity_pa_s", f.clone(), false, Some("Pa*s"), "drilling fluid viscosity"), |r| {
            r.sample.mud_viscosity_pa_s
        })
        .add_f64(si_field("formation_amplitude_m", f.clone(), "formation profile amplitude"), |r| {
            r.sample.formation_amplitude_m
        })
        .add_u32(plain_field("formation_lobes", DataType::UInt32, "formation profile lobes per revolution"), |r| {
            r.sample.formation_lobes
        })
        .add_f64(si_field("cam_lift_m", f.clone(), "lab cam lift (0 = disengaged)"), |r| r.sample.cam_lift_m)
        .add_f64(plain_field("wall_friction", f.clone(), "wall friction coefficient"), |r| r.sample.wall_friction)
        .add_f64(plain_field("bit_torque_ripple", f.clone(), "relative bit-torque ripple amplitude (0 = none)"), |r| {
            r.sample.bit_torque_ripple
        })
        .add_u32(
            plain_field("bit_torque_lobes", DataType::UInt32, "bit-torque ripple fluctuations per revolution"),
            |r| r.sample.bit_torque_lobes,
        )
        .add_f64(si_field("duration_s", f.clone(), "recorded duration"), move |_| timing.duration_s)
        .add_f64(si_field("sample_rate_hz", f.clone(), "output sample rate"), move |_| timing.sample_rate_hz)
        .add_str(
            plain_field("status", DataType::Utf8, "ok or failed"),
            |r| {
                if r.outcome.is_ok() { "ok" } else { "failed" }
            },
        )
        .add_opt_str(field("failure_reason", DataType::Utf8, true, None, "why the run failed (null if ok)"), |r| {
            r.outcome.as_ref().err().map(String::as_str)
        })
        .add_opt_f64(n("ssi", None, "stick-slip index of bit speed"), move |r| metric(r, |m| m.stick_slip_index))
        .add_opt_f64(n("sticking_fraction", None, "fraction of samples with the bit stuck"), move |r| {
            metric(r, |m| m.sticking_fraction)
        })
        .add_opt_f64(n("wob_fluctuation", None, "(WOB max - min)/(2 mean)"), move |r| metric(r, |m| m.wob_fluctuation))
        .add_opt_f64(n("lift_off_fraction", None, "fraction of samples with WOB <= 0"), move |r| {
            metric(r, |m| m.lift_off_fraction)
        })
        .add_opt_f64(n("contact_rate", None, "fraction of samples with the whirl segment in wall contact"), move |r| {
            metric(r, |m| m.contact_fraction)
        })
        .add_opt_f64(n("contact_events_per_second", Some("1/s"), "wall-contact events per second"), move |r| {
            metric(r, |m| m.contacts_per_second)
        })
        .add_opt_f64(n("precession_rate_rad_s", Some("rad/s"), "whirl precession rate, positive = forward"), move |r| {
            metric(r, |m| m.precession_rate)
        })
        .add_opt_f64(
            n(
                "orbit_ratio",
                None,
                "95th-percentile radial displacement of the whirl segment over its clearance (<= 1)",
            ),
            move |r| metric(r, |m| m.orbit_ratio),
        )
        .add_opt_f64(
            n(
                "whirl_index",
                None,
                "lateral shock / (bit speed² · clearance) while in wall contact, else 0: the whirl severity score",
            ),
            move |r| metric(r, |m| m.whirl_index),
        )
        .add_opt_f64(
            n(
                "lateral_shock_rms_m_s2",
                Some("m/s^2"),
                "RMS lateral acceleration of the whirl segment (truth, MWD lateral-shock analogue)",
            ),
            move |r| metric(r, |m| m.lateral_shock_rms),
        )
        .add_opt_f64(
            n("wob_mean_n", Some("N"), "mean downhole WOB over the recorded part (truth; wob_n is the setpoint)"),
            |r| truth_mean(r, |d| &d.downhole.wob),
        )
        .add_opt_f64(n("bit_speed_mean_rad_s", Some("rad/s"), "mean bit speed over the recorded part (truth)"), |r| {
            truth_mean(r, |d| &d.downhole.bit_speed)
        })
}

/// One run's series: the rows of `surface`, `downhole` or (per interface) `loads`.
struct RunSeries<'a, T: ?Sized> {
    run_id: &'a str,
    data: &'a T,
}

/// The `surface` columns: the sampled surface channels of one run.
fn surface_table<'a>() -> Table<RunSeries<'a, SurfaceChannels>> {
    let f = DataType::Float64;
    let ch = |get: fn(&SurfaceChannels) -> &Vec<f64>| {
        move |r: &RunSeries<'a, SurfaceChannels>| floats(get(r.data).iter().copied())
    };
    Table::new()
        .column(plain_field("run_id", DataType::Utf8, "run id"), |r: &RunSeries<'a, SurfaceChannels>| {
            repeated(r.data.t_s.len(), r.run_id)
        })
        .column(si_field("t_s", f.clone(), "time from the start of the recorded part"), ch(|s| &s.t_s))
        .column(si_field("motor_current_a", f.clone(), "top-drive armature current"), ch(|s| &s.motor_current_a))
        .column(
            si_field(
                "axial_accel_m_s2",
                f.clone(),
                "axial acceleration of the top (rig floor/platform), downward positive",
            ),
            ch(|s| &s.axial_accel_m_s2),
        )
        .column(si_field("rotary_speed_rad_s", f.clone(), "surface rotary speed"), ch(|s| &s.rotary_speed_rad_s))
        .column(
            si_field("hook_load_n", f.clone(), "hook load (negative: lab platform pushing down)"),
            ch(|s| &s.hook_load_n),
        )
        .column(si_field("surface_torque_nm", f, "torque at the top of the string"), ch(|s| &s.surface_torque_nm))
}

/// One interface's loads over a run.
struct InterfaceSeries<'a> {
    t: &'a [f64],
    location: &'a str,
    loads: &'a [InterfaceLoads],
}

/// The `loads` columns: the internal loads at one named interface over one run.
fn loads_table<'a>() -> Table<RunSeries<'a, InterfaceSeries<'a>>> {
    type R<'a> = RunSeries<'a, InterfaceSeries<'a>>;
    let f = DataType::Float64;
    let load = |get: fn(&InterfaceLoads) -> f64| move |r: &R<'a>| floats(r.data.loads.iter().map(get));
    Table::new()
        .column(plain_field("run_id", DataType::Utf8, "run id"), |r: &R<'a>| repeated(r.data.loads.len(), r.run_id))
        .column(si_field("t_s", f.clone(), "time from the start of the recorded part"), |r: &R<'a>| {
            floats(r.data.t.iter().copied().take(r.data.loads.len()))
        })
        .column(plain_field("location", DataType::Utf8, "named interface"), |r: &R<'a>| {
            repeated(r.data.loads.len(), r.data.location)
        })
        .column(si_field("bending_x_nm", f.clone(), "bending moment in the x-z plane"), load(|l| l.bending_xz))
        .column(si_field("bending_y_nm", f.clone(), "bending moment in the y-z plane"), load(|l| l.bending_yz))
        .column(si_field("shear_x_n", f.clone(), "shear force in x"), load(|l| l.shear_x))
        .column(si_field("shear_y_n", f.clone(), "shear force in y"), load(|l| l.shear_y))
        .column(si_field("axial_n", f.clone(), "axial force, tension positive"), load(|l| l.axial))
        .column(si_field("torque_nm", f, "torque"), load(|l| l.torque))
}

/// The `downhole` columns: the downhole truth of one run.
fn downhole_table<'a>() -> Table<RunSeries<'a, Downhole>> {
    type R<'a> = RunSeries<'a, Downhole>;
    let f = DataType::Float64;
    let ch = |get: fn(&Downhole) -> &Vec<f64>| move |r: &R<'a>| floats(get(r.data).iter().copied());
    Table::new()
        .column(plain_field("run_id", DataType::Utf8, "run id"), |r: &R<'a>| repeated(r.data.t.len(), r.run_id))
        .column(si_field("t_s", f.clone(), "time from the start of the recorded part"), ch(|h| &h.t))
        .column(si_field("bit_speed_rad_s", f.clone(), "bit angular speed"), ch(|h| &h.bit_speed))
        .column(si_field("wob_n", f.clone(), "weight on bit (bottom contact force)"), ch(|h| &h.wob))
        .column(si_field("bit_torque_nm", f.clone(), "bit-rock resisting torque"), ch(|h| &h.bit_torque))
        .column(si_field("lateral_disp_m", f.clone(), "radial displacement of the whirl segment"), |r: &R<'a>| {
            floats(r.data.lat_x.iter().zip(&r.data.lat_y).map(|(x, y)| x.hypot(*y)))
        })
        .column(si_field("lateral_x_m", f.clone(), "x displacement of the whirl segment"), ch(|h| &h.lat_x))
        .column(si_field("lateral_y_m", f, "y displacement of the whirl segment"), ch(|h| &h.lat_y))
        .column(plain_field("contact", DataType::Boolean, "whirl segment in wall contact"), |r: &R<'a>| {
            bools(r.data.contact.iter().copied())
        })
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
        let options = match &self.rig {
            Some(rig) => self
                .cfg
                .rig_run_options(rig)
                .map_err(|e| StageError::Invalid { key: "rig".into(), reason: e.to_string() })?,
            None => self.cfg.run_options(),
        };
        let mut results: Vec<RunResult> = samples
            .into_par_iter()
            .map(|sample| {
                let (outcome, length_m) = self.simulate(&sample, &options);
                bar.inc(1);
                RunResult { run_id: self.run_id(&sample), sample, outcome, length_m }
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
        let table = runs_table(&self.spec.name, self.cfg.timing());
        let mut w = ctx.writer("runs", table.schema(), &[])?;
        w.write(&[], &table.batch(results)?)?;
        ctx.commit(w)?;
        Ok(())
    }

    /// Writes `surface`, `downhole` and `loads`. Every (dataset, label) partition is an independent
    /// file, so the batches are built and the Parquet encoding runs in parallel over all of them (it
    /// is the stage's serial tail after the parallel simulation otherwise); each partition still sees
    /// its runs in id order, so the bytes do not depend on the thread count.
    fn write_series(&self, ctx: &mut StageContext, results: &[RunResult]) -> Result<(), StageError> {
        let mut ws = ctx.writer("surface", surface_table().schema(), &["label"])?;
        let mut wl = ctx.writer("loads", loads_table().schema(), &["label"])?;
        let mut wd = ctx.writer("downhole", downhole_table().schema(), &["label"])?;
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
        self.locations
            .iter()
            .zip(&d.loads)
            .map(|((name, _), loads)| {
                let series = InterfaceSeries { t: &d.downhole.t, location: name, loads };
                Ok(loads_table().batch(&RunSeries { run_id: &r.run_id, data: &series })?)
            })
            .collect()
    }
}

/// Mean of a downhole truth series of a run (null for a failed run).
fn truth_mean(r: &RunResult, series: fn(&RunData) -> &Vec<f64>) -> Option<f64> {
    r.outcome.as_ref().ok().map(series).filter(|x| !x.is_empty()).map(|x| x.iter().sum::<f64>() / x.len() as f64)
}

/// The run's `surface` batch.
fn surface_batches(_: &SimulateStage, r: &RunResult, d: &RunData) -> Result<Vec<RecordBatch>, StageError> {
    Ok(vec![surface_table().batch(&RunSeries { run_id: &r.run_id, data: &d.surface })?])
}

/// The run's `downhole` batch.
fn downhole_batches(_: &SimulateStage, r: &RunResult, d: &RunData) -> Result<Vec<RecordBatch>, StageError> {
    Ok(vec![downhole_table().batch(&RunSeries { run_id: &r.run_id, data: &d.downhole })?])
}
