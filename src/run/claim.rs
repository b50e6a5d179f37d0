//! A run's claim on its share of an output directory, before any work:
//! the directory made and locked, every manifest checked against the sweep
//! and the shard count, the listed parts verified (or, with --force, this
//! shard's removed), unlisted parts judged, and the trials still to run.

use super::{Cancel, RunOptions};
use crate::output::dir::{create_output, fits_paths, holds_files, remove_parts, scratch};
use crate::output::lock::{self, Lock};
use crate::output::manifest::{Manifest, Shard};
use crate::output::{self, TABLES, TRIALS};
use crate::sweep::{InputError, Sweep, Trial};
use anyhow::Context;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// A run's hold on its share of an output directory: the lock of its
/// manifest, the manifest as verified, and the trials still to run.
pub struct Claim {
    pub(super) out: PathBuf,
    pub(super) manifest: Manifest,
    /// Trials of the share a whole run writes (`Sweep::planned_in`).
    pub(super) share: usize,
    /// The share's trials of groups that do not tune, not yet written.
    pub(super) todo: Vec<Trial>,
    /// The share's trials of tuned groups, written or not: which run is
    /// decided as they run.
    pub(super) tuned: Vec<Trial>,
    /// The share's trials of population-trained groups (members and
    /// finals), written or not: a population whose members and decisions
    /// are not all written trains again, then its finals run.
    pub(super) members: Vec<Trial>,
    /// What the claim found wrong and will redo, one line each.
    pub notes: Vec<String>,
    /// The trials of the sweep the directory was run with, where this one
    /// grows it.
    pub grew: Option<usize>,
    pub(super) _lock: Lock,
}

/// Takes this run's share of `out`, before any work: creates the directory,
/// locks this shard's manifest (refusing if another writer holds it), makes
/// sure every manifest there is of this sweep and shard count, and with
/// `--resume` verifies every listed part, dropping those that fail so their
/// trials run again; with `--force` removes this shard's earlier results.
pub fn claim(out: &Path, sweep: &Sweep, opts: &RunOptions) -> anyhow::Result<Claim> {
    let longest = Manifest::part_file(opts.shard, 99_999);
    let lock = format!(".{}.lock", Manifest::file_name(opts.shard));
    fits_paths(
        out,
        &[
            // `feedback`: the longest table's name.
            &format!(
                "{}/{}",
                output::FEEDBACK,
                output::longest_temporary(&longest)
            ),
            &lock,
        ],
    )?;
    let created = std::fs::symlink_metadata(out).is_err();
    create_output(out)?;
    let dir_lock = Lock::wait(
        &out.join(lock::DIR_LOCK),
        opts.lock_timeout,
        opts.stop.as_ref().map(Cancel::flag),
    )
    .map_err(|e| match e.downcast_ref::<crate::error::Interrupted>() {
        Some(_) => e,
        None => as_input(e),
    });
    let claimed = dir_lock.and_then(|_held| {
        // A claim that fails in a directory it created (a full disk, say)
        // leaves nothing behind, unless another writer came meanwhile.
        claim_in(out, sweep, opts).inspect_err(|_| {
            if created && holds_only_claims(out) {
                let _ = std::fs::remove_dir_all(out);
            }
        })
    });
    if claimed.is_err() && created {
        // Failed before its lock file could be made: an empty directory.
        let _ = std::fs::remove_dir(out);
    }
    claimed
}

/// Whether `out` holds nothing but what a claim writes before any trial:
/// scratch, `sweep.toml`, and manifests that list no part; and no other
/// writer holds one of its shards' locks. (Called under the directory's lock.)
fn holds_only_claims(out: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(out) else {
        return false;
    };
    entries.flatten().all(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        if lock::is_lock(&name) && name != lock::DIR_LOCK && Lock::holder(&e.path()).is_some() {
            return false;
        }
        let empty_manifest = Manifest::shard_of(&name).is_some()
            && Manifest::read(&e.path()).is_ok_and(|m| m.is_none_or(|m| m.parts.is_empty()));
        name == "sweep.toml" || empty_manifest || scratch(&e)
    })
}

