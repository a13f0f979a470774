//! `drilltwin fatigue`: without `--input`, runs the pipeline's fatigue stage; with `--input`,
//! assesses one user history (a stress column, or six load columns with a location) and writes
//! `user_cycles` and `user_damage` under `--out`.

use anyhow::{Context, bail};
use arrow::array::RecordBatch;
use arrow::datatypes::{DataType, Field, Schema};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use drilltwin::dataset::hash::file_sha256;
use drilltwin::dataset::{Dataset, DatasetWriter, InputRef, Provenance};
use drilltwin::pipeline::OutputLock;
use drilltwin::stages::fatigue::{
    LOAD_COLUMNS, LocationSet, RunResult, cycles_batch, cycles_schema, f64_column, run_damage_batch, run_damage_schema,
    run_series,
};

use super::Global;
use super::stage::{PipelineArg, run_stage};

/// Unit of a `--column` stress history.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum StressUnit {
    /// Pascal.
    #[value(name = "Pa", alias = "pa")]
    Pa,
    /// Megapascal.
    #[value(name = "MPa", alias = "mpa")]
    MPa,
}

/// Arguments of `fatigue`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pipeline: PipelineArg,
    /// A user history to assess (.csv with a header row, or .parquet) instead of running the stage.
    #[arg(long)]
    input: Option<PathBuf>,
    /// Column holding an equivalent stress history; without it the six load columns are read.
    #[arg(long, requires = "input")]
    column: Option<String>,
    /// Unit of `--column`.
    #[arg(long, value_enum, default_value = "Pa", requires = "column")]
    unit: StressUnit,
    /// The six load columns (bending_x, bending_y, shear_x, shear_y, axial, torque; N·m and N).
    #[arg(long, value_delimiter = ',', num_args = 6, requires = "input", conflicts_with = "column",
          default_values_t = LOAD_COLUMNS.map(String::from))]
    load_columns: Vec<String>,
    /// Location file with the S–N curve, mean-stress method and (for loads) the stress route.
    #[arg(long, requires = "input")]
    location: Option<PathBuf>,
    /// Location of that file to use.
    #[arg(long, requires = "input")]
    location_name: Option<String>,
    /// Sample rate of the history [Hz] (duration = samples / rate).
    #[arg(long, requires = "input", conflicts_with = "time_column")]
    sample_rate_hz: Option<f64>,
    /// Time column [s] (duration = samples × mean spacing).
    #[arg(long, requires = "input")]
    time_column: Option<String>,
    /// Dataset name for the cycles under --out.
    #[arg(long, default_value = "user_cycles", requires = "input")]
    cycles_dataset: String,
    /// Dataset name for the damage summary under --out.
    #[arg(long, default_value = "user_damage", requires = "input")]
    damage_dataset: String,
}

