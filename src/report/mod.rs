//! The run report: one self-contained HTML page, `<out>/report/index.html`,
//! over whatever datasets a pipeline run left in its output root.
//!
//! Like the stages, this is an output layer, not domain code: it reads
//! datasets, `metrics.json`, `figures/` and [`RUN_RECORD_FILE`], and writes one
//! file. Everything is inlined (CSS, and images as `data:` URIs), there is no
//! script and no link off the page, so it opens offline and can be mailed
//! around. A section whose datasets are absent says "not produced by this
//! pipeline" instead of failing, so the same code serves the quickstart, the
//! post-trip pipeline and partial runs. Sections, in page order, are listed in
//! [`SECTIONS`]; see docs/report.md.

mod charts;
mod error;
mod html;

pub use error::{ReportError, Result};

use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, StringArray};
use arrow_schema::DataType;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use crate::dataset::{Dataset, Manifest};
use crate::evaluate::MetricsSummary;
use crate::pipeline::RUN_RECORD_FILE;
use crate::stages::io::ml::label_key;
use charts::{Series, decimate, line_chart, log_category_chart};
use html::{escape, figure, num, table};

/// Directory of the report under the output root.
pub const REPORT_DIR: &str = "report";

/// `id` and heading of every section, in page order. Every section is always
/// present; its body may say that its datasets were not produced.
pub const SECTIONS: [(&str, &str); 7] = [
    ("run", "Stages of the last run"),
    ("calibration", "Calibration: the twin fitted to the recordings"),
    ("classifier", "Classifier: confusion matrices and metrics per noise level"),
    ("signals", "Example signals per label: surface against downhole"),
    ("stress-history", "Stress-history database: damage rates per label and location"),
    ("life", "Life per component"),
    ("datasets", "Datasets and their manifests"),
];

/// The phrase a section uses when its inputs are absent.
pub const NOT_PRODUCED: &str = "not produced by this pipeline";

/// Points per series kept in the signal charts (the page stays a few MB at most).
const SIGNAL_POINTS: usize = 800;
/// Rows shown of a generic table (life datasets).
const MAX_TABLE_ROWS: usize = 50;

const CSS: &str = "body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;color:#222;padding:0 1em}\
h1{border-bottom:2px solid #0072b2}h2{margin-top:2em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#eef}td:first-child,th:first-child{text-align:left}\
figure{display:inline-block;margin:0.5em;vertical-align:top}figure img{max-width:100%;border:1px solid #ddd}\
figcaption{font-size:0.85em;color:#555}.absent{color:#a00;font-style:italic}\
pre{background:#f6f6f6;padding:0.5em;overflow-x:auto;font-size:0.8em;max-height:30em}\
nav a{margin-right:1em}.grid{display:flex;flex-wrap:wrap}.confusion img{width:460px}\
td:last-child{text-align:left}";

/// The page's only script, inline and optional: after load it counts the
/// figures that decoded into `data-figures-loaded="ok/total"` on `<body>` and
/// logs a console error for each that did not, which the browser test reads.
const CHECK_FIGURES_JS: &str = "window.addEventListener('load',function(){var im=document.images,ok=0;\
for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){ok++;}\
else{console.error('figure did not load: '+im[i].alt);}}\
document.body.setAttribute('data-figures-loaded',ok+'/'+im.length);});";

