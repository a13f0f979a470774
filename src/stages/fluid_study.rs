//! The `fluid_study` stage: the chapter 3 comparison of fluid-force models (§3.3, Fig. 3.19–3.20).
//!
//! Every (variant, rotary speed) pair patches the base string (a variant is a set of dotted-path
//! values, e.g. `fluid.lateral_damping = "constant"`), sets the scenario's rpm, and runs the twin
//! through the same code path as `simulate` ([`simulate_run`](super::simulate)). Per run it writes the
//! bending-moment fluctuation at one location, the weight-on-bit (apparent weight) fluctuation and
//! the wall interaction, to the `fluid_study` dataset, plus line plots
//! `<out>/figures/fluid_<metric>.{png,svg}`. Runs execute in parallel and are written in
//! (variant, rpm) order. See docs/studies.md.

use std::collections::BTreeMap;
use std::path::PathBuf;

use arrow_schema::DataType;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::io::{Table, write_atomic};
use super::study::{check_sim, read_base};
use crate::dataset::units::{field, plain_field, si_field};
use crate::doe::LinePlot;
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
use crate::scenario::RunTiming;
use crate::study::{PointRun, StudyBase, StudySim, run_point};

/// One model variant: a name and the string parameters it sets.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidVariant {
    /// Name (the `variant` column).
    pub name: String,
    /// Dotted string-file paths and their values, e.g. `{ "fluid.lateral_damping" = "constant" }`.
    pub set: BTreeMap<String, toml::Value>,
}

/// The `[stages.fluid_study]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidStudyConfig {
    /// Base string (datasets/strings/ch3_fluid_string.toml).
    pub string: PathBuf,
    /// Scenario set.
    pub scenarios: PathBuf,
    /// Scenario of the set; its rpm is replaced by each entry of `rpm`.
    pub scenario: String,
    /// Rotary speed setpoints (rpm, > 0).
    pub rpm: Vec<f64>,
    /// Model variants (at least two to compare).
    pub variants: Vec<FluidVariant>,
    /// Named interface whose bending moment is reported (e.g. `pipe_mid`).
    pub location: String,
    /// Recorded duration per run (s).
    pub duration_s: f64,
    /// Discarded start transient (s). Default 1.
    #[serde(default = "super::simulate::default_warmup")]
    pub warmup_s: f64,
    /// Output sample rate (Hz). Default 1000.
    #[serde(default = "super::simulate::default_rate")]
    pub sample_rate_hz: f64,
    /// Segment (0 = top) carrying the scenario's mass imbalance (default: the twin's choice, the
    /// segment above the bit on a string without collars). The thesis uses element 11 of 22.
    #[serde(default)]
    pub imbalance_segment: Option<usize>,
    /// Seed of the scenario sample (default: the pipeline seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Write figures. Default true.
    #[serde(default = "default_true")]
    pub figures: bool,
}

fn default_true() -> bool {
    true
}

/// What one (variant, rpm) run measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidMetrics {
    /// √(var M_x + var M_y): RMS of the fluctuating part of the bending-moment vector (N·m).
    pub bending_fluctuation_nm: f64,
    /// Half the peak-to-peak of M_x (N·m), the single-plane amplitude of Fig. 3.19.
    pub bending_half_range_nm: f64,
    /// Mean resultant bending moment (N·m).
    pub bending_mean_nm: f64,
    /// Mean WOB (N).
    pub wob_mean_n: f64,
    /// Standard deviation of the WOB (N): the apparent-weight fluctuation of Fig. 3.20.
    pub wob_std_n: f64,
    /// Half the peak-to-peak of the WOB (N).
    pub wob_half_range_n: f64,
    /// Fraction of samples with any segment in wall contact.
    pub contact_fraction: f64,
    /// Wall-contact events per second (1/s).
    pub contacts_per_second: f64,
    /// Largest lateral displacement of the whirl segment (m).
    pub max_lateral_m: f64,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt())
}

fn half_range(v: &[f64]) -> f64 {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    0.5 * (hi - lo)
}

/// The stage.
pub struct FluidStudyStage {
    cfg: FluidStudyConfig,
    seed: u64,
    base: StudyBase,
    sim: StudySim,
    files: [PathBuf; 2],
}

