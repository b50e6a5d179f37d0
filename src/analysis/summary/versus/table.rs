//! A comparison as one table (a record batch: docs/OUTPUT.md) and as the
//! terminal shows it.

use super::{Condition, Interval, Versus, ALPHA};
use crate::analysis::stats;
use crate::analysis::summary::Test;
use crate::table::batch::Columns;
use arrow_array::RecordBatch;
use std::collections::HashMap;

impl Versus {
    /// The comparison as one table: per condition, a row per group (`row`
    /// = "group": its location, interval and rank) and a row per pair
    /// ("pair": the difference, its interval, test, p and p_holm, and
    /// P(A below B)); then over all the conditions (`scope` = "all", the
    /// keys null), a row per group (its IQM, wins and ties) and per pair
    /// (P(A below B)). docs/OUTPUT.md has the columns.
    pub fn batch(&self) -> RecordBatch {
        let rows = self.rows();
        let mut c = Columns::default();
        for (k, key) in self.keys.iter().enumerate() {
            let values: Vec<Option<&String>> = rows
                .iter()
                .map(|r| r.condition.map(|i| &self.conditions[i].values[k]))
                .collect();
            c.param(key, &values);
        }
        c.text(
            "scope",
            rows.iter().map(|r| {
                Some(if r.condition.is_some() {
                    "condition"
                } else {
                    "all"
                })
            }),
        );
        c.text(
            "row",
            rows.iter()
                .map(|r| Some(r.versus.map_or("group", |_| "pair"))),
        );
        c.text("group", rows.iter().map(|r| Some(&self.groups[r.group])));
        c.text(
            "versus",
            rows.iter().map(|r| r.versus.map(|v| &self.groups[v])),
        );
        c.count("n", rows.iter().map(|r| r.n[0].map(|n| n as u64)));
        c.count("n_versus", rows.iter().map(|r| r.n[1].map(|n| n as u64)));
        c.boolean("paired", rows.iter().map(|r| r.paired));
        c.text("statistic", rows.iter().map(|r| r.statistic));
        c.number("value", rows.iter().map(|r| r.value));
        c.number("ci_low", rows.iter().map(|r| r.ci.map(|i| i.0)));
        c.number("ci_high", rows.iter().map(|r| r.ci.map(|i| i.1)));
        c.number(
            "p_improvement",
            rows.iter().map(|r| r.improvement.map(|i| i.0)),
        );
        c.number(
            "pi_low",
            rows.iter()
                .map(|r| r.improvement.and_then(|i| i.1).map(|i| i.0)),
        );
        c.number(
            "pi_high",
            rows.iter()
                .map(|r| r.improvement.and_then(|i| i.1).map(|i| i.1)),
        );
        c.text("test", rows.iter().map(|r| r.test));
        c.number("p", rows.iter().map(|r| r.p));
        c.number("p_holm", rows.iter().map(|r| r.p_holm));
        c.count("rank", rows.iter().map(|r| r.rank.map(|n| n as u64)));
        c.count("wins", rows.iter().map(|r| r.wins.map(|w| w.0 as u64)));
        c.count("ties", rows.iter().map(|r| r.wins.map(|w| w.1 as u64)));
        let json = |v: serde_json::Value| v.to_string();
        c.batch(HashMap::from([
            ("groups".to_string(), json(serde_json::json!(self.groups))),
            ("keys".to_string(), json(serde_json::json!(self.keys))),
            ("conditions".to_string(), self.conditions.len().to_string()),
        ]))
    }

    /// The table's rows, in order.
    fn rows(&self) -> Vec<Row> {
        let located = match self.test {
            Test::T => ("mean", "difference of means", "mean paired difference"),
            Test::Rank => (
                "median",
                "difference of medians",
                "median paired difference",
            ),
        };
        let mut rows = Vec::new();
        for (i, c) in self.conditions.iter().enumerate() {
            for (g, s) in c.groups.iter().enumerate() {
                rows.push(Row {
                    condition: Some(i),
                    group: g,
                    n: [Some(s.n), None],
                    statistic: Some(located.0),
                    value: s.location,
                    ci: s.ci,
                    rank: Some(s.rank),
                    ..Row::default()
                });
            }
            for (&(a, b), p) in self.pairs.iter().zip(&c.pairs) {
                rows.push(Row {
                    condition: Some(i),
                    group: a,
                    versus: Some(b),
                    n: [Some(p.n[0]), Some(p.n[1])],
                    paired: Some(p.paired),
                    statistic: Some(if p.paired { located.2 } else { located.1 }),
                    value: p.difference,
                    ci: p.ci,
                    improvement: Some(p.improvement),
                    test: p.test,
                    p: p.p,
                    p_holm: p.p_holm,
                    ..Row::default()
                });
            }
        }
        for g in 0..self.groups.len() {
            rows.push(Row {
                group: g,
                n: [Some(self.overall.n[g]), None],
                statistic: Some("IQM"),
                value: Some(self.overall.iqm[g].0),
                ci: self.overall.iqm[g].1,
                wins: Some(self.wins[g]),
                ..Row::default()
            });
        }
        for (&(a, b), &improvement) in self.pairs.iter().zip(&self.overall.improvement) {
            rows.push(Row {
                group: a,
                versus: Some(b),
                n: [Some(self.overall.n[a]), Some(self.overall.n[b])],
                improvement: Some(improvement),
                ..Row::default()
            });
        }
        rows
    }
}

