//! `fleet inspect`: a recording's channels, counts, duration, configuration,
//! ending and result.

use super::verify::FileArgs;
use crate::output::emit;
use anyhow::{Context, Result};
use std::process::ExitCode;

/// Print what the file holds.
pub fn run(args: FileArgs) -> Result<ExitCode> {
    let report = fleet_monitor::check::verify(&args.file)
        .with_context(|| format!("{} cannot be inspected", args.file.display()))?;
    emit(&if args.json { serde_json::to_string(&report)? } else { report.inspection() })?;
    Ok(ExitCode::SUCCESS)
}
