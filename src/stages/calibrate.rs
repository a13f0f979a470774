//! The `calibrate` stage: `recordings`, `recording_surface` + a rig file → a calibrated rig file
//! (`<out>/calibrated_rigs/<rig>.toml`) and the `calibration`, `calibration_trace`,
//! `calibration_fit` and `calibration_signals` datasets.
//!
//! The stage reads the ingested recordings and the rig file, measures each recording's
//! signature, and hands the fit to [`crate::calibrate`]; see docs/stages/calibrate.md.

use std::collections::BTreeMap;
use std::path::PathBuf;

use arrow_schema::DataType;
use serde::{Deserialize, Serialize};

use crate::calibrate::signature::standard_errors;
use crate::calibrate::{
    Evaluation, Feature, FitSettings, FreeParameter, IdentifySettings, RigObjective, Signals, Target, TargetFeature,
    fit, identifiability, parse_rig, signature,
};
use crate::dataset::units::{field, plain_field, si_field};
use crate::features::SurfaceSeries;
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::stages::classify::{read_recordings, read_surface};
pub use crate::stages::io::read_rig_document;
use crate::stages::io::{Table, write_atomic};

/// `[stages.calibrate]` configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrateConfig {
    /// Rig file (datasets/rigs/*.toml) whose parameters are fitted.
    pub rig: PathBuf,
    /// Free parameters, with bounds (`[[stages.calibrate.parameters]]`).
    pub parameters: Vec<FreeParameter>,
    /// Features to match (default: every feature the recordings' channels allow).
    #[serde(default)]
    pub features: Option<Vec<String>>,
    /// Tolerance overrides per feature, in the feature's unit (default: the feature's standard
    /// error, floored at [`Feature::tolerance_floor`]).
    #[serde(default)]
    pub tolerances: BTreeMap<String, f64>,
    /// Simulated duration per twin run (s) after the warm-up; default 15.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Discarded start transient per run (s); default 10. It must cover the build-up of the
    /// limit cycle from rest (about 10 s on the torsional test rig template, where steady rotation
    /// is weakly unstable and the oscillation grows over many periods).
    #[serde(default = "default_warmup")]
    pub warmup_s: f64,
    /// Set each run's speed setpoint to its recording's mean surface speed (a PI speed loop
    /// has no steady-state error); default true. Off when `operating.rpm` is a free parameter.
    #[serde(default = "yes")]
    pub setpoint_from_recording: bool,
    /// Search settings.
    #[serde(default)]
    pub fit: FitSettings,
    /// Identifiability settings.
    #[serde(default)]
    pub identify: IdentifySettings,
    /// Seconds of recorded and simulated signals written to `calibration_signals`; default 10.
    #[serde(default = "default_signal_s")]
    pub signals_s: f64,
    /// Seed (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
}

fn default_duration() -> f64 {
    15.0
}
fn default_warmup() -> f64 {
    10.0
}
fn default_signal_s() -> f64 {
    10.0
}
fn yes() -> bool {
    true
}

/// The stage.
pub struct CalibrateStage {
    cfg: CalibrateConfig,
    seed: u64,
    /// The rig file and, if it names its string by path, the string file.
    files: Vec<PathBuf>,
    /// The rig document, its string inline.
    document: toml::Value,
    features: Option<Vec<Feature>>,
    tolerances: BTreeMap<Feature, f64>,
}

