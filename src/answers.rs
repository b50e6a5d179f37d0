//! What `summarize` and `claims` answer about a results directory, before
//! it is printed: each answer is a record batch of fixed columns per
//! question (docs/OUTPUT.md), which the command line prints as text, CSV or
//! JSON, and the Python package hands over as it is.

use crate::analysis::importance;
use crate::analysis::ladder;
use crate::analysis::lineage;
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
    /// The trained populations' best schedules (`--pbt`).
    Pbt,
    /// Groups compared inside every condition they share, and over all
    /// (`--compare A,B,C…` or `--compare all`).
    Compare(Vec<String>),
}

impl Question {
    /// The question the flags ask (`by`, `importance`, `tuning`, `pbt`,
    /// `compare`), where at most one is given.
    pub fn asked(
        by: Vec<String>,
        importance: bool,
        [tuning, pbt]: [bool; 2],
        compare: Option<Vec<String>>,
    ) -> Result<Question, InputError> {
        let asked: Vec<&str> = [
            (!by.is_empty(), "by"),
            (importance, "importance"),
            (tuning, "tuning"),
            (pbt, "pbt"),
            (compare.is_some(), "compare"),
        ]
        .into_iter()
        .filter_map(|(given, name)| given.then_some(name))
        .collect();
        if asked.len() > 1 {
            return Err(InputError::new(format!(
                "{} ask for different tables; give one of by, importance, tuning, pbt and compare",
                asked.join(" and ")
            )));
        }
        if pbt {
            return Ok(Question::Pbt);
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
}

impl Answer {
    /// The answer of `batch`, its reading drawn from it by `text`.
    pub(crate) fn of(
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
        }
    }

    /// The table in `format`, as the command line prints it.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Table => self.text.clone(),
            Format::Csv => batch::csv(&self.batch),
            Format::Json => batch::json(&self.batch),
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
        let mut notes = data.warnings.clone();
        if data.sweep.optional_columns().contains(&"search_repeat") {
            notes.extend(ladder::repeats(data, &summary::summarize(data, options)?));
        }
        let batch = ladder::batch(data);
        return Ok(Answer::of(notes, None, batch, ladder::text));
    }
    let cells = summary::summarize(data, options)?;
    if question == Question::Pbt {
        return schedules(data, &cells);
    }
    match question {
        Question::Compare(given) => {
            let versus = cells.versus(&given)?;
            // (Each cell against the control is not this answer's question.)
            let own = cells
                .notes
                .iter()
                .filter(|n| !n.contains("are paired with the control"));
            let notes = own.chain(&versus.notes).cloned().collect();
            Ok(Answer::of(notes, None, versus.batch(), |_| versus.text()))
        }
        Question::Importance => {
            if options.failures == summary::Failures::Worst {
                return Err(InputError::new(
                    "--importance splits the variance of finite errors: --failures worst (+∞) has none; use exclude or as-error=X",
                )
                .into());
            }
            let mut shares = importance::importance(&cells, bins as usize);
            let within = crate::analysis::within::within_searches(data, bins as usize)?;
            shares.shares.extend(within.shares);
            shares.notes.extend(within.notes);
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
        Question::Cells | Question::By(_) | Question::Tuning | Question::Pbt => {
            let rule = Some(cells.control_rule.clone());
            Ok(Answer::of(cells.notes.clone(), rule, cells.batch(), |b| {
                cells.text(b)
            }))
        }
    }
}

/// `summarize --pbt`: each trained population's best schedule, its final
/// errors from `cells`.
fn schedules(data: &Dataset, cells: &summary::Summary) -> anyhow::Result<Answer> {
    let populations = lineage::populations(data);
    if populations.is_empty() {
        let why = match data.sweep.groups.iter().any(|g| g.pbt.is_some()) {
            true => "no population has finished training yet (or `repair` rebuilt the manifest, which keeps no decisions: `run --resume` trains them again, to the same decisions)",
            false => "its sweep trains no population (a group trains one with a [group.pbt] table)",
        };
        return Err(InputError::in_origin(data.dir.display(), why).into());
    }
    let batch = lineage::batch(&populations, data, cells);
    Ok(Answer::of(
        data.warnings.clone(),
        None,
        batch,
        lineage::text,
    ))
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
