//! Reading a user's load or stress history for `drilltwin fatigue --input`: Parquet (a file
//! recognised by its `PAR1` magic bytes, or a dataset directory), CSV (comma-separated), or
//! whitespace-separated text (`t x` files, `.txt`, `.dat`, anything that is not Parquet).
//!
//! Text files: lines starting with `#` are comments; the first other line is a header row unless
//! every field of it is a number (or `--no-header` is given), in which case the columns are named
//! `1`, `2`, … (1-based, like awk's `$1`). A blank line inside the data is an error unless the
//! caller allows skipping it; blank lines at the end are skipped and reported. Every error names
//! the file, the line (and 0-based data row), the column and what was found.

use anyhow::{Context, bail};
use arrow_array::{Array, Float64Array, RecordBatch, StringArray};
use arrow_schema::DataType;
use std::io::Read;
use std::path::{Path, PathBuf};

use drilltwin::dataset::Dataset;

/// How to read a text file.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReadOptions {
    /// The first line is data, not a header (`--no-header`).
    pub no_header: bool,
    /// Skip blank lines inside the data instead of failing (`--skip-blank-lines`); they are
    /// reported either way.
    pub skip_blank_lines: bool,
}

/// What kind of file it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableKind {
    /// A Parquet file or dataset directory.
    Parquet,
    /// Comma-separated text.
    Csv,
    /// Whitespace-separated text.
    Whitespace,
}

#[derive(Debug, Clone, Copy)]
struct TextRow {
    /// 1-based line number in the file.
    line: usize,
    start: usize,
    end: usize,
}

/// A table read from a user file; columns are parsed on demand, so a text column that is never
/// used may hold anything.
pub struct LoadTable {
    path: PathBuf,
    kind: TableKind,
    names: Vec<String>,
    header: bool,
    text: String,
    rows: Vec<TextRow>,
    batch: Option<RecordBatch>,
    comment_lines: usize,
    /// Things the reader did that the user should know about (skipped blank lines, …).
    pub notes: Vec<String>,
}

