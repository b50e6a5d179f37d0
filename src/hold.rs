//! Holds for tests: a run built with the `test-hooks` feature stops at a
//! named point and waits there, so that a test signals or kills it at a
//! known place instead of after a guessed time, which a faster or busier
//! machine than the test's author's reaches at another place. Only builds
//! that take the dev-dependencies have the feature (tests, benches); the
//! others, `cargo build` and `cargo install` among them, compile [`at`] to
//! nothing.
//!
//! `HFSWEEP_HOLD=POINT` names the point and `HFSWEEP_HELD=FILE` the file the
//! run creates, holding the point's name, once it is held there; it goes
//! on once the file is removed or the run is told to stop, or after ten
//! minutes (a test that died holding it). The points:
//! - `start`: the directory is claimed, no batch has begun;
//! - `K:trials`, `K:curves`, `K:manifest`: this process's `K`-th batch
//!   (from 1) is about to write its trials part, its curves part, or the
//!   manifest that lists them;
//! - `K:written`: the manifest lists that batch.

use std::sync::atomic::AtomicBool;

/// Holds the run at `point` if `HFSWEEP_HOLD` names it; `stop` releases it.
#[cfg(feature = "test-hooks")]
pub fn at(point: std::fmt::Arguments, stop: Option<&AtomicBool>) {
    use std::sync::atomic::Ordering;
    let point = point.to_string();
    if std::env::var("HFSWEEP_HOLD").ok() != Some(point.clone()) {
        return;
    }
    let Some(held) = std::env::var_os("HFSWEEP_HELD") else {
        panic!("HFSWEEP_HOLD is set without HFSWEEP_HELD");
    };
    let held = std::path::PathBuf::from(held);
    let temporary = held.with_extension("tmp");
    std::fs::write(&temporary, &point).expect("HFSWEEP_HELD's directory is writable");
    // Renamed into place, so that a test never reads it half-written.
    std::fs::rename(&temporary, &held).expect("HFSWEEP_HELD's directory is writable");
    let since = std::time::Instant::now();
    while held.exists()
        && !stop.is_some_and(|s| s.load(Ordering::SeqCst))
        && since.elapsed() < std::time::Duration::from_secs(600)
    {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

#[cfg(not(feature = "test-hooks"))]
#[inline(always)]
pub fn at(_point: std::fmt::Arguments, _stop: Option<&AtomicBool>) {}
