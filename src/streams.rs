//! Writing to standard error and standard output without letting them end
//! a run: a closed pipe (`| tee log` killed first) or a full disk under a
//! log file must not stop a run or lose the batch in flight.
//!
//! Messages to standard error are dropped when they cannot be written; the
//! exit code still says what happened. What a command prints as its result
//! on standard output is an error when it cannot be written, except to a
//! reader that stopped early (`| head`), which ends the command quietly.

use std::io::Write;

/// Writes a line to standard error, dropping it if it cannot be written.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::streams::to_stderr(format_args!($($arg)*))
    };
}

#[doc(hidden)]
pub fn to_stderr(args: std::fmt::Arguments<'_>) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// Writes a command's result to standard output. A reader that closed the
/// pipe gets nothing more and the command succeeds, as `cat` would; any
/// other failure (a full disk) is an error naming it.
pub fn emit(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::anyhow!("cannot write to standard output: {e}"))
        }
        _ => Ok(()),
    }
}

/// Ignores SIGPIPE, so that a write to a closed pipe fails with an error
/// (which the writers here drop or report) instead of killing the process.
pub fn ignore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to ignore, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
}
