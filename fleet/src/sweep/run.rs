//! One run of a sweep: its key (everything that determines it, and the
//! one way from a grid's row to a `RunConfig`), its record (what a sweep
//! keeps of it), and running it, in-process or as a real fleet.

use crate::launch::{LaunchOptions, Recording};
use crate::sim::{Setup, Sim};
use anyhow::{Result, ensure};
use fleet_core::behaviour::Behaviour;
use fleet_core::config::{CommLevel, DEFAULT_RESTART_DELAY, Degradation, FaultPlan, MassVariant, RunConfig, Task};
use fleet_core::params::{Overrides, Params};
use fleet_core::result::REJOINED;
use fleet_core::wire::FailReason;
use fleet_core::world_file::WorldFile;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Everything that determines one run of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunKey {
    pub task: Task,
    pub comm: CommLevel,
    pub robots: usize,
    pub work: u32,
    pub seed: u64,
    pub run: u32,
    pub mass: MassVariant,
    pub obstacles: f32,
    pub drop_rate: f32,
    pub comm_range: f32,
    pub comm_delay: u32,
    pub kills: usize,
    pub kill_step: Option<u32>,
    pub restart: bool,
    pub max_steps: u32,
    /// Values of the parameter set changed for this run (its study's
    /// `set`); absent when none is, so that every other run's key is what
    /// it was before the field existed.
    #[serde(default, skip_serializing_if = "Overrides::is_empty")]
    pub set: Overrides,
    /// The behaviour file the run's robots run, by its path; absent for
    /// the built-in controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behaviour: Option<PathBuf>,
    /// The world file of the run's scene, by its path; absent for a
    /// generated world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<PathBuf>,
}

/// What a sweep keeps of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    #[serde(flatten)]
    pub key: RunKey,
    pub steps: u32,
    pub completed: bool,
    pub timed_out: bool,
    /// The run ended at this step because every robot had failed (see
    /// `RunResult::all_failed_at`); absent otherwise, so that every other
    /// record is what it was before the key existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub all_failed_at: Option<u32>,
    pub digest: String,
}

impl Record {
    /// The record of run `spec` that ended in `r`.
    pub fn of(spec: &RunKey, r: fleet_core::result::RunResult) -> Record {
        Record {
            key: spec.clone(),
            steps: r.steps,
            completed: r.completed,
            timed_out: r.timed_out,
            all_failed_at: r.all_failed_at,
            digest: r.digest,
        }
    }

    /// Did the run fail its task: timed out, or lost every robot? A run
    /// whose robots all failed could only have timed out had it gone on.
    pub fn failed(&self) -> bool {
        self.timed_out || self.all_failed_at.is_some()
    }

    /// The steps the run counts for in the report's performance: the steps
    /// it took (the timeout for a run that timed out), and the timeout for
    /// one whose robots all failed, which would have run to it.
    pub fn performance_steps(&self) -> u32 {
        if self.all_failed_at.is_some() { self.key.max_steps } else { self.steps }
    }
}

impl RunKey {
    /// The key of the run `config` describes. A sweep's runs have no kills
    /// but those drawn from the seed, which the key holds as they were
    /// asked for.
    pub fn of(config: &RunConfig) -> RunKey {
        let random = config.faults.random;
        RunKey {
            task: config.task,
            comm: config.comm,
            robots: config.robots,
            work: config.work,
            seed: config.seed,
            run: config.run,
            mass: config.mass,
            obstacles: config.obstacle_coverage_pct,
            drop_rate: config.degradation.drop_rate,
            comm_range: config.degradation.range,
            comm_delay: config.degradation.delay,
            kills: random.map_or(0, |k| k.count),
            kill_step: random.and_then(|k| k.at),
            restart: config.faults.restart,
            max_steps: config.max_steps,
            set: config.set.clone(),
            behaviour: None,
            world: config.world.as_ref().map(|w| PathBuf::from(&w.origin)),
        }
    }

    /// The run's identity in a sweep folder: its JSON (fixed field order).
    pub fn id(&self) -> String {
        serde_json::to_string(self).expect("a run key serializes")
    }

