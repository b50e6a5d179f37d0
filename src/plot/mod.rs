//! `hfsweep plot`: the paper's Figure 2, learning curves, a heatmap, the
//! importance of each swept key of a results directory and, with
//! `--compare`, the study figure of each group against its own knob, each
//! as PNG and SVG with its numbers as CSV beside it. A figure that leaves
//! diverged trials out says how many.

mod axis;
mod compare;
mod tuning;

use crate::output::importance::{importance, Share};
use crate::output::stats::mean_sem;
use crate::output::summary::{shortest, Summary, BINS};
use crate::output::{column, CURVES};
use anyhow::Context;
use arrow_array::{Float32Array, RecordBatch, UInt32Array, UInt64Array};
pub(crate) use axis::log_scale;
use axis::{power_label, Axis};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// The feedback factors of the paper's Figure 2, in its order.
pub const FACTORS: [&str; 3] = ["p_feedback", "p_correct", "smear"];

const SIZE: (u32, u32) = (1200, 440);
const ERROR_AXIS: &str = "final tracking error (rad)";
/// Curves drawn one per cell up to this many cells; beyond, one per level
/// (or bin) of the first swept parameter (or `--by`).
const MAX_SERIES: usize = 10;
/// Figure 2 and the heatmap show a key's levels up to this many; beyond, its
/// quantile bins (the curves bin beyond `--bins`, to stay within ten series).
const MAX_LEVELS: usize = 16;
/// Figure 2's panels for a sweep that varies none of the paper's factors.
const MAX_PANELS: usize = 4;
/// The most curves a legend names (the rest are in the CSV).
const MAX_LEGEND: usize = 18;
/// Ten colours that stay distinct side by side (Tableau 10); a figure of
/// more series repeats them, which its legend says.
const PALETTE: [RGBColor; 10] = [
    RGBColor(78, 121, 167),
    RGBColor(242, 142, 43),
    RGBColor(225, 87, 89),
    RGBColor(118, 183, 178),
    RGBColor(89, 161, 79),
    RGBColor(237, 201, 72),
    RGBColor(176, 122, 161),
    RGBColor(255, 157, 167),
    RGBColor(156, 117, 95),
    RGBColor(186, 176, 172),
];
/// The strip right of a chart for its legend or colour bar, pixels.
const LEGEND_WIDTH: u32 = 280;
/// The most effects the importance figure draws (the largest; all are in its CSV).
const MAX_EFFECTS: usize = 30;

/// Which figures to draw.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// Learning curves per level of this key instead of per cell.
    pub by: Option<String>,
    /// The heatmap's axes [default: the first two varying parameters].
    pub x: Option<String>,
    pub y: Option<String>,
    /// Quantile bins for a key with too many levels to show [default: 8].
    pub bins: Option<usize>,
    /// The study figure too: each group against its own knob, a row of
    /// panels per level of `by`.
    pub compare: bool,
}

/// A mean with its standard error, over `n` trials.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub x: f64,
    pub mean: f64,
    pub sem: f64,
    pub n: usize,
}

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

/// One heatmap axis: each level as the data hold it, and as labelled.
pub struct Levels {
    pub key: String,
    pub data: Vec<String>,
    pub labels: Vec<String>,
}

/// One figure's numbers; `draw` paints them on any backend.
pub enum Figure {
    /// Final error against each of the paper's factors (or, where the sweep
    /// varies none, its first numeric keys), with the control group's
    /// mean ± SEM as a band.
    Factors {
        panels: Vec<Panel>,
        control: Option<(f64, f64)>,
        paper: bool,
        /// Diverged trials left out.
        diverged: usize,
    },
    /// Tracking error per bin (x = the bin's last step), one series each; a
    /// diverged trial drawn up to the bin before the one it diverged in.
    Curves {
        series: Vec<(String, Vec<Point>)>,
        diverged: usize,
    },
    /// Mean final error over two parameters, the rest pooled.
    Heatmap {
        x: Levels,
        y: Levels,
        cells: BTreeMap<(usize, usize), Point>,
        diverged: usize,
    },
    /// Each group's shares of the variance of the final error, largest first.
    Importance { shares: Vec<Share>, diverged: usize },
    /// Each group's final error against its own knob, a row per level of `by`.
    Compare {
        by: Option<String>,
        rows: Vec<compare::Row>,
        control: Option<compare::Band>,
        diverged: usize,
    },
    /// Each tuned group's search, a line per condition, and its winners afresh.
    Tuning { panels: Vec<tuning::Panel> },
}

