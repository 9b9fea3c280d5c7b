//! The reactive controller of one robot: the task state machines of
//! model.md section 4, the communication levels of section 5, and the motor
//! schemas they switch on and off.
//!
//! [`Controller::tick`] maps one perception slice and the messages the robot
//! heard (those published the step before, already filtered by
//! [`crate::radio`]) to this step's motor command and radio message. It reads
//! no clock and no environment; its only randomness is the noise generator it
//! owns, seeded from the run's seed, the run index and the robot's id.

use crate::graze::{GrazeView, Patches};
use crate::schemas::{Noise, avoid_perceived_obstacles, avoid_static_obstacle, move_to_goal, probe};
use fleet_core::config::{CommLevel, Setup, Task};
use fleet_core::params::{Params, SphereFrom};
use fleet_core::profile::{DeviceProfile, PerceptionKind};
use fleet_core::seed::robot_noise;
use fleet_core::wire::{Command, NONE, Perception, RadioMsg, RobotState};
use glam::Vec2;
use std::cell::{Cell, OnceCell};

/// What the robot is doing, with what it needs to remember.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    Wander,
    /// Heading for an attractor it perceives (by id).
    AcquireAttractor(i32),
    /// Heading for an ungrazed area it perceives (its centre): a cell, or a
    /// square of `task.graze_area_cells` cells a side.
    AcquireArea(Vec2),
    /// State communication: following a busy robot, last heard at `at`.
    Follow {
        leader: u32,
        at: Vec2,
    },
    /// Goal communication: heading for a goal heard from `sender`.
    SeekGoal {
        sender: u32,
        goal: Vec2,
    },
    Deliver,
    Consume,
    Graze,
}

impl Mode {
    pub fn state(self) -> RobotState {
        match self {
            Mode::Wander => RobotState::Wander,
            Mode::AcquireAttractor(_) | Mode::AcquireArea(_) => RobotState::Acquire,
            Mode::Follow { .. } => RobotState::Follow,
            Mode::SeekGoal { .. } => RobotState::SeekGoal,
            Mode::Deliver => RobotState::Deliver,
            Mode::Consume => RobotState::Consume,
            Mode::Graze => RobotState::Graze,
        }
    }
}

/// The parameter values the controller uses, read once from the parameter
/// set and the robot's device profile.
#[derive(Clone, Copy, Debug)]
struct Gains {
    max_velocity: f32,
    clearance: f32,
    attractor_range: f32,
    obstacle_gain: f32,
    obstacle_sphere: f32,
    sphere_from: SphereFrom,
    obstacle_margin: f32,
    inside: f32,
    robot_sphere: f32,
    robot_wander: f32,
    robot_acquire: f32,
    robot_deliver: f32,
    robot_graze: f32,
    goal: f32,
    probe: f32,
    noise_wander: f32,
    persist_wander: u32,
    noise_busy: f32,
    persist_busy: u32,
    graze_half_swath: f32,
    /// Side of an ungrazed area, in cells (`task.graze_area_cells`).
    graze_area: usize,
    graze_enter: f32,
    graze_exit: f32,
    arrival: f32,
    /// The state bit published while following (`task.follower_state_bit`).
    follower_bit: u8,
}

/// This step's output: the command for the arena, and the radio message
/// (none at communication level `none`, and none from a robot with no goal
/// at level `goal`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    pub command: Command,
    pub message: Option<RadioMsg>,
}

/// What every robot controller is to the node loop and the in-process
/// runner: one perceive-decide-act cycle per step. The built-in
/// [`Controller`] is one; a Rust agent of one's own implements it and runs
/// in the node loop of [`crate::node`].
pub trait Control {
    /// This step's command and radio message, from the robot's perception
    /// slice `p` and the messages it heard (`inbox`, those of the step
    /// before, already filtered by [`crate::radio`]).
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output;
}

/// The controller a run's robots use: the built-in one, or the behaviour
/// file of the run's configuration (`--behaviour`).
#[derive(Debug)]
pub enum Brain {
    Builtin(Controller),
    Behaviour(crate::fsa::Fsa),
}

impl Brain {
    /// Robot `robot`'s controller in the run `setup` describes, in its
    /// `incarnation` (0 first, then 1, 2, ... for restarts: each draws a
    /// fresh noise stream).
    pub fn for_robot(setup: &Setup, robot: usize, incarnation: u32) -> Brain {
        let c = &setup.config;
        let noise = robot_noise(c.seed, c.run, robot as u32, incarnation);
        let (profile, params) = (&setup.profiles[robot], &setup.params);
        match &c.behaviour {
            None => Brain::Builtin(Controller::with_noise_seed(robot as u32, c.task, c.comm, noise, profile, params)),
            Some(b) => Brain::Behaviour(crate::fsa::Fsa::new(robot as u32, b, c.comm, noise, profile, params)),
        }
    }
}

impl Control for Brain {
    #[inline]
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        match self {
            Brain::Builtin(c) => c.tick(p, inbox),
            Brain::Behaviour(f) => f.tick(p, inbox),
        }
    }
}

