//! `hfsweep plot`: the paper's Figure 2, learning curves, a heatmap, the
//! importance of each swept key of a results directory and, with
//! `--compare`, the study figure of each group against its own knob (or,
//! `--compare A,B,C`, those groups in each condition) and, with `--pbt`,
//! every trained population's schedules, each as PNG and SVG
//! with its numbers as CSV beside it. A figure that leaves
//! diverged trials out says how many.

mod axis;
mod compare;
mod curves;
mod factors;
mod heatmap;
mod importance;
mod pbt;
mod tuning;
mod versus;

use crate::analysis::stats::mean_sem;
use crate::analysis::summary::{Summary, BINS};
use anyhow::Context;
use arrow_array::RecordBatch;
pub(crate) use axis::log_scale;
use curves::curves;
use factors::factors;
use heatmap::heatmap;
use importance::importance_figure;
use plotters::coord::Shift;
use plotters::prelude::*;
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
/// The most panels a row of a faceted figure draws, and rows it draws (the
/// rest are in its CSV).
const MAX_COLUMNS: usize = 8;
const MAX_ROWS: usize = 6;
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
    /// The figure of these groups compared in each condition (two or more).
    pub versus: Vec<String>,
    /// What fails a trial that ran all its steps (`--fail-above`).
    pub fail_above: Option<f64>,
    /// The population figure too: every member's learned settings over
    /// its steps (`pbt::Schedules`).
    pub pbt: bool,
}

/// A mean with its standard error, over `n` trials.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub x: f64,
    pub mean: f64,
    pub sem: f64,
    pub n: usize,
}

/// One figure: its numbers, and how they are named, sized, titled, tabled
/// and drawn; a file of its own each. `draw` is generic over plotters'
/// backends, so callers hold figures as `dyn Figure`, which every chart is.
trait Chart {
    /// The stem of the figure's files.
    fn name(&self) -> &'static str;
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    fn title(&self) -> String;
    /// The plotted numbers, one row per point.
    fn csv(&self) -> String;
    /// The figure below its title.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>;
}

/// A figure as its callers hold it: named, titled, its numbers as CSV, drawn
/// as SVG or PNG.
pub trait Figure {
    fn name(&self) -> &'static str;
    fn title(&self) -> String;
    fn csv(&self) -> String;
    fn svg(&self) -> anyhow::Result<String>;
    fn png(&self, path: &Path) -> anyhow::Result<()>;
}

impl<C: Chart> Figure for C {
    fn name(&self) -> &'static str {
        Chart::name(self)
    }

    fn title(&self) -> String {
        Chart::title(self)
    }

    fn csv(&self) -> String {
        Chart::csv(self)
    }

    fn svg(&self) -> anyhow::Result<String> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size()).into_drawing_area();
            titled(self, &root)?;
            root.present().map_err(plot_error)?;
        }
        Ok(svg)
    }

    fn png(&self, path: &Path) -> anyhow::Result<()> {
        let root = BitMapBackend::new(path, self.size()).into_drawing_area();
        titled(self, &root)?;
        root.present().map_err(plot_error)?;
        Ok(())
    }
}

/// A chart on white below its title.
fn titled<C: Chart, DB: DrawingBackend>(
    chart: &C,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    register_font();
    root.fill(&WHITE).map_err(plot_error)?;
    let root = root
        .titled(&Chart::title(chart), ("sans-serif", 22))
        .map_err(plot_error)?;
    chart.draw(&root)
}

/// A series' name cut to fit the legend.
fn short_name(name: &str) -> String {
    const MAX: usize = 34;
    if name.chars().count() <= MAX {
        return name.to_string();
    }
    name.chars().take(MAX - 1).collect::<String>() + "…"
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

/// Each group's keys that vary among its cells outside the control group,
/// its tuned keys aside, in the summary's order: the figures' default keys
/// are one group's, so that no default pools groups at keys they do not
/// sweep.
fn inside(summary: &Summary) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for g in &summary.groups {
        let tuned: Vec<&String> = g.tune.iter().flat_map(|(_, keys)| keys).collect();
        let cells: Vec<_> = summary
            .cells
            .iter()
            .filter(|c| c.group == g.name && !c.control)
            .collect();
        let keys: Vec<String> = summary
            .varying
            .iter()
            .filter(|k| !tuned.contains(k))
            .filter(|k| {
                let mut values = cells.iter().filter_map(|c| c.params.get(*k));
                let first = values.next();
                first.is_some_and(|f| values.any(|v| v != f))
            })
            .cloned()
            .collect();
        if !keys.is_empty() {
            out.push((g.name.clone(), keys));
        }
    }
    out
}

