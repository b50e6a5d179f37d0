//! What `summarize` and `claims` answer about a results directory, before
//! it is printed: each answer is a record batch of fixed columns per
//! question (docs/OUTPUT.md), which the command line prints as text, CSV or
//! JSON, and the Python package hands over as it is.

use crate::analysis::importance;
use crate::analysis::ladder;
use crate::analysis::summary::{self, named_once, Format};
use crate::output::Dataset;
use crate::report;
use crate::sweep::InputError;
use crate::table::batch;
use arrow_array::RecordBatch;

/// What `summarize` is asked for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Question {
    /// One row per cell.
    Cells,
    /// One row per combination of levels of the keys (`--by`).
    By(Vec<String>),
    /// Each parameter's share of the variance (`--importance`).
    Importance,
    /// The tuned groups' ladders (`--tuning`).
    Tuning,
    /// Two groups compared over their shared conditions (`--compare A,B`).
    Compare(Vec<String>),
}

impl Question {
    /// The question the flags ask (`by`, `importance`, `tuning`,
    /// `compare`), where at most one is given.
    pub fn asked(
        by: Vec<String>,
        importance: bool,
        tuning: bool,
        compare: Option<Vec<String>>,
    ) -> Result<Question, InputError> {
        let asked: Vec<&str> = [
            (!by.is_empty(), "by"),
            (importance, "importance"),
            (tuning, "tuning"),
            (compare.is_some(), "compare"),
        ]
        .into_iter()
        .filter_map(|(given, name)| given.then_some(name))
        .collect();
        if asked.len() > 1 {
            return Err(InputError::new(format!(
                "{} ask for different tables; give one of by, importance, tuning and compare",
                asked.join(" and ")
            )));
        }
        Ok(match (tuning, importance, compare) {
            (true, _, _) => Question::Tuning,
            (_, true, _) => Question::Importance,
            (_, _, Some(groups)) => Question::Compare(groups),
            _ => Question::By(by),
        })
    }
}

/// An answer: what a reader should be told (`notes`, printed as warnings,
/// then `rule`, how the control was chosen), and the table itself.
pub struct Answer {
    pub notes: Vec<String>,
    pub rule: Option<String>,
    /// The table, its columns fixed by the question (docs/OUTPUT.md).
    pub batch: RecordBatch,
    /// The table for reading: rounded, and what only a reader needs.
    text: String,
    /// The JSON of an answer that is one object rather than rows (a
    /// comparison: its groups and counts around the aggregates).
    object: Option<String>,
}

impl Answer {
    /// The answer of `batch`, its reading drawn from it by `text`.
    fn of(
        notes: Vec<String>,
        rule: Option<String>,
        batch: RecordBatch,
        text: impl FnOnce(&RecordBatch) -> String,
    ) -> Answer {
        Answer {
            notes,
            rule,
            text: text(&batch),
            batch,
            object: None,
        }
    }

    /// The table in `format`, as the command line prints it.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Table => self.text.clone(),
            Format::Csv => batch::csv(&self.batch),
            Format::Json => self
                .object
                .clone()
                .unwrap_or_else(|| batch::json(&self.batch)),
        }
    }
}

/// The number of quantile bins `--bins` allows.
pub fn bins(bins: i64) -> Result<u32, InputError> {
    crate::error::count("bins", bins, summary::MOST_BINS)
}

