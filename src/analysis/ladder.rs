//! The tuned groups' searches as a table (`summarize --tuning`): each
//! configuration of each condition, its tuned values, its objective at each
//! rung it was ranked at, and where it stopped, from the manifests' ladders.

use super::search::Labels;
use super::summary::{csv_field, Format};
use crate::model::params::SPECS;
use crate::output::Dataset;
use crate::sweep::Role;
use std::collections::{BTreeSet, HashMap};

/// A configuration of a condition: its group, the condition's key (hex)
/// and the configuration's index.
type Key<'a> = (&'a str, &'a str, u32);

/// The table's header and rows, every value as text (objectives in full).
pub fn rows(data: &Dataset) -> (Vec<String>, Vec<Vec<String>>) {
    let sweep = &data.sweep;
    let tuned_keys: BTreeSet<&str> = sweep
        .groups
        .iter()
        .filter_map(|g| g.tune.as_ref())
        .flat_map(|(_, keys)| keys.iter().map(String::as_str))
        .collect();
    let rungs: BTreeSet<u32> = data.ladder().map(|r| r.steps).collect();
    // Each condition's rank of each configuration, and where it stopped.
    let mut at: HashMap<Key, Vec<(u32, Option<f64>)>> = HashMap::new();
    let mut end: HashMap<Key, String> = HashMap::new();
    for r in data.ladder() {
        for (i, (k, objective)) in r.ranked.iter().enumerate() {
            let key = (r.group.as_str(), r.condition.as_str(), *k);
            at.entry(key).or_default().push((r.steps, *objective));
            // A configuration whose replicate diverged ranks last.
            let diverged = if objective.is_none() {
                "diverged; "
            } else {
                ""
            };
            if r.steps == sweep.steps && i == 0 {
                end.insert(key, format!("{diverged}winner"));
            } else if i >= r.kept || r.steps == sweep.steps {
                end.insert(key, format!("{diverged}stopped at {}", r.steps));
            }
        }
    }
    let mut header: Vec<String> = ["group", "condition", "configuration"]
        .map(String::from)
        .to_vec();
    header.extend(tuned_keys.iter().map(|k| k.to_string()));
    header.extend(rungs.iter().map(|s| format!("at_{s}")));
    header.push("outcome".into());
    let labels = Labels::new(sweep);
    // A condition whose ladder is gone (`repair` keeps none) but whose
    // winner's finals are written was decided: by that winner.
    let written: std::collections::HashSet<u64> = data
        .parts()
        .flat_map(|p| p.trial_ids.iter().copied())
        .collect();
    let mut winners: HashMap<u64, u32> = HashMap::new();
    for t in sweep
        .trials
        .iter()
        .filter(|t| written.contains(&t.trial_id))
    {
        if let Some(f) = sweep.cells[t.cell as usize]
            .tuned
            .filter(|f| f.role == Role::Final)
        {
            winners.insert(f.condition, f.configuration);
        }
    }
    let lost =
        "its ladder was lost to a repair; `run --resume` searches again, to the same decisions";
    let mut rows = Vec::new();
    for cell in &sweep.cells {
        let Some(t) = cell.tuned.filter(|t| t.role == Role::Tune) else {
            continue;
        };
        let group = &sweep.groups[cell.group];
        let (_, keys) = group.tune.as_ref().expect("a tuned cell's group tunes");
        let value = |k: &str| {
            let i = SPECS.iter().position(|s| s.name == k).expect("a parameter");
            cell.values[i].to_string()
        };
        let hex = crate::output::manifest::Rung::condition_of(t.condition);
        let key = (group.name.as_str(), hex.as_str(), t.configuration);
        let ranked = at.get(&key);
        let mut row = vec![
            group.name.clone(),
            labels.of(cell),
            t.configuration.to_string(),
        ];
        row.extend(
            tuned_keys
                .iter()
                .map(|k| match keys.iter().any(|x| x == k) {
                    true => value(k),
                    false => String::new(),
                }),
        );
        for s in &rungs {
            let objective = ranked.and_then(|r| r.iter().find(|(at, _)| at == s));
            row.push(match objective {
                Some((_, Some(x))) => x.to_string(),
                Some((_, None)) => "diverged".into(),
                None => String::new(),
            });
        }
        row.push(
            end.get(&key)
                .cloned()
                .unwrap_or_else(|| match winners.get(&t.condition) {
                    Some(&w) if w == t.configuration => format!("winner ({lost})"),
                    Some(_) => format!("stopped ({lost})"),
                    None => "not yet decided".into(),
                }),
        );
        rows.push(row);
    }
    (header, rows)
}

/// The table in `format`: aligned (objectives to four places), CSV, or JSON
/// (an array of objects, objectives as numbers).
pub fn render(data: &Dataset, format: Format) -> String {
    let (header, mut rows) = rows(data);
    let numeric = |h: &str| h.starts_with("at_");
    let text = |h: &str| ["group", "condition", "outcome"].contains(&h);
    match format {
        Format::Table => {
            for row in &mut rows {
                for (v, h) in row.iter_mut().zip(&header) {
                    if let (true, Ok(x)) = (numeric(h), v.parse::<f64>()) {
                        *v = format!("{x:.4}");
                    }
                }
            }
            let mut all = vec![header];
            all.extend(rows);
            let outcome = all[0].len() - 1;
            crate::table::aligned(&all, &[0, 1, outcome], "")
        }
        Format::Csv => {
            let line = |r: &[String]| r.iter().map(|v| csv_field(v)).collect::<Vec<_>>().join(",");
            let mut s = line(&header) + "\n";
            for row in &rows {
                s += &(line(row) + "\n");
            }
            s
        }
        Format::Json => {
            let objects: Vec<serde_json::Value> = rows
                .iter()
                .map(|row| {
                    let mut o = serde_json::Map::new();
                    for (h, v) in header.iter().zip(row) {
                        // Numbers as numbers and lists as arrays, as the
                        // table's text gives them; a diverged objective null.
                        let json = match serde_json::from_str::<serde_json::Value>(v) {
                            Ok(x) if (x.is_number() || x.is_array()) && !text(h) => x,
                            _ if numeric(h) && v.parse::<f64>().is_ok() => {
                                crate::output::json_float(v.parse().expect("parsed"))
                            }
                            _ if v.is_empty() || (numeric(h) && v == "diverged") => {
                                serde_json::Value::Null
                            }
                            _ => serde_json::json!(v),
                        };
                        o.insert(h.clone(), json);
                    }
                    serde_json::Value::Object(o)
                })
                .collect();
            serde_json::to_string_pretty(&objects).expect("values serialise") + "\n"
        }
    }
}
