//! The paper's Figure 2: final error against each feedback factor (or each
//! of the first swept keys), a panel each, with the control group as a band.

use super::axis::{power_label, Axis};
use super::{
    axis_name, excluded, plot_error, point, span, swept, Chart, Point, ERROR_AXIS, FACTORS,
    MAX_LEVELS, MAX_PANELS,
};
use crate::analysis::stats::mean_sem;
use crate::analysis::summary::{shortest, Summary};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write;

/// Final error against one key, the others pooled: a point per level or
/// bin (at the mean of its cells' values).
pub struct Panel {
    pub key: String,
    /// Each point's level as the data hold it, or its bin.
    pub levels: Vec<String>,
    pub points: Vec<Point>,
    /// Each cell's (value, mean) where the points are bins, drawn behind
    /// them so the bins hide no shape.
    pub cells: Vec<(f64, f64)>,
    pub binned: bool,
    pub log: bool,
}

/// Final error against each of the paper's factors (or, where the sweep
/// varies none, its first numeric keys), with the control group's mean ±
/// SEM as a band.
pub struct Factors {
    pub panels: Vec<Panel>,
    pub control: Option<(f64, f64)>,
    pub paper: bool,
    /// Diverged trials left out.
    pub diverged: usize,
}

impl Chart for Factors {
    fn name(&self) -> &'static str {
        "figure2"
    }

    fn title(&self) -> String {
        let what = if self.paper {
            "feedback parameter"
        } else {
            "swept parameter"
        };
        let dots = if self.panels.iter().any(|p| p.binned) {
            "; dots: cells"
        } else {
            ""
        };
        let band = if self.control.is_some() {
            "; band: control"
        } else {
            ""
        };
        format!(
            "Final tracking error by {what} (mean ± SEM{band}{dots}{})",
            excluded(self.diverged)
        )
    }

    fn csv(&self) -> String {
        let mut s = String::new();
        let (cm, cs) = self.control.unwrap_or((f64::NAN, f64::NAN));
        // `level`: the level, or the mean value of the bin's cells.
        s += "factor,level,n,mean,sem,control_mean,control_sem,bin\n";
        for panel in &self.panels {
            for (p, level) in panel.points.iter().zip(&panel.levels) {
                let bin = if panel.binned { level.as_str() } else { "" };
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{cm},{cs},\"{bin}\"",
                    panel.key, p.x, p.n, p.mean, p.sem
                );
            }
        }
        s
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw_factors(root, &self.panels, &self.control)
    }
}

/// Figure 2: a panel per factor, on one error axis.
fn draw_factors<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
    control: &Option<(f64, f64)>,
) -> anyhow::Result<()> {
    let all = panels.iter().flat_map(|p| &p.points);
    // The cells' dots widen the axis to their 2nd–98th percentiles,
    // so a few outliers do not flatten the points.
    let mut dots: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.cells.iter().map(|c| c.1))
        .collect();
    dots.sort_by(f64::total_cmp);
    let cut = dots.len() / 50;
    let within = dots
        .get(cut)
        .zip(dots.len().checked_sub(cut + 1).and_then(|i| dots.get(i)))
        .map(|(&a, &b)| (a, b));
    let (lo, hi) = span(
        all.map(|p| (p.mean - p.sem, p.mean + p.sem))
            .chain(control.map(|(m, s)| (m - s, m + s)))
            .chain(within),
    );
    for (panel, area) in panels.iter().zip(root.split_evenly((1, panels.len()))) {
        draw_panel(&area, panel, *control, lo..hi)?;
    }
    Ok(())
}