fn claim_in(out: &Path, sweep: &Sweep, opts: &RunOptions) -> anyhow::Result<Claim> {
    // Both locks (the directory's is the caller's) before anything is
    // written: a refused run changes nothing.
    let held = own_lock(out, opts)?;
    if holds_files(out)? && !opts.resume && !opts.force {
        return Err(refused(format!(
            "{}: the output directory is not empty; pass --resume to continue the run there, --force to replace its results, or choose another --out",
            out.display()
        )));
    }
    for table in TABLES {
        let dir = out.join(table);
        if dir.exists() && !dir.is_dir() {
            return Err(refused(format!(
                "{}: exists and is not a directory; an hfsweep results directory keeps its {table} there",
                dir.display()
            )));
        }
    }
    // Other writers: their manifests, by name, so that a damaged one counts
    // too, and the locks of running ones, whose manifest may have gone.
    // (Under the directory's lock no claim can take a lock meanwhile.)
    let own = Manifest::file_name(opts.shard);
    let (others, running) = other_writers(out, opts, &own)?;
    check_cutoff(out, opts, &own, &others)?;
    let (write_sweep, grew) = sweep_to_write(out, sweep, opts, &own, &others, &running)?;
    if write_sweep {
        output::write_file_atomic(&out.join("sweep.toml"), sweep.source.as_bytes())
            .map_err(as_input)?;
    }
    for table in output::tables(sweep.records()) {
        let dir = out.join(table);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(as_input)?;
    }
    let holds = |t: &Trial| opts.shard.is_none_or(|s| s.holds(t.deal));
    let share: Vec<Trial> = sweep.trials.iter().filter(|t| holds(t)).copied().collect();
    let planned = sweep.planned_in(holds);
    let (manifest, notes) = own_manifest(out, sweep, opts, &share, planned)?;
    let done = manifest.written();
    let (members, rest): (Vec<Trial>, Vec<Trial>) = share.iter().partition(|t| {
        sweep.groups[sweep.cells[t.cell as usize].group]
            .pbt
            .is_some()
    });
    let (tuned, plain): (Vec<Trial>, Vec<Trial>) = rest
        .into_iter()
        .partition(|t| sweep.cells[t.cell as usize].tuned.is_some());
    let todo = plain
        .into_iter()
        .filter(|t| !done.contains(&t.trial_id))
        .collect();
    Ok(Claim {
        out: out.to_path_buf(),
        manifest,
        share: planned,
        todo,
        tuned,
        members,
        notes,
        grew: grew.filter(|&n| n != sweep.planned()),
        _lock: held,
    })
}

/// An error about the directory, shown as the user's to fix (exit 2).
fn as_input(e: anyhow::Error) -> anyhow::Error {
    InputError::new(format!("{e:#}")).into()
}

fn refused(message: String) -> anyhow::Error {
    InputError::new(message).into()
}

/// This run's (or shard's) manifest lock.
fn own_lock(out: &Path, opts: &RunOptions) -> anyhow::Result<Lock> {
    let what = match opts.shard {
        Some(s) => format!("shard {}/{}", s.k, s.n),
        None => "the run".into(),
    };
    Lock::take(&Manifest::lock_path(out, opts.shard), &what).map_err(|e| {
        if e.downcast_ref::<InputError>().is_some() {
            e
        } else {
            as_input(e)
        }
    })
}

/// The other shards' manifests in `out` (names), and the shards running
/// now, each with who runs it; refused if another shard count wrote there.
fn other_writers(
    out: &Path,
    opts: &RunOptions,
    own: &str,
) -> anyhow::Result<(Vec<String>, Vec<String>)> {
    let mut others = Vec::new();
    // The shards running now, each with who runs it.
    let mut running = Vec::new();
    for entry in std::fs::read_dir(out)
        .map_err(|e| as_input(e.into()))?
        .flatten()
    {
        let mut name = entry.file_name().to_string_lossy().into_owned();
        if let Some(manifest) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".lock")) {
            if Manifest::shard_of(manifest).is_none() {
                continue;
            }
            match Lock::holder(&entry.path()) {
                Some(holder) if manifest != own => running.push(format!("{manifest} by {holder}")),
                _ => continue,
            }
            name = manifest.to_string();
        }
        if name == own || others.contains(&name) {
            continue;
        }
        if let Some(shard) = Manifest::shard_of(&name) {
            if shard.map(|s| s.n) != opts.shard.map(|s| s.n) {
                return Err(refused(format!(
                    "{}: holds {} results ({name}) and this run is {}: their trials would overlap; use another --out",
                    out.display(),
                    Shard::describe(shard),
                    Shard::describe(opts.shard)
                )));
            }
            others.push(name);
        }
    }
    Ok((others, running))
}

