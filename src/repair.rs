//! Parts a manifest does not list, judged by what they hold: a whole part of
//! this sweep and shard is adopted (a run stopped between writing a part and
//! listing it, or a manifest lost or damaged), a half-written pair of ours
//! is removed, and a file hfsweep did not write for this sweep is left where
//! it is and named. `hfsweep repair` rebuilds every shard's manifest so.

use crate::output::lock::{self, Lock};
use crate::output::manifest::{FileSum, Manifest, Part, Shard};
use crate::output::{self, plural, FEEDBACK, PATHS, TABLES, TRIALS};
use crate::sweep::{InputError, Sweep};
use anyhow::Context;
use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Why a listed part does not count.
#[derive(Debug)]
pub enum Bad {
    /// Missing, truncated, changed, or not of this sweep: its trials run again.
    Damaged(String),
    /// Not readable now (an I/O error): nothing can be said of it, so a
    /// writer stops rather than drop it.
    Unreadable(String),
}

/// Whether both files of a listed part are what the manifest says, and of
/// this sweep, holding exactly its listed trials.
pub fn check_part(out: &Path, id: &str, part: &Part) -> Result<(), Bad> {
    for &table in part.tables() {
        let path = out.join(table).join(&part.file);
        let bytes = read(&path)?;
        part.check(out, table, Some(&bytes)).map_err(Bad::Damaged)?;
        let (ids, _) = held(&path, table, &bytes, id).map_err(Bad::Damaged)?;
        if !output::holds_listed(table, &ids, &part.trial_ids) {
            return Err(Bad::Damaged(format!(
                "{}: does not hold the trials its manifest lists",
                path.display()
            )));
        }
    }
    Ok(())
}

fn read(path: &Path) -> Result<bytes::Bytes, Bad> {
    output::read_file(path)
        .map(bytes::Bytes::from)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Bad::Damaged(format!(
                "{}: listed in the manifest but missing",
                path.display()
            )),
            // Its trials run again; what is in its place is left.
            std::io::ErrorKind::InvalidInput => Bad::Damaged(format!(
                "{}: listed in the manifest, but {e} (left in place: move it out of the results directory)",
                path.display()
            )),
            _ => Bad::Unreadable(unreadable(path, &e)),
        })
}