impl LoadTable {
    /// Reads `path`: Parquet by content (magic bytes), a directory as a dataset, else text.
    pub fn read(path: &Path, opts: ReadOptions) -> anyhow::Result<LoadTable> {
        let shown = path.display();
        if path.is_dir() {
            let ds =
                Dataset::open(path).with_context(|| format!("reading {shown} (a directory: a Parquet dataset)"))?;
            return Ok(Self::from_batch(path, ds.read_table()?));
        }
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .with_context(|| format!("reading {shown}"))?;
        if bytes.starts_with(b"PAR1") {
            let ds = Dataset::open(path).with_context(|| format!("reading {shown} (Parquet: it starts with PAR1)"))?;
            return Ok(Self::from_batch(path, ds.read_table()?));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            anyhow::anyhow!(
                "{shown}: neither Parquet (no PAR1 magic bytes) nor text (invalid UTF-8 at byte {}); give a Parquet, CSV or whitespace-separated text file",
                e.utf8_error().valid_up_to()
            )
        })?;
        Self::from_text(path, text, opts)
    }

    fn from_batch(path: &Path, batch: RecordBatch) -> LoadTable {
        LoadTable {
            path: path.to_path_buf(),
            kind: TableKind::Parquet,
            names: batch.schema().fields().iter().map(|f| f.name().clone()).collect(),
            header: true,
            text: String::new(),
            rows: Vec::new(),
            batch: Some(batch),
            comment_lines: 0,
            notes: Vec::new(),
        }
    }

    fn from_text(path: &Path, text: String, opts: ReadOptions) -> anyhow::Result<LoadTable> {
        let shown = path.display().to_string();
        let mut lines: Vec<TextRow> = Vec::new();
        let mut pos = 0;
        for (i, l) in text.split_inclusive('\n').enumerate() {
            let body = l.strip_suffix('\n').unwrap_or(l);
            let body = body.strip_suffix('\r').unwrap_or(body);
            lines.push(TextRow { line: i + 1, start: pos, end: pos + body.len() });
            pos += l.len();
        }
        let slice = |r: &TextRow| &text[r.start..r.end];
        let mut comment_lines = 0;
        let mut content: Vec<TextRow> = Vec::new();
        let mut blanks: Vec<usize> = Vec::new();
        let mut notes = Vec::new();
        for r in &lines {
            let s = slice(r).trim();
            if s.starts_with('#') {
                comment_lines += 1;
            } else if s.is_empty() {
                blanks.push(r.line);
            } else {
                if !blanks.is_empty() && content.is_empty() {
                    notes.push(format!(
                        "skipped {} blank line{} before the first row (line{} {})",
                        blanks.len(),
                        if blanks.len() == 1 { "" } else { "s" },
                        if blanks.len() == 1 { "" } else { "s" },
                        list_lines(&blanks)
                    ));
                }
                if let Some(&first) = blanks.first()
                    && !content.is_empty()
                {
                    if !opts.skip_blank_lines {
                        bail!(
                            "{shown} line {first} is blank (inside the data); remove it, or pass --skip-blank-lines to skip blank lines"
                        );
                    }
                    notes.push(format!(
                        "skipped {} blank line{} inside the data (line{} {})",
                        blanks.len(),
                        if blanks.len() == 1 { "" } else { "s" },
                        if blanks.len() == 1 { "" } else { "s" },
                        list_lines(&blanks)
                    ));
                }
                blanks.clear();
                content.push(*r);
            }
        }
        if !blanks.is_empty() && !content.is_empty() {
            notes.push(format!(
                "skipped {} blank line{} at the end (line{} {})",
                blanks.len(),
                if blanks.len() == 1 { "" } else { "s" },
                if blanks.len() == 1 { "" } else { "s" },
                list_lines(&blanks)
            ));
        }
        let Some(first) = content.first().copied() else {
            bail!("{shown}: no data (the file is empty or holds only blank and `#` comment lines)");
        };
        let kind = if slice(&first).contains(',') { TableKind::Csv } else { TableKind::Whitespace };
        let first_fields = split_fields(slice(&first), kind);
        let numeric = first_fields.iter().all(|f| parse_number(f).is_ok());
        let header = !opts.no_header && !numeric;
        let names: Vec<String> = if header {
            let mut names = Vec::new();
            for (i, f) in first_fields.iter().enumerate() {
                let n = unquote(f.trim()).to_string();
                let n = if n.is_empty() { (i + 1).to_string() } else { n };
                if names.contains(&n) {
                    bail!("{shown} line {}: column name `{n}` appears twice in the header row", first.line);
                }
                names.push(n);
            }
            names
        } else {
            (1..=first_fields.len()).map(|i| i.to_string()).collect()
        };
        let rows: Vec<TextRow> = if header { content[1..].to_vec() } else { content };
        for r in &rows {
            let n = split_fields(slice(r), kind).len();
            if n != names.len() {
                bail!(
                    "{shown} line {}: {n} field{} where the {} has {}; every row needs one value per column",
                    r.line,
                    if n == 1 { "" } else { "s" },
                    if header { "header row" } else { "first row" },
                    names.len()
                );
            }
        }
        Ok(LoadTable { path: path.to_path_buf(), kind, names, header, text, rows, batch: None, comment_lines, notes })
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        match &self.batch {
            Some(b) => b.num_rows(),
            None => self.rows.len(),
        }
    }

    /// Kind of file.
    #[cfg(test)]
    pub fn kind(&self) -> TableKind {
        self.kind
    }

    /// Column names (`1`, `2`, … for a text file without header).
    #[cfg(test)]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// One line about the format: `"CSV, header row, 401 rows"`.
    pub fn describe(&self) -> String {
        let kind = match self.kind {
            TableKind::Parquet => "Parquet",
            TableKind::Csv => "CSV",
            TableKind::Whitespace => "whitespace-separated text",
        };
        let header = match (self.kind, self.header) {
            (TableKind::Parquet, _) => String::new(),
            (_, true) => ", header row".into(),
            (_, false) => format!(", no header row (columns 1–{})", self.names.len()),
        };
        let comments =
            if self.comment_lines > 0 { format!(", {} comment lines", self.comment_lines) } else { String::new() };
        format!("{kind}{header}{comments}, {} rows", self.rows())
    }

    /// Where data row `k` (0-based) is: `"line 9 (data row 7, from 0)"` for text, `"row 7 (from 0)"`
    /// for Parquet.
    pub fn place(&self, k: usize) -> String {
        match self.rows.get(k) {
            Some(r) if self.batch.is_none() => format!("line {} (data row {k}, from 0)", r.line),
            _ => format!("row {k} (from 0)"),
        }
    }

    /// A numeric column; every value must be a finite number. Errors name the file, the row
    /// and what was found.
    pub fn column(&self, name: &str) -> anyhow::Result<Vec<f64>> {
        let shown = self.path.display();
        let Some(idx) = self.names.iter().position(|n| n == name) else {
            let hint = if !self.header && self.kind != TableKind::Parquet {
                " (the file has no header row, so columns are named by position)"
            } else {
                ""
            };
            bail!("{shown}: no column `{name}`; available columns: {:?}{hint}", self.names);
        };
        let bad = |k: usize, found: String| -> anyhow::Error {
            anyhow::anyhow!(
                "{shown} {}: column `{name}`: found {found}, expected a finite number; remove or interpolate it",
                self.place(k)
            )
        };
        if let Some(batch) = &self.batch {
            let col = batch.column(idx);
            if let Some(s) = col.as_any().downcast_ref::<StringArray>() {
                return (0..s.len())
                    .map(|k| {
                        if s.is_null(k) {
                            return Err(bad(k, "a null (missing value)".into()));
                        }
                        let v = s.value(k);
                        parse_number(v).map_err(|f| bad(k, f))
                    })
                    .collect();
            }
            let cast = arrow_cast::cast(col, &DataType::Float64).map_err(|e| {
                anyhow::anyhow!("{shown}: column `{name}` has type {}, which is not numeric: {e}", col.data_type())
            })?;
            let a = cast.as_any().downcast_ref::<Float64Array>().expect("cast to Float64");
            return (0..a.len())
                .map(|k| {
                    if a.is_null(k) {
                        Err(bad(k, "a null (missing value)".into()))
                    } else if !a.value(k).is_finite() {
                        Err(bad(k, format!("`{}` (not finite)", a.value(k))))
                    } else {
                        Ok(a.value(k))
                    }
                })
                .collect();
        }
        self.rows
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let fields = split_fields(&self.text[r.start..r.end], self.kind);
                parse_number(fields[idx]).map_err(|f| bad(k, f))
            })
            .collect()
    }
}

