//! The command line's arguments: every subcommand's flags, with their help.

use clap::{Parser, Subcommand};
use hfsweep::analysis::summary::{self, Failures, Format, Test};
use hfsweep::backend::{self, Choice};
use hfsweep::output::manifest::Shard;
use std::path::PathBuf;

/// Dense sweeps of human-feedback actor-critic trials (Mathewson & Pilarski 2017).
#[derive(Parser)]
#[command(version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a sweep and write its results as Parquet datasets.
    ///
    /// Runs a sweep with a progress bar on standard error (off a terminal, as
    /// in a Slurm log, a plain progress line every 30 s or
    /// `--progress-interval`); results go to `results/<name>` unless `--out`; a
    /// non-empty directory is refused unless `--resume` (continue the same
    /// sweep) or `--force` (replace it).
    #[command(after_long_help = "Examples:
  hfsweep run sweeps/paper.toml                     # into results/paper, on the best backend
  hfsweep run sweeps/paper.toml --backend cpu --out /tmp/paper
  hfsweep run sweeps/paper.toml --resume            # after a stop, or after growing the sweep
  hfsweep run sweeps/dense.toml --shard 3/8 --out results/dense/shard-3")]
    Run(RunArgs),
    /// Draw the paper's Figure 2, learning curves, a heatmap and the
    /// importance of each swept key of a results directory (PNG and SVG,
    /// with each figure's numbers as CSV).
    ///
    /// The paper's Figure 2 (final error against P(feedback), P(correct) and
    /// smear, each pooling the others, with the control group as a band; for a
    /// sweep of none of them, against its first four swept keys), learning
    /// curves (per cell up to 10 cells, else per level of `--by` or of the
    /// first swept key, with the control group as its own series), a heatmap of
    /// the final error over two keys with a colour bar, and the importance of
    /// each swept key (the bars of `summarize --importance`), as PNG and SVG
    /// with each figure's numbers as CSV, in `DIR/figures`. A key with more
    /// levels than a figure shows (16 in Figure 2 and the heatmap, N in the
    /// curves, default 8) is pooled in N quantile bins, with each cell's mean
    /// as a dot behind Figure 2's bins; a key whose values spread evenly over
    /// more than a decade (a loguniform draw) gets a log axis; labels are in
    /// the fewest digits that tell the levels apart; `--compare` adds the study
    /// figure, each group against its own knob with the control band and the
    /// knob's default, a row per level of `--by`; a figure that leaves diverged
    /// trials out says how many.
    #[command(after_long_help = "Examples:
  hfsweep plot results/paper
  hfsweep plot results/dense --by p_feedback --x smear --y p_correct --out figs
  hfsweep plot results/trainers --compare --by feedback_delay")]
    Plot(PlotArgs),
    /// Write one self-contained HTML page of a results directory: the sweep,
    /// the tables, the figures and, for the paper's sweep, the paper's claims.
    ///
    /// One self-contained HTML page that works offline (no network, no server):
    /// when, where, on which backends and by which engine version the results
    /// were computed, and their compute time; an explorer (parallel coordinates
    /// of the cells over the swept keys and the final error, brushed by
    /// dragging along any axis; the learning curves of the cells selected, mean
    /// ± SEM, against the control group, and of one cell's trials; a sortable,
    /// filtered, paginated cell table with each cell against the control group,
    /// ★ where Holm's p < 0.05); the paper's claims beside ours with a verdict
    /// each (for a sweep of the paper's three factors, its 10 000 steps and a
    /// control group; otherwise the page says why they are not compared); the
    /// figures; a table per swept key; the numbers as CSV to download from the
    /// page; links to the Parquet parts; and the sweep file.
    #[command(after_long_help = "Example:
  hfsweep report results/paper && xdg-open results/paper/report.html")]
    Report(ReportArgs),
    /// The paper's seven claims (MODEL.md §8; their tests in docs/EXPLAIN.md)
    /// against a results directory: each with its statistic and verdict, and
    /// with --by, at each level of a key, each level's cells as if run alone.
    ///
    /// The paper's seven claims (MODEL.md §8; each test in docs/EXPLAIN.md)
    /// against the results: each claim's statistic, whether it holds, the
    /// verdict, the paper's numbers and ours; with `--by`, at each level of KEY
    /// (of several keys, each combination of their levels; `sample`: each
    /// sample of a random group crossed with the paper's grid), each level's
    /// cells compared with the control cells at that level (or the whole
    /// control group where it has none there), as if run alone; a level the
    /// claims do not apply to says why.
    #[command(after_long_help = "Examples:
  hfsweep claims results/paper
  hfsweep claims results/explain-scale --by feedback_scale --format csv")]
    Claims(ClaimsArgs),
    /// Compact the parts of one or more results directories of the same sweep
    /// (e.g. a cluster's shards) into one file per table.
    ///
    /// Compacts the parts of one or more results directories of a sweep
    /// (shards, resumed runs) into one file per table, in trial order.
    #[command(after_long_help = "Example:
  hfsweep merge results/dense/shard-* --out results/dense/merged")]
    Merge(MergeArgs),
    /// Rebuild a results directory's lost or damaged manifests from the
    /// parts that verify, adopting whole parts no manifest lists; files
    /// hfsweep did not write for its sweep are named and left alone.
    ///
    /// Rebuilds a results directory's lost or damaged manifests from the parts
    /// that verify, adopting whole parts no manifest lists; names and leaves
    /// alone any file hfsweep did not write for the sweep.
    #[command(after_long_help = "Example:
  hfsweep repair results/paper")]
    Repair(RepairArgs),
    /// Fit the trainer model (TRAINERS.md) to a feedback log by maximum
    /// likelihood: each parameter's estimate and 95 % interval, the nested
    /// models compared, and a sweep around the person.
    ///
    /// Fits the trainer model of TRAINERS.md to a feedback log (a results
    /// directory run with `record_feedback = true`, one person per cell, or a
    /// directory holding feedback.parquet and paths.parquet, one person) by
    /// maximum likelihood: each parameter's estimate and 95 % profile-likelihood
    /// interval, or "not identifiable" where the log cannot tell; the nested
    /// models (paper, + delay, + judgment, + attention, + fatigue) compared by
    /// likelihood ratio and AIC (`--models`); `--out` writes a sweep centred
    /// on the fit (docs/PEOPLE.md).
    #[command(after_long_help = "Examples:
  hfsweep fit results/people --out person.toml
  hfsweep fit recording --models --format csv
  hfsweep fit results/short-log --model delay")]
    Fit(FitArgs),
    /// Cross-check the GPU (or the fast CPU) backend against the CPU reference (exit 1 if any check fails).
    ///
    /// Cross-checks a backend against the CPU reference: one-step (GPU only),
    /// lockstep and statistical; exit 1 if any fails.
    #[command(after_long_help = "Examples:
  hfsweep check sweeps/paper.toml
  hfsweep check sweeps/smoke.toml --backend cpu --trials 4 --steps 200")]
    Check(CheckArgs),
    /// Measure each backend's trial-steps per second on a synthetic sweep,
    /// beside the dense CPU reference.
    ///
    /// Trial-steps per second (median, min and max of R runs, default 3) and
    /// bytes per trial of each backend on a synthetic sweep, run as `run` runs
    /// it (Parquet parts included), and the ratio of medians to the dense
    /// reference measured in the same run; for a GPU, each repeat's time by
    /// phase: device time by timestamp queries, calibration, upload,
    /// submission, waits, read-back, writing, the device's stall between
    /// batches and its idle share (`--serial` runs the phases in turn, to
    /// measure what overlapping them buys).
    #[command(after_long_help = "Examples:
  hfsweep bench
  hfsweep bench --backend cpu --trials 4096 --steps 2000 --repeats 5")]
    Bench(BenchArgs),
    /// List the GPU adapters wgpu finds, best first, with their limits.
    ///
    /// The GPU adapters wgpu finds, best first, with their limits.
    Devices,
    /// Show what a sweep will run, the memory it needs and about how long it
    /// will take, without running it.
    ///
    /// Groups, cells, trials, steps, output size, each backend's memory per
    /// trial and batch size, and an estimate of the run's time on each backend
    /// from a short run here (a second or two on the CPU; much longer on a
    /// software GPU adapter, which `--backend gpu` asks for).
    #[command(after_long_help = "Example:
  hfsweep plan sweeps/dense.toml")]
    Plan(PlanArgs),
    /// List every model parameter a sweep file can set, with its default and range.
    ///
    /// Every model parameter with its default and allowed range (the table in
    /// docs/SWEEPS.md).
    Params,
    /// The final error of each cell of a results directory against the
    /// control; or pooled by levels of keys (--by), each key's share of its
    /// variance (--importance), the tuned groups' searches (--tuning), the
    /// trained populations' best schedules (--pbt), or groups compared
    /// inside every condition they share (--compare A,B,C or all).
    ///
    /// One row per cell, in the sweep file's order: the swept parameters, n,
    /// diverged trials, mean, SEM, 95 % bootstrap interval and median of the
    /// final error, and each cell against the control group (the groups with
    /// `control = true`; where none says so, the cells with `p_feedback = 0` if
    /// others have feedback; else there is none, and nothing is compared): the
    /// difference, the test (Welch's t or Mann–Whitney's U; paired t or
    /// Wilcoxon's signed-rank where the cell is paired with the control), its
    /// two-sided p and Holm's adjustment across cells; `--failures` says what a
    /// diverged trial counts as (docs/ANALYSIS.md, "Comparing groups fairly");
    /// `--by` pools the cells outside the control group per level of the keys,
    /// parameters, `group` or `sample` (a random group's draws, with their
    /// values beside them; the paper's marginal tables), only from the groups
    /// that set the key, a numeric key with more than N values (a random
    /// group's; default 8) in N quantile bins labelled `[lo, hi)`; the table
    /// prints each parameter in the fewest digits that tell its values apart,
    /// only where the row's group sets it; CSV and JSON have the same columns
    /// and a `cell` key, at full precision (integers as integers, lists as JSON
    /// arrays), the table rounded.
    ///
    /// With --importance: For each group but the control, the share of the
    /// variance of the final error (cells weighted equally) that each swept key
    /// explains: on a full grid by functional ANOVA, each key's main effect and
    /// each pair's interaction, what higher orders leave, and the replicates'
    /// noise (they sum to 100 %); in a random group (or a key with more than N
    /// values), a binned main effect per key, stated as such; each share ± its
    /// standard deviation over 200 bootstrap resamples of the replicates, and
    /// the share noise alone would give it.
    ///
    /// With --tuning: The tuned groups' searches (docs/TUNING.md): each
    /// condition's configurations, their tuned values, their objective at each
    /// rung they were ranked at, and where each stopped or won.
    ///
    /// With --compare: Groups compared inside every condition they share (the
    /// keys that vary inside them, their tuned keys aside; a tuned group
    /// enters as its winners' final trials, a group of one cell stands in
    /// every condition). In each condition, each group's mean final error
    /// (median with --test rank) and rank, groups not told apart at
    /// p_holm < 0.05 sharing one; each pair's difference with its bootstrap
    /// interval, P(A below B), and its test (paired t or Wilcoxon where the
    /// two share seeds, Welch or Mann–Whitney otherwise), Holm's correction
    /// over every pair of every condition. Over all conditions, as rliable
    /// aggregates them: each group's IQM with a stratified bootstrap 95 %
    /// interval, its wins and ties, and each pair's P(A below B).
    #[command(after_long_help = "Examples:
  hfsweep summarize results/paper
  hfsweep summarize results/paper --by p_feedback
  hfsweep summarize results/paper --importance
  hfsweep summarize results/trainers-tuned --compare all
  hfsweep summarize results/trainers-tuned --compare all --test rank --format csv
  hfsweep summarize results/paper --format csv > paper.csv")]
    Summarize(SummarizeArgs),
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// The sweep file (TOML), e.g. sweeps/paper.toml.
    pub sweep: PathBuf,
    /// Output directory [default: results/<sweep name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Where the trials run: a hardware GPU if one is found, else the
    /// fast CPU backend (auto; a software adapter such as lavapipe is
    /// slower than the CPU, so only `gpu` takes one); the GPU; the fast
    /// CPU backend; or the dense CPU reference.
    #[arg(long, value_enum, default_value_t = Choice::Auto)]
    pub backend: Choice,
    /// Replace the results in a non-empty output directory.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Continue the run in --out: only the trials not yet written run.
    /// The sweep file may have grown since (more replicates, values,
    /// samples or groups); a change to trials already run is refused.
    #[arg(long)]
    pub resume: bool,
    /// Run shard K of N (1 ≤ K ≤ N): the trials whose id is K − 1 modulo N,
    /// about one in N of every cell's (ids are hashes, so a small sweep's
    /// shards can be uneven); a tuned group's conditions are dealt whole,
    /// by their keys, likewise. Without it, inside a Slurm job array, the task is shard
    /// (SLURM_ARRAY_TASK_ID − _MIN) / _STEP + 1 of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Trials per batch (one Parquet part each) [default: the backend's].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(hfsweep::run::MOST_BATCH)))]
    pub batch: Option<u32>,
    /// Where standard error is not a terminal (a log file, a Slurm job),
    /// print a progress line every this many seconds.
    #[arg(long, default_value = "30", value_parser = parse_interval)]
    pub progress_interval: std::time::Duration,
    /// Give up after this many seconds waiting for the output
    /// directory's lock (held by a merge, or a run taking its share)
    /// [default: wait, saying whom for once a minute].
    #[arg(long, value_parser = parse_interval)]
    pub lock_timeout: Option<std::time::Duration>,
    #[command(flatten)]
    pub how: BackendArgs,
}

