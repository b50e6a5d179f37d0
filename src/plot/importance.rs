//! Each group's shares of the variance of the final error, as bars with
//! their bootstrap spread and the share noise alone would give.

use super::{excluded, plot_error, Chart, Lost, MAX_EFFECTS, SIZE};
use crate::analysis::importance::{importance, Share};
use crate::analysis::summary::Summary;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Each group's shares of the variance of the final error, largest first.
pub struct Importance {
    pub shares: Vec<Share>,
    pub lost: Lost,
}

impl Chart for Importance {
    fn name(&self) -> &'static str {
        "importance"
    }

    /// One row per effect.
    fn size(&self) -> (u32, u32) {
        (SIZE.0, 110 + 24 * self.shares.len().min(MAX_EFFECTS) as u32)
    }

    fn title(&self) -> String {
        format!(
            "Share of the variance of the final error (± bootstrap SD; tick: noise alone{})",
            excluded(self.lost)
        )
    }

    fn csv(&self) -> String {
        crate::table::batch::csv(&crate::analysis::importance::batch(&self.shares))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        draw_importance(root, &self.shares)
    }
}

/// A share's bar colour, by its kind: grey noise, orange interactions,
/// blue main effects.
fn colour(kind: &str) -> RGBColor {
    match kind {
        "replicates" => RGBColor(190, 190, 190),
        "interaction" | "higher order" => RGBColor(230, 159, 0),
        _ => RGBColor(0, 114, 178),
    }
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
    chart
        .draw_series(shown.iter().enumerate().map(|(i, e)| {
            let mut bar = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(at(i))),
                    (e.share, SegmentValue::Exact(at(i) + 1)),
                ],
                colour(e.kind).filled(),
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

/// The importance of every key swept in a group, largest share first within
/// each group, the groups in the sweep's order; `None` when no group varies one.
pub fn importance_figure(summary: &Summary, bins: usize) -> Option<Importance> {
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
    let lost = Lost::of(&summary.cells);
    Some(Importance { shares, lost })
}
