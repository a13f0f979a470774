//! The `fatigue` stage: the stress-history database.
//!
//! Reads the `loads` dataset written by `simulate` (partitioned by `label`; columns `run_id`,
//! `t_s`, `location`, `bending_x_nm`, `bending_y_nm`, `shear_x_n`, `shear_y_n`, `axial_n`,
//! `torque_nm`; rows of one run and location in time order) and a location file
//! (`datasets/locations/*.toml`) saying, per monitored location, how loads become stresses and
//! which S–N curve, mean-stress method and tail rule apply. For every (label, run, location) it
//! computes the stress history, the equivalent stress, the rainflow cycles and the Miner damage,
//! and writes, partitioned by `label`:
//!
//! - `stress_history`: run_id, location, t_s, sigma_eq_pa, sigma_axial_pa, tau_pa;
//! - `cycles`: run_id, location, range_pa, mean_pa, count, start_t_s, end_t_s;
//! - `damage_rates`: one row per location, the mean damage rate over the label's runs;
//! - `run_damage`: the same per run.
//!
//! Each run is assessed on its own (runs are independent realisations; concatenating them would
//! invent cycles at the joins). See docs/stages/fatigue.md for every convention.
//!
//! The assessment itself ([`Location`](crate::fatigue::Location),
//! [`run_series`](crate::fatigue::run_series)) is the domain's, in [`crate::fatigue`]. Here:
//! [`config`] reads location files with located errors, [`tables`] holds the column table of
//! each dataset (shared with `drilltwin fatigue --input`), and the stage reads `loads`, calls
//! the domain and writes the datasets.

pub mod config;
pub mod tables;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use crate::dataset::Dataset;
use crate::fatigue::{FatigueError, Location, RunResult, StressUnit};
use crate::pipeline::{PipelineError, Stage, StageContext, StageError, StageInput, StageSpec};
pub use crate::stages::io::{f64_column, str_column};
pub use config::{LocationSet, location_error, parse_location_configs, setting_error};
use tables::{
    SettingsRow, cycles_table, damage_rate_rows, damage_rates_table, matrix_rows, rainflow_matrix_table,
    run_damage_rows, run_damage_table, settings_table, stress_history_table,
};

/// Names of the six load columns of the `loads` dataset, in the fatigue library's canonical order.
pub const LOAD_COLUMNS: [&str; 6] = ["bending_x_nm", "bending_y_nm", "shear_x_n", "shear_y_n", "axial_n", "torque_nm"];

/// The `[stages.fatigue]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FatigueParams {
    /// Location file (`datasets/locations/*.toml`), found by [`StageSpec::input_file`].
    pub locations: PathBuf,
    /// Input dataset with the section loads. Default `loads`.
    #[serde(default = "default_loads")]
    pub loads: String,
}

fn default_loads() -> String {
    "loads".into()
}

/// [`crate::fatigue::run_series`] with errors that name `what` (dataset and partition), the run
/// and the location.
pub fn run_series(
    loc: &Location,
    run_id: &str,
    t: Vec<f64>,
    loads: &[Vec<f64>; 6],
    what: &str,
) -> Result<RunResult, StageError> {
    crate::fatigue::run_series(loc, run_id, t, loads)
        .map_err(|e: FatigueError| StageError::item(format!("{what}: run `{run_id}`, location `{}`", loc.name), e))
}

/// The `fatigue` stage.
pub struct FatigueStage {
    params: FatigueParams,
    set: LocationSet,
    /// `locations` as found ([`StageSpec::input_file`]).
    locations_file: PathBuf,
}

impl FatigueStage {
    /// Factory for the registry: checks the config and the location file.
    pub fn factory(spec: &StageSpec) -> Result<Box<dyn Stage>, PipelineError> {
        let params: FatigueParams = spec.config()?;
        if params.loads.is_empty() {
            return Err(spec.problem(&["loads"], "must name the input dataset, e.g. \"loads\""));
        }
        let locations_file = spec.input_file(&["locations"], &params.locations)?;
        let set = LocationSet::from_path(&locations_file)?;
        Ok(Box::new(FatigueStage { params, set, locations_file }))
    }
}

const OUTPUTS: [&str; 6] =
    ["stress_history", "cycles", "damage_rates", "run_damage", "rainflow_matrix", "fatigue_settings"];

