//! The tuning figure: for each tuned group, one line per condition of the
//! best objective found at each rung against the trial-steps spent by then
//! (an expected-validation-performance curve in the sense of Dodge et al.,
//! EMNLP 2019, for successive halving), and at its end the winner on its
//! fresh trials, mean ± SEM: how far the search's own estimate was optimistic.

use super::{plot_error, span, Chart, PALETTE};
use crate::analysis::search::Search;
use crate::analysis::summary::{shown_values, Summary};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write;

/// One tuned group's panel: each condition's line and its winner afresh.
#[derive(Clone, Debug)]
pub struct Panel {
    pub group: String,
    /// The keys the legend's values are of.
    pub keys: Vec<String>,
    pub objective: &'static str,
    pub lines: Vec<Line>,
}

#[derive(Clone, Debug)]
pub struct Line {
    /// The condition, as `key=value` of its keys.
    pub condition: String,
    /// Its values of those keys, as the legend names it.
    pub label: String,
    /// (trial-steps spent, best objective) at each rung.
    pub rungs: Vec<(f64, f64)>,
    /// The winner's fresh trials: (n, mean, SEM) of their final error.
    pub fresh: Option<(usize, f64, f64)>,
}

/// The panels of `summary`'s searches, one per tuned group, `None` where
/// nothing was tuned.
pub fn panels(summary: &Summary) -> Option<Vec<Panel>> {
    let mut panels: Vec<Panel> = Vec::new();
    for s in &summary.searches {
        let fresh = s
            .winner
            .and_then(|key| summary.cells.iter().find(|c| c.cell == key))
            .and_then(|c| Some((c.n, c.mean?, c.sem.unwrap_or(0.0))));
        let line = line(s, fresh);
        match panels.iter_mut().find(|p| p.group == s.group) {
            Some(p) => p.lines.push(line),
            None => panels.push(Panel {
                group: s.group.clone(),
                keys: s.keys.iter().map(|k| k.0.clone()).collect(),
                objective: s.objective,
                lines: vec![line],
            }),
        }
    }
    for p in &mut panels {
        let searches = summary.searches.iter().filter(|s| s.group == p.group);
        for (line, values) in p.lines.iter_mut().zip(shown(searches.collect())) {
            line.label = values;
        }
    }
    (!panels.is_empty()).then_some(panels)
}

/// Each search's values of its keys, joined, each key's in the fewest
/// digits that tell its values apart: a legend's label, whole at any
/// number of keys.
fn shown(searches: Vec<&Search>) -> Vec<String> {
    let keys = searches.first().map_or(0, |s| s.keys.len());
    let columns: Vec<Vec<String>> = (0..keys)
        .map(|k| {
            let raw: Vec<&str> = searches.iter().map(|s| s.keys[k].1.as_str()).collect();
            shown_values(&raw)
        })
        .collect();
    (0..searches.len())
        .map(|i| {
            columns
                .iter()
                .map(|c| c[i].as_str())
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect()
}

fn line(s: &Search, fresh: Option<(usize, f64, f64)>) -> Line {
    Line {
        condition: s.condition.clone(),
        label: s.condition.clone(),
        rungs: s.rungs.iter().map(|&(x, y)| (x as f64, y)).collect(),
        fresh,
    }
}

/// Each tuned group's search, a line per condition, and its winners afresh.
pub struct Tuning {
    pub panels: Vec<Panel>,
}

impl Chart for Tuning {
    fn name(&self) -> &'static str {
        "tuning"
    }

    fn size(&self) -> (u32, u32) {
        size(&self.panels)
    }

    fn title(&self) -> String {
        "Each condition's best objective at each rung (dot: its winner on fresh trials, mean ± SEM)"
            .into()
    }

    fn csv(&self) -> String {
        csv(&self.panels)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw(root, &self.panels)
    }
}

fn csv(panels: &[Panel]) -> String {
    let mut s =
        String::from("group,condition,trial_steps,best_objective,fresh_n,fresh_mean,fresh_sem\n");
    for p in panels {
        for l in &p.lines {
            let (n, m, e) = l.fresh.map_or(
                (String::new(), String::new(), String::new()),
                |(n, m, e)| (n.to_string(), m.to_string(), e.to_string()),
            );
            for &(x, y) in &l.rungs {
                let _ = writeln!(s, "\"{}\",\"{}\",{x},{y},{n},{m},{e}", p.group, l.condition);
            }
        }
    }
    s
}

/// The figure's width and height: a panel of 600 pixels per group.
fn size(panels: &[Panel]) -> (u32, u32) {
    ((600 * panels.len() as u32).max(1200), 480)
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, panels: &[Panel]) -> anyhow::Result<()> {
    let areas = root.split_evenly((1, panels.len()));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> anyhow::Result<()> {
    let x1 = panel
        .lines
        .iter()
        .flat_map(|l| l.rungs.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let ys = panel.lines.iter().flat_map(|l| {
        l.rungs
            .iter()
            .map(|p| (p.1, p.1))
            .chain(l.fresh.map(|(_, m, e)| (m - e, m + e)))
    });
    let (lo, hi) = span(ys);
    // The winner's dot stands a little right of the last rung.
    let right = x1 * 1.15;
    let mut chart = ChartBuilder::on(area)
        .caption(caption(panel), ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..right, lo..hi)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("trial-steps spent by the condition")
        .y_desc(format!("best {}", panel.objective))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(plot_error)?;
    for (k, line) in panel.lines.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                line.rungs.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(plot_error)?
            .label(line.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(3)));
        chart
            .draw_series(
                line.rungs
                    .iter()
                    .map(|&p| Circle::new(p, 3, color.filled())),
            )
            .map_err(plot_error)?;
        if let Some((_, mean, sem)) = line.fresh {
            let x = x1 * (1.05 + 0.08 * k as f64 / panel.lines.len().max(1) as f64);
            chart
                .draw_series([PathElement::new(
                    [(x, mean - sem), (x, mean + sem)],
                    color.stroke_width(2),
                )])
                .map_err(plot_error)?;
            chart
                .draw_series([Circle::new((x, mean), 5, color.filled())])
                .map_err(plot_error)?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 11))
        .draw()
        .map_err(plot_error)?;
    Ok(())
}

/// A panel's caption: its group, and the keys its legend's values are of.
fn caption(panel: &Panel) -> String {
    match panel.keys.is_empty() {
        true => panel.group.clone(),
        false => format!("{} (legend: {})", panel.group, panel.keys.join(", ")),
    }
}
