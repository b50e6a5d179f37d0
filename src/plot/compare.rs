//! The study figure (`plot --compare`): for each group, the final error
//! against the key that group sweeps (its own knob), the control's 95 %
//! interval as a band across and the key's default marked; a row of panels
//! per level of a `--by` key. A knob whose values span decades is drawn on
//! a log axis, one that is not a number as its values side by side.

use super::axis::{log_scale, power_label};
use super::{axis_name, plot_error, span, PALETTE};
use crate::model::params::{self, SPECS};
use crate::output::summary::{level_order, shortest, CellSummary, Summary};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The most panels a row draws, and rows a figure draws (the rest are in its CSV).
const MAX_COLUMNS: usize = 8;
const MAX_ROWS: usize = 6;

/// One value of a group's knob: its cells pooled (the other keys the group
/// sweeps averaged over).
pub struct Level {
    pub label: String,
    /// Where it is drawn: its value (its logarithm on a log axis), or its
    /// place among the values for a key that is not a number.
    pub x: f64,
    pub mean: f64,
    /// The 95 % bootstrap interval of the mean (the mean where too few trials).
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
    pub diverged: usize,
}

/// One group at one level of `--by`: its final error against its knob.
pub struct Knob {
    pub group: String,
    /// The key on the x axis; `None` where the group sweeps none.
    pub key: Option<String>,
    pub log: bool,
    /// Whether `x` is a place among text values rather than a value.
    pub text: bool,
    pub levels: Vec<Level>,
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

/// The study figure's numbers: a row per level of `by`, a panel per group.
pub fn study(
    summary: &Summary,
    by: Option<&str>,
) -> anyhow::Result<(Vec<Row>, Option<Band>, usize)> {
    let by = by.map(|k| summary.parameter("--by", k)).transpose()?;
    let outside: Vec<&CellSummary> = summary.cells.iter().filter(|c| !c.control).collect();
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
    let diverged = outside.iter().map(|c| c.diverged).sum::<usize>() + control.diverged;
    Ok((rows, band, diverged))
}

/// Group `group`'s panel over the cells `here`: against the first key its
/// cells (`all`, at every level of `by`) take more than one value of.
fn knob(group: &str, all: &[&CellSummary], here: &[&CellSummary], by: Option<usize>) -> Knob {
    let key = (0..SPECS.len())
        .filter(|&i| Some(i) != by)
        .find(|&i| all.iter().any(|c| c.values[i] != all[0].values[i]));
    let value = |c: &CellSummary| key.map_or(String::new(), |i| c.values[i].clone());
    let mut pooled: BTreeMap<String, CellSummary> = BTreeMap::new();
    for c in here {
        pooled
            .entry(value(c))
            .or_insert_with(|| CellSummary::empty(c.cell, group, c.values.clone()))
            .pool(c);
    }
    let mut values: Vec<String> = pooled.keys().cloned().collect();
    values.sort_by(|a, b| level_order(a, b));
    let numbers: Option<Vec<f64>> = values.iter().map(|v| v.parse().ok()).collect();
    let log = numbers.as_deref().is_some_and(log_scale);
    let at = |x: f64| if log { x.log10() } else { x };
    let text = numbers.is_none();
    let labels = match &numbers {
        Some(n) => shortest(n),
        None => values.clone(),
    };
    let levels = values
        .iter()
        .zip(labels)
        .enumerate()
        .filter_map(|(k, (v, label))| {
            let mut c = pooled.remove(v)?;
            c.finish();
            let mean = c.mean?;
            let (lo, hi) = c.ci.unwrap_or((mean, mean));
            let x = numbers.as_ref().map_or(k as f64, |n| at(n[k]));
            Some(Level {
                label,
                x,
                mean,
                lo,
                hi,
                n: c.n,
                diverged: c.diverged,
            })
        })
        .collect();
    let default = key.and_then(|i| {
        let d = params::defaults()[i].to_string();
        match &numbers {
            Some(_) => d.parse::<f64>().ok().filter(|&x| !log || x > 0.0).map(at),
            None => values.iter().position(|v| *v == d).map(|k| k as f64),
        }
    });
    Knob {
        group: group.to_string(),
        key: key.map(|i| SPECS[i].name.to_string()),
        log,
        text,
        levels,
        default,
    }
}

/// The figure's size: a column per group, a row per level shown.
pub fn size(rows: &[Row]) -> (u32, u32) {
    let columns = rows
        .iter()
        .map(|r| r.knobs.len())
        .max()
        .unwrap_or(1)
        .clamp(1, MAX_COLUMNS);
    let shown = rows.len().clamp(1, MAX_ROWS);
    ((340 * columns as u32).max(1000), 60 + 300 * shown as u32)
}

/// The plotted numbers, one row per point.
pub fn csv(rows: &[Row], by: Option<&str>, band: Option<Band>) -> String {
    let (cm, clo, chi) = band.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let mut s = format!(
        "{},group,key,value,n,diverged,mean,ci_low,ci_high,control_mean,control_ci_low,control_ci_high\n",
        by.unwrap_or("level")
    );
    for row in rows {
        for k in &row.knobs {
            for l in &k.levels {
                let _ = writeln!(
                    s,
                    "\"{}\",\"{}\",{},\"{}\",{},{},{},{},{},{cm},{clo},{chi}",
                    row.level.as_deref().unwrap_or(""),
                    k.group,
                    k.key.as_deref().unwrap_or(""),
                    l.label,
                    l.n,
                    l.diverged,
                    l.mean,
                    l.lo,
                    l.hi
                );
            }
        }
    }
    s
}

/// Every row of panels on one error axis.
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Row],
    by: Option<&str>,
    band: Option<Band>,
) -> anyhow::Result<()> {
    let shown = &rows[..rows.len().min(MAX_ROWS)];
    let (lo, hi) = span(
        shown
            .iter()
            .flat_map(|r| {
                r.knobs
                    .iter()
                    .flat_map(|k| k.levels.iter().map(|l| (l.lo, l.hi)))
            })
            .chain(band.map(|(_, lo, hi)| (lo, hi))),
    );
    let columns = shown
        .iter()
        .map(|r| r.knobs.len())
        .max()
        .unwrap_or(1)
        .min(MAX_COLUMNS);
    for (row, strip) in shown.iter().zip(root.split_evenly((shown.len(), 1))) {
        for (k, (knob, area)) in row
            .knobs
            .iter()
            .zip(strip.split_evenly((1, columns.max(1))))
            .enumerate()
        {
            let title = match (by, &row.level) {
                (Some(by), Some(level)) => format!("{} · {by} = {level}", knob.group),
                _ => knob.group.clone(),
            };
            panel(
                &area,
                knob,
                &title,
                PALETTE[k % PALETTE.len()],
                band,
                lo..hi,
            )?;
        }
    }
    Ok(())
}

