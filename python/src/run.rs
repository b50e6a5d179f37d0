//! `hfsweep.run`: a sweep into a results directory, as `hfsweep run` runs
//! it, with the interpreter free while trials run. Ctrl-C (or an exception
//! from the progress callback) stops the run after the batch in flight,
//! which is written, and is raised once it is.

use crate::error::{from_input, input, one_of, to_py, INTERRUPTED};
use crate::results::{warn, Results};
use crate::sweep::Sweep;
use hfsweep::backend::{self, Choice};
use hfsweep::output::manifest::Shard;
use hfsweep::progress::Progress;
use hfsweep::run::{Cancel, RunOptions, RunReport};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How often the callback is called and Ctrl-C looked for.
const POLL: Duration = Duration::from_millis(100);

/// The most trials a batch may hold (`--batch`'s range).
const MOST_BATCH: i64 = hfsweep::run::MOST_BATCH as i64;

/// Runs `sweep` (an `hfsweep.Sweep`, a sweep file's path, or a dict of its
/// structure) into `out`, exactly as `hfsweep run` does: the CLI and
/// Python resume and merge each other's runs. With `out=None` the results
/// go to a private temporary directory that the returned `Results` removes
/// when it is garbage collected.
///
/// `backend` is `auto` (a hardware GPU, else the CPU backend), `gpu`,
/// `cpu` or `cpu-ref`; `resume`, `force`, `shard` ("K/N"; inside a Slurm
/// job array, the task's shard) and `batch` are the command's flags.
/// `progress` is None or True (the command's bar or lines on standard
/// error), False (nothing), or a callable called with the trials done and
/// the trials in the run's share, about ten times a second; a tuning trial
/// stopped at a rung counts as the part of its steps it ran, so that a
/// finished run's last call gives its total twice.
#[pyfunction]
#[pyo3(signature = (sweep, out = None, *, backend = "auto", resume = false, force = false, shard = None, batch = None, progress = None))]
#[allow(clippy::too_many_arguments)] // the command's flags, by name
pub fn run(
    py: Python<'_>,
    sweep: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    backend: &str,
    resume: bool,
    force: bool,
    shard: Option<&str>,
    batch: Option<&Bound<'_, PyAny>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Results> {
    if resume && force {
        return Err(input(
            "resume=True and force=True: give one; resume continues the run in `out`, force replaces its results",
        ));
    }
    if out.as_ref().is_some_and(|o| o.as_os_str().is_empty()) {
        return Err(input(
            "out: an empty path; give the results directory, or out=None for a temporary one",
        ));
    }
    let sweep = Sweep::given(sweep)?;
    let choice: Choice = one_of("backend", backend)?;
    let shard = match shard {
        Some(s) => Some(
            s.parse::<Shard>()
                .map_err(|e| input(&format!("shard: {e}")))?,
        ),
        None => Shard::from_slurm(|name| std::env::var(name).ok()).map_err(|e| from_input(&e))?,
    };
    let batch = match batch {
        None => None,
        // A bool is an int in Python, but not a batch size.
        Some(b) => match b.extract::<i64>() {
            Ok(n)
                if (1..=MOST_BATCH).contains(&n) && !b.is_instance_of::<pyo3::types::PyBool>() =>
            {
                Some(n)
            }
            _ => {
                return Err(input(&format!(
                    "batch: {b} is not allowed (allowed: a whole number in [1, {MOST_BATCH}])"
                )))
            }
        },
    };
    let (shown, callback) = progress_of(progress)?;
    let (backend, _) = backend::select(choice, &backend::Options::default()).map_err(to_py)?;
    let opts = RunOptions {
        force,
        resume,
        shard,
        batch: batch.map(|b| b as usize),
        lock_timeout: None,
        stop: Some(Cancel::default()),
        trace_cutoff: backend.trace_cutoff(),
    };
    hfsweep::run::check_fits(&sweep, backend.as_ref(), &opts).map_err(|e| from_input(&e))?;
    if let Some(f) = &callback {
        // A callback that cannot be called fails before any trial runs.
        let work = hfsweep::run::work(&sweep, |t| shard.is_none_or(|s| s.holds(t.deal)));
        f.call1(py, (0, work))?;
    }
    let (out, temporary) = match out {
        Some(out) => (out, false),
        None => (private_dir()?, true),
    };
    let ran = run_polled(
        py,
        &sweep,
        backend.as_ref(),
        &out,
        &opts,
        shown,
        callback.as_ref(),
    );
    let (report, grew) = match ran {
        Ok(ran) => ran,
        Err(e) if temporary => {
            let _ = std::fs::remove_dir_all(&out);
            // Nothing of a run with out=None is kept to resume.
            return Err(match e.is_instance_of::<PyKeyboardInterrupt>(py) {
                true => PyKeyboardInterrupt::new_err(
                    "interrupted; a run with out=None keeps nothing: give out= to keep a run and resume it",
                ),
                false => e,
            });
        }
        Err(e) => return Err(e),
    };
    let about = about(py, &report, &backend.label(), grew)?;
    Ok(Results::new(out, temporary, Some(about)))
}

