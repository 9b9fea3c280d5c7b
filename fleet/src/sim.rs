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
use fleet_agent::controller::Controller;
use fleet_agent::radio::{RadioRing, Receiver, receive};
use fleet_arena::scenario::{Scenario, ScenarioSpec};
use fleet_arena::world::{StepOutcome, World};
pub use fleet_services::config::Setup;
use fleet_services::config::Task;
use fleet_services::seed::robot_noise;
use fleet_services::wire::{Command, MAX_ROBOTS, Perception, RadioMsg};
use serde::{Deserialize, Serialize};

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

/// One fault as it happened, in a result.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub robot: usize,
    /// The step from which it holds.
    pub step: u32,
    /// `killed`, `died`, `hung`, `never_started` or `rejoined`.
    pub event: String,
}

/// The result of one run, as `fleet sim --json` prints it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub task: String,
    pub comm: String,
    pub robots: usize,
    pub work: u32,
    pub seed: u64,
    pub run: u32,
    pub steps: u32,
    pub completed: bool,
    pub timed_out: bool,
    /// The trajectory digest as 16 hex digits.
    pub digest: String,
    /// A hash of the world (obstacles, attractors) as 16 hex digits: runs on
    /// the same world share it, whatever their robots or communication.
    pub world: String,
    pub profiles: Vec<String>,
    pub obstacle_coverage_pct: f32,
    pub obstacles: usize,
    pub mass: String,
    pub drop_rate: f32,
    pub comm_range: f32,
    pub comm_delay: u32,
    pub max_steps: u32,
    /// Forage, Consume: attractors in the world.
    pub attractors: usize,
    /// Forage: delivered; Consume: consumed.
    pub attractors_removed: u32,
    /// Graze: coverage reached and asked for (fractions of grazable cells).
    pub graze_coverage: f32,
    pub graze_target: f32,
    /// Kills, deaths and rejoins, in step order.
    pub faults: Vec<FaultRecord>,
}

impl RunResult {
    /// The human summary `fleet sim` prints.
    pub fn summary(&self) -> String {
        let outcome = if self.completed {
            format!("completed in {} steps", self.steps)
        } else {
            format!("timed out after {} steps", self.steps)
        };
        let achieved = match self.task.as_str() {
            "graze" => format!(
                "{:.1} % of the grazable cells grazed (target {:.1} %)",
                self.graze_coverage * 100.0,
                self.graze_target * 100.0
            ),
            "forage" => format!("{}/{} attractors delivered", self.attractors_removed, self.attractors),
            _ => format!("{}/{} attractors consumed", self.attractors_removed, self.attractors),
        };
        let mut profiles = self.profiles.clone();
        profiles.dedup();
        let faults: String = self
            .faults
            .iter()
            .map(|f| format!("\nrobot {} {} at step {}", f.robot, f.event.replace('_', " "), f.step))
            .collect();
        format!(
            "{} with comm {}: {} robots ({}), work {}, seed {}, run {}, {} obstacles ({:.1} %)\n{}: {}{}\ndigest {}",
            self.task,
            self.comm,
            self.robots,
            profiles.join(","),
            self.work,
            self.seed,
            self.run,
            self.obstacles,
            self.obstacle_coverage_pct,
            outcome,
            achieved,
            faults,
            self.digest
        )
    }
}

/// One run in progress.
pub struct Sim {
    setup: Setup,
    scenario: Scenario,
    world: World,
    controllers: Vec<Controller>,
    slice: Box<Perception>,
    commands: Vec<Command>,
    ring: RadioRing,
    inbox: Vec<RadioMsg>,
    /// Per robot: the first step whose messages its current agent can hear.
    since: Vec<u32>,
    /// Per robot: its agent's incarnation (restarts so far).
    incarnation: Vec<u32>,
    /// Pending rejoins: (step, robot).
    rejoins: Vec<(u32, usize)>,
    faults: Vec<FaultRecord>,
}