/// `summarize`: the table `question` asks for, of `bins` curve bins where
/// it has curves.
pub fn summarize(
    data: &Dataset,
    question: Question,
    bins: u32,
    options: summary::Options,
) -> anyhow::Result<Answer> {
    let bins = self::bins(i64::from(bins))?;
    if question == Question::Tuning {
        if data.ladder().next().is_none() {
            let why = match data.sweep.groups.iter().any(|g| g.tune.is_some()) {
                true => "no tuned group has decided a rung yet (or `repair` rebuilt the manifest, which keeps no ladder: `run --resume` searches again, to the same decisions)",
                false => "its sweep tunes no group (a group tunes with a [group.tune] table)",
            };
            return Err(InputError::in_origin(data.dir.display(), why).into());
        }
        let (notes, batch) = (data.warnings.clone(), ladder::batch(data));
        return Ok(Answer::of(notes, None, batch, ladder::text));
    }
    let cells = summary::summarize(data, options)?;
    match question {
        Question::Compare(given) => {
            let known: Vec<&str> = data.sweep.groups.iter().map(|g| g.name.as_str()).collect();
            let groups = group_names(&given, &known)?;
            let [a, b] = groups.as_slice() else {
                return Err(InputError::new(format!(
                    "--compare: {} groups given; give two, as --compare A,B",
                    groups.len()
                ))
                .into());
            };
            let aggregates = cells.aggregates(a, b)?;
            Ok(Answer {
                object: Some(aggregates.json()),
                ..Answer::of(cells.notes, None, aggregates.batch(), |_| aggregates.text())
            })
        }
        Question::Importance => {
            if options.failures == summary::Failures::Worst {
                return Err(InputError::new(
                    "--importance splits the variance of finite errors: --failures worst (+∞) has none; use exclude or as-error=X",
                )
                .into());
            }
            let shares = importance::importance(&cells, bins as usize);
            let notes = [cells.notes, shares.notes.clone()].concat();
            let batch = importance::batch(&shares.shares);
            Ok(Answer::of(notes, None, batch, |b| shares.text(b)))
        }
        Question::By(by) if !by.is_empty() => {
            named_once("--by", &by)?;
            let table = cells.marginal(&by, Some(bins as usize))?;
            let rule = Some(table.control_rule.clone());
            Ok(Answer::of(table.notes.clone(), rule, table.batch(), |b| {
                table.text(b)
            }))
        }
        Question::Cells | Question::By(_) | Question::Tuning => {
            let rule = Some(cells.control_rule.clone());
            Ok(Answer::of(cells.notes.clone(), rule, cells.batch(), |b| {
                cells.text(b)
            }))
        }
    }
}

/// `claims`: the paper's claims over the directory, or at each combination
/// of levels of the keys `by`.
pub fn claims(data: &Dataset, by: &[String], options: summary::Options) -> anyhow::Result<Answer> {
    let cells = summary::summarize(data, options)?;
    named_once("--by", by)?;
    let mut notes = cells.notes.clone();
    let levels = match by.is_empty() {
        false => {
            if let Ok((_, Some(scope))) = report::judged(&cells) {
                notes.push(scope);
            }
            report::claims_by(&cells, data.sweep.steps, by)?
        }
        true => {
            let (claims, scope) = report::paper_claims(&cells, data.sweep.steps)?;
            notes.extend(scope);
            vec![(Vec::new(), claims)]
        }
    };
    let batch = report::claims_batch(&levels, by);
    Ok(Answer::of(notes, None, batch, |b| {
        report::claims_text(b, by)
    }))
}

/// The groups `given` names (`--compare`'s words, split at every comma),
/// read again as the sweep's group names joined by commas, so that a name
/// that holds a comma can be given; refused where that reading is not the
/// only one. Words that no reading makes group names are left as given,
/// for the comparison to name.
fn group_names(given: &[String], known: &[&str]) -> Result<Vec<String>, InputError> {
    fn readings<'a>(
        rest: &str,
        known: &[&'a str],
        so_far: &mut Vec<&'a str>,
        out: &mut Vec<Vec<&'a str>>,
    ) {
        for &name in known {
            let Some(after) = rest.strip_prefix(name) else {
                continue;
            };
            so_far.push(name);
            match after.strip_prefix(',') {
                _ if after.is_empty() => out.push(so_far.clone()),
                Some(next) if out.len() < 2 => readings(next, known, so_far, out),
                _ => {}
            }
            so_far.pop();
        }
    }
    let text = given.join(",");
    let mut found = Vec::new();
    readings(&text, known, &mut Vec::new(), &mut found);
    match found.as_slice() {
        [] => Ok(given.to_vec()),
        [one] => Ok(one.iter().map(|s| s.to_string()).collect()),
        [a, b, ..] => Err(InputError::new(format!(
            "--compare {text}: reads as the groups {} or as {}; rename a group so that the commas between names are the only ones",
            a.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", "),
            b.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
        ))),
    }
}
