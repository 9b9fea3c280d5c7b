//! The in-process runner: one run of the world and its controllers in one
//! thread, with the communication model applied exactly as the
//! multi-process radio applies it.
//!
//! This is what `fleet sim` and sweeps run. Each step: every live robot, in
//! id order, gets its perception slice, hears the messages of step
//! `t - 1 - delay` (filtered by [`fleet_agent::radio::receive`]), and ticks
//! its controller; then the world applies all commands at once. After
//! construction nothing allocates.

use anyhow::{Context, Result};
use fleet_agent::brain::Brain;
use fleet_agent::control::Control;
use fleet_agent::radio::{RadioRing, Receiver, receive};
use fleet_arena::faults::Faults;
use fleet_arena::outcome::{over, run_result, scenario_of};
use fleet_arena::scenario::Scenario;
use fleet_arena::step::{self, FaultSteps, Restart};
use fleet_arena::world::{StepOutcome, World};
use fleet_core::config::Kill;
pub use fleet_core::config::Setup;
use fleet_core::fault::Fault;
pub use fleet_core::result::{FaultRecord, REJOINED, RunResult};
use fleet_core::wire::{Command, MAX_ROBOTS, Perception, RadioMsg};
use std::convert::Infallible;

/// What a caller can watch inside a step (for recordings): every slice as
/// a robot perceives it, every radio message as it is sent, every fault as
/// the fault bookkeeping gives it back (the arena publishes the same). The
/// no-op `()` is what plain runs use; it compiles away.
pub trait StepObserver {
    fn slice(&mut self, _p: &Perception) {}
    fn radio(&mut self, _m: &RadioMsg) {}
    fn fault(&mut self, _f: &Fault) {}
}

impl StepObserver for () {}

/// One run in progress.
pub struct Sim {
    setup: Setup,
    scenario: Scenario,
    world: World,
    controllers: Vec<Brain>,
    slice: Box<Perception>,
    commands: Vec<Command>,
    ring: RadioRing,
    inbox: Vec<RadioMsg>,
    /// Per robot: the first step whose messages its current agent can hear.
    since: Vec<u32>,
    /// Kills and rejoins due, incarnations, fault records.
    faults: Faults,
}

impl Sim {
    /// Generate the world and build every controller.
    pub fn new(setup: Setup) -> Result<Sim> {
        let scenario = scenario_of(&setup).context("cannot generate the world")?;
        let world = World::of_setup(&scenario, &setup)?;
        Ok(Sim::of(setup, scenario, world))
    }

    /// A run of a hand-made scene: `scenario`'s obstacles and attractors
    /// (instead of the generated world of `setup`), robot `i` starting at
    /// `starts[i]`. Everything else (controllers, noise seeds, radio,
    /// faults) is `setup`'s.
    pub fn with_scene(setup: Setup, scenario: Scenario, starts: &[glam::Vec2]) -> Result<Sim> {
        let world = World::with_starts(&scenario, setup.profiles.clone(), &setup.params, starts)?;
        Ok(Sim::of(setup, scenario, world))
    }

    fn of(setup: Setup, scenario: Scenario, world: World) -> Sim {
        let c = &setup.config;
        let controllers = (0..c.robots).map(|i| Brain::for_robot(&setup, i, 0)).collect();
        let robots = c.robots;
        let faults = Faults::new(&c.faults, robots);
        Sim {
            commands: vec![Command::IDLE; robots],
            controllers,
            world,
            scenario,
            setup,
            slice: Box::new(Perception::EMPTY),
            ring: RadioRing::new(),
            inbox: Vec::with_capacity(MAX_ROBOTS),
            since: vec![0; robots],
            faults,
        }
    }

    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The commands of the last step, by robot (those of failed robots are stale).
    pub fn commands(&self) -> &[Command] {
        &self.commands
    }

    /// Faults so far.
    pub fn faults(&self) -> &[FaultRecord] {
        self.faults.records()
    }