/// An unlisted part's file: its bytes, `None` where there is none, or the
/// verdict on the whole part where it cannot be read or is not a file.
fn read_unlisted(path: &Path) -> Result<Option<bytes::Bytes>, Verdict> {
    match output::read_file(path) {
        Ok(bytes) => Ok(Some(bytes.into())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::InvalidInput => {
            Err(Verdict::Leave(format!("at {}, {e}", path.display())))
        }
        Err(e) => Err(Verdict::Stop(unreadable(path, &e))),
    }
}

fn unreadable(path: &Path, e: &std::io::Error) -> String {
    format!(
        "{}: cannot read: {e}; {}, then run again",
        path.display(),
        output::unreadable_remedy(e)
    )
}

/// Stops, before anything is changed, where a part file of `shard` that
/// `listed` does not list cannot be opened (permission denied): nothing can
/// be said of such a part, so no listed part is dropped for it either. (A
/// listed part's files are read, and judged so, before any is dropped.)
pub fn stop_if_unreadable(
    out: &Path,
    shard: Option<Shard>,
    listed: Option<&Manifest>,
) -> anyhow::Result<()> {
    let listed: HashSet<&str> = listed
        .iter()
        .flat_map(|m| m.parts.iter().map(|p| p.file.as_str()))
        .collect();
    let (files, _) = shard_files(out, shard);
    for file in files.iter().filter(|f| !listed.contains(f.as_str())) {
        for table in TABLES {
            let path = out.join(table).join(file);
            match output::open_file(&path) {
                Err(e)
                    if !matches!(
                        e.kind(),
                        std::io::ErrorKind::NotFound | std::io::ErrorKind::InvalidInput
                    ) =>
                {
                    anyhow::bail!("{} (nothing was changed)", unreadable(&path, &e))
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// The trials a part of sweep `id` holds, with its rows, or why it is not
/// such a part.
fn held(
    path: &Path,
    table: &str,
    bytes: &bytes::Bytes,
    id: &str,
) -> Result<(Vec<u64>, Vec<arrow_array::RecordBatch>), String> {
    if output::part_sweep_id(bytes).as_deref() != Some(id) {
        return Err(format!("{}: not a part of this sweep", path.display()));
    }
    output::read_parquet(path, bytes)
        .and_then(|batches| Ok((output::held_trials(&batches, table)?, batches)))
        .map_err(|e| format!("{e:#}"))
}

/// Drops from `manifest` every listed part whose files are missing,
/// truncated, changed or not of sweep `id`, removing those files unless
/// another sweep's run wrote them, so that their trials run again; returns
/// how many it dropped. A part that cannot be read now stops it, with
/// nothing dropped.
pub fn drop_damaged(
    out: &Path,
    id: &str,
    manifest: &mut Manifest,
    notes: &mut Vec<String>,
) -> anyhow::Result<usize> {
    // Every part judged before any is dropped.
    let mut verdicts = Vec::with_capacity(manifest.parts.len());
    for part in &manifest.parts {
        verdicts.push(match check_part(out, id, part) {
            Ok(()) => None,
            Err(Bad::Damaged(why)) => Some(why),
            Err(Bad::Unreadable(why)) => anyhow::bail!("{why} (nothing was changed)"),
        });
    }
    let mut dropped = 0;
    let parts = std::mem::take(&mut manifest.parts);
    for (part, verdict) in parts.into_iter().zip(verdicts) {
        let Some(why) = verdict else {
            manifest.parts.push(part);
            continue;
        };
        dropped += 1;
        notes.push(format!(
            "{why}; its {} run again",
            plural(part.trial_ids.len(), "trial")
        ));
        // Listed, so ours; but a part another sweep's run wrote there
        // stays, and so does whatever is not a file.
        for table in TABLES {
            let path = out.join(table).join(&part.file);
            let file = std::fs::metadata(&path).is_ok_and(|m| m.is_file());
            if file && output::file_sweep_id(&path).is_none_or(|theirs| theirs == id) {
                let _ = std::fs::remove_file(path);
            }
        }
    }
    Ok(dropped)
}

/// What to do with a part no manifest lists.
enum Verdict {
    Adopt(Box<Part>),
    /// Written by hfsweep for this sweep but not whole or not wanted: removed.
    Remove(String),
    /// Not hfsweep's for this sweep: left in place.
    Leave(String),
    /// Not readable now: nothing can be said of it, so nothing is changed.
    Stop(String),
}

/// Judges the unlisted part `file` of `out`: `share` is the trials its shard
/// may hold, `done` those already listed.
fn judge(
    out: &Path,
    sweep: &Sweep,
    file: &str,
    share: &HashSet<u64>,
    done: &HashSet<u64>,
) -> Verdict {
    let id = sweep.id();
    let id = id.as_str();
    let paths = [TABLES[0], TABLES[1]].map(|t| out.join(t).join(file));
    let mut files = Vec::new();
    for path in &paths {
        match read_unlisted(path) {
            Ok(bytes) => files.push(bytes),
            Err(verdict) => return verdict,
        }
    }
    let ours: Vec<bool> = files
        .iter()
        .map(|b| b.as_ref().and_then(output::part_sweep_id).as_deref() == Some(id))
        .collect();
    if !ours.contains(&true) {
        return Verdict::Leave("not a part hfsweep wrote for this sweep".into());
    }
    let [Some(trials), Some(curves)] = [&files[0], &files[1]] else {
        return Verdict::Remove(
            "one of its two files is missing (a run was stopped between writing them)".into(),
        );
    };
    if ours.contains(&false) {
        return Verdict::Remove("one of its two files is truncated or not of this sweep (a run was stopped while writing it)".into());
    }
    // Whole, and of this sweep: adopted if it holds what its shard would
    // write now; else kept for the user to judge (it may be the work of a
    // sweep file since changed).
    let mut ids = Vec::new();
    let mut sums = Vec::new();
    for ((&table, path), bytes) in TABLES.iter().zip(&paths).zip([trials, curves]) {
        let (held, rows) = match held(path, table, bytes, id) {
            Ok(held) => held,
            Err(why) => return Verdict::Leave(why),
        };
        if table == TRIALS {
            if let Err(e) = output::check_values(sweep, &rows) {
                return Verdict::Leave(format!("{e:#}, so it is not this sweep's"));
            }
        }
        ids.push(held);
        sums.push(FileSum::of(bytes));
    }
    if ids[0] != ids[1] {
        return Verdict::Leave("its two files hold different trials".into());
    }
    if let Some(t) = ids[0].iter().find(|t| !share.contains(t)) {
        return Verdict::Leave(format!(
            "holds trial {t}, which the sweep no longer gives its shard"
        ));
    }
    if ids[0].iter().any(|t| done.contains(t)) {
        return Verdict::Leave("holds trials another part already holds".into());
    }
    let feedback_sums = match log_sums(out, sweep, file, &ids[0]) {
        Ok(sums) => sums,
        Err(verdict) => return verdict,
    };
    let [trials_sum, curves_sum] = [sums[0].clone(), sums[1].clone()];
    let sums = (trials_sum, curves_sum, feedback_sums);
    Verdict::Adopt(Box::new(adopted(file, &paths[0], ids.swap_remove(0), sums)))
}

/// The part that adopts `file`, of trials `trial_ids`, from what its
/// trials file at `trials` says of it and the files' `sums`.
fn adopted(
    file: &str,
    trials: &Path,
    trial_ids: Vec<u64>,
    (trials_sum, curves_sum, feedback_sums): (FileSum, FileSum, Option<[FileSum; 2]>),
) -> Part {
    let metadata = |key: &str| output::file_key(trials, key).unwrap_or_default();
    let written = std::fs::metadata(trials)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_secs());
    Part {
        file: file.to_string(),
        backend: metadata("hfsweep.backend"),
        trial_ids,
        seconds: 0.0,
        trials_sum,
        curves_sum,
        feedback_sums,
        host: String::new(),
        written,
        engine: metadata("hfsweep.version"),
        trace_cutoff: metadata(output::CUTOFF_KEY).parse().ok(),
    }
}

/// The sums of an unlisted part's feedback log, where its trials record
/// their feedback: both files whole, of this sweep, and of its trials
/// `ids`. A part whose log is missing or cut short is removed (a run was
/// stopped between writing them), so that its trials run again with theirs.
fn log_sums(
    out: &Path,
    sweep: &Sweep,
    file: &str,
    ids: &[u64],
) -> Result<Option<[FileSum; 2]>, Verdict> {
    if !sweep.records() {
        return Ok(None);
    }
    let records: HashSet<u64> = sweep
        .trials
        .iter()
        .filter(|t| sweep.groups[sweep.cells[t.cell as usize].group].records)
        .map(|t| t.trial_id)
        .collect();
    if !ids.iter().any(|t| records.contains(t)) {
        return Ok(None);
    }
    let mut sums = Vec::new();
    for table in [FEEDBACK, PATHS] {
        let path = out.join(table).join(file);
        let Some(bytes) = read_unlisted(&path)? else {
            return Err(Verdict::Remove(format!(
                "its {table}/ file is missing (a run was stopped between writing its files)"
            )));
        };
        match held(&path, table, &bytes, &sweep.id()) {
            Ok((held, _)) if output::holds_listed(table, &held, ids) => {
                sums.push(FileSum::of(&bytes))
            }
            Ok(_) => {
                return Err(Verdict::Leave(format!(
                    "its {table}/ file holds other trials"
                )))
            }
            Err(_) if output::is_cut_short(&path) => {
                return Err(Verdict::Remove(format!(
                    "its {table}/ file is truncated (a run was stopped while writing it)"
                )))
            }
            Err(why) => return Err(Verdict::Leave(why)),
        }
    }
    Ok(Some(sums.try_into().expect("a sum of each")))
}

/// The names in `out`'s table directories that `shard` writes, temporary
/// files apart, sorted.
fn shard_files(out: &Path, shard: Option<Shard>) -> (BTreeSet<String>, Vec<PathBuf>) {
    let mut parts = BTreeSet::new();
    let mut temporary = Vec::new();
    for table in TABLES {
        for entry in std::fs::read_dir(out.join(table))
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !Manifest::owns(shard, &name) {
                continue;
            }
            match output::temporary_of(&name) {
                Some(_) => temporary.push(entry.path()),
                None => {
                    parts.insert(name);
                }
            }
        }
    }
    (parts, temporary)
}

/// Adds to `manifest` every whole part of its shard under `out` that it
/// does not list, removes the temporary files and half-written parts of its
/// shard's runs, and leaves any other file (naming it in `notes`).
pub fn adopt(
    out: &Path,
    sweep: &Sweep,
    share: &HashSet<u64>,
    cutoff: Option<f64>,
    manifest: &mut Manifest,
    notes: &mut Vec<String>,
) -> anyhow::Result<()> {
    let id = sweep.id();
    let (files, temporary) = shard_files(out, manifest.shard);
    let listed: HashSet<String> = manifest.parts.iter().map(|p| p.file.clone()).collect();
    let mut done: HashSet<u64> = manifest.written();
    // Every part judged before anything is changed: one that cannot be
    // read stops it all, as a listed one does.
    let mut verdicts = Vec::new();
    let mut cutoff = cutoff;
    for file in files.into_iter().filter(|f| !listed.contains(f)) {
        let verdict = match judge(out, sweep, &file, share, &done) {
            Verdict::Adopt(part) if part.trace_cutoff.zip(cutoff).is_some_and(|(a, b)| a != b) => {
                Verdict::Leave(format!(
                    "run with --trace-cutoff {:e}, and this run's is {:e}",
                    part.trace_cutoff.expect("zipped"),
                    cutoff.expect("zipped")
                ))
            }
            verdict => verdict,
        };
        match &verdict {
            Verdict::Stop(why) => anyhow::bail!("{why} (nothing was changed)"),
            Verdict::Adopt(part) => {
                done.extend(part.trial_ids.iter().copied());
                cutoff = cutoff.or(part.trace_cutoff);
            }
            _ => {}
        }
        verdicts.push((file, verdict));
    }
    for path in temporary {
        remove(&path)?;
    }
    for (file, verdict) in verdicts {
        // Named by the file that is there, its trials' if both are.
        let shown = TABLES
            .map(|t| out.join(t).join(&file))
            .into_iter()
            .find(|p| p.symlink_metadata().is_ok())
            .unwrap_or_else(|| out.join(TRIALS).join(&file));
        match verdict {
            Verdict::Stop(_) => unreachable!("stopped above"),
            Verdict::Adopt(part) => {
                notes.push(format!(
                    "{}: whole but not listed (a run was stopped before it could list it); adopted with its {}",
                    shown.display(),
                    plural(part.trial_ids.len(), "trial")
                ));
                manifest.parts.push(*part);
            }
            Verdict::Remove(why) => {
                notes.push(format!(
                    "{}: {why}; removed, and its trials run again",
                    shown.display()
                ));
                // Both halves of the part: ours whole, or cut short (a
                // Parquet file of another sweep stays).
                for table in TABLES {
                    let path = out.join(table).join(&file);
                    let ours = output::file_sweep_id(&path).as_deref() == Some(id.as_str());
                    if ours || output::is_cut_short(&path) {
                        remove(&path)?;
                    }
                }
            }
            Verdict::Leave(why) => notes.push(format!(
                "{}: {why}; left in place (move it out of the results directory)",
                shown.display()
            )),
        }
    }
    Ok(())
}

fn remove(path: &Path) -> anyhow::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("removing {}", path.display()))
        }
        _ => Ok(()),
    }
}

