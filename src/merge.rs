//! `hfsweep merge`: the listed parts of several results directories of one
//! sweep (a cluster's shards, or resumed runs) compacted into one file per
//! table, rows in the sweep's order, with a manifest of its own.
//!
//! The merged files are written into a hidden `.merging/` inside `--out`
//! and moved into place with the manifest last, so a merge killed at any
//! moment leaves nothing that a reader takes for complete results.

use crate::output::dir::{self, SCRATCH};
use crate::output::lock::{self, Lock};
use crate::output::manifest::{FileSum, Manifest, Part, Shard};
use crate::output::{self, plural, Dataset, Provenance, FEEDBACK, TABLES, TRIALS};
use crate::sweep::InputError;
use anyhow::Context;
use arrow_array::{Array, RecordBatch, StringArray, UInt64Array};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Where each row of the merged table comes from, in output order: keyed by
/// (the trial's place in the sweep, reading order), the value is (batch, row).
type RowOrder = BTreeMap<(u64, usize), (usize, usize)>;

/// The rows of `table` from every directory, in the sweep's order then reading order,
/// refusing two directories that hold the same trial.
fn rows_by_trial(data: &[Dataset], table: &str) -> anyhow::Result<(Vec<RecordBatch>, RowOrder)> {
    let mut batches: Vec<RecordBatch> = Vec::new();
    let mut index = BTreeMap::new();
    let mut owner: BTreeMap<u64, usize> = BTreeMap::new();
    let place: std::collections::HashMap<u64, u64> = data[0]
        .sweep
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| (t.trial_id, i as u64))
        .collect();
    for (d, set) in data.iter().enumerate() {
        for batch in set.read(table)? {
            if let Some(first) = batches.first() {
                if first.schema() != batch.schema() {
                    return Err(InputError::new(format!(
                        "{} and {}: their {table} tables have different columns (written by different hfsweep versions?)",
                        data[0].dir.display(),
                        set.dir.display()
                    ))
                    .into());
                }
            }
            let ids: &UInt64Array = output::column(&batch, table, "trial_id")
                .with_context(|| set.dir.display().to_string())?;
            let b = batches.len();
            for row in 0..ids.len() {
                let id = ids.value(row);
                if let Some(&other) = owner.get(&id) {
                    if other != d {
                        return Err(InputError::new(format!(
                            "trial {id} is in both {} and {}; merge each shard once",
                            data[other].dir.display(),
                            set.dir.display()
                        ))
                        .into());
                    }
                }
                owner.insert(id, d);
                // A trial's rows (its curve's bins) keep the order they were written in.
                // (Every listed trial is in the sweep: `Dataset::open` checked.)
                index.insert((place[&id], index.len()), (b, row));
            }
            batches.push(batch);
        }
    }
    Ok((batches, index))
}

/// `path` made absolute with its symbolic links resolved, as far as it exists.
fn resolved(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    while !existing.exists() {
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                existing = parent;
            }
            _ => break,
        }
    }
    let mut p = existing
        .canonicalize()
        .unwrap_or_else(|_| existing.to_path_buf());
    p.extend(rest.iter().rev());
    p
}

/// What a merge did.
pub struct Merged {
    /// One line saying what was written.
    pub summary: String,
    /// The inputs' warnings (missing trials, ignored files).
    pub warnings: Vec<String>,
}

/// Merges `dirs` into `out`.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
    force: bool,
    lock_timeout: Option<std::time::Duration>,
) -> anyhow::Result<Merged> {
    check_paths(dirs, out)?;
    let mut data = open_inputs(dirs)?;
    let names = merged_tables(&data);
    let tables: Vec<(Vec<RecordBatch>, RowOrder)> = names
        .iter()
        .map(|t| rows_by_trial(&data, t))
        .collect::<anyhow::Result<_>>()?;
    // Read: the inputs' writers may go on (and two merges into each other's
    // inputs do not wait on each other).
    data.iter_mut().for_each(Dataset::done_reading);

    // Held to the end: readers wait for the whole replacement.
    let Claimed {
        _dir_lock,
        held,
        existing,
    } = claim_output(out, force, lock_timeout)?;
    let cutoff = crate::output::manifest::one_cutoff(data.iter().flat_map(|d| d.parts()))
        .map_err(|why| InputError::new(format!("the directories to merge: {why}")))?;
    let provenance = Provenance::new(&data[0].sweep, "merged".into(), cutoff);
    let scratch = out.join(SCRATCH);
    let _ = std::fs::remove_dir_all(&scratch);
    let file = Manifest::part_file(None, 0);
    let Written {
        sums,
        counts,
        trial_ids,
        backends,
    } = write_scratch(&scratch, &file, &tables, &provenance)?;
    let sweep = &data[0].sweep;
    let manifest = merged_manifest(&data, &provenance, &file, &sums, trial_ids, backends);
    replace(out, &existing, &provenance, &scratch, &file, names)?;
    output::write_file_atomic(&out.join("sweep.toml"), data[0].source.as_bytes())?;
    manifest.save(out)?;
    std::fs::remove_dir_all(&scratch).with_context(|| format!("removing {}", scratch.display()))?;
    drop(held);
    // Read back as any reader does, once the directory is let go of.
    drop(_dir_lock);
    let cells = || crate::analysis::index_tables(out, sweep);
    let index = output::write_index(out, sweep, &provenance, cells).err();

    let missing = sweep.planned().saturating_sub(counts[0]);
    Ok(Merged {
        summary: format!(
            "merged {}: {} of {} trials, {} curve rows into {}{}",
            plural(dirs.len(), "directory"),
            counts[0],
            sweep.planned(),
            counts[1],
            out.display(),
            if missing > 0 {
                format!(" ({} not yet run)", plural(missing, "trial"))
            } else {
                String::new()
            }
        ),
        // The summary says what the merge misses; an input's own count of
        // missing trials (a shard's are the other shards') would mislead.
        warnings: index
            .map(|e| output::index_warning(out, &e))
            .into_iter()
            .chain(data.into_iter().flat_map(|mut d| {
                if d.missing > 0 {
                    d.warnings.pop();
                }
                d.warnings
            }))
            .collect(),
    })
}

