//! Advisory locks on the files of a results directory, so that two writers
//! never share one manifest: each writer holds the lock of its own manifest
//! for its whole run, and the directory's lock for the moment it takes its
//! share (creating `sweep.toml`, checking the other manifests).
//!
//! The locks are `flock`s (through `std::fs::File::lock`), released by the
//! kernel when the process ends however it ends, so a killed run leaves no
//! stale lock. Lock files stay in place: deleting one would let a second
//! writer lock a new file while the first still holds the old one.

use super::parent;
use crate::sweep::InputError;
use anyhow::Context;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The lock of the whole directory, held briefly while a writer takes its share.
pub const DIR_LOCK: &str = ".hfsweep.lock";

/// A held lock; dropping it releases it, and a writer's signature with it
/// (so that no one is later named for a lock they no longer hold).
#[derive(Debug)]
pub struct Lock {
    file: File,
    signed: bool,
}

impl Drop for Lock {
    fn drop(&mut self) {
        if self.signed {
            let _ = self.file.set_len(0);
        }
    }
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

/// Whether `file` is the file at `path` (not one removed from there).
fn is_at(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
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
        if file.try_lock().is_ok() && !is_at(&file, path) {
            // Removed meanwhile: the one at the path now.
            file = open(path)?;
        }
        match file.try_lock() {
            Ok(()) => {
                let signed = sign(&mut file).is_ok();
                Ok(Lock { file, signed })
            }
            Err(TryLockError::WouldBlock) => Err(InputError::in_origin(
                parent(path).display(),
                format!(
                    "{what} is being written by {}; wait for it to finish, or write elsewhere",
                    holder(&mut file)
                ),
            )
            .into()),
            Err(TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("{}: cannot lock", path.display()))
            }
        }
    }

    /// Waits for the lock on `path`, which its holders keep for a moment
    /// (a claim) or for a while (a merge, or a writer stopped by its job
    /// scheduler): says at once whom it waits for, and again each minute;
    /// gives up (exit 2) after `timeout`, if one is given.
    pub fn wait(
        path: &Path,
        timeout: Option<Duration>,
        stop: Option<&AtomicBool>,
    ) -> anyhow::Result<Lock> {
        let mut file = open(path)?;
        let started = Instant::now();
        let mut next_line = Duration::ZERO;
        loop {
            match file.try_lock() {
                // A lock file removed meanwhile (a failed claim's directory)
                // locks nothing: open the one at the path again.
                Ok(()) if !is_at(&file, path) => {
                    file = open(path)?;
                    continue;
                }
                Ok(()) => break,
                Err(TryLockError::WouldBlock) => {}
                Err(TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("{}: cannot lock", path.display()))
                }
            }
            if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
                return Err(crate::error::Interrupted.into());
            }
            let waited = started.elapsed();
            let holder = holder(&mut file);
            if timeout.is_some_and(|t| waited >= t) {
                return Err(InputError::in_origin(parent(path).display(), format!("gave up after {} waiting for the directory's lock, held by {holder}; wait for it to finish, pass a longer --lock-timeout, or write elsewhere",
                    seconds(waited)
                ))
                .into());
            }
            if waited >= next_line {
                crate::say!(
                    "waiting for the lock of {}, held by {holder} (waited {} so far{})",
                    parent(path).display(),
                    seconds(waited),
                    timeout.map_or(String::new(), |t| format!(
                        ", giving up after {}",
                        seconds(t)
                    ))
                );
                next_line += WAIT_LINE;
            }
            std::thread::sleep(POLL);
        }
        // Who holds it is for others' messages: a file that cannot take
        // the signature (a full disk) still locks.
        let signed = sign(&mut file).is_ok();
        Ok(Lock { file, signed })
    }

    /// A reader's hold on the directory `dir`: shared with other readers,
    /// and waited for while a writer replaces what readers read (a merge,
    /// a `--force`, a claim). A directory without the lock file, or one this
    /// process may not lock (read-only media), is read without it.
    pub fn read(dir: &Path) -> Option<Lock> {
        let path = dir.join(DIR_LOCK);
        let mut file = File::open(&path).ok()?;
        let started = Instant::now();
        let mut next_line = Duration::ZERO;
        loop {
            match file.try_lock_shared() {
                Ok(()) => break,
                Err(TryLockError::WouldBlock) => {}
                Err(TryLockError::Error(_)) => return None,
            }
            if started.elapsed() >= next_line {
                crate::say!(
                    "waiting to read {}, which {} is writing (waited {} so far)",
                    dir.display(),
                    holder(&mut file),
                    seconds(started.elapsed())
                );
                next_line += WAIT_LINE;
            }
            std::thread::sleep(POLL);
        }
        Some(Lock {
            file,
            signed: false,
        })
    }

    /// Who holds the lock on `path` now, as they signed it; `None` if no one
    /// does (or there is no such lock file).
    pub fn holder(path: &Path) -> Option<String> {
        let mut file = OpenOptions::new().read(true).write(true).open(path).ok()?;
        match file.try_lock() {
            Err(TryLockError::WouldBlock) => Some(holder(&mut file)),
            // Free (released again when `file` closes), or not lockable.
            _ => None,
        }
    }
}

