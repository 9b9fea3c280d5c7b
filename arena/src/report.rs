//! Turning a world into a run's result; shared by the in-process runner and
//! the arena process so that both report a run identically.

use crate::scenario::{Scenario, ScenarioSpec};
use crate::world::World;
use fleet_services::config::{Setup, Task};
use fleet_services::result::{FaultRecord, RunResult};
use fleet_services::wire::WorldState;

/// What a result takes from the world: the same from a [`World`] and from
/// the [`WorldState`] it publishes, so a recorder rebuilds the run's result
/// from what it recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub steps: u32,
    pub completed: bool,
    pub digest: u64,
    pub removed: u32,
    /// Graze coverage (the other tasks: whatever the world says; ignored).
    pub coverage: f32,
}

impl Outcome {
    pub fn of_world(world: &World) -> Outcome {
        Outcome {
            steps: world.step_count(),
            completed: world.completed(),
            digest: world.digest(),
            removed: world.removed(),
            coverage: world.coverage(),
        }
    }

    pub fn of_state(s: &WorldState) -> Outcome {
        Outcome {
            steps: s.step,
            completed: s.completed == 1,
            digest: s.digest,
            removed: s.removed,
            coverage: crate::grid::coverage(s.grazed, s.grazable),
        }
    }
}

/// The scenario specification of a setup's world.
pub fn scenario_spec(setup: &Setup) -> ScenarioSpec {
    let c = &setup.config;
    ScenarioSpec {
        seed: c.seed,
        run: c.run,
        task: c.task,
        work: c.work,
        coverage: c.obstacle_coverage_pct / 100.0,
        mass: c.mass,
    }
}

/// The result of a run so far.
pub fn run_result(setup: &Setup, scenario: &Scenario, world: &World, faults: &[FaultRecord]) -> RunResult {
    result_of(setup, scenario, Outcome::of_world(world), faults)
}

/// The result of a run whose world reached `o`.
pub fn result_of(setup: &Setup, scenario: &Scenario, o: Outcome, faults: &[FaultRecord]) -> RunResult {
    let c = &setup.config;
    let completed = o.completed;
    RunResult {
        task: c.task.to_string(),
        comm: c.comm.to_string(),
        robots: c.robots,
        work: c.work,
        seed: c.seed,
        run: c.run,
        // A timed-out run has applied exactly max_steps steps.
        steps: o.steps,
        completed,
        timed_out: !completed && o.steps >= c.max_steps,
        digest: format!("{:016x}", o.digest),
        world: format!("{:016x}", scenario.digest()),
        profiles: setup.profiles.iter().map(|p| p.name.clone()).collect(),
        obstacle_coverage_pct: c.obstacle_coverage_pct,
        obstacles: scenario.obstacles.len(),
        mass: c.mass.to_string(),
        drop_rate: c.degradation.drop_rate,
        comm_range: c.degradation.range,
        comm_delay: c.degradation.delay,
        max_steps: c.max_steps,
        attractors: scenario.attractors.len(),
        attractors_removed: o.removed,
        graze_coverage: if c.task == Task::Graze { o.coverage } else { 0.0 },
        graze_target: scenario.graze_target,
        faults: faults.to_vec(),
    }
}
