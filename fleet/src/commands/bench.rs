//! `fleet bench`: the benchmarks are `fleet-bench`'s (its arguments, its
//! figures, its tables); this hands them what they need of this crate, a
//! whole sweep of a preset.

use crate::sweep::{Grid, Shard, SweepOptions, Transport};
use anyhow::Result;
use fleet_bench::figures::SweepFigure;
use fleet_bench::{BenchArgs, Host};
use fleet_core::params::Params;
use std::path::Path;
use std::process::ExitCode;

/// What the benchmark asks of this crate.
const HOST: Host = Host { sweep };

pub fn run(args: BenchArgs) -> Result<ExitCode> {
    fleet_bench::run(args, &HOST)
}

/// Sweep `preset` whole, in-process, with `jobs` jobs into `out`: the
/// benchmark's [`Host::sweep`].
fn sweep(preset: &str, jobs: usize, out: &Path) -> Result<SweepFigure> {
    let opts = SweepOptions {
        grid: Grid::load(Some(preset), None)?,
        params: Params::builtin(),
        out: out.to_path_buf(),
        shard: Shard::WHOLE,
        slurm_first: None,
        transport: Transport::InProcess,
        jobs,
        fleet_id: String::new(),
        progress: false,
    };
    let s = crate::sweep::sweep(&opts)?;
    Ok(SweepFigure {
        preset: preset.into(),
        jobs,
        runs: s.ran,
        robot_steps: s.robot_steps,
        seconds: s.seconds,
        robot_steps_per_second: s.robot_steps_per_second,
    })
}