/// What `hfsweep repair` did.
pub struct Repaired {
    /// One line per shard.
    pub lines: Vec<String>,
    pub notes: Vec<String>,
}

/// Rebuilds every lost or damaged manifest of the results directory `out`
/// from the parts that verify, and adopts into the others the whole parts
/// they do not list; refuses while any writer holds the directory.
pub fn repair(out: &Path, lock_timeout: Option<Duration>) -> anyhow::Result<Repaired> {
    let sweep = directory_sweep(out)?;
    let _dir_lock = Lock::wait(&out.join(lock::DIR_LOCK), lock_timeout, None).map_err(input)?;
    let shards = shards_present(out)?;
    // Every shard's lock before any is rewritten: a running shard refuses
    // the repair before it has changed anything.
    let _held = shards
        .iter()
        .map(|&shard| Lock::take(&Manifest::lock_path(out, shard), "that shard"))
        .collect::<anyhow::Result<Vec<Lock>>>()?;
    let mut notes = Vec::new();
    let lines = shards
        .into_iter()
        .map(|shard| repair_shard(out, &sweep, shard, &mut notes))
        .collect::<anyhow::Result<Vec<String>>>()?;
    if lines.is_empty() {
        return Err(
            InputError::in_origin(out.display(), "no manifest and no part to repair from").into(),
        );
    }
    // A rebuilt manifest keeps no population's decisions, so the lineage
    // made from them would outlive them: the next run makes it anew.
    let lineage = out.join(output::LINEAGE);
    if sweep.trains_populations() && lineage.exists() {
        std::fs::remove_file(&lineage)
            .with_context(|| format!("removing {}", lineage.display()))?;
        notes.push(format!("{}: removed; `run --resume` makes it again from the decisions kept (a population whose decisions a rebuilt manifest lost trains again, to the same decisions)", lineage.display()));
    }
    Ok(Repaired { lines, notes })
}