/// Whether the run writes its sweep.toml into `out`, and the trial count
/// of the sweep it grows, if it grows one. The directory's sweep may be
/// replaced by one that grows it: one that keeps every trial written
/// there, by meaning, and may add more.
fn sweep_to_write(
    out: &Path,
    sweep: &Sweep,
    opts: &RunOptions,
    own: &str,
    others: &[String],
    running: &[String],
) -> anyhow::Result<(bool, Option<usize>)> {
    let sweep_file = out.join("sweep.toml");
    let mut grew = None;
    let write_sweep = match std::fs::read_to_string(&sweep_file) {
        Ok(text) if text == sweep.source => false,
        // A running shard runs the sweep the directory holds, to its end;
        // the same file but for comments and layout is that sweep, kept.
        Ok(text) if !running.is_empty() && same_document(&text, &sweep.source) => false,
        Ok(text) if !running.is_empty() => {
            return Err(refused(format!(
                "{}: its sweep.toml is being run ({}), and {} differs from it; a directory's sweep file changes only while no shard runs. Wait for {} to finish, or run into another --out. What differs:\n{}",
                out.display(),
                running.join("; "),
                sweep.origin,
                if running.len() == 1 { "it" } else { "them" },
                crate::sweep::diff_lines(&text, &sweep.source).join("\n")
            )))
        }
        Ok(text) if opts.resume || !others.is_empty() => {
            let what = if opts.resume {
                "resume with the sweep file it was run with, or run into another --out".to_string()
            } else {
                format!(
                    "other shards there ({}) keep their results, so use another --out",
                    others.join(", ")
                )
            };
            let origin = sweep_file.display().to_string();
            let earlier = Sweep::parse(&text, &origin).map_err(|e| {
                refused(format!("{e}\n(the sweep the directory was run with no longer reads; {what})"))
            })?;
            // Every shard's written trials, this one's but under --force; a
            // shard whose manifest does not read (or is gone while it runs)
            // counts as having written them all.
            let written = written_trials(out, others, (!opts.force).then_some(own))
                .unwrap_or_else(|| earlier.trials.iter().map(|t| t.trial_id).collect());
            earlier
                .check_grows_into(sweep, &written)
                .map_err(|e| refused(format!("{}: was run with another sweep: {e}\n{what}", out.display())))?;
            grew = Some(earlier.planned());
            true
        }
        Ok(_) => true,
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(refused(format!("{}: cannot read: {e}", sweep_file.display())))
        }
        Err(_) if opts.resume && holds_files(out)? => {
            return Err(refused(format!(
                "{}: has no sweep.toml, so it is not an hfsweep run to resume; choose another --out or pass --force",
                out.display()
            )))
        }
        Err(_) => true,
    };
    Ok((write_sweep, grew))
}

/// Refuses a run at another trace cutoff than the parts already in `out`
/// (every shard's, this one's but under --force), whose results it would
/// mix with its own.
fn check_cutoff(out: &Path, opts: &RunOptions, own: &str, others: &[String]) -> anyhow::Result<()> {
    let Some(ours) = opts.trace_cutoff else {
        return Ok(());
    };
    let mut names: Vec<&str> = others.iter().map(String::as_str).collect();
    if !opts.force {
        names.push(own);
    }
    for name in names {
        // A damaged manifest is judged later, part by part.
        let Ok(Ok(Some(m))) = Manifest::read_or_damage(&out.join(name)) else {
            continue;
        };
        let cutoffs = m
            .trace_cutoff
            .into_iter()
            .chain(m.parts.iter().filter_map(|p| p.trace_cutoff));
        if let Some(theirs) = cutoffs.into_iter().find(|&c| c != ours) {
            return Err(refused(format!(
                "{}: its parts ({name}) were run with --trace-cutoff {theirs:e}, and this run's is {ours:e}; results at two cutoffs differ and would be mixed: run with --trace-cutoff {theirs:e}, or into another --out",
                out.display()
            )));
        }
    }
    Ok(())
}