/// The tables a merge writes: the feedback log's too where any input's
/// trials recorded theirs.
fn merged_tables(data: &[Dataset]) -> &'static [&'static str] {
    let logs = data
        .iter()
        .any(|d| d.parts().any(|p| p.feedback_sums.is_some()));
    output::tables(logs)
}

/// --out is a plain path with room for the longest name a merge writes,
/// and neither an input nor inside one, nor around one.
fn check_paths(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    dir::plain_path(out)?;
    dir::fits_paths(
        out,
        &[&format!(
            "{SCRATCH}/{FEEDBACK}/{}",
            output::longest_temporary(&Manifest::part_file(None, 0))
        )],
    )?;
    let target = resolved(out);
    for dir in dirs {
        let input = resolved(dir);
        if input == target || input.starts_with(&target) || target.starts_with(&input) {
            return Err(InputError::in_origin(out.display(), format!("--out is, contains or lies inside the input {}; merge into a directory of its own",
                dir.display()
            ))
            .into());
        }
    }
    Ok(())
}

/// The inputs, which must hold the same sweep.
fn open_inputs(dirs: &[PathBuf]) -> anyhow::Result<Vec<Dataset>> {
    let data: Vec<Dataset> = dirs
        .iter()
        .map(|d| Dataset::open(d))
        .collect::<anyhow::Result<_>>()?;
    for set in &data[1..] {
        if !set.sweep.same_trials(&data[0].sweep) {
            return Err(InputError::new(format!(
                "{} and {} hold different sweeps; their sweep.toml differ in:\n{}\nresume each with the same sweep file first",
                data[0].dir.display(),
                set.dir.display(),
                crate::sweep::diff_lines(&data[0].source, &set.source).join("\n")
            ))
            .into());
        }
        if set.sweep.fail_above != data[0].sweep.fail_above {
            return Err(InputError::new(format!(
                "{} and {} judge failed trials by different `fail_above` ({} and {}): their `failed` columns cannot be pooled; run both with the same sweep file",
                data[0].dir.display(),
                set.dir.display(),
                data[0].sweep.fail_above_said(),
                set.sweep.fail_above_said()
            ))
            .key("fail_above")
            .into());
        }
    }
    Ok(data)
}

/// The output directory, locked: its directory lock, the locks of every
/// manifest in it (no run may be writing there), and those manifests' names.
struct Claimed {
    _dir_lock: Lock,
    held: Vec<Lock>,
    existing: Vec<(String, Option<Shard>)>,
}

fn claim_output(
    out: &Path,
    force: bool,
    lock_timeout: Option<std::time::Duration>,
) -> anyhow::Result<Claimed> {
    dir::create_output(out)?;
    let input = |e: anyhow::Error| -> anyhow::Error { InputError::new(format!("{e:#}")).into() };
    let _dir_lock = Lock::wait(&out.join(lock::DIR_LOCK), lock_timeout, None).map_err(input)?;
    // Under the lock: a second merge into the same new --out waits, then
    // finds it full.
    if dir::holds_files(out)? && !force {
        return Err(InputError::in_origin(
            out.display(),
            "the output directory is not empty; choose another --out or pass --force",
        )
        .into());
    }
    // No run may be writing into the directory being replaced: every
    // manifest's lock, found by name so that a damaged manifest counts too.
    let mut existing = Vec::new();
    let mut held = vec![Lock::take(&Manifest::lock_path(out, None), "a run")?];
    for entry in std::fs::read_dir(out)
        .map_err(|e| input(e.into()))?
        .flatten()
    {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(shard) = Manifest::shard_of(&name) {
            if shard.is_some() {
                held.push(Lock::take(&Manifest::lock_path(out, shard), "a shard")?);
            }
            existing.push((name, shard));
        }
    }
    Ok(Claimed {
        _dir_lock,
        held,
        existing,
    })
}

/// What the merged tables' parts hold, once written to the scratch directory.
struct Written {
    sums: Vec<FileSum>,
    counts: Vec<usize>,
    trial_ids: Vec<u64>,
    backends: BTreeSet<String>,
}