/// The groups `drawn`, named for a title where the sweep has others
/// outside the control group that a figure leaves out (none: all drawn).
fn only(summary: &Summary, drawn: &[String]) -> Option<String> {
    let mut outside: Vec<&str> = summary
        .cells
        .iter()
        .filter(|c| !c.control)
        .map(|c| c.group.as_str())
        .collect();
    outside.dedup();
    (!drawn.is_empty() && drawn.len() < outside.len()).then(|| drawn.join(", "))
}

/// Group `group`'s rule, where its cells outside the control group have
/// one (`None` where they cross several).
fn rule_of(summary: &Summary, group: &str) -> Option<String> {
    let i = crate::model::params::SPECS
        .iter()
        .position(|s| s.name == "feedback_model")
        .expect("a parameter");
    let mut rules = summary
        .cells
        .iter()
        .filter(|c| c.group == group && !c.control)
        .map(|c| &c.values[i]);
    let first = rules.next()?;
    rules.all(|r| r == first).then(|| first.clone())
}

/// The heatmap's axes: those asked for, else two keys that vary inside
/// one group (beside the one asked for, where one is).
fn heatmap_keys(summary: &Summary, request: &Request) -> Option<(String, String)> {
    if let (Some(x), Some(y)) = (&request.x, &request.y) {
        return Some((x.clone(), y.clone()));
    }
    let given = request.x.as_ref().or(request.y.as_ref());
    let groups = inside(summary);
    let found = groups.iter().find_map(|(_, keys)| {
        let other = |taken: &String| keys.iter().find(|k| *k != taken).cloned();
        match given {
            Some(g) if keys.contains(g) => Some((g.clone(), other(g)?)),
            Some(_) => None,
            None => Some((keys.first()?.clone(), keys.get(1)?.clone())),
        }
    });
    // A key no group sweeps with another: beside any swept key, for the
    // heatmap to draw or to refuse by its flag.
    let (a, b) = found.or_else(|| {
        let g = given?;
        let mut all = groups.iter().flat_map(|(_, keys)| keys);
        Some((g.clone(), all.find(|k| *k != g)?.clone()))
    })?;
    Some(match request.y.is_some() {
        true => (b, a),
        false => (a, b),
    })
}

/// Every figure of a results directory, from its summary and its curves
/// table (`Dataset::read(CURVES)`, taken so that it is freed as the curves
/// count it): Figure 2 (over the paper's factors, where a group sweeps
/// them), the curves, a heatmap over `x`, `y` or the first two
/// varying parameters, and the importance of each swept key.
pub fn figures(
    curves_table: Vec<RecordBatch>,
    summary: &Summary,
    request: &Request,
) -> anyhow::Result<Figures> {
    let bins = request.bins.unwrap_or(BINS);
    let mut out: Vec<Box<dyn Figure>> = Vec::new();
    let mut notes = match factors(summary, bins)? {
        Ok(f) => {
            let notes = f.notes.clone();
            out.push(Box::new(f));
            notes
        }
        Err(why) => vec![why],
    };
    // The defaults: keys one group sweeps outside the control group.
    let by = request.by.clone().or_else(|| {
        let first = inside(summary).into_iter().next();
        (summary.cells.len() > MAX_SERIES)
            .then(|| first.map(|(_, keys)| keys[0].clone()))
            .flatten()
    });
    out.push(Box::new(curves(
        curves_table,
        summary,
        by.as_deref(),
        bins,
    )?));
    if let Some((x, y)) = heatmap_keys(summary, request) {
        let map = heatmap(summary, &x, &y, bins)?;
        notes.extend(map.notes.iter().cloned());
        out.push(Box::new(map));
    }
    if let Some(f) = importance_figure(summary, bins) {
        out.push(Box::new(f));
    }
    if let Some(panels) = tuning::panels(summary) {
        out.push(Box::new(tuning::Tuning { panels }));
    }
    if request.compare {
        let (rows, control, lost) = compare::study(summary, request.by.as_deref())?;
        out.push(Box::new(compare::Compare {
            by: request.by.clone(),
            rows,
            control,
            lost,
        }));
    }
    if !request.versus.is_empty() {
        out.push(Box::new(versus::Versus::of(summary, &request.versus)?));
    }
    Ok(Figures {
        figures: out,
        notes,
    })
}

