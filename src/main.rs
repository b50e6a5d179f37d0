//! The `hfsweep` binary: the command line (`cli`) over the library.

mod cli;

use clap::Parser;
use hfsweep::error::Kind;
use hfsweep::say;
use std::process::ExitCode;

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
