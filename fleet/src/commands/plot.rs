//! `fleet plot`: a recording's run drawn from above, as SVG or PNG.

use crate::output::emit;
use anyhow::{Context, Result};
use clap::Args;
use fleet_core::text::count;
use std::path::PathBuf;
use std::process::ExitCode;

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

/// Draw the run and say where the picture is.
pub fn run(args: PlotArgs) -> Result<ExitCode> {
    let drawn = fleet_monitor::plot::plot(&args.file, &args.out, args.size)
        .with_context(|| format!("{} cannot be plotted", args.file.display()))?;
    let (robots, steps) = (count(drawn.robots as u64, "robot"), count(drawn.steps as u64, "step"));
    emit(&format!("wrote {} ({robots}, {steps})", drawn.out.display()))?;
    Ok(ExitCode::SUCCESS)
}
