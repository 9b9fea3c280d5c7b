//! A robot agent of one's own: a forager with a controller that is not the
//! paper's, in the `fleet-agent` library's node loop, started by `fleet
//! run --agent-command` in place of the built-in agent.
//!
//! It heads for the nearest attractor it sees; seeing none, it sweeps the
//! arena in lanes a sensor range apart (back and forth, each robot from
//! another lane); attached, it carries home (Forage) or stays and eats
//! (Consume). Obstacles and other robots push it away with the library's
//! `avoid_static_obstacle`, and where an obstacle stands between it and its
//! goal it slides along the obstacle's side instead of stalling in front of
//! it; a goal it makes no progress towards for a while makes it try the
//! other side (and skip the lane's waypoint). It sends no radio message and
//! ignores what it hears. Graze it refuses, with a message.
//!
//! ```text
//! cargo build --release -p fleet-examples --example forager
//! fleet run --robots 3 --agent-command 2=target/release/examples/forager
//! ```
//!
//! The launcher appends `--fleet-id ID --setup FILE --robot N
//! --incarnation K` (and `--latency`), which [`AgentArgs`] parses.

use anyhow::{Result, bail};
use clap::Parser;
use fleet_agent::control::{Control, Output};
use fleet_agent::node::{AgentArgs, main_with_controller};
use fleet_agent::schemas::{Noise, avoid_static_obstacle, effective_sphere, unit};
use fleet_core::config::{Setup, Task};
use fleet_core::num::CONTACT;
use fleet_core::params::SphereFrom;
use fleet_core::profile::PerceptionKind;
use fleet_core::seed::robot_noise;
use fleet_core::wire::{Command, NONE, Perception, RadioMsg, RobotState};
use glam::Vec2;
use std::f32::consts::TAU;

/// One robot's agent with the forager's controller; `fleet run
/// --agent-command` starts it.
#[derive(Parser)]
#[command(name = "forager")]
struct Cli {
    #[command(flatten)]
    args: AgentArgs,
}

fn main() -> std::process::ExitCode {
    main_with_controller(Cli::parse().args, Forager::for_robot)
}

/// Steps without getting 1 ft closer to the goal after which the forager
/// tries the other side of what is in the way (and skips a sweep waypoint):
/// about the time it takes to round the largest obstacle.
const PATIENCE: u32 = 40;
/// Lanes lie this many sensor ranges apart: their views overlap by a
/// quarter of a range on each side.
const LANE_SPACING: f32 = 1.5;

/// How strongly the forager reacts to what it perceives, from the run's
/// parameter set and the robot's device profile.
struct Gains {
    max_velocity: f32,
    clearance: f32,
    obstacle_gain: f32,
    obstacle_sphere: f32,
    obstacle_margin: f32,
    sphere_from: SphereFrom,
    inside: f32,
    robot_sphere: f32,
    robot_sweep: f32,
    robot_busy: f32,
    noise: f32,
    persistence: u32,
}

/// The forager's controller.
struct Forager {
    id: u32,
    task: Task,
    sonar: bool,
    g: Gains,
    /// The sweep's waypoints, made once: lanes across the arena, each
    /// crossed in the other direction from the one before.
    waypoints: Vec<Vec2>,
    next: usize,
    /// Which way round an obstacle it goes: 1 (left) or -1 (right).
    side: f32,
    noise: Noise,
    /// The goal followed, the closest it has come, and for how many steps
    /// it has come no closer.
    goal: Vec2,
    closest: f32,
    stalled: u32,
}

impl Forager {
    /// Robot `robot`'s forager in the run `setup` describes, in its
    /// `incarnation`.
    fn for_robot(setup: &Setup, robot: usize, incarnation: u32) -> Result<Forager> {
        let c = &setup.config;
        if c.task == Task::Graze {
            bail!("the forager forages and consumes; it does not graze");
        }
        let (params, profile) = (&setup.params, &setup.profiles[robot]);
        let s = &params.schema;
        let g = Gains {
            max_velocity: profile.max_velocity,
            clearance: profile.clearance,
            obstacle_gain: s.obstacle_gain.value,
            obstacle_sphere: s.obstacle_sphere.value,
            obstacle_margin: s.obstacle_min_margin.value,
            sphere_from: params.obstacle_sphere_from(),
            inside: s.inside_magnitude.value,
            robot_sphere: s.robot_sphere.value,
            robot_sweep: s.robot_gain_wander.value,
            robot_busy: s.robot_gain_acquire.value,
            noise: s.noise_gain_busy.value,
            persistence: s.noise_persistence_busy.value,
        };
        let waypoints = lanes(params.world.arena_size.value, profile.attractor_range);
        // Each robot starts on a lane of its own, the odd ones the other way round.
        let next = (2 * robot) % waypoints.len();
        Ok(Forager {
            id: robot as u32,
            task: c.task,
            sonar: profile.perception == PerceptionKind::Sonar24,
            g,
            next,
            waypoints,
            side: if robot.is_multiple_of(2) { 1.0 } else { -1.0 },
            noise: Noise::new(robot_noise(c.seed, c.run, robot as u32, incarnation) ^ 0xf0ea),
            goal: Vec2::NAN,
            closest: f32::INFINITY,
            stalled: 0,
        })
    }

