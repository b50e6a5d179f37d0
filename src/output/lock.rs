//! Advisory locks on the files of a results directory, so that two writers
//! never share one manifest: each writer holds the lock of its own manifest
//! for its whole run, and the directory's lock for the moment it takes its
//! share (creating `sweep.toml`, checking the other manifests).
//!
//! The locks are `flock`s (through `std::fs::File::lock`), released by the
//! kernel when the process ends however it ends, so a killed run leaves no
//! stale lock. Lock files stay in place: deleting one would let a second
//! writer lock a new file while the first still holds the old one.

use crate::sweep::InputError;
use anyhow::Context;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock of the whole directory, held briefly while a writer takes its share.
pub const DIR_LOCK: &str = ".hfsweep.lock";

/// A held lock; dropping it releases it.
#[derive(Debug)]
pub struct Lock {
    _file: File,
}

fn open(path: &Path) -> anyhow::Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("{}: cannot open the lock file", path.display()))
}

/// Writes who holds the lock into its file, for a refused writer to name.
fn sign(file: &mut File) -> std::io::Result<()> {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    file.set_len(0)?;
    file.rewind()?;
    writeln!(
        file,
        "pid {} on {} (since unix time {since})",
        std::process::id(),
        host()
    )?;
    file.sync_data()
}

/// This machine's name, for a holder's description.
fn host() -> String {
    std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::fs::read_to_string("/proc/sys/kernel/hostname").ok())
        .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "this host".into())
}

impl Lock {
    /// Takes the lock on `path` now, or refuses (exit 2) naming its holder.
    /// `what` says what the lock guards, for the message.
    pub fn take(path: &Path, what: &str) -> anyhow::Result<Lock> {
        let mut file = open(path)?;
        match file.try_lock() {
            Ok(()) => {
                sign(&mut file)
                    .with_context(|| format!("{}: cannot write the lock file", path.display()))?;
                Ok(Lock { _file: file })
            }
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let holder = if holder.is_empty() {
                    "another process"
                } else {
                    holder
                };
                Err(InputError::new(format!(
                    "{}: {what} is being written by {holder}; wait for it to finish, or write elsewhere",
                    parent(path).display()
                ))
                .into())
            }
            Err(TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("{}: cannot lock", path.display()))
            }
        }
    }

    /// Waits for the lock on `path`: for locks held only for a moment.
    pub fn wait(path: &Path) -> anyhow::Result<Lock> {
        let mut file = open(path)?;
        file.lock()
            .with_context(|| format!("{}: cannot lock", path.display()))?;
        sign(&mut file)
            .with_context(|| format!("{}: cannot write the lock file", path.display()))?;
        Ok(Lock { _file: file })
    }
}

fn parent(path: &Path) -> PathBuf {
    path.parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// Whether a file name in a results directory is one of hfsweep's lock files.
pub fn is_lock(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".lock")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid() {
        let dir = std::env::temp_dir().join(format!("hfsweep-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(".x.lock");
        let held = Lock::take(&path, "the run").unwrap();
        let e = Lock::take(&path, "the run").unwrap_err();
        assert!(e.downcast_ref::<InputError>().is_some(), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("pid {}", std::process::id())),
            "{msg}"
        );
        drop(held);
        Lock::take(&path, "the run").unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