impl FluidStudyStage {
    /// Factory: checks the config and that every variant gives a string that builds.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let cfg: FluidStudyConfig = spec.config()?;
        let seed = cfg.seed.unwrap_or(spec.meta.seed);
        let files = [spec.input_file(&["string"], &cfg.string)?, spec.input_file(&["scenarios"], &cfg.scenarios)?];
        let timing =
            RunTiming { duration_s: cfg.duration_s, warmup_s: cfg.warmup_s, sample_rate_hz: cfg.sample_rate_hz };
        let mut sim = StudySim::new(timing, None, seed, 0);
        sim.options.settings.imbalance_segment = cfg.imbalance_segment;
        check_sim(spec, &sim)?;
        if cfg.rpm.is_empty() || cfg.rpm.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(spec.problem(&["rpm"], format!("must list positive speeds in rpm, got {:?}", cfg.rpm)));
        }
        if cfg.variants.is_empty() {
            return Err(spec.problem(&["variants"], "list at least one variant ([[stages.<name>.variants]])"));
        }
        let base = read_base(spec, &files[0], &files[1], &cfg.scenario)?;
        for (i, v) in cfg.variants.iter().enumerate() {
            if cfg.variants[..i].iter().any(|o| o.name == v.name) {
                return Err(spec.problem(&["variants"], format!("variant `{}` is listed twice", v.name)));
            }
            let (s, _) = base
                .patched(&patches(v, cfg.rpm[0]))
                .map_err(|e| spec.problem(&["variants"], format!("variant `{}`: {e}", v.name)))?;
            let built = s.build().map_err(|e| spec.problem(&["variants"], e.to_string()))?;
            if crate::scenario::named_interface(&built, &cfg.location).is_none() {
                return Err(
                    spec.problem(&["location"], format!("`{}` is not a location of `{}`", cfg.location, s.name))
                );
            }
        }
        Ok(Box::new(FluidStudyStage { cfg, seed, base, sim, files }))
    }

    fn runs(&self) -> Vec<(usize, f64)> {
        (0..self.cfg.variants.len()).flat_map(|v| self.cfg.rpm.iter().map(move |r| (v, *r))).collect()
    }

    /// Simulates one (variant, rpm) pair. (The study helpers' errors convert with `?`, whichever
    /// error type they return.)
    fn measure(&self, v: usize, rpm: f64) -> Result<FluidMetrics, StageError> {
        let (s, sc) = self.base.patched(&patches(&self.cfg.variants[v], rpm))?;
        let what = format!("fluid study `{}` at {rpm} rpm", self.cfg.variants[v].name);
        let run = run_point(&s, &sc, &self.sim, &[(self.cfg.location.clone(), None)], &what)?;
        Ok(metrics(&run))
    }
}

fn patches(v: &FluidVariant, rpm: f64) -> Vec<(String, toml::Value)> {
    let mut p: Vec<(String, toml::Value)> = v.set.iter().map(|(k, x)| (k.clone(), x.clone())).collect();
    p.push(("scenario.rpm".into(), toml::Value::Float(rpm)));
    p
}

fn metrics(run: &PointRun) -> FluidMetrics {
    let loads = &run.data.loads[0];
    let bx: Vec<f64> = loads.iter().map(|l| l.bending_xz).collect();
    let by: Vec<f64> = loads.iter().map(|l| l.bending_yz).collect();
    let m: Vec<f64> = bx.iter().zip(&by).map(|(x, y)| x.hypot(*y)).collect();
    let (_, sx) = mean_std(&bx);
    let (_, sy) = mean_std(&by);
    let d = &run.data.downhole;
    let (wm, ws) = mean_std(&d.wob);
    FluidMetrics {
        bending_fluctuation_nm: (sx * sx + sy * sy).sqrt(),
        bending_half_range_nm: half_range(&bx),
        bending_mean_nm: mean_std(&m).0,
        wob_mean_n: wm,
        wob_std_n: ws,
        wob_half_range_n: half_range(&d.wob),
        contact_fraction: run.data.metrics.contact_fraction,
        contacts_per_second: run.data.metrics.contacts_per_second,
        max_lateral_m: d.lat_x.iter().zip(&d.lat_y).map(|(x, y)| x.hypot(*y)).fold(0.0, f64::max),
    }
}

/// One row of `fluid_study`: one (variant, rpm) run.
struct FluidRow<'a> {
    variant: &'a str,
    rpm: f64,
    location: &'a str,
    m: &'a FluidMetrics,
}