/// `progress` as the bar's showing and the callback.
fn progress_of(progress: Option<&Bound<'_, PyAny>>) -> PyResult<(bool, Option<Py<PyAny>>)> {
    match progress {
        None => Ok((true, None)),
        Some(p) if p.is_callable() => Ok((false, Some(p.clone().unbind()))),
        Some(p) if p.is_instance_of::<pyo3::types::PyBool>() => Ok((p.extract()?, None)),
        Some(p) => Err(input(&format!(
            "progress: a {} is not allowed (allowed: None or True for the command's bar, False for none, or a callable)",
            p.get_type().name()?
        ))),
    }
}

/// Claims `out` and runs the sweep in a thread of its own, while this one
/// reports progress and looks for Ctrl-C between polls; a signal or an
/// exception from the callback stops the run after its batch in flight.
/// Returns the run's report and the trials the directory's sweep had where
/// this one grew it.
fn run_polled(
    py: Python<'_>,
    sweep: &hfsweep::sweep::Sweep,
    backend: &dyn backend::Backend,
    out: &Path,
    opts: &RunOptions,
    shown: bool,
    callback: Option<&Py<PyAny>>,
) -> PyResult<(RunReport, Option<usize>)> {
    let stop = opts.stop.clone().expect("a run's stop flag");
    // The command's bar where standard error is a terminal; elsewhere (a
    // notebook) lines through Python's sys.stderr, which the notebook shows.
    let terminal = shown
        && stderr(py)
            .and_then(|e| e.call_method0("isatty")?.extract())
            .unwrap_or(false);
    let mut bar = match terminal {
        true => Progress::new(Duration::from_secs(30)),
        false => Progress::hidden(),
    };
    let batch = opts.batch_size(backend, sweep);
    let (claimed, notes) = mpsc::channel::<(Vec<String>, Option<usize>)>();
    let mut poller = Poller {
        stop: stop.clone(),
        callback,
        lines: (shown && !terminal).then(|| (Instant::now(), LINES)),
        // Polled from this thread while the interpreter is let go.
        notes: std::sync::Mutex::new(notes),
        grew: None,
        raised: None,
        signalled: false,
    };
    let report = py.detach(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let claim = hfsweep::run::claim(out, sweep, opts)?;
                let _ = claimed.send((claim.notes.clone(), claim.grew));
                hfsweep::run::run(sweep, backend, claim, batch, true, &bar, stop.flag())
            });
            let mut failed = None;
            while !worker.is_finished() {
                std::thread::sleep(POLL);
                if let Err(e) = Python::attach(|py| poller.poll(py, &bar)) {
                    failed.get_or_insert(e);
                }
            }
            (worker.join().expect("a run does not panic"), failed)
        })
    });
    bar.finish();
    poller.poll(py, &bar)?;
    let (report, failed) = report;
    if let Some(e) = failed {
        return Err(e);
    }
    let report = report.map_err(to_py)?;
    match poller.raised {
        // A signal that found nothing left to stop: the run is whole, as
        // the command line's is.
        Some(_) if poller.signalled && !report.interrupted => Ok((report, poller.grew)),
        Some(_) if poller.signalled => Err(PyKeyboardInterrupt::new_err(INTERRUPTED)),
        Some(e) => Err(e),
        None => Ok((report, poller.grew)),
    }
}