/// Builds the report and writes it to `<out>/report/index.html` (temp file,
/// then rename, so a reader never sees half a page). Returns the path.
pub fn write_report(out: &Path) -> Result<PathBuf> {
    let page = render_report(out)?;
    let dir = out.join(REPORT_DIR);
    std::fs::create_dir_all(&dir).map_err(|source| ReportError::Io { path: dir.clone(), source })?;
    let path = dir.join("index.html");
    let tmp = dir.join(format!(".index.html.tmp-{}", std::process::id()));
    std::fs::write(&tmp, page).map_err(|source| ReportError::Io { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, &path).map_err(|source| ReportError::Io { path: path.clone(), source })?;
    Ok(path)
}

/// Renders the report page for the output root `out`.
pub fn render_report(out: &Path) -> Result<String> {
    let run = read_run_record(out)?;
    let title = match run.as_ref().and_then(|r| r.get("pipeline")).and_then(|p| p.as_str()) {
        Some(p) => format!("drilltwin run report: pipeline `{p}`"),
        None => "drilltwin run report".to_string(),
    };
    let mut page = String::new();
    let _ = write!(
        page,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{CSS}</style>\n<script>{CHECK_FIGURES_JS}</script>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(&title),
        escape(&title)
    );
    let _ = writeln!(
        page,
        "<p>Output root <code>{}</code>; drilltwin {}.</p>",
        escape(&out.display().to_string()),
        env!("CARGO_PKG_VERSION")
    );
    page.push_str("<nav>");
    for (id, heading) in SECTIONS {
        let _ = write!(page, "<a href=\"#{id}\">{}</a>", escape(heading.split(':').next().unwrap_or(heading)));
    }
    page.push_str("</nav>\n");
    for (id, heading) in SECTIONS {
        let body = match id {
            "run" => run_section(run.as_ref()),
            "calibration" => calibration_section(out)?,
            "classifier" => classifier_section(out)?,
            "signals" => signals_section(out)?,
            "stress-history" => stress_section(out)?,
            "life" => life_section(out)?,
            "datasets" => datasets_section(out)?,
            _ => unreachable!("every section id is rendered"),
        };
        let _ = write!(page, "<section id=\"{id}\">\n<h2>{}</h2>\n{body}</section>\n", escape(heading));
    }
    page.push_str("</body>\n</html>\n");
    Ok(page)
}

fn absent(what: &str) -> String {
    format!("<p class=\"absent\">{}: {NOT_PRODUCED}.</p>\n", escape(what))
}

/// Opens `<out>/<name>` if it is there; a dataset that exists but cannot be
/// opened is an error (a broken run must not look like a partial one).
fn open_optional(out: &Path, name: &str) -> Result<Option<Dataset>> {
    let dir = out.join(name);
    if !dir.is_dir() {
        return Ok(None);
    }
    Ok(Some(Dataset::open(&dir)?))
}

fn read_run_record(out: &Path) -> Result<Option<serde_json::Value>> {
    let path = out.join(RUN_RECORD_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| ReportError::Malformed { path, message: format!("not JSON: {e}") }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(ReportError::Io { path, source }),
    }
}

fn run_section(run: Option<&serde_json::Value>) -> String {
    let Some(run) = run else {
        return absent(&format!("{RUN_RECORD_FILE} (the record of which stages ran or were cached)"));
    };
    let mut s = String::new();
    let get = |v: &serde_json::Value, k: &str| v.get(k).map(json_cell).unwrap_or_default();
    let _ = writeln!(
        s,
        "<p>Finished {}, {} s wall time.</p>",
        escape(&get(run, "finished_at")),
        escape(&get(run, "wall_s"))
    );
    let rows: Vec<Vec<String>> = run
        .get("stages")
        .and_then(|v| v.as_array())
        .map(|stages| {
            stages
                .iter()
                .map(|st| {
                    ["stage", "status", "rows", "wall_s", "failed_items", "datasets"]
                        .iter()
                        .map(|k| get(st, k))
                        .collect()
                })
                .collect()
        })
        .unwrap_or_default();
    s.push_str(&table(&["stage", "status", "rows", "wall (s)", "failed items", "datasets"], &rows));
    s
}

fn json_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) if n.is_f64() => n.as_f64().map(num).unwrap_or_else(|| n.to_string()),
        serde_json::Value::Number(n) => n.to_string(),
        serde_json::Value::Array(a) => a.iter().map(json_cell).collect::<Vec<_>>().join(", "),
        other => other.to_string(),
    }
}