/// The `fluid_study` columns, one row per (variant, rpm) run.
fn fluid_study_table<'a>() -> Table<[FluidRow<'a>]> {
    let f = DataType::Float64;
    Table::<[FluidRow<'a>]>::new()
        .add_str(plain_field("variant", DataType::Utf8, "fluid-model variant name"), |r| r.variant)
        .add_f64(field("rpm", f.clone(), false, Some("1/min"), "top-drive speed setpoint (rpm)"), |r| r.rpm)
        .add_str(plain_field("location", DataType::Utf8, "interface whose bending moment is reported"), |r| r.location)
        .add_f64(
            si_field(
                "bending_fluctuation_nm",
                f.clone(),
                "sqrt(var Mx + var My): RMS fluctuation of the bending moment",
            ),
            |r| r.m.bending_fluctuation_nm,
        )
        .add_f64(si_field("bending_half_range_nm", f.clone(), "half peak-to-peak of the x-z bending moment"), |r| {
            r.m.bending_half_range_nm
        })
        .add_f64(si_field("bending_mean_nm", f.clone(), "mean resultant bending moment"), |r| r.m.bending_mean_nm)
        .add_f64(si_field("wob_mean_n", f.clone(), "mean weight on bit"), |r| r.m.wob_mean_n)
        .add_f64(si_field("wob_std_n", f.clone(), "standard deviation of the WOB (apparent-weight fluctuation)"), |r| {
            r.m.wob_std_n
        })
        .add_f64(si_field("wob_half_range_n", f.clone(), "half peak-to-peak of the WOB"), |r| r.m.wob_half_range_n)
        .add_f64(
            plain_field("contact_fraction", f.clone(), "fraction of samples with any segment in wall contact"),
            |r| r.m.contact_fraction,
        )
        .add_f64(field("contacts_per_second", f.clone(), false, Some("1/s"), "wall-contact events per second"), |r| {
            r.m.contacts_per_second
        })
        .add_f64(si_field("max_lateral_m", f, "largest lateral displacement of the whirl segment"), |r| {
            r.m.max_lateral_m
        })
}

impl Stage for FluidStudyStage {
    fn name(&self) -> &str {
        "fluid_study"
    }
    fn inputs(&self) -> Vec<StageInput> {
        self.files.iter().map(|f| StageInput::File(f.clone())).collect()
    }
    fn outputs(&self) -> Vec<String> {
        vec!["fluid_study".into()]
    }
    fn config(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.cfg).unwrap_or_default();
        v["seed"] = serde_json::json!(self.seed);
        v
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let runs = self.runs();
        let bar = crate::progress::bar(runs.len() as u64, "fluid_study");
        let results: Vec<Result<FluidMetrics, StageError>> = runs
            .par_iter()
            .map(|&(v, rpm)| {
                let r = self.measure(v, rpm);
                bar.inc(1);
                r
            })
            .collect();
        bar.finish_and_clear();
        let mut ms = Vec::with_capacity(runs.len());
        for (&(v, rpm), r) in runs.iter().zip(results) {
            let m =
                r.map_err(|e| StageError::item(format!("variant `{}` at {rpm} rpm", self.cfg.variants[v].name), e))?;
            tracing::info!(variant = %self.cfg.variants[v].name, rpm, bending = m.bending_fluctuation_nm,
                wob_std = m.wob_std_n, contact = m.contact_fraction, "fluid study run");
            ms.push(m);
        }
        let rows: Vec<FluidRow> = runs
            .iter()
            .zip(&ms)
            .map(|(&(v, rpm), m)| FluidRow {
                variant: &self.cfg.variants[v].name,
                rpm,
                location: &self.cfg.location,
                m,
            })
            .collect();
        let table = fluid_study_table();
        let mut w = ctx.writer("fluid_study", table.schema(), &[])?;
        w.write(&[], &table.batch(&rows)?)?;
        ctx.commit(w)?;
        if self.cfg.figures {
            let dir = ctx.out().join("figures");
            type Metric = (&'static str, &'static str, fn(&FluidMetrics) -> f64);
            let plots: [Metric; 3] = [
                ("bending_fluctuation", "bending-moment fluctuation (N*m)", |m| m.bending_fluctuation_nm),
                ("wob_fluctuation", "WOB standard deviation (N)", |m| m.wob_std_n),
                ("contact_fraction", "fraction of samples in wall contact", |m| m.contact_fraction),
            ];
            for (key, label, f) in plots {
                let series = self
                    .cfg
                    .variants
                    .iter()
                    .enumerate()
                    .map(|(vi, v)| {
                        let pts =
                            runs.iter().zip(&ms).filter(|((i, _), _)| *i == vi).map(|((_, r), m)| (*r, f(m))).collect();
                        (v.name.clone(), pts)
                    })
                    .collect();
                let p = LinePlot {
                    title: format!("{label} at {} vs rotary speed", self.cfg.location),
                    x_label: "rotary speed (rpm)".into(),
                    y_label: label.into(),
                    series,
                };
                write_atomic(&dir.join(format!("fluid_{key}.png")), &p.png()?)?;
                write_atomic(&dir.join(format!("fluid_{key}.svg")), p.svg()?.as_bytes())?;
            }
        }
        Ok(())
    }
}