impl Figure {
    pub fn name(&self) -> &'static str {
        match self {
            Figure::Factors { .. } => "figure2",
            Figure::Curves { .. } => "curves",
            Figure::Heatmap { .. } => "heatmap",
            Figure::Importance { .. } => "importance",
            Figure::Compare { .. } => "compare",
            Figure::Tuning { .. } => "tuning",
        }
    }

    /// Width and height in pixels: one row per effect for the importance bars.
    fn size(&self) -> (u32, u32) {
        match self {
            Figure::Importance { shares, .. } => {
                (SIZE.0, 110 + 24 * shares.len().min(MAX_EFFECTS) as u32)
            }
            Figure::Compare { rows, .. } => compare::size(rows),
            Figure::Tuning { panels } => tuning::size(panels),
            _ => SIZE,
        }
    }

    pub fn title(&self) -> String {
        match self {
            Figure::Factors {
                paper,
                panels,
                control,
                diverged,
            } => {
                let what = if *paper {
                    "feedback parameter"
                } else {
                    "swept parameter"
                };
                let dots = if panels.iter().any(|p| p.binned) {
                    "; dots: cells"
                } else {
                    ""
                };
                let band = if control.is_some() {
                    "; band: control"
                } else {
                    ""
                };
                format!(
                    "Final tracking error by {what} (mean ± SEM{band}{dots}{})",
                    excluded(*diverged)
                )
            }
            Figure::Curves { diverged, .. } => {
                let stopped = match diverged {
                    0 => String::new(),
                    n => format!(
                        "; {} drawn to the bin before they diverged",
                        crate::output::plural(*n, "diverged trial")
                    ),
                };
                format!("Learning curves: tracking error per bin (mean ± SEM{stopped})")
            }
            Figure::Heatmap {
                x,
                y,
                cells,
                diverged,
            } => {
                let (x, y) = (&x.key, &y.key);
                let (lo, hi) = cells
                    .values()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                        (l.min(p.mean), h.max(p.mean))
                    });
                format!(
                    "Mean final tracking error over {x} × {y} (purple {lo:.3} → yellow {hi:.3} rad{})",
                    excluded(*diverged)
                )
            }
            Figure::Importance { diverged, .. } => format!(
                "Share of the variance of the final error (± bootstrap SD; tick: noise alone{})",
                excluded(*diverged)
            ),
            Figure::Compare {
                control, diverged, ..
            } => {
                let band = match control {
                    Some(_) => "; band: control",
                    None => "",
                };
                format!(
                    "Each group against its own knob (mean, 95 % interval{band}; dashed: default){}",
                    excluded(*diverged)
                )
            }
            Figure::Tuning { .. } => tuning::title(),
        }
    }

    /// The plotted numbers, one row per point.
    pub fn csv(&self) -> String {
        let mut s = String::new();
        match self {
            Figure::Factors {
                panels, control, ..
            } => {
                let (cm, cs) = control.unwrap_or((f64::NAN, f64::NAN));
                // `level`: the level, or the mean value of the bin's cells.
                s += "factor,level,n,mean,sem,control_mean,control_sem,bin\n";
                for panel in panels {
                    for (p, level) in panel.points.iter().zip(&panel.levels) {
                        let bin = if panel.binned { level.as_str() } else { "" };
                        let _ = writeln!(
                            s,
                            "{},{},{},{},{},{cm},{cs},\"{bin}\"",
                            panel.key, p.x, p.n, p.mean, p.sem
                        );
                    }
                }
            }
            Figure::Curves { series, .. } => {
                s += "series,step_end,n,mean,sem\n";
                for (name, points) in series {
                    for p in points {
                        let _ = writeln!(s, "\"{name}\",{},{},{},{}", p.x, p.n, p.mean, p.sem);
                    }
                }
            }
            Figure::Heatmap { x, y, cells, .. } => {
                let _ = writeln!(s, "{},{},n,mean,sem", x.key, y.key);
                for (&(i, j), p) in cells {
                    let _ = writeln!(
                        s,
                        "\"{}\",\"{}\",{},{},{}",
                        x.data[i], y.data[j], p.n, p.mean, p.sem
                    );
                }
            }
            Figure::Importance { shares, .. } => s += &crate::output::importance::csv(shares),
            Figure::Compare {
                by, rows, control, ..
            } => s += &compare::csv(rows, by.as_deref(), *control),
            Figure::Tuning { panels } => s += &tuning::csv(panels),
        }
        s
    }

    pub fn svg(&self) -> anyhow::Result<String> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size()).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(plot_error)?;
        }
        Ok(svg)
    }

    pub fn png(&self, path: &Path) -> anyhow::Result<()> {
        let root = BitMapBackend::new(path, self.size()).into_drawing_area();
        self.draw(&root)?;
        root.present().map_err(plot_error)?;
        Ok(())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        register_font();
        root.fill(&WHITE).map_err(plot_error)?;
        let root = root
            .titled(&self.title(), ("sans-serif", 22))
            .map_err(plot_error)?;
        match self {
            Figure::Factors {
                panels, control, ..
            } => draw_factors(&root, panels, control)?,
            Figure::Curves { series, .. } => draw_curves(&root, series)?,
            Figure::Heatmap { x, y, cells, .. } => draw_heatmap(&root, x, y, cells)?,
            Figure::Importance { shares, .. } => draw_importance(&root, shares)?,
            Figure::Compare {
                by, rows, control, ..
            } => compare::draw(&root, rows, by.as_deref(), *control)?,
            Figure::Tuning { panels } => tuning::draw(&root, panels)?,
        }
        Ok(())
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

/// The learning curves, with their legend beside them.
fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[(String, Vec<Point>)],
) -> anyhow::Result<()> {
    let all = series.iter().flat_map(|(_, p)| p);
    let x1 = all.clone().map(|p| p.x).fold(1.0, f64::max);
    let (lo, hi) = span(all.map(|p| (p.mean - p.sem, p.mean + p.sem)));
    // The legend right of the data, never over it.
    let (plot, legend) = root.split_horizontally(root.dim_in_pixel().0 - LEGEND_WIDTH);
    let mut chart = ChartBuilder::on(&plot)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x1, lo.max(0.0)..hi)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| format!("{v:.0}"))
        .x_desc("step")
        .y_desc("tracking error (rad)")
        .draw()
        .map_err(plot_error)?;
    for (k, (_, points)) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.x, p.mean + p.sem))
            .chain(points.iter().rev().map(|p| (p.x, p.mean - p.sem)))
            .collect();
        chart
            .draw_series([Polygon::new(band, color.mix(0.15).filled())])
            .map_err(plot_error)?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.x, p.mean)),
                color.stroke_width(2),
            ))
            .map_err(plot_error)?;
    }
    for (k, (name, _)) in series.iter().take(MAX_LEGEND).enumerate() {
        let y = 30 + 20 * k as i32;
        let color = PALETTE[k % PALETTE.len()];
        legend
            .draw(&PathElement::new([(10, y), (34, y)], color.stroke_width(3)))
            .map_err(plot_error)?;
        legend
            .draw(&Text::new(
                short_name(name),
                (42, y - 7),
                ("sans-serif", 13).into_font(),
            ))
            .map_err(plot_error)?;
    }
    if series.len() > PALETTE.len() {
        let more = format!("{} series, colours repeat; all in curves.csv", series.len());
        let y = 30 + 20 * series.len().min(MAX_LEGEND) as i32;
        legend
            .draw(&Text::new(more, (10, y), ("sans-serif", 12).into_font()))
            .map_err(plot_error)?;
    }
    Ok(())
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

