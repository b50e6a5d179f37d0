//! A summary as an aligned table to read, or as CSV or JSON to join with
//! the Parquet tables: the same columns by the same names in each (the
//! table leaves out `cell`), typed as the trials table types them.

use super::Summary;
use crate::model::params::{Kind, SPECS};
use std::collections::HashMap;

/// The summary as an aligned text table, as CSV, or as JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

impl Summary {
    /// The summary in `format`: CSV and JSON at full precision, with every
    /// column (JSON's numbers as numbers, integers as integers, lists as
    /// arrays; CSV's lists as the Parquet list's text, `[5, 8]`), the table
    /// rounded for reading.
    pub fn render(&self, format: Format) -> String {
        let (header, rows) = self.fields();
        match format {
            Format::Json => {
                let objects: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|row| {
                        let object: serde_json::Map<String, serde_json::Value> = header
                            .iter()
                            .zip(row)
                            .map(|(h, f)| (h.clone(), f.json()))
                            .collect();
                        serde_json::Value::Object(object)
                    })
                    .collect();
                serde_json::to_string_pretty(&objects).expect("summaries serialise") + "\n"
            }
            Format::Csv => std::iter::once(header.iter().map(|h| csv_field(h)).collect::<Vec<_>>())
                .chain(
                    rows.iter()
                        .map(|r| r.iter().map(|f| csv_field(&f.full())).collect()),
                )
                .map(|r| r.join(",") + "\n")
                .collect(),
            // The group's name left, numbers right.
            Format::Table => crate::table::aligned(&self.rows(), &[0], ""),
        }
    }

    /// The header, then one row per cell, rounded for reading (the table
    /// `render` prints, and the report's): without `cell`, and with a
    /// swept key's value only where the cell's group sets that key in its
    /// own table (elsewhere it is the [base] value or the default).
    pub fn rows(&self) -> Vec<Vec<String>> {
        let (header, rows) = self.fields();
        let mut rows: Vec<Vec<String>> = rows
            .iter()
            .map(|r| r[1..].iter().map(Field::rounded).collect())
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
        std::iter::once(header[1..].to_vec()).chain(rows).collect()
    }

    /// Each swept key's value in each cell as it is read, by (key, value):
    /// a numeric key's in the fewest digits that tell its values apart
    /// (`shortest`), any other as it is.
    pub fn shown(&self) -> HashMap<(String, String), String> {
        let mut shown = HashMap::new();
        for key in &self.varying {
            let raw: Vec<&String> = self
                .cells
                .iter()
                .filter_map(|c| c.params.get(key))
                .collect();
            let numbers: Option<Vec<f64>> = raw.iter().map(|v| v.parse().ok()).collect();
            let labels = match numbers {
                Some(numbers) => super::shortest(&numbers),
                None => raw.iter().map(|v| v.to_string()).collect(),
            };
            for (v, label) in raw.into_iter().zip(labels) {
                shown.insert((key.clone(), v.clone()), label);
            }
        }
        shown
    }

    /// The column names, and each cell's fields under them.
    fn fields(&self) -> (Vec<String>, Vec<Vec<Field>>) {
        let mut header = vec!["cell".to_string(), "group".to_string()];
        header.extend(self.varying.iter().cloned());
        header.extend(
            [
                "n",
                "diverged",
                "mean_final_error",
                "sem",
                "ci_low",
                "ci_high",
                "median",
            ]
            .map(String::from),
        );
        let compared = self.cells.iter().any(|c| c.vs_control.is_some());
        if compared {
            header.extend(["vs_control", "test", "p", "p_holm"].map(String::from));
        }
        let kinds: Vec<Option<Kind>> = self.varying.iter().map(|k| kind_of(k)).collect();
        let rows = self
            .cells
            .iter()
            .map(|c| {
                let mut row = vec![
                    Field::Key((c.cell != 0).then_some(c.cell)),
                    Field::Text(c.group.clone()),
                ];
                row.extend(
                    self.varying
                        .iter()
                        .zip(&kinds)
                        .map(|(k, kind)| Field::Param(*kind, c.params[k].clone())),
                );
                row.extend([
                    Field::Count(c.n as u64),
                    Field::Count(c.diverged as u64),
                    Field::Number(c.mean),
                    Field::Number(c.sem),
                    Field::Number(c.ci.map(|i| i.0)),
                    Field::Number(c.ci.map(|i| i.1)),
                    Field::Number(c.median),
                ]);
                if compared {
                    row.extend([
                        Field::Number(c.vs_control),
                        Field::Name(c.test),
                        Field::P(c.p),
                        Field::P(c.p_holm),
                    ]);
                }
                row
            })
            .collect();
        (header, rows)
    }
}

