//! Learning curves: tracking error per bin, a series per cell or per level
//! of a key, each with its standard error.

use super::axis::Axis;
use super::{plot_error, point, short_name, span, Chart, Point, LEGEND_WIDTH, MAX_LEGEND, PALETTE};
use crate::analysis::summary::Summary;
use crate::output::{column, CURVES};
use arrow_array::{Float32Array, RecordBatch, UInt32Array, UInt64Array};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write;

/// Tracking error per bin (x = the bin's last step), one series each; a
/// diverged trial drawn up to the bin before the one it diverged in, a
/// failed one whole (its curve shows how it failed).
pub struct Curves {
    pub series: Vec<(String, Vec<Point>)>,
    pub diverged: usize,
    pub failed: usize,
}

impl Chart for Curves {
    fn name(&self) -> &'static str {
        "curves"
    }

    fn title(&self) -> String {
        let stopped = match self.diverged {
            0 => String::new(),
            n => format!(
                "; {} drawn to the bin before they diverged",
                crate::output::plural(n, "diverged trial")
            ),
        };
        let failed = match self.failed {
            0 => String::new(),
            n => format!("; {} drawn whole", crate::output::plural(n, "failed trial")),
        };
        format!("Learning curves: tracking error per bin (mean ± SEM{stopped}{failed})")
    }

    fn csv(&self) -> String {
        let mut s = String::from("series,step_end,n,mean,sem\n");
        for (name, points) in &self.series {
            for p in points {
                let _ = writeln!(s, "\"{name}\",{},{},{},{}", p.x, p.n, p.mean, p.sem);
            }
        }
        s
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw_curves(root, &self.series)
    }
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
) -> anyhow::Result<Curves> {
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
        .flat_map(|c| c.diverged_trials.iter().map(|&t| (t, Vec::new())))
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
    let failed = summary
        .cells
        .iter()
        .filter(|c| series_of.contains_key(&c.cell))
        .map(|c| c.failed)
        .sum();
    Ok(Curves {
        series,
        diverged,
        failed,
    })
}
