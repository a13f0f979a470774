//! The Arrow column toolkit every stage uses: builders of owned columns, typed column access
//! whose errors name the file and the column, and atomic writes of stage-owned files.

use arrow_array::types::Float64Type;
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray, cast::AsArray,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Field};
use std::path::Path;
use std::sync::Arc;

use crate::dataset::DatasetFile;
use crate::pipeline::StageError;

/// The element field of `List<Float64>` columns (non-null values).
pub fn f64_item() -> Arc<Field> {
    Arc::new(Field::new("item", DataType::Float64, false))
}
/// The element field of `List<Utf8>` columns.
pub fn utf8_item() -> Arc<Field> {
    Arc::new(Field::new("item", DataType::Utf8, false))
}
/// `List<Float64>` data type.
pub fn list_f64_type() -> DataType {
    DataType::List(f64_item())
}

/// Builds a `List<Float64>` array, one list per row.
pub fn list_f64<'a>(rows: impl IntoIterator<Item = &'a [f64]>) -> ArrayRef {
    let rows: Vec<&[f64]> = rows.into_iter().collect();
    let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
    let values = Float64Array::from_iter_values(rows.iter().flat_map(|r| r.iter().copied()));
    Arc::new(ListArray::new(f64_item(), offsets, Arc::new(values), None))
}

/// Builds a `List<Utf8>` array, one list per row.
pub fn list_utf8(rows: &[Vec<String>]) -> ArrayRef {
    let offsets = OffsetBuffer::from_lengths(rows.iter().map(Vec::len));
    let values = StringArray::from_iter_values(rows.iter().flatten());
    Arc::new(ListArray::new(utf8_item(), offsets, Arc::new(values), None))
}

/// `Utf8` column (shorthand constructors for owned columns follow).
pub fn strings<S: AsRef<str>>(v: impl IntoIterator<Item = S>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(v))
}
/// `Float64` column.
pub fn floats(v: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(v))
}
/// `Int64` column.
pub fn ints(v: impl IntoIterator<Item = i64>) -> ArrayRef {
    Arc::new(Int64Array::from_iter_values(v))
}
/// `Boolean` column.
pub fn bools(v: impl IntoIterator<Item = bool>) -> ArrayRef {
    Arc::new(BooleanArray::from(v.into_iter().collect::<Vec<_>>()))
}
/// `n` copies of one string (the partition-key columns of a per-item batch).
pub fn repeated(n: usize, s: &str) -> ArrayRef {
    Arc::new(StringArray::from(vec![s; n]))
}

fn column<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a ArrayRef, StageError> {
    batch.column_by_name(name).ok_or_else(|| StageError::data(what, Some(name), None, "missing"))
}

fn bad_type(what: &str, name: &str, expected: &str, found: &DataType) -> StageError {
    StageError::data(what, Some(name), None, format!("must be {expected}, found {found}"))
}

/// A `Float64` column, or an error naming `what` (dataset/file) and the column.
pub fn col_f64<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a Float64Array, StageError> {
    let c = column(batch, name, what)?;
    c.as_primitive_opt::<Float64Type>().ok_or_else(|| bad_type(what, name, "Float64", c.data_type()))
}
/// An `Int64` column.
pub fn col_i64<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a Int64Array, StageError> {
    let c = column(batch, name, what)?;
    c.as_primitive_opt::<arrow_array::types::Int64Type>().ok_or_else(|| bad_type(what, name, "Int64", c.data_type()))
}
/// A `Utf8` column.
pub fn col_str<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a StringArray, StageError> {
    let c = column(batch, name, what)?;
    c.as_string_opt::<i32>().ok_or_else(|| bad_type(what, name, "Utf8", c.data_type()))
}
/// A `Boolean` column.
pub fn col_bool<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a BooleanArray, StageError> {
    let c = column(batch, name, what)?;
    c.as_boolean_opt().ok_or_else(|| bad_type(what, name, "Boolean", c.data_type()))
}
/// A `List<_>` column.
pub fn col_list<'a>(batch: &'a RecordBatch, name: &str, what: &str) -> Result<&'a ListArray, StageError> {
    let c = column(batch, name, what)?;
    c.as_list_opt::<i32>().ok_or_else(|| bad_type(what, name, "List", c.data_type()))
}
/// Row `i` of a `List<Float64>` column as a vector.
pub fn list_row_f64(list: &ListArray, i: usize, what: &str, name: &str) -> Result<Vec<f64>, StageError> {
    let v = list.value(i);
    let a = v.as_primitive_opt::<Float64Type>().ok_or_else(|| bad_type(what, name, "List<Float64>", v.data_type()))?;
    if a.null_count() > 0 {
        return Err(StageError::data(what, Some(name), Some(i), "holds nulls"));
    }
    Ok(a.values().to_vec())
}