/// Each table's rows in trial order, written as one part in `scratch`.
fn write_scratch(
    scratch: &Path,
    file: &str,
    tables: &[(Vec<RecordBatch>, RowOrder)],
    provenance: &Provenance,
) -> anyhow::Result<Written> {
    let mut sums = Vec::new();
    let mut counts = Vec::new();
    let mut trial_ids = Vec::new();
    let mut backends = BTreeSet::new();
    for (table, (batches, index)) in TABLES.iter().zip(tables) {
        let merged = match batches.first() {
            Some(first) => {
                let order: Vec<(usize, usize)> = index.values().copied().collect();
                let columns = (0..first.num_columns())
                    .map(|c| {
                        let column: Vec<&dyn Array> =
                            batches.iter().map(|b| b.column(c).as_ref()).collect();
                        arrow_select::interleave::interleave(&column, &order)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                RecordBatch::try_new(first.schema(), columns)?
            }
            // A log may hold no event at all.
            None if *table == FEEDBACK => output::feedback::feedback_batch(&[]),
            None => anyhow::bail!("no {table} rows to merge"),
        };
        if *table == TRIALS {
            let ids: &UInt64Array = output::column(&merged, TRIALS, "trial_id")?;
            trial_ids = ids.values().to_vec();
            let b: &StringArray = output::column(&merged, TRIALS, "backend")?;
            backends.extend(b.iter().flatten().map(String::from));
        }
        let dir = scratch.join(table);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        sums.push(output::write_part(
            scratch, table, file, &merged, provenance,
        )?);
        counts.push(merged.num_rows());
    }
    Ok(Written {
        sums,
        counts,
        trial_ids,
        backends,
    })
}

/// The merged directory's manifest: one part of every trial written.
fn merged_manifest(
    data: &[Dataset],
    provenance: &Provenance,
    file: &str,
    sums: &[FileSum],
    trial_ids: Vec<u64>,
    backends: BTreeSet<String>,
) -> Manifest {
    let sweep = &data[0].sweep;
    let mut manifest = Manifest::new(
        &sweep.name,
        provenance.sweep_xxh3.clone(),
        None,
        sweep.planned(),
    );
    manifest.trace_cutoff = provenance.trace_cutoff;
    // Each condition was tuned inside one shard: the ladders only add up.
    manifest.ladder = data.iter().flat_map(|d| d.ladder()).cloned().collect();
    // So was each population trained.
    manifest.pbt = data.iter().flat_map(|d| d.decisions()).cloned().collect();
    let [trials_sum, curves_sum] = [sums[0].clone(), sums[1].clone()];
    let feedback_sums = (sums.len() == 4).then(|| [sums[2].clone(), sums[3].clone()]);
    manifest.parts.push(Part {
        file: file.to_string(),
        backend: backends.into_iter().collect::<Vec<_>>().join(", "),
        trial_ids,
        seconds: data.iter().flat_map(|d| d.parts()).map(|p| p.seconds).sum(),
        trials_sum,
        curves_sum,
        feedback_sums,
        host: joined(data.iter().flat_map(|d| d.parts()).map(|p| &p.host)),
        // When the newest of its results was computed.
        written: data
            .iter()
            .flat_map(|d| d.parts())
            .map(|p| p.written)
            .max()
            .unwrap_or(0),
        engine: joined(data.iter().flat_map(|d| d.parts()).map(|p| &p.engine)),
        trace_cutoff: provenance.trace_cutoff,
    });
    manifest
}

/// Replaces what the engine wrote in `out` before with the scratch's parts.
fn replace(
    out: &Path,
    existing: &[(String, Option<Shard>)],
    provenance: &Provenance,
    scratch: &Path,
    file: &str,
    tables: &[&str],
) -> anyhow::Result<()> {
    // Replace what the engine wrote there before, manifests first, so that
    // at no moment does the directory look complete with old and new parts.
    // Their parts are those of the sweeps their manifests name, and ours.
    let mut ids = vec![provenance.sweep_xxh3.clone()];
    for (name, _) in existing {
        let path = out.join(name);
        if let Ok(Some(m)) = Manifest::read(&path) {
            ids.push(m.sweep_xxh3);
        }
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
    }
    for (_, shard) in existing {
        dir::remove_parts(out, *shard, &ids)?;
    }
    for table in tables {
        let (from, to) = (scratch.join(table).join(file), out.join(table).join(file));
        std::fs::create_dir_all(out.join(table))
            .with_context(|| format!("creating {}", out.join(table).display()))?;
        std::fs::rename(&from, &to)
            .with_context(|| format!("moving {} to {}", from.display(), to.display()))?;
    }
    Ok(())
}

/// The distinct non-empty values, sorted, comma-separated.
fn joined<'a>(values: impl Iterator<Item = &'a String>) -> String {
    let set: BTreeSet<&str> = values
        .map(String::as_str)
        .filter(|v| !v.is_empty())
        .collect();
    set.into_iter().collect::<Vec<_>>().join(", ")
}