    /// The sum of the obstacles' pushes: the perceived circles, or each
    /// sonar return as a point.
    fn obstacle_push(&self, p: &Perception, pos: Vec2) -> Vec2 {
        let g = &self.g;
        let push = |centre: Vec2, radius: f32| {
            let sphere = effective_sphere(radius, g.obstacle_sphere, g.obstacle_margin, g.sphere_from);
            avoid_static_obstacle(pos, centre, radius, sphere, g.obstacle_gain, g.inside, CONTACT)
        };
        if self.sonar {
            let rays = p.sonar().iter().enumerate().filter(|(_, r)| **r < p.sonar_max_range);
            rays.map(|(k, &r)| push(pos + Vec2::from_angle(TAU * k as f32 / p.n_sonar as f32) * r, g.clearance)).sum()
        } else {
            p.obstacles().iter().map(|o| push(o.centre.into(), o.radius + g.clearance)).sum()
        }
    }

    /// Follow `goal`: count the steps without progress; after
    /// [`PATIENCE`] of them, go round the other way. True when it gave up.
    fn progress(&mut self, pos: Vec2, goal: Vec2) -> bool {
        if goal.distance_squared(self.goal) > 1.0 {
            (self.goal, self.closest, self.stalled) = (goal, f32::INFINITY, 0);
        }
        let d = pos.distance(goal);
        if d < self.closest - 1.0 {
            (self.closest, self.stalled) = (d, 0);
            return false;
        }
        self.stalled += 1;
        if self.stalled < PATIENCE {
            return false;
        }
        self.side = -self.side;
        (self.closest, self.stalled) = (d, 0);
        true
    }

    /// Where to go this step, and as what.
    fn goal(&mut self, p: &Perception, pos: Vec2) -> (Vec2, RobotState, i32) {
        if p.attached != NONE {
            return match self.task {
                Task::Consume => (pos, RobotState::Consume, NONE),
                _ => (p.home.into(), RobotState::Deliver, NONE),
            };
        }
        let nearest = p.attractors().iter().min_by(|a, b| {
            let (da, db) = (pos.distance_squared(a.position.into()), pos.distance_squared(b.position.into()));
            da.total_cmp(&db).then(a.id.cmp(&b.id))
        });
        if let Some(a) = nearest {
            return (a.position.into(), RobotState::Acquire, a.id);
        }
        let mut at = self.waypoints[self.next];
        // A waypoint reached, or one it cannot get to: on to the next.
        if pos.distance(at) < self.g.max_velocity || self.progress(pos, at) {
            self.next = (self.next + 1) % self.waypoints.len();
            at = self.waypoints[self.next];
        }
        (at, RobotState::Wander, NONE)
    }
}

impl Control for Forager {
    fn tick(&mut self, p: &Perception, _inbox: &[RadioMsg]) -> Output {
        let pos = Vec2::from(p.position);
        let (goal, state, target) = self.goal(p, pos);
        if state != RobotState::Wander {
            self.progress(pos, goal);
        }
        let g = &self.g;
        let to_goal = unit(goal - pos);
        let push = self.obstacle_push(p, pos);
        // An obstacle between it and the goal: slide along its side.
        let slide = if to_goal.dot(push) < 0.0 {
            self.side * push.perp().normalize_or_zero() * push.length()
        } else {
            Vec2::ZERO
        };
        let robot_gain = if state == RobotState::Wander { g.robot_sweep } else { g.robot_busy };
        let crowd: Vec2 = p
            .robots()
            .iter()
            .map(|r| avoid_static_obstacle(pos, r.position.into(), 0.0, g.robot_sphere, robot_gain, g.inside, 0.0))
            .sum();
        let mut v = to_goal + push + slide + crowd + self.noise.sample(g.noise, g.persistence);
        if v.length_squared() > 1.0 {
            v = v.normalize();
        }
        // Never past an attractor it is about to attach to.
        let speed = if state == RobotState::Acquire { g.max_velocity.min(pos.distance(goal)) } else { g.max_velocity };
        let velocity = if state == RobotState::Consume { Vec2::ZERO } else { v * speed };
        let command = Command {
            t_published: p.t_published,
            step: p.step,
            robot: self.id,
            velocity: velocity.into(),
            state: state as u8,
            target,
            ..Command::IDLE
        };
        Output { command, message: None }
    }
}

/// The sweep of an arena of side `size` by a robot that sees attractors
/// `range` away: lanes along x, [`LANE_SPACING`] ranges apart and half a
/// range in from the ends, crossed back and forth.
fn lanes(size: f32, range: f32) -> Vec<Vec2> {
    let (edge, end) = ((0.75 * range).min(size / 2.0), (0.5 * range).min(size / 2.0));
    let n = ((size - 2.0 * edge) / (LANE_SPACING * range)).ceil().max(0.0) as usize + 1;
    let y = |k: usize| if n == 1 { size / 2.0 } else { edge + (size - 2.0 * edge) * k as f32 / (n - 1) as f32 };
    (0..n)
        .flat_map(|k| {
            let (from, to) = if k.is_multiple_of(2) { (end, size - end) } else { (size - end, end) };
            [Vec2::new(from, y(k)), Vec2::new(to, y(k))]
        })
        .collect()
}