/// Runs the stage, or assesses a user history.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let Some(input) = args.input.clone() else {
        return run_stage(global, args.pipeline.source()?, "fatigue");
    };
    let (Some(loc_file), Some(loc_name)) = (&args.location, &args.location_name) else {
        bail!("--input needs --location FILE and --location-name NAME (they give the S–N curve and methods)");
    };
    let set = LocationSet::from_path(loc_file)?;
    let loc = set.locations.get(loc_name).with_context(|| {
        format!("{}: no location `{loc_name}`; it defines {:?}", loc_file.display(), set.locations.keys())
    })?;
    let table = read_table(&input)?;
    let what = input.display().to_string();
    let rows = table.num_rows();
    let t: Vec<f64> = match (&args.time_column, args.sample_rate_hz) {
        (Some(tc), _) => f64_column(&table, tc, &what).map_err(anyhow::Error::from_boxed)?,
        (None, Some(fs)) => {
            if !(fs.is_finite() && fs > 0.0) {
                bail!("--sample-rate-hz must be a positive rate in Hz, got {fs}");
            }
            (0..rows).map(|k| k as f64 / fs).collect()
        }
        (None, None) => bail!("give --sample-rate-hz F or --time-column NAME so damage per hour can be computed"),
    };
    let run_id = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let result: RunResult = match &args.column {
        Some(col) => {
            let scale = match args.unit {
                StressUnit::Pa => 1.0,
                StressUnit::MPa => 1e6,
            };
            let stress = f64_column(&table, col, &what).map_err(anyhow::Error::from_boxed)?;
            if let Some(k) = stress.iter().position(|x| !x.is_finite()) {
                bail!(
                    "{what}: column `{col}` row {k} (data row {}, line {} of a CSV) is {}; remove or interpolate it",
                    k,
                    k + 2,
                    stress[k]
                );
            }
            let eq: Vec<f64> = stress.iter().map(|x| x * scale).collect();
            let duration_s = drilltwin::stages::fatigue::duration_from_times(&t)
                .with_context(|| format!("{what}: needs at least 2 samples with increasing time"))?;
            let assessment = loc.assess_equivalent(eq.clone())?;
            RunResult { run_id, location: loc.name.clone(), t, sigma: eq, tau: vec![0.0; rows], assessment, duration_s, equivalent_method: "column" }
        }
        None => {
            let mut loads: [Vec<f64>; 6] = Default::default();
            for (slot, col) in loads.iter_mut().zip(&args.load_columns) {
                *slot = f64_column(&table, col, &what).map_err(anyhow::Error::from_boxed)?;
                if let Some(k) = slot.iter().position(|x| !x.is_finite()) {
                    bail!(
                        "{what}: column `{col}` row {k} (line {} of a CSV) is {}; remove or interpolate it",
                        k + 2,
                        slot[k]
                    );
                }
            }
            run_series(loc, &run_id, t, &loads, &what).map_err(anyhow::Error::from_boxed)?
        }
    };
    write_outputs(global, &args, &input, loc_file, &set, &result)?;
    if !global.quiet {
        print_summary(&args, &input, &result, loc, &global.out);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(args: &Args, input: &Path, r: &RunResult, loc: &drilltwin::stages::fatigue::Location, out: &Path) {
    let a = &r.assessment;
    let what = match &args.column {
        Some(c) => format!("column `{c}` ({:?})", args.unit),
        None => format!("loads {:?} via the location's stress route", args.load_columns),
    };
    let rate = r.damage_per_h();
    println!("input       {} — {what}", input.display());
    println!("samples     {} over {:.6} s", r.t.len(), r.duration_s);
    println!(
        "location    {} (S–N {}; mean stress {}; equivalent {})",
        loc.name,
        loc.sn_label,
        loc.config.mean_stress.name(),
        if args.column.is_some() { "column as given" } else { loc.config.equivalent.name() }
    );
    println!(
        "cycles      {} counted ({} records), max range {:.4} MPa",
        a.cycle_count(),
        a.cycles.len(),
        a.max_range() / 1e6
    );
    println!("damage      {:.6e}", a.damage);
    println!("damage/h    {rate:.6e} 1/h");
    if rate == 0.0 {
        println!("life        infinite (no cycle above the endurance limit)");
    } else {
        println!("life        {:.6} h", 1.0 / rate);
    }
    println!("wrote       {} and {} under {}", args.cycles_dataset, args.damage_dataset, out.display());
}

fn write_outputs(
    global: &Global,
    args: &Args,
    input: &Path,
    loc_file: &Path,
    set: &LocationSet,
    r: &RunResult,
) -> anyhow::Result<()> {
    let _lock = OutputLock::acquire(&global.out)?;
    let config = serde_json::json!({
        "input": input.display().to_string(),
        "column": args.column,
        "unit": args.unit,
        "load_columns": if args.column.is_some() { None } else { Some(&args.load_columns) },
        "location": loc_file.display().to_string(),
        "location_name": args.location_name,
        "sample_rate_hz": args.sample_rate_hz,
        "time_column": args.time_column,
    });
    let inputs = vec![
        InputRef { name: format!("file:{}", input.display()), content_hash: file_sha256(input)? },
        InputRef { name: format!("file:{}", loc_file.display()), content_hash: file_sha256(loc_file)? },
    ];
    let prov = Provenance::new("fatigue", config, inputs);
    let mut w = DatasetWriter::create(&global.out, &args.cycles_dataset, cycles_schema(), &[], prov.clone())?;
    w.write(&[], &cycles_batch(r)?)?;
    w.commit()?;
    let mut w = DatasetWriter::create(&global.out, &args.damage_dataset, run_damage_schema(), &[], prov)?;
    w.write(&[], &run_damage_batch(&[r], set)?)?;
    w.commit()?;
    Ok(())
}

/// Reads a CSV (header row; every column read as text and parsed later, so `NaN` and empty
/// cells are found and reported by row) or a Parquet file / dataset.
fn read_table(path: &Path) -> anyhow::Result<RecordBatch> {
    let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if !is_csv {
        let ds = Dataset::open(path).with_context(|| format!("reading {}", path.display()))?;
        return Ok(ds.read_table()?);
    }
    let file = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut header = String::new();
    BufReader::new(&file).read_line(&mut header).with_context(|| format!("reading {}", path.display()))?;
    let names: Vec<String> = header.trim_end().split(',').map(|s| s.trim().trim_matches('"').to_string()).collect();
    if names.iter().all(|n| n.is_empty()) {
        bail!("{}: empty CSV (expected a header row with column names)", path.display());
    }
    let schema = Arc::new(Schema::new(names.iter().map(|n| Field::new(n, DataType::Utf8, true)).collect::<Vec<_>>()));
    let file = std::fs::File::open(path)?;
    let reader = arrow::csv::ReaderBuilder::new(schema.clone())
        .with_header(true)
        .build(file)
        .with_context(|| format!("reading {}", path.display()))?;
    let batches: Vec<RecordBatch> =
        reader.collect::<Result<_, _>>().with_context(|| format!("parsing {}", path.display()))?;
    let text = arrow::compute::concat_batches(&schema, &batches)?;
    // Parse to f64 where a column is numeric; keep it as text otherwise (f64_column reports it).
    let mut fields = Vec::new();
    let mut cols: Vec<arrow::array::ArrayRef> = Vec::new();
    for (f, c) in schema.fields().iter().zip(text.columns()) {
        let s = c.as_any().downcast_ref::<arrow::array::StringArray>().expect("utf8 schema");
        let parsed: Option<Vec<f64>> = (0..s.len())
            .map(|i| if s.is_null(i) { Some(f64::NAN) } else { s.value(i).trim().parse::<f64>().ok() })
            .collect();
        match parsed {
            Some(v) => {
                fields.push(Field::new(f.name(), DataType::Float64, false));
                cols.push(Arc::new(arrow::array::Float64Array::from(v)));
            }
            None => {
                fields.push(f.as_ref().clone());
                cols.push(c.clone());
            }
        }
    }
    Ok(RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?)
}

use arrow::array::Array;
