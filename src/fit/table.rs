//! A fit as answers (docs/OUTPUT.md): one row per person and parameter,
//! or (`--models`) per person and nested model.

use super::Fitted;
use crate::answers::Answer;
use crate::table::batch::{self, Columns};

/// The parameters' table.
pub fn parameters(fitted: &[Fitted]) -> Answer {
    let rows: Vec<(&Fitted, &super::Row)> = fitted
        .iter()
        .flat_map(|f| f.rows.iter().map(move |r| (f, r)))
        .collect();
    let mut c = Columns::default();
    person_columns(&mut c, rows.iter().map(|(f, _)| *f));
    c.text("parameter", rows.iter().map(|(_, r)| Some(r.parameter)));
    c.number("estimate", rows.iter().map(|(_, r)| r.estimate));
    c.number("lo", rows.iter().map(|(_, r)| r.interval.map(|i| i[0])));
    c.number("hi", rows.iter().map(|(_, r)| r.interval.map(|i| i[1])));
    c.boolean(
        "identifiable",
        rows.iter().map(|(_, r)| Some(r.estimate.is_some())),
    );
    c.text("model", rows.iter().map(|(_, r)| Some(r.model)));
    c.boolean("chosen", rows.iter().map(|(_, r)| Some(r.chosen)));
    c.text("note", rows.iter().map(|(_, r)| Some(r.note.as_str())));
    let notes = unidentified(fitted);
    Answer::of(notes, None, c.batch(Default::default()), |b| {
        batch::readable(b, &[0, 4, 9, 11, 12], round)
    })
}

/// The nested models' table.
pub fn models(fitted: &[Fitted]) -> Answer {
    let rows: Vec<(&Fitted, &super::ModelRow)> = fitted
        .iter()
        .flat_map(|f| f.models.iter().map(move |m| (f, m)))
        .collect();
    let mut c = Columns::default();
    person_columns(&mut c, rows.iter().map(|(f, _)| *f));
    c.text("model", rows.iter().map(|(_, m)| Some(m.model)));
    c.count(
        "parameters",
        rows.iter().map(|(_, m)| Some(m.parameters as u64)),
    );
    c.number(
        "log_likelihood",
        rows.iter().map(|(_, m)| Some(m.log_likelihood)),
    );
    c.number("aic", rows.iter().map(|(_, m)| Some(m.aic)));
    c.number("lr", rows.iter().map(|(_, m)| m.test.map(|t| t.0)));
    c.count("df", rows.iter().map(|(_, m)| m.test.map(|t| t.1 as u64)));
    c.number("p", rows.iter().map(|(_, m)| m.test.map(|t| t.2)));
    c.boolean("chosen", rows.iter().map(|(_, m)| Some(m.chosen)));
    Answer::of(Vec::new(), None, c.batch(Default::default()), |b| {
        batch::readable(b, &[0, 4], round)
    })
}

/// Who each row is of: the group and cell of a run's, with the log's size.
fn person_columns<'a>(c: &mut Columns, of: impl Iterator<Item = &'a Fitted> + Clone) {
    c.text("group", of.clone().map(|f| f.group.as_deref()));
    c.count("cell", of.clone().map(|f| f.cell));
    c.count("trials", of.clone().map(|f| Some(f.trials as u64)));
    c.count("events", of.map(|f| Some(f.events as u64)));
}

fn unidentified(fitted: &[Fitted]) -> Vec<String> {
    fitted
        .iter()
        .flat_map(|f| {
            let who = f.cell.map_or("the log".to_string(), |c| format!("cell {c}"));
            f.rows
                .iter()
                .filter(|r| r.estimate.is_none())
                .map(move |r| format!("{who}: {} is not identifiable from this log (its likelihood is flat over its range); it is left out of person.toml", r.parameter))
        })
        .collect()
}

/// Four significant digits to read.
fn round(_: &str, x: f64) -> Option<String> {
    Some(
        if x.is_finite() && x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
            format!("{x:.3e}")
        } else if x.is_finite() {
            format!("{}", (x * 1e4).round() / 1e4)
        } else {
            format!("{x}")
        },
    )
}
