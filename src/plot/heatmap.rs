//! Mean final error over two keys, the others pooled, in viridis with its
//! colour bar.

use super::axis::Axis;
use super::{
    axis_name, excluded, plot_error, point, span, Chart, Lost, Point, LEGEND_WIDTH, MAX_LEVELS,
};
use crate::analysis::summary::{CellSummary, Summary};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeMap;
use std::fmt::Write;

/// One heatmap axis: each level as the data hold it, and as labelled.
pub struct Levels {
    pub key: String,
    pub data: Vec<String>,
    pub labels: Vec<String>,
}

/// Mean final error over two parameters, the rest pooled.
pub struct Heatmap {
    pub x: Levels,
    pub y: Levels,
    pub cells: BTreeMap<(usize, usize), Point>,
    pub lost: Lost,
    /// The groups drawn, where others are left out, and what a reader
    /// should know of those of another rule.
    pub only: Option<String>,
    pub notes: Vec<String>,
}

impl Chart for Heatmap {
    fn name(&self) -> &'static str {
        "heatmap"
    }

    fn title(&self) -> String {
        let (x, y) = (&self.x.key, &self.y.key);
        let (lo, hi) = self
            .cells
            .values()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p.mean), h.max(p.mean))
            });
        let only = self
            .only
            .as_ref()
            .map_or(String::new(), |g| format!(", {g}"));
        format!(
            "Mean final tracking error over {x} × {y}{only} (purple {lo:.3} → yellow {hi:.3} rad{})",
            excluded(self.lost)
        )
    }

    fn csv(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{},{},n,mean,sem", self.x.key, self.y.key);
        for (&(i, j), p) in &self.cells {
            let _ = writeln!(
                s,
                "\"{}\",\"{}\",{},{},{}",
                self.x.data[i], self.y.data[j], p.n, p.mean, p.sem
            );
        }
        s
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw_heatmap(root, &self.x, &self.y, &self.cells)
    }
}

/// The heatmap over two keys, with its colour bar.
fn draw_heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x: &Levels,
    y: &Levels,
    cells: &BTreeMap<(usize, usize), Point>,
) -> anyhow::Result<()> {
    let (lo, hi) = span(cells.values().map(|p| (p.mean, p.mean)));
    let (plot, bar) = root.split_horizontally(root.dim_in_pixel().0 - LEGEND_WIDTH / 2);
    colour_bar(&bar, lo, hi)?;
    let mut chart = ChartBuilder::on(&plot)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(100)
        // A segmented range 0..n has n + 1 segments.
        .build_cartesian_2d(
            (0..x.data.len().saturating_sub(1)).into_segmented(),
            (0..y.data.len().saturating_sub(1)).into_segmented(),
        )
        .map_err(plot_error)?;
    let label = |levels: &Levels, v: &SegmentValue<usize>| match v {
        SegmentValue::CenterOf(i) => levels.labels.get(*i).cloned().unwrap_or_default(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(axis_name(&x.key))
        .y_desc(axis_name(&y.key))
        .x_labels(x.data.len())
        .y_labels(y.data.len())
        .x_label_formatter(&|v| label(x, v))
        .y_label_formatter(&|v| label(y, v))
        .draw()
        .map_err(plot_error)?;
    chart
        .draw_series(cells.iter().map(|(&(i, j), p)| {
            let t = if hi > lo {
                (p.mean - lo) / (hi - lo)
            } else {
                0.5
            };
            Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ],
                ViridisRGB::get_color(t).filled(),
            )
        }))
        .map_err(plot_error)?;
    // Each cell's value where there is room; a dense grid's are in the CSV.
    let room = x.data.len() <= 8 && y.data.len() <= 12;
    chart
        .draw_series(cells.iter().filter(|_| room).map(|(&(i, j), p)| {
            let style = ("sans-serif", 16)
                .into_font()
                .color(&WHITE)
                .pos(Pos::new(HPos::Center, VPos::Center));
            Text::new(
                format!("{:.4} (n = {})", p.mean, p.n),
                (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                style,
            )
        }))
        .map_err(plot_error)?;
    Ok(())
}

/// A vertical colour bar from `lo` (bottom) to `hi` (top) in the heatmap's
/// viridis scale, labelled at its ends and middle, rad.
pub(super) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
) -> anyhow::Result<()> {
    let (_, height) = area.dim_in_pixel();
    let (top, bottom) = (20i32, height as i32 - 60);
    let steps = 100;
    for k in 0..steps {
        let t = f64::from(k) / f64::from(steps - 1);
        let y = bottom - (f64::from(bottom - top) * t) as i32;
        let h = (f64::from(bottom - top) / f64::from(steps)).ceil() as i32 + 1;
        area.draw(&Rectangle::new(
            [(10, y - h), (34, y)],
            ViridisRGB::get_color(t).filled(),
        ))
        .map_err(plot_error)?;
    }
    for t in [0.0, 0.5, 1.0] {
        let y = bottom - (f64::from(bottom - top) * t) as i32;
        let value = lo + (hi - lo) * t;
        area.draw(&Text::new(
            format!("{value:.3}"),
            (40, y - 7),
            ("sans-serif", 13).into_font(),
        ))
        .map_err(plot_error)?;
    }
    area.draw(&Text::new(
        "rad",
        (10, bottom + 12),
        ("sans-serif", 13).into_font(),
    ))
    .map_err(plot_error)?;
    Ok(())
}