impl CalibrateStage {
    /// Builds the stage from its pipeline table: the rig file must parse and check, every
    /// parameter's key must exist in it and its bounds be valid.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: CalibrateConfig = spec.config()?;
        let seed = cfg.seed.unwrap_or(spec.meta.seed);
        let rig_path = spec.input_file(&["rig"], &cfg.rig)?;
        let (document, files) = read_rig_document(&rig_path).map_err(|e| spec.problem(&["rig"], e))?;
        parse_rig(document.clone()).map_err(|e| spec.problem(&["rig"], format!("`{}`: {e}", rig_path.display())))?;
        if cfg.parameters.is_empty() {
            return Err(spec.problem(
                &["parameters"],
                "list at least one free parameter ([[stages.<name>.parameters]] key/min/max)",
            ));
        }
        for (i, p) in cfg.parameters.iter().enumerate() {
            p.check().map_err(|e| spec.problem(&["parameters"], format!("parameter {i} (`{}`): {e}", p.key)))?;
            if cfg.parameters[..i].iter().any(|q| q.key == p.key) {
                return Err(spec.problem(&["parameters"], format!("parameter `{}` is listed twice", p.key)));
            }
            let mut probe = document.clone();
            crate::study::patch_value(&mut probe, &p.key, &toml::Value::Float(p.value(0.5)))
                .and_then(|_| {
                    parse_rig(probe)
                        .map_err(|e| crate::study::StudyError::Patch { path: p.key.clone(), reason: e.to_string() })
                })
                .map_err(|e| {
                    spec.problem(&["parameters"], format!("parameter {i}: {e} (in `{}`)", rig_path.display()))
                })?;
        }
        let features = match &cfg.features {
            None => None,
            Some(names) => Some(
                names
                    .iter()
                    .map(|n| Feature::parse(n).ok_or_else(|| spec.problem(&["features"], unknown_feature(n))))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
        };
        let mut tolerances = BTreeMap::new();
        for (n, &t) in &cfg.tolerances {
            let f = Feature::parse(n).ok_or_else(|| spec.problem(&["tolerances", n], unknown_feature(n)))?;
            if !(t.is_finite() && t > 0.0) {
                return Err(spec.problem(&["tolerances", n], format!("must be a positive number, got {t}")));
            }
            tolerances.insert(f, t);
        }
        cfg.fit.check().map_err(|e| spec.problem(&["fit"], e.to_string()))?;
        for (key, v) in [("duration_s", cfg.duration_s), ("signals_s", cfg.signals_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(spec.problem(&[key], format!("must be a positive number of seconds, got {v}")));
            }
        }
        if !(cfg.warmup_s.is_finite() && cfg.warmup_s >= 0.0) {
            return Err(spec.problem(&["warmup_s"], "must be >= 0 s"));
        }
        if cfg.duration_s < 2.0 * crate::calibrate::signature::SSI_WINDOW_S {
            return Err(spec.problem(
                &["duration_s"],
                format!(
                    "must be at least {} s (two stick-slip index windows)",
                    2.0 * crate::calibrate::signature::SSI_WINDOW_S
                ),
            ));
        }
        let m = cfg.identify.max_relative_uncertainty;
        if !(m.is_finite() && m > 0.0) {
            return Err(spec.problem(&["identify", "max_relative_uncertainty"], "must be a positive number"));
        }
        Ok(Box::new(CalibrateStage { cfg, seed, files, document, features, tolerances }))
    }
}

fn unknown_feature(name: &str) -> String {
    let known: Vec<&str> = Feature::ALL.iter().map(|f| f.name()).collect();
    format!("unknown feature `{name}` (known: {known:?})")
}

/// The longest stretch of a recording outside gaps with every channel in `needed` present, as
/// contiguous samples, and its sample rate.
fn longest_stretch(s: &SurfaceSeries, needed: &[&str]) -> Option<(usize, usize, f64)> {
    let n = s.t_s.len();
    let ok = |i: usize| !s.in_gap[i] && needed.iter().all(|c| s.channels.get(*c).is_some_and(|v| v[i].is_some()));
    let (mut best, mut start) = ((0, 0), None);
    for i in 0..=n {
        match (i < n && ok(i), start) {
            (true, None) => start = Some(i),
            (false, Some(a)) => {
                if i - a > best.1 - best.0 {
                    best = (a, i);
                }
                start = None;
            }
            _ => {}
        }
    }
    let (a, b) = best;
    if b - a < 3 {
        return None;
    }
    let mut steps: Vec<f64> = s.t_s[a..b].windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let dt = steps[steps.len() / 2];
    (dt > 0.0).then_some((a, b, 1.0 / dt))
}

