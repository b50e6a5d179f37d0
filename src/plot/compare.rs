//! The study figure (`plot --compare`): for each group, the final error
//! against the key that group sweeps (its own knob), the control's 95 %
//! interval as a band across and the key's default marked; a row of panels
//! per level of a `--by` key. The knob is the group's first numeric swept
//! key; the other keys it sweeps (a choice of rule, say) give a line each.
//! A knob whose values span decades is drawn on a log axis, one that is not
//! a number as its values side by side.

use super::axis::{log_scale, power_label};
use super::{axis_name, excluded, plot_error, span, Chart, Lost, MAX_COLUMNS, MAX_ROWS, PALETTE};
use crate::analysis::summary::{level_order, shortest, shown_values, CellSummary, Summary};
use crate::model::params::{self, SPECS};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The most lines a panel draws, one per combination of the keys its group
/// sweeps besides the knob; beyond, they are pooled into one.
const MAX_LINES: usize = 6;

/// One value of a group's knob: its cells pooled (the other keys the group
/// sweeps averaged over).
pub struct Level {
    /// The knob's value as the trials table holds it (its label is the
    /// knob's tick at `x`).
    pub value: String,
    /// Where it is drawn: its value (its logarithm on a log axis), or its
    /// place among the values for a key that is not a number.
    pub x: f64,
    pub mean: f64,
    /// The 95 % bootstrap interval of the mean (the mean where too few trials).
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
    pub diverged: usize,
    pub failed: usize,
}

/// One group at one level of `--by`: its final error against its knob, a
/// line per combination of the other keys it sweeps.
pub struct Knob {
    pub group: String,
    /// The key on the x axis; `None` where the group sweeps none.
    pub key: Option<String>,
    pub log: bool,
    /// Whether `x` is a place among text values rather than a value.
    pub text: bool,
    /// Each line's name (the other keys' values; empty for the only one)
    /// and points.
    pub lines: Vec<(String, Vec<Level>)>,
    /// Every value of the knob, labelled, where it is drawn.
    pub ticks: Vec<(f64, String)>,
    /// The key's default, where it is drawn.
    pub default: Option<f64>,
}

/// One row of panels: a level of `--by` (or the whole sweep).
pub struct Row {
    pub level: Option<String>,
    pub knobs: Vec<Knob>,
}

/// The control's mean and the 95 % interval of it.
pub type Band = (f64, f64, f64);

/// Each group's final error against its own knob, a row per level of `by`.
pub struct Compare {
    pub by: Option<String>,
    pub rows: Vec<Row>,
    pub control: Option<Band>,
    pub lost: Lost,
}

impl Chart for Compare {
    fn name(&self) -> &'static str {
        "compare"
    }

    fn size(&self) -> (u32, u32) {
        size(&self.rows)
    }

    fn title(&self) -> String {
        let band = match self.control {
            Some(_) => "; band: control",
            None => "",
        };
        format!(
            "Each group against its own knob (mean, 95 % interval{band}; dashed: default){}",
            excluded(self.lost)
        )
    }

    fn csv(&self) -> String {
        csv(&self.rows, self.by.as_deref(), self.control)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw(root, &self.rows, self.by.as_deref(), self.control)
    }
}