fn classifier_section(out: &Path) -> Result<String> {
    let path = out.join("metrics.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(absent("metrics.json (evaluate stage)")),
        Err(source) => return Err(ReportError::Io { path, source }),
    };
    let summary: MetricsSummary = serde_json::from_str(&text)
        .map_err(|e| ReportError::Malformed { path: path.clone(), message: format!("not a metrics summary: {e}") })?;
    let mut s = String::from("<p>Pooled over the cross-validation folds; `unknown` counts as wrong.</p>\n");
    let rows: Vec<Vec<String>> = summary
        .levels
        .iter()
        .map(|l| {
            vec![
                l.noise_level.clone(),
                l.n_windows.to_string(),
                num(l.accuracy),
                num(l.macro_f1),
                num(l.unknown_rate),
                l.fault_accuracy.map(num).unwrap_or_else(|| "–".into()),
            ]
        })
        .collect();
    s.push_str(&table(&["noise level", "windows", "accuracy", "macro-F1", "unknown rate", "fault accuracy"], &rows));
    if let Some(b) = &summary.operating_point_baseline {
        s.push_str(&format!(
            "<p>Operating-point baseline (Gaussian naive Bayes on the runs' rpm and WOB setpoints alone, same \
             folds): macro-F1 {}, accuracy {} over {} windows. Near chance (1/labels) the scenario set does \
             not give the label away by its operating point; near the models' macro-F1 it does.</p>\n",
            num(b.macro_f1),
            num(b.accuracy),
            b.n_windows
        ));
    }
    if summary.channel_sets.len() > 1 {
        s.push_str(&format!(
            "<p>Channel sets: the tables above and the matrices below are the first declared set's (`{}`); \
             `classify` uses, per recording, the richest set whose channels it has. Macro-F1 of every set:</p>\n",
            summary.channel_sets[0].name
        ));
        let mut header = vec!["channel set".to_string(), "channels".to_string()];
        header.extend(summary.levels.iter().map(|l| l.noise_level.clone()));
        let rows: Vec<Vec<String>> = summary
            .channel_sets
            .iter()
            .map(|set| {
                let mut row = vec![set.name.clone(), set.channels.join(", ")];
                row.extend(summary.levels.iter().map(|l| {
                    set.levels
                        .iter()
                        .find(|x| x.noise_level == l.noise_level)
                        .map(|x| num(x.macro_f1))
                        .unwrap_or_default()
                }));
                row
            })
            .collect();
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        s.push_str(&table(&header, &rows));
    }
    let mut labels: Vec<&String> = summary.levels.iter().flat_map(|l| l.per_label_f1.keys()).collect();
    labels.sort_by_key(|l| label_key(l));
    labels.dedup();
    let mut header = vec!["F1 per label"];
    header.extend(summary.levels.iter().map(|l| l.noise_level.as_str()));
    let rows: Vec<Vec<String>> = labels
        .iter()
        .map(|lab| {
            std::iter::once((*lab).clone())
                .chain(summary.levels.iter().map(|l| l.per_label_f1.get(*lab).map(|v| num(*v)).unwrap_or_default()))
                .collect()
        })
        .collect();
    s.push_str(&table(&header, &rows));
    s.push_str("<div class=\"grid confusion\">\n");
    for l in &summary.levels {
        // Not `with_extension`: level names such as `dropout_0.3` contain dots.
        let file = |ext: &str| out.join("figures").join(format!("confusion_{}.{ext}", l.noise_level));
        let caption = format!("confusion matrix, noise {}", l.noise_level);
        if let Some(bytes) = read_optional(&file("svg"))? {
            s.push_str(&figure("image/svg+xml", &bytes, &caption));
        } else if let Some(bytes) = read_optional(&file("png"))? {
            s.push_str(&figure("image/png", &bytes, &caption));
        } else {
            s.push_str(&absent(&format!("figure {}", file("svg").display())));
        }
    }
    s.push_str("</div>\n");
    Ok(s)
}

fn read_optional(path: &Path) -> Result<Option<Vec<u8>>> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(ReportError::Io { path: path.to_path_buf(), source }),
    }
}

