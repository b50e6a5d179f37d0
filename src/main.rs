//! The `hfsweep` command line: parse, call the library, print.

use clap::{Parser, Subcommand};
use hfsweep::backend::{self, Choice};
use hfsweep::output::summary::{self, Format};
use hfsweep::sweep::{InputError, Sweep};
use std::path::PathBuf;
use std::process::ExitCode;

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
    Run {
        /// The sweep file (TOML), e.g. sweeps/paper.toml.
        sweep: PathBuf,
        /// Output directory [default: results/<sweep name>].
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = Choice::Auto)]
        backend: Choice,
        /// Replace the results in a non-empty output directory.
        #[arg(long)]
        force: bool,
    },
    /// Show what a sweep will run, and the memory it needs, without running it.
    Plan { sweep: PathBuf },
    /// List every model parameter a sweep file can set, with its default and range.
    Params,
    /// Mean and standard error of the final error for each cell of a results directory.
    Summarize {
        dir: PathBuf,
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<InputError>().is_some() {
                eprintln!("error: {e}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

fn execute(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run {
            sweep,
            out,
            backend,
            force,
        } => {
            let sweep = Sweep::load(&sweep)?;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&sweep.name));
            let (backend, picked) = backend::select(backend)?;
            hfsweep::run::prepare_output(&out, force)?;
            eprintln!("{picked}");
            eprintln!(
                "sweep `{}`: {} trials × {} steps into {}",
                sweep.name,
                sweep.trials.len(),
                sweep.steps,
                out.display()
            );
            let bar = indicatif::ProgressBar::new(0);
            let report = hfsweep::run::run(&sweep, backend.as_ref(), &out, &bar)?;
            eprintln!(
                "done: {} trials ({} diverged) in {:.1} s, {} parts in {}",
                report.trials,
                report.diverged,
                report.elapsed.as_secs_f64(),
                report.parts,
                out.display()
            );
            Ok(())
        }
        Command::Plan { sweep } => {
            let sweep = Sweep::load(&sweep)?;
            print!("{}", hfsweep::plan::describe(&sweep));
            Ok(())
        }
        Command::Params => {
            print!("{}", hfsweep::plan::parameters());
            Ok(())
        }
        Command::Summarize { dir, format } => {
            print!("{}", summary::summarize(&dir)?.render(format));
            Ok(())
        }
    }
}