/// The study figure's numbers: a row per level of `by`, a panel per group.
pub fn study(
    summary: &Summary,
    by: Option<&str>,
) -> anyhow::Result<(Vec<Row>, Option<Band>, Lost)> {
    // Each group has its panels already: `--by group` splits nothing more.
    let by = by.filter(|k| *k != "group");
    let index = by.map(|k| summary.parameter("--by", k)).transpose()?;
    // As `summarize --by`, only the groups that set the key have its levels
    // (and a key no group sets is refused as it refuses it).
    let keys: Vec<String> = by.iter().map(|k| k.to_string()).collect();
    if !keys.is_empty() {
        summary.levels(&keys)?;
    }
    let outside: Vec<&CellSummary> = summary
        .cells
        .iter()
        .filter(|c| !c.control && summary.sets(c, &keys))
        .collect();
    let by = index;
    let mut levels: Vec<Option<String>> = match by {
        Some(i) => outside.iter().map(|c| Some(c.values[i].clone())).collect(),
        None => vec![None],
    };
    levels.sort_by(|a, b| level_order(a.as_deref().unwrap_or(""), b.as_deref().unwrap_or("")));
    levels.dedup();
    let groups: Vec<&str> = {
        let mut g: Vec<&str> = outside.iter().map(|c| c.group.as_str()).collect();
        g.dedup();
        g
    };
    let rows = levels
        .into_iter()
        .map(|level| {
            let knobs = groups
                .iter()
                .filter_map(|g| {
                    let all: Vec<&CellSummary> =
                        outside.iter().copied().filter(|c| c.group == *g).collect();
                    let here: Vec<&CellSummary> = all
                        .iter()
                        .copied()
                        .filter(|c| match (by, &level) {
                            (Some(i), Some(l)) => c.values[i] == *l,
                            _ => true,
                        })
                        .collect();
                    (!here.is_empty()).then(|| knob(g, &all, &here, by))
                })
                .collect();
            Row { level, knobs }
        })
        .collect();
    let control = summary.control_group();
    let band = control.mean.map(|m| {
        let (lo, hi) = control.ci.unwrap_or((m, m));
        (m, lo, hi)
    });
    let lost = Lost::of(outside.iter().copied().chain([&control]));
    Ok((rows, band, lost))
}

/// Group `group`'s panel over the cells `here`: against the first numeric
/// key its cells (`all`, at every level of `by`) take more than one value
/// of (else the first such key), a line per value of the others.
fn knob(group: &str, all: &[&CellSummary], here: &[&CellSummary], by: Option<usize>) -> Knob {
    let (key, others) = knob_keys(all, by);
    let value = |c: &CellSummary| key.map_or(String::new(), |i| c.values[i].clone());
    let mut values: Vec<String> = here.iter().map(|c| value(c)).collect();
    values.sort_by(|a, b| level_order(a, b));
    values.dedup();
    let axis = KnobAxis::of(&values);
    // Each line's cells pooled by the knob's value, in the lines' and values' order.
    let line = line_names(here, &others);
    let mut pooled: BTreeMap<String, BTreeMap<usize, CellSummary>> = BTreeMap::new();
    for c in here {
        let k = values
            .iter()
            .position(|v| *v == value(c))
            .expect("a value of the knob");
        pooled
            .entry(line(c))
            .or_default()
            .entry(k)
            .or_insert_with(|| CellSummary::empty(c.cell, group, c.values.clone()))
            .pool(c);
    }
    let lines = pooled
        .into_iter()
        .map(|(name, points)| {
            let levels = points
                .into_iter()
                .filter_map(|(k, c)| axis.level(&values[k], k, c))
                .collect();
            (name, levels)
        })
        .collect();
    let default = key.and_then(|i| axis.default(&values, &params::defaults()[i].to_string()));
    Knob {
        group: group.to_string(),
        key: key.map(|i| SPECS[i].name.to_string()),
        log: axis.log,
        text: axis.numbers.is_none(),
        lines,
        ticks: axis.ticks,
        default,
    }
}

/// The knob of a group whose cells are `all` (its first numeric key that
/// takes more than one value, else its first such key, `by` aside), and the
/// other keys it sweeps.
fn knob_keys(all: &[&CellSummary], by: Option<usize>) -> (Option<usize>, Vec<usize>) {
    let swept: Vec<usize> = (0..SPECS.len())
        .filter(|&i| Some(i) != by)
        .filter(|&i| all.iter().any(|c| c.values[i] != all[0].values[i]))
        .collect();
    let numeric = |i: usize| all.iter().all(|c| c.values[i].parse::<f64>().is_ok());
    let key = swept
        .iter()
        .copied()
        .find(|&i| numeric(i))
        .or(swept.first().copied());
    let others = swept.into_iter().filter(|&i| Some(i) != key).collect();
    (key, others)
}

