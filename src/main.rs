//! The `hfsweep` binary: the command line (`cli`) over the library.

mod cli;

use clap::Parser;
use hfsweep::error::Kind;
use hfsweep::say;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A closed pipe fails a write instead of killing the process: a run
    // whose `| tee` died goes on and writes its batch (`streams`).
    hfsweep::streams::ignore_sigpipe();
    hfsweep::backend::gpu::quiet_loader();
    let cli = cli::args::Cli::parse();
    match cli::execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let kind = Kind::of(&e);
            match kind {
                Kind::Input => say!("error: {e}"),
                Kind::Interrupted => say!("{e}"),
                Kind::Failed => say!("error: {e:#}"),
            }
            ExitCode::from(kind.exit_code())
        }
    }
}