#[derive(clap::Args)]
pub struct PlotArgs {
    /// A results directory (written by `run` or `merge`).
    pub dir: PathBuf,
    /// Where to write the figures [default: DIR/figures].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw one learning curve per level of this key instead of per cell
    /// (with --compare, a row of panels per level).
    #[arg(long)]
    pub by: Option<String>,
    /// The heatmap's x axis [default: the first swept parameter].
    #[arg(long)]
    pub x: Option<String>,
    /// The heatmap's y axis [default: the second swept parameter].
    #[arg(long)]
    pub y: Option<String>,
    /// A key with more levels than a figure shows (16; the curves, this
    /// many) is pooled in this many quantile bins of its values.
    #[arg(long, default_value_t = summary::BINS as u32, value_parser = clap::value_parser!(u32).range(1..=i64::from(hfsweep::plot::MOST_BINS)))]
    pub bins: u32,
    /// Also draw the study figure, compare.png: each group's final error
    /// against the key it sweeps (its own knob), with the control's interval
    /// as a band and the knob's default dashed. With groups (two or more, or
    /// `all`), versus.png instead: a panel per condition they share (as
    /// `summarize --compare` has them), each group a point with its
    /// interval, the control a band.
    #[arg(long, value_delimiter = ',', num_args = 0..=1, value_name = "A,B,…|all")]
    pub compare: Option<Vec<String>>,
    /// Also draw pbt.png: for each trained population ([group.pbt]), every
    /// member's learned keys over its steps, coloured by its final error,
    /// and the best member's schedule, which its finals replay.
    #[arg(long)]
    pub pbt: bool,
    #[command(flatten)]
    pub fail: FailArgs,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// A results directory (written by `run` or `merge`).
    pub dir: PathBuf,
    /// The page to write [default: DIR/report.html].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also evaluate the paper's claims at each level of these keys
    /// (comma-separated: each combination), each level's cells as if run
    /// alone (see `hfsweep claims`).
    #[arg(long, value_name = "KEY", value_delimiter = ',')]
    pub claims_by: Vec<String>,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

#[derive(clap::Args)]
pub struct ClaimsArgs {
    /// A results directory (written by `run` or `merge`).
    pub dir: PathBuf,
    /// Evaluate the claims at each level of these keys (comma-separated:
    /// each combination of their levels).
    #[arg(long, value_delimiter = ',')]
    pub by: Vec<String>,
    /// An aligned table to read, or CSV or JSON with every field.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// The results directories to merge: shards or resumed runs of one sweep.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The directory to write the merged results into (new or empty).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results in a non-empty output directory.
    #[arg(long)]
    pub force: bool,
    /// Give up after this many seconds waiting for --out's lock
    /// [default: wait, saying whom for once a minute].
    #[arg(long, value_parser = parse_interval)]
    pub lock_timeout: Option<std::time::Duration>,
}

#[derive(clap::Args)]
pub struct FitArgs {
    /// A results directory whose trials recorded their feedback, or a
    /// directory holding feedback.parquet and paths.parquet.
    pub log: PathBuf,
    /// Write a sweep centred on the fit here (refused if it exists, unless
    /// --force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the file --out names.
    #[arg(long)]
    pub force: bool,
    /// The largest nested model to fit: each adds a family of TRAINERS.md.
    #[arg(long, default_value = "fatigue", value_parser = clap::builder::PossibleValuesParser::new(hfsweep::fit::MODEL_NAMES))]
    pub model: String,
    /// Print the nested models' comparison instead of the parameters.
    #[arg(long)]
    pub models: bool,
    /// An aligned table to read, or CSV or JSON with every field.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
}

#[derive(clap::Args)]
pub struct RepairArgs {
    /// A results directory (written by `run` or `merge`).
    pub dir: PathBuf,
    /// Give up after this many seconds waiting for the directory's lock
    /// [default: wait, saying whom for once a minute].
    #[arg(long, value_parser = parse_interval)]
    pub lock_timeout: Option<std::time::Duration>,
}

#[derive(clap::Args)]
pub struct CheckArgs {
    /// The sweep whose trials are checked (a spread of its cells).
    pub sweep: PathBuf,
    /// The backend to check against the reference: gpu or cpu [default:
    /// gpu where a hardware adapter is found, else cpu; `gpu` checks a
    /// software adapter too].
    #[arg(long, value_enum)]
    pub backend: Option<Checked>,
    /// Trials for the one-step and lockstep checks, spread through the sweep.
    #[arg(long, default_value_t = 8)]
    pub trials: usize,
    /// Steps of the lockstep check.
    #[arg(long, default_value_t = 1000)]
    pub steps: u32,
    /// Check the fast CPU backend with every multiply-add the shaders write
    /// as a*b + c fused into one rounding, as a GPU driver may fuse them
    /// (needs --backend cpu, and a build with `--features fused`).
    #[arg(long)]
    pub fused: bool,
    #[command(flatten)]
    pub how: BackendArgs,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// The backends to measure (repeat the flag for several) [default: cpu,
    /// and gpu where a hardware adapter is found; `gpu` measures a
    /// software adapter too].
    #[arg(long, value_enum)]
    pub backend: Vec<Choice>,
    /// Trials of the synthetic sweep (the reference runs fewer).
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub trials: u32,
    /// Steps per trial.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub steps: u32,
    /// Measurements per backend; the median is reported, with min and max.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeats: u32,
    /// How the synthetic trials use their feedback (repeat the flag for several).
    #[arg(long, default_values = &hfsweep::model::rules::NAMES[..1], value_parser = clap::builder::PossibleValuesParser::new(hfsweep::model::rules::NAMES))]
    pub feedback_model: Vec<String>,
    /// Trials per batch [default: the backend's].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub batch: Option<u32>,
    /// Run each batch's calibration, device work and writing one after
    /// another rather than beside each other, to measure what the overlap buys.
    #[arg(long)]
    pub serial: bool,
    /// Instead of measuring, print the lazy GPU kernel's cost model for the
    /// synthetic sweep: per trial-step, each phase's instructions, bytes
    /// from device memory and share of a warp's lanes at work, and the
    /// throughput an H100, an A100 and an RTX 4090 would allow, with its
    /// assumptions (no GPU needed; docs/PERFORMANCE.md).
    #[arg(long)]
    pub cost: bool,
    /// Instead of the model, measure the GPU's bandwidth for random 32-byte
    /// sectors (the lazy kernel's records), a quarter written back, over
    /// this much device memory (at most the batch budget) [default: 8GiB],
    /// beside the share of rated bandwidth the cost model assumes.
    #[arg(long, value_parser = parse_bytes, num_args = 0..=1, default_missing_value = "8GiB", value_name = "BYTES")]
    pub sectors: Option<u64>,
    #[command(flatten)]
    pub how: BackendArgs,
}

#[derive(clap::Args)]
pub struct PlanArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
    /// The backends to plan for (repeat the flag for several) [default: cpu
    /// and the dense reference (its memory, not timed), and gpu where a
    /// hardware adapter is found; `gpu` plans on a software adapter too].
    #[arg(long, value_enum)]
    pub backend: Vec<Choice>,
    #[command(flatten)]
    pub how: BackendArgs,
}

