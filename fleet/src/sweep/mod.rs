//! `fleet sweep`: a grid of runs, run in-process on all cores (or through
//! real fleets), one record per run appended to a folder as it finishes.
//!
//! A grid (a TOML file; the presets are in `grids/`) is a list of studies,
//! each a product of factor lists. Expanding it gives every run once (runs
//! two studies share, such as the baseline cell of a fault study, are run
//! once), in a fixed order: the `k`-th of `N` shards takes the runs whose
//! index is `k - 1` modulo `N`.
//!
//! The folder holds `sweep.json` (the grid and the parameter set; a resumed
//! or sharded sweep must match it), for a sharded sweep `shards.json` (its
//! number of shards, and the first task of the Slurm array that started
//! it: [`Layout`]), and the records as JSON Lines, one file per shard
//! (`runs.jsonl`, or `runs-K-of-N.jsonl`). A sweep started again skips
//! every run already recorded in any of them; a record cut short by an
//! interruption is dropped and run again. A folder of another sweep
//! (another `sweep.json`, records without one, or a record that is not a
//! run of the grid) is refused before anything in it is touched.
//!
//! Many processes write one folder at once (the tasks of an array job, on
//! as many nodes): `sweep.json` and `shards.json` are made whole under a
//! scratch name of the process's own and linked into place, so the first
//! writer's stands and a later one reads it back and compares; each records
//! file is written under an exclusive `flock`, which a second writer of the
//! same shard waits for, and only under it is a cut last line removed.

mod grid;
mod options;
mod run;
mod scheduler;
mod shard;
mod store;
mod summary;

pub use grid::{Factor, Grid, PRESETS, Study};
pub use options::{SweepOptions, Transport};
pub use run::{Record, RunKey, run_in_process, run_ipc};
pub use scheduler::{Array, K8S_SHARDS_VAR, ShardArg};
pub use shard::{LAYOUT, Layout, Shard};
pub use store::{MANIFEST, Manifest, read_records};
pub use summary::SweepSummary;
pub(crate) use summary::as_text;

use crate::progress::{Kind, Progress};
use anyhow::{Context, Result};
use run::{Variants, run_with};
use std::io::Write;
use std::time::Instant;
use store::{check_folder, open_folder};

