//! What `summarize` and `claims` answer about a results directory, before
//! it is printed: the command line prints an answer in the format asked,
//! and the Python package reads its JSON and CSV as a table.

use crate::analysis::importance::{self, Importance};
use crate::analysis::ladder;
use crate::analysis::summary::{self, Aggregates, Format, Summary};
use crate::output::Dataset;
use crate::report::{self, Claims};
use crate::sweep::InputError;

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

/// An answer: what a reader should be told (`notes`, printed as warnings,
/// then `rule`, how the control was chosen), and the table itself.
pub struct Answer<'a> {
    pub notes: Vec<String>,
    pub rule: Option<String>,
    body: Body<'a>,
}

enum Body<'a> {
    Summary(Summary),
    Aggregates(Aggregates),
    Importance(Importance),
    Tuning(&'a Dataset),
    Claims(Vec<(Vec<String>, Claims)>, Vec<String>),
}

impl Answer<'_> {
    /// The table in `format`, as the command line prints it.
    pub fn render(&self, format: Format) -> String {
        match &self.body {
            Body::Summary(s) => s.render(format),
            Body::Aggregates(a) => a.render(format),
            Body::Importance(i) => i.render(format),
            Body::Tuning(data) => ladder::render(data, format),
            Body::Claims(levels, by) => report::render_claims(levels, by, format),
        }
    }
}

/// `summarize`: the table `question` asks for, of `bins` curve bins where
/// it has curves.
pub fn summarize(
    data: &Dataset,
    question: Question,
    bins: u32,
    options: summary::Options,
) -> anyhow::Result<Answer<'_>> {
    let answer = |notes, rule, body| Ok(Answer { notes, rule, body });
    if question == Question::Tuning {
        if data.ladder().next().is_none() {
            let why = match data.sweep.groups.iter().any(|g| g.tune.is_some()) {
                true => "no tuned group has decided a rung yet (or `repair` rebuilt the manifest, which keeps no ladder: `run --resume` searches again, to the same decisions)",
                false => "its sweep tunes no group (a group tunes with a [group.tune] table)",
            };
            return Err(InputError::in_origin(data.dir.display(), why).into());
        }
        return answer(data.warnings.clone(), None, Body::Tuning(data));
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
            answer(cells.notes, None, Body::Aggregates(aggregates))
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
            answer(notes, None, Body::Importance(shares))
        }
        Question::By(by) if !by.is_empty() => {
            named_once("--by", &by)?;
            let table = cells.marginal(&by, Some(bins as usize))?;
            let rule = Some(table.control_rule.clone());
            answer(table.notes.clone(), rule, Body::Summary(table))
        }
        Question::Cells | Question::By(_) | Question::Tuning => {
            let rule = Some(cells.control_rule.clone());
            answer(cells.notes.clone(), rule, Body::Summary(cells))
        }
    }
}

/// `claims`: the paper's claims over the directory, or at each combination
/// of levels of the keys `by`.
pub fn claims(
    data: &Dataset,
    by: &[String],
    options: summary::Options,
) -> anyhow::Result<Answer<'static>> {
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
    Ok(Answer {
        notes,
        rule: None,
        body: Body::Claims(levels, by.to_vec()),
    })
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

/// Refuses a list flag that names a key twice (`--by p_feedback,p_feedback`).
pub fn named_once(flag: &str, keys: &[String]) -> Result<(), InputError> {
    if keys.iter().any(String::is_empty) {
        return Err(InputError::new(format!(
            "{flag} `{}` has an empty name: give the keys separated by commas, as {flag} p_feedback,smear",
            keys.join(",")
        )));
    }
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(InputError::new(format!(
                "{flag} names `{key}` twice; name each key once"
            )));
        }
    }
    Ok(())
}