impl Control for Controller {
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        Controller::tick(self, p, inbox)
    }
}

/// One robot's controller.
#[derive(Debug)]
pub struct Controller {
    id: u32,
    task: Task,
    comm: CommLevel,
    sonar: bool,
    gains: Gains,
    noise: Noise,
    mode: Mode,
}

/// What one tick has worked out about its slice, shared by the transition
/// rules and the schemas so that nothing is computed twice.
struct Senses<'a> {
    graze: Option<&'a GrazeView<'a>>,
    /// The window's squares of ungrazed cells (areas wider than one cell),
    /// worked out when first asked for.
    patches: &'a OnceCell<Patches>,
    ahead: &'a Cell<Option<bool>>,
}

impl Senses<'_> {
    fn patches(&self, view: &GrazeView, side: usize) -> &Patches {
        self.patches.get_or_init(|| Patches::new(view, side))
    }
}

/// A wander-state safety net: passes of the transition rules per tick, so
/// that chains like graze -> wander -> acquire -> graze settle in one step.
pub(crate) const MAX_TRANSITIONS: usize = 4;

impl Controller {
    /// The controller of robot `id` in a run with base seed `seed` and
    /// scenario index `run`. It starts in wander.
    pub fn new(
        id: u32,
        task: Task,
        comm: CommLevel,
        seed: u64,
        run: u32,
        profile: &DeviceProfile,
        params: &Params,
    ) -> Controller {
        Controller::with_noise_seed(id, task, comm, robot_noise(seed, run, id, 0), profile, params)
    }

    /// As [`Controller::new`], with the noise generator's seed given (a
    /// restarted agent draws a fresh stream: [`robot_noise`] with its
    /// incarnation).
    pub fn with_noise_seed(
        id: u32,
        task: Task,
        comm: CommLevel,
        noise_seed: u64,
        profile: &DeviceProfile,
        params: &Params,
    ) -> Controller {
        let s = &params.schema;
        let t = &params.task;
        let gains = Gains {
            max_velocity: profile.max_velocity,
            clearance: profile.clearance,
            attractor_range: profile.attractor_range,
            obstacle_gain: s.obstacle_gain.value,
            obstacle_sphere: s.obstacle_sphere.value,
            sphere_from: params.obstacle_sphere_from(),
            obstacle_margin: s.obstacle_min_margin.value,
            inside: s.inside_magnitude.value,
            robot_sphere: s.robot_sphere.value,
            robot_wander: s.robot_gain_wander.value,
            robot_acquire: s.robot_gain_acquire.value,
            robot_deliver: s.robot_gain_deliver.value,
            robot_graze: s.robot_gain_graze.value,
            goal: s.goal_gain.value,
            probe: s.probe_gain.value,
            noise_wander: s.noise_gain_wander.value,
            persist_wander: s.noise_persistence_wander.value,
            noise_busy: s.noise_gain_busy.value,
            persist_busy: s.noise_persistence_busy.value,
            graze_half_swath: t.graze_swath.value / 2.0,
            graze_area: t.graze_area_cells.value as usize,
            graze_enter: t.graze_enter_distance.value,
            graze_exit: t.graze_exit_radius.value,
            arrival: t.goal_arrival_distance.value,
            follower_bit: t.follower_state_bit.value as u8,
        };
        Controller {
            id,
            task,
            comm,
            sonar: profile.perception == PerceptionKind::Sonar24,
            gains,
            noise: Noise::new(noise_seed),
            mode: Mode::Wander,
        }
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// One perceive-decide-act cycle.
    pub fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        let pos = Vec2::from(p.position);
        let graze = GrazeView::new(p);
        let ahead = Cell::new(None);
        let patches = OnceCell::new();
        let senses = Senses { graze: graze.as_ref(), patches: &patches, ahead: &ahead };
        for _ in 0..MAX_TRANSITIONS {
            let next = self.next_mode(p, pos, &senses, inbox);
            if next == self.mode {
                break;
            }
            self.mode = next;
        }
        let velocity = self.velocity(p, pos, &senses);
        let state = self.mode.state();
        let command = Command {
            t_published: p.t_published,
            t_received: 0,
            t_computed: 0,
            t_sent: 0,
            step: p.step,
            robot: self.id,
            velocity: velocity.into(),
            state: state as u8,
            radio: 0,
            _pad: [0; 2],
            target: if let Mode::AcquireAttractor(k) = self.mode { k } else { NONE },
        };
        let message = self.message(p, pos, state);
        Output { command: Command { radio: message.is_some() as u8, ..command }, message }
    }

    /// The work this robot perceives itself, nearest first: an attractor
    /// (Forage, Consume) or an ungrazed area (Graze).
    fn perceived_work(&self, p: &Perception, pos: Vec2, senses: &Senses) -> Option<Mode> {
        match self.task {
            Task::Graze => senses.graze.and_then(|view| self.nearest_area(view, pos, senses)).map(Mode::AcquireArea),
            Task::Forage | Task::Consume => nearest_attractor(p, pos).map(Mode::AcquireAttractor),
        }
    }

