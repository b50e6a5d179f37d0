//! The `hfsweep` command line, ripgrep's shape: `args` holds every
//! subcommand's flags, and each subcommand is one function, grouped by what
//! it works on (`run`; `results`, the directories it writes; `machine`, the
//! backends). The library does the work; these parse, call and print.

pub mod args;
mod machine;
mod results;
mod run;

use args::Command;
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
pub(crate) use {out, outln};

/// Runs one subcommand.
pub fn execute(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run(a) => run::run(a),
        Command::Plot(a) => results::plot(a),
        Command::Report(a) => results::report(a),
        Command::Claims(a) => results::claims(a),
        Command::Merge(a) => results::merge(a),
        Command::Repair(a) => results::repair(a),
        Command::Fit(a) => results::fit(a),
        Command::Summarize(a) => results::summarize(a),
        Command::Plan(a) => machine::plan(a),
        Command::Check(a) => machine::check(a),
        Command::Bench(a) => machine::bench(a),
        Command::Devices => machine::devices(),
        Command::Params => machine::params(),
    }
}

/// What a reader should know about the results it read, on standard error.
pub(crate) fn warn(notes: &[String]) {
    for note in notes {
        say!("warning: {note}");
    }
}