/// The variance shares as bars, with the noise marks.
fn draw_importance<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    shares: &[Share],
) -> anyhow::Result<()> {
    let shown = &shares[..shares.len().min(MAX_EFFECTS)];
    let hi = shown
        .iter()
        .map(|e| e.share + e.sd)
        .fold(0.01, f64::max)
        .min(1.0);
    let mut chart = ChartBuilder::on(root)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(330)
        .build_cartesian_2d(
            0.0..hi * 1.05,
            (0..shown.len().saturating_sub(1)).into_segmented(),
        )
        .map_err(plot_error)?;
    // The first effect on top: row i at segment n − 1 − i.
    let n = shown.len();
    let at = |i: usize| n - 1 - i;
    let label = |v: &SegmentValue<usize>| match v {
        SegmentValue::CenterOf(i) if *i < n => shown
            .get(at(*i))
            .map(|e| format!("{}: {}", e.group, e.effect))
            .unwrap_or_default(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("share of the variance of the final error")
        .x_label_formatter(&|v| format!("{:.0} %", 100.0 * v))
        .y_label_formatter(&label)
        .y_labels(shown.len())
        .draw()
        .map_err(plot_error)?;
    let colour = |e: &Share| match e.kind {
        "replicates" => RGBColor(190, 190, 190),
        "interaction" | "higher order" => RGBColor(230, 159, 0),
        _ => RGBColor(0, 114, 178),
    };
    chart
        .draw_series(shown.iter().enumerate().map(|(i, e)| {
            let mut bar = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(at(i))),
                    (e.share, SegmentValue::Exact(at(i) + 1)),
                ],
                colour(e).filled(),
            );
            bar.set_margin(4, 4, 0, 0);
            bar
        }))
        .map_err(plot_error)?;
    chart
        .draw_series(shown.iter().enumerate().map(|(i, e)| {
            ErrorBar::new_horizontal(
                SegmentValue::CenterOf(at(i)),
                (e.share - e.sd).max(0.0),
                e.share,
                e.share + e.sd,
                BLACK.stroke_width(1),
                6,
            )
        }))
        .map_err(plot_error)?;
    chart
        .draw_series(shown.iter().enumerate().filter_map(|(i, e)| {
            let x = e.noise?;
            Some(PathElement::new(
                [
                    (x, SegmentValue::Exact(at(i))),
                    (x, SegmentValue::Exact(at(i) + 1)),
                ],
                RED.stroke_width(2),
            ))
        }))
        .map_err(plot_error)?;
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

