//! The population figure (`plot --pbt`): a column per trained population
//! (eight to a block of rows, blocks one below another) and a row per
//! learned key, each panel every member's value of the key
//! over its steps, coloured by the member's final error (grey: diverged),
//! and in black the best member's whole schedule, which its finals replay.

use super::axis::log_scale;
use super::heatmap::colour_bar;
use super::{plot_error, span, Chart, LEGEND_WIDTH, MAX_COLUMNS, MAX_ROWS};
use crate::analysis::lineage::Population;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write;

/// Pixels of one panel.
const PANEL: (u32, u32) = (330, 250);

/// One member's (or the best schedule's) value of one key: (step, value)
/// at each end of each interval, so that a line through them steps.
type Steps = Vec<(f64, f64)>;

/// One population's column.
struct Column {
    group: String,
    label: String,
    /// Per learned key: its name, each member's steps, the best schedule's,
    /// and whether its axis is logarithmic (as its first draws are spread).
    keys: Vec<Key>,
    errors: Vec<Option<f64>>,
    best: u32,
}

struct Key {
    name: String,
    members: Vec<Steps>,
    best: Steps,
    log: bool,
}

/// Every population's schedules.
pub struct Schedules {
    columns: Vec<Column>,
}

impl Schedules {
    /// The figure of `populations` (trained over `steps`), `None` where
    /// there are none.
    pub fn of(populations: &[Population], steps: u32) -> Option<Schedules> {
        let columns: Vec<Column> = populations.iter().map(|p| column(p, steps)).collect();
        (!columns.is_empty()).then_some(Schedules { columns })
    }

    /// The blocks drawn: up to `MAX_COLUMNS` populations each, a row per
    /// key of the most keys among them, as many as `MAX_ROWS` rows hold
    /// (at least one); the first block's rows cut to them.
    fn blocks(&self) -> Vec<(&[Column], usize)> {
        let mut out: Vec<(&[Column], usize)> = Vec::new();
        let mut rows = 0;
        for block in self.columns.chunks(MAX_COLUMNS) {
            let keys = block.iter().map(|c| c.keys.len()).max().unwrap_or(1);
            if !out.is_empty() && rows + keys > MAX_ROWS {
                break;
            }
            let keys = keys.min(MAX_ROWS);
            rows += keys;
            out.push((block, keys));
        }
        out
    }

    fn drawn(&self) -> impl Iterator<Item = &Column> {
        self.blocks().into_iter().flat_map(|(b, _)| b.iter())
    }

    fn rows(&self) -> usize {
        self.blocks().iter().map(|b| b.1).sum::<usize>().max(1)
    }

    fn columns(&self) -> usize {
        self.columns.len().clamp(1, MAX_COLUMNS)
    }
}

/// The lowest and highest final error of any member of `block`: its
/// colour scale.
fn errors(block: &[Column]) -> (f64, f64) {
    let all = block.iter().flat_map(|c| c.errors.iter().flatten());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &e| {
        (l.min(e), h.max(e))
    });
    match lo.is_finite() {
        true => (lo, hi),
        false => (0.0, 1.0),
    }
}

fn column(p: &Population, steps: u32) -> Column {
    let ends = |k: usize| {
        let from = if k == 0 { 0 } else { p.lineage.steps[k - 1] };
        let to = p.lineage.steps.get(k).copied().unwrap_or(steps);
        (f64::from(from), f64::from(to))
    };
    let schedule = p.best_schedule(steps);
    let keys = p
        .keys
        .iter()
        .enumerate()
        .map(|(i, key)| {
            let members = p
                .lineage
                .values
                .iter()
                .map(|intervals| {
                    let stepped = intervals.iter().enumerate().flat_map(|(k, v)| {
                        let (from, to) = ends(k);
                        [(from, v[i]), (to, v[i])]
                    });
                    stepped.collect()
                })
                .collect();
            let best = schedule
                .iter()
                .flat_map(|s| {
                    [
                        (f64::from(s.from), s.values[i]),
                        (f64::from(s.to), s.values[i]),
                    ]
                })
                .collect();
            let first: Vec<f64> = p.lineage.values.iter().map(|v| v[0][i]).collect();
            Key {
                name: key.clone(),
                members,
                best,
                log: log_scale(&first),
            }
        })
        .collect();
    Column {
        group: p.group.clone(),
        label: p.label.clone(),
        keys,
        errors: p.trained.errors.clone(),
        best: p.trained.best,
    }
}