/// How often a waiting writer tries the lock, and says that it still waits.
const POLL: Duration = Duration::from_millis(50);
const WAIT_LINE: Duration = Duration::from_secs(60);

/// Who holds a lock, as its holder signed it, with how long it has held it.
fn holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.rewind().and_then(|()| file.read_to_string(&mut text));
    let text = text.trim();
    if text.is_empty() || signer_gone(text) {
        return "another process (a reader of the directory, or a writer starting)".into();
    }
    let since = text
        .rsplit_once("unix time ")
        .and_then(|(_, t)| t.trim_end_matches(')').parse::<u64>().ok());
    match since {
        Some(since) => {
            let held = crate::output::manifest::now().saturating_sub(since);
            format!("{text}, for {}", seconds(Duration::from_secs(held)))
        }
        None => text.to_string(),
    }
}

/// Whether a signature (`pid N on HOST …`) names a process of this host
/// that no longer runs: a writer killed before it could clear it.
fn signer_gone(text: &str) -> bool {
    let mut words = text.split_whitespace();
    let (Some("pid"), Some(pid), Some("on"), Some(on)) =
        (words.next(), words.next(), words.next(), words.next())
    else {
        return false;
    };
    let Ok(pid) = pid.parse::<i32>() else {
        return false;
    };
    #[cfg(unix)]
    {
        // SAFETY: kill with signal 0 only checks that the process exists.
        let gone = unsafe { libc::kill(pid, 0) } != 0
            && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH);
        on == host() && gone
    }
    #[cfg(not(unix))]
    {
        let _ = (pid, on);
        false
    }
}

/// A wait for reading: `0 s`, `45 s`, `3 min`, `2.5 h`.
fn seconds(d: Duration) -> String {
    match d.as_secs_f64() {
        s if s < 10.0 => format!("{s:.1} s"),
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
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

    #[test]
    fn a_waiter_whose_lock_file_is_removed_locks_the_one_at_the_path() {
        let dir = std::env::temp_dir().join(format!("hfsweep-relock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(".x.lock");
        let held = Lock::wait(&path, None, None).unwrap();
        let waiting = {
            let path = path.clone();
            std::thread::spawn(move || Lock::wait(&path, None, None).unwrap())
        };
        // Once the waiter has opened the file, it goes, as a failed claim's does.
        let opened = || {
            std::fs::read_dir("/proc/self/fd")
                .unwrap()
                .filter(|fd| {
                    std::fs::read_link(fd.as_ref().unwrap().path()).is_ok_and(|p| p == path)
                })
                .count()
        };
        let since = Instant::now();
        while opened() < 2 {
            assert!(
                since.elapsed() < Duration::from_secs(300),
                "the waiter never opened the lock file"
            );
            std::thread::yield_now();
        }
        std::fs::remove_file(&path).unwrap();
        drop(held);
        let second = waiting.join().unwrap();
        assert!(
            Lock::take(&path, "the run").is_err(),
            "the waiter holds a lock file no longer at its path"
        );
        drop(second);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
