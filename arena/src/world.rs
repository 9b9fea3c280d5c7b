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
use fleet_core::config::{Setup, Task};
use fleet_core::params::Params;
use fleet_core::profile::{DeviceProfile, PerceptionKind};
use fleet_core::wire::{
    AttractorSeen, AttractorTruth, Command, MAX_ATTRACTORS, MAX_OBSTACLES, MAX_ROBOTS, NONE, ObstacleSeen, Perception,
    RobotSeen, RobotState, RobotTruth, SONAR_RAYS, WorldState,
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
    #[error("{starts} start positions given for {robots} robots")]
    StartCount { starts: usize, robots: usize },
    #[error("robot {robot} starts at ({x}, {y}), which is {why}")]
    BadStart { robot: usize, x: f32, y: f32, why: &'static str },
    #[error("{0} obstacles exceed the maximum of {MAX_OBSTACLES} a perception slice can carry")]
    TooManyObstacles(usize),
    #[error("{0} attractors exceed the maximum of {MAX_ATTRACTORS} a perception slice can carry")]
    TooManyAttractors(usize),
}

impl World {
    /// A world with one robot per profile, every robot at home base: robot
    /// `i` of `n` at `world.start_radius` from home at angle `2 pi i / n`,
    /// heading away from home.
    pub fn new(scenario: &Scenario, profiles: Vec<DeviceProfile>, params: &Params) -> Result<World, WorldError> {
        let n = profiles.len();
        let w = &params.world;
        let home = Vec2::from(w.home.value);
        let starts = (0..n).map(|i| {
            let out = Vec2::from_angle(TAU * i as f32 / n as f32);
            (home + out * w.start_radius.value, out)
        });
        World::build(scenario, profiles, params, starts.collect())
    }

    /// A world with one robot per profile at the given positions (a
    /// hand-made scene), each heading away from home base (along +x for one
    /// that starts at home). A start outside the arena, not finite, or
    /// inside an obstacle is refused.
    pub fn with_starts(
        scenario: &Scenario,
        profiles: Vec<DeviceProfile>,
        params: &Params,
        starts: &[Vec2],
    ) -> Result<World, WorldError> {
        let poses: Vec<(Vec2, Option<Vec2>)> = starts.iter().map(|&p| (p, None)).collect();
        World::with_poses(scenario, profiles, params, &poses)
    }

    /// The world of a run's setup: its world file's starts and headings
    /// ([`World::with_poses`]) when it has one, else [`World::new`].
    /// `scenario` is the setup's ([`crate::outcome::scenario_of`]).
    pub fn of_setup(scenario: &Scenario, setup: &Setup) -> Result<World, WorldError> {
        let profiles = setup.profiles.clone();
        match &setup.config.world {
            Some(w) => {
                let poses: Vec<(Vec2, Option<Vec2>)> =
                    w.starts.iter().map(|s| (Vec2::from(s.position), s.heading.map(Vec2::from))).collect();
                World::with_poses(scenario, profiles, &setup.params, &poses)
            }
            None => World::new(scenario, profiles, &setup.params),
        }
    }

    /// As [`World::with_starts`], each robot with the heading given (taken
    /// as it is: a unit vector), or, for `None`, away from home base.
    pub fn with_poses(
        scenario: &Scenario,
        profiles: Vec<DeviceProfile>,
        params: &Params,
        poses: &[(Vec2, Option<Vec2>)],
    ) -> Result<World, WorldError> {
        let starts = poses;
        if starts.len() != profiles.len() {
            return Err(WorldError::StartCount { starts: starts.len(), robots: profiles.len() });
        }
        let size = params.world.arena_size.value;
        let home = Vec2::from(params.world.home.value);
        for (robot, (p, _)) in starts.iter().enumerate() {
            let bad = |why| Err(WorldError::BadStart { robot, x: p.x, y: p.y, why });
            if !p.is_finite() {
                return bad("not a finite position");
            }
            if p.x < 0.0 || p.y < 0.0 || p.x > size || p.y > size {
                return bad("outside the arena");
            }
            if scenario.obstacles.iter().any(|o| o.centre.distance(*p) < o.radius) {
                return bad("inside an obstacle");
            }
        }
        let starts = starts
            .iter()
            .map(|&(p, h)| (p, h.unwrap_or_else(|| (p - home).try_normalize().unwrap_or(Vec2::X))))
            .collect();
        World::build(scenario, profiles, params, starts)
    }

    /// The world of `scenario` with robot `i` at `starts[i]` (position,
    /// heading).
    fn build(
        scenario: &Scenario,
        profiles: Vec<DeviceProfile>,
        params: &Params,
        starts: Vec<(Vec2, Vec2)>,
    ) -> Result<World, WorldError> {
        let n = profiles.len();
        if n == 0 {
            return Err(WorldError::NoRobots);
        }
        if n > MAX_ROBOTS {
            return Err(WorldError::TooManyRobots { robots: n });
        }
        if scenario.obstacles.len() > MAX_OBSTACLES {
            return Err(WorldError::TooManyObstacles(scenario.obstacles.len()));
        }
        if scenario.attractors.len() > MAX_ATTRACTORS {
            return Err(WorldError::TooManyAttractors(scenario.attractors.len()));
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
        let robots = starts
            .into_iter()
            .map(|(position, heading)| Robot {
                position,
                heading,
                attached: NONE,
                state: RobotState::Wander,
                failed: false,
            })
            .collect();
        let attractors: Vec<Attractor> = scenario
            .attractors
            .iter()
            .map(|a| Attractor { position: a.position, mass: a.mass, active: true, carriers: 0 })
            .collect();
        let task = scenario.spec.task;
        let grid = (task == Task::Graze).then(|| GrazeGrid::new(rules.size, w.graze_cell.value, &obstacles));
        let graze_needed =
            grid.as_ref().map_or(0, |g| (scenario.graze_target as f64 * g.grazable() as f64).ceil() as u32);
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
    /// Copy the world into a world-state payload: what the arena publishes
    /// on `/world` each step, and what every recorder and check of a run
    /// reads of it.
    pub fn fill_state(&self, out: &mut WorldState) {
        out.digest = self.digest();
        out.step = self.step_count();
        out.n_robots = self.robots().len().min(MAX_ROBOTS) as u32;
        out.completed = self.completed() as u8;
        out.removed = self.removed();
        if let Some(g) = self.grid() {
            out.grazed = g.grazed();
            out.grazable = g.grazable();
        }
        for (slot, r) in out.robots.iter_mut().zip(self.robots()) {
            *slot = RobotTruth {
                position: r.position.into(),
                heading: r.heading.into(),
                state: r.state as u8,
                failed: r.failed as u8,
                _pad: [0; 2],
                attached: r.attached,
            };
        }
        out.n_attractors = self.attractors().len().min(out.attractors.len()) as u32;
        for (slot, a) in out.attractors.iter_mut().zip(self.attractors()) {
            *slot = AttractorTruth {
                position: a.position.into(),
                mass: a.mass,
                active: a.active as u8,
                _pad: [0; 3],
                carriers: a.carriers,
            };
        }
    }

    /// The trajectory digest: every robot's position and state at every step.
    pub fn digest(&self) -> u64 {
        self.digest.value()
    }

    /// Has every robot failed (for now: an agent may be restarted)?
    pub fn all_failed(&self) -> bool {
        self.robots.iter().all(|r| r.failed)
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
                // Branch-free: write every candidate, advance past the ones in
                // range (the world has at most MAX_OBSTACLES, so the slot exists).
                for k in 0..o.len() {
                    let (dx, dy) = (o.x[k] - p.x, o.y[k] - p.y);
                    let reach = range + o.r[k];
                    out.obstacles[n] = ObstacleSeen { centre: [o.x[k], o.y[k]], radius: o.r[k] };
                    n += (dx * dx + dy * dy <= reach * reach) as usize;
                }
                let r2 = prof.robot_range * prof.robot_range;
                for (j, other) in self.robots.iter().enumerate() {
                    out.robots[m] = RobotSeen { id: j as u32, position: other.position.into() };
                    m += (j != i && other.position.distance_squared(p) <= r2) as usize;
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
                if j != i
                    && body > 0.0
                    && let Some(t) = ray_circle(p, d, other.position, body)
                {
                    best = best.min(t);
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
            if r.state == RobotState::Graze
                && let Some(g) = &mut self.grid
            {
                g.mark_swath(before, r.position, self.rules.swath_half);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{AttractorSpec, Obstacle, ScenarioSpec};
    use fleet_core::config::MassVariant;
    use proptest::prelude::*;

    fn scenario(task: Task, obstacles: Vec<Obstacle>, attractors: Vec<AttractorSpec>) -> Scenario {
        let spec = ScenarioSpec {
            seed: 0,
            run: 0,
            task,
            work: attractors.len().max(1) as u32,
            coverage: 0.0,
            mass: MassVariant::Baseline,
        };
        Scenario {
            spec,
            obstacles,
            attractors,
            coverage: 0.0,
            graze_target: if task == Task::Graze { 0.5 } else { 0.0 },
        }
    }

    fn world(task: Task, n: usize, attractors: Vec<AttractorSpec>) -> World {
        let p = Params::builtin();
        World::new(&scenario(task, vec![], attractors), vec![DeviceProfile::baseline(&p); n], &p).unwrap()
    }

    #[test]
    fn a_hand_made_scene_places_its_robots_and_refuses_impossible_starts() {
        let p = Params::builtin();
        let rock = Obstacle { centre: Vec2::new(10.0, 10.0), radius: 2.0 };
        let s = scenario(Task::Forage, vec![rock], vec![]);
        let profiles = || vec![DeviceProfile::baseline(&p); 2];
        let w = World::with_starts(&s, profiles(), &p, &[Vec2::new(5.0, 32.0), Vec2::new(32.0, 32.0)]).unwrap();
        assert_eq!(w.robots()[0].position, Vec2::new(5.0, 32.0));
        assert_eq!(w.robots()[0].heading, Vec2::NEG_X, "heads away from home");
        assert_eq!(w.robots()[1].heading, Vec2::X, "at home: along +x");
        let refused = |starts: &[Vec2]| World::with_starts(&s, profiles(), &p, starts).unwrap_err().to_string();
        assert_eq!(refused(&[Vec2::ZERO]), "1 start positions given for 2 robots");
        let inside = refused(&[Vec2::new(5.0, 5.0), Vec2::new(10.5, 10.0)]);
        assert_eq!(inside, "robot 1 starts at (10.5, 10), which is inside an obstacle");
        assert!(refused(&[Vec2::new(-1.0, 5.0), Vec2::ONE]).contains("outside the arena"));
        assert!(refused(&[Vec2::new(f32::NAN, 5.0), Vec2::ONE]).contains("not a finite position"));
    }

    fn cmd(state: RobotState, v: Vec2, target: i32) -> Command {
        Command { velocity: v.into(), state: state as u8, target, ..Command::IDLE }
    }

    fn place(w: &mut World, i: usize, p: Vec2) {
        w.robots[i].position = p;
    }

    #[test]
    fn robots_start_around_home() {
        let w = world(Task::Forage, 4, vec![]);
        for (i, r) in w.robots().iter().enumerate() {
            assert!((r.position.distance(Vec2::new(32.0, 32.0)) - 1.0).abs() < 1e-5);
            assert_eq!(r.state, RobotState::Wander);
            let expect = Vec2::from_angle(TAU * i as f32 / 4.0);
            assert!((r.heading - expect).length() < 1e-6);
        }
    }

    #[test]
    fn attach_within_distance_and_carry_at_the_capped_speed() {
        let at = Vec2::new(20.0, 32.0);
        let mut w = world(Task::Forage, 2, vec![AttractorSpec { position: at, mass: 5.0 }]);
        place(&mut w, 0, Vec2::new(18.5, 32.0));
        // Too far after the move: no attach.
        let out = w.step(&[cmd(RobotState::Acquire, Vec2::new(0.2, 0.0), 0), Command::IDLE]);
        assert_eq!(out.attached, 0);
        // Reaching within 1 ft attaches and snaps to the attractor.
        let out = w.step(&[cmd(RobotState::Acquire, Vec2::new(0.5, 0.0), 0), Command::IDLE]);
        assert_eq!(out.attached, 1);
        assert_eq!(w.robots()[0].attached, 0);
        assert_eq!(w.robots()[0].position, at);
        assert_eq!(w.attractors()[0].carriers, 1);
        // One carrier, mass 5: at most 2 * min(1, 1 / 25) = 0.08 ft/step.
        w.step(&[cmd(RobotState::Deliver, Vec2::new(2.0, 0.0), NONE), Command::IDLE]);
        let moved = w.attractors()[0].position.x - at.x;
        assert!((moved - 0.08).abs() < 1e-5, "{moved}");
        assert_eq!(w.robots()[0].position, w.attractors()[0].position, "carrier rides along");
        // A second carrier doubles the speed; the body moves at the carriers' mean velocity.
        let beside = w.attractors()[0].position + Vec2::new(0.5, 0.0);
        place(&mut w, 1, beside);
        w.step(&[cmd(RobotState::Deliver, Vec2::new(2.0, 0.0), NONE), cmd(RobotState::Acquire, Vec2::ZERO, 0)]);
        assert_eq!(w.attractors()[0].carriers, 2);
        let x0 = w.attractors()[0].position.x;
        w.step(&[
            cmd(RobotState::Deliver, Vec2::new(2.0, 0.0), NONE),
            cmd(RobotState::Deliver, Vec2::new(2.0, 0.0), NONE),
        ]);
        assert!((w.attractors()[0].position.x - x0 - 0.16).abs() < 1e-5);
    }

    #[test]
    fn light_attractors_never_move_faster_than_one_robot() {
        let mut w = world(Task::Forage, 1, vec![AttractorSpec { position: Vec2::new(20.0, 20.0), mass: 0.01 }]);
        place(&mut w, 0, Vec2::new(20.0, 20.0));
        w.step(&[cmd(RobotState::Acquire, Vec2::ZERO, 0)]);
        w.step(&[cmd(RobotState::Deliver, Vec2::new(5.0, 0.0), NONE)]);
        assert!((w.attractors()[0].position.x - 22.0).abs() < 1e-5);
    }

    #[test]
    fn deposit_at_home_removes_and_releases() {
        let home = Vec2::new(32.0, 32.0);
        let mut w = world(Task::Forage, 1, vec![AttractorSpec { position: home + Vec2::new(2.05, 0.0), mass: 0.1 }]);
        place(&mut w, 0, home + Vec2::new(2.05, 0.0));
        w.step(&[cmd(RobotState::Acquire, Vec2::ZERO, 0)]);
        assert!(!w.completed());
        let out = w.step(&[cmd(RobotState::Deliver, Vec2::new(-1.0, 0.0), NONE)]);
        assert_eq!(out.removed, 1);
        assert!(out.completed && w.completed());
        assert_eq!(w.robots()[0].attached, NONE);
        assert_eq!(w.removed(), 1);
    }

    #[test]
    fn consume_removes_mass_linearly_in_carriers() {
        let at = Vec2::new(10.0, 10.0);
        let mut w = world(Task::Consume, 2, vec![AttractorSpec { position: at, mass: 0.05 }]);
        place(&mut w, 0, at);
        place(&mut w, 1, at + Vec2::new(0.5, 0.0));
        let acquire = [cmd(RobotState::Acquire, Vec2::ZERO, 0), cmd(RobotState::Acquire, Vec2::ZERO, 0)];
        w.step(&acquire);
        assert_eq!(w.attractors()[0].carriers, 2);
        assert_eq!(w.robots()[1].position, at + Vec2::new(0.5, 0.0), "consumers stay where they are");
        let eat = [cmd(RobotState::Consume, Vec2::new(2.0, 0.0), NONE), cmd(RobotState::Consume, Vec2::ZERO, NONE)];
        w.step(&eat);
        assert!((w.attractors()[0].mass - 0.03).abs() < 1e-6);
        assert_eq!(w.robots()[0].position, at, "attached robots do not move");
        w.step(&eat);
        let out = w.step(&eat);
        assert_eq!(out.removed, 1);
        assert!(w.completed());
        assert!(w.robots().iter().all(|r| r.attached == NONE));
    }

    #[test]
    fn graze_marks_only_in_graze() {
        let mut w = world(Task::Graze, 1, vec![]);
        place(&mut w, 0, Vec2::new(10.0, 10.0));
        w.step(&[cmd(RobotState::Wander, Vec2::new(2.0, 0.0), NONE)]);
        assert_eq!(w.grid().unwrap().grazed(), 0);
        w.step(&[cmd(RobotState::Graze, Vec2::new(2.0, 0.0), NONE)]);
        let g = w.grid().unwrap();
        assert!(g.grazed() >= 24, "{}", g.grazed());
        assert!(w.coverage() > 0.0);
    }

    #[test]
    fn failed_robots_stop_let_go_and_stay_visible() {
        let at = Vec2::new(20.0, 32.0);
        let mut w = world(Task::Forage, 2, vec![AttractorSpec { position: at, mass: 5.0 }]);
        place(&mut w, 0, at);
        w.step(&[cmd(RobotState::Acquire, Vec2::ZERO, 0), Command::IDLE]);
        w.fail_robot(0);
        assert_eq!(w.attractors()[0].carriers, 0);
        let before = w.robots()[0].position;
        w.step(&[cmd(RobotState::Deliver, Vec2::new(2.0, 0.0), NONE), Command::IDLE]);
        assert_eq!(w.robots()[0].position, before);
        assert_eq!(w.robots()[0].state, RobotState::Failed);
        let mut s = Box::new(Perception::EMPTY);
        place(&mut w, 1, before + Vec2::new(3.0, 0.0));
        w.perceive(1, &mut s);
        assert!(s.robots().iter().any(|r| r.id == 0));
        w.restore_robot(0);
        assert_eq!(w.robots()[0].state, RobotState::Wander);
    }

    #[test]
    fn all_failed_means_every_robot() {
        let mut w = world(Task::Graze, 2, vec![]);
        assert!(!w.all_failed());
        w.fail_robot(1);
        assert!(!w.all_failed());
        w.fail_robot(0);
        assert!(w.all_failed());
        w.restore_robot(1);
        assert!(!w.all_failed());
    }

    #[test]
    fn perception_reveals_nothing_beyond_range() {
        let p = Params::builtin();
        let obstacles = vec![
            Obstacle { centre: Vec2::new(30.0, 10.0), radius: 2.0 }, // surface 18 ft away: seen
            Obstacle { centre: Vec2::new(10.0, 34.0), radius: 1.0 }, // surface 23 ft away: not seen
        ];
        let attractors = vec![
            AttractorSpec { position: Vec2::new(10.0, 29.0), mass: 3.0 }, // 19 ft: seen
            AttractorSpec { position: Vec2::new(31.0, 10.0), mass: 3.0 }, // 21 ft: not seen
        ];
        let s = scenario(Task::Forage, obstacles, attractors);
        let mut w = World::new(&s, vec![DeviceProfile::baseline(&p); 2], &p).unwrap();
        place(&mut w, 0, Vec2::new(10.0, 10.0));
        place(&mut w, 1, Vec2::new(10.0, 31.0));
        let mut out = Box::new(Perception::EMPTY);
        w.perceive(0, &mut out);
        assert_eq!(out.obstacles().len(), 1);
        assert_eq!(out.obstacles()[0].centre, [30.0, 10.0]);
        assert_eq!(out.attractors().iter().map(|a| a.id).collect::<Vec<_>>(), vec![0]);
        assert!(out.robots().is_empty(), "the other robot is 21 ft away");
        assert_eq!(out.n_sonar, 0);
        assert_eq!(out.n_graze_rows, 0);
        // The drv1 sees attractors only within 10 ft, and obstacles through sonar.
        let drv1 = DeviceProfile::load("drv1", &p).unwrap();
        let mut w = World::new(&s, vec![drv1.clone(), drv1], &p).unwrap();
        place(&mut w, 0, Vec2::new(19.0, 10.0));
        place(&mut w, 1, Vec2::new(19.0, 14.0));
        w.perceive(0, &mut out);
        assert_eq!(out.n_attractors, 0, "attractor 1 is 12 ft away");
        assert_eq!((out.n_obstacles, out.n_robots, out.n_sonar), (0, 0, 24));
        assert!((out.sonar[0] - 9.0).abs() < 1e-4, "obstacle surface 9 ft along +x: {}", out.sonar[0]);
        assert!((out.sonar[6] - 3.0).abs() < 1e-4, "the other robot's body (radius 1) 3 ft along +y: {}", out.sonar[6]);
        assert_eq!(out.sonar[12], 20.0, "nothing along -x");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Whatever the commands, no robot or carried attractor enters an
        /// obstacle or leaves the arena.
        #[test]
        fn nothing_enters_an_obstacle_or_leaves(seed in 0u64..10_000, clearance in prop_oneof![Just(0.0f32), Just(2.0f32)],
                                                 moves in proptest::collection::vec((-3.0f32..3.0, -3.0f32..3.0, 0u8..2), 300)) {
            let p = Params::builtin();
            let spec = ScenarioSpec { seed, run: 0, task: Task::Forage, work: 3, coverage: 0.25, mass: MassVariant::Baseline };
            let s = Scenario::generate(spec, &p).unwrap();
            let mut prof = DeviceProfile::baseline(&p);
            prof.clearance = clearance;
            let mut w = World::new(&s, vec![prof; 3], &p).unwrap();
            for (k, &(x, y, acquire)) in moves.iter().enumerate() {
                let commands: Vec<Command> = (0..3).map(|i| {
                    let v = Vec2::new(x, y).rotate(Vec2::from_angle(i as f32 * 2.1));
                    let state = if acquire == 1 { RobotState::Acquire } else { RobotState::Wander };
                    cmd(state, v, (k % 3) as i32)
                }).collect();
                w.step(&commands);
                for r in w.robots() {
                    prop_assert!(r.position.x >= 0.0 && r.position.x <= 64.0 && r.position.y >= 0.0 && r.position.y <= 64.0);
                    prop_assert!(!w.obstacles().inside_any(r.position, 0.0), "robot inside an obstacle at {}", r.position);
                }
                for a in w.attractors() {
                    prop_assert!(!w.obstacles().inside_any(a.position, 0.0));
                }
            }
        }
    }
}