/// A vertical colour bar from `lo` (bottom) to `hi` (top) in the heatmap's
/// viridis scale, labelled at its ends and middle, rad.
fn colour_bar<DB: DrawingBackend>(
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

/// A series' name cut to fit the legend.
fn short_name(name: &str) -> String {
    const MAX: usize = 34;
    if name.chars().count() <= MAX {
        return name.to_string();
    }
    name.chars().take(MAX - 1).collect::<String>() + "…"
}

/// The importance of every key swept in a group, largest share first within
/// each group, the groups in the sweep's order; `None` when no group varies one.
pub fn importance_figure(summary: &Summary, bins: usize) -> Option<Figure> {
    let mut shares = importance(summary, bins).shares;
    if shares.is_empty() {
        return None;
    }
    let order: Vec<String> = shares.iter().map(|s| s.group.clone()).collect();
    let rank = |g: &str| order.iter().position(|o| o == g);
    shares.sort_by(|a, b| {
        rank(&a.group)
            .cmp(&rank(&b.group))
            .then(b.share.total_cmp(&a.share))
    });
    let diverged = summary.cells.iter().map(|c| c.diverged).sum();
    Some(Figure::Importance { shares, diverged })
}

/// An axis title for a parameter: the paper's name where it has one.
fn axis_name(key: &str) -> String {
    match key {
        "p_feedback" => "P(feedback), per step".into(),
        "p_correct" => "P(correct feedback)".into(),
        "smear" => "smear (share of H carried to the next step)".into(),
        other => other.into(),
    }
}

fn plot_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing a figure: {e:?}")
}

/// The smallest and largest of the intervals, padded, never empty.
fn span(intervals: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (lo, hi) = intervals
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (a, b)| {
            (l.min(a), h.max(b))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        // Both backends measure text with it; the PNG's pixels are drawn from it.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        );
    });
}

fn point(x: f64, errors: &[f64]) -> Option<Point> {
    let (Some(mean), sem) = mean_sem(errors) else {
        return None;
    };
    Some(Point {
        x,
        mean,
        sem: sem.unwrap_or(0.0),
        n: errors.len(),
    })
}

