//! `fleet sim`: one run in-process.

use crate::args::RunArgs;
use crate::output::{emit, exit_code};
use crate::sim::Sim;
use anyhow::{Context, Result};
use clap::Args;
use fleet_core::params::Params;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Print the parameter set (value, unit, source, reason) and exit.
    #[arg(long)]
    pub print_params: bool,
    /// Record the run to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Chunk compression of the recording: zstd, lz4 or none.
    #[arg(long, default_value = "zstd")]
    pub compression: fleet_monitor::recorder::Compression,
    /// Record every perception slice (`/perception`) too; without it
    /// `fleet replay FILE --perception` derives them from the recording.
    #[arg(long, requires = "record")]
    pub record_perception: bool,
    /// Write the run's world (obstacles, attractors, every robot's start)
    /// to this file as a world file, then run: `--world FILE` gives the
    /// same run.
    #[arg(long, value_name = "FILE")]
    pub dump_world: Option<PathBuf>,
}

/// Run the run (recorded if asked) and print its result, or print the
/// parameter set.
pub fn run(args: SimArgs) -> Result<ExitCode> {
    if args.print_params {
        let params = args.run.params()?;
        print_params(&params, args.json)?;
        return Ok(ExitCode::SUCCESS);
    }
    let setup = args.run.setup()?;
    let sim = Sim::new(setup)?;
    if let Some(path) = &args.dump_world {
        let starts: Vec<_> = sim.world().robots().iter().map(|r| (r.position, r.heading)).collect();
        let text = sim.scenario().world_file_text(&sim.setup().params, &starts);
        std::fs::write(path, text).with_context(|| format!("cannot write the world file {}", path.display()))?;
        fleet_core::say!("wrote the world to {}", path.display());
    }
    let result = match &args.record {
        Some(path) => {
            let (result, summary) = crate::record::run_recorded(sim, path, args.compression, args.record_perception)?;
            fleet_core::say!("recorded {} to {}", fleet_core::text::count(summary.total(), "message"), path.display());
            result
        }
        None => sim.run(),
    };
    if args.json {
        emit(&serde_json::to_string(&result).context("cannot encode the result")?)?;
    } else {
        emit(&result.summary())?;
    }
    Ok(exit_code(&result))
}

fn print_params(params: &Params, json: bool) -> Result<()> {
    let lines = params.lines();
    if json {
        let rows: Vec<serde_json::Value> = lines
            .iter()
            .map(|l| {
                serde_json::json!({
                    "name": l.name,
                    "value": l.value.parse::<serde_json::Value>().unwrap_or(serde_json::Value::String(l.value.clone())),
                    "unit": l.unit,
                    "source": l.source.to_string(),
                    "doc": l.doc,
                })
            })
            .collect();
        return emit(&serde_json::to_string_pretty(&rows)?);
    }
    let width = lines.iter().map(|l| l.name.len()).max().unwrap_or(0);
    let vwidth = lines.iter().map(|l| l.value.len() + l.unit.len() + 1).max().unwrap_or(0);
    let mut text = String::new();
    for l in &lines {
        let value = format!("{} {}", l.value, l.unit);
        text += &format!("{:width$}  {:vwidth$}  {:6}  {}\n", l.name, value, l.source.to_string(), l.doc);
    }
    emit(text.trim_end())
}