impl Chart for Schedules {
    fn name(&self) -> &'static str {
        "pbt"
    }

    fn size(&self) -> (u32, u32) {
        (
            PANEL.0 * self.columns() as u32 + LEGEND_WIDTH / 2,
            PANEL.1 * self.rows() as u32 + 40,
        )
    }

    fn title(&self) -> String {
        let mut t = String::from(
            "Each member's learned settings over its steps, coloured by its final error (a scale per row of populations); black: the best member's schedule",
        );
        let drawn = self.drawn().count();
        if drawn < self.columns.len() {
            let _ = write!(
                t,
                " (the first {drawn} of {} populations; all in the CSV)",
                self.columns.len()
            );
        }
        t
    }

    fn csv(&self) -> String {
        let mut s =
            String::from("group,condition,member,key,from_step,to_step,value,final_error,best\n");
        for c in &self.columns {
            for Key {
                name: key, members, ..
            } in &c.keys
            {
                for (m, line) in members.iter().enumerate() {
                    let error = c.errors[m].map_or(String::new(), |e| e.to_string());
                    for pair in line.chunks(2) {
                        let _ = writeln!(
                            s,
                            "\"{}\",\"{}\",{m},{key},{},{},{},{error},{}",
                            c.group,
                            c.label,
                            pair[0].0,
                            pair[1].0,
                            pair[0].1,
                            m as u32 == c.best
                        );
                    }
                }
            }
        }
        s
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (plots, mut bars) = root.split_horizontally(root.dim_in_pixel().0 - LEGEND_WIDTH / 2);
        let row_height = bars.dim_in_pixel().1 / self.rows() as u32;
        let columns = self.columns();
        let areas = plots.split_evenly((self.rows(), columns));
        let mut first_row = 0;
        for (block, rows) in self.blocks() {
            // Each block its own scale: populations' errors differ by more
            // than their members' do.
            let (lo, hi) = errors(block);
            let (bar, rest) = bars.split_vertically(row_height * rows as u32);
            colour_bar(&bar, lo, hi)?;
            bars = rest;
            for (k, column) in block.iter().enumerate() {
                for (row, key) in column.keys.iter().take(rows).enumerate() {
                    let area = &areas[(first_row + row) * columns + k];
                    panel(area, column, key, row == 0, (lo, hi))?;
                }
            }
            first_row += rows;
        }
        Ok(())
    }
}

/// One key of one population: every member's steps, the best's on top.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    column: &Column,
    key: &Key,
    top: bool,
    (lo, hi): (f64, f64),
) -> anyhow::Result<()> {
    let Key {
        name,
        members,
        best,
        log,
    } = key;
    let log = *log;
    let values: Vec<f64> = members.iter().flatten().map(|p| p.1).collect();
    let y = |v: f64| if log { v.log10() } else { v };
    let (y0, y1) = span(values.iter().map(|&v| (y(v), y(v))));
    let x1 = best.last().map_or(1.0, |p| p.0);
    let caption = match top {
        true => format!("{}: {}", column.group, column.label),
        false => String::new(),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 11))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..x1, y0..y1)
        .map_err(plot_error)?;
    let label = |v: &f64| match log {
        true => super::axis::power_label(*v),
        false => format!("{v:.2}"),
    };
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc(name.as_str())
        .x_labels(4)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&label)
        .label_style(("sans-serif", 10))
        // (Light lines between labels would crowd a small panel's steps.)
        .max_light_lines(0)
        .draw()
        .map_err(plot_error)?;
    for (m, line) in members.iter().enumerate() {
        let colour = match column.errors[m] {
            Some(e) if hi > lo => ViridisRGB::get_color((e - lo) / (hi - lo)),
            Some(_) => ViridisRGB::get_color(0.5),
            None => RGBColor(190, 190, 190),
        };
        chart
            .draw_series(LineSeries::new(
                line.iter().map(|&(x, v)| (x, y(v))),
                colour.mix(0.8).stroke_width(1),
            ))
            .map_err(plot_error)?;
    }
    chart
        .draw_series(LineSeries::new(
            best.iter().map(|&(x, v)| (x, y(v))),
            BLACK.stroke_width(3),
        ))
        .map_err(plot_error)?;
    Ok(())
}