/// Mean final error over keys `x` and `y` (each its levels, or its bins
/// beyond `MAX_LEVELS`), the other parameters pooled.
pub fn heatmap(summary: &Summary, x: &str, y: &str, bins: usize) -> anyhow::Result<Heatmap> {
    let ax = Axis::of(summary, "--x", x, MAX_LEVELS, bins)?;
    let ay = Axis::of(summary, "--y", y, MAX_LEVELS, bins)?;
    // The groups that sweep both keys, where any does: a group at one value
    // of a key would be pooled into its row or column.
    let both: Vec<String> = super::inside(summary)
        .into_iter()
        .filter(|(_, keys)| keys.iter().any(|k| k == x) && keys.iter().any(|k| k == y))
        .map(|(g, _)| g)
        .collect();
    // Of those, the groups of the first one's rule: two rules pooled in a
    // cell would be a mean that no group ran.
    let rule = |g: &str| super::rule_of(summary, g);
    let first = both.first().map(|g| rule(g));
    let (both, other): (Vec<String>, Vec<String>) =
        both.into_iter().partition(|g| Some(rule(g)) == first);
    let notes = match (first.flatten(), other.is_empty()) {
        (Some(r), false) => vec![format!(
            "the heatmap draws the groups of rule {r} ({}) and leaves out {}, of another rule",
            crate::output::quoted(&both),
            crate::output::quoted(&other)
        )],
        _ => Vec::new(),
    };
    let drawn = |c: &&CellSummary| !c.control && (both.is_empty() || both.contains(&c.group));
    let mut pooled: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for c in summary.cells.iter().filter(drawn) {
        if let (Some(i), Some(j)) = (ax.of_cell(c), ay.of_cell(c)) {
            pooled.entry((i, j)).or_default().extend(&c.errors);
        }
    }
    let cells = pooled
        .into_iter()
        .filter_map(|(ij, e)| Some((ij, point(0.0, &e)?)))
        .collect();
    let levels = |a: &Axis| Levels {
        key: a.key.clone(),
        data: (0..a.len()).map(|k| a.level(k).to_string()).collect(),
        labels: a.labels.clone(),
    };
    Ok(Heatmap {
        x: levels(&ax),
        y: levels(&ay),
        cells,
        lost: Lost::of(summary.cells.iter().filter(drawn)),
        only: super::only(summary, &both),
        notes,
    })
}