/// Column `name` of `batch` as text (any Arrow type, via cast); `None` when absent.
fn text_column(batch: &RecordBatch, name: &str) -> Option<Vec<Option<String>>> {
    let col = batch.column_by_name(name)?;
    let cast = arrow_cast::cast(col, &DataType::Utf8).ok()?;
    let s = cast.as_any().downcast_ref::<StringArray>()?;
    Some((0..s.len()).map(|i| s.is_valid(i).then(|| s.value(i).to_string())).collect())
}

/// Column `name` as f64 (numeric types via cast); `None` when absent or not numeric.
fn float_column(batch: &RecordBatch, name: &str) -> Option<Vec<f64>> {
    let col = batch.column_by_name(name)?;
    if !col.data_type().is_numeric() {
        return None;
    }
    let cast: ArrayRef = arrow_cast::cast(col, &DataType::Float64).ok()?;
    let f = cast.as_any().downcast_ref::<Float64Array>()?;
    Some((0..f.len()).map(|i| if f.is_valid(i) { f.value(i) } else { f64::NAN }).collect())
}

/// Column `name` formatted for a table: floats through [`num`], anything else as text; a null
/// float shows as `null` (unknown: e.g. the damage of an unclassified recording), other nulls as "".
fn display_column(batch: &RecordBatch, name: &str) -> Option<Vec<String>> {
    let col = batch.column_by_name(name)?;
    match col.data_type() {
        DataType::Float16 | DataType::Float32 | DataType::Float64 => Some(
            float_column(batch, name)?
                .into_iter()
                .enumerate()
                .map(|(i, x)| if col.is_null(i) { "null".to_string() } else { num(x) })
                .collect(),
        ),
        _ => Some(text_column(batch, name)?.into_iter().map(Option::unwrap_or_default).collect()),
    }
}

fn required<T>(v: Option<T>, ds: &Dataset, column: &str) -> Result<T> {
    v.ok_or_else(|| ReportError::Malformed {
        path: ds.root.clone(),
        message: format!("expected a column `{column}` (see docs/datasets.md)"),
    })
}

/// The series `(t_s, column)` of one run in `batch`.
fn run_series(batch: &RecordBatch, ds: &Dataset, run_id: &str, column: &str) -> Result<Vec<(f64, f64)>> {
    let runs = required(text_column(batch, "run_id"), ds, "run_id")?;
    let t = required(float_column(batch, "t_s"), ds, "t_s")?;
    let y = required(float_column(batch, column), ds, column)?;
    let pts: Vec<(f64, f64)> =
        (0..batch.num_rows()).filter(|&i| runs[i].as_deref() == Some(run_id)).map(|i| (t[i], y[i])).collect();
    Ok(decimate(&pts, SIGNAL_POINTS))
}

fn label_rows(ds: &Dataset, label: &str) -> Result<RecordBatch> {
    let batches = ds.read_files(|f| f.partition.iter().any(|(k, v)| k == "label" && v == label))?;
    let Some(first) = batches.first() else {
        return Ok(RecordBatch::new_empty(ds.file_schema()?));
    };
    arrow_select::concat::concat_batches(&first.schema(), &batches)
        .map_err(|e| ReportError::Malformed { path: ds.root.clone(), message: format!("concatenating: {e}") })
}