/// How often a run off a terminal prints a line of progress.
const LINES: Duration = Duration::from_secs(10);

/// What the polling thread keeps between polls.
struct Poller<'a> {
    stop: Cancel,
    callback: Option<&'a Py<PyAny>>,
    /// Where progress goes to sys.stderr: when the run started, and when
    /// the next line is due after it.
    lines: Option<(Instant, Duration)>,
    notes: std::sync::Mutex<mpsc::Receiver<(Vec<String>, Option<usize>)>>,
    grew: Option<usize>,
    /// The first exception: Ctrl-C's or the callback's.
    raised: Option<PyErr>,
    signalled: bool,
}

impl Poller<'_> {
    fn poll(&mut self, py: Python<'_>, bar: &Progress) -> PyResult<()> {
        let claimed: Vec<_> = self.notes.lock().expect("one poller").try_iter().collect();
        for (notes, grew) in claimed {
            warn(py, &notes)?;
            self.grew = grew;
        }
        if let Err(e) = py.check_signals() {
            self.stopped(py, e);
        }
        // Before the run has counted its share, the callback has its first call.
        let counted = bar.trials().1 > 0;
        if let (Some(f), None, true) = (self.callback, &self.raised, counted) {
            if let Err(e) = f.call1(py, bar.trials()) {
                // Ctrl-C lands in the callback as often as between polls.
                self.stopped(py, e);
            }
        }
        if let Some((started, next)) = &mut self.lines {
            if started.elapsed() >= *next {
                *next += LINES;
                let line = format!("{}\n", bar.line(started.elapsed()));
                // A stderr that is None or cannot be written to shows no
                // progress; the run goes on.
                let _ = stderr(py).and_then(|e| e.call_method1("write", (line,)));
            }
        }
        Ok(())
    }

    fn stopped(&mut self, py: Python<'_>, e: PyErr) {
        self.signalled |= e.is_instance_of::<PyKeyboardInterrupt>(py);
        self.stop.cancel();
        self.raised.get_or_insert(e);
    }
}

fn stderr(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    py.import("sys")?.getattr("stderr")
}

/// A directory of its own for a run with `out=None`: made now, readable by
/// its owner only.
fn private_dir() -> PyResult<PathBuf> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let dir = std::env::temp_dir().join(format!("hfsweep-{}-{nanos:09}-{n}", std::process::id()));
    let mut builder = std::fs::DirBuilder::new();
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(&dir).map_err(|e| {
        pyo3::exceptions::PyOSError::new_err(format!("{}: cannot create: {e}", dir.display()))
    })?;
    Ok(dir)
}

/// The run's report as a dict; `grown_from`, the trials of the sweep the
/// directory held where this one grew it.
fn about(
    py: Python<'_>,
    report: &RunReport,
    backend: &str,
    grew: Option<usize>,
) -> PyResult<Py<PyDict>> {
    let d = PyDict::new(py);
    d.set_item("backend", backend)?;
    d.set_item("grown_from", grew)?;
    d.set_item("trials", report.trials)?;
    d.set_item("resumed", report.resumed)?;
    d.set_item("total", report.total)?;
    d.set_item("diverged", report.diverged)?;
    d.set_item("failed", report.failed)?;
    d.set_item("parts", report.parts)?;
    d.set_item("seconds", report.elapsed.as_secs_f64())?;
    d.set_item("interrupted", report.interrupted)?;
    Ok(d.unbind())
}
