//! `fleet sweep`: a grid of runs, in-process on all cores or as fleets.

use crate::output::emit;
use crate::sweep::{Grid, Layout, ShardArg, SweepOptions, Transport};
use anyhow::Result;
use clap::Args;
use fleet_core::params::Params;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// A built-in grid: paper (the paper's 9,450 runs and low-mass Consume,
    /// base seed 1), paper-x8 (the same over base seeds 1-8), faults (drop
    /// rates, ranges, killed agents) or sensitivity (the paper's protocol
    /// with each chosen value moved alone).
    #[arg(long, conflicts_with = "grid")]
    pub preset: Option<String>,
    /// A grid file (TOML, as the presets in grids/).
    #[arg(long, value_name = "FILE")]
    pub grid: Option<PathBuf>,
    /// Run the grid's whole protocol R times, replicate r with base seed
    /// SEED + r - 1 [default: the grid's, 1 for most]. A folder swept
    /// with fewer replicates grows, keeping its records.
    #[arg(long, value_name = "R", value_parser = parse_replicates)]
    pub replicates: Option<u32>,
    /// The sweep folder: records, then the report [default: results/NAME].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at a time [default: one per core; 1 with --transport ipc].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Run only the K-th of N disjoint shares of the grid (K/N, e.g. 2/3);
    /// the report merges the shards found in the folder. `auto`: the share
    /// of this task of a batch scheduler's array job (Slurm:
    /// SLURM_ARRAY_TASK_ID, _MIN, _MAX, _COUNT and _STEP, an array A-B
    /// without gaps or step; a task resubmitted alone keeps its share of
    /// the array that started the folder, as shards.json records it; a
    /// Kubernetes Indexed Job: JOB_COMPLETION_INDEX and FLEET_SHARDS).
    #[arg(long, value_name = "K/N|auto", default_value = "1/1")]
    pub shard: ShardArg,
    /// in-process, or ipc: every run as a real fleet of processes (slow;
    /// for spot checks).
    #[arg(long, value_enum, default_value = "in-process")]
    pub transport: Transport,
    /// A parameter file (a full, edited copy of params/model.toml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// A behaviour file: every study's runs of its task run it in place of
    /// the built-in controller (records name it); repeatable, one per task.
    #[arg(long, value_name = "FILE")]
    pub behaviour: Vec<PathBuf>,
    /// With --transport ipc: run K of the grid is fleet ID-K [default: s<pid>].
    #[arg(long, value_name = "ID")]
    pub fleet_id: Option<String>,
    /// No progress on stderr (a bar on a terminal, otherwise a line per 5 %
    /// of the runs, with the time elapsed and an estimate of the time left).
    #[arg(long, short)]
    pub quiet: bool,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

fn parse_replicates(s: &str) -> Result<u32, String> {
    let n: u32 = s.parse().map_err(|_| format!("'{s}' is not a number of replicates"))?;
    if n == 0 {
        return Err("0 replicates would run nothing: give 1 (the protocol once) or more".into());
    }
    Ok(n)
}

/// Sweep the grid into its folder and print the summary.
pub fn run(args: SweepArgs) -> Result<ExitCode> {
    let mut grid = Grid::load(args.preset.as_deref(), args.grid.as_deref())?;
    if let Some(r) = args.replicates {
        grid.replicates = r;
        grid.check(&format!("grid '{}' with --replicates {r}", grid.name))?;
    }
    for study in &mut grid.studies {
        // Only the tasks a study runs take a file (a grid's studies differ).
        for path in &args.behaviour {
            let b = fleet_core::behaviour::Behaviour::cached(path)?;
            if study.task.contains(&b.task) && !study.behaviour.contains(path) {
                study.behaviour.push(path.clone());
            }
        }
    }
    let params = match &args.params {
        Some(path) => Params::from_file(path)?,
        None => Params::builtin(),
    };
    let cores = fleet_core::process::cores();
    let jobs = args.jobs.map_or(
        match args.transport {
            Transport::InProcess => cores,
            Transport::Ipc => 1,
        },
        |j| j as usize,
    );
    let out = args.out.unwrap_or_else(|| PathBuf::from("results").join(&grid.name));
    let (shard, slurm_first) = args.shard.resolve(Layout::read(&out)?.as_ref()).map_err(anyhow::Error::msg)?;
    let opts = SweepOptions {
        grid,
        params,
        out,
        shard,
        slurm_first,
        transport: args.transport,
        jobs,
        fleet_id: args.fleet_id.unwrap_or_else(|| format!("s{}", std::process::id())),
        progress: !args.quiet,
    };
    let summary = crate::sweep::sweep(&opts)?;
    emit(&if args.json { serde_json::to_string(&summary)? } else { summary.text() })?;
    Ok(ExitCode::SUCCESS)
}