/// One row of the comparison's table: what it holds, the rest null.
#[derive(Default)]
struct Row {
    /// Its condition; `None` over all of them.
    condition: Option<usize>,
    group: usize,
    versus: Option<usize>,
    n: [Option<usize>; 2],
    paired: Option<bool>,
    statistic: Option<&'static str>,
    value: Option<f64>,
    ci: Option<(f64, f64)>,
    improvement: Option<Interval>,
    test: Option<&'static str>,
    p: Option<f64>,
    p_holm: Option<f64>,
    rank: Option<usize>,
    wins: Option<(usize, usize)>,
}

impl Versus {
    /// The comparison as the terminal shows it: a table of each
    /// condition's groups, one of each condition's pairs, and the
    /// aggregates over all the conditions, each under a line saying what
    /// it holds.
    pub fn text(&self) -> String {
        self.ranks_text() + &self.pairs_text() + &self.overall_text()
    }

    /// The first column's names: the keys, then `rest`.
    fn header(&self, rest: &[&str]) -> Vec<String> {
        let keys = self.keys.iter().map(String::as_str);
        keys.chain(rest.iter().copied()).map(String::from).collect()
    }

    /// Each condition's groups: location (rank).
    fn ranks_text(&self) -> String {
        let names: Vec<&str> = self.groups.iter().map(String::as_str).collect();
        let loc = match self.test {
            Test::T => "mean",
            Test::Rank => "median",
        };
        let within = match self.keys.len() {
            0 => "their one condition".to_string(),
            _ => format!(
                "{} conditions of {}",
                self.conditions.len(),
                self.keys.join(" × ")
            ),
        };
        let (last, first) = names.split_last().expect("two groups or more");
        let mut table = vec![self.header(&names)];
        for c in &self.conditions {
            let cells = c
                .groups
                .iter()
                .map(|s| format!("{} ({})", four(s.location), s.rank));
            table.push(keyed(c, cells.collect()));
        }
        format!(
            "{} and {last} in {within}: each group's {loc} final error (its rank: 1 is the lowest; groups not told apart at p_holm < {ALPHA} share a rank)\n{}",
            first.join(", "),
            crate::table::aligned(&table, &[], "  ")
        )
    }

    /// Each condition's pairs: the difference, its interval and its test.
    fn pairs_text(&self) -> String {
        let tested = self
            .conditions
            .iter()
            .flat_map(|c| &c.pairs)
            .filter(|p| p.p.is_some())
            .count();
        let columns = [
            "A",
            "B",
            "A − B",
            "95 % interval",
            "P(A below B)",
            "test",
            "p",
            "p_holm",
        ];
        let mut table = vec![self.header(&columns)];
        for c in &self.conditions {
            for (&(a, b), pair) in self.pairs.iter().zip(&c.pairs) {
                table.push(keyed(
                    c,
                    vec![
                        self.groups[a].clone(),
                        self.groups[b].clone(),
                        four(pair.difference),
                        interval(pair.ci),
                        four(Some(pair.improvement.0)),
                        pair.test.unwrap_or("").into(),
                        p_value(pair.p),
                        p_value(pair.p_holm),
                    ],
                ));
            }
        }
        let k = self.keys.len();
        format!(
            "each pair in each condition: A − B with its 95 % interval, P(A below B), and its test, p_holm by Holm over the {tested} pairs tested\n{}",
            crate::table::aligned(&table, &[k, k + 1, k + 5], "  ")
        )
    }

    /// The aggregates over all the conditions.
    fn overall_text(&self) -> String {
        let mut groups = vec![["group", "n", "IQM", "95 % interval", "wins", "ties"]
            .map(String::from)
            .to_vec()];
        for (g, name) in self.groups.iter().enumerate() {
            let (x, ci) = self.overall.iqm[g];
            let (wins, ties) = self.wins[g];
            groups.push(vec![
                name.clone(),
                self.overall.n[g].to_string(),
                four(Some(x)),
                interval(ci),
                wins.to_string(),
                ties.to_string(),
            ]);
        }
        let mut pairs = vec![["A", "B", "P(A below B)", "95 % interval"]
            .map(String::from)
            .to_vec()];
        for (&(a, b), &(x, ci)) in self.pairs.iter().zip(&self.overall.improvement) {
            let names = [&self.groups[a], &self.groups[b]].map(String::clone);
            pairs.push([names.to_vec(), vec![four(Some(x)), interval(ci)]].concat());
        }
        format!(
            "over all {} (rliable's aggregates: each group's trials pooled, P(A below B) averaged over the conditions; stratified bootstrap, {} resamples)\n{}{}",
            crate::output::plural(self.conditions.len(), "condition"),
            stats::RESAMPLES,
            crate::table::aligned(&groups, &[0], "  "),
            crate::table::aligned(&pairs, &[0, 1], "  ")
        )
    }
}

/// A figure to 4 decimals (empty where there is none).
fn four(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| format!("{x:.4}"))
}

/// An interval to 4 decimals.
fn interval(i: Option<(f64, f64)>) -> String {
    i.map_or(String::new(), |(lo, hi)| format!("[{lo:.4}, {hi:.4}]"))
}

/// A p-value to 4 decimals, or 3 digits when small.
fn p_value(x: Option<f64>) -> String {
    match x {
        Some(x) if x < 1e-3 => format!("{x:.2e}"),
        x => four(x),
    }
}

/// A condition's keys as read, then `rest`.
fn keyed(c: &Condition, rest: Vec<String>) -> Vec<String> {
    c.shown.iter().cloned().chain(rest).collect()
}
