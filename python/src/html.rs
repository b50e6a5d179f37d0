//! A table as HTML for a notebook: a header of the columns and their
//! types, the first and last rows where there are many, and the size.

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int32Type, Int64Type, UInt32Type, UInt64Type, UInt8Type,
};
use arrow_array::{Array, RecordBatch};
use arrow_schema::{DataType, Schema};
use std::fmt::Write;

/// How many rows are shown from each end of a long table.
const ENDS: usize = 10;

/// The HTML of a table of `batches`, all of `schema`.
pub fn table(schema: &Schema, batches: &[RecordBatch]) -> String {
    let rows: Vec<(&RecordBatch, usize)> = batches
        .iter()
        .flat_map(|b| (0..b.num_rows()).map(move |i| (b, i)))
        .collect();
    let shown: Vec<Option<&(&RecordBatch, usize)>> = if rows.len() > 2 * ENDS {
        let (head, tail) = (&rows[..ENDS], &rows[rows.len() - ENDS..]);
        head.iter()
            .map(Some)
            .chain([None])
            .chain(tail.iter().map(Some))
            .collect()
    } else {
        rows.iter().map(Some).collect()
    };
    let mut html = String::from("<table>\n<thead><tr>");
    for f in schema.fields() {
        let _ = write!(
            html,
            "<th title=\"{}\">{}</th>",
            escape(&f.data_type().to_string()),
            escape(f.name())
        );
    }
    html.push_str("</tr></thead>\n<tbody>\n");
    for row in shown {
        html.push_str("<tr>");
        for c in 0..schema.fields().len() {
            let text = match row {
                Some((batch, i)) => cell(batch.column(c).as_ref(), *i),
                None => "…".to_string(),
            };
            let _ = write!(html, "<td>{}</td>", escape(&text));
        }
        html.push_str("</tr>\n");
    }
    let _ = write!(
        html,
        "</tbody>\n</table>\n<p>{} rows × {} columns</p>\n",
        rows.len(),
        schema.fields().len()
    );
    html
}

/// One value as text: numbers as a reader scans them, lists in brackets,
/// a null as an empty cell.
fn cell(column: &dyn Array, i: usize) -> String {
    if column.is_null(i) {
        return String::new();
    }
    match column.data_type() {
        DataType::Boolean => column.as_boolean().value(i).to_string(),
        DataType::UInt8 => column.as_primitive::<UInt8Type>().value(i).to_string(),
        DataType::UInt32 => column.as_primitive::<UInt32Type>().value(i).to_string(),
        DataType::UInt64 => column.as_primitive::<UInt64Type>().value(i).to_string(),
        DataType::Int32 => column.as_primitive::<Int32Type>().value(i).to_string(),
        DataType::Int64 => column.as_primitive::<Int64Type>().value(i).to_string(),
        DataType::Float32 => number(column.as_primitive::<Float32Type>().value(i).into()),
        DataType::Float64 => number(column.as_primitive::<Float64Type>().value(i)),
        DataType::Utf8 => column.as_string::<i32>().value(i).to_string(),
        DataType::List(_) => {
            let list = column.as_list::<i32>().value(i);
            let items: Vec<String> = (0..list.len()).map(|j| cell(list.as_ref(), j)).collect();
            format!("[{}]", items.join(", "))
        }
        other => format!("({other})"),
    }
}

/// A float with six significant digits, in scientific notation where it
/// is very small or large.
fn number(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return x.to_string();
    }
    let magnitude = x.abs().log10().floor();
    if (-4.0..6.0).contains(&magnitude) {
        let decimals = (5.0 - magnitude).max(0.0) as usize;
        trimmed(&format!("{x:.decimals$}")).to_string()
    } else {
        let text = format!("{x:.5e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exponent}", trimmed(mantissa))
    }
}

/// A decimal without the zeros after its last significant digit.
fn trimmed(text: &str) -> &str {
    match text.contains('.') {
        true => text.trim_end_matches('0').trim_end_matches('.'),
        false => text,
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