    /// The run's cell: everything but the scenario index.
    pub fn cell(&self) -> RunKey {
        RunKey { run: 0, ..self.clone() }
    }

    /// The run this key names, checked: the one way from a grid's row (or
    /// a record) to a [`RunConfig`].
    pub fn config(&self) -> Result<RunConfig> {
        let mut c = RunConfig {
            task: self.task,
            comm: self.comm,
            robots: self.robots,
            work: self.work,
            seed: self.seed,
            run: self.run,
            obstacle_coverage_pct: self.obstacles,
            mass: self.mass,
            degradation: Degradation { drop_rate: self.drop_rate, range: self.comm_range, delay: self.comm_delay },
            radio_schedule: Vec::new(),
            range_schedule: Vec::new(),
            max_steps: self.max_steps,
            faults: FaultPlan { restart: self.restart, restart_delay: DEFAULT_RESTART_DELAY, ..FaultPlan::default() },
            set: self.set.clone(),
            behaviour: match &self.behaviour {
                Some(path) => Some(Behaviour::cached(path)?),
                None => None,
            },
            world: match &self.world {
                Some(path) => Some(WorldFile::cached(path)?),
                None => None,
            },
        };
        c.kill_random(self.kills, self.kill_step)?;
        c.validate()?;
        Ok(c)
    }
}

/// Run one run on this thread, on the base parameter set `params`.
pub fn run_in_process(spec: &RunKey, params: &Params) -> Result<Record> {
    let setup = Setup::new(spec.config()?, params.clone(), &[])?;
    Ok(Record::of(spec, Sim::new(setup)?.run()))
}

/// Run one run on this thread with its own parameter set (`set` applied).
pub(super) fn run_with(spec: &RunKey, params: Params) -> Result<Record> {
    let setup = Setup::with_params(spec.config()?, params, &[])?;
    Ok(Record::of(spec, Sim::new(setup)?.run()))
}

/// The parameter set of every variant of a sweep (each distinct `set` of
/// its runs), worked out once rather than once per run.
pub(super) struct Variants(Vec<(Overrides, Params)>);

impl Variants {
    pub(super) fn of(runs: &[&RunKey], params: &Params) -> Result<Variants> {
        let mut out: Vec<(Overrides, Params)> = Vec::new();
        for spec in runs {
            if !out.iter().any(|(set, _)| *set == spec.set) {
                out.push((spec.set.clone(), params.with_overrides(&spec.set)?));
            }
        }
        Ok(Variants(out))
    }

    pub(super) fn params(&self, spec: &RunKey) -> &Params {
        &self.0.iter().find(|(set, _)| *set == spec.set).expect("every run's variant is known").1
    }
}

/// Run one run as a real fleet of processes (no recording), with its own
/// parameter set `params` (`set` applied), as fleet `fleet_id`.
pub fn run_ipc(spec: &RunKey, params: Params, fleet_id: &str) -> Result<Record> {
    let setup = Setup::with_params(spec.config()?, params, &[])?;
    let opts = LaunchOptions { fleet_id: Some(fleet_id.into()), record: Recording::Off, ..LaunchOptions::default() };
    let r = crate::launch::launch(&setup, &opts)?.result;
    ensure!(
        !r.faults.iter().any(|f| f.event != FailReason::Killed.name() && f.event != REJOINED),
        "run {} had faults {:?} it did not plan",
        spec.id(),
        r.faults
    );
    Ok(Record::of(spec, r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Grid;

    #[test]
    fn a_key_is_a_thin_view_of_its_run_and_gives_it_back() {
        let params = Params::builtin();
        for preset in ["paper", "faults", "sensitivity"] {
            let grid = Grid::load(Some(preset), None).unwrap();
            for key in grid.expand(&params).unwrap().iter().step_by(97) {
                let config = key.config().unwrap();
                assert_eq!(&RunKey::of(&config), key, "{preset}");
                assert_eq!(config.faults.kills.len(), key.kills, "{preset}: {}", key.id());
            }
        }
    }
}
