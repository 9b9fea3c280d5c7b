//! What the subcommands print and the exit statuses they end with (counts
//! in plain English are [`fleet_core::text::count`]).

use anyhow::{Context, Result};
use fleet_core::result::RunResult;
use std::process::ExitCode;

/// The exit status of `fleet sim` and `fleet run` for a run that ended
/// because every robot had failed with none to come back: nothing more
/// could happen in it.
pub const EXIT_ALL_FAILED: u8 = 3;
/// The exit status of a `fleet replay` whose run differs from the
/// recording's in some step (an error, such as a file that cannot be
/// replayed, is 1).
pub const EXIT_DIFFERS: u8 = 4;
/// The exit status of a `fleet report` of a folder with runs missing
/// (without `--allow-partial`): the report is written, on partial data.
pub const EXIT_PARTIAL: u8 = 5;
/// The exit status of a `fleet run` stopped by Ctrl-C, SIGTERM or the live view (the
/// convention for a process ended by SIGINT).
pub const EXIT_STOPPED: u8 = 130;

/// Print `text` and a newline on stdout. A closed pipe (`fleet ... | head`)
/// ends the output quietly instead of panicking.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other.context("cannot write to stdout")?),
    }
}

/// The exit status of a run that was not stopped: see [`EXIT_ALL_FAILED`].
pub fn exit_code(result: &RunResult) -> ExitCode {
    if result.all_failed_at.is_some() { ExitCode::from(EXIT_ALL_FAILED) } else { ExitCode::SUCCESS }
}
