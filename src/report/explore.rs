//! The data the report's explorer script reads: every cell with its swept
//! values and statistics, every trial's final error, and every trial's
//! learning curve, its bins pooled in runs so that the page stays small
//! (about a million numbers in all, up to 125 000 trials; beyond, 8 a trial).

use crate::analysis::summary::Summary;
use crate::output::{column, Dataset, CURVES, TRIALS};
use crate::plot::log_scale;
use arrow_array::{
    Array, BooleanArray, Float32Array, Float64Array, RecordBatch, UInt32Array, UInt64Array,
};
use serde_json::{json, Value};
use std::collections::{BTreeSet, HashMap};
use std::fmt::Write;

/// About how many curve points the page holds; a trial keeps at least
/// `MIN_POINTS` of its bins.
const POINTS: usize = 1_000_000;
const MIN_POINTS: usize = 8;

/// The explorer's data as JSON, and apart from it the trials' curves as one
/// JSON array, trial by trial, `curves.steps` points each, in units of
/// `curves.unit` rad (null where a trial has no point). The trials are in
/// the cells' order, each cell's contiguous from its `first`.
pub fn data(
    data: &Dataset,
    summary: &Summary,
    curves: &[RecordBatch],
) -> anyhow::Result<(Value, String)> {
    let outcome = outcomes(data)?;
    let (cells, order) = cells(summary);
    let trials = json!({
        "id": order.iter().map(|t| t.to_string()).collect::<Vec<_>>(),
        "replicate": order.iter().map(|t| outcome.get(t).map(|o| o.1)).collect::<Vec<_>>(),
        "final": order.iter().map(|t| outcome.get(t).and_then(|o| o.0)).collect::<Vec<_>>(),
    });
    let (ends, grid) = curve_grid(curves, &order)?;
    let (steps, values) = pooled(&grid, &ends, order.len());
    let meta = json!({
        "keys": keys(summary),
        "cells": cells,
        "trials": trials,
        "curves": { "steps": steps, "unit": 1e-4 },
        "bins": ends.len(),
    });
    Ok((meta, values))
}

/// Each swept key, and whether its values are numbers and log-spaced.
fn keys(summary: &Summary) -> Vec<Value> {
    let non_control = || summary.cells.iter().filter(|c| !c.control);
    summary
        .varying
        .iter()
        .map(|key| {
            let numbers: Option<Vec<f64>> =
                non_control().map(|c| c.params[key].parse().ok()).collect();
            json!({
                "name": key,
                "numeric": numbers.is_some(),
                "log": numbers.as_deref().is_some_and(log_scale),
            })
        })
        .collect()
}

/// Each trial's final error (None if it diverged or failed, as the trials
/// table judged it) and replicate.
fn outcomes(data: &Dataset) -> anyhow::Result<HashMap<u64, (Option<f64>, u32)>> {
    let mut outcome = HashMap::new();
    for batch in data.read(TRIALS)? {
        let ids: &UInt64Array = column(&batch, TRIALS, "trial_id")?;
        let err: &Float64Array = column(&batch, TRIALS, "final_error")?;
        let diverged: &BooleanArray = column(&batch, TRIALS, "diverged")?;
        let failed: &BooleanArray = column(&batch, TRIALS, "failed")?;
        let replicate: &UInt32Array = column(&batch, TRIALS, "replicate")?;
        for r in 0..batch.num_rows() {
            let lost = diverged.value(r) || failed.value(r);
            let e = (!err.is_null(r) && !lost).then(|| err.value(r));
            outcome.insert(ids.value(r), (e, replicate.value(r)));
        }
    }
    Ok(outcome)
}

/// Every cell with its values and statistics, and the trials in the cells'
/// order, each cell's contiguous from its `first`.
fn cells(summary: &Summary) -> (Vec<Value>, Vec<u64>) {
    let value = |v: &str| match v.parse::<f64>() {
        Ok(x) if x.is_finite() => json!(x),
        _ => json!(v),
    };
    let mut order: Vec<u64> = Vec::new();
    let mut cells = Vec::new();
    for c in &summary.cells {
        cells.push(json!({
            "id": c.cell.to_string(),
            "group": c.group,
            "control": c.control,
            "v": summary.varying.iter().map(|k| value(&c.params[k])).collect::<Vec<_>>(),
            "n": c.n,
            "diverged": c.diverged,
            "failed": c.failed,
            "mean": c.mean,
            "sem": c.sem,
            "diff": c.vs_control,
            "p": c.p_holm,
            "first": order.len(),
            "trials": c.trials.len(),
        }));
        order.extend(&c.trials);
    }
    (cells, order)
}

/// Every trial's bins on one grid of bin ends (NaN where it has none), a
/// row per trial of `order`; and the ends.
fn curve_grid(curves: &[RecordBatch], order: &[u64]) -> anyhow::Result<(Vec<u32>, Vec<f32>)> {
    let row_of: HashMap<u64, usize> = order.iter().enumerate().map(|(i, &t)| (t, i)).collect();
    let mut ends = BTreeSet::new();
    for batch in curves {
        let step: &UInt32Array = column(batch, CURVES, "step_end")?;
        ends.extend(step.values().iter().copied());
    }
    let ends: Vec<u32> = ends.into_iter().collect();
    let bin_of: HashMap<u32, usize> = ends.iter().enumerate().map(|(i, &s)| (s, i)).collect();
    let bins = ends.len();
    let mut grid = vec![f32::NAN; order.len() * bins];
    for batch in curves {
        let ids: &UInt64Array = column(batch, CURVES, "trial_id")?;
        let step: &UInt32Array = column(batch, CURVES, "step_end")?;
        let err: &Float32Array = column(batch, CURVES, "tracking_error")?;
        for r in 0..batch.num_rows() {
            if let Some(&row) = row_of.get(&ids.value(r)) {
                grid[row * bins + bin_of[&step.value(r)]] = err.value(r);
            }
        }
    }
    Ok((ends, grid))
}

/// The grid's bins pooled in runs: the step each point ends at, and the
/// points as one JSON array, in units of 1e-4 rad, as integers: the page's
/// figures need no finer, and five digits a number keep a dense sweep's page
/// small. Written directly: a million numbers as JSON values would cost more
/// than the rest of the report.
fn pooled(grid: &[f32], ends: &[u32], trials: usize) -> (Vec<u32>, String) {
    let bins = ends.len();
    let points = bins.min((POINTS / trials.max(1)).max(MIN_POINTS));
    // Point j pools bins [j·bins/points, (j + 1)·bins/points), at the last one's end.
    let run = |j: usize| (j * bins / points)..((j + 1) * bins / points);
    let steps: Vec<u32> = (0..points).map(|j| ends[run(j).end - 1]).collect();
    let mut values = String::with_capacity(trials * points * 6 + 2);
    values.push('[');
    for row in grid.chunks(bins.max(1)).take(trials) {
        for j in 0..points {
            let (mut sum, mut n) = (0.0, 0);
            for &e in row[run(j)].iter().filter(|e| e.is_finite()) {
                sum += f64::from(e);
                n += 1;
            }
            if values.len() > 1 {
                values.push(',');
            }
            match n {
                0 => values.push_str("null"),
                _ => {
                    let _ = write!(values, "{}", (sum / n as f64 * 1e4).round() as i64);
                }
            }
        }
    }
    values.push(']');
    (steps, values)
}
