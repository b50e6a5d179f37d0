//! A results directory as its writers (`run`, `merge`, `repair`) share it:
//! creating it safely, telling the engine's scratch from results, and
//! removing the parts a writer replaces.

use super::lock;
use super::manifest::{Manifest, Shard};
use super::TABLES;
use crate::sweep::InputError;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Where `merge` writes its files before they move into place.
pub const SCRATCH: &str = ".merging";

/// Whether the directory `out` exists and holds anything besides the
/// engine's scratch: lock files, temporary files, a killed merge's
/// `.merging/`, and table directories holding nothing else.
pub fn holds_files(out: &Path) -> Result<bool, InputError> {
    match std::fs::read_dir(out) {
        Ok(entries) => Ok(entries.flatten().any(|e| !scratch(&e))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(InputError::in_origin(
            out.display(),
            format!("cannot read the output directory: {e}"),
        )),
    }
}

/// Whether an entry of a results directory is the engine's scratch (see
/// [`holds_files`]).
pub fn scratch(entry: &std::fs::DirEntry) -> bool {
    let name = entry.file_name().to_string_lossy().into_owned();
    let temporary = super::temporary_of(&name).is_some();
    if lock::is_lock(&name) || temporary || name == SCRATCH {
        return true;
    }
    TABLES.contains(&name.as_str())
        && entry.file_type().is_ok_and(|t| t.is_dir())
        && std::fs::read_dir(entry.path())
            .is_ok_and(|mut inside| inside.all(|e| e.is_ok_and(|e| scratch(&e))))
}

/// The longest path a name may have here (PATH_MAX, less the final NUL).
#[cfg(unix)]
const PATH_MAX: usize = libc::PATH_MAX as usize - 1;
#[cfg(not(unix))]
const PATH_MAX: usize = 259;

/// Refuses, before anything is created, an output directory in which one of
/// the longest files the engine writes (`longest`, relative to it) would
/// have a path the system cannot hold.
pub fn fits_paths(out: &Path, longest: &[&str]) -> Result<(), InputError> {
    for name in longest {
        let path = out.join(name);
        let len = path.as_os_str().len();
        if len > PATH_MAX {
            return Err(InputError::in_origin(out.display(), format!("too long a path for its files ({} has {len} bytes; the system allows {PATH_MAX}); choose a shorter --out",
                path.display()
            )));
        }
    }
    Ok(())
}

/// Refuses an output path with `..` below a directory that does not exist
/// (`X/new/..`): the system would create `X/new` and then write into `X`,
/// which the emptiness and containment checks did not look at.
pub fn plain_path(out: &Path) -> Result<(), InputError> {
    let mut prefix = PathBuf::new();
    let mut exists = true;
    for c in out.components() {
        if !exists && c == std::path::Component::ParentDir {
            return Err(InputError::in_origin(
                out.display(),
                format!(
                    "`..` after {}, which does not exist; give the directory's own path",
                    prefix.display()
                ),
            ));
        }
        prefix.push(c);
        exists = exists && prefix.exists();
    }
    Ok(())
}

/// Creates the output directory, or refuses (exit 2, naming the path and
/// what failed) leaving nothing behind: the directories it made are removed.
pub fn create_output(out: &Path) -> Result<(), InputError> {
    plain_path(out)?;
    let refuse = |e: std::io::Error, what: &str| {
        InputError::in_origin(out.display(), format!("{what}: {e}"))
    };
    match std::fs::metadata(out) {
        Ok(m) if m.is_dir() => return Ok(()),
        Ok(_) => {
            return Err(InputError::in_origin(
                out.display(),
                "exists and is not a directory; choose another --out",
            ))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(refuse(e, "cannot use the output directory")),
    }
    let missing: Vec<&Path> = out
        .ancestors()
        .filter(|a| !a.as_os_str().is_empty() && !a.exists())
        .collect();
    std::fs::create_dir_all(out).map_err(|e| {
        for dir in &missing {
            let _ = std::fs::remove_dir(dir);
        }
        refuse(e, "cannot create the output directory")
    })
}

/// Removes every part of `shard` that hfsweep wrote for one of the sweeps
/// `ids` (any other file of a part's name stays), and its temporary files.
pub fn remove_parts(out: &Path, shard: Option<Shard>, ids: &[String]) -> anyhow::Result<()> {
    for table in TABLES {
        let dir = out.join(table);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let ours = super::temporary_of(&name).is_some()
                || super::file_sweep_id(&entry.path()).is_some_and(|id| ids.contains(&id));
            if Manifest::owns(shard, &name) && ours {
                std::fs::remove_file(entry.path())
                    .with_context(|| format!("removing {}", entry.path().display()))?;
            }
        }
    }
    Ok(())
}