    /// One pass of the transition rules from the current mode.
    fn next_mode(&self, p: &Perception, pos: Vec2, senses: &Senses, inbox: &[RadioMsg]) -> Mode {
        let g = &self.gains;
        let graze = senses.graze;
        if p.attached != NONE {
            return match self.task {
                Task::Consume => Mode::Consume,
                _ => Mode::Deliver,
            };
        }
        match self.mode {
            Mode::Deliver | Mode::Consume => Mode::Wander,
            Mode::Wander => {
                self.perceived_work(p, pos, senses).or_else(|| self.heard_work(pos, inbox)).unwrap_or(Mode::Wander)
            }
            Mode::Follow { leader, .. } => self.perceived_work(p, pos, senses).unwrap_or_else(|| {
                let heard = inbox.iter().find(|m| m.sender == leader && m.busy == 1);
                match heard {
                    Some(m) => Mode::Follow { leader, at: m.position.into() },
                    None => nearest_busy(inbox, pos).map_or(Mode::Wander, follow),
                }
            }),
            Mode::SeekGoal { sender, goal } => self.perceived_work(p, pos, senses).unwrap_or_else(|| {
                let goal =
                    inbox.iter().find(|m| m.sender == sender && m.has_goal == 1).map_or(goal, |m| Vec2::from(m.goal));
                if pos.distance(goal) <= g.arrival { Mode::Wander } else { Mode::SeekGoal { sender, goal } }
            }),
            Mode::AcquireAttractor(k) => {
                if p.attractors().iter().any(|a| a.id == k) {
                    Mode::AcquireAttractor(k)
                } else {
                    nearest_attractor(p, pos).map_or(Mode::Wander, Mode::AcquireAttractor)
                }
            }
            Mode::AcquireArea(area) => {
                let Some(view) = graze else { return Mode::Wander };
                let target = if self.area_intact(view, area, senses) {
                    Some(area)
                } else {
                    self.nearest_area(view, pos, senses)
                };
                match target {
                    Some(c) if pos.distance(c) <= g.graze_enter => Mode::Graze,
                    Some(c) => Mode::AcquireArea(c),
                    None => Mode::Wander,
                }
            }
            Mode::Graze => {
                let Some(view) = graze else { return Mode::Wander };
                if self.ungrazed_ahead(p, pos, senses) || view.any_within(pos, g.graze_exit) {
                    Mode::Graze
                } else {
                    Mode::Wander
                }
            }
        }
    }

    /// Centre of the nearest ungrazed area: the nearest ungrazed cell, or
    /// the nearest square of `graze_area` cells a side all ungrazed.
    fn nearest_area(&self, view: &GrazeView, pos: Vec2, senses: &Senses) -> Option<Vec2> {
        match self.gains.graze_area {
            1 => view.nearest(pos),
            side => senses.patches(view, side).nearest(pos),
        }
    }

    /// Is the area centred at `centre` still all ungrazed (and seen)?
    fn area_intact(&self, view: &GrazeView, centre: Vec2, senses: &Senses) -> bool {
        match self.gains.graze_area {
            1 => view.ungrazed_at(centre),
            side => senses.patches(view, side).whole_at(centre),
        }
    }

    /// Does ungrazed ground lie ahead within the swath? Asked at most once a tick.
    fn ungrazed_ahead(&self, p: &Perception, pos: Vec2, senses: &Senses) -> bool {
        if let Some(known) = senses.ahead.get() {
            return known;
        }
        let g = &self.gains;
        let ahead = senses
            .graze
            .is_some_and(|v| v.any_ahead(pos, Vec2::from(p.heading), g.graze_half_swath, g.attractor_range));
        senses.ahead.set(Some(ahead));
        ahead
    }

    /// What a wandering robot makes of what it heard.
    fn heard_work(&self, pos: Vec2, inbox: &[RadioMsg]) -> Option<Mode> {
        match self.comm {
            CommLevel::None => None,
            CommLevel::State => nearest_busy(inbox, pos).map(follow),
            CommLevel::Goal => {
                nearest_goal(inbox, pos, self.gains.arrival).map(|(sender, goal)| Mode::SeekGoal { sender, goal })
            }
        }
    }

