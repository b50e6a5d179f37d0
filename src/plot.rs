//! `hfsweep plot`: the paper's Figure 2, learning curves, a heatmap and the
//! importance of each swept key of a results directory, each as PNG and SVG
//! with its numbers as CSV beside it.

use crate::output::importance::{importance, Share};
use crate::output::summary::{mean_sem, Summary};
use crate::output::{column, Dataset, CURVES};
use crate::sweep::InputError;
use anyhow::Context;
use arrow_array::{Float32Array, UInt32Array, UInt64Array};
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
/// Curves drawn one per cell up to this many cells; beyond, one per level of
/// the first swept parameter (or `--by`).
const MAX_SERIES: usize = 10;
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
}

/// A mean with its standard error, over `n` trials.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub x: f64,
    pub mean: f64,
    pub sem: f64,
    pub n: usize,
}

/// One figure's numbers; `draw` paints them on any backend.
pub enum Figure {
    /// Final error against each factor, the other two pooled, with the
    /// control group's mean ± SEM as a band.
    Factors {
        panels: Vec<(String, Vec<Point>)>,
        control: Option<(f64, f64)>,
    },
    /// Tracking error per bin (x = the bin's last step), one series each.
    Curves { series: Vec<(String, Vec<Point>)> },
    /// Mean final error over two parameters, the rest pooled.
    Heatmap {
        x: String,
        y: String,
        xs: Vec<String>,
        ys: Vec<String>,
        cells: BTreeMap<(usize, usize), Point>,
    },
    /// Each group's shares of the variance of the final error, largest first.
    Importance { shares: Vec<Share> },
}

