//! One column table per dataset: each column's field (name, type, unit, description) sits next
//! to the function that builds its values, so a dataset's Arrow schema and its batches come
//! from the same list and cannot disagree on column order, type or metadata.
//!
//! A table is generic over what a batch is built from: `Table<[Row]>` for row records (the
//! `add_*` shorthands map one field of each row), or a whole struct of columns (a simulated
//! run's time series) with [`Table::column`].
//!
//! ```
//! use arrow_schema::DataType;
//! use drilltwin::dataset::units::{plain_field, si_field};
//! use drilltwin::stages::io::Table;
//!
//! struct Run { id: String, duration_s: f64 }
//! let table = Table::<[Run]>::new()
//!     .add_str(plain_field("run_id", DataType::Utf8, "run identity"), |r| &r.id)
//!     .add_f64(si_field("duration_s", DataType::Float64, "simulated time"), |r| r.duration_s);
//! let runs = [Run { id: "a".into(), duration_s: 2.0 }];
//! let batch = table.batch(&runs).unwrap();
//! assert_eq!(batch.schema(), table.schema());
//! assert_eq!(batch.num_rows(), 1);
//! ```

use arrow_array::RecordBatch;
use arrow_array::{ArrayRef, Float64Array, Int64Array, StringArray, UInt32Array, UInt64Array};
use arrow_schema::ArrowError;
use arrow_schema::{Field, Schema, SchemaRef};
use std::sync::Arc;

use super::columns::{bools, floats, ints, strings};

type Values<R> = Box<dyn Fn(&R) -> ArrayRef + Send + Sync>;

/// The columns of one dataset, in schema order, each with its value builder.
pub struct Table<R: ?Sized> {
    columns: Vec<(Field, Values<R>)>,
}

impl<R: ?Sized> Default for Table<R> {
    fn default() -> Self {
        Self { columns: Vec::new() }
    }
}

impl<R: ?Sized> Table<R> {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a column: its field and the function that builds its values from `R`.
    pub fn column(mut self, field: Field, values: impl Fn(&R) -> ArrayRef + Send + Sync + 'static) -> Self {
        self.columns.push((field, Box::new(values)));
        self
    }

    /// The dataset's Arrow schema.
    pub fn schema(&self) -> SchemaRef {
        Arc::new(Schema::new(self.columns.iter().map(|(f, _)| f.clone()).collect::<Vec<_>>()))
    }

    /// Column names in schema order.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|(f, _)| f.name().as_str()).collect()
    }

    /// One batch built from `rows`, with [`Table::schema`].
    pub fn batch(&self, rows: &R) -> Result<RecordBatch, ArrowError> {
        let arrays = self.columns.iter().map(|(_, values)| values(rows)).collect();
        RecordBatch::try_new(self.schema(), arrays)
    }
}

impl<T> Table<[T]> {
    /// A `Float64` column, one value per row.
    pub fn add_f64(self, field: Field, get: impl Fn(&T) -> f64 + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| floats(rows.iter().map(&get)))
    }
    /// A nullable `Float64` column (`None` is null: unknown, never a number).
    pub fn add_opt_f64(self, field: Field, get: impl Fn(&T) -> Option<f64> + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| Arc::new(rows.iter().map(&get).collect::<Float64Array>()))
    }
    /// An `Int64` column.
    pub fn add_i64(self, field: Field, get: impl Fn(&T) -> i64 + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| ints(rows.iter().map(&get)))
    }
    /// A nullable `Int64` column.
    pub fn add_opt_i64(self, field: Field, get: impl Fn(&T) -> Option<i64> + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| Arc::new(rows.iter().map(&get).collect::<Int64Array>()))
    }
    /// A `UInt32` column.
    pub fn add_u32(self, field: Field, get: impl Fn(&T) -> u32 + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| Arc::new(UInt32Array::from_iter_values(rows.iter().map(&get))))
    }
    /// A `UInt64` column.
    pub fn add_u64(self, field: Field, get: impl Fn(&T) -> u64 + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| Arc::new(UInt64Array::from_iter_values(rows.iter().map(&get))))
    }
    /// A `Boolean` column.
    pub fn add_bool(self, field: Field, get: impl Fn(&T) -> bool + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| bools(rows.iter().map(&get)))
    }
    /// A `Utf8` column.
    pub fn add_str(self, field: Field, get: impl for<'a> Fn(&'a T) -> &'a str + Send + Sync + 'static) -> Self {
        self.column(field, move |rows| strings(rows.iter().map(&get)))
    }
    /// A nullable `Utf8` column.
    pub fn add_opt_str(
        self,
        field: Field,
        get: impl for<'a> Fn(&'a T) -> Option<&'a str> + Send + Sync + 'static,
    ) -> Self {
        self.column(field, move |rows| Arc::new(rows.iter().map(&get).collect::<StringArray>()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::types::Float64Type;
    use arrow_array::{Array, cast::AsArray};
    use arrow_schema::DataType;

    struct Row {
        name: String,
        x: f64,
        n: Option<i64>,
    }

    fn table() -> Table<[Row]> {
        Table::<[Row]>::new()
            .add_str(Field::new("name", DataType::Utf8, false), |r| &r.name)
            .add_f64(Field::new("x", DataType::Float64, false), |r| r.x)
            .add_opt_i64(Field::new("n", DataType::Int64, true), |r| r.n)
    }

    #[test]
    fn schema_and_batch_come_from_one_list() {
        let rows = [Row { name: "a".into(), x: 1.5, n: None }, Row { name: "b".into(), x: -2.0, n: Some(3) }];
        let t = table();
        assert_eq!(t.names(), ["name", "x", "n"]);
        let b = t.batch(&rows).unwrap();
        assert_eq!(b.schema(), t.schema());
        assert_eq!(b.column(1).as_primitive::<Float64Type>().values().to_vec(), vec![1.5, -2.0]);
        assert!(b.column(2).is_null(0));
        assert_eq!(b.column(0).as_string::<i32>().value(1), "b");
    }

    #[test]
    fn a_null_in_a_non_nullable_column_is_an_error() {
        let t = Table::<[Row]>::new().add_opt_i64(Field::new("n", DataType::Int64, false), |r| r.n);
        assert!(t.batch(&[Row { name: String::new(), x: 0.0, n: None }]).is_err());
    }
}