/// One group's panel: its points with their intervals, joined where the
/// knob is a number, over the control band, its default a dashed line.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    knob: &Knob,
    title: &str,
    colour: RGBColor,
    band: Option<Band>,
    errors: std::ops::Range<f64>,
) -> anyhow::Result<()> {
    let xs = knob
        .levels
        .iter()
        .map(|l| (l.x, l.x))
        .chain(knob.default.map(|d| (d, d)));
    let (x0, x1) = match knob.text || knob.key.is_none() {
        true => (-0.5, knob.levels.len() as f64 - 0.5),
        false => span(xs),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, errors)
        .map_err(plot_error)?;
    let labels: Vec<(f64, String)> = knob.levels.iter().map(|l| (l.x, l.label.clone())).collect();
    let (log, text) = (knob.log, knob.text || knob.key.is_none());
    let ticks = move |v: &f64| match (text, log) {
        (true, _) => labels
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
        .x_labels(if text { knob.levels.len().max(1) } else { 6 })
        .x_label_formatter(&ticks)
        .draw()
        .map_err(plot_error)?;
    if let Some((_, lo, hi)) = band {
        chart
            .draw_series([Rectangle::new(
                [(x0, lo), (x1, hi)],
                RGBColor(200, 200, 200).mix(0.5).filled(),
            )])
            .map_err(plot_error)?;
    }
    if let Some(d) = knob.default {
        let (y0, y1) = (chart.y_range().start, chart.y_range().end);
        chart
            .draw_series(DashedLineSeries::new(
                [(d, y0), (d, y1)],
                6,
                4,
                RGBColor(90, 90, 90).stroke_width(1),
            ))
            .map_err(plot_error)?;
    }
    if !text {
        chart
            .draw_series(LineSeries::new(
                knob.levels.iter().map(|l| (l.x, l.mean)),
                colour.stroke_width(2),
            ))
            .map_err(plot_error)?;
    }
    chart
        .draw_series(
            knob.levels
                .iter()
                .map(|l| ErrorBar::new_vertical(l.x, l.lo, l.mean, l.hi, colour.filled(), 8)),
        )
        .map_err(plot_error)?;
    Ok(())
}