/// The paper's Figure 2 over its factors where the sweep varies one, else
/// the same over the sweep's first numeric keys; `None` if it varies none.
pub fn factors(summary: &Summary, bins: usize) -> anyhow::Result<Option<Figure>> {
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
    Ok(Some(Figure::Factors {
        panels,
        control,
        paper,
        diverged: summary.cells.iter().map(|c| c.diverged).sum(),
    }))
}

/// Each cell's name in a legend: its group where it varies nothing, else
/// its swept values, each key's in the fewest digits that tell them apart.
fn cell_names(summary: &Summary) -> HashMap<u64, String> {
    let shown = summary.shown();
    summary
        .cells
        .iter()
        .map(|c| {
            let name = match c.params.is_empty() {
                true => c.group.clone(),
                false => c
                    .params
                    .iter()
                    .map(|(k, v)| format!("{k}={}", shown[&(k.clone(), v.clone())]))
                    .collect::<Vec<_>>()
                    .join(" "),
            };
            (c.cell, name)
        })
        .collect()
}

/// Each series' name, and the series of each cell (by its key): a series
/// per cell, or per level (or bin) of `by` with the control group as one more.
fn series(
    summary: &Summary,
    by: Option<&str>,
    bins: usize,
) -> anyhow::Result<(Vec<String>, HashMap<u64, usize>)> {
    Ok(match by {
        Some(key) => {
            let axis = Axis::of(summary, "--by", key, bins, bins)?;
            let mut names: Vec<String> = (0..axis.len()).map(|k| axis.name(k)).collect();
            names.push("control".into());
            let of = summary
                .cells
                .iter()
                .filter_map(|c| match c.control {
                    true => Some((c.cell, axis.len())),
                    false => Some((c.cell, axis.of_cell(c)?)),
                })
                .collect();
            (names, of)
        }
        None => {
            let names = cell_names(summary);
            let cells = &summary.cells;
            let of = cells.iter().enumerate().map(|(k, c)| (c.cell, k)).collect();
            (cells.iter().map(|c| names[&c.cell].clone()).collect(), of)
        }
    })
}

/// Learning curves per cell, or per level (or bin) of `by` with the control
/// group as one more.
pub fn curves(
    curves: Vec<RecordBatch>,
    summary: &Summary,
    by: Option<&str>,
    bins: usize,
) -> anyhow::Result<Figure> {
    let (names, series_of) = series(summary, by, bins)?;
    let series_of_trial: HashMap<u64, usize> = summary
        .cells
        .iter()
        .filter_map(|c| Some((c, *series_of.get(&c.cell)?)))
        .flat_map(|(c, k)| c.trials.iter().map(move |&t| (t, k)))
        .collect();
    // series → step_end → the trials' tracking errors in that bin.
    let mut bins: Vec<BTreeMap<u32, Vec<f64>>> = vec![BTreeMap::new(); names.len()];
    // A diverged trial's bins, held until its last (the one it diverged in,
    // whose error is the blow-up's) is known and left out.
    let mut failed: BTreeMap<u64, Vec<(u32, f64)>> = summary
        .cells
        .iter()
        .flat_map(|c| c.failed.iter().map(|&t| (t, Vec::new())))
        .collect();
    // Each part of the table freed as soon as it is counted.
    for batch in curves {
        let ids: &UInt64Array = column(&batch, CURVES, "trial_id")?;
        let step: &UInt32Array = column(&batch, CURVES, "step_end")?;
        let err: &Float32Array = column(&batch, CURVES, "tracking_error")?;
        for r in 0..batch.num_rows() {
            let (id, e) = (ids.value(r), f64::from(err.value(r)));
            if let Some(held) = failed.get_mut(&id) {
                held.push((step.value(r), e));
            } else if let Some(&k) = series_of_trial.get(&id) {
                bins[k].entry(step.value(r)).or_default().push(e);
            }
        }
    }
    let mut diverged = 0;
    for (id, mut held) in failed {
        let Some(&k) = series_of_trial.get(&id) else {
            continue;
        };
        diverged += 1;
        held.sort_by_key(|&(s, _)| s);
        held.pop();
        for (s, e) in held.into_iter().filter(|(_, e)| e.is_finite()) {
            bins[k].entry(s).or_default().push(e);
        }
    }
    let series = names
        .into_iter()
        .zip(bins)
        .filter(|(_, steps)| !steps.is_empty())
        .map(|(name, steps)| {
            let points = steps
                .into_iter()
                .filter_map(|(s, e)| point(f64::from(s), &e))
                .collect();
            (name, points)
        })
        .collect();
    Ok(Figure::Curves { series, diverged })
}

