//! The paper's Figure 2: final error against each feedback factor a group
//! sweeps at one rule, a panel each, with the control group as a band.

use super::axis::Axis;
use super::{
    axis_name, excluded, plot_error, point, span, Chart, Lost, Point, ERROR_AXIS, FACTORS,
    MAX_LEVELS,
};
use crate::analysis::stats::mean_sem;
use crate::analysis::summary::{shortest, CellSummary, Summary};
use crate::model::params::SPECS;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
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

/// Final error against each of the paper's factors its groups sweep, with
/// the control group's mean ± SEM as a band.
pub struct Factors {
    pub panels: Vec<Panel>,
    pub control: Option<(f64, f64)>,
    /// The groups drawn, where others are left out, and what a reader
    /// should know of those of another rule.
    pub only: Option<String>,
    pub notes: Vec<String>,
    /// Diverged trials left out.
    pub lost: Lost,
}

impl Chart for Factors {
    fn name(&self) -> &'static str {
        "figure2"
    }

    fn title(&self) -> String {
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
            "Final tracking error by feedback parameter{} (mean ± SEM{band}{dots}{})",
            self.only
                .as_ref()
                .map_or(String::new(), |g| format!(", {g}")),
            excluded(self.lost)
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
    let scale = if panel.log { " (log scale)" } else { "" };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_desc(format!("{}{scale}", axis_name(&panel.key)))
        .y_desc(ERROR_AXIS)
        .draw()
        .map_err(plot_error)?;
    let values: Vec<f64> = panel.points.iter().map(|p| p.x).collect();
    let places = values.iter().map(|&x| (at(x), errors.start));
    value_ticks(area, &chart, places.zip(shortest(&values)))?;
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

/// A tick and its label below the x axis at each point's value: one per
/// point, in the fewest digits that tell the points apart (the axis's own
/// ticks would label a narrow range's ten ticks alike).
fn value_ticks<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ticks: impl Iterator<Item = ((f64, f64), String)>,
) -> anyhow::Result<()> {
    let (bx, by) = area.get_base_pixel();
    let font = ("sans-serif", 12)
        .into_font()
        .into_text_style(area)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (at, label) in ticks {
        let (x, y) = chart.backend_coord(&at);
        let (x, y) = (x - bx, y - by);
        area.draw(&PathElement::new([(x, y), (x, y + 5)], BLACK))
            .map_err(plot_error)?;
        area.draw(&Text::new(label, (x, y + 8), font.clone()))
            .map_err(plot_error)?;
    }
    Ok(())
}

/// The paper's Figure 2 over its factors, from the groups that sweep one
/// of them (outside their tuned keys) at one rule: those of the first such
/// group's rule, the others left out. `None`, with why, where no group
/// does (a sweep of other keys, or of several rules in one group): pooling
/// rules, or cells at one value of a factor, would draw what no group ran.
pub fn factors(summary: &Summary, bins: usize) -> anyhow::Result<Result<Factors, String>> {
    let (groups, keys, notes) = match paper_groups(summary) {
        Ok(chosen) => chosen,
        Err(why) => return Ok(Err(why)),
    };
    let mut panels = Vec::new();
    for key in &keys {
        let axis = Axis::of(summary, "--by", key, MAX_LEVELS, bins)?;
        let mut errors = vec![Vec::new(); axis.len()];
        let mut values = vec![Vec::new(); axis.len()];
        let mut cells = Vec::new();
        for c in summary.cells.iter().filter(|c| groups.contains(&c.group)) {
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
    }
    let control = summary.control();
    let control = point(0.0, &control).map(|p| (p.mean, p.sem));
    let drawn = summary
        .cells
        .iter()
        .filter(|c| c.control || groups.contains(&c.group));
    let lost = Lost::of(drawn);
    Ok(Ok(Factors {
        panels,
        control,
        only: super::only(summary, &groups),
        notes,
        lost,
    }))
}

/// What Figure 2 draws: groups, the factors they sweep, and notes of the
/// groups it leaves out.
type Chosen = (Vec<String>, Vec<String>, Vec<String>);

/// The groups Figure 2 draws and the factors they sweep, and a note of the
/// groups it leaves out; or why it draws none.
fn paper_groups(summary: &Summary) -> Result<Chosen, String> {
    let mut chosen: Vec<(String, String, Vec<String>)> = Vec::new();
    for g in &summary.groups {
        let cells: Vec<&CellSummary> = summary
            .cells
            .iter()
            .filter(|c| c.group == g.name && !c.control)
            .collect();
        let Some(first) = cells.first() else { continue };
        let tuned: Vec<&str> = g.chosen_keys();
        let varies = |key: &str| {
            let i = SPECS
                .iter()
                .position(|s| s.name == key)
                .expect("a parameter");
            cells.iter().any(|c| c.values[i] != first.values[i])
        };
        let factors: Vec<String> = FACTORS
            .iter()
            .filter(|f| !tuned.iter().any(|t| t == *f) && varies(f))
            .map(|f| f.to_string())
            .collect();
        if let (false, Some(rule)) = (factors.is_empty(), super::rule_of(summary, &g.name)) {
            chosen.push((g.name.clone(), rule, factors));
        }
    }
    let Some((_, rule, _)) = chosen.first().cloned() else {
        return Err(format!(
            "figure2 (the paper's Figure 2) is not drawn: no group sweeps {} or {} at one rule; the heatmap and the curves show this sweep's keys",
            FACTORS[..FACTORS.len() - 1].join(", "),
            FACTORS[FACTORS.len() - 1]
        ));
    };
    let (same, other): (Vec<_>, Vec<_>) = chosen.into_iter().partition(|c| c.1 == rule);
    let keys: Vec<String> = FACTORS
        .iter()
        .filter(|f| same.iter().any(|c| c.2.iter().any(|k| k == *f)))
        .map(|f| f.to_string())
        .collect();
    let notes = match other.is_empty() {
        true => Vec::new(),
        false => vec![format!(
            "figure2 draws the groups of rule {rule} ({}) and leaves out {}, of another rule: their cells would pool two rules",
            same.iter().map(|c| format!("`{}`", c.0)).collect::<Vec<_>>().join(", "),
            other.iter().map(|c| format!("`{}` ({})", c.0, c.1)).collect::<Vec<_>>().join(", ")
        )],
    };
    Ok((same.into_iter().map(|c| c.0).collect(), keys, notes))
}
