//! `fleet report`: a sweep folder's tables, figures and summaries.

use crate::output::emit;
use anyhow::Result;
use clap::Args;
use fleet_core::text::count;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A sweep folder (`fleet sweep --out DIR`).
    pub dir: PathBuf,
    /// Print the summaries as one JSON object: speedup and performance
    /// ratios per task, as fractions, and the conclusions; with replicates
    /// each figure's mean over them, with variants the sensitivity table.
    #[arg(long)]
    pub json: bool,
    /// Also draw every figure as PNG (twice the SVG's size; needs a system
    /// font for the text).
    #[arg(long)]
    pub png: bool,
}

/// Write the folder's report and print its summaries.
pub fn run(args: ReportArgs) -> Result<ExitCode> {
    let report = crate::report::Report::build(&args.dir)?;
    let written = report.write(args.png)?;
    if args.json {
        emit(&serde_json::to_string(&report.json())?)?;
    } else {
        let missing = report.missing();
        let note = match missing {
            0 => String::new(),
            1 => " (1 run of the grid is missing)".to_string(),
            n => format!(" ({n} runs of the grid are missing)"),
        };
        let sensitivity = report.sensitivity.as_ref().map(|s| format!("\n{}", s.markdown())).unwrap_or_default();
        emit(&format!(
            "{}{}\nwrote {} with {} and {}, from {} runs{note}",
            written.summary.trim_end(),
            sensitivity.trim_end(),
            written.report.display(),
            count(written.tables as u64, "table"),
            count(written.figures as u64, "figure"),
            report.recorded
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}