/// Run a sweep (or what is left of it) into its folder.
pub fn sweep(opts: &SweepOptions) -> Result<SweepSummary> {
    use rayon::prelude::*;
    let all = opts.grid.expand(&opts.params)?;
    if opts.transport == Transport::Ipc {
        let last = format!("{}-{}", opts.fleet_id, all.len().saturating_sub(1));
        fleet_core::channels::validate_fleet_id(&last).context("--fleet-id cannot name the sweep's fleets")?;
    }
    let mine: Vec<(usize, &RunKey)> = all.iter().enumerate().filter(|(i, _)| opts.shard.takes(*i)).collect();
    let manifest = Manifest {
        fleet_version: env!("CARGO_PKG_VERSION").into(),
        grid: opts.grid.clone(),
        params: opts.params.clone(),
    };
    // Nothing is written before the folder is known to hold this sweep, or nothing.
    let found = check_folder(&opts.out, &manifest, &all)?;
    let variants = Variants::of(&mine.iter().map(|(_, s)| *s).collect::<Vec<_>>(), &opts.params)?;
    let grown_from = found.grown_from;
    let (records_path, file, done) = open_folder(opts, &manifest, found)?;
    let pending: Vec<(usize, &RunKey)> = mine.iter().copied().filter(|(_, s)| !done.contains(&s.id())).collect();
    let skipped = mine.len() - pending.len();
    // Held (and its lock) until the sweep ends.
    let mut file = std::io::BufWriter::new(file);
    let mut bar = Progress::new(Kind::Sweep, pending.len() as u64, opts.progress);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(opts.jobs).build()?;
    let variants = &variants;
    let start = Instant::now();
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Record>>(1024);
    let (mut ran, mut timeouts, mut all_failed, mut robot_steps) = (0usize, 0usize, 0usize, 0u64);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let result: Result<()> = std::thread::scope(|scope| {
        let failed = &failed;
        let pending = &pending;
        let worker = scope.spawn(move || {
            pool.install(|| {
                pending.par_iter().for_each_with(tx, |tx, &(i, spec)| {
                    if failed.load(std::sync::atomic::Ordering::Relaxed) {
                        return;
                    }
                    let params = variants.params(spec).clone();
                    let r = match opts.transport {
                        Transport::InProcess => run_with(spec, params),
                        Transport::Ipc => run_ipc(spec, params, &format!("{}-{i}", opts.fleet_id)),
                    };
                    let _ = tx.send(r.with_context(|| format!("run {} failed", spec.id())));
                })
            })
        });
        let mut first_error = None;
        for r in rx {
            match r {
                Ok(record) => {
                    let line = serde_json::to_string(&record)?;
                    writeln!(file, "{line}")
                        .and_then(|_| file.flush())
                        .with_context(|| format!("cannot write {}", records_path.display()))?;
                    ran += 1;
                    timeouts += record.timed_out as usize;
                    all_failed += record.all_failed_at.is_some() as usize;
                    robot_steps += record.steps as u64 * record.key.robots as u64;
                    bar.set(ran as u64);
                }
                Err(e) => {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
        worker.join().expect("the sweep's workers do not panic");
        first_error.map_or(Ok(()), Err)
    });
    let seconds = start.elapsed().as_secs_f64();
    result.with_context(|| {
        format!(
            "the sweep stopped after {ran} new runs (kept in {}; the same command resumes it)",
            records_path.display()
        )
    })?;
    bar.finish(ran as u64);
    Ok(SweepSummary {
        grid: opts.grid.name.clone(),
        out: opts.out.clone(),
        records: records_path,
        shard: opts.shard,
        transport: opts.transport,
        jobs: opts.jobs,
        replicates: opts.grid.replicates,
        grown_from,
        grid_runs: all.len(),
        shard_runs: mine.len(),
        skipped,
        ran,
        timeouts,
        all_failed,
        robot_steps,
        seconds,
        robot_steps_per_second: if seconds > 0.0 { robot_steps as f64 / seconds } else { 0.0 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Setup, Sim};
    use fleet_core::params::{Overrides, Params};
    use std::path::Path;

    pub(super) const GRID: &str = r#"
name = "plain"
seed = 1
runs = 1
[[study]]
name = "cells"
task = ["forage"]
comm = ["none"]
robots = [1]
work = [1]
"#;

    pub(super) fn options(grid: &Grid, out: &Path) -> SweepOptions {
        SweepOptions {
            grid: grid.clone(),
            params: Params::builtin(),
            out: out.to_path_buf(),
            shard: Shard::WHOLE,
            slurm_first: None,
            transport: Transport::InProcess,
            jobs: 1,
            fleet_id: "unused".into(),
            progress: false,
        }
    }

    /// The builtin parameter set with schema.noise_gain_busy = `gain`.
    pub(super) fn moved(gain: &str) -> Params {
        let set = [fleet_core::params::parse_override(&format!("schema.noise_gain_busy={gain}")).unwrap()];
        Params::builtin().with_overrides(&set.into_iter().collect()).unwrap()
    }

    pub(super) const VARIANTS: &str = r#"
name = "variants"
seed = 4
runs = 2
[[study]]
name = "plain"
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
[[study]]
name = "gain-half"
set = { "schema.noise_gain_busy" = 0.05 }
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
[[study]]
name = "gain-half-again"
set = { schema.noise_gain_busy = 0.05 }
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
"#;

    #[test]
    fn a_study_that_changes_parameters_runs_with_them_and_apart() {
        let params = Params::builtin();
        let grid = Grid::parse(VARIANTS, "v.toml").unwrap();
        let runs = grid.expand(&params).unwrap();
        // The two studies with equal sets share their runs; the plain one does not.
        assert_eq!(runs.len(), 4);
        assert!(!runs[0].id().contains("set"), "{}", runs[0].id());
        assert!(runs[2].id().ends_with(r#","set":{"schema.noise_gain_busy":0.05}}"#), "{}", runs[2].id());
        assert_eq!(RunKey { set: Overrides::new(), ..runs[2].clone() }, runs[0]);
        assert_eq!(runs[2].config().unwrap().set, runs[2].set);
        // In-process, the run is the run of the changed parameter set.
        let r = run_in_process(&runs[2], &params).unwrap();
        let mut by_hand = runs[0].clone();
        by_hand.set = Overrides::new();
        let setup = Setup::new(by_hand.config().unwrap(), moved("0.05"), &[]).unwrap();
        let direct = Sim::new(setup).unwrap().run();
        assert_eq!((r.steps, &r.digest), (direct.steps, &direct.digest));
        // A sweep records both, and the report reads them apart.
        let dir = std::env::temp_dir().join(format!("fleet-sweep-variants-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(sweep(&options(&grid, &dir)).unwrap().ran, 4);
        let recorded = read_records(&dir).unwrap();
        assert_eq!(recorded.iter().filter(|r| r.key.set.is_empty()).count(), 2);
        assert!(recorded.contains(&r));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
