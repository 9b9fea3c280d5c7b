//! The world: ground truth of one run and its step.
//!
//! [`World::perceive`] cuts one robot's perception slice out of the ground
//! truth; [`World::step`] applies every robot's motor command at once and
//! then the task rules (attach, carry, consume, graze, deposit, completion).
//! Neither reads a clock, the environment or a socket, and neither allocates:
//! the arena process and the in-process runner call exactly these.

use crate::digest::Digest;
use crate::geometry::{Obstacles, clamp_length, ray_circle, slide};
use crate::grid::GrazeGrid;
use crate::scenario::Scenario;
use fleet_services::config::Task;
use fleet_services::params::Params;
use fleet_services::profile::{DeviceProfile, PerceptionKind};
use fleet_services::wire::{
    AttractorSeen, Command, MAX_ROBOTS, NONE, ObstacleSeen, Perception, RobotSeen, RobotState, SONAR_RAYS,
};
use glam::Vec2;
use std::f32::consts::TAU;

/// One robot's ground truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Robot {
    pub position: Vec2,
    /// Unit direction of the last non-zero move.
    pub heading: Vec2,
    /// The attractor it is attached to, or [`NONE`].
    pub attached: i32,
    /// The state its last command reported ([`RobotState::Failed`] once failed).
    pub state: RobotState,
    pub failed: bool,
}

/// One attractor's ground truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attractor {
    pub position: Vec2,
    pub mass: f32,
    pub active: bool,
    /// Robots attached now.
    pub carriers: u32,
}

/// Values of the parameter set the world's rules use, read once.
#[derive(Clone, Copy, Debug)]
struct Rules {
    size: f32,
    home: Vec2,
    home_radius: f32,
    attach: f32,
    carry_factor: f32,
    consume_rate: f32,
    swath_half: f32,
}

/// What happened in one step, for the caller's bookkeeping.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    pub step: u32,
    pub completed: bool,
    /// Attractors delivered (Forage) or consumed (Consume) in this step.
    pub removed: u32,
    pub attached: u32,
}

/// The world's state. Build it with [`World::new`].
#[derive(Clone, Debug)]
pub struct World {
    task: Task,
    rules: Rules,
    obstacles: Obstacles,
    attractors: Vec<Attractor>,
    robots: Vec<Robot>,
    profiles: Vec<DeviceProfile>,
    grid: Option<GrazeGrid>,
    /// Cells to graze for completion (Graze).
    graze_needed: u32,
    step: u32,
    completed: bool,
    removed: u32,
    digest: Digest,
    /// Scratch for carrying: summed velocity, carriers, speed cap, clearance
    /// per attractor. Reused every step.
    carry: Vec<(Vec2, u32, f32, f32)>,
}

/// Why a world could not be built from a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    #[error("{robots} robots exceed the maximum of {MAX_ROBOTS}")]
    TooManyRobots { robots: usize },
    #[error("a fleet needs at least one robot")]
    NoRobots,
}

impl World {
    /// A world with one robot per profile, every robot at home base.
    pub fn new(scenario: &Scenario, profiles: Vec<DeviceProfile>, params: &Params) -> Result<World, WorldError> {
        let n = profiles.len();
        if n == 0 {
            return Err(WorldError::NoRobots);
        }
        if n > MAX_ROBOTS {
            return Err(WorldError::TooManyRobots { robots: n });
        }
        let w = &params.world;
        let rules = Rules {
            size: w.arena_size.value,
            home: Vec2::from(w.home.value),
            home_radius: w.home_radius.value,
            attach: params.task.attach_distance.value,
            carry_factor: params.task.carry_mass_factor.value,
            consume_rate: params.task.consume_rate.value,
            swath_half: params.task.graze_swath.value / 2.0,
        };
        let obstacles = Obstacles::new(scenario.obstacles.iter().map(|o| (o.centre, o.radius)));
        let robots = (0..n)
            .map(|i| {
                let angle = TAU * i as f32 / n as f32;
                let out = Vec2::from_angle(angle);
                Robot {
                    position: rules.home + out * w.start_radius.value,
                    heading: out,
                    attached: NONE,
                    state: RobotState::Wander,
                    failed: false,
                }
            })
            .collect();
        let attractors: Vec<Attractor> = scenario
            .attractors
            .iter()
            .map(|a| Attractor { position: a.position, mass: a.mass, active: true, carriers: 0 })
            .collect();
        let task = scenario.spec.task;
        let grid = (task == Task::Graze).then(|| GrazeGrid::new(rules.size, w.graze_cell.value, &obstacles));
        let graze_needed = grid.as_ref().map_or(0, |g| (scenario.graze_target as f64 * g.grazable() as f64).ceil() as u32);
        let mut world = World {
            task,
            rules,
            obstacles,
            carry: vec![(Vec2::ZERO, 0, 0.0, 0.0); attractors.len()],
            attractors,
            robots,
            profiles,
            grid,
            graze_needed,
            step: 0,
            completed: false,
            removed: 0,
            digest: Digest::new(),
        };
        world.completed = world.is_complete();
        world.fold_digest();
        Ok(world)
    }

