//! A summary as an aligned table to read, or as a record batch that CSV,
//! JSON and Python read: the same columns by the same names in each (the
//! table leaves out `cell`), typed as the trials table types them.

use super::Summary;
use crate::table::batch::{self, Columns};
use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use std::collections::HashMap;

/// The summary as an aligned text table, as CSV, or as JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// The columns of p-values, rounded to 4 decimals or 3 digits when small.
const P: [&str; 2] = ["p", "p_holm"];

impl Summary {
    /// The summary's columns: `cell` (the trials table's key; null for a
    /// pooled level), `group`, each swept key, `search_repeat` (where a
    /// search repeats), `n`, `diverged`, `failed`,
    /// `mean_final_error`, `sem`, `ci_low`, `ci_high`, `median`, and where
    /// cells are compared `vs_control`, `test`, `p`, `p_holm`.
    pub fn batch(&self) -> RecordBatch {
        let cells = &self.cells;
        let mut c = Columns::default();
        c.count(
            "cell",
            cells.iter().map(|c| (c.cell != 0).then_some(c.cell)),
        );
        c.text("group", cells.iter().map(|c| Some(&c.group)));
        for key in &self.varying {
            let values: Vec<Option<&String>> = cells.iter().map(|c| Some(&c.params[key])).collect();
            c.param(key, &values);
        }
        if cells.iter().any(|c| c.repeat.is_some()) {
            let repeats = cells.iter().map(|c| c.repeat.map(u64::from));
            c.count("search_repeat", repeats);
        }
        c.count("n", cells.iter().map(|c| Some(c.n as u64)));
        c.count("diverged", cells.iter().map(|c| Some(c.diverged as u64)));
        c.count("failed", cells.iter().map(|c| Some(c.failed as u64)));
        c.number("mean_final_error", cells.iter().map(|c| c.mean));
        c.number("sem", cells.iter().map(|c| c.sem));
        c.number("ci_low", cells.iter().map(|c| c.ci.map(|i| i.0)));
        c.number("ci_high", cells.iter().map(|c| c.ci.map(|i| i.1)));
        c.number("median", cells.iter().map(|c| c.median));
        if cells.iter().any(|c| c.vs_control.is_some()) {
            c.number("vs_control", cells.iter().map(|c| c.vs_control));
            c.text("test", cells.iter().map(|c| c.test));
            c.number("p", cells.iter().map(|c| c.p));
            c.number("p_holm", cells.iter().map(|c| c.p_holm));
        }
        c.batch(HashMap::new())
    }

    /// The aligned table of `batch`, this summary's: the group's name
    /// left, numbers right.
    pub fn text(&self, batch: &RecordBatch) -> String {
        crate::table::aligned(&self.rows_of(batch), &[0], "")
    }

    /// The header, then one row per cell, rounded for reading (the table
    /// `text` prints, and the report's): without `cell`, and with a
    /// swept key's value only where the cell's group sets that key in its
    /// own table (elsewhere it is the [base] value or the default).
    pub fn rows(&self) -> Vec<Vec<String>> {
        self.rows_of(&self.batch())
    }

    /// `rows` of this summary's `batch`.
    fn rows_of(&self, batch: &RecordBatch) -> Vec<Vec<String>> {
        let schema = batch.schema();
        let header: Vec<String> = schema.fields()[1..]
            .iter()
            .map(|f| f.name().clone())
            .collect();
        let mut rows: Vec<Vec<String>> = (0..batch.num_rows())
            .map(|row| {
                (1..batch.num_columns())
                    .map(|c| rounded(batch, c, row))
                    .collect()
            })
            .collect();
        // A numeric parameter's column in the fewest digits that keep its
        // values apart (a linspace's 0.1357142857142857 is 0.14 beside 0.2).
        let shown = self.shown();
        for (row, c) in rows.iter_mut().zip(&self.cells) {
            let group = self.group(&c.group).filter(|_| c.cell != 0);
            for (j, key) in self.varying.iter().enumerate() {
                row[1 + j] = match group {
                    Some(g) if !g.keys.contains(key) => String::new(),
                    _ => shown[&(key.clone(), c.params[key].clone())].clone(),
                };
            }
        }
        std::iter::once(header).chain(rows).collect()
    }

    /// Each swept key's value in each cell as it is read, by (key, value):
    /// a numeric key's in the fewest digits that tell its values apart
    /// (`shortest`), any other as it is.
    pub fn shown(&self) -> HashMap<(String, String), String> {
        let mut shown = HashMap::new();
        for key in &self.varying {
            let raw: Vec<&str> = self
                .cells
                .iter()
                .filter_map(|c| c.params.get(key).map(String::as_str))
                .collect();
            for (v, label) in raw.iter().zip(super::shown_values(&raw)) {
                shown.insert((key.clone(), v.to_string()), label);
            }
        }
        shown
    }
}

/// A value of column `c` for reading: a figure to 4 decimals, a p-value
/// to 4 decimals or 3 digits when small, anything else as CSV writes it.
fn rounded(batch: &RecordBatch, c: usize, row: usize) -> String {
    let (field, array) = (batch.schema_ref().field(c), batch.column(c));
    if array.data_type() != &DataType::Float64 || array.is_null(row) {
        return batch::text(field, array, row).unwrap_or_default();
    }
    let v = array.as_primitive::<Float64Type>().value(row);
    match P.contains(&field.name().as_str()) {
        true if v < 1e-3 => format!("{v:.2e}"),
        _ => format!("{v:.4}"),
    }
}