impl Sim {
    /// Generate the world and build every controller.
    pub fn new(setup: Setup) -> Result<Sim> {
        let scenario = Scenario::generate(scenario_spec(&setup), &setup.params).context("cannot generate the world")?;
        let world = World::new(&scenario, setup.profiles.clone(), &setup.params)?;
        let c = &setup.config;
        let controllers = setup
            .profiles
            .iter()
            .enumerate()
            .map(|(i, prof)| Controller::new(i as u32, c.task, c.comm, c.seed, c.run, prof, &setup.params))
            .collect();
        let (robots, kills) = (c.robots, c.faults.kills.len());
        Ok(Sim {
            commands: vec![Command::IDLE; robots],
            controllers,
            world,
            scenario,
            setup,
            slice: Box::new(Perception::EMPTY),
            ring: RadioRing::new(),
            inbox: Vec::with_capacity(MAX_ROBOTS),
            since: vec![0; robots],
            incarnation: vec![0; robots],
            rejoins: Vec::with_capacity(kills),
            faults: Vec::with_capacity(2 * kills),
        })
    }

    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The planned faults due at the start of step `t`: kills (from step 0,
    /// start-up, on) and rejoins of restarted agents.
    fn apply_faults(&mut self, t: u32) {
        let plan = &self.setup.config.faults;
        for k in &plan.kills {
            if k.step.max(1) == t {
                self.world.fail_robot(k.robot);
                self.faults.push(FaultRecord { robot: k.robot, step: k.step, event: "killed".into() });
                if let Some(back) = plan.rejoin_step(k.step) {
                    self.rejoins.push((back, k.robot));
                }
            }
        }
        let c = &self.setup.config;
        let mut i = 0;
        while i < self.rejoins.len() {
            let (back, robot) = self.rejoins[i];
            if back == t {
                self.rejoins.swap_remove(i);
                self.incarnation[robot] += 1;
                let noise = robot_noise(c.seed, c.run, robot as u32, self.incarnation[robot]);
                self.controllers[robot] = Controller::with_noise_seed(
                    robot as u32,
                    c.task,
                    c.comm,
                    noise,
                    &self.setup.profiles[robot],
                    &self.setup.params,
                );
                self.world.restore_robot(robot);
                self.since[robot] = t;
                self.faults.push(FaultRecord { robot, step: t, event: "rejoined".into() });
            } else {
                i += 1;
            }
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Is the run over (completed, or out of steps)?
    pub fn finished(&self) -> bool {
        self.world.completed() || self.world.step_count() >= self.setup.config.max_steps
    }

    /// One perceive-decide-act cycle of every live robot, then the world step.
    pub fn step(&mut self) -> StepOutcome {
        let t = self.world.step_count() + 1;
        if !self.setup.config.faults.kills.is_empty() {
            self.apply_faults(t);
        }
        let c = &self.setup.config;
        let deg = c.degradation_at(t);
        self.ring.begin(t);
        for (i, ctl) in self.controllers.iter_mut().enumerate() {
            if self.world.robots()[i].failed {
                continue;
            }
            self.world.perceive(i, &mut self.slice);
            let heard = self.ring.readable(t, deg.delay);
            let rx = Receiver {
                robot: i as u32,
                position: self.slice.position.into(),
                range: self.setup.profiles[i].comm_range,
                since: self.since[i],
            };
            receive(c.seed, &deg, &rx, heard, &mut self.inbox);
            let out = ctl.tick(&self.slice, &self.inbox);
            self.commands[i] = out.command;
            if let Some(m) = out.message {
                self.ring.push(m);
            }
        }
        self.world.step(&self.commands)
    }

    /// Run to completion or timeout and report.
    pub fn run(mut self) -> RunResult {
        while !self.finished() {
            self.step();
        }
        self.result()
    }

    /// The result so far.
    pub fn result(&self) -> RunResult {
        let c = &self.setup.config;
        let completed = self.world.completed();
        RunResult {
            task: c.task.to_string(),
            comm: c.comm.to_string(),
            robots: c.robots,
            work: c.work,
            seed: c.seed,
            run: c.run,
            steps: if completed { self.world.step_count() } else { c.max_steps },
            completed,
            timed_out: !completed && self.world.step_count() >= c.max_steps,
            digest: format!("{:016x}", self.world.digest()),
            world: format!("{:016x}", self.scenario.digest()),
            profiles: self.setup.profiles.iter().map(|p| p.name.clone()).collect(),
            obstacle_coverage_pct: c.obstacle_coverage_pct,
            obstacles: self.scenario.obstacles.len(),
            mass: c.mass.to_string(),
            drop_rate: c.degradation.drop_rate,
            comm_range: c.degradation.range,
            comm_delay: c.degradation.delay,
            max_steps: c.max_steps,
            attractors: self.scenario.attractors.len(),
            attractors_removed: self.world.removed(),
            graze_coverage: if c.task == Task::Graze { self.world.coverage() } else { 0.0 },
            graze_target: self.scenario.graze_target,
            faults: self.faults.clone(),
        }
    }
}
