//! `drilltwin inspect DATASET`: works on our datasets and on any Parquet file
//! or hive directory.

use arrow_cast::pretty::pretty_format_batches;
use std::path::PathBuf;
use std::process::ExitCode;

use drilltwin::dataset::units::{DESCRIPTION_KEY, unit_from_suffix};
use drilltwin::dataset::{Dataset, units};

use super::Global;

/// Arguments of `inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A dataset name under --out, a dataset directory, a hive directory or a Parquet file.
    pub dataset: PathBuf,
    /// Also print the first N rows.
    #[arg(long, default_value_t = 0)]
    pub head: usize,
    /// Print the full manifest as JSON.
    #[arg(long)]
    pub manifest: bool,
}

/// Prints schema with units, rows, partitions and manifest.
pub fn run(global: &Global, args: Args) -> anyhow::Result<ExitCode> {
    let path = if args.dataset.exists() { args.dataset.clone() } else { global.out.join(&args.dataset) };
    let ds = Dataset::open(&path)?;
    let schema = ds.file_schema()?;
    println!("dataset   {}", path.display());
    println!("rows      {}", ds.num_rows()?);
    println!("files     {}", ds.files.len());
    if let Some(m) = &ds.manifest {
        println!("stage     {} (drilltwin {}, schema v{})", m.stage, m.crate_version, m.schema_version);
        println!("created   {}", m.created_at);
        println!("content   {}", m.content_hash);
        println!("config    {} {}", m.config_hash, m.config);
        for i in &m.inputs {
            println!("input     {} {}", i.name, i.content_hash);
        }
    } else {
        println!("manifest  none (not written by drilltwin)");
    }
    let keys = ds.partition_keys();
    let partitions = ds.partitions();
    if !keys.is_empty() {
        println!("partitioned by {} ({} partitions)", keys.join(", "), partitions.len());
        let rows_of =
            |p: &str| ds.manifest.as_ref().and_then(|m| m.partitions.iter().find(|e| e.path == p).map(|e| e.rows));
        for p in &partitions {
            match rows_of(p) {
                Some(r) => println!("  {p}  ({r} rows)"),
                None => println!("  {p}"),
            }
        }
    }
    println!("columns");
    let width = schema.fields().iter().map(|f| f.name().len()).max().unwrap_or(4).max(4);
    for f in schema.fields() {
        let unit = match units::field_unit(f) {
            Some(u) => u.to_string(),
            None => unit_from_suffix(f.name()).map(|u| format!("{u} (from name)")).unwrap_or_else(|| "-".into()),
        };
        let desc = f.metadata().get(DESCRIPTION_KEY).map(String::as_str).unwrap_or("");
        println!("  {:<width$}  {:<24} {:<18} {}", f.name(), f.data_type().to_string(), unit, desc);
    }
    for k in &keys {
        println!("  {k:<width$}  {:<24} {:<18} hive partition", "Utf8", "-");
    }
    if args.manifest
        && let Some(m) = &ds.manifest
    {
        print!("{}", m.to_json());
    }
    if args.head > 0 {
        let mut rows = Vec::new();
        let mut n = 0;
        for f in &ds.files {
            for b in drilltwin::dataset::read_file(f)? {
                let take = (args.head - n).min(b.num_rows());
                rows.push(b.slice(0, take));
                n += take;
                if n >= args.head {
                    break;
                }
            }
            if n >= args.head {
                break;
            }
        }
        println!("{}", pretty_format_batches(&rows)?);
    }
    Ok(ExitCode::SUCCESS)
}