fn signals_section(out: &Path) -> Result<String> {
    let (Some(runs), Some(surface)) = (open_optional(out, "runs")?, open_optional(out, "surface")?) else {
        return Ok(absent("runs and surface (simulate stage)"));
    };
    let downhole = open_optional(out, "downhole")?;
    let table_runs = runs.read_table()?;
    let ids = required(text_column(&table_runs, "run_id"), &runs, "run_id")?;
    let labels = required(text_column(&table_runs, "label"), &runs, "label")?;
    // First run (by id) of each measured label: stable across reruns.
    let mut first: BTreeMap<(usize, String), String> = BTreeMap::new();
    for (id, label) in ids.iter().zip(&labels) {
        if let (Some(id), Some(label)) = (id, label) {
            let e = first.entry(label_key(label)).or_insert_with(|| id.clone());
            if *id < *e {
                *e = id.clone();
            }
        }
    }
    if first.is_empty() {
        return Ok(absent("successful simulation runs"));
    }
    let mut s = String::from(
        "<p>The first run of each measured label: what the surface sensors see (top drive) against the \
         downhole truth (bit). Decimated for display.</p>\n<div class=\"grid\">\n",
    );
    for ((_, label), run_id) in &first {
        let srows = label_rows(&surface, label)?;
        let drows = match &downhole {
            Some(d) => Some(label_rows(d, label)?),
            None => None,
        };
        let panels = [
            ("speed", "rad/s", "rotary_speed_rad_s", "surface rotary speed", "bit_speed_rad_s", "bit speed"),
            ("torque", "N·m", "surface_torque_nm", "surface torque", "bit_torque_nm", "bit torque"),
        ];
        for (what, unit, scol, sname, dcol, dname) in panels {
            let mut series = vec![Series { name: sname.into(), points: run_series(&srows, &surface, run_id, scol)? }];
            if let (Some(d), Some(rows)) = (&downhole, &drows) {
                series.push(Series { name: dname.into(), points: run_series(rows, d, run_id, dcol)? });
            }
            let title = format!("{label}: {what}");
            let svg = line_chart(&title, "t (s)", unit, &series, (560, 300))?;
            s.push_str(&figure("image/svg+xml", svg.as_bytes(), &format!("{title} (run {run_id})")));
        }
    }
    s.push_str("</div>\n");
    if downhole.is_none() {
        s.push_str(&absent("downhole signals"));
    }
    Ok(s)
}

fn stress_section(out: &Path) -> Result<String> {
    let Some(ds) = open_optional(out, "damage_rates")? else {
        return Ok(absent("damage_rates (fatigue stage)"));
    };
    let b = ds.read_table()?;
    let label = required(text_column(&b, "label"), &ds, "label")?;
    let location = required(text_column(&b, "location"), &ds, "location")?;
    let rate = required(float_column(&b, "damage_per_h"), &ds, "damage_per_h")?;
    let cols: Vec<(&str, Vec<String>)> =
        ["runs", "cycles", "max_range_pa", "damage_per_h", "life_h", "damage_p10_per_h", "damage_p90_per_h"]
            .iter()
            .filter_map(|c| display_column(&b, c).map(|v| (*c, v)))
            .collect();
    let mut order: Vec<usize> = (0..b.num_rows()).collect();
    order.sort_by_key(|&i| (label_key(label[i].as_deref().unwrap_or("")), location[i].clone()));
    let rows: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let mut r = vec![label[i].clone().unwrap_or_default(), location[i].clone().unwrap_or_default()];
            r.extend(cols.iter().map(|(_, v)| v[i].clone()));
            r
        })
        .collect();
    let mut header = vec!["label", "location"];
    header.extend(cols.iter().map(|c| c.0));
    let mut s = format!(
        "<p>Miner damage per hour of each label at each monitored location, from the simulated load histories \
         ({} rows; the life stage joins classified windows with this table).</p>\n",
        b.num_rows()
    );
    s.push_str(&table(&header, &rows));
    let mut cats: Vec<String> = label.iter().flatten().cloned().collect();
    cats.sort_by_key(|l| label_key(l));
    cats.dedup();
    let mut locs: Vec<String> = location.iter().flatten().cloned().collect();
    locs.sort();
    locs.dedup();
    let per_location = |values: &[f64]| -> Vec<(String, Vec<f64>)> {
        locs.iter()
            .map(|loc| {
                let v = cats
                    .iter()
                    .map(|c| {
                        (0..b.num_rows())
                            .find(|&i| label[i].as_ref() == Some(c) && location[i].as_ref() == Some(loc))
                            .map_or(f64::NAN, |i| values[i])
                    })
                    .collect();
                (loc.clone(), v)
            })
            .collect()
    };
    s.push_str("<div class=\"grid\">\n");
    if rate.iter().any(|r| *r > 0.0) {
        let svg = log_category_chart(
            "damage rate per label and location",
            &cats,
            "damage per hour (1/h)",
            &per_location(&rate),
            (700, 420),
        )?;
        s.push_str(&figure("image/svg+xml", svg.as_bytes(), "damage rates (log scale; zero rates are not drawn)"));
    }
    if let Some(range) = float_column(&b, "max_range_pa") {
        let svg =
            log_category_chart("largest counted stress range", &cats, "range (Pa)", &per_location(&range), (700, 420))?;
        s.push_str(&figure(
            "image/svg+xml",
            svg.as_bytes(),
            "largest counted range per label and location (log scale)",
        ));
    }
    s.push_str("</div>\n");
    if !rate.iter().any(|r| *r > 0.0) {
        s.push_str(
            "<p>Every damage rate is 0: no counted range reaches the S–N curve's endurance limit at these \
             locations.</p>\n",
        );
    }
    if let Some(cycles) = open_optional(out, "cycles")? {
        let _ = writeln!(
            s,
            "<p>The rainflow cycles behind it: {} counted cycles and half cycles in <code>cycles</code>.</p>",
            cycles.num_rows()?
        );
    }
    Ok(s)
}