const SPEED: &str = "rotary_speed_rad_s";
const TORQUE: &str = "surface_torque_nm";
const BIT: &str = "bit_speed_rad_s";

/// One recording's measured signals.
struct Recorded {
    recording_id: String,
    path: String,
    rate_hz: f64,
    t_s: Vec<f64>,
    speed: Vec<f64>,
    torque: Option<Vec<f64>>,
    bit_speed: Option<Vec<f64>>,
}

/// One row of `calibration`.
struct ParameterRow {
    key: String,
    scale: &'static str,
    min: f64,
    max: f64,
    initial: f64,
    value: f64,
    relative_uncertainty: f64,
    identifiable: bool,
    note: String,
}

/// One row of `calibration_fit`.
struct FitRow {
    recording_id: String,
    target: TargetFeature,
    simulated: Option<f64>,
}

/// Rows of `calibration_trace` (one per evaluation and parameter).
struct TraceRow {
    evaluation: i64,
    phase: &'static str,
    start: Option<i64>,
    objective: f64,
    error: Option<String>,
    parameter: String,
    value: f64,
}

/// Rows of `calibration_signals`.
struct SignalRow {
    recording_id: String,
    source: &'static str,
    t_s: f64,
    speed: f64,
    torque: Option<f64>,
    bit_speed: Option<f64>,
}

fn parameters_table() -> Table<[ParameterRow]> {
    Table::<[ParameterRow]>::new()
        .add_str(plain_field("parameter", DataType::Utf8, "dotted key of the rig file"), |r| &r.key)
        .add_str(plain_field("scale", DataType::Utf8, "search scale: log or linear"), |r| r.scale)
        .add_f64(plain_field("min", DataType::Float64, "lower bound, in the key's unit (docs/your_rig.md)"), |r| r.min)
        .add_f64(plain_field("max", DataType::Float64, "upper bound, in the key's unit"), |r| r.max)
        .add_f64(plain_field("initial", DataType::Float64, "value in the rig file before calibration"), |r| r.initial)
        .add_f64(plain_field("value", DataType::Float64, "calibrated value (the best fit found)"), |r| r.value)
        .add_f64(
            field(
                "relative_uncertainty",
                DataType::Float64,
                false,
                Some("1"),
                "relative change that worsens the fit by one tolerance, the others compensating",
            ),
            |r| r.relative_uncertainty,
        )
        .add_bool(
            plain_field("identifiable", DataType::Boolean, "the recordings determine it within the configured bound"),
            |r| r.identifiable,
        )
        .add_str(plain_field("note", DataType::Utf8, "why not identifiable, or what it is tied to"), |r| &r.note)
}