/// One panel of Figure 2: the points joined, each with its SEM, the cells
/// as dots behind binned points, and the control band across.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    control: Option<(f64, f64)>,
    errors: std::ops::Range<f64>,
) -> anyhow::Result<()> {
    let at = |x: f64| if panel.log { x.log10() } else { x };
    let xs = panel
        .points
        .iter()
        .map(|p| p.x)
        .chain(panel.cells.iter().map(|c| c.0));
    let (x0, x1) = span(xs.map(|x| (at(x), at(x))));
    // A key that cannot be negative gets no negative axis.
    let x0 = if !panel.log && panel.points.iter().all(|p| p.x >= 0.0) {
        x0.max(0.0)
    } else {
        x0
    };
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, errors.clone())
        .map_err(plot_error)?;
    let log = panel.log;
    let ticks = move |v: &f64| {
        if log {
            power_label(*v)
        } else {
            shortest(&[*v]).remove(0)
        }
    };
    let scale = if log { " (log scale)" } else { "" };
    chart
        .configure_mesh()
        .x_desc(format!("{}{scale}", axis_name(&panel.key)))
        .y_desc(ERROR_AXIS)
        .x_label_formatter(&ticks)
        .draw()
        .map_err(plot_error)?;
    if let Some((m, s)) = control {
        let band = [(x0, m - s), (x1, m + s)];
        chart
            .draw_series([Rectangle::new(
                band,
                RGBColor(200, 200, 200).mix(0.5).filled(),
            )])
            .map_err(plot_error)?;
    }
    chart
        .draw_series(
            panel
                .cells
                .iter()
                .filter(|c| errors.contains(&c.1))
                .map(|&(x, m)| {
                    Circle::new((at(x), m), 2, RGBColor(120, 120, 120).mix(0.35).filled())
                }),
        )
        .map_err(plot_error)?;
    chart
        .draw_series(panel.points.iter().map(|p| {
            ErrorBar::new_vertical(
                at(p.x),
                p.mean - p.sem,
                p.mean,
                p.mean + p.sem,
                BLUE.filled(),
                8,
            )
        }))
        .map_err(plot_error)?;
    chart
        .draw_series(LineSeries::new(
            panel.points.iter().map(|p| (at(p.x), p.mean)),
            &BLUE,
        ))
        .map_err(plot_error)?;
    Ok(())
}

/// The paper's Figure 2 over its factors where the sweep varies one, else
/// the same over the sweep's first numeric keys; `None` if it varies none.
pub fn factors(summary: &Summary, bins: usize) -> anyhow::Result<Option<Factors>> {
    let paper = FACTORS
        .iter()
        .any(|f| summary.varying.iter().any(|v| v == f));
    let keys: Vec<String> = if paper {
        summary
            .varying
            .iter()
            .filter(|v| FACTORS.contains(&v.as_str()))
            .cloned()
            .collect()
    } else {
        swept(summary)
    };
    let mut panels = Vec::new();
    for key in &keys {
        let axis = Axis::of(summary, "--by", key, MAX_LEVELS, bins)?;
        let mut errors = vec![Vec::new(); axis.len()];
        let mut values = vec![Vec::new(); axis.len()];
        let mut cells = Vec::new();
        for c in summary.cells.iter().filter(|c| !c.control) {
            let (Some(k), Some(v)) = (axis.of_cell(c), axis.value(c)) else {
                continue;
            };
            errors[k].extend(&c.errors);
            values[k].push(v);
            if let (true, Some(m)) = (axis.binned(), c.mean) {
                cells.push((v, m));
            }
        }
        let (mut levels, mut points) = (Vec::new(), Vec::new());
        for k in 0..axis.len() {
            let x = match axis.binned() {
                true => mean_sem(&values[k]).0,
                false => axis.level(k).parse().ok(),
            };
            if let Some(p) = x.and_then(|x| point(x, &errors[k])) {
                levels.push(axis.level(k).to_string());
                points.push(p);
            }
        }
        if !points.is_empty() {
            panels.push(Panel {
                key: key.clone(),
                levels,
                points,
                cells,
                binned: axis.binned(),
                log: axis.log,
            });
        }
        if !paper && panels.len() == MAX_PANELS {
            break;
        }
    }
    if panels.is_empty() {
        return Ok(None);
    }
    let control = summary.control();
    let control = point(0.0, &control).map(|p| (p.mean, p.sem));
    Ok(Some(Factors {
        panels,
        control,
        paper,
        diverged: summary.cells.iter().map(|c| c.diverged).sum(),
    }))
}