/// A dataset shown as a table of all its columns (partition columns included),
/// sorted by `sort_by` ascending when that column exists: tolerant of columns
/// being added or renamed by the stage that writes it.
fn generic_table(ds: &Dataset, sort_by: &[&str]) -> Result<String> {
    let b = ds.read_table()?;
    let names: Vec<String> = b.schema().fields().iter().map(|f| f.name().clone()).collect();
    let cells: Vec<Vec<String>> = names.iter().map(|n| display_column(&b, n).unwrap_or_default()).collect();
    let mut order: Vec<usize> = (0..b.num_rows()).collect();
    if let Some(key) = sort_by.iter().find_map(|k| float_column(&b, k)) {
        // Unknown (null) first: a component whose life is unknown is not the safest one.
        order.sort_by(|&i, &j| key[j].is_nan().cmp(&key[i].is_nan()).then(key[i].total_cmp(&key[j])));
    }
    let rows: Vec<Vec<String>> = order
        .iter()
        .take(MAX_TABLE_ROWS)
        .map(|&i| cells.iter().map(|c| c.get(i).cloned().unwrap_or_default()).collect())
        .collect();
    let header: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut s = table(&header, &rows);
    if b.num_rows() > MAX_TABLE_ROWS {
        let _ = writeln!(s, "<p>First {MAX_TABLE_ROWS} of {} rows.</p>", b.num_rows());
    }
    Ok(s)
}