#[derive(clap::Args)]
pub struct SummarizeArgs {
    /// A results directory (written by `run` or `merge`).
    pub dir: PathBuf,
    /// Pool the cells outside the control group by the levels of these
    /// keys (comma-separated; parameters or `group`), as the paper's
    /// marginal tables, e.g. --by p_feedback or --by p_correct,smear.
    #[arg(long, value_delimiter = ',')]
    pub by: Vec<String>,
    /// With --by, a numeric key with more values than this (a random
    /// group's, a dense range) is pooled in this many quantile bins.
    #[arg(long, default_value_t = summary::BINS as u32, value_parser = clap::value_parser!(u32).range(1..=i64::from(summary::MOST_BINS)))]
    pub bins: u32,
    /// Instead of the cells, the share of the variance of the final
    /// error each key swept in a group explains: main effects and
    /// pairwise interactions on a full grid, binned main effects in a
    /// random group, and the replicates' noise, each ± its bootstrap SD.
    #[arg(long, conflicts_with = "by")]
    pub importance: bool,
    /// Instead of the cells, the tuned groups' searches: each condition's
    /// configurations, their tuned values, their objective at each rung
    /// they were ranked at, and where each stopped (or won).
    #[arg(long, conflicts_with_all = ["by", "importance"])]
    pub tuning: bool,
    /// Instead of the cells, the trained populations ([group.pbt]): per
    /// condition, its best member's whole schedule (its parents' included),
    /// a row per interval, with the population's range of each learned
    /// key then and of the final error.
    #[arg(long, conflicts_with_all = ["by", "importance", "tuning"])]
    pub pbt: bool,
    /// Instead of the cells, groups compared inside every condition they
    /// share and over all of them: each group's rank in each condition,
    /// each pair's difference and test (Holm-adjusted), and rliable's
    /// aggregates (IQM, P(A below B), stratified bootstrap intervals); two
    /// groups or more, or `all`, e.g. --compare A,B,C.
    #[arg(long, value_delimiter = ',', num_args = 1, value_name = "A,B,…|all", conflicts_with_all = ["by", "importance", "tuning", "pbt"])]
    pub compare: Vec<String>,
    /// An aligned table to read, or CSV or JSON for other tools (full
    /// precision, the same columns and a `cell` key to join the trials
    /// table on).
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

/// How the analysis counts diverged trials and compares cells.
#[derive(clap::Args)]
pub struct AnalysisArgs {
    /// What a diverged trial counts as: left out and counted (exclude),
    /// above every finite error for the median and the rank tests (worst;
    /// a mean over it is +∞), or a final error of X (as-error=X: choose X
    /// above the sweep's own errors; 0.382 is the motionless arm's over
    /// the paper's 10 000 steps).
    #[arg(long, default_value = "exclude", value_parser = parse_failures)]
    pub failures: Failures,
    /// The test of each cell against the control: on the means (Welch's t,
    /// or the paired t where the cell is paired with the control) or on the
    /// ranks (Mann–Whitney's U, or Wilcoxon's signed-rank test).
    #[arg(long, value_enum, default_value_t = Test::T)]
    pub test: Test,
    #[command(flatten)]
    pub fail: FailArgs,
}

impl AnalysisArgs {
    pub fn options(&self) -> summary::Options {
        summary::Options {
            failures: self.failures,
            test: self.test,
            fail_above: self.fail.fail_above,
        }
    }
}

/// What fails a trial that ran all its steps, for a reader.
#[derive(clap::Args)]
pub struct FailArgs {
    /// A trial that ran all its steps fails where its final error is above
    /// X rad, or it collapsed at a joint limit; counted as `--failures`
    /// counts diverged trials [default: as the trials table's `failed`
    /// says, the sweep's `fail_above` or the still arm's error].
    #[arg(long, value_name = "X", value_parser = parse_fail_above)]
    pub fail_above: Option<f64>,
}

fn parse_fail_above(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    summary::fail_above(x).map_err(|e| e.to_string())
}

fn parse_failures(s: &str) -> Result<Failures, String> {
    s.parse()
}

/// The backends `check` compares with the reference.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Checked {
    Gpu,
    Cpu,
}