    pub fn task(&self) -> Task {
        self.task
    }
    /// Steps applied so far.
    pub fn step_count(&self) -> u32 {
        self.step
    }
    pub fn completed(&self) -> bool {
        self.completed
    }
    pub fn robots(&self) -> &[Robot] {
        &self.robots
    }
    pub fn attractors(&self) -> &[Attractor] {
        &self.attractors
    }
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }
    pub fn profiles(&self) -> &[DeviceProfile] {
        &self.profiles
    }
    pub fn grid(&self) -> Option<&GrazeGrid> {
        self.grid.as_ref()
    }
    /// Attractors delivered (Forage) or consumed (Consume) so far.
    pub fn removed(&self) -> u32 {
        self.removed
    }
    /// Graze coverage so far (0 for the other tasks).
    pub fn coverage(&self) -> f32 {
        self.grid.as_ref().map_or(0.0, GrazeGrid::coverage)
    }
    /// The trajectory digest: every robot's position and state at every step.
    pub fn digest(&self) -> u64 {
        self.digest.value()
    }

    /// Mark robot `i` failed: it stops where it is, lets go of what it
    /// carried, and stays in the world (others still perceive it).
    pub fn fail_robot(&mut self, i: usize) {
        let r = &mut self.robots[i];
        if r.failed {
            return;
        }
        if r.attached != NONE {
            self.attractors[r.attached as usize].carriers -= 1;
            r.attached = NONE;
        }
        r.failed = true;
        r.state = RobotState::Failed;
    }

    /// Bring a failed robot back (its agent restarted): it rejoins in wander
    /// where it stopped.
    pub fn restore_robot(&mut self, i: usize) {
        let r = &mut self.robots[i];
        r.failed = false;
        r.state = RobotState::Wander;
    }

    fn is_complete(&self) -> bool {
        match self.task {
            Task::Forage | Task::Consume => self.attractors.iter().all(|a| !a.active),
            Task::Graze => self.grid.as_ref().is_some_and(|g| g.grazed() >= self.graze_needed),
        }
    }

    /// Write robot `i`'s perception slice for the next step into `out`.
    pub fn perceive(&self, i: usize, out: &mut Perception) {
        let me = &self.robots[i];
        let prof = &self.profiles[i];
        let p = me.position;
        out.step = self.step + 1;
        out.robot = i as u32;
        out.position = p.into();
        out.heading = me.heading.into();
        out.home = self.rules.home.into();
        out.attached = me.attached;

        let mut n = 0;
        let mut m = 0;
        match prof.perception {
            PerceptionKind::Ideal => {
                let range = prof.obstacle_range;
                let o = &self.obstacles;
                for k in 0..o.len() {
                    let (dx, dy) = (o.x[k] - p.x, o.y[k] - p.y);
                    let reach = range + o.r[k];
                    if dx * dx + dy * dy <= reach * reach {
                        out.obstacles[n] = ObstacleSeen { centre: [o.x[k], o.y[k]], radius: o.r[k] };
                        n += 1;
                    }
                }
                let r2 = prof.robot_range * prof.robot_range;
                for (j, other) in self.robots.iter().enumerate() {
                    if j != i && other.position.distance_squared(p) <= r2 {
                        out.robots[m] = RobotSeen { id: j as u32, position: other.position.into() };
                        m += 1;
                    }
                }
                out.n_sonar = 0;
            }
            PerceptionKind::Sonar24 => {
                self.sonar(i, out);
                out.n_sonar = SONAR_RAYS as u32;
            }
        }
        out.n_obstacles = n as u32;
        out.n_robots = m as u32;

        let mut a = 0;
        let r2 = prof.attractor_range * prof.attractor_range;
        for (id, at) in self.attractors.iter().enumerate() {
            if at.active && at.position.distance_squared(p) <= r2 {
                out.attractors[a] = AttractorSeen {
                    id: id as i32,
                    position: at.position.into(),
                    mass: at.mass,
                    carried: (at.carriers > 0) as u32,
                };
                a += 1;
            }
        }
        out.n_attractors = a as u32;

        match &self.grid {
            Some(g) => {
                out.graze_origin = g.window(p, prof.attractor_range, &mut out.graze);
                out.graze_cell = g.cell();
                out.n_graze_rows = out.graze.len() as u32;
            }
            None => out.n_graze_rows = 0,
        }
    }

    /// The sonar ring: per ray the nearest obstacle or robot surface.
    fn sonar(&self, i: usize, out: &mut Perception) {
        let p = self.robots[i].position;
        let max = self.profiles[i].sonar_max_range;
        out.sonar_max_range = max;
        for k in 0..SONAR_RAYS {
            let d = Vec2::from_angle(TAU * k as f32 / SONAR_RAYS as f32);
            let mut best = max;
            let o = &self.obstacles;
            for j in 0..o.len() {
                if let Some(t) = ray_circle(p, d, o.centre(j), o.r[j]) {
                    best = best.min(t);
                }
            }
            for (j, other) in self.robots.iter().enumerate() {
                let body = self.profiles[j].body_radius;
                if j != i && body > 0.0 {
                    if let Some(t) = ray_circle(p, d, other.position, body) {
                        best = best.min(t);
                    }
                }
            }
            out.sonar[k] = best;
        }
    }

    /// Apply one command per robot (indexed by robot id) and the task rules.
    /// Commands of failed robots are ignored.
    pub fn step(&mut self, commands: &[Command]) -> StepOutcome {
        debug_assert_eq!(commands.len(), self.robots.len());
        self.step += 1;
        let size = self.rules.size;

        // Forage: every carried attractor moves as one body with its carriers.
        if self.task == Task::Forage {
            for c in self.carry.iter_mut() {
                *c = (Vec2::ZERO, 0, f32::INFINITY, 0.0);
            }
            for (r, (cmd, prof)) in self.robots.iter().zip(commands.iter().zip(&self.profiles)) {
                if !r.failed && r.attached != NONE {
                    let c = &mut self.carry[r.attached as usize];
                    c.0 += clamp_length(Vec2::from(cmd.velocity), prof.max_velocity);
                    c.1 += 1;
                    c.2 = c.2.min(prof.max_velocity);
                    c.3 = c.3.max(prof.clearance);
                }
            }
            for (a, &(sum, n, vmax, clearance)) in self.attractors.iter_mut().zip(&self.carry) {
                if n > 0 && a.active {
                    let cap = vmax * (n as f32 / (self.rules.carry_factor * a.mass)).min(1.0);
                    let v = clamp_length(sum / n as f32, cap);
                    a.position = slide(a.position, v, &self.obstacles, clearance, size);
                }
            }
        }

        // Free robots move on their own; attached robots ride (Forage) or stay (Consume).
        for (i, r) in self.robots.iter_mut().enumerate() {
            if r.failed {
                continue;
            }
            let cmd = &commands[i];
            r.state = cmd.state();
            let before = r.position;
            if r.attached != NONE {
                if self.task == Task::Forage {
                    r.position = self.attractors[r.attached as usize].position;
                }
            } else {
                let prof = &self.profiles[i];
                let v = clamp_length(Vec2::from(cmd.velocity), prof.max_velocity);
                r.position = slide(before, v, &self.obstacles, prof.clearance, size);
            }
            let moved = r.position - before;
            if moved != Vec2::ZERO {
                r.heading = moved.normalize_or(r.heading);
            }
            if r.state == RobotState::Graze {
                if let Some(g) = &mut self.grid {
                    g.mark_swath(before, r.position, self.rules.swath_half);
                }
            }
        }

        let mut removed = 0;
        match self.task {
            Task::Consume => {
                for a in self.attractors.iter_mut() {
                    if a.active && a.carriers > 0 {
                        a.mass -= self.rules.consume_rate * a.carriers as f32;
                        if a.mass <= 0.0 {
                            a.active = false;
                            removed += 1;
                        }
                    }
                }
            }
            Task::Forage => {
                for a in self.attractors.iter_mut() {
                    if a.active && a.carriers > 0 && a.position.distance(self.rules.home) <= self.rules.home_radius {
                        a.active = false;
                        removed += 1;
                    }
                }
            }
            Task::Graze => {}
        }
        if removed > 0 {
            for r in self.robots.iter_mut() {
                if r.attached != NONE && !self.attractors[r.attached as usize].active {
                    self.attractors[r.attached as usize].carriers -= 1;
                    r.attached = NONE;
                }
            }
            self.removed += removed;
        }

        // Attach: a robot acquiring an attractor that it has reached.
        let mut attached = 0;
        if self.task != Task::Graze {
            for (i, r) in self.robots.iter_mut().enumerate() {
                let cmd = &commands[i];
                if r.failed || r.attached != NONE || cmd.state() != RobotState::Acquire {
                    continue;
                }
                let Some(a) = usize::try_from(cmd.target).ok().and_then(|k| self.attractors.get_mut(k)) else {
                    continue;
                };
                if a.active && r.position.distance(a.position) <= self.rules.attach {
                    r.attached = cmd.target;
                    a.carriers += 1;
                    attached += 1;
                    if self.task == Task::Forage {
                        // Shared attachment: carriers hold the attractor at its centre.
                        r.position = a.position;
                    }
                }
            }
        }

        self.completed = self.is_complete();
        self.fold_digest();
        StepOutcome { step: self.step, completed: self.completed, removed, attached }
    }

    fn fold_digest(&mut self) {
        self.digest.word(self.step as u64);
        for r in &self.robots {
            self.digest.word(((r.position.x.to_bits() as u64) << 32) | r.position.y.to_bits() as u64);
            self.digest.word(((r.attached as u32 as u64) << 8) | r.state as u64);
        }
    }
}
