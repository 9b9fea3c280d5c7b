//! `fleet report`: a sweep folder's tables, figures and summaries.

use crate::output::{EXIT_PARTIAL, emit};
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
    /// Exit 0 although runs of the grid are missing (the report is written
    /// either way, every figure and conclusion marked as on partial data;
    /// without this such a report exits 5).
    #[arg(long)]
    pub allow_partial: bool,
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
    let missing = report.missing();
    if missing > 0 && !args.allow_partial {
        let shards: Vec<String> = report
            .shards
            .iter()
            .filter(|s| s.missing > 0)
            .map(|s| format!("shard {} misses {} of {}", s.shard, s.missing, s.expected))
            .collect();
        fleet_core::say!(
            "fleet report: {} of the grid's {} runs are missing ({}); the report is on partial data. Run the missing shards (the same fleet sweep command resumes each), or give --allow-partial",
            missing,
            report.expected,
            if report.shards.len() > 1 { shards.join(", ") } else { format!("{} recorded", report.recorded) }
        );
        return Ok(ExitCode::from(EXIT_PARTIAL));
    }
    Ok(ExitCode::SUCCESS)
}