#[derive(clap::Args)]
pub struct BackendArgs {
    /// Choose the GPU adapter by its index in `hfsweep devices`, its UUID
    /// (or its leading digits) or part of its name. Without it, a
    /// scheduler's binding (CUDA_VISIBLE_DEVICES, ROCR_VISIBLE_DEVICES,
    /// SLURM_STEP_GPUS) chooses, else the best.
    #[arg(long, value_name = "INDEX|UUID|NAME")]
    pub adapter: Option<String>,
    /// Cap the GPU memory one batch may use, e.g. 512MiB or 4GiB.
    #[arg(long, value_parser = parse_bytes)]
    pub gpu_memory: Option<u64>,
    /// The lazy method's truncation of its trace sums, on the fast CPU
    /// backend and the GPU alike: traces are followed until they decay below
    /// this (docs/MODEL-CHOICES.md).
    #[arg(long, default_value_t = backend::lazy::DEFAULT_CUTOFF, value_parser = parse_cutoff)]
    pub trace_cutoff: f64,
    /// Invocations per GPU workgroup (the lazy kernel's trials a workgroup,
    /// the dense one's invocations a trial); the results are the same for
    /// every size, the speed is not.
    #[arg(long, default_value_t = backend::gpu::WORKGROUP, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub workgroup: u32,
}

impl BackendArgs {
    pub fn into_options(self) -> backend::Options {
        backend::Options {
            adapter: self.adapter,
            memory: self.gpu_memory,
            cutoff: self.trace_cutoff,
            workgroup: self.workgroup,
        }
    }
}

pub fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
}

pub fn parse_interval(s: &str) -> Result<std::time::Duration, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if (0.1..=86_400.0).contains(&x) => Ok(std::time::Duration::from_secs_f64(x)),
        Ok(x) => Err(format!(
            "{x} is outside the allowed range [0.1, 86400] seconds"
        )),
        Err(_) => Err(format!("{s:?} is not a number of seconds such as 30")),
    }
}

pub fn parse_cutoff(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 1e-3 => Ok(x),
        Ok(x) => Err(format!("{x} is outside the allowed range (0, 1e-3]")),
        Err(_) => Err(format!("{s:?} is not a number such as 1e-7")),
    }
}

pub fn parse_bytes(s: &str) -> Result<u64, String> {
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
