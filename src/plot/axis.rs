//! How a figure shows a swept key: as its levels where it has few, else in
//! quantile bins of its values (a random group's draws, a dense range), and
//! on a log scale where its values spread evenly over more than a decade.
//! Labels are in the fewest digits that tell the levels apart.

use crate::analysis::summary::{level_order, shortest, Bins, CellSummary, Summary};
use crate::sweep::InputError;

/// One key of a figure, over the summary's cells outside the control group.
pub(super) struct Axis {
    pub key: String,
    /// The key's registry index; `None` for `group`.
    index: Option<usize>,
    bins: Option<Bins>,
    /// The levels' values as written in the data (full precision), sorted.
    levels: Vec<String>,
    /// One per level or bin, for reading: `0.07`, `[0.01, 0.03)`.
    pub labels: Vec<String>,
    /// The values are drawn at their base-10 logarithm.
    pub log: bool,
}

impl Axis {
    /// `key` shown as its levels if it has at most `most`, else in `bins`
    /// quantile bins (a key that is not a number always as its levels).
    /// `flag` names the option that gave the key, for an error.
    pub fn of(
        summary: &Summary,
        flag: &str,
        key: &str,
        most: usize,
        bins: usize,
    ) -> Result<Axis, InputError> {
        let index = match key {
            "group" => None,
            "sample" => return Err(InputError::new(format!("{flag} sample: a figure draws a line or a row per level, and a random group's samples are too many to read; `summarize --by sample` and `claims --by sample` give a row per sample"))),
            _ => Some(summary.parameter(flag, key)?),
        };
        let text = |c: &CellSummary| match index {
            Some(i) => c.values[i].clone(),
            None => c.group.clone(),
        };
        let cells: Vec<&CellSummary> = summary.cells.iter().filter(|c| !c.control).collect();
        let numbers: Option<Vec<f64>> = cells.iter().map(|c| text(c).parse().ok()).collect();
        let mut levels: Vec<String> = cells.iter().map(|c| text(c)).collect();
        levels.sort_by(|a, b| level_order(a, b));
        levels.dedup();
        let bins = numbers
            .as_ref()
            .filter(|_| levels.len() > most)
            .and_then(|v| Bins::of(v, bins));
        let labels = match (&bins, &numbers) {
            (Some(b), _) => b.labels.clone(),
            (None, Some(_)) => {
                let values: Vec<f64> = levels.iter().map(|l| l.parse().expect("numeric")).collect();
                shortest(&values)
            }
            (None, None) => levels.clone(),
        };
        let log = numbers.as_deref().is_some_and(log_scale);
        Ok(Axis {
            key: key.to_string(),
            index,
            bins,
            levels,
            labels,
            log,
        })
    }

    pub fn binned(&self) -> bool {
        self.bins.is_some()
    }

    /// The cell's value of the key, if a number.
    pub fn value(&self, c: &CellSummary) -> Option<f64> {
        self.index.and_then(|i| c.values[i].parse().ok())
    }

    /// The level or bin a cell outside the control group falls in.
    pub fn of_cell(&self, c: &CellSummary) -> Option<usize> {
        match &self.bins {
            Some(b) => Some(b.of_value(self.value(c)?)),
            None => {
                let text = match self.index {
                    Some(i) => &c.values[i],
                    None => &c.group,
                };
                self.levels.iter().position(|l| l == text)
            }
        }
    }

    /// What the data files hold for level `k`: its value, or its bin.
    pub fn level(&self, k: usize) -> &str {
        match &self.bins {
            Some(b) => &b.labels[k],
            None => &self.levels[k],
        }
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// "key = level" or "key ∈ [bin)", for a legend.
    pub fn name(&self, k: usize) -> String {
        let is = if self.binned() { "∈" } else { "=" };
        format!("{} {is} {}", self.key, self.labels[k])
    }
}

/// Whether values belong on a log axis: all positive, over more than a
/// decade, and spread more evenly in their logarithm than in their value
/// (as a loguniform draw's or a geometric grid's are, a uniform one's not),
/// judged by where the median falls in each scale's range.
pub(crate) fn log_scale(values: &[f64]) -> bool {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    let (Some(&lo), Some(&hi)) = (v.first(), v.last()) else {
        return false;
    };
    if lo <= 0.0 || hi < 10.0 * lo {
        return false;
    }
    let median = v[v.len() / 2];
    let linear = (median - lo) / (hi - lo);
    let log = (median / lo).ln() / (hi / lo).ln();
    (log - 0.5).abs() < (linear - 0.5).abs()
}

/// A log axis's tick label: the value 10^v in two significant digits.
pub(super) fn power_label(v: f64) -> String {
    let x = 10f64.powf(v);
    let digits = 1 - x.abs().log10().floor() as i32;
    if digits > 0 {
        format!("{x:.*}", digits as usize)
    } else {
        format!(
            "{:.0}",
            (x / 10f64.powi(-digits)).round() * 10f64.powi(-digits)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_for_values_even_in_their_logarithm() {
        let geometric: Vec<f64> = (0..9).map(|k| 1e-3 * 10f64.powf(k as f64 / 4.0)).collect();
        assert!(log_scale(&geometric));
        let linear: Vec<f64> = (1..=16).map(|k| 0.01 * k as f64).collect();
        assert!(!log_scale(&linear), "0.01 … 0.16 spans 16× but is even");
        assert!(!log_scale(&[0.0, 0.5, 1.0]), "not all positive");
        assert!(!log_scale(&[1.0, 5.0, 9.0]), "less than a decade");
    }

    #[test]
    fn power_labels_in_two_digits() {
        assert_eq!(power_label(-2.0), "0.010");
        assert_eq!(power_label(0.0), "1.0");
        assert_eq!(power_label(2.5), "320");
        assert_eq!(power_label(-1.5), "0.032");
    }
}
