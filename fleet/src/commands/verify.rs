//! `fleet verify`: a recording's structure, CRCs, indexes, schemas and
//! counts checked.

use crate::output::emit;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// A recording to read, and how to print what is found (`fleet verify`,
/// `fleet inspect`).
#[derive(Args, Debug)]
pub struct FileArgs {
    /// An MCAP recording.
    pub file: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Check the file and print the verdict.
pub fn run(args: FileArgs) -> Result<ExitCode> {
    let report = fleet_monitor::check::verify(&args.file)?;
    emit(&if args.json { serde_json::to_string(&report)? } else { report.verdict() })?;
    Ok(ExitCode::SUCCESS)
}