    /// The summed, capped schema vector times the maximum velocity.
    fn velocity(&mut self, p: &Perception, pos: Vec2, senses: &Senses) -> Vec2 {
        let g = self.gains;
        let (goal, robot_gain, noise_gain, persistence, probing) = match self.mode {
            Mode::Consume => return Vec2::ZERO,
            Mode::Wander => (None, g.robot_wander, g.noise_wander, g.persist_wander, false),
            Mode::AcquireAttractor(k) => {
                let at = p.attractors().iter().find(|a| a.id == k).map(|a| Vec2::from(a.position));
                (at, g.robot_acquire, g.noise_busy, g.persist_busy, false)
            }
            Mode::AcquireArea(c) => (Some(c), g.robot_acquire, g.noise_busy, g.persist_busy, false),
            Mode::Follow { at, .. } => (Some(at), g.robot_acquire, g.noise_busy, g.persist_busy, false),
            Mode::SeekGoal { goal, .. } => (Some(goal), g.robot_acquire, g.noise_busy, g.persist_busy, false),
            Mode::Deliver => (Some(Vec2::from(p.home)), g.robot_deliver, g.noise_busy, g.persist_busy, false),
            Mode::Graze => (None, g.robot_graze, g.noise_busy, g.persist_busy, true),
        };
        let mut sum = self.noise.sample(noise_gain, persistence);
        if let Some(goal) = goal {
            sum += move_to_goal(pos, goal, g.goal);
        }
        if probing {
            sum += probe(Vec2::from(p.heading), g.probe, self.ungrazed_ahead(p, pos, senses));
        }
        sum += self.obstacle_repulsion(p, pos);
        for r in p.robots() {
            sum += avoid_static_obstacle(pos, r.position.into(), 0.0, g.robot_sphere, robot_gain, g.inside, 0.0);
        }
        if sum.length_squared() > 1.0 {
            sum = sum.normalize();
        }
        sum * g.max_velocity
    }

    fn obstacle_repulsion(&self, p: &Perception, pos: Vec2) -> Vec2 {
        let g = &self.gains;
        let sphere = (g.obstacle_sphere, g.obstacle_margin, g.sphere_from);
        avoid_perceived_obstacles(p, pos, self.sonar, g.clearance, sphere, g.obstacle_gain, g.inside)
    }

    /// This step's radio message, by communication level.
    fn message(&self, p: &Perception, pos: Vec2, state: RobotState) -> Option<RadioMsg> {
        let base = RadioMsg { step: p.step, sender: self.id, position: pos.into(), ..RadioMsg::default() };
        match self.comm {
            CommLevel::None => None,
            CommLevel::State => {
                let busy = match self.mode {
                    Mode::Follow { .. } => self.gains.follower_bit,
                    _ => state.is_busy() as u8,
                };
                Some(RadioMsg { busy, ..base })
            }
            CommLevel::Goal => {
                let goal = match self.mode {
                    Mode::AcquireAttractor(k) => attractor_position(p, k),
                    Mode::Deliver | Mode::Consume => attractor_position(p, p.attached),
                    Mode::AcquireArea(c) => Some(c),
                    Mode::Graze => Some(pos),
                    Mode::Wander | Mode::Follow { .. } | Mode::SeekGoal { .. } => None,
                }?;
                Some(RadioMsg { busy: 1, has_goal: 1, goal: goal.into(), ..base })
            }
        }
    }
}

pub(crate) fn attractor_position(p: &Perception, id: i32) -> Option<Vec2> {
    p.attractors().iter().find(|a| a.id == id).map(|a| Vec2::from(a.position))
}

/// The nearest perceived attractor (ties by id).
pub(crate) fn nearest_attractor(p: &Perception, pos: Vec2) -> Option<i32> {
    p.attractors()
        .iter()
        .min_by(|a, b| {
            let da = Vec2::from(a.position).distance_squared(pos);
            let db = Vec2::from(b.position).distance_squared(pos);
            da.total_cmp(&db).then(a.id.cmp(&b.id))
        })
        .map(|a| a.id)
}

/// Goal communication: the nearest goal heard farther than `arrival` (one
/// within it is where this robot already stands and found nothing: not
/// worth heading for), with its sender (ties by sender).
pub(crate) fn nearest_goal(inbox: &[RadioMsg], pos: Vec2, arrival: f32) -> Option<(u32, Vec2)> {
    let arrival2 = arrival * arrival;
    inbox
        .iter()
        .filter(|m| m.has_goal == 1 && Vec2::from(m.goal).distance_squared(pos) > arrival2)
        .min_by(|a, b| {
            let da = Vec2::from(a.goal).distance_squared(pos);
            let db = Vec2::from(b.goal).distance_squared(pos);
            da.total_cmp(&db).then(a.sender.cmp(&b.sender))
        })
        .map(|m| (m.sender, m.goal.into()))
}

/// State communication: follow the nearest busy robot heard (ties by id).
pub(crate) fn nearest_busy(inbox: &[RadioMsg], pos: Vec2) -> Option<(u32, Vec2)> {
    inbox
        .iter()
        .filter(|m| m.busy == 1)
        .min_by(|a, b| {
            let da = Vec2::from(a.position).distance_squared(pos);
            let db = Vec2::from(b.position).distance_squared(pos);
            da.total_cmp(&db).then(a.sender.cmp(&b.sender))
        })
        .map(|m| (m.sender, m.position.into()))
}

