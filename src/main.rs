//! The `hfsweep` command line: parse, call the library, print.

use clap::{Parser, Subcommand};
use hfsweep::backend::{self, Choice};
use hfsweep::check::Subject;
use hfsweep::output::manifest::Shard;
use hfsweep::output::summary::{self, Format};
use hfsweep::output::Dataset;
use hfsweep::run::RunOptions;
use hfsweep::sweep::{InputError, Sweep};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use hfsweep::say;

/// Prints a command's result on standard output; see `streams::emit`.
macro_rules! out {
    ($($arg:tt)*) => {
        hfsweep::streams::emit(&format!($($arg)*))?
    };
}

macro_rules! outln {
    ($($arg:tt)*) => {
        hfsweep::streams::emit(&format!("{}\n", format_args!($($arg)*)))?
    };
}

/// Dense sweeps of human-feedback actor-critic trials (Mathewson & Pilarski 2017).
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a sweep and write its results as Parquet datasets.
    #[command(after_long_help = "Examples:
  hfsweep run sweeps/paper.toml                     # into results/paper, on the best backend
  hfsweep run sweeps/paper.toml --backend cpu --out /tmp/paper
  hfsweep run sweeps/paper.toml --resume            # after a stop, or after growing the sweep
  hfsweep run sweeps/dense.toml --shard 3/8 --out results/dense/shard-3")]
    Run {
        /// The sweep file (TOML), e.g. sweeps/paper.toml.
        sweep: PathBuf,
        /// Output directory [default: results/<sweep name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Where the trials run: the GPU if an adapter is found, else the
        /// fast CPU backend (auto); the GPU; the fast CPU backend; or the
        /// dense CPU reference.
        #[arg(long, value_enum, default_value_t = Choice::Auto)]
        backend: Choice,
        /// Replace the results in a non-empty output directory.
        #[arg(long, conflicts_with = "resume")]
        force: bool,
        /// Continue the run in --out: only the trials not yet written run.
        /// The sweep file may have grown since (more replicates, values,
        /// samples or groups); a change to trials already run is refused.
        #[arg(long)]
        resume: bool,
        /// Run shard K of N (1 ≤ K ≤ N): every N-th trial, spread over all
        /// cells. Without it, a Slurm job array's SLURM_ARRAY_TASK_ID,
        /// SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT choose the shard.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<Shard>,
        /// Trials per batch (one Parquet part each) [default: the backend's].
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
        batch: Option<u32>,
        /// Where standard error is not a terminal (a log file, a Slurm job),
        /// print a progress line every this many seconds.
        #[arg(long, default_value = "30", value_parser = parse_interval)]
        progress_interval: std::time::Duration,
        /// Give up after this many seconds waiting for the output
        /// directory's lock (held by a merge, or a run taking its share)
        /// [default: wait, saying whom for once a minute].
        #[arg(long, value_parser = parse_interval)]
        lock_timeout: Option<std::time::Duration>,
        #[command(flatten)]
        how: BackendArgs,
    },
    /// Draw the paper's Figure 2, learning curves, a heatmap and the
    /// importance of each swept key of a results directory (PNG and SVG,
    /// with each figure's numbers as CSV).
    #[command(after_long_help = "Examples:
  hfsweep plot results/paper
  hfsweep plot results/dense --by p_feedback --x smear --y p_correct --out figs")]
    Plot {
        /// A results directory (written by `run` or `merge`).
        dir: PathBuf,
        /// Where to write the figures [default: DIR/figures].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw one learning curve per level of this key instead of per cell.
        #[arg(long)]
        by: Option<String>,
        /// The heatmap's x axis [default: the first swept parameter].
        #[arg(long)]
        x: Option<String>,
        /// The heatmap's y axis [default: the second swept parameter].
        #[arg(long)]
        y: Option<String>,
        /// A key with more levels than a figure shows (16; the curves, this
        /// many) is pooled in this many quantile bins of its values.
        #[arg(long, default_value_t = summary::BINS as u32, value_parser = clap::value_parser!(u32).range(1..=100))]
        bins: u32,
    },
    /// Write one self-contained HTML page of a results directory: the sweep,
    /// the tables, the figures and, for the paper's sweep, the paper's claims.
    #[command(after_long_help = "Example:
  hfsweep report results/paper && xdg-open results/paper/report.html")]
    Report {
        /// A results directory (written by `run` or `merge`).
        dir: PathBuf,
        /// The page to write [default: DIR/report.html].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also evaluate the paper's claims at each level of these keys
        /// (comma-separated: each combination), each level's cells as if run
        /// alone (see `hfsweep claims`).
        #[arg(long, value_name = "KEY", value_delimiter = ',')]
        claims_by: Vec<String>,
    },
    /// The paper's seven claims (MODEL.md §8; their tests in docs/EXPLAIN.md)
    /// against a results directory: each with its statistic and verdict, and
    /// with --by, at each level of a key, each level's cells as if run alone.
    #[command(after_long_help = "Examples:
  hfsweep claims results/paper
  hfsweep claims results/explain-scale --by feedback_scale --format csv")]
    Claims {
        /// A results directory (written by `run` or `merge`).
        dir: PathBuf,
        /// Evaluate the claims at each level of these keys (comma-separated:
        /// each combination of their levels).
        #[arg(long, value_delimiter = ',')]
        by: Vec<String>,
        /// An aligned table to read, or CSV or JSON with every field.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Compact the parts of one or more results directories of the same sweep
    /// (e.g. a cluster's shards) into one file per table.
    #[command(after_long_help = "Example:
  hfsweep merge results/dense/shard-* --out results/dense/merged")]
    Merge {
        /// The results directories to merge: shards or resumed runs of one sweep.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The directory to write the merged results into (new or empty).
        #[arg(long)]
        out: PathBuf,
        /// Replace the results in a non-empty output directory.
        #[arg(long)]
        force: bool,
        /// Give up after this many seconds waiting for --out's lock
        /// [default: wait, saying whom for once a minute].
        #[arg(long, value_parser = parse_interval)]
        lock_timeout: Option<std::time::Duration>,
    },
    /// Rebuild a results directory's lost or damaged manifests from the
    /// parts that verify, adopting whole parts no manifest lists; files
    /// hfsweep did not write for its sweep are named and left alone.
    #[command(after_long_help = "Example:
  hfsweep repair results/paper")]
    Repair {
        /// A results directory (written by `run` or `merge`).
        dir: PathBuf,
        /// Give up after this many seconds waiting for the directory's lock
        /// [default: wait, saying whom for once a minute].
        #[arg(long, value_parser = parse_interval)]
        lock_timeout: Option<std::time::Duration>,
    },
    /// Cross-check the GPU (or the fast CPU) backend against the CPU reference (exit 1 if any check fails).
    #[command(after_long_help = "Examples:
  hfsweep check sweeps/paper.toml
  hfsweep check sweeps/smoke.toml --backend cpu --trials 4 --steps 200")]
    Check {
        /// The sweep whose trials are checked (a spread of its cells).
        sweep: PathBuf,
        /// The backend to check against the reference: gpu or cpu.
        #[arg(long, value_enum, default_value_t = Checked::Gpu)]
        backend: Checked,
        /// Trials for the one-step and lockstep checks, spread through the sweep.
        #[arg(long, default_value_t = 8)]
        trials: usize,
        /// Steps of the lockstep check.
        #[arg(long, default_value_t = 1000)]
        steps: u32,
        #[command(flatten)]
        how: BackendArgs,
    },
    /// Measure each backend's trial-steps per second on a synthetic sweep,
    /// beside the dense CPU reference.
    #[command(after_long_help = "Examples:
  hfsweep bench
  hfsweep bench --backend cpu --trials 4096 --steps 2000 --repeats 5")]
    Bench {
        /// The backends to measure (repeat the flag for several).
        #[arg(long, value_enum, default_values_t = [Choice::Cpu, Choice::Gpu])]
        backend: Vec<Choice>,
        /// Trials of the synthetic sweep (the reference runs fewer).
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
        trials: u32,
        /// Steps per trial.
        #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
        steps: u32,
        /// Measurements per backend; the median is reported, with min and max.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
        repeats: u32,
        /// How the synthetic trials use their feedback (repeat the flag for several).
        #[arg(long, default_values = ["reward"], value_parser = clap::builder::PossibleValuesParser::new(hfsweep::model::params::FEEDBACK_MODELS))]
        feedback_model: Vec<String>,
        /// Trials per batch [default: the backend's].
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        batch: Option<u32>,
        /// Run each batch's calibration, device work and writing one after
        /// another rather than beside each other, to measure what the overlap buys.
        #[arg(long)]
        serial: bool,
        #[command(flatten)]
        how: BackendArgs,
    },
    /// List the GPU adapters wgpu finds, best first, with their limits.
    Devices,
    /// Show what a sweep will run, the memory it needs and about how long it
    /// will take, without running it.
    #[command(after_long_help = "Example:
  hfsweep plan sweeps/dense.toml")]
    Plan {
        /// The sweep file (TOML).
        sweep: PathBuf,
        #[command(flatten)]
        how: BackendArgs,
    },
    /// List every model parameter a sweep file can set, with its default and range.
    Params,
    /// Mean and standard error of the final error for each cell of a results directory.
    #[command(after_long_help = "Examples:
  hfsweep summarize results/paper
  hfsweep summarize results/paper --by p_feedback
  hfsweep summarize results/paper --importance
  hfsweep summarize results/paper --format csv > paper.csv")]
    Summarize {
        /// A results directory (written by `run` or `merge`).
        dir: PathBuf,
        /// Pool the cells outside the control group by the levels of these
        /// keys (comma-separated; parameters or `group`), as the paper's
        /// marginal tables, e.g. --by p_feedback or --by p_correct,smear.
        #[arg(long, value_delimiter = ',')]
        by: Vec<String>,
        /// With --by, a numeric key with more values than this (a random
        /// group's, a dense range) is pooled in this many quantile bins.
        #[arg(long, default_value_t = summary::BINS as u32, value_parser = clap::value_parser!(u32).range(1..=1000))]
        bins: u32,
        /// Instead of the cells, the share of the variance of the final
        /// error each key swept in a group explains: main effects and
        /// pairwise interactions on a full grid, binned main effects in a
        /// random group, and the replicates' noise, each ± its bootstrap SD.
        #[arg(long, conflicts_with = "by")]
        importance: bool,
        /// An aligned table to read, or CSV or JSON for other tools (full
        /// precision, the same columns).
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

/// The backends `check` compares with the reference.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Checked {
    Gpu,
    Cpu,
}

#[derive(clap::Args)]
struct BackendArgs {
    /// Choose the GPU adapter whose name contains this (see `hfsweep devices`).
    #[arg(long)]
    adapter: Option<String>,
    /// Cap the GPU memory one batch may use, e.g. 512MiB or 4GiB.
    #[arg(long, value_parser = parse_bytes)]
    gpu_memory: Option<u64>,
    /// The lazy method's truncation of its trace sums, on the fast CPU
    /// backend and the GPU alike: traces are followed until they decay below
    /// this (docs/MODEL-CHOICES.md).
    #[arg(long, default_value_t = backend::lazy::DEFAULT_CUTOFF, value_parser = parse_cutoff)]
    trace_cutoff: f64,
    /// Invocations per GPU workgroup (one workgroup steps one trial); the
    /// results are the same for every size, the speed is not.
    #[arg(long, default_value_t = backend::gpu::WORKGROUP, value_parser = clap::value_parser!(u32).range(1..=1024))]
    workgroup: u32,
}

impl BackendArgs {
    fn into_options(self) -> backend::Options {
        backend::Options {
            adapter: self.adapter,
            memory: self.gpu_memory,
            cutoff: self.trace_cutoff,
            workgroup: self.workgroup,
        }
    }
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || format!("{s:?} is not a shard K/N with 1 ≤ K ≤ N, such as 2/8");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u32, u32) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok(Shard { k, n })
}