/// Whether two sweep files say the same, comments, layout, the spelling of
/// numbers and the order of keys apart.
fn same_document(a: &str, b: &str) -> bool {
    match (a.parse::<toml::Table>(), b.parse::<toml::Table>()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The run's manifest as its parts verify (or rebuilt from them), with the
/// parts no manifest lists adopted, and what it noticed on the way.
fn own_manifest(
    out: &Path,
    sweep: &Sweep,
    opts: &RunOptions,
    share: &[Trial],
    planned: usize,
) -> anyhow::Result<(Manifest, Vec<String>)> {
    let mut notes = Vec::new();
    if opts.force {
        remove_own(out, opts.shard, sweep.id())?;
    }
    let fresh = Manifest::new(&sweep.name, sweep.id(), opts.shard, planned);
    let path = Manifest::path(out, opts.shard);
    let loaded = Manifest::read_or_damage(&path)?;
    crate::repair::stop_if_unreadable(
        out,
        opts.shard,
        loaded.as_ref().ok().and_then(Option::as_ref),
    )?;
    let mut manifest = match loaded {
        Ok(Some(m)) => verify(out, sweep, m, share, planned, &mut notes)?,
        Ok(None) => fresh,
        Err(why) => {
            notes.push(format!(
                "{}: {why}; rebuilt from the parts that verify",
                path.display()
            ));
            fresh
        }
    };
    let ids: HashSet<u64> = share.iter().map(|t| t.trial_id).collect();
    crate::repair::adopt(
        out,
        sweep,
        &ids,
        opts.trace_cutoff,
        &mut manifest,
        &mut notes,
    )?;
    // Recorded before any part is, so that a shard started beside it at
    // another cutoff is refused too.
    manifest.trace_cutoff = opts.trace_cutoff.or(manifest.trace_cutoff);
    manifest.save(out).map_err(as_input)?;
    Ok((manifest, notes))
}

/// The trials written by the shards whose manifests are `others` and, if
/// given, this run's `own`; `None` if another's manifest does not read or
/// is gone while its shard runs. (This run's own may not exist yet.)
fn written_trials(out: &Path, others: &[String], own: Option<&str>) -> Option<HashSet<u64>> {
    let mut written = HashSet::new();
    let mut add =
        |m: Manifest| written.extend(m.parts.iter().flat_map(|p| p.trial_ids.iter().copied()));
    for name in others {
        add(Manifest::read(&out.join(name)).ok()??);
    }
    if let Some(own) = own {
        if let Some(m) = Manifest::read(&out.join(own)).ok()? {
            add(m);
        }
    }
    // A shard whose manifest is lost, with parts left that a resume would
    // adopt: its trials are written too, but which is not known.
    if lost_with_parts(out) {
        return None;
    }
    Some(written)
}

/// Whether `out`'s trials table holds a part of a shard that has no manifest.
fn lost_with_parts(out: &Path) -> bool {
    std::fs::read_dir(out.join(TRIALS)).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            Manifest::shard_of_part(&name).is_some_and(|shard| !Manifest::path(out, shard).exists())
        })
    })
}

/// A loaded manifest checked against the sweep and the files: ids outside
/// this run's share are refused; a part whose files are missing, truncated,
/// changed or of another sweep is dropped (its files deleted) so that its
/// trials run again.
fn verify(
    out: &Path,
    sweep: &Sweep,
    mut manifest: Manifest,
    share: &[Trial],
    planned: usize,
    notes: &mut Vec<String>,
) -> anyhow::Result<Manifest> {
    let path = Manifest::path(out, manifest.shard);
    let id = sweep.id();
    if manifest.sweep_xxh3 != id {
        return Err(InputError::in_origin(path.display(), "was written for another sweep than this one (was sweep.toml edited?); rerun with --force or use another --out")
        .into());
    }
    let ours: HashSet<u64> = share.iter().map(|t| t.trial_id).collect();
    let in_sweep = sweep.by_id();
    let mut seen = HashSet::new();
    for part in &manifest.parts {
        for t in &part.trial_ids {
            let tuned = in_sweep
                .get(t)
                .is_some_and(|t| sweep.cells[t.cell as usize].tuned.is_some());
            if !ours.contains(t) && tuned && manifest.shard.is_some() {
                return Err(
                    InputError::new(crate::output::manifest::dealt_by_place(&path, *t)).into(),
                );
            }
            if !ours.contains(t) {
                return Err(InputError::in_origin(path.display(), format!("lists trial {t}, which is not one of this run's {planned} trials: the sweep no longer holds it (was it shrunk after that trial was written?). Resume with a sweep file that holds it (the one it was run with; a sweep may grow back), or run into another --out",
                ))
                .into());
            }
            if !seen.insert(*t) {
                return Err(InputError::in_origin(path.display(), format!("lists trial {t} twice; the manifest is damaged: run `hfsweep repair {}` to rebuild it from the parts that verify",
                    out.display()
                ))
                .into());
            }
        }
    }
    crate::repair::drop_damaged(out, &id, &mut manifest, notes)?;
    // A grown sweep gives this shard more trials.
    manifest.trials = planned;
    Ok(manifest)
}

/// With `--force`: this shard's manifest, then every file its runs write
/// (the parts it lists, which are all named as its parts, temporary files,
/// parts a killed run left), and nothing else: other shards' results and the
/// user's files stay.
fn remove_own(out: &Path, shard: Option<Shard>, id: String) -> anyhow::Result<()> {
    let path = Manifest::path(out, shard);
    // This sweep's parts, and those of the sweep the manifest was run with.
    let mut ids = vec![id];
    if let Ok(Some(m)) = Manifest::read(&path) {
        ids.push(m.sweep_xxh3);
    }
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(InputError::in_origin(path.display(), format!("cannot remove: {e}")).into())
        }
        _ => {}
    }
    remove_parts(out, shard, &ids)
}