/// One field of a summary row, kept typed until it is rendered.
enum Field {
    /// A cell's key, as the trials table's `cell` (none for a pooled level).
    Key(Option<u64>),
    Count(u64),
    Number(Option<f64>),
    /// A p-value: rounded to 4 decimals, or 3 digits when small.
    P(Option<f64>),
    Text(String),
    Name(Option<&'static str>),
    /// A parameter's value as written in the trials table, of its kind.
    Param(Option<Kind>, String),
}

impl Field {
    fn rounded(&self) -> String {
        match self {
            Field::Number(Some(v)) => format!("{v:.4}"),
            Field::P(Some(v)) if *v >= 1e-3 => format!("{v:.4}"),
            Field::P(Some(v)) => format!("{v:.2e}"),
            other => other.full(),
        }
    }

    /// At full precision: Rust's shortest text that reads back the same f64.
    fn full(&self) -> String {
        match self {
            Field::Key(k) => k.map_or(String::new(), |k| k.to_string()),
            Field::Count(n) => n.to_string(),
            Field::Number(v) | Field::P(v) => v.map_or(String::new(), |v| v.to_string()),
            Field::Name(s) => s.unwrap_or_default().to_string(),
            Field::Text(s) | Field::Param(_, s) => s.clone(),
        }
    }

    fn json(&self) -> serde_json::Value {
        use serde_json::Value;
        let number = crate::output::json_float;
        match self {
            Field::Key(k) => k.map_or(Value::Null, Value::from),
            Field::Count(n) => Value::from(*n),
            Field::Number(v) | Field::P(v) => v.map_or(Value::Null, number),
            Field::Text(s) => Value::from(s.as_str()),
            Field::Name(s) => s.map_or(Value::Null, Value::from),
            Field::Param(kind, s) => match kind {
                Some(Kind::Int) => s
                    .parse::<i64>()
                    .map_or(Value::from(s.as_str()), Value::from),
                Some(Kind::Real) => s.parse::<f64>().map_or(Value::from(s.as_str()), number),
                // The trials table's list text, `[5, 8, 12, 20]`, is a JSON array.
                Some(Kind::RealList | Kind::IntList) => {
                    serde_json::from_str(s).unwrap_or_else(|_| Value::from(s.as_str()))
                }
                Some(Kind::Choice) | None => Value::from(s.as_str()),
            },
        }
    }
}

/// How a key's values are typed, as the trials table types them: a
/// parameter's by its kind, a sample's index as a whole number, anything
/// else (a group) as text. (A bin's label, `[0.01, 0.02)`, of a real key
/// stays text.)
fn kind_of(key: &str) -> Option<Kind> {
    match key {
        "sample" => Some(Kind::Int),
        _ => SPECS.iter().find(|s| s.name == key).map(|s| s.kind),
    }
}

/// A level of the key `key` (`--by`) in JSON, typed as `kind_of` says.
pub(crate) fn level_json(key: &str, level: &str) -> serde_json::Value {
    Field::Param(kind_of(key), level.to_string()).json()
}

pub(crate) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_lists() {
        assert_eq!(csv_field("[5, 8]"), "\"[5, 8]\"");
        assert_eq!(csv_field("0.5"), "0.5");
    }

    #[test]
    fn json_keeps_each_kind() {
        let json = |kind, s: &str| Field::Param(kind, s.to_string()).json();
        assert_eq!(json(Some(Kind::Int), "5"), serde_json::json!(5));
        assert!(json(Some(Kind::Int), "5").is_i64());
        assert_eq!(json(Some(Kind::Real), "0.5"), serde_json::json!(0.5));
        assert_eq!(
            json(Some(Kind::IntList), "[5, 8]"),
            serde_json::json!([5, 8])
        );
        assert_eq!(
            json(Some(Kind::Choice), "coach"),
            serde_json::json!("coach")
        );
        assert_eq!(
            json(Some(Kind::Real), "[0.1, 0.2)"),
            serde_json::json!("[0.1, 0.2)"),
            "a bin's label"
        );
        assert_eq!(
            Field::Key(Some(u64::MAX)).json().as_u64(),
            Some(u64::MAX),
            "a cell key is exact"
        );
    }
}
