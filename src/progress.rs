//! A run's progress on standard error: a bar where it is a terminal, and one
//! plain line every interval where it is not (a Slurm log, a file), each with
//! the trials done, the rate in trial-steps per second and the time left.

use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the plain lines and the bar both read.
struct Count {
    /// Trial-steps done this run.
    steps: AtomicU64,
    /// Trial-steps this run will do, steps per trial, trials written before
    /// it and trials in its share (those before and those it will do).
    total: AtomicU64,
    per_trial: AtomicU64,
    resumed: AtomicU64,
    share: AtomicU64,
    done: AtomicBool,
}

impl Count {
    /// Trials done, counting a trial's steps as a share of it, so that the
    /// count moves within a batch.
    fn trials(&self) -> u64 {
        let per_trial = self.per_trial.load(Ordering::Relaxed).max(1);
        self.resumed.load(Ordering::Relaxed) + self.steps.load(Ordering::Relaxed) / per_trial
    }
}

pub struct Progress {
    bar: ProgressBar,
    count: Arc<Count>,
    plain: Option<JoinHandle<()>>,
}

impl Progress {
    /// Progress on standard error; off a terminal, a line every `interval`.
    pub fn new(interval: Duration) -> Progress {
        Progress::shown(Some(interval))
    }

    /// Progress on standard error, or (`None`) nowhere.
    fn shown(interval: Option<Duration>) -> Progress {
        let count = Arc::new(Count {
            steps: AtomicU64::new(0),
            total: AtomicU64::new(0),
            per_trial: AtomicU64::new(1),
            resumed: AtomicU64::new(0),
            share: AtomicU64::new(0),
            done: AtomicBool::new(false),
        });
        let plain = interval
            .filter(|_| !std::io::stderr().is_terminal())
            .map(|interval| {
                let count = count.clone();
                std::thread::spawn(move || plain_lines(&count, interval))
            });
        let trials = count.clone();
        let style = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}%  trials {trials}  {rate}  ETA {eta}",
        )
        .expect("a valid template")
        .with_key("trials", move |_: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{}/{}", trials.trials(), trials.share.load(Ordering::Relaxed));
        })
        .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = w.write_str(&rate(s.per_sec()));
        });
        let bar = match interval {
            Some(_) => ProgressBar::new(0),
            None => ProgressBar::hidden(),
        };
        bar.set_style(style);
        Progress { bar, count, plain }
    }

    /// Progress that shows nothing (a benchmark's runs).
    pub fn hidden() -> Progress {
        Progress::shown(None)
    }

    /// A run of `total` trial-steps, trials of `steps` steps each, starts
    /// after `resumed` trials of its share written before.
    pub fn start(&self, total: u64, steps: u32, resumed: usize) {
        let share = resumed as u64 + total / u64::from(steps).max(1);
        self.count.total.store(total, Ordering::Relaxed);
        self.count
            .per_trial
            .store(u64::from(steps), Ordering::Relaxed);
        self.count.resumed.store(resumed as u64, Ordering::Relaxed);
        self.count.share.store(share, Ordering::Relaxed);
        self.bar.set_length(total);
    }

    /// `steps` more trial-steps done.
    pub fn inc(&self, steps: u64) {
        self.count.steps.fetch_add(steps, Ordering::Relaxed);
        self.bar.inc(steps);
    }

    /// Trials done (a trial's steps counting as a share of it) and the
    /// trials of the run's share, for a caller that shows them its own way.
    pub fn trials(&self) -> (u64, u64) {
        (
            self.count.trials(),
            self.count.share.load(Ordering::Relaxed),
        )
    }

    /// The plain line of progress (`progress: 12/86 trials …`), `elapsed`
    /// after the run started, for a caller that prints it its own way.
    pub fn line(&self, elapsed: Duration) -> String {
        line(&self.count, elapsed)
    }

    /// The run has ended (finished or stopped).
    pub fn finish(&mut self) {
        self.bar.finish();
        self.count.done.store(true, Ordering::Relaxed);
        if let Some(thread) = self.plain.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.count.done.store(true, Ordering::Relaxed);
    }
}

/// Every `interval` until the run ends: `progress: 12/86 trials (14 %),
/// 1.61 M trial-steps/s, ETA 0:03:12`.
fn plain_lines(count: &Count, interval: Duration) {
    let started = Instant::now();
    let mut next = interval;
    while !count.done.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50).min(interval));
        let elapsed = started.elapsed();
        if elapsed < next || count.done.load(Ordering::Relaxed) {
            continue;
        }
        next += interval;
        crate::say!("{}", line(count, elapsed));
    }
}

/// `progress: 12/86 trials (14 %), 1.61 M trial-steps/s, ETA 0:03:12`,
/// `elapsed` after the run started.
fn line(count: &Count, elapsed: Duration) -> String {
    let done = count.steps.load(Ordering::Relaxed);
    let total = count.total.load(Ordering::Relaxed).max(1);
    let per_sec = done as f64 / elapsed.as_secs_f64().max(1e-9);
    let eta = if per_sec > 0.0 {
        clock(Duration::from_secs_f64(
            total.saturating_sub(done) as f64 / per_sec,
        ))
    } else {
        "unknown".into()
    };
    format!(
        "progress: {}/{} trials ({} %), {}, ETA {eta}",
        count.trials(),
        count.share.load(Ordering::Relaxed),
        100 * done / total,
        rate(per_sec)
    )
}

/// A rate for reading: `853 k trial-steps/s`, `1.61 M trial-steps/s`.
pub fn rate(per_sec: f64) -> String {
    format!("{} trial-steps/s", number(per_sec))
}

/// A large number for reading, to three digits: `853 k`, `1.61 M`.
pub fn number(per_sec: f64) -> String {
    let (scale, unit) = [(1e9, " G"), (1e6, " M"), (1e3, " k")]
        .into_iter()
        .find(|(s, _)| per_sec >= *s)
        .unwrap_or((1.0, ""));
    let v = per_sec / scale;
    let digits = if v < 10.0 {
        2
    } else if v < 100.0 {
        1
    } else {
        0
    };
    format!("{v:.digits$}{unit}")
}

/// h:mm:ss.
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_read_like_numbers() {
        assert_eq!(rate(853_981.43), "854 k trial-steps/s");
        assert_eq!(rate(1.6e6), "1.60 M trial-steps/s");
        assert_eq!(rate(12.0), "12.0 trial-steps/s");
        assert_eq!(rate(2.5e10), "25.0 G trial-steps/s");
        assert_eq!(clock(Duration::from_secs(3 * 3600 + 62)), "3:01:02");
    }
}