    /// The planned faults due at the start of step `t` ([`step::faults_due`]):
    /// carried out at once, a restarted robot's controller built afresh.
    fn apply_faults(&mut self, t: u32, obs: &mut impl StepObserver) {
        let Ok(_) = step::faults_due(&mut InProcess { sim: self, obs }, t);
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Is the run over (completed, out of steps, or every robot failed with
    /// none to come back)?
    pub fn finished(&self) -> bool {
        over(&self.world, &self.setup.config)
    }

    /// One perceive-decide-act cycle of every live robot, then the world step.
    pub fn step(&mut self) -> StepOutcome {
        self.step_observed(&mut ())
    }

    /// [`Sim::step`], showing `obs` what happens inside the step.
    pub fn step_observed(&mut self, obs: &mut impl StepObserver) -> StepOutcome {
        let t = self.world.step_count() + 1;
        if self.faults.planned() {
            self.apply_faults(t, obs);
        }
        let c = &self.setup.config;
        let deg = c.degradation_at(t);
        self.ring.begin(t);
        for (i, ctl) in self.controllers.iter_mut().enumerate() {
            if self.world.robots()[i].failed {
                continue;
            }
            step::slice(&self.world, i, &deg, &mut self.slice);
            obs.slice(&self.slice);
            let heard = self.ring.readable(t, deg.delay);
            let rx = Receiver::of(&self.setup, i, self.slice.position, self.since[i]);
            receive(c.seed, &deg, &rx, heard, &mut self.inbox);
            let out = ctl.tick(&self.slice, &self.inbox);
            step::take_command(&self.faults, i, t, &mut self.commands, out.command);
            if let Some(m) = out.message {
                obs.radio(&m);
                self.ring.push(m);
            }
        }
        self.world.step(&self.commands)
    }

    /// Run to its end (completion, timeout, or every robot failed) and report.
    pub fn run(mut self) -> RunResult {
        while !self.finished() {
            self.step();
        }
        self.result()
    }

    /// The result so far.
    pub fn result(&self) -> RunResult {
        run_result(&self.setup, &self.scenario, &self.world, self.faults.records())
    }
}

/// The in-process runner's part of a step's faults: a kill is carried out
/// at once, a restarted agent is there when it is due, and `obs` sees each.
struct InProcess<'a, O> {
    sim: &'a mut Sim,
    obs: &'a mut O,
}

impl<O: StepObserver> FaultSteps for InProcess<'_, O> {
    type Error = Infallible;

    fn state(&mut self) -> (&mut Faults, &mut World) {
        (&mut self.sim.faults, &mut self.sim.world)
    }

    fn stopped(&self) -> bool {
        false
    }

    fn kill(&mut self, _: &Kill, _: u32, asked: &Fault) -> Result<bool, Infallible> {
        self.obs.fault(asked);
        Ok(true)
    }

    fn killed(&mut self, _: &Kill, _: u32, failed: Option<&Fault>) -> Result<(), Infallible> {
        if let Some(failed) = failed {
            self.obs.fault(failed);
        }
        Ok(())
    }

    fn restarted(&mut self, robot: usize, t: u32, want: u32) -> Result<Restart, Infallible> {
        self.sim.controllers[robot] = Brain::for_robot(&self.sim.setup, robot, want);
        self.sim.since[robot] = t;
        Ok(Restart::Joined(want))
    }

    fn rejoined(&mut self, _: usize, rejoined: &Fault) -> Result<(), Infallible> {
        self.obs.fault(rejoined);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fleet_core::config::{CommLevel, Kill, RunConfig, Task};
    use fleet_core::params::Params;

    fn run(robots: usize, kills: &[(usize, u32)], restart: bool) -> RunResult {
        let mut c = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::Goal, robots, 3, 1, 0);
        c.faults.kills = kills.iter().map(|&(robot, step)| Kill { robot, step }).collect();
        c.faults.restart = restart;
        Sim::new(Setup::new(c, Params::builtin(), &[]).unwrap()).unwrap().run()
    }

    #[test]
    fn a_run_ends_at_the_step_its_last_robot_fails() {
        let r = run(2, &[(0, 10), (1, 20)], false);
        assert_eq!((r.steps, r.all_failed_at, r.completed, r.timed_out), (20, Some(20), false, false));
        // Start-up kills take effect at step 1.
        assert_eq!(run(2, &[(0, 0), (1, 0)], false).all_failed_at, Some(1));
    }

    #[test]
    fn a_run_with_a_robot_left_or_a_restart_pending_goes_on() {
        let one_left = run(3, &[(0, 10), (1, 20)], false);
        assert_eq!(one_left.all_failed_at, None);
        assert!(one_left.steps > 20);
        // Both down at step 20, robot 0 back at 30 (after the restart delay).
        let restarted = run(2, &[(0, 20), (1, 20)], true);
        assert_eq!(restarted.all_failed_at, None);
        assert!(restarted.faults.iter().any(|f| f.event == REJOINED && f.step == 30), "{:?}", restarted.faults);
        assert!(restarted.steps > 30);
    }
}
