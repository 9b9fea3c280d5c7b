//! `fleet verify`, `fleet inspect`, `fleet plot`: a recording read back.

use crate::output::emit;
use anyhow::{Context, Result};
use clap::Args;
use fleet_core::text::count;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct FileArgs {
    /// An MCAP recording.
    pub file: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// An MCAP recording.
    pub file: PathBuf,
    /// The picture to write: a .svg or .png file.
    #[arg(short, long, value_name = "OUT")]
    pub out: PathBuf,
    /// Width and height of the picture, in pixels.
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(100..=8000))]
    pub size: u32,
}

/// Check the file and print the verdict.
pub fn verify(args: FileArgs) -> Result<ExitCode> {
    let report = fleet_monitor::check::verify(&args.file)?;
    emit(&if args.json { serde_json::to_string(&report)? } else { report.verdict() })?;
    Ok(ExitCode::SUCCESS)
}

/// Print what the file holds.
pub fn inspect(args: FileArgs) -> Result<ExitCode> {
    let report = fleet_monitor::check::verify(&args.file)
        .with_context(|| format!("{} cannot be inspected", args.file.display()))?;
    emit(&if args.json { serde_json::to_string(&report)? } else { report.inspection() })?;
    Ok(ExitCode::SUCCESS)
}

/// Draw the run and say where the picture is.
pub fn plot(args: PlotArgs) -> Result<ExitCode> {
    let drawn = fleet_monitor::plot::plot(&args.file, &args.out, args.size)
        .with_context(|| format!("{} cannot be plotted", args.file.display()))?;
    let (robots, steps) = (count(drawn.robots as u64, "robot"), count(drawn.steps as u64, "step"));
    emit(&format!("wrote {} ({robots}, {steps})", drawn.out.display()))?;
    Ok(ExitCode::SUCCESS)
}