fn fit_table() -> Table<[FitRow]> {
    Table::<[FitRow]>::new()
        .add_str(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the recording file"), |r| &r.recording_id)
        .add_str(plain_field("feature", DataType::Utf8, "matched feature (docs/stages/calibrate.md)"), |r| {
            r.target.feature.name()
        })
        .add_str(plain_field("unit", DataType::Utf8, "SI unit of recorded, simulated and tolerance"), |r| {
            r.target.feature.unit()
        })
        .add_f64(plain_field("recorded", DataType::Float64, "value measured on the recording"), |r| r.target.recorded)
        .add_opt_f64(
            field("simulated", DataType::Float64, true, None, "value of the calibrated twin; null if it could not run"),
            |r| r.simulated,
        )
        .add_f64(plain_field("tolerance", DataType::Float64, "one unit of misfit"), |r| r.target.tolerance)
        .add_opt_f64(
            field("residual", DataType::Float64, true, Some("1"), "(simulated − recorded) / tolerance"),
            |r| r.simulated.map(|s| r.target.residual(s)),
        )
}

fn trace_table() -> Table<[TraceRow]> {
    Table::<[TraceRow]>::new()
        .add_i64(plain_field("evaluation", DataType::Int64, "evaluation index, in search order"), |r| r.evaluation)
        .add_str(plain_field("phase", DataType::Utf8, "design, nelder_mead, sensitivity or valley"), |r| r.phase)
        .add_opt_i64(
            field("start", DataType::Int64, true, None, "Nelder–Mead start (null outside that phase)"),
            |r| r.start,
        )
        .add_f64(
            field(
                "objective",
                DataType::Float64,
                false,
                Some("1"),
                "sum of squared residuals in tolerance units (1e12: failed)",
            ),
            |r| r.objective,
        )
        .add_opt_str(field("error", DataType::Utf8, true, None, "why the twin could not run there"), |r| {
            r.error.as_deref()
        })
        .add_str(plain_field("parameter", DataType::Utf8, "dotted key of the rig file"), |r| &r.parameter)
        .add_f64(plain_field("value", DataType::Float64, "parameter value evaluated"), |r| r.value)
}

fn signals_table() -> Table<[SignalRow]> {
    Table::<[SignalRow]>::new()
        .add_str(plain_field("recording_id", DataType::Utf8, "SHA-256 hex of the recording file"), |r| &r.recording_id)
        .add_str(plain_field("source", DataType::Utf8, "recorded, or simulated by the calibrated twin"), |r| r.source)
        .add_f64(si_field("t_s", DataType::Float64, "time from the start of the stretch"), |r| r.t_s)
        .add_f64(si_field("rotary_speed_rad_s", DataType::Float64, "surface rotary speed"), |r| r.speed)
        .add_opt_f64(
            field(
                "surface_torque_nm",
                DataType::Float64,
                true,
                Some("N*m"),
                "surface torque, as recorded or simulated",
            ),
            |r| r.torque,
        )
        .add_opt_f64(
            field(
                "bit_speed_rad_s",
                DataType::Float64,
                true,
                Some("rad/s"),
                "bit (lower-disc) speed, as recorded or simulated (null when the recording has none)",
            ),
            |r| r.bit_speed,
        )
}

impl CalibrateStage {
    /// The recordings with their measured signals (every ingested one, in id order).
    fn recorded(&self, ctx: &StageContext) -> Result<Vec<Recorded>, StageError> {
        let mut rows = read_recordings(&ctx.open("recordings")?)?;
        rows.sort_by(|a, b| a.recording_id.cmp(&b.recording_id).then_with(|| a.path.cmp(&b.path)));
        rows.dedup_by(|a, b| a.recording_id.is_some() && a.recording_id == b.recording_id);
        let ds = ctx.open("recording_surface")?;
        let files: Vec<_> = ds.files.iter().collect();
        let surface = read_surface(&files, &[SPEED, TORQUE, BIT])?;
        let mut out = Vec::new();
        for r in rows {
            let Some(id) = r.recording_id.clone() else {
                return Err(StageError::data(
                    "recordings",
                    Some("status"),
                    None,
                    format!(
                        "`{}` was not ingested ({}): calibrate needs every listed recording",
                        r.path,
                        r.ingest_error.unwrap_or_default()
                    ),
                ));
            };
            let missing = |what: &str| {
                StageError::data(
                    "recording_surface",
                    Some(SPEED),
                    None,
                    format!(
                        "recording {id} (`{}`): {what}; calibrate needs the surface rotary speed (`{SPEED}`), and `{TORQUE}` for the torque features",
                        r.path
                    ),
                )
            };
            let s = surface.get(&id).ok_or_else(|| missing("no surface rows"))?;
            let (a, b, rate) = longest_stretch(s, &[SPEED])
                .ok_or_else(|| missing("channel `rotary_speed_rad_s` is missing (null in every row)"))?;
            let speed: Vec<f64> = s.channels[SPEED][a..b].iter().map(|v| v.unwrap_or(f64::NAN)).collect();
            // A channel besides the speed is used only where it covers the whole stretch.
            let whole = |name: &str| {
                s.channels
                    .get(name)
                    .map(|c| &c[a..b])
                    .filter(|c| c.iter().all(Option::is_some))
                    .map(|c| c.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            };
            out.push(Recorded {
                recording_id: id,
                path: r.path,
                rate_hz: rate,
                t_s: s.t_s[a..b].iter().map(|t| t - s.t_s[a]).collect(),
                speed,
                torque: whole(TORQUE),
                bit_speed: whole(BIT),
            });
        }
        if out.is_empty() {
            return Err(StageError::data(
                "recordings",
                None,
                None,
                "no recordings to calibrate to; ingest at least one",
            ));
        }
        Ok(out)
    }

    /// The target of one recording: its features (configured or available) with tolerances.
    fn target(&self, r: &Recorded) -> Result<Target, StageError> {
        let signals = Signals {
            rate_hz: r.rate_hz,
            rotary_speed: &r.speed,
            surface_torque: r.torque.as_deref(),
            bit_speed: r.bit_speed.as_deref(),
        };
        let sig = signature(&signals).map_err(|e| {
            StageError::data(
                "recording_surface",
                None,
                None,
                format!("recording {} (`{}`): {e}", r.recording_id, r.path),
            )
        })?;
        if sig.oscillation_strength < crate::calibrate::signature::MIN_OSCILLATION_STRENGTH {
            return Err(StageError::Domain(
                crate::calibrate::CalibrateError::NoOscillation {
                    recording: format!("{} (`{}`)", r.recording_id, r.path),
                    strength_pct: 100.0 * sig.oscillation_strength,
                    frequency_hz: sig.get(Feature::OscillationFrequency).unwrap_or(f64::NAN),
                    min_pct: 100.0 * crate::calibrate::signature::MIN_OSCILLATION_STRENGTH,
                }
                .into(),
            ));
        }
        let wanted: Vec<Feature> = match &self.features {
            Some(f) => {
                let missing: Vec<Feature> = f.iter().copied().filter(|x| sig.get(*x).is_none()).collect();
                if !missing.is_empty() {
                    let mut channels: Vec<&str> =
                        missing.iter().filter_map(|x| x.needs()).map(|c| c.column()).collect();
                    channels.sort_unstable();
                    channels.dedup();
                    let names: Vec<&str> = missing.iter().map(|x| x.name()).collect();
                    return Err(StageError::data(
                        "recording_surface",
                        Some(channels.first().copied().unwrap_or(TORQUE)),
                        None,
                        format!(
                            "recording {} (`{}`): features {names:?} need {}, which the recording does not have",
                            r.recording_id,
                            r.path,
                            channels.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(" and ")
                        ),
                    ));
                }
                f.clone()
            }
            None => sig.values.iter().map(|(f, _)| *f).collect(),
        };
        let se = standard_errors(&signals).map_err(|e| {
            StageError::data(
                "recording_surface",
                None,
                None,
                format!("recording {} (`{}`): {e}", r.recording_id, r.path),
            )
        })?;
        // One tolerance is one standard error of (simulated − recorded): the recording's, from its
        // own segments, and the simulated run's, which is shorter by duration_s / recorded length
        // and so noisier by the square root of that (the same process, averaged over less time).
        let recorded_s = r.speed.len() as f64 / r.rate_hz;
        let inflate = (1.0 + recorded_s / self.cfg.duration_s).sqrt();
        let features = wanted
            .into_iter()
            .map(|f| {
                let recorded = sig.get(f).unwrap_or(f64::NAN);
                let measured = se.iter().find(|(g, _)| *g == f).map_or(0.0, |(_, e)| e * inflate);
                let tolerance =
                    self.tolerances.get(&f).copied().unwrap_or_else(|| measured.max(f.tolerance_floor(recorded)));
                TargetFeature { feature: f, recorded, tolerance }
            })
            .collect();
        let rpm_free = self.cfg.parameters.iter().any(|p| p.key == "operating.rpm");
        let setpoint_rpm = (self.cfg.setpoint_from_recording && !rpm_free)
            .then(|| sig.get(Feature::MeanSpeed).unwrap_or(0.0) * 60.0 / std::f64::consts::TAU);
        Ok(Target { recording_id: r.recording_id.clone(), setpoint_rpm, features })
    }
}

/// Current value of a dotted key in the rig document (the nominal, before calibration).
fn lookup(doc: &toml::Value, key: &str) -> Option<f64> {
    let mut cur = doc;
    for seg in key.split('.') {
        cur = match cur {
            toml::Value::Table(t) => t.get(seg)?,
            toml::Value::Array(a) => a.get(seg.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    match cur {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Table(t) => t.get("min").and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64))),
        _ => None,
    }
}

impl Stage for CalibrateStage {
    fn name(&self) -> &str {
        "calibrate"
    }

    fn inputs(&self) -> Vec<StageInput> {
        let mut v = vec![StageInput::Dataset("recordings".into()), StageInput::Dataset("recording_surface".into())];
        v.extend(self.files.iter().map(|f| StageInput::File(f.clone())));
        v
    }

    fn outputs(&self) -> Vec<String> {
        ["calibration", "calibration_trace", "calibration_fit", "calibration_signals"].map(String::from).to_vec()
    }

    fn config(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.cfg).unwrap_or_default();
        v["seed"] = self.seed.into();
        v
    }

    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let recorded = self.recorded(ctx)?;
        let targets = recorded.iter().map(|r| self.target(r)).collect::<Result<Vec<_>, _>>()?;
        let objective = RigObjective {
            document: self.document.clone(),
            parameters: self.cfg.parameters.clone(),
            targets: targets.clone(),
            duration_s: self.cfg.duration_s,
            warmup_s: self.cfg.warmup_s,
            seed: self.seed,
        };
        let nominal: Vec<f64> =
            self.cfg.parameters.iter().map(|p| lookup(&self.document, &p.key).map_or(0.5, |v| p.unit(v))).collect();
        let settings = FitSettings { seed: self.cfg.fit.seed ^ self.seed, ..self.cfg.fit };
        let found = fit(&objective, &nominal, &settings).map_err(crate::Error::from)?;
        let ident = identifiability(
            &objective,
            &self.cfg.parameters,
            &found.best_u,
            &found.best_residuals,
            &found.evaluations,
            &self.cfg.identify,
        );

        // The calibrated rig: the user's file with the values set, its string inline.
        let (doc, rig) = objective.rig_at(&found.best_u).map_err(crate::Error::from)?;
        let name = rig.name.clone();
        let header = format!(
            "# Calibrated by `drilltwin calibrate` from {} to {} recording(s); objective {:.4} (squared tolerance units).\n\
             # Parameters the recordings do not determine are marked in the `calibration` dataset.\n",
            self.cfg.rig.display(),
            targets.len(),
            found.best_cost
        );
        let body =
            toml::to_string(&doc).map_err(|e| StageError::Invalid { key: "rig".into(), reason: e.to_string() })?;
        write_atomic(
            &ctx.out().join("calibrated_rigs").join(format!("{name}.toml")),
            format!("{header}{body}").as_bytes(),
        )?;

        let params: Vec<ParameterRow> = self
            .cfg
            .parameters
            .iter()
            .zip(&ident.verdicts)
            .zip(&found.best_u)
            .zip(&nominal)
            .map(|(((p, v), &u), &u0)| ParameterRow {
                key: p.key.clone(),
                scale: match p.scale {
                    crate::calibrate::Scale::Log => "log",
                    crate::calibrate::Scale::Linear => "linear",
                },
                min: p.min,
                max: p.max,
                initial: lookup(&self.document, &p.key).unwrap_or_else(|| p.value(u0)),
                value: p.value(u),
                relative_uncertainty: v.relative_uncertainty,
                identifiable: v.identifiable,
                note: v.note.clone(),
            })
            .collect();

        // Recorded and simulated features and signals at the optimum.
        let mut fits = Vec::new();
        let mut signals = Vec::new();
        for (t, r) in targets.iter().zip(&recorded) {
            let sim = objective.simulate(&rig, t).ok();
            for f in &t.features {
                fits.push(FitRow {
                    recording_id: t.recording_id.clone(),
                    target: *f,
                    simulated: sim.as_ref().and_then(|(s, _)| s.get(f.feature)),
                });
            }
            let keep = |t_s: &[f64]| t_s.iter().take_while(|&&t| t <= self.cfg.signals_s).count();
            for i in 0..keep(&r.t_s) {
                signals.push(SignalRow {
                    recording_id: t.recording_id.clone(),
                    source: "recorded",
                    t_s: r.t_s[i],
                    speed: r.speed[i],
                    torque: r.torque.as_ref().map(|v| v[i]),
                    bit_speed: r.bit_speed.as_ref().map(|v| v[i]),
                });
            }
            if let Some((_, s)) = &sim {
                let t0 = s.t_s.first().copied().unwrap_or(0.0);
                let rel: Vec<f64> = s.t_s.iter().map(|t| t - t0).collect();
                let n = keep(&rel);
                for (i, &t_s) in rel.iter().enumerate().take(n) {
                    signals.push(SignalRow {
                        recording_id: t.recording_id.clone(),
                        source: "simulated",
                        t_s,
                        speed: s.rotary_speed[i],
                        torque: r.torque.as_ref().and(s.surface_torque.get(i).copied()),
                        bit_speed: r.bit_speed.as_ref().and(s.bit_speed.get(i).copied()),
                    });
                }
            }
        }

        let mut trace = Vec::new();
        let all: Vec<&Evaluation> = found.evaluations.iter().chain(&ident.evaluations).collect();
        for (i, e) in all.iter().enumerate() {
            for (p, &u) in self.cfg.parameters.iter().zip(&e.u) {
                trace.push(TraceRow {
                    evaluation: i as i64,
                    phase: e.phase.name(),
                    start: e.start.map(|s| s as i64),
                    objective: e.cost,
                    error: e.error.clone(),
                    parameter: p.key.clone(),
                    value: p.value(u),
                });
            }
        }

        let unidentified: Vec<&str> = params.iter().filter(|p| !p.identifiable).map(|p| p.key.as_str()).collect();
        ctx.note(format!(
            "{} recording(s), {} evaluations, objective {:.4}; {}",
            targets.len(),
            all.len(),
            found.best_cost,
            if unidentified.is_empty() {
                "every parameter identified".to_string()
            } else {
                format!("not identifiable: {unidentified:?}")
            }
        ));
        if !found.converged {
            ctx.note(format!(
                "the optimiser did not converge in {} iterations (fit.max_iterations); the best point so far is kept",
                found.iterations
            ));
            ctx.record_item_failures(1);
        }
        for (name, batch) in [
            ("calibration", parameters_table().batch(&params[..])?),
            ("calibration_trace", trace_table().batch(&trace[..])?),
            ("calibration_fit", fit_table().batch(&fits[..])?),
            ("calibration_signals", signals_table().batch(&signals[..])?),
        ] {
            let mut w = ctx.writer(name, batch.schema(), &[])?;
            w.write(&[], &batch)?;
            ctx.commit(w)?;
        }
        Ok(())
    }
}