/// Each cell's line: its values of the `others` keys, or one line for all
/// where the cells `here` have more than a legend's worth of them.
fn line_names<'a>(
    here: &[&CellSummary],
    others: &'a [usize],
) -> impl Fn(&CellSummary) -> String + 'a {
    // Each key's values in the fewest digits that tell them apart.
    let mut shown: std::collections::HashMap<(usize, String), String> = Default::default();
    for &i in others {
        let raw: Vec<&str> = here.iter().map(|c| c.values[i].as_str()).collect();
        let labels = shown_values(&raw);
        shown.extend(
            raw.into_iter()
                .zip(labels)
                .map(|(v, l)| ((i, v.to_string()), l)),
        );
    }
    let named = move |c: &CellSummary| {
        others
            .iter()
            .map(|&i| format!("{} = {}", SPECS[i].name, shown[&(i, c.values[i].clone())]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut names: Vec<String> = here.iter().map(|c| named(c)).collect();
    names.sort();
    names.dedup();
    let pool = names.len() > MAX_LINES;
    move |c| match pool {
        true => "(the other keys pooled)".to_string(),
        false => named(c),
    }
}

/// Where a knob's values (in order) are drawn: at their values, or their
/// logarithms where they span decades, or side by side where they are not
/// numbers; each labelled in the fewest digits that tell them apart.
struct KnobAxis {
    numbers: Option<Vec<f64>>,
    log: bool,
    ticks: Vec<(f64, String)>,
}

impl KnobAxis {
    fn of(values: &[String]) -> KnobAxis {
        let numbers: Option<Vec<f64>> = values.iter().map(|v| v.parse().ok()).collect();
        let log = numbers.as_deref().is_some_and(log_scale);
        let labels = match &numbers {
            Some(n) => shortest(n),
            None => values.to_vec(),
        };
        let mut axis = KnobAxis {
            numbers,
            log,
            ticks: Vec::new(),
        };
        axis.ticks = labels
            .into_iter()
            .enumerate()
            .map(|(k, l)| (axis.place(k), l))
            .collect();
        axis
    }

    /// Where value `k` is drawn.
    fn place(&self, k: usize) -> f64 {
        self.numbers.as_ref().map_or(k as f64, |n| self.at(n[k]))
    }

    fn at(&self, x: f64) -> f64 {
        if self.log {
            x.log10()
        } else {
            x
        }
    }

    /// Value `k` (`value`) of the knob over the cells pooled in `c`.
    fn level(&self, value: &str, k: usize, mut c: CellSummary) -> Option<Level> {
        c.finish();
        let mean = c.mean?;
        let (lo, hi) = c.ci.unwrap_or((mean, mean));
        let x = self.ticks[k].0;
        Some(Level {
            value: value.to_string(),
            x,
            mean,
            lo,
            hi,
            n: c.n,
            diverged: c.diverged,
            failed: c.failed,
        })
    }

    /// Where the knob's default `d` is drawn, if it can be.
    fn default(&self, values: &[String], d: &str) -> Option<f64> {
        match &self.numbers {
            Some(_) => d
                .parse::<f64>()
                .ok()
                .filter(|&x| !self.log || x > 0.0)
                .map(|x| self.at(x)),
            None => values.iter().position(|v| v == d).map(|k| k as f64),
        }
    }
}

/// The panels a row has room for: the most groups a row shows.
fn columns(rows: &[Row]) -> usize {
    let most = rows.iter().map(|r| r.knobs.len()).max();
    most.unwrap_or(1).clamp(1, MAX_COLUMNS)
}

/// The figure's size: a column per group, a row per level shown.
fn size(rows: &[Row]) -> (u32, u32) {
    let columns = columns(rows);
    let shown = rows.len().clamp(1, MAX_ROWS);
    ((340 * columns as u32).max(1200), 60 + 300 * shown as u32)
}

/// The plotted numbers, one row per point.
fn csv(rows: &[Row], by: Option<&str>, band: Option<Band>) -> String {
    let (cm, clo, chi) = band.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let mut s = format!(
        "{},group,line,key,value,n,diverged,failed,mean,ci_low,ci_high,control_mean,control_ci_low,control_ci_high\n",
        by.unwrap_or("level")
    );
    for row in rows {
        for k in &row.knobs {
            for (line, levels) in &k.lines {
                for l in levels {
                    let _ = writeln!(
                        s,
                        "\"{}\",\"{}\",\"{line}\",{},\"{}\",{},{},{},{},{},{},{cm},{clo},{chi}",
                        row.level.as_deref().unwrap_or(""),
                        k.group,
                        k.key.as_deref().unwrap_or(""),
                        l.value,
                        l.n,
                        l.diverged,
                        l.failed,
                        l.mean,
                        l.lo,
                        l.hi
                    );
                }
            }
        }
    }
    s
}

/// Every row of panels on one error axis.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Row],
    by: Option<&str>,
    band: Option<Band>,
) -> anyhow::Result<()> {
    let shown = &rows[..rows.len().min(MAX_ROWS)];
    let points = shown
        .iter()
        .flat_map(|r| &r.knobs)
        .flat_map(|k| &k.lines)
        .flat_map(|(_, ls)| ls);
    let (lo, hi) = span(
        points
            .map(|l| (l.lo, l.hi))
            .chain(band.map(|(_, lo, hi)| (lo, hi))),
    );
    let columns = columns(shown);
    for (row, strip) in shown.iter().zip(root.split_evenly((shown.len(), 1))) {
        for (knob, area) in row.knobs.iter().zip(strip.split_evenly((1, columns))) {
            let title = match (by, &row.level) {
                (Some(by), Some(level)) => format!("{} · {by} = {level}", knob.group),
                _ => knob.group.clone(),
            };
            panel(&area, knob, &title, band, lo..hi)?;
        }
    }
    Ok(())
}

/// One group's panel: its lines (`lines`) over the control band, the
/// knob's default a dashed line.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    knob: &Knob,
    title: &str,
    band: Option<Band>,
    errors: std::ops::Range<f64>,
) -> anyhow::Result<()> {
    let text = knob.text || knob.key.is_none();
    let (x0, x1) = match text {
        true => (-0.5, knob.ticks.len() as f64 - 0.5),
        false => span(
            knob.ticks
                .iter()
                .map(|t| (t.0, t.0))
                .chain(knob.default.map(|d| (d, d))),
        ),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, errors.clone())
        .map_err(plot_error)?;
    let ticks = knob.ticks.clone();
    let log = knob.log;
    let label = move |v: &f64| match (text, log) {
        (true, _) => ticks
            .iter()
            .find(|(x, _)| (x - v).abs() < 1e-9)
            .map_or(String::new(), |(_, l)| l.clone()),
        (false, true) => power_label(*v),
        (false, false) => shortest(&[*v]).remove(0),
    };
    let scale = if knob.log { " (log scale)" } else { "" };
    let desc = knob
        .key
        .as_deref()
        .map_or("(one cell)".to_string(), axis_name);
    chart
        .configure_mesh()
        .x_desc(format!("{desc}{scale}"))
        .y_desc("final tracking error (rad)")
        .x_labels(if text { knob.ticks.len().max(1) } else { 6 })
        .x_label_formatter(&label)
        .draw()
        .map_err(plot_error)?;
    if let Some((_, lo, hi)) = band {
        let grey = RGBColor(200, 200, 200).mix(0.5).filled();
        chart
            .draw_series([Rectangle::new([(x0, lo), (x1, hi)], grey)])
            .map_err(plot_error)?;
    }
    if let Some(d) = knob.default {
        let dashed = RGBColor(90, 90, 90).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                [(d, errors.start), (d, errors.end)],
                6,
                4,
                dashed,
            ))
            .map_err(plot_error)?;
    }
    lines(&mut chart, knob, text)
}

/// Each line of a panel, its points with their intervals (joined where
/// the knob is a number, side by side where it is text), and the lines
/// named where there are several.
fn lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    knob: &Knob,
    text: bool,
) -> anyhow::Result<()> {
    for (k, (name, levels)) in knob.lines.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        // Side by side where the knob is text, so the lines' bars do not hide each other.
        let shift = match text {
            true => (k as f64 - (knob.lines.len() as f64 - 1.0) / 2.0) * 0.12,
            false => 0.0,
        };
        let bars = levels
            .iter()
            .map(|l| ErrorBar::new_vertical(l.x + shift, l.lo, l.mean, l.hi, colour.filled(), 8));
        let series = chart.draw_series(bars).map_err(plot_error)?;
        if knob.lines.len() > 1 {
            series.label(name.clone()).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
            });
        }
        if !text {
            let points = levels.iter().map(|l| (l.x, l.mean));
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(plot_error)?;
        }
    }
    if knob.lines.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(plot_error)?;
    }
    Ok(())
}