/// A failure the user can fix by hand, as an input error.
fn input(e: anyhow::Error) -> anyhow::Error {
    InputError::new(format!("{e:#}")).into()
}

/// The sweep the directory was run with, from its `sweep.toml`.
fn directory_sweep(out: &Path) -> anyhow::Result<Sweep> {
    let sweep_path = out.join("sweep.toml");
    let text = std::fs::read_to_string(&sweep_path).map_err(|e| {
        InputError::in_origin(sweep_path.display(), format!("cannot read ({e}); repair needs the sweep the directory was run with: put its sweep file back there as sweep.toml"))
    })?;
    Ok(Sweep::parse(&text, &sweep_path.display().to_string())?)
}

/// The shards of the directory: those of the manifests there, and of the
/// parts whose shard count is the manifests' (a stray file of another count
/// is not a shard of this directory). Refused if parts of several shard
/// counts are there and no manifest says which are the directory's.
fn shards_present(out: &Path) -> anyhow::Result<Vec<Option<Shard>>> {
    let mut shards = BTreeSet::new();
    for entry in std::fs::read_dir(out)
        .map_err(|e| input(e.into()))?
        .flatten()
    {
        if let Some(shard) = Manifest::shard_of(&entry.file_name().to_string_lossy()) {
            shards.insert(shard.map(|s| (s.n, s.k)));
        }
    }
    let counts: BTreeSet<Option<u32>> = shards.iter().map(|s| s.map(|(n, _)| n)).collect();
    for table in TABLES {
        for entry in std::fs::read_dir(out.join(table))
            .into_iter()
            .flatten()
            .flatten()
        {
            if let Some(shard) = Manifest::shard_of_part(&entry.file_name().to_string_lossy()) {
                if counts.is_empty() || counts.contains(&shard.map(|s| s.n)) {
                    shards.insert(shard.map(|s| (s.n, s.k)));
                }
            }
        }
    }
    let found: BTreeSet<Option<u32>> = shards.iter().map(|s| s.map(|(n, _)| n)).collect();
    if found.len() > 1 {
        let named: Vec<String> = found
            .into_iter()
            .map(|n| Shard::describe(n.map(|n| Shard { k: 1, n })))
            .collect();
        return Err(InputError::in_origin(out.display(), format!("holds parts of {} and no manifest says which are its own; move the others out of the directory, then repair it",
            named.join(" and ")
        ))
        .into());
    }
    Ok(shards
        .into_iter()
        .map(|s| s.map(|(n, k)| Shard { k, n }))
        .collect())
}

