//! Marginal tables: the cells pooled by the levels of chosen keys (or by
//! quantile bins of a key with many values), and the cells at one
//! combination of levels, each compared with the control again. A key is a
//! parameter, `group`, or `sample` (a random group's draw, which a group
//! that crosses a grid runs at every point of it).

use super::{CellSummary, Summary};
use crate::model::params::SPECS;
use crate::sweep::InputError;
use std::collections::BTreeMap;

/// What `--by` splits or pools the cells by.
#[derive(Clone, Copy, Debug, PartialEq)]
enum By {
    /// A parameter, by its registry index.
    Param(usize),
    Group,
    /// A random group's sample index.
    Sample,
}

impl By {
    /// Cell `c`'s level of this key.
    fn of(self, c: &CellSummary) -> String {
        match self {
            By::Param(i) => c.values[i].clone(),
            By::Group => c.group.clone(),
            By::Sample => c.sample.map(|s| s.to_string()).unwrap_or_default(),
        }
    }
}

impl Summary {
    /// What each of `keys` splits by, or an error naming the key. A sample
    /// is one group's: samples of several groups are split by `group` too.
    fn by(&self, keys: &[String]) -> Result<Vec<By>, InputError> {
        let has = |k: &str| keys.iter().any(|x| x == k);
        if has("sample") && !has("group") {
            let mut groups: Vec<&str> = self
                .cells
                .iter()
                .filter(|c| !c.control && c.sample.is_some())
                .map(|c| c.group.as_str())
                .collect();
            groups.dedup();
            if groups.len() > 1 {
                return Err(InputError::new(format!(
                    "--by sample: the random groups {} each have a sample 0, 1, …, which are different draws; give --by group,sample",
                    groups.join(", ")
                )));
            }
        }
        keys.iter()
            .map(|k| match k.as_str() {
                "group" => Ok(By::Group),
                "sample" => Ok(By::Sample),
                _ => self.parameter("--by", k).map(By::Param),
            })
            .collect()
    }