/// The figures of a results directory, and what a reader should know of
/// those not drawn or drawn from some groups only.
pub struct Figures {
    pub figures: Vec<Box<dyn Figure>>,
    pub notes: Vec<String>,
}

/// The trials a figure leaves out: those that diverged, and those that
/// ran but failed (model/failure.rs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lost {
    pub diverged: usize,
    pub failed: usize,
}

impl Lost {
    fn plus(self, other: Lost) -> Lost {
        Lost {
            diverged: self.diverged + other.diverged,
            failed: self.failed + other.failed,
        }
    }

    /// What `cells` leave out, together.
    pub fn of<'a>(
        cells: impl IntoIterator<Item = &'a crate::analysis::summary::CellSummary>,
    ) -> Lost {
        cells.into_iter().fold(Lost::default(), |l, c| {
            l.plus(Lost {
                diverged: c.diverged,
                failed: c.failed,
            })
        })
    }
}

/// A title's word on the trials a figure leaves out, if any.
fn excluded(lost: Lost) -> String {
    use crate::output::plural;
    match (lost.diverged, lost.failed) {
        (0, 0) => String::new(),
        (d, 0) => format!("; {} excluded", plural(d, "diverged trial")),
        (0, f) => format!("; {} excluded", plural(f, "failed trial")),
        (d, f) => format!("; {d} diverged and {f} failed trials excluded"),
    }
}

/// The most quantile bins a figure's key is pooled in (`plot --bins`).
pub const MOST_BINS: u32 = 100;

/// The quantile bins `plot --bins` allows.
pub fn bins(n: i64) -> Result<usize, crate::sweep::InputError> {
    crate::error::count("bins", n, MOST_BINS).map(|b| b as usize)
}

/// `hfsweep plot`: the figures of the results directory `dir`, into `out`
/// (by default `dir/figures`); `notes` hears what a reader should be told
/// before the drawing starts. Returns the paths written.
pub fn draw(
    dir: &Path,
    out: Option<&Path>,
    request: &Request,
    notes: impl FnOnce(&[String]),
) -> anyhow::Result<Vec<PathBuf>> {
    if let Some(n) = request.bins {
        self::bins(i64::try_from(n).unwrap_or(i64::MAX))?;
    }
    let out = out.map_or_else(|| dir.join("figures"), Path::to_path_buf);
    let mut data = crate::output::Dataset::open(dir)?;
    let options = crate::analysis::summary::Options {
        fail_above: request.fail_above,
        ..Default::default()
    };
    let summary = crate::analysis::summary::summarize(&data, options)?;
    let curves = data.read(crate::output::CURVES)?;
    let schedules = match request.pbt {
        true => Some(schedules(&crate::analysis::lineage::populations(&data), data.sweep.steps).ok_or_else(|| {
            anyhow::anyhow!("{} holds no trained population ([group.pbt], its decisions and outcome written) to draw with --pbt", dir.display())
        })?),
        false => None,
    };
    // Drawing takes a while: writers need not wait for it.
    data.done_reading();
    let mut drawn = figures(curves, &summary, request)?;
    drawn
        .figures
        .extend(schedules.map(|s| Box::new(s) as Box<dyn Figure>));
    notes(&[summary.notes, drawn.notes].concat());
    write(&drawn.figures, &out)
}

/// The population figure of trained `populations` (of a sweep of `steps`
/// steps), if there are any.
pub fn schedules(
    populations: &[crate::analysis::lineage::Population],
    steps: u32,
) -> Option<impl Figure> {
    pbt::Schedules::of(populations, steps)
}

/// Writes each figure as `NAME.png`, `NAME.svg` and `NAME.csv` into `out`;
/// returns the paths written.
pub fn write(figures: &[Box<dyn Figure>], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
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