impl Stage for FatigueStage {
    fn name(&self) -> &str {
        "fatigue"
    }
    fn inputs(&self) -> Vec<StageInput> {
        vec![StageInput::Dataset(self.params.loads.clone()), StageInput::File(self.locations_file.clone())]
    }
    fn outputs(&self) -> Vec<String> {
        OUTPUTS.iter().map(|s| s.to_string()).collect()
    }
    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }
    fn run(&self, ctx: &mut StageContext) -> Result<(), StageError> {
        let what = self.params.loads.as_str();
        let ds = ctx.open(what)?;
        let label_of =
            |f: &crate::dataset::DatasetFile| f.partition.iter().find(|(k, _)| k == "label").map(|(_, v)| v.clone());
        let mut labels = BTreeSet::new();
        for f in &ds.files {
            labels.insert(label_of(f).ok_or_else(|| {
                StageError::data(
                    what,
                    None,
                    None,
                    format!(
                        "file {} is not in a `label=` partition; the loads dataset is partitioned by label",
                        f.rel_path
                    ),
                )
            })?);
        }
        let (history, cycles, rates, damage, matrix) =
            (stress_history_table(), cycles_table(), damage_rates_table(), run_damage_table(), rainflow_matrix_table());
        let mut writers = [
            ctx.writer("stress_history", history.schema(), &["label"])?,
            ctx.writer("cycles", cycles.schema(), &["label"])?,
            ctx.writer("damage_rates", rates.schema(), &["label"])?,
            ctx.writer("run_damage", damage.schema(), &["label"])?,
            ctx.writer("rainflow_matrix", matrix.schema(), &["label"])?,
        ];
        let location_of = |name: &str| &self.set.locations[name];
        // Per location: the largest |stress| and range over every run, for the unit check.
        let mut extremes: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        let mut seen_locations = BTreeSet::new();
        let mut used = 0usize;
        let bar = crate::progress::bar(labels.len() as u64, "fatigue");
        for label in &labels {
            let series = read_label(&ds, label, &label_of, what)?;
            let mut tasks = Vec::new();
            for ((run, loc), s) in series {
                seen_locations.insert(loc.clone());
                if let Some(l) = self.set.locations.get(&loc) {
                    tasks.push((run, l, s));
                }
            }
            used += tasks.len();
            let mut results: Vec<RunResult> = tasks
                .into_par_iter()
                .map(|(run, l, s)| run_series(l, &run, s.t, &s.loads, &format!("{what} label={label}")))
                .collect::<Result<_, _>>()?;
            results.sort_by(|a, b| (&a.run_id, &a.location).cmp(&(&b.run_id, &b.location)));
            for r in &results {
                writers[0].write(&[label], &history.batch(r)?)?;
                writers[1].write(&[label], &cycles.batch(r)?)?;
                writers[4].write(&[label], &matrix.batch(&matrix_rows(r, location_of(&r.location))?)?)?;
                let peak = r.assessment.sigma_eq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let e = extremes.entry(r.location.clone()).or_insert((0.0, 0.0));
                *e = (e.0.max(peak), e.1.max(r.assessment.max_range()));
            }
            let refs: Vec<&RunResult> = results.iter().collect();
            if !refs.is_empty() {
                writers[2].write(&[label], &rates.batch(&damage_rate_rows(&refs, location_of))?)?;
                writers[3].write(&[label], &damage.batch(&run_damage_rows(&refs, location_of))?)?;
                // A label whose runs count no cycle still gets a (zero-row) file with the schema.
                writers[1].ensure_file(&[label])?;
                writers[4].ensure_file(&[label])?;
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        let configured: BTreeSet<String> = self.set.locations.keys().cloned().collect();
        if used == 0 && !seen_locations.is_empty() {
            return Err(StageError::file(
                &self.set.file,
                None,
                format!(
                    "no location of {what} is configured in this file: {what} has {seen_locations:?}, the file defines {configured:?}"
                ),
            ));
        }
        for skipped in seen_locations.difference(&configured) {
            tracing::warn!(
                "location `{skipped}` of {what} is not in {}; skipped (configured: {:?})",
                self.set.file.display(),
                configured
            );
        }
        let mut settings = Vec::new();
        for (name, (peak, max_range)) in &extremes {
            let loc = &self.set.locations[name];
            for w in loc.plausibility(&[*peak], *max_range, StressUnit::MPa) {
                tracing::warn!("{}: location `{name}`: {w}", self.set.file.display());
            }
            settings.push(SettingsRow {
                location: loc.clone(),
                history_unit: StressUnit::Pa,
                equivalent_method: loc.config.equivalent.name(),
            });
        }
        let table = settings_table();
        let mut w = ctx.writer("fatigue_settings", table.schema(), &[])?;
        w.write(&[], &table.batch(&settings)?)?;
        w.ensure_file(&[])?;
        ctx.commit(w)?;
        let [a, b, c, d, e] = writers;
        for w in [a, b, c, d, e] {
            ctx.commit(w)?;
        }
        Ok(())
    }
}

/// One (run, location) series of the loads dataset.
#[derive(Debug, Default)]
struct Series {
    t: Vec<f64>,
    loads: [Vec<f64>; 6],
}

/// Reads one label's files into per-(run, location) series, keeping row order.
fn read_label(
    ds: &Dataset,
    label: &str,
    label_of: &dyn Fn(&crate::dataset::DatasetFile) -> Option<String>,
    what: &str,
) -> Result<BTreeMap<(String, String), Series>, StageError> {
    let mut out: BTreeMap<(String, String), Series> = BTreeMap::new();
    for batch in ds.read_files(|f| label_of(f).as_deref() == Some(label))? {
        let src = format!("{what} label={label}");
        let runs = str_column(&batch, "run_id", &src)?;
        let locs = str_column(&batch, "location", &src)?;
        let t = f64_column(&batch, "t_s", &src)?;
        let cols: Vec<Vec<f64>> = LOAD_COLUMNS.iter().map(|c| f64_column(&batch, c, &src)).collect::<Result<_, _>>()?;
        for i in 0..batch.num_rows() {
            let s = out.entry((runs[i].clone(), locs[i].clone())).or_default();
            s.t.push(t[i]);
            for (j, c) in cols.iter().enumerate() {
                s.loads[j].push(c[i]);
            }
        }
    }
    Ok(out)
}