/// Mean final error over keys `x` and `y` (each its levels, or its bins
/// beyond `MAX_LEVELS`), the other parameters pooled.
pub fn heatmap(summary: &Summary, x: &str, y: &str, bins: usize) -> anyhow::Result<Figure> {
    let ax = Axis::of(summary, "--x", x, MAX_LEVELS, bins)?;
    let ay = Axis::of(summary, "--y", y, MAX_LEVELS, bins)?;
    let mut pooled: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for c in summary.cells.iter().filter(|c| !c.control) {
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
    let outside = summary.cells.iter().filter(|c| !c.control);
    Ok(Figure::Heatmap {
        x: levels(&ax),
        y: levels(&ay),
        cells,
        diverged: outside.map(|c| c.diverged).sum(),
    })
}

/// The keys with two levels or more among the cells outside the control
/// group, in the summary's order.
fn swept(summary: &Summary) -> Vec<String> {
    summary
        .varying
        .iter()
        .filter(|k| {
            let mut levels = summary
                .cells
                .iter()
                .filter(|c| !c.control)
                .filter_map(|c| c.params.get(*k));
            levels
                .next()
                .is_some_and(|first| levels.any(|l| l != first))
        })
        .cloned()
        .collect()
}

/// Every figure of a results directory, from its summary and its curves
/// table (`Dataset::read(CURVES)`, taken so that it is freed as the curves
/// count it): Figure 2 (over the paper's factors, or the first
/// swept keys), the curves, a heatmap over `x`, `y` or the first two
/// varying parameters, and the importance of each swept key.
pub fn figures(
    curves_table: Vec<RecordBatch>,
    summary: &Summary,
    request: &Request,
) -> anyhow::Result<Vec<Figure>> {
    let bins = request.bins.unwrap_or(BINS);
    let mut out = Vec::new();
    out.extend(factors(summary, bins)?);
    // The defaults: keys swept outside the control group, not by it alone.
    let swept = swept(summary);
    let by = request.by.clone().or_else(|| {
        (summary.cells.len() > MAX_SERIES)
            .then(|| swept.first().cloned())
            .flatten()
    });
    out.push(curves(curves_table, summary, by.as_deref(), bins)?);
    // Each axis as asked, else the first swept key the other does not take.
    let free = |taken: Option<&String>| swept.iter().find(|k| Some(*k) != taken).cloned();
    let x = request.x.clone().or_else(|| free(request.y.as_ref()));
    let y = request.y.clone().or_else(|| free(x.as_ref()));
    if let (Some(x), Some(y)) = (x, y) {
        out.push(heatmap(summary, &x, &y, bins)?);
    }
    out.extend(importance_figure(summary, bins));
    if let Some(panels) = tuning::panels(summary) {
        out.push(Figure::Tuning { panels });
    }
    if request.compare {
        let (rows, control, diverged) = compare::study(summary, request.by.as_deref())?;
        out.push(Figure::Compare {
            by: request.by.clone(),
            rows,
            control,
            diverged,
        });
    }
    Ok(out)
}

/// A title's word on the diverged trials a figure leaves out, if any.
fn excluded(diverged: usize) -> String {
    match diverged {
        0 => String::new(),
        n => format!("; {} excluded", crate::output::plural(n, "diverged trial")),
    }
}

/// Writes each figure as `NAME.png`, `NAME.svg` and `NAME.csv` into `out`;
/// returns the paths written.
pub fn write(figures: &[Figure], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for f in figures {
        let path = |ext: &str| out.join(format!("{}.{ext}", f.name()));
        crate::output::write_file_atomic(&path("svg"), f.svg()?.as_bytes())?;
        crate::output::write_file_atomic(&path("csv"), f.csv().as_bytes())?;
        f.png(&path("png"))
            .with_context(|| format!("drawing {}", path("png").display()))?;
        written.extend(["png", "svg", "csv"].map(path));
    }
    Ok(written)
}