    /// The combinations of levels of `keys` among the cells outside the
    /// control group whose groups set them, in order.
    pub fn levels(&self, keys: &[String]) -> Result<Vec<Vec<String>>, InputError> {
        let index = self.by(keys)?;
        let (outside, _) = self.setting(keys)?;
        let mut levels: Vec<Vec<String>> = outside
            .iter()
            .map(|c| index.iter().map(|by| by.of(c)).collect())
            .collect();
        levels.sort_by(|a, b| {
            a.iter()
                .zip(b)
                .map(|(x, y)| level_order(x, y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        levels.dedup();
        Ok(levels)
    }

    /// The sweep's cells at one combination of levels (`keys[k]` at
    /// `level[k]`) of the groups that set them, as if they had been run
    /// alone: compared again with the control cells at those levels, where
    /// the control group varies a key, else with all of it (a control group
    /// does not vary a feedback choice; a crossed group's sample is compared
    /// with its own cells without feedback, where it has them).
    pub fn at(&self, keys: &[String], level: &[String]) -> Result<Summary, InputError> {
        let index = self.by(keys)?;
        let matches = |c: &CellSummary, by: &By, l: &String| by.of(c) == *l;
        let control_varies: Vec<bool> = index
            .iter()
            .zip(level)
            .map(|(by, l)| self.cells.iter().any(|c| c.control && matches(c, by, l)))
            .collect();
        let cells: Vec<CellSummary> = self
            .cells
            .iter()
            .filter(|c| c.control || self.sets(c, keys))
            .filter(|c| {
                index
                    .iter()
                    .zip(level)
                    .zip(&control_varies)
                    .all(|((by, l), &varies)| matches(c, by, l) || (c.control && !varies))
            })
            .cloned()
            .collect();
        Ok(self
            .with(cells, self.varying.clone(), self.notes.clone())
            .recompared())
    }

    /// The cells outside the control group pooled by the levels of `keys`
    /// (parameters, `group` or `sample`): the paper's marginal tables, each
    /// level against the control group. With `bins`, a numeric parameter
    /// with more values than that (a random group's, a dense range) is
    /// pooled in that many quantile bins of its cells' values instead. By
    /// `sample`, each level shows the sample's drawn values too.
    pub fn marginal(&self, keys: &[String], bins: Option<usize>) -> Result<Summary, InputError> {
        self.pooled(keys, bins, true)
    }

    /// `marginal` without the levels' intervals (the paper's claims read
    /// only their means).
    pub fn marginal_means(
        &self,
        keys: &[String],
        bins: Option<usize>,
    ) -> Result<Summary, InputError> {
        self.pooled(keys, bins, false)
    }

    fn pooled(
        &self,
        keys: &[String],
        bins: Option<usize>,
        intervals: bool,
    ) -> Result<Summary, InputError> {
        let index = self.by(keys)?;
        // (The group has a column of its own.)
        let columns: Vec<String> = keys.iter().filter(|k| *k != "group").cloned().collect();
        let (pooled, apart) = self.setting(&columns)?;
        let binned: Vec<Option<Bins>> = index
            .iter()
            .map(|by| {
                let By::Param(i) = *by else { return None };
                let values: Vec<f64> = pooled
                    .iter()
                    .map(|c| c.values[i].parse().ok())
                    .collect::<Option<_>>()?;
                Bins::of(&values, bins?)
            })
            .collect();
        let mut drawn = match index.contains(&By::Sample) {
            true => self.drawn(&pooled),
            false => Vec::new(),
        };
        drawn.retain(|&i| !columns.iter().any(|k| k == SPECS[i].name));
        // Each level: its sort keys (a bin's index, a value, or NaN to sort
        // by text) and its labels.
        let mut levels: BTreeMap<Vec<(OrderedKey, String)>, CellSummary> = BTreeMap::new();
        for c in pooled {
            let level = level_of(c, &index, &binned);
            let entry = levels.entry(level.clone()).or_insert_with(|| {
                let mut l = CellSummary::empty(0, &c.group, c.values.clone());
                // A level is a sample's only where it splits by sample:
                // pooled over samples, it is compared with all their control.
                l.sample = c.sample.filter(|_| index.contains(&By::Sample));
                l.params = keys
                    .iter()
                    .zip(&index)
                    .zip(level)
                    .filter(|((_, by), _)| **by != By::Group)
                    .map(|((k, _), (_, v))| (k.clone(), v))
                    .collect();
                for &i in &drawn {
                    l.params
                        .insert(SPECS[i].name.to_string(), c.values[i].clone());
                }
                l
            });
            entry.pool(c);
            if entry.group != c.group {
                entry.group = "(several)".into();
            }
        }
        // In the levels' order: by bin, by value, else by text.
        let cells: Vec<CellSummary> = levels
            .into_values()
            .map(|mut c| {
                if intervals {
                    c.finish();
                } else {
                    c.finish_means();
                }
                c
            })
            .collect();
        let mut notes = self.notes.clone();
        notes.extend(apart);
        notes.extend(per_replicate(&cells));
        let mut varying = columns;
        varying.extend(drawn.iter().map(|&i| SPECS[i].name.to_string()));
        let mut pooled = self.with(cells, varying, notes);
        (pooled.control_errors, pooled.control_seeds) =
            (self.control_errors.clone(), self.control_seeds.clone());
        pooled.sample_controls = self.sample_controls.clone();
        Ok(pooled.recompared())
    }

    /// A summary of `cells`, with this one's groups, rule and options, its
    /// control sample pooled from the control cells among them.
    fn with(&self, cells: Vec<CellSummary>, varying: Vec<String>, notes: Vec<String>) -> Summary {
        let mut s = Summary {
            varying,
            cells,
            control_errors: Vec::new(),
            control_seeds: Vec::new(),
            sample_controls: BTreeMap::new(),
            control_rule: self.control_rule.clone(),
            notes,
            groups: self.groups.clone(),
            searches: self.searches.clone(),
            options: self.options,
        };
        s.pool_control();
        s
    }

    /// Whether cell `c`'s group sets every one of `keys` in its own table
    /// (every group has a `group`; a random group's cells a `sample`).
    pub fn sets(&self, c: &CellSummary, keys: &[String]) -> bool {
        let group = self.group(&c.group);
        keys.iter().all(|k| match k.as_str() {
            "group" => true,
            "sample" => c.sample.is_some(),
            k => group.is_none_or(|g| g.keys.iter().any(|x| x == k)),
        })
    }

    /// The registry indices of the keys the random groups of `cells` draw
    /// (set in their own tables, not crossed), which a sample holds fixed.
    fn drawn(&self, cells: &[&CellSummary]) -> Vec<usize> {
        let mut drawn: Vec<usize> = cells
            .iter()
            .filter_map(|c| self.group(&c.group))
            .flat_map(|g| g.keys.iter().filter(|k| !g.cross.contains(k)))
            .filter_map(|k| SPECS.iter().position(|s| s.name == k))
            .collect();
        drawn.sort_unstable();
        drawn.dedup();
        drawn
    }

    /// Whether some group outside the control sets `key` in its own table.
    pub fn swept_outside(&self, key: &str) -> bool {
        let keys = [key.to_string()];
        self.cells.iter().any(|c| !c.control && self.sets(c, &keys))
    }

    /// The cells outside the control group whose groups set every one of
    /// `keys` in their own tables, and a note naming the groups left out:
    /// a group at the [base] value or the default of a key is not one of
    /// its levels (one rule's group is not at the default of another rule's
    /// step size).
    fn setting(&self, keys: &[String]) -> Result<(Vec<&CellSummary>, Option<String>), InputError> {
        let (pooled, apart): (Vec<&CellSummary>, Vec<&CellSummary>) = self
            .cells
            .iter()
            .filter(|c| !c.control)
            .partition(|c| self.sets(c, keys));
        let mut left: Vec<&str> = apart.iter().map(|c| c.group.as_str()).collect();
        left.dedup();
        let by = keys.join(", ");
        if pooled.is_empty() && !left.is_empty() {
            let set: Vec<String> = self
                .groups
                .iter()
                .filter(|g| !g.control)
                .map(|g| {
                    format!(
                        "{} sets {}",
                        g.name,
                        if g.keys.is_empty() {
                            "none".into()
                        } else {
                            g.keys.join(", ")
                        }
                    )
                })
                .collect();
            return Err(InputError::new(format!(
                "--by {by}: no group outside the control sets {by} in its own table ({}); --by pools only the groups that set it",
                set.join("; ")
            )));
        }
        let note = (!left.is_empty()).then(|| {
            format!(
                "--by {by}: left out {}, whose own tables do not set {by} (at the [base] value or the default, not at one of the levels)",
                left.join(", "),
            )
        });
        Ok((pooled, note))
    }
}

/// Cell `c`'s level of each key `index` (in its bin, where `binned` has
/// one): its sort key (a bin's index, a value, or NaN to sort by text) and
/// its label.
fn level_of(c: &CellSummary, index: &[By], binned: &[Option<Bins>]) -> Vec<(OrderedKey, String)> {
    index
        .iter()
        .zip(binned)
        .map(|(by, b)| match (by, b) {
            (By::Param(i), Some(b)) => {
                let k = b.of_value(c.values[*i].parse().expect("numeric: binned"));
                (OrderedKey(k as f64), b.labels[k].clone())
            }
            (By::Group, _) => (OrderedKey(f64::NAN), c.group.clone()),
            (by, _) => {
                let v = by.of(c);
                (OrderedKey(level_value(&v)), v)
            }
        })
        .collect()
}

/// A level's sort key: numbers in order, NaN (text) after them.
#[derive(Clone, Copy, Debug)]
struct OrderedKey(f64);

impl PartialEq for OrderedKey {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}
impl Eq for OrderedKey {}
impl PartialOrd for OrderedKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrderedKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// How many quantile bins a key with more levels than that is pooled in,
/// unless `--bins` says otherwise.
pub const BINS: usize = 8;

/// The most bins `summarize --bins` takes.
pub const MOST_BINS: u32 = 1000;

/// Quantile bins of a numeric key's values: edges at the cells' quantiles,
/// each bin closed below and open above (the last closed), labelled in the
/// fewest digits that tell the edges apart.
pub(crate) struct Bins {
    edges: Vec<f64>,
    pub(crate) labels: Vec<String>,
}

impl Bins {
    /// `bins` bins of `values`, or `None` where the key has no more
    /// distinct values than that (its values are its levels).
    pub(crate) fn of(values: &[f64], bins: usize) -> Option<Bins> {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mut distinct = sorted.clone();
        distinct.dedup();
        if distinct.len() <= bins.max(1) {
            return None;
        }
        let n = sorted.len();
        let mut edges: Vec<f64> = (0..bins).map(|j| sorted[j * n / bins]).collect();
        edges.dedup();
        edges.push(sorted[n - 1]);
        let text = shortest(&edges);
        let labels = (0..edges.len() - 1)
            .map(|k| {
                let close = if k + 2 == edges.len() { "]" } else { ")" };
                format!("[{}, {}{close}", text[k], text[k + 1])
            })
            .collect();
        Some(Bins { edges, labels })
    }

    /// The bin of `x`.
    pub(crate) fn of_value(&self, x: f64) -> usize {
        let inner = &self.edges[1..self.edges.len() - 1];
        inner.iter().take_while(|&&e| x >= e).count()
    }
}

/// Values as the trials table writes them, for reading: numbers by
/// `shortest`, where all are numbers; else as they are.
pub fn shown_values(raw: &[&str]) -> Vec<String> {
    let numbers: Option<Vec<f64>> = raw.iter().map(|v| v.parse().ok()).collect();
    match numbers {
        Some(n) => shortest(&n),
        None => raw.iter().map(|v| v.to_string()).collect(),
    }
}

/// Numbers in the fewest significant digits (at least 2, and at least their
/// whole part's, at most 17) that keep the distinct ones apart: levels for
/// reading, not for computing.
pub fn shortest(values: &[f64]) -> Vec<String> {
    let round = |x: f64, digits: i32| -> f64 {
        if x == 0.0 || !x.is_finite() {
            return x;
        }
        let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
        (x * scale).round() / scale
    };
    let mut distinct = values.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    // Never fewer digits than a value's whole part has.
    let whole = distinct
        .iter()
        .filter(|x| x.is_finite() && **x != 0.0)
        .map(|x| x.abs().log10().floor() as i32 + 1)
        .max()
        .unwrap_or(0);
    let digits = (whole.clamp(2, 17)..=17)
        .find(|&d| {
            let mut r: Vec<f64> = distinct.iter().map(|&x| round(x, d)).collect();
            r.dedup();
            r.len() == distinct.len()
        })
        .unwrap_or(17);
    values
        .iter()
        .map(|&x| round(x, digits).to_string())
        .collect()
}

/// A level as a number to order it by: its value, a bin label's lower
/// edge (`[0.01, 0.02)` is 0.01; a list its first), else NaN (text,
/// ordered as text).
pub(crate) fn level_value(v: &str) -> f64 {
    let edge = v
        .strip_prefix('[')
        .and_then(|rest| rest.split_once(", "))
        .filter(|(_, upper)| upper.ends_with(')') || upper.ends_with(']'));
    match edge {
        Some((lower, _)) => lower.parse().unwrap_or(f64::NAN),
        None => v.parse().unwrap_or(f64::NAN),
    }
}

/// Two levels of a key in order: as numbers where both are (a bin by its
/// lower edge), else as text.
pub(crate) fn level_order(a: &str, b: &str) -> std::cmp::Ordering {
    match (level_value(a), level_value(b)) {
        (p, q) if !p.is_nan() && !q.is_nan() => p.total_cmp(&q),
        _ => a.cmp(b),
    }
}

/// The note on `levels` that pool paired cells: their figures are over one
/// value per paired replicate (`compare::units`), their `n` over trials.
fn per_replicate(levels: &[CellSummary]) -> Option<String> {
    let pooled = levels
        .iter()
        .filter(|c| super::compare::shares_seeds(&c.seeds))
        .count();
    (pooled > 0).then(|| {
        format!(
            "{pooled} of {} levels pool paired cells: their mean, sem, interval and median are over one value per paired replicate (the mean of its trials in the level's cells), and n counts the trials",
            levels.len()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_print_in_the_fewest_digits_that_tell_them_apart() {
        assert_eq!(
            shortest(&[0.1, 0.1357142857142857, 0.2]),
            ["0.1", "0.14", "0.2"]
        );
        assert_eq!(
            shortest(&[0.03, 0.05, 0.09, 0.0]),
            ["0.03", "0.05", "0.09", "0"]
        );
        assert_eq!(shortest(&[1.0012, 1.0019]), ["1.001", "1.002"]);
        assert_eq!(shortest(&[2017.0, 2017.0]), ["2017", "2017"]);
        assert_eq!(shortest(&[150.0, 200.0]), ["150", "200"]);
    }

    #[test]
    fn bins_order_by_their_lower_edge() {
        assert_eq!(level_value("[0.05, 0.3]"), 0.05);
        assert_eq!(level_value("[10, 20)"), 10.0);
        assert_eq!(level_value("0.5"), 0.5);
        assert_eq!(level_value("[5, 8, 12]"), 5.0, "a list by its first");
        assert!(level_order("[9, 10)", "[10, 20]").is_lt());
        assert!(level_order("coach", "reward").is_lt());
    }
}
