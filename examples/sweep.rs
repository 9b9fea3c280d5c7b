//! A sweep from a grid built in code: Forage with one and two robots and
//! one and two attractors, a few runs each, run in-process into a
//! temporary folder, then the sweep's summary and its records.
//!
//! ```text
//! cargo run -p fleet-examples --example sweep
//! ```

use anyhow::Result;
use fleet::sweep::{Grid, Shard, Study, SweepOptions, SweepSummary, Transport, read_records, sweep};
use fleet_core::config::{CommLevel, Degradation, MassVariant, Task};
use fleet_core::params::Params;
use std::path::Path;

fn main() -> Result<()> {
    let out = std::env::temp_dir().join(format!("fleet-example-sweep-{}", std::process::id()));
    let summary = run(grid(3), &out);
    let _ = std::fs::remove_dir_all(&out);
    println!("{}\n(a temporary folder, removed again)", summary?.text());
    Ok(())
}

/// Forage without communication, robots 1-2, work 1-2, `runs` runs a cell.
fn grid(runs: u32) -> Grid {
    let paper = Degradation::default();
    Grid {
        name: "example".into(),
        description: "Forage, robots 1-2, work 1-2".into(),
        seed: 1,
        runs,
        replicates: 1,
        not_run: Default::default(),
        studies: vec![Study {
            name: "forage".into(),
            factor: None,
            task: vec![Task::Forage],
            comm: vec![CommLevel::None],
            robots: vec![1, 2],
            work: vec![1, 2],
            mass: vec![MassVariant::Baseline],
            obstacles: None,
            drop_rate: vec![paper.drop_rate],
            comm_range: vec![paper.range],
            comm_delay: vec![paper.delay],
            kills: vec![0],
            kill_step: None,
            restart: false,
            max_steps: None,
            set: Default::default(),
            behaviour: Vec::new(),
            world: None,
        }],
    }
}

/// Sweep `grid` in-process with the built-in parameters into the folder
/// `out` (all cores), and print each run's record.
fn run(grid: Grid, out: &Path) -> Result<SweepSummary> {
    let opts = SweepOptions {
        grid,
        params: Params::builtin(),
        out: out.to_path_buf(),
        shard: Shard::WHOLE,
        slurm_first: None,
        transport: Transport::InProcess,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        fleet_id: "example".into(),
        progress: false,
    };
    let summary = sweep(&opts)?;
    // In the grid's order: the records file holds them as they finished.
    let mut records = read_records(out)?;
    records.sort_by_key(|r| (r.key.robots, r.key.work, r.key.run));
    for r in records {
        let s = &r.key;
        let end = if r.timed_out { "timed out after" } else { "completed in" };
        println!("{} robots, work {}, run {}: {end} {} steps", s.robots, s.work, s.run, r.steps);
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_grid_is_swept() {
        let out = std::env::temp_dir().join(format!("fleet-example-sweep-test-{}", std::process::id()));
        let summary = run(grid(1), &out);
        let _ = std::fs::remove_dir_all(&out);
        let summary = summary.unwrap();
        assert_eq!((summary.grid_runs, summary.ran), (4, 4));
    }
}