/// "5, 9, 12" or "5, 9, … (12 in all)".
fn list_lines(lines: &[usize]) -> String {
    let shown: Vec<String> = lines.iter().take(5).map(|l| l.to_string()).collect();
    if lines.len() > 5 { format!("{}, … ({} in all)", shown.join(", "), lines.len()) } else { shown.join(", ") }
}

/// Splits a line into raw fields: CSV with double-quoted fields (`""` inside quotes is a quote;
/// no line breaks inside quotes), or runs of spaces and tabs.
fn split_fields(line: &str, kind: TableKind) -> Vec<&str> {
    match kind {
        TableKind::Whitespace | TableKind::Parquet => line.split_whitespace().collect(),
        TableKind::Csv => {
            let mut out = Vec::new();
            let mut start = 0;
            let mut quoted = false;
            for (i, c) in line.char_indices() {
                match c {
                    '"' => quoted = !quoted,
                    ',' if !quoted => {
                        out.push(&line[start..i]);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            out.push(&line[start..]);
            out
        }
    }
}

/// A field without surrounding double quotes.
fn unquote(s: &str) -> &str {
    s.strip_prefix('"').and_then(|t| t.strip_suffix('"')).unwrap_or(s)
}

/// A finite number, or what was found instead: "an empty cell", "text `abc`", "`NaN` (not finite)".
fn parse_number(raw: &str) -> Result<f64, String> {
    let s = unquote(raw.trim()).trim();
    if s.is_empty() {
        return Err("an empty cell".into());
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{s}` (not finite)")),
        Err(_) => Err(format!("text `{s}`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str, opts: ReadOptions) -> anyhow::Result<LoadTable> {
        LoadTable::from_text(Path::new("t.csv"), text.to_string(), opts)
    }

    #[test]
    fn header_is_detected_and_headerless_keeps_the_first_row() {
        let t = table("t,x\n0,1\n1,2\n", ReadOptions::default()).unwrap();
        assert_eq!(t.names(), ["t", "x"]);
        assert_eq!(t.column("x").unwrap(), vec![1.0, 2.0]);
        let t = table("0,+0\n1,2\n", ReadOptions::default()).unwrap();
        assert_eq!(t.names(), ["1", "2"]);
        assert_eq!(t.column("2").unwrap(), vec![0.0, 2.0], "the first row is data, not a header");
        let t = table("0 1.5\n0.5\t-2\n", ReadOptions::default()).unwrap();
        assert_eq!(t.kind(), TableKind::Whitespace);
        assert_eq!(t.column("1").unwrap(), vec![0.0, 0.5]);
        assert_eq!(t.column("2").unwrap(), vec![1.5, -2.0]);
    }

    #[test]
    fn no_header_turns_a_header_into_an_error_naming_the_line() {
        let t = table("t,x\n0,1\n", ReadOptions { no_header: true, ..Default::default() }).unwrap();
        let e = t.column("2").unwrap_err().to_string();
        assert!(e.contains("line 1 (data row 0, from 0)") && e.contains("text `x`"), "{e}");
    }

    #[test]
    fn cells_report_what_was_found() {
        let t = table("# a comment\nt x\n0 1\n1 abc\n2 NaN\n", ReadOptions::default()).unwrap();
        let e = t.column("x").unwrap_err().to_string();
        assert!(e.contains("t.csv line 4 (data row 1, from 0)") && e.contains("text `abc`"), "{e}");
        let t = table("t,x\n0,1\n1,\n", ReadOptions::default()).unwrap();
        assert!(t.column("x").unwrap_err().to_string().contains("an empty cell"));
        let t = table("t,x\n0,inf\n", ReadOptions::default()).unwrap();
        assert!(t.column("x").unwrap_err().to_string().contains("`inf` (not finite)"));
        let t = table("t,x\n0,1\n", ReadOptions::default()).unwrap();
        let e = t.column("y").unwrap_err().to_string();
        assert!(e.contains("available columns") && e.contains("\"x\""), "{e}");
    }

    #[test]
    fn blank_lines_are_rejected_or_reported() {
        let e = table("t,x\n0,1\n\n1,2\n", ReadOptions::default()).err().unwrap().to_string();
        assert!(e.contains("line 3 is blank") && e.contains("--skip-blank-lines"), "{e}");
        let t = table("t,x\n0,1\n\n1,2\n", ReadOptions { skip_blank_lines: true, ..Default::default() }).unwrap();
        assert_eq!(t.column("x").unwrap(), vec![1.0, 2.0]);
        assert!(t.notes[0].contains("skipped 1 blank line inside the data (line 3)"), "{:?}", t.notes);
        assert_eq!(t.place(1), "line 4 (data row 1, from 0)");
        let t = table("t,x\n0,1\n1,2\n\n\n", ReadOptions::default()).unwrap();
        assert_eq!(t.rows(), 2);
        assert!(t.notes[0].contains("2 blank lines at the end (lines 4, 5)"), "{:?}", t.notes);
    }

    #[test]
    fn ragged_rows_and_quotes() {
        let e = table("t,x\n0,1\n1\n", ReadOptions::default()).err().unwrap().to_string();
        assert!(e.contains("line 3: 1 field where the header row has 2"), "{e}");
        let t = table("\"t\",\"x, MPa\"\n\"0\",\"1.5\"\r\n", ReadOptions::default()).unwrap();
        assert_eq!(t.names(), ["t", "x, MPa"]);
        assert_eq!(t.column("x, MPa").unwrap(), vec![1.5]);
        let e = table("a,a\n1,2\n", ReadOptions::default()).err().unwrap().to_string();
        assert!(e.contains("appears twice"), "{e}");
        assert!(table("# only\n\n", ReadOptions::default()).is_err());
    }
}