/// One shard's manifest checked, rebuilt or adopted into; its line of the
/// report.
fn repair_shard(
    out: &Path,
    sweep: &Sweep,
    shard: Option<Shard>,
    notes: &mut Vec<String>,
) -> anyhow::Result<String> {
    let path = Manifest::path(out, shard);
    let holds = |t: &crate::sweep::Trial| shard.is_none_or(|s| s.holds(t.deal));
    let share: HashSet<u64> = sweep
        .trials
        .iter()
        .filter(|t| holds(t))
        .map(|t| t.trial_id)
        .collect();
    let planned = sweep.planned_in(holds);
    let fresh = || Manifest::new(&sweep.name, sweep.id(), shard, planned);
    let loaded = Manifest::read_or_damage(&path)?;
    stop_if_unreadable(out, shard, loaded.as_ref().ok().and_then(Option::as_ref))?;
    let (mut manifest, state) = match loaded {
        Ok(Some(m)) => (m, "checked"),
        Ok(None) => (fresh(), "lost"),
        Err(why) => {
            notes.push(format!("{}: {why}", path.display()));
            (fresh(), "damaged")
        }
    };
    if manifest.sweep_xxh3 != sweep.id() {
        return Err(InputError::in_origin(path.display(), format!("was written for another sweep than the directory's sweep.toml: if the manifest came from another directory, move it away and run `hfsweep repair {}` again, which rebuilds it from the parts that verify; if sweep.toml was replaced, put back the sweep file the parts were run with",
            out.display()
        ))
        .into());
    }
    let before = notes.len();
    let dropped = drop_damaged(out, &sweep.id(), &mut manifest, notes)?;
    let listed = manifest.parts.len();
    // The listed parts' cutoff, or the first adopted part's: the readers
    // refuse to pool parts of two.
    let cutoff = crate::output::manifest::one_cutoff(&manifest.parts)
        .ok()
        .flatten();
    adopt(out, sweep, &share, cutoff, &mut manifest, notes)?;
    let adopted = manifest.parts.len() - listed;
    if state == "lost" && adopted == 0 {
        // Nothing to list: no manifest is written for it.
        return Ok(format!(
            "{}: lost; no part of it verifies, so none is written (see the warnings)",
            path.display()
        ));
    }
    if state != "checked" || adopted + dropped > 0 {
        manifest.save(out).map_err(input)?;
    }
    let trials: usize = manifest.parts.iter().map(|p| p.trial_ids.len()).sum();
    Ok(format!(
        "{}: {state}; {} adopted, {} dropped, {} of {} trials listed{}",
        path.display(),
        plural(adopted, "part"),
        dropped,
        trials,
        planned,
        if notes.len() > before {
            " (see the warnings)"
        } else {
            ""
        }
    ))
}