/// The calibrated parameters and their identifiability, the features matched, and per recording
/// the recorded against the simulated surface speed and torque and the torque–speed loop.
fn calibration_section(out: &Path) -> Result<String> {
    let Some(params) = open_optional(out, "calibration")? else {
        return Ok(absent("calibration (calibrate stage)"));
    };
    let mut s = String::from(
        "<p>Free parameters of the rig file, fitted to the recordings (docs/stages/calibrate.md). A \
         parameter marked not identifiable is one the recordings do not determine: its value is the \
         search's, not a measurement.</p>\n<h3>Parameters (<code>calibration</code>)</h3>\n",
    );
    s.push_str(&generic_table(&params, &[])?);
    if let Some(fit) = open_optional(out, "calibration_fit")? {
        s.push_str("<h3>Features, recorded against simulated (<code>calibration_fit</code>)</h3>\n");
        s.push_str(&generic_table(&fit, &[])?);
    }
    let Some(sig) = open_optional(out, "calibration_signals")? else {
        return Ok(s);
    };
    let b = sig.read_table()?;
    let ids = required(text_column(&b, "recording_id"), &sig, "recording_id")?;
    let source = required(text_column(&b, "source"), &sig, "source")?;
    let t = required(float_column(&b, "t_s"), &sig, "t_s")?;
    let speed = required(float_column(&b, "rotary_speed_rad_s"), &sig, "rotary_speed_rad_s")?;
    let torque = float_column(&b, "surface_torque_nm").unwrap_or_else(|| vec![f64::NAN; b.num_rows()]);
    let bit = float_column(&b, "bit_speed_rad_s").unwrap_or_else(|| vec![f64::NAN; b.num_rows()]);
    let recordings: std::collections::BTreeSet<&str> = ids.iter().flatten().map(String::as_str).collect();
    s.push_str("<div class=\"grid\">\n");
    for id in recordings {
        let pick = |src: &str, x: &[f64], y: &[f64]| -> Vec<(f64, f64)> {
            let pts: Vec<(f64, f64)> = (0..b.num_rows())
                .filter(|&i| ids[i].as_deref() == Some(id) && source[i].as_deref() == Some(src) && y[i].is_finite())
                .map(|i| (x[i], y[i]))
                .collect();
            decimate(&pts, SIGNAL_POINTS)
        };
        let short = &id[..id.len().min(12)];
        let mut panels = vec![("surface speed", "t (s)", "rad/s", &t, &speed)];
        if torque.iter().any(|v| v.is_finite()) {
            panels.push(("surface torque", "t (s)", "N·m", &t, &torque));
            panels.push(("torque–speed loop", "surface speed (rad/s)", "N·m", &speed, &torque));
        }
        if bit.iter().any(|v| v.is_finite()) {
            panels.push(("bit (lower-disc) speed", "t (s)", "rad/s", &t, &bit));
        }
        for (what, x_desc, unit, x, y) in panels {
            let series: Vec<Series> = ["recorded", "simulated"]
                .iter()
                .map(|src| Series { name: (*src).into(), points: pick(src, x, y) })
                .collect();
            let title = format!("{short}: {what}");
            let svg = line_chart(&title, x_desc, unit, &series, (560, 300))?;
            s.push_str(&figure("image/svg+xml", svg.as_bytes(), &format!("{what}, recording {id}")));
        }
    }
    s.push_str("</div>\n");
    Ok(s)
}

fn life_section(out: &Path) -> Result<String> {
    let mut s = String::new();
    match open_optional(out, "component_life")? {
        Some(ds) => {
            s.push_str("<h3>Components, shortest remaining life first</h3>\n");
            s.push_str(&generic_table(&ds, &["remaining_life_h", "remaining_life_p10_h", "life_p10_h", "life_h"])?);
        }
        None => s.push_str(&absent("component_life (life stage)")),
    }
    for (name, what) in [("trip_life", "Damage per trip"), ("recording_life", "Damage per recording")] {
        if let Some(ds) = open_optional(out, name)? {
            let _ = writeln!(s, "<h3>{what} (<code>{name}</code>)</h3>");
            s.push_str(&generic_table(&ds, &[])?);
        }
    }
    Ok(s)
}

fn datasets_section(out: &Path) -> Result<String> {
    let mut manifests = Vec::new();
    let entries = match std::fs::read_dir(out) {
        Ok(e) => e,
        Err(source) => return Err(ReportError::Io { path: out.to_path_buf(), source }),
    };
    for e in entries {
        let e = e.map_err(|source| ReportError::Io { path: out.to_path_buf(), source })?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name.starts_with('_') || !e.path().is_dir() {
            continue;
        }
        if let Some(m) = Manifest::read_optional(&e.path())? {
            manifests.push(m);
        }
    }
    if manifests.is_empty() {
        return Ok(absent("datasets with manifests"));
    }
    manifests.sort_by(|a, b| a.dataset.cmp(&b.dataset));
    let rows: Vec<Vec<String>> = manifests
        .iter()
        .map(|m| {
            vec![
                m.dataset.clone(),
                m.stage.clone(),
                m.rows.to_string(),
                m.partition_keys.join(", "),
                m.files.len().to_string(),
                m.content_hash.chars().take(16).collect(),
                m.created_at.clone(),
            ]
        })
        .collect();
    let mut s = table(&["dataset", "stage", "rows", "partition keys", "files", "content hash", "created"], &rows);
    for m in &manifests {
        let _ = writeln!(
            s,
            "<details><summary><code>{}/_manifest.json</code></summary><pre>{}</pre></details>",
            escape(&m.dataset),
            escape(&m.to_json())
        );
    }
    Ok(s)
}