fn follow((leader, at): (u32, Vec2)) -> Mode {
    Mode::Follow { leader, at }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fleet_core::wire::{AttractorSeen, GRAZE_WINDOW, GRAZE_WINDOW_RADIUS, ObstacleSeen, RobotSeen};

    fn params() -> Params {
        Params::builtin()
    }

    fn controller(task: Task, comm: CommLevel) -> Controller {
        controller_with(task, comm, &params())
    }

    fn controller_with(task: Task, comm: CommLevel, p: &Params) -> Controller {
        Controller::new(0, task, comm, 11, 0, &DeviceProfile::baseline(p), p)
    }

    fn slice(pos: Vec2) -> Box<Perception> {
        let mut s = Box::new(Perception::EMPTY);
        s.step = 5;
        s.position = pos.into();
        s.home = [32.0, 32.0];
        s
    }

    fn with_attractor(mut s: Box<Perception>, id: i32, at: Vec2) -> Box<Perception> {
        let n = s.n_attractors as usize;
        s.attractors[n] = AttractorSeen { id, position: at.into(), mass: 5.0, carried: 0 };
        s.n_attractors += 1;
        s
    }

    /// A slice with a graze window centred on `pos` holding the given
    /// ungrazed cells (in world coordinates, snapped to their cells).
    fn graze_slice(pos: Vec2, ungrazed: &[Vec2]) -> Box<Perception> {
        let mut s = slice(pos);
        s.n_graze_rows = GRAZE_WINDOW as u32;
        s.graze_cell = 0.5;
        let origin = [
            (pos.x / 0.5).floor() as i32 - GRAZE_WINDOW_RADIUS as i32,
            (pos.y / 0.5).floor() as i32 - GRAZE_WINDOW_RADIUS as i32,
        ];
        s.graze_origin = origin;
        for q in ungrazed {
            let c = ((q.x / 0.5).floor() as i32 - origin[0]) as usize;
            let r = ((q.y / 0.5).floor() as i32 - origin[1]) as usize;
            s.graze[r][c / 64] |= 1 << (c % 64);
        }
        s
    }

    fn busy(sender: u32, at: Vec2) -> RadioMsg {
        RadioMsg { step: 4, sender, position: at.into(), busy: 1, ..RadioMsg::default() }
    }

    fn goal(sender: u32, at: Vec2, g: Vec2) -> RadioMsg {
        RadioMsg { step: 4, sender, position: at.into(), busy: 1, has_goal: 1, goal: g.into(), ..RadioMsg::default() }
    }

    /// Does a commanded velocity head along `towards`, as a unit pull along
    /// it does with the busy noise (gain below 1) added in any direction?
    fn heads(v: [f32; 2], towards: Vec2) -> bool {
        let busy = Params::builtin().schema.noise_gain_busy.value;
        let (v, along) = (Vec2::from(v) / 2.0, towards.normalize());
        v.dot(along) >= 1.0 - busy - 1e-6 && v.perp_dot(along).abs() <= busy + 1e-6
    }

    fn along_x(v: [f32; 2]) -> bool {
        heads(v, Vec2::X)
    }

    #[test]
    fn forage_wander_acquire_deliver_wander() {
        let mut c = controller(Task::Forage, CommLevel::None);
        let pos = Vec2::new(20.0, 20.0);
        let out = c.tick(&slice(pos), &[]);
        assert_eq!(out.command.state(), RobotState::Wander);
        assert_eq!(out.command.target, NONE);
        // Two attractors in range: the nearest is acquired.
        let s = with_attractor(with_attractor(slice(pos), 3, Vec2::new(30.0, 20.0)), 5, Vec2::new(24.0, 20.0));
        let out = c.tick(&s, &[]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(5));
        assert_eq!((out.command.state(), out.command.target), (RobotState::Acquire, 5));
        assert!(along_x(out.command.velocity), "heads for it: {:?}", out.command.velocity);
        // Attached: deliver, heading home.
        let mut s = with_attractor(slice(Vec2::new(24.0, 20.0)), 5, Vec2::new(24.0, 20.0));
        s.attached = 5;
        let out = c.tick(&s, &[]);
        assert_eq!(out.command.state(), RobotState::Deliver);
        assert!(heads(out.command.velocity, Vec2::new(8.0, 12.0)), "towards home: {:?}", out.command.velocity);
        // Delivered (no longer attached): wander.
        let out = c.tick(&slice(Vec2::new(32.0, 31.0)), &[]);
        assert_eq!(out.command.state(), RobotState::Wander);
    }

    #[test]
    fn acquire_switches_or_gives_up_when_the_target_vanishes() {
        let mut c = controller(Task::Forage, CommLevel::None);
        let pos = Vec2::new(20.0, 20.0);
        c.tick(&with_attractor(slice(pos), 1, Vec2::new(25.0, 20.0)), &[]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(1));
        // Another attractor seen, the first one not: switch.
        c.tick(&with_attractor(slice(pos), 2, Vec2::new(10.0, 20.0)), &[]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(2));
        // The target stays the same while still seen, even if another is nearer.
        c.tick(&with_attractor(with_attractor(slice(pos), 2, Vec2::new(10.0, 20.0)), 4, Vec2::new(21.0, 20.0)), &[]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(2));
        // Nothing seen: back to wander.
        c.tick(&slice(pos), &[]);
        assert_eq!(c.mode(), Mode::Wander);
    }

    #[test]
    fn consume_stays_in_place_until_the_attractor_is_gone() {
        let mut c = controller(Task::Consume, CommLevel::None);
        let pos = Vec2::new(40.0, 40.0);
        c.tick(&with_attractor(slice(pos), 0, Vec2::new(41.0, 40.0)), &[]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(0));
        let mut s = with_attractor(slice(pos), 0, Vec2::new(41.0, 40.0));
        s.attached = 0;
        let out = c.tick(&s, &[]);
        assert_eq!(out.command.state(), RobotState::Consume);
        assert_eq!(out.command.velocity, [0.0, 0.0]);
        let out = c.tick(&slice(pos), &[]);
        assert_eq!(out.command.state(), RobotState::Wander);
    }

    #[test]
    fn graze_wander_acquire_graze_wander() {
        let mut c = controller(Task::Graze, CommLevel::None);
        let pos = Vec2::new(20.0, 20.0);
        let none = graze_slice(pos, &[]);
        assert_eq!(c.tick(&none, &[]).command.state(), RobotState::Wander);
        let cell = Vec2::new(25.1, 20.1);
        let out = c.tick(&graze_slice(pos, &[cell, Vec2::new(5.1, 5.1)]), &[]);
        assert_eq!(out.command.state(), RobotState::Acquire);
        assert_eq!(c.mode(), Mode::AcquireArea(Vec2::new(25.25, 20.25)));
        // Within the enter distance: graze, probing along the heading.
        let near = Vec2::new(24.6, 20.2);
        let mut s = graze_slice(near, &[cell, Vec2::new(28.1, 20.1)]);
        s.heading = [1.0, 0.0];
        let out = c.tick(&s, &[]);
        assert_eq!(out.command.state(), RobotState::Graze);
        assert!(along_x(out.command.velocity), "probe drives it on: {:?}", out.command.velocity);
        // Ungrazed ground only behind, but within 2 ft: keep grazing.
        let mut s = graze_slice(near, &[Vec2::new(23.3, 20.2)]);
        s.heading = [1.0, 0.0];
        assert_eq!(c.tick(&s, &[]).command.state(), RobotState::Graze);
        // Nothing ahead and nothing close: wander, then at once acquire the
        // far cell it still perceives.
        let mut s = graze_slice(near, &[Vec2::new(14.1, 20.1)]);
        s.heading = [1.0, 0.0];
        let out = c.tick(&s, &[]);
        assert_eq!(out.command.state(), RobotState::Acquire);
        let mut s = graze_slice(near, &[]);
        s.heading = [1.0, 0.0];
        c.tick(&s, &[]);
        assert_eq!(c.mode(), Mode::Wander);
    }

    #[test]
    fn an_area_of_k_cells_is_a_k_by_k_square_of_ungrazed_cells() {
        // One ungrazed cell 3 ft away; a 2 x 2 square of them 12 ft away.
        let pos = Vec2::new(20.0, 20.0);
        let near = Vec2::new(23.1, 20.1);
        let square = [Vec2::new(32.1, 20.1), Vec2::new(32.6, 20.1), Vec2::new(32.1, 20.6), Vec2::new(32.6, 20.6)];
        let cells: Vec<Vec2> = std::iter::once(near).chain(square).collect();
        let mut one = controller(Task::Graze, CommLevel::None);
        one.tick(&graze_slice(pos, &cells), &[]);
        assert_eq!(one.mode(), Mode::AcquireArea(Vec2::new(23.25, 20.25)), "the near cell's centre");
        let mut p = params();
        p.task.graze_area_cells.value = 2;
        let mut two = controller_with(Task::Graze, CommLevel::None, &p);
        two.tick(&graze_slice(pos, &cells), &[]);
        let centre = Vec2::new(32.5, 20.5);
        assert_eq!(two.mode(), Mode::AcquireArea(centre), "the square's centre, a corner of its cells");
        // A square of 4: none in sight, so it wanders.
        p.task.graze_area_cells.value = 4;
        let mut four = controller_with(Task::Graze, CommLevel::None, &p);
        four.tick(&graze_slice(pos, &cells), &[]);
        assert_eq!(four.mode(), Mode::Wander);
        // One cell of the square grazed (by anyone): no square left, wander.
        two.tick(&graze_slice(Vec2::new(25.0, 20.0), &cells[..4]), &[]);
        assert_eq!(two.mode(), Mode::Wander);
        // Within the enter distance of the centre: graze, which then
        // goes on per cell (one ungrazed cell ahead keeps it grazing).
        two.tick(&graze_slice(Vec2::new(30.0, 20.0), &cells), &[]);
        assert_eq!(two.mode(), Mode::AcquireArea(centre));
        let mut s = graze_slice(Vec2::new(31.8, 20.4), &cells);
        s.heading = [1.0, 0.0];
        assert_eq!(two.tick(&s, &[]).command.state(), RobotState::Graze);
        let mut s = graze_slice(Vec2::new(31.8, 20.4), &square[1..2]);
        s.heading = [1.0, 0.0];
        assert_eq!(two.tick(&s, &[]).command.state(), RobotState::Graze);
    }

    #[test]
    fn comm_none_ignores_the_radio_and_sends_nothing() {
        let mut c = controller(Task::Forage, CommLevel::None);
        let out =
            c.tick(&slice(Vec2::new(10.0, 10.0)), &[busy(1, Vec2::new(40.0, 40.0)), goal(2, Vec2::ONE, Vec2::ONE)]);
        assert_eq!(out.command.state(), RobotState::Wander);
        assert_eq!(out.message, None);
    }

    #[test]
    fn comm_state_bit_follow_and_release() {
        let mut c = controller(Task::Forage, CommLevel::State);
        let pos = Vec2::new(10.0, 10.0);
        let out = c.tick(&slice(pos), &[]);
        assert_eq!(out.message.map(|m| (m.busy, m.position)), Some((0, [10.0, 10.0])));
        // Two busy robots and one idle: follow the nearest busy one.
        let inbox = [
            busy(1, Vec2::new(50.0, 50.0)),
            busy(2, Vec2::new(20.0, 10.0)),
            RadioMsg { busy: 0, ..busy(3, Vec2::new(11.0, 10.0)) },
        ];
        let out = c.tick(&slice(pos), &inbox);
        assert_eq!(c.mode(), Mode::Follow { leader: 2, at: Vec2::new(20.0, 10.0) });
        assert_eq!(out.command.state(), RobotState::Follow);
        assert_eq!(out.message.unwrap().busy, 0, "a follower has found no work yet");
        assert!(along_x(out.command.velocity), "follows: {:?}", out.command.velocity);
        // The leader moves: the follower tracks its latest position.
        c.tick(&slice(pos), &[busy(2, Vec2::new(22.0, 12.0)), busy(1, Vec2::new(50.0, 50.0))]);
        assert_eq!(c.mode(), Mode::Follow { leader: 2, at: Vec2::new(22.0, 12.0) });
        // The leader falls silent: switch to the other busy robot.
        c.tick(&slice(pos), &[busy(1, Vec2::new(50.0, 50.0))]);
        assert_eq!(c.mode(), Mode::Follow { leader: 1, at: Vec2::new(50.0, 50.0) });
        // Nobody busy heard: wander.
        c.tick(&slice(pos), &[]);
        assert_eq!(c.mode(), Mode::Wander);
        // Perceiving work while following: acquire it and report busy.
        c.tick(&slice(pos), &[busy(1, Vec2::new(50.0, 50.0))]);
        let out = c.tick(&with_attractor(slice(pos), 6, Vec2::new(12.0, 10.0)), &[busy(1, Vec2::new(50.0, 50.0))]);
        assert_eq!(c.mode(), Mode::AcquireAttractor(6));
        assert_eq!(out.message.unwrap().busy, 1);
    }

    #[test]
    fn with_follower_bit_1_a_follower_reports_busy() {
        let mut p = params();
        p.task.follower_state_bit.value = 1;
        let mut c = controller_with(Task::Forage, CommLevel::State, &p);
        let pos = Vec2::new(10.0, 10.0);
        assert_eq!(c.tick(&slice(pos), &[]).message.unwrap().busy, 0, "wander is still 0");
        let out = c.tick(&slice(pos), &[busy(2, Vec2::new(20.0, 10.0))]);
        assert_eq!(c.mode(), Mode::Follow { leader: 2, at: Vec2::new(20.0, 10.0) });
        assert_eq!(out.message.unwrap().busy, 1, "the paper's bit: 1 in every state but wander");
        // Two followers that report busy can follow each other for ever.
        let mut other = Controller::new(1, Task::Forage, CommLevel::State, 11, 0, &DeviceProfile::baseline(&p), &p);
        let me = out.message.unwrap();
        other.tick(&slice(Vec2::new(30.0, 10.0)), &[me]);
        assert_eq!(other.mode(), Mode::Follow { leader: 0, at: pos });
    }

    #[test]
    fn comm_goal_seek_arrive_and_publish() {
        let mut c = controller(Task::Forage, CommLevel::Goal);
        let pos = Vec2::new(10.0, 10.0);
        assert_eq!(c.tick(&slice(pos), &[]).message, None, "no goal, no message");
        let inbox = [
            goal(1, Vec2::new(60.0, 60.0), Vec2::new(55.0, 55.0)),
            goal(2, Vec2::new(40.0, 10.0), Vec2::new(45.0, 10.0)),
        ];
        let out = c.tick(&slice(pos), &inbox);
        assert_eq!(c.mode(), Mode::SeekGoal { sender: 2, goal: Vec2::new(45.0, 10.0) });
        assert_eq!(out.command.state(), RobotState::SeekGoal);
        assert_eq!(out.message, None, "heading for a heard goal is no work yet");
        // The goal moves with its attractor: track it.
        c.tick(&slice(pos), &[goal(2, Vec2::new(40.0, 10.0), Vec2::new(44.0, 11.0))]);
        assert_eq!(c.mode(), Mode::SeekGoal { sender: 2, goal: Vec2::new(44.0, 11.0) });
        // The sender falls silent: keep heading for the last goal; arrive, find nothing: wander.
        c.tick(&slice(pos), &[]);
        assert_eq!(c.mode(), Mode::SeekGoal { sender: 2, goal: Vec2::new(44.0, 11.0) });
        c.tick(&slice(Vec2::new(43.5, 11.0)), &[]);
        assert_eq!(c.mode(), Mode::Wander);
        // A busy robot publishes the position of its attractor.
        let out = c.tick(&with_attractor(slice(pos), 3, Vec2::new(15.0, 12.0)), &[]);
        let m = out.message.unwrap();
        assert_eq!((m.has_goal, m.goal), (1, [15.0, 12.0]));
        // Seeking switches to an attractor perceived on the way.
        let mut c = controller(Task::Forage, CommLevel::Goal);
        c.tick(&slice(pos), &inbox);
        c.tick(&with_attractor(slice(pos), 4, Vec2::new(12.0, 10.0)), &inbox);
        assert_eq!(c.mode(), Mode::AcquireAttractor(4));
    }

    #[test]
    fn velocity_is_capped_and_obstacles_repel() {
        let p = params();
        let mut c = controller(Task::Forage, CommLevel::None);
        // Inside an obstacle: the 1000 magnitude wins and the sum is capped.
        let mut s = slice(Vec2::new(10.0, 10.0));
        s.obstacles[0] = ObstacleSeen { centre: [11.0, 10.0], radius: 2.0 };
        s.n_obstacles = 1;
        let v = Vec2::from(c.tick(&s, &[]).command.velocity);
        assert!((v.length() - p.device.max_velocity.value).abs() < 1e-4, "{v}");
        assert!(v.x < -1.9, "pushed out, away from the centre: {v}");
        // A robot right next to it pushes it away in wander.
        let mut s = slice(Vec2::new(10.0, 10.0));
        s.robots[0] = RobotSeen { id: 1, position: [10.0, 10.5] };
        s.n_robots = 1;
        let mut quiet = controller(Task::Forage, CommLevel::None);
        let v0 = Vec2::from(quiet.tick(&slice(Vec2::new(10.0, 10.0)), &[]).command.velocity);
        let mut pushed = controller(Task::Forage, CommLevel::None);
        let v1 = Vec2::from(pushed.tick(&s, &[]).command.velocity);
        assert!(v1.y < v0.y, "repelled downwards: {v0} -> {v1}");
    }

    #[test]
    fn a_sphere_from_the_surface_reaches_r_plus_s() {
        // R = 2.5, S = 5: at R + 3 = 5.5 from the centre the robot is outside
        // the sphere measured from the centre, inside the one from the surface.
        let mut s = slice(Vec2::new(10.0, 10.0));
        s.obstacles[0] = ObstacleSeen { centre: [15.5, 10.0], radius: 2.5 };
        s.n_obstacles = 1;
        let centre = controller(Task::Forage, CommLevel::None);
        assert_eq!(centre.obstacle_repulsion(&s, Vec2::new(10.0, 10.0)), Vec2::ZERO);
        let mut p = params();
        p.schema.obstacle_sphere_from.value = "surface".into();
        let surface = controller_with(Task::Forage, CommLevel::None, &p);
        // G (S' - d) / (S' - R) with S' = 7.5: 2 / 5, away from the obstacle.
        let v = surface.obstacle_repulsion(&s, Vec2::new(10.0, 10.0));
        assert!((v - Vec2::new(-0.4, 0.0)).length() < 1e-5, "{v}");
    }

    #[test]
    fn sonar_returns_repel_as_point_obstacles() {
        let p = params();
        let drv1 = DeviceProfile::load("drv1", &p).unwrap();
        let mut c = Controller::new(0, Task::Forage, CommLevel::None, 11, 0, &drv1, &p);
        let mut s = slice(Vec2::new(10.0, 10.0));
        s.n_sonar = 24;
        s.sonar_max_range = 20.0;
        s.sonar = [20.0; 24];
        s.sonar[0] = 1.5; // a surface 1.5 ft away along +x, inside the 2 ft clearance
        let v = Vec2::from(c.tick(&s, &[]).command.velocity);
        assert!(v.x < -1.9, "{v}");
        // A return 6 ft away: R is the 2 ft clearance, so the sphere is 5 ft
        // from the return's point, or 2 + 5 = 7 ft measured from its surface.
        s.sonar[0] = 6.0;
        assert_eq!(c.obstacle_repulsion(&s, Vec2::new(10.0, 10.0)), Vec2::ZERO);
        let mut surface = p.clone();
        surface.schema.obstacle_sphere_from.value = "surface".into();
        let c = Controller::new(0, Task::Forage, CommLevel::None, 11, 0, &drv1, &surface);
        assert!(c.obstacle_repulsion(&s, Vec2::new(10.0, 10.0)).x < -0.1);
    }
}