impl Figure {
    pub fn name(&self) -> &'static str {
        match self {
            Figure::Factors { .. } => "figure2",
            Figure::Curves { .. } => "curves",
            Figure::Heatmap { .. } => "heatmap",
            Figure::Importance { .. } => "importance",
        }
    }

    /// Width and height in pixels: one row per effect for the importance bars.
    fn size(&self) -> (u32, u32) {
        match self {
            Figure::Importance { shares } => {
                (SIZE.0, 110 + 24 * shares.len().min(MAX_EFFECTS) as u32)
            }
            _ => SIZE,
        }
    }

    pub fn title(&self) -> String {
        match self {
            Figure::Factors { .. } => {
                "Final tracking error by feedback parameter (mean ± SEM; band: control)".into()
            }
            Figure::Curves { .. } => "Learning curves: tracking error per bin (mean ± SEM)".into(),
            Figure::Heatmap { x, y, cells, .. } => {
                let (lo, hi) = cells
                    .values()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                        (l.min(p.mean), h.max(p.mean))
                    });
                format!("Mean final tracking error over {x} × {y} (purple {lo:.3} → yellow {hi:.3} rad)")
            }
            Figure::Importance { .. } => {
                "Share of the variance of the final error (± bootstrap SD; tick: noise alone)"
                    .into()
            }
        }
    }

    /// The plotted numbers, one row per point.
    pub fn csv(&self) -> String {
        let mut s = String::new();
        match self {
            Figure::Factors { panels, control } => {
                let (cm, cs) = control.unwrap_or((f64::NAN, f64::NAN));
                s += "factor,level,n,mean,sem,control_mean,control_sem\n";
                for (factor, points) in panels {
                    for p in points {
                        let _ =
                            writeln!(s, "{factor},{},{},{},{},{cm},{cs}", p.x, p.n, p.mean, p.sem);
                    }
                }
            }
            Figure::Curves { series } => {
                s += "series,step_end,n,mean,sem\n";
                for (name, points) in series {
                    for p in points {
                        let _ = writeln!(s, "\"{name}\",{},{},{},{}", p.x, p.n, p.mean, p.sem);
                    }
                }
            }
            Figure::Heatmap {
                x,
                y,
                xs,
                ys,
                cells,
            } => {
                let _ = writeln!(s, "{x},{y},n,mean,sem");
                for (&(i, j), p) in cells {
                    let _ = writeln!(s, "{},{},{},{},{}", xs[i], ys[j], p.n, p.mean, p.sem);
                }
            }
            Figure::Importance { shares } => s += &crate::output::importance::csv(shares),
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
            Figure::Factors { panels, control } => {
                let all = panels.iter().flat_map(|(_, p)| p);
                let (lo, hi) = span(
                    all.map(|p| (p.mean - p.sem, p.mean + p.sem))
                        .chain(control.map(|(m, s)| (m - s, m + s))),
                );
                for ((factor, points), area) in
                    panels.iter().zip(root.split_evenly((1, panels.len())))
                {
                    let (x0, x1) = span(points.iter().map(|p| (p.x, p.x)));
                    let pad = ((x1 - x0) * 0.1).max(0.01);
                    let mut chart = ChartBuilder::on(&area)
                        .margin(12)
                        .x_label_area_size(40)
                        .y_label_area_size(60)
                        .build_cartesian_2d(x0 - pad..x1 + pad, lo..hi)
                        .map_err(plot_error)?;
                    chart
                        .configure_mesh()
                        .x_desc(axis_name(factor))
                        .y_desc(ERROR_AXIS)
                        .draw()
                        .map_err(plot_error)?;
                    if let Some((m, s)) = control {
                        let band = [(x0 - pad, m - s), (x1 + pad, m + s)];
                        chart
                            .draw_series([Rectangle::new(
                                band,
                                RGBColor(200, 200, 200).mix(0.5).filled(),
                            )])
                            .map_err(plot_error)?
                            .label("control")
                            .legend(|(x, y)| {
                                Rectangle::new(
                                    [(x, y - 5), (x + 15, y + 5)],
                                    RGBColor(200, 200, 200).filled(),
                                )
                            });
                    }
                    chart
                        .draw_series(points.iter().map(|p| {
                            ErrorBar::new_vertical(
                                p.x,
                                p.mean - p.sem,
                                p.mean,
                                p.mean + p.sem,
                                BLUE.filled(),
                                8,
                            )
                        }))
                        .map_err(plot_error)?;
                    chart
                        .draw_series(LineSeries::new(points.iter().map(|p| (p.x, p.mean)), &BLUE))
                        .map_err(plot_error)?;
                }
            }
            Figure::Curves { series } => {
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
                    let more =
                        format!("{} series, colours repeat; all in curves.csv", series.len());
                    let y = 30 + 20 * series.len().min(MAX_LEGEND) as i32;
                    legend
                        .draw(&Text::new(more, (10, y), ("sans-serif", 12).into_font()))
                        .map_err(plot_error)?;
                }
            }
            Figure::Heatmap {
                x,
                y,
                xs,
                ys,
                cells,
            } => {
                let (lo, hi) = span(cells.values().map(|p| (p.mean, p.mean)));
                let (plot, bar) = root.split_horizontally(root.dim_in_pixel().0 - LEGEND_WIDTH / 2);
                colour_bar(&bar, lo, hi)?;
                let mut chart = ChartBuilder::on(&plot)
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    // A segmented range 0..n has n + 1 segments.
                    .build_cartesian_2d(
                        (0..xs.len().saturating_sub(1)).into_segmented(),
                        (0..ys.len().saturating_sub(1)).into_segmented(),
                    )
                    .map_err(plot_error)?;
                let label = |levels: &[String], v: &SegmentValue<usize>| match v {
                    SegmentValue::CenterOf(i) => {
                        levels.get(*i).map(|l| short(l)).unwrap_or_default()
                    }
                    _ => String::new(),
                };
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_desc(axis_name(x))
                    .y_desc(axis_name(y))
                    .x_label_formatter(&|v| label(xs, v))
                    .y_label_formatter(&|v| label(ys, v))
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
                let room = xs.len() <= 8 && ys.len() <= 12;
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
            }
            Figure::Importance { shares } => {
                let shown = &shares[..shares.len().min(MAX_EFFECTS)];
                let hi = shown
                    .iter()
                    .map(|e| e.share + e.sd)
                    .fold(0.01, f64::max)
                    .min(1.0);
                let mut chart = ChartBuilder::on(&root)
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
            }
        }
        Ok(())
    }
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
pub fn importance_figure(summary: &Summary) -> Option<Figure> {
    let mut shares = importance(summary, 8).shares;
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
    Some(Figure::Importance { shares })
}