/// The value of hive key `key` of a dataset file.
pub fn partition_value<'a>(f: &'a DatasetFile, key: &str) -> Result<&'a str, StageError> {
    f.partition
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .ok_or_else(|| StageError::file(&f.path, None, format!("the file is not under a `{key}=` partition")))
}

/// Writes `bytes` to `path` atomically: a hidden temp file in the same directory, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StageError> {
    let dir = path.parent().ok_or_else(|| StageError::file(path, None, "no parent directory"))?;
    std::fs::create_dir_all(dir).map_err(|e| StageError::io("creating", dir, e))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| StageError::io("writing", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| StageError::io(format!("renaming {} to", tmp.display()), path, e))?;
    Ok(())
}

/// A numeric column of a batch as `f64` (integer columns are cast, nulls become NaN), or an
/// error naming `what` and listing the columns the batch has.
pub fn f64_column(batch: &RecordBatch, name: &str, what: &str) -> Result<Vec<f64>, StageError> {
    let col = batch.column_by_name(name).ok_or_else(|| missing_listing(batch, name, what))?;
    let cast = arrow_cast::cast(col, &DataType::Float64)
        .map_err(|e| StageError::data(what, Some(name), None, format!("{} is not numeric: {e}", col.data_type())))?;
    let a = cast.as_primitive::<Float64Type>();
    Ok((0..a.len()).map(|i| if a.is_null(i) { f64::NAN } else { a.value(i) }).collect())
}

/// A text column of a batch (other types are cast), or an error listing the columns.
pub fn str_column(batch: &RecordBatch, name: &str, what: &str) -> Result<Vec<String>, StageError> {
    let col = batch.column_by_name(name).ok_or_else(|| missing_listing(batch, name, what))?;
    let cast = arrow_cast::cast(col, &DataType::Utf8)
        .map_err(|e| StageError::data(what, Some(name), None, format!("{} is not text: {e}", col.data_type())))?;
    let a = cast.as_string::<i32>();
    Ok((0..a.len()).map(|i| a.value(i).to_string()).collect())
}

fn missing_listing(batch: &RecordBatch, name: &str, what: &str) -> StageError {
    let names: Vec<&str> = batch.schema_ref().fields().iter().map(|f| f.name().as_str()).collect();
    StageError::data(what, Some(name), None, format!("missing; available columns: {names:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_schema::Schema;

    fn batch() -> RecordBatch {
        let schema =
            Schema::new(vec![Field::new("t_s", DataType::Float64, false), Field::new("label", DataType::Utf8, false)]);
        RecordBatch::try_new(Arc::new(schema), vec![floats([0.0, 1.0]), strings(["a", "b"])]).unwrap()
    }

    #[test]
    fn column_errors_name_dataset_and_column() {
        let b = batch();
        let e = col_f64(&b, "x_m", "runs label=a/part-00000.parquet").unwrap_err();
        assert_eq!(e.to_string(), "dataset `runs label=a/part-00000.parquet`, column `x_m`: missing");
        let e = col_f64(&b, "label", "runs").unwrap_err();
        assert_eq!(e.to_string(), "dataset `runs`, column `label`: must be Float64, found Utf8");
        let e = f64_column(&b, "strain", "loads label=a").unwrap_err();
        assert_eq!(
            e.to_string(),
            "dataset `loads label=a`, column `strain`: missing; available columns: [\"t_s\", \"label\"]"
        );
        assert!(matches!(e, StageError::Data { row: None, .. }));
    }

    #[test]
    fn a_null_in_a_list_row_names_the_row() {
        let list = ListArray::from_iter_primitive::<Float64Type, _, _>([Some(vec![Some(1.0)]), Some(vec![None])]);
        let e = list_row_f64(&list, 1, "windows", "x_m").unwrap_err();
        assert_eq!(e.to_string(), "dataset `windows`, column `x_m`, row 1: holds nulls");
    }

    #[test]
    fn a_file_outside_its_partition_is_named() {
        let f = DatasetFile {
            path: "out/runs/part-00000.parquet".into(),
            rel_path: "part-00000.parquet".into(),
            partition: Vec::new(),
        };
        let e = partition_value(&f, "label").unwrap_err();
        assert_eq!(e.to_string(), "out/runs/part-00000.parquet: the file is not under a `label=` partition");
    }
}