/// The shard of a Slurm job array's task, if this runs in one.
fn slurm_shard() -> Result<Option<Shard>, InputError> {
    Shard::from_slurm(|name| std::env::var(name).ok())
}

fn parse_interval(s: &str) -> Result<std::time::Duration, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if (0.1..=86_400.0).contains(&x) => Ok(std::time::Duration::from_secs_f64(x)),
        Ok(x) => Err(format!(
            "{x} is outside the allowed range [0.1, 86400] seconds"
        )),
        Err(_) => Err(format!("{s:?} is not a number of seconds such as 30")),
    }
}

fn parse_cutoff(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 1e-3 => Ok(x),
        Ok(x) => Err(format!("{x} is outside the allowed range (0, 1e-3]")),
        Err(_) => Err(format!("{s:?} is not a number such as 1e-7")),
    }
}

fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !c.is_ascii_digit() && c != '.')
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let scale: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        other => {
            return Err(format!(
                "unknown unit {other:?} (use B, KiB, MiB, GiB or TiB)"
            ))
        }
    };
    let x: f64 = number
        .parse()
        .map_err(|_| format!("{s:?} is not a size such as 512MiB or 4GiB"))?;
    if x <= 0.0 {
        return Err("the size must be above 0".into());
    }
    Ok((x * scale as f64) as u64)
}

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" to
/// the terminal wherever it is (a Slurm job, ssh without a session, a
/// container), though the engine shows nothing on a display. A private
/// directory of the user's keeps that noise away; adapter errors still show.
#[cfg(unix)]
fn quiet_vulkan_loader() {
    use std::os::unix::fs::PermissionsExt;
    let set = std::env::var_os("XDG_RUNTIME_DIR");
    if set.is_some_and(|d| std::path::Path::new(&d).is_dir()) {
        return;
    }
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    let dir = std::env::temp_dir().join(format!("hfsweep-runtime-{uid}"));
    let private = std::fs::create_dir_all(&dir).is_ok()
        && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok();
    if private {
        // Before any thread starts, so no other thread reads the environment.
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

fn main() -> ExitCode {
    // A closed pipe fails a write instead of killing the process: a run
    // whose `| tee` died goes on and writes its batch (`streams`).
    hfsweep::streams::ignore_sigpipe();
    #[cfg(unix)]
    quiet_vulkan_loader();
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<InputError>().is_some() {
                say!("error: {e}");
                ExitCode::from(2)
            } else if e.to_string().starts_with("interrupted") {
                say!("{e}");
                ExitCode::from(130)
            } else {
                say!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

/// Refuses a list flag that names a key twice (`--by p_feedback,p_feedback`).
fn named_once(flag: &str, keys: &[String]) -> Result<(), InputError> {
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(InputError::new(format!(
                "{flag} names `{key}` twice; name each key once"
            )));
        }
    }
    Ok(())
}

/// What a reader should know about the results it read, on standard error.
fn warn(notes: &[String]) {
    for note in notes {
        say!("warning: {note}");
    }
}

fn execute(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run {
            sweep,
            out,
            backend,
            force,
            resume,
            shard,
            batch,
            progress_interval,
            lock_timeout,
            how,
        } => {
            // SIGINT or SIGTERM, from the start: finish and write the batch
            // in flight, then stop (before the first batch: run none).
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            ctrlc::set_handler(move || {
                if flag.swap(true, Ordering::SeqCst) {
                    // A second signal: every written part is already whole.
                    std::process::exit(130);
                }
                say!("\nstopping after the batch in flight (signal again to stop now)");
            })?;
            let sweep = Sweep::load(&sweep)?;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&sweep.name));
            let shard = match shard {
                Some(s) => Some(s),
                None => slurm_shard()?,
            };
            let opts = RunOptions {
                force,
                resume,
                shard,
                batch: batch.map(|b| b as usize),
                lock_timeout,
            };
            let (backend, picked) = backend::select(backend, &how.into_options())?;
            hfsweep::run::check_fits(&sweep, backend.as_ref(), &opts)?;
            let claim = hfsweep::run::claim(&out, &sweep, &opts)?;
            say!("{picked}");
            for note in &claim.notes {
                say!("warning: {note}");
            }
            if let Some(earlier) = claim.grew {
                say!(
                    "the sweep has {} trials (it had {earlier}); every trial already written is kept",
                    sweep.trials.len()
                );
            }
            let share = match shard {
                Some(s) => format!(" (shard {}/{})", s.k, s.n),
                None => String::new(),
            };
            say!(
                "sweep `{}`{share}: {} trials × {} steps into {}",
                sweep.name,
                sweep.trials.len(),
                sweep.steps,
                out.display()
            );
            let mut progress = hfsweep::progress::Progress::new(progress_interval);
            let batch = opts.batch_size(backend.as_ref(), &sweep);
            let report = hfsweep::run::run(
                &sweep,
                backend.as_ref(),
                claim,
                batch,
                true,
                &progress,
                &stop,
            )?;
            progress.finish();
            let resumed = if report.resumed > 0 {
                format!(", {} written before", report.resumed)
            } else {
                String::new()
            };
            say!(
                "{}: {} of {} trials written{resumed} ({} diverged this run) in {:.1} s, {} in {}",
                if report.interrupted {
                    "interrupted"
                } else {
                    "done"
                },
                report.trials,
                report.total,
                report.diverged,
                report.elapsed.as_secs_f64(),
                hfsweep::output::plural(report.parts, "new part"),
                out.display()
            );
            if report.interrupted {
                return Err(anyhow::anyhow!(
                    "interrupted; continue with the same command and --resume"
                ));
            }
            Ok(())
        }
        Command::Plot {
            dir,
            out,
            by,
            x,
            y,
            bins,
        } => {
            let out = out.unwrap_or_else(|| dir.join("figures"));
            let bins = Some(bins as usize);
            let request = hfsweep::plot::Request { by, x, y, bins };
            let data = Dataset::open(&dir)?;
            let summary = summary::summarize(&data)?;
            warn(&summary.notes);
            let curves = data.read(hfsweep::output::CURVES)?;
            let figures = hfsweep::plot::figures(curves, &summary, &request)?;
            for path in hfsweep::plot::write(&figures, &out)? {
                outln!("{}", path.display());
            }
            Ok(())
        }
        Command::Report {
            dir,
            out,
            claims_by,
        } => {
            let out = out.unwrap_or_else(|| dir.join("report.html"));
            let data = Dataset::open(&dir)?;
            warn(&data.warnings);
            named_once("--claims-by", &claims_by)?;
            let page = hfsweep::report::html(&data, &out, &claims_by)?;
            hfsweep::output::write_file_atomic(&out, page.as_bytes())?;
            outln!("{}", out.display());
            Ok(())
        }
        Command::Claims { dir, by, format } => {
            let data = Dataset::open(&dir)?;
            let cells = summary::summarize(&data)?;
            warn(&cells.notes);
            named_once("--by", &by)?;
            let levels = match by.is_empty() {
                false => hfsweep::report::claims_by(&cells, data.sweep.steps, &by)?,
                true => vec![(
                    Vec::new(),
                    hfsweep::report::paper_claims(&cells, data.sweep.steps)?,
                )],
            };
            out!("{}", hfsweep::report::render_claims(&levels, &by, format));
            Ok(())
        }
        Command::Merge {
            dirs,
            out,
            force,
            lock_timeout,
        } => {
            let merged = hfsweep::merge::merge(&dirs, &out, force, lock_timeout)?;
            warn(&merged.warnings);
            say!("{}", merged.summary);
            Ok(())
        }
        Command::Repair { dir, lock_timeout } => {
            let repaired = hfsweep::repair::repair(&dir, lock_timeout)?;
            warn(&repaired.notes);
            for line in &repaired.lines {
                outln!("{line}");
            }
            Ok(())
        }
        Command::Plan { sweep, how } => {
            let sweep = Sweep::load(&sweep)?;
            let options = how.into_options();
            let cpu = backend::cpu::Cpu {
                cutoff: options.cutoff,
            };
            let gpu = options.open_gpu();
            let mut backends: Vec<&dyn backend::Backend> = vec![&cpu, &backend::cpu_ref::CpuRef];
            if let Ok(g) = &gpu {
                backends.push(g);
            }
            out!("{}", hfsweep::plan::describe(&sweep, &backends));
            if let Err(e) = &gpu {
                outln!("  gpu: none ({e:#})");
            }
            // The dense reference is for checking, not for sweeps: not timed.
            backends.retain(|b| b.name() != "cpu-ref");
            out!("{}", hfsweep::plan::estimates(&sweep, &backends));
            Ok(())
        }
        Command::Check {
            sweep,
            backend,
            trials,
            steps,
            how,
        } => {
            let sweep = Sweep::load(&sweep)?;
            let options = how.into_options();
            let device;
            let subject = match backend {
                Checked::Gpu => {
                    device = options.open_gpu()?;
                    Subject::Gpu(&device)
                }
                Checked::Cpu => Subject::Cpu {
                    cutoff: options.cutoff,
                },
            };
            let report = hfsweep::check::check(&subject, &sweep, trials, steps)?;
            out!("{}", report.text);
            if !report.passed {
                return Err(anyhow::anyhow!(
                    "the backend and the CPU reference disagree beyond the tolerances above"
                ));
            }
            Ok(())
        }
        Command::Bench {
            backend,
            trials,
            steps,
            repeats,
            feedback_model,
            batch,
            serial,
            how,
        } => {
            let options = how.into_options();
            let mut picked = Vec::new();
            for choice in backend {
                match backend::select(choice, &options) {
                    Ok((b, line)) => {
                        say!("{line}");
                        picked.push(b);
                    }
                    // A machine without a GPU still benchmarks its CPU.
                    Err(e) if choice == Choice::Gpu => say!("skipping gpu: {e:#}"),
                    Err(e) => return Err(e),
                }
            }
            let refs: Vec<&dyn backend::Backend> = picked.iter().map(|b| b.as_ref()).collect();
            let models: Vec<&str> = feedback_model.iter().map(String::as_str).collect();
            let runs = hfsweep::bench::Runs {
                repeats,
                batch: batch.map(|b| b as usize),
                serial,
            };
            say!(
                "measuring {trials} trials × {steps} steps {repeats} times each (the reference on {} trials); rates in trial-steps per second",
                hfsweep::bench::reference_trials(trials as usize)
            );
            out!(
                "{}",
                hfsweep::bench::report(&refs, trials as usize, steps, &models, runs)?
            );
            Ok(())
        }
        Command::Devices => {
            let adapters = hfsweep::backend::gpu::adapters();
            if adapters.is_empty() {
                outln!("no GPU adapter found; runs use the CPU (on Linux, Mesa's lavapipe gives a software adapter: apt-get install mesa-vulkan-drivers)");
            }
            for a in adapters {
                outln!(
                    "{} ({}, {}, {}, {})\n  max_storage_buffer_binding_size {}, max_buffer_size {}, max_compute_workgroups_per_dimension {}",
                    a.name,
                    if a.hardware { "hardware" } else { "software" },
                    a.kind,
                    a.backend,
                    a.driver,
                    hfsweep::memory::bytes(a.max_storage_buffer_binding_size),
                    hfsweep::memory::bytes(a.max_buffer_size),
                    a.max_compute_workgroups_per_dimension
                );
            }
            Ok(())
        }
        Command::Params => {
            out!("{}", hfsweep::plan::parameters());
            Ok(())
        }
        Command::Summarize {
            dir,
            by,
            bins,
            importance,
            format,
        } => {
            let cells = summary::summarize(&Dataset::open(&dir)?)?;
            warn(&cells.notes);
            if importance {
                let shares = hfsweep::output::importance::importance(&cells, bins as usize);
                warn(&shares.notes);
                out!("{}", shares.render(format));
                return Ok(());
            }
            named_once("--by", &by)?;
            let table = if by.is_empty() {
                cells
            } else {
                cells.marginal(&by, Some(bins as usize))?
            };
            say!("{}", table.control_rule);
            out!("{}", table.render(format));
            Ok(())
        }
    }
}
