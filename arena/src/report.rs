//! Turning a world into a run's result; shared by the in-process runner and
//! the arena process so that both report a run identically.

use crate::scenario::{Scenario, ScenarioSpec};
use crate::world::World;
use fleet_services::config::{Setup, Task};
use fleet_services::result::{FaultRecord, RunResult};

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
    let c = &setup.config;
    let completed = world.completed();
    RunResult {
        task: c.task.to_string(),
        comm: c.comm.to_string(),
        robots: c.robots,
        work: c.work,
        seed: c.seed,
        run: c.run,
        // A timed-out run has applied exactly max_steps steps.
        steps: world.step_count(),
        completed,
        timed_out: !completed && world.step_count() >= c.max_steps,
        digest: format!("{:016x}", world.digest()),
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
        attractors_removed: world.removed(),
        graze_coverage: if c.task == Task::Graze { world.coverage() } else { 0.0 },
        graze_target: scenario.graze_target,
        faults: faults.to_vec(),
    }
}
