//! Turning a world into a run's result, and when a run is over; shared by
//! the in-process runner and the arena process so that both end and report
//! a run identically.

use crate::scenario::{Scenario, ScenarioError, ScenarioSpec};
use crate::world::World;
use fleet_core::config::{RunConfig, Setup, Task};
use fleet_core::result::{FaultRecord, RunResult};
use fleet_core::wire::WorldState;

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
    /// Every robot is down.
    pub all_failed: bool,
}

impl Outcome {
    pub fn of_world(world: &World) -> Outcome {
        Outcome {
            steps: world.step_count(),
            completed: world.completed(),
            digest: world.digest(),
            removed: world.removed(),
            coverage: world.coverage(),
            all_failed: world.all_failed(),
        }
    }

    pub fn of_state(s: &WorldState) -> Outcome {
        Outcome {
            steps: s.step,
            completed: s.completed == 1,
            digest: s.digest,
            removed: s.removed,
            coverage: crate::grid::coverage(s.grazed, s.grazable),
            all_failed: s.n_robots > 0 && s.robots[..s.n_robots as usize].iter().all(|r| r.failed == 1),
        }
    }

    /// The step at which the run ended because every robot had failed and
    /// none can come back (see [`for_good`]).
    pub fn all_failed_at(&self, c: &RunConfig) -> Option<u32> {
        (!self.completed && for_good(self.all_failed, c)).then_some(self.steps)
    }
}

/// Is a fleet whose robots have all failed (`all_failed`) down for good, so
/// that nothing more can happen in the run? Yes unless agents are
/// restarted: with `--restart` a killed robot rejoins `restart_delay` steps
/// after its kill (and in `fleet run` the launcher restarts a crashed or
/// hung agent too, which rejoins once it announces itself).
pub fn for_good(all_failed: bool, c: &RunConfig) -> bool {
    all_failed && !c.faults.restart
}

/// Is the run over: completed, out of steps, or every robot failed for good?
/// Both runners step the world until it is.
pub fn over(world: &World, c: &RunConfig) -> bool {
    world.completed() || world.step_count() >= c.max_steps || for_good(world.all_failed(), c)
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

/// The world of a setup: its world file's scene when it has one, else the
/// world generated from [`scenario_spec`]. Every runner (in-process, the
/// arena process, the monitor) builds its scene here.
pub fn scenario_of(setup: &Setup) -> Result<Scenario, ScenarioError> {
    let spec = scenario_spec(setup);
    match &setup.config.world {
        Some(w) => Ok(Scenario::from_world_file(w, spec, &setup.params)),
        None => Scenario::generate(spec, &setup.params),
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
    let all_failed_at = o.all_failed_at(c);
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
        // A run whose last robot fails at its last step ends as all failed.
        timed_out: !completed && all_failed_at.is_none() && o.steps >= c.max_steps,
        all_failed_at,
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

#[cfg(test)]
mod tests {
    use super::*;
    use fleet_core::config::{CommLevel, Kill, RunConfig};
    use fleet_core::params::Params;

    fn setup(restart: bool) -> Setup {
        let mut c = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 2, 1, 1, 0);
        c.faults.kills = vec![Kill { robot: 0, step: 5 }, Kill { robot: 1, step: 9 }];
        c.faults.restart = restart;
        c.max_steps = 100;
        Setup::new(c, Params::builtin(), &[]).unwrap()
    }

    #[test]
    fn a_fleet_whose_robots_all_failed_is_over_unless_agents_restart() {
        let (plain, restarting) = (setup(false), setup(true));
        let scenario = Scenario::generate(scenario_spec(&plain), &plain.params).unwrap();
        let mut world = World::new(&scenario, plain.profiles.clone(), &plain.params).unwrap();
        let idle = vec![fleet_core::wire::Command::IDLE; 2];
        for _ in 0..9 {
            world.step(&idle);
        }
        world.fail_robot(0);
        assert!(!over(&world, &plain.config), "one robot is still up");
        world.fail_robot(1);
        assert!(over(&world, &plain.config));
        // Restarted agents come back: robot 0 rejoins at step 15.
        assert!(restarting.config.faults.awaiting_rejoin(0, 9));
        assert!(!over(&world, &restarting.config), "a restart is pending");

        // The world and the state it publishes say the same.
        let mut state = Box::new(WorldState::EMPTY);
        world.fill_state(&mut state);
        assert!(Outcome::of_world(&world).all_failed && Outcome::of_state(&state).all_failed);
        world.restore_robot(1);
        world.fill_state(&mut state);
        assert!(!Outcome::of_world(&world).all_failed && !Outcome::of_state(&state).all_failed);
        world.fail_robot(1);
        assert!(!Outcome::of_state(&WorldState::EMPTY).all_failed, "no robots is not all failed");

        let r = run_result(&plain, &scenario, &world, &[]);
        assert_eq!((r.steps, r.all_failed_at, r.completed, r.timed_out), (9, Some(9), false, false));
        let r = run_result(&restarting, &scenario, &world, &[]);
        assert_eq!(r.all_failed_at, None);
        // At the timeout with every robot down: all failed, not timed out.
        let at_end = Outcome { steps: 100, ..Outcome::of_world(&world) };
        let r = result_of(&plain, &scenario, at_end, &[]);
        assert_eq!((r.all_failed_at, r.timed_out), (Some(100), false));
        let r = result_of(&restarting, &scenario, at_end, &[]);
        assert_eq!((r.all_failed_at, r.timed_out), (None, true));
    }

    #[test]
    fn a_world_written_as_a_file_reads_back_as_the_same_world() {
        use fleet_core::world_file::WorldFile;
        let p = Params::builtin();
        for seed in 0..40u64 {
            for task in [Task::Forage, Task::Consume, Task::Graze] {
                let n = 1 + (seed % 5) as usize;
                let config =
                    RunConfig::new(&p, task, CommLevel::None, n, 1 + (seed % 7) as u32, seed, (seed % 3) as u32);
                let generated = Setup::new(config.clone(), p.clone(), &["drv1".to_string()]).unwrap();
                let scenario = scenario_of(&generated).unwrap();
                let world = World::of_setup(&scenario, &generated).unwrap();
                let starts: Vec<_> = world.robots().iter().map(|r| (r.position, r.heading)).collect();
                let text = scenario.world_file_text(&generated.params, &starts);
                let file = WorldFile::parse(&text, "dump.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
                let mut config = config;
                config.world = Some(std::sync::Arc::new(file));
                let from_file = Setup::new(config, p.clone(), &["drv1".to_string()]).unwrap();
                let again = scenario_of(&from_file).unwrap();
                assert_eq!(
                    (again.digest(), again.graze_target),
                    (scenario.digest(), scenario.graze_target),
                    "seed {seed} {task}"
                );
                assert_eq!(World::of_setup(&again, &from_file).unwrap().robots(), world.robots(), "seed {seed} {task}");
            }
        }
    }
}
