//! `hfsweep merge`: the parts of several results directories of one sweep
//! (a cluster's shards, or resumed runs) compacted into one file per table,
//! rows in trial order.

use crate::output::{self, Provenance, CURVES, TRIALS};
use crate::sweep::InputError;
use anyhow::Context;
use arrow_array::{Array, RecordBatch, UInt64Array};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where each row of the merged table comes from, in output order: keyed by
/// (trial id, reading order), the value is (batch, row).
type RowOrder = BTreeMap<(u64, usize), (usize, usize)>;

/// The rows of `table` from every directory, keyed by trial id then reading order,
/// refusing two directories that hold the same trial.
fn rows_by_trial(dirs: &[PathBuf], table: &str) -> anyhow::Result<(Vec<RecordBatch>, RowOrder)> {
    let mut batches = Vec::new();
    let mut index = BTreeMap::new();
    let mut owner: BTreeMap<u64, usize> = BTreeMap::new();
    for (d, dir) in dirs.iter().enumerate() {
        for batch in output::read_table(dir, table)? {
            let ids: UInt64Array = output::column::<UInt64Array>(&batch, table, "trial_id")
                .with_context(|| dir.display().to_string())?
                .clone();
            let b = batches.len();
            for row in 0..ids.len() {
                let id = ids.value(row);
                if let Some(&other) = owner.get(&id) {
                    if other != d {
                        return Err(InputError::new(format!(
                            "trial {id} is in both {} and {}; merge each shard once",
                            dirs[other].display(),
                            dir.display()
                        ))
                        .into());
                    }
                }
                owner.insert(id, d);
                // A trial's rows (its curve's bins) keep the order they were written in.
                index.insert((id, index.len()), (b, row));
            }
            batches.push(batch);
        }
    }
    Ok((batches, index))
}

/// Merges `dirs` into `out`; returns a line saying what it wrote.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> anyhow::Result<String> {
    let source = sweep_of(&dirs[0])?;
    for dir in &dirs[1..] {
        if sweep_of(dir)? != source {
            return Err(InputError::new(format!(
                "{} and {} hold different sweeps (their sweep.toml differ)",
                dirs[0].display(),
                dir.display()
            ))
            .into());
        }
    }
    let sweep =
        crate::sweep::Sweep::parse(&source, &dirs[0].join("sweep.toml").display().to_string())?;
    if crate::run::holds_files(out)? && !force {
        return Err(InputError::new(format!(
            "{}: the output directory is not empty; choose another --out or pass --force",
            out.display()
        ))
        .into());
    }
    crate::run::prepare_output(
        out,
        &crate::run::RunOptions {
            force: true,
            ..Default::default()
        },
    )?;
    let provenance = Provenance {
        sweep_source: source.clone(),
        backend: "merged".into(),
    };
    let mut counts = Vec::new();
    for table in [TRIALS, CURVES] {
        let (batches, index) = rows_by_trial(dirs, table)?;
        let schema = batches
            .first()
            .map(|b| b.schema())
            .with_context(|| format!("no {table} rows to merge"))?;
        let order: Vec<(usize, usize)> = index.values().copied().collect();
        let columns = (0..schema.fields().len())
            .map(|c| {
                let column: Vec<&dyn Array> =
                    batches.iter().map(|b| b.column(c).as_ref()).collect();
                arrow_select::interleave::interleave(&column, &order)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let merged = RecordBatch::try_new(schema, columns)?;
        std::fs::create_dir_all(out.join(table))?;
        output::write_part(out, table, "part-00000.parquet", &merged, &provenance)?;
        counts.push(merged.num_rows());
    }
    output::write_file_atomic(&out.join("sweep.toml"), source.as_bytes())?;
    let missing = sweep.trials.len() - counts[0];
    Ok(format!(
        "merged {} directories: {} of {} trials, {} curve rows into {}{}",
        dirs.len(),
        counts[0],
        sweep.trials.len(),
        counts[1],
        out.display(),
        if missing > 0 {
            format!(" ({missing} trials not yet run)")
        } else {
            String::new()
        }
    ))
}

fn sweep_of(dir: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(dir.join("sweep.toml")).map_err(|e| {
        InputError::new(format!(
            "{}: no sweep.toml ({e}); is it an hfsweep results directory?",
            dir.display()
        ))
    })
}