/// A level as a short label: numbers to four decimals, trailing zeros dropped
/// (a linspace's 0.06999999999999999 reads 0.07).
fn short(level: &str) -> String {
    match level.parse::<f64>() {
        Ok(x) => {
            let s = format!("{x:.4}");
            let s = s.trim_end_matches('0').trim_end_matches('.');
            if s.is_empty() || s == "-" {
                "0".into()
            } else {
                s.into()
            }
        }
        Err(_) => level.to_string(),
    }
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
            include_bytes!("../assets/DejaVuSans.ttf"),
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

/// The paper's Figure 2, when the sweep varies at least one feedback factor.
pub fn factors(summary: &Summary) -> anyhow::Result<Option<Figure>> {
    let mut panels = Vec::new();
    for factor in FACTORS
        .iter()
        .filter(|f| summary.varying.iter().any(|v| v == *f))
    {
        let levels = summary.marginal(&[factor.to_string()], None)?;
        let points: Vec<Point> = levels
            .cells
            .iter()
            .filter_map(|c| point(c.params[*factor].parse().ok()?, &c.errors))
            .collect();
        if !points.is_empty() {
            panels.push((factor.to_string(), points));
        }
    }
    if panels.is_empty() {
        return Ok(None);
    }
    let control = summary.control();
    let control = point(0.0, &control).map(|p| (p.mean, p.sem));
    Ok(Some(Figure::Factors { panels, control }))
}

/// Learning curves per cell, or per level of `by`.
pub fn curves(data: &Dataset, summary: &Summary, by: Option<&str>) -> anyhow::Result<Figure> {
    let name_of: HashMap<u64, String> = summary
        .cells
        .iter()
        .map(|c| {
            let label = match by {
                Some(key) => {
                    let i = summary.parameter("--by", key)?;
                    format!("{key} = {}", short(&c.values[i]))
                }
                None if c.params.is_empty() => c.group.clone(),
                None => c
                    .params
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            };
            Ok((c.cell, label))
        })
        .collect::<Result<_, InputError>>()?;
    let cell_of: HashMap<u64, u64> = summary
        .cells
        .iter()
        .flat_map(|c| c.trials.iter().map(move |&t| (t, c.cell)))
        .collect();
    // series → step_end → the trials' tracking errors in that bin.
    let mut bins: BTreeMap<String, BTreeMap<u32, Vec<f64>>> = BTreeMap::new();
    for batch in data.read(CURVES)? {
        let ids: &UInt64Array = column(&batch, CURVES, "trial_id")?;
        let step: &UInt32Array = column(&batch, CURVES, "step_end")?;
        let err: &Float32Array = column(&batch, CURVES, "tracking_error")?;
        for r in 0..batch.num_rows() {
            let Some(cell) = cell_of.get(&ids.value(r)) else {
                continue;
            };
            bins.entry(name_of[cell].clone())
                .or_default()
                .entry(step.value(r))
                .or_default()
                .push(f64::from(err.value(r)));
        }
    }
    let series = bins
        .into_iter()
        .map(|(name, steps)| {
            let points = steps
                .into_iter()
                .filter_map(|(s, e)| point(f64::from(s), &e))
                .collect();
            (name, points)
        })
        .collect();
    Ok(Figure::Curves { series })
}

/// Mean final error over keys `x` and `y`, the other parameters pooled.
pub fn heatmap(summary: &Summary, x: &str, y: &str) -> anyhow::Result<Figure> {
    summary.parameter("--x", x)?;
    summary.parameter("--y", y)?;
    let levels = summary.marginal(&[x.to_string(), y.to_string()], None)?;
    let sorted = |key: &str| -> Vec<String> {
        let mut v: Vec<String> = levels.cells.iter().map(|c| c.params[key].clone()).collect();
        v.sort_by(|a, b| match (a.parse::<f64>(), b.parse::<f64>()) {
            (Ok(p), Ok(q)) => p.total_cmp(&q),
            _ => a.cmp(b),
        });
        v.dedup();
        v
    };
    let (xs, ys) = (sorted(x), sorted(y));
    let cells = levels
        .cells
        .iter()
        .filter_map(|c| {
            let i = xs.iter().position(|v| *v == c.params[x])?;
            let j = ys.iter().position(|v| *v == c.params[y])?;
            Some(((i, j), point(0.0, &c.errors)?))
        })
        .collect();
    Ok(Figure::Heatmap {
        x: x.into(),
        y: y.into(),
        xs,
        ys,
        cells,
    })
}

/// Every figure for `dir`, whose summary is `summary`: Figure 2 (if feedback
/// factors vary), the curves, and a heatmap over `x`, `y` or the first two
/// varying parameters.
pub fn figures(
    data: &Dataset,
    summary: &Summary,
    request: &Request,
) -> anyhow::Result<Vec<Figure>> {
    let mut out = Vec::new();
    out.extend(factors(summary)?);
    let by = request.by.clone().or_else(|| {
        (summary.cells.len() > MAX_SERIES)
            .then(|| summary.varying.first().cloned())
            .flatten()
    });
    out.push(curves(data, summary, by.as_deref())?);
    // Each axis as asked, else the first swept key the other does not take.
    let free = |taken: Option<&String>| summary.varying.iter().find(|k| Some(*k) != taken).cloned();
    let x = request.x.clone().or_else(|| free(request.y.as_ref()));
    let y = request.y.clone().or_else(|| free(x.as_ref()));
    if let (Some(x), Some(y)) = (x, y) {
        out.push(heatmap(summary, &x, &y)?);
    }
    out.extend(importance_figure(summary));
    Ok(out)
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
