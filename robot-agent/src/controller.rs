//! The reactive controller of one robot: the task state machines of
//! model.md section 4, the communication levels of section 5, and the motor
//! schemas they switch on and off.
//!
//! [`Controller::tick`] maps one perception slice and the messages the robot
//! heard (those published the step before, already filtered by
//! [`crate::radio`]) to this step's motor command and radio message. It reads
//! no clock and no environment; its only randomness is the noise generator it
//! owns, seeded from the run's seed, the run index and the robot's id.

use crate::control::{Control, Device, MAX_TRANSITIONS, Output, broadcast, capped};
use crate::schemas::{Noise, move_to_goal, probe};
use crate::senses::Senses;
use fleet_core::config::{CommLevel, Task};
use fleet_core::params::Params;
use fleet_core::profile::DeviceProfile;
use fleet_core::seed::robot_noise;
use fleet_core::wire::{NONE, Perception, RadioMsg, RobotState};
use glam::Vec2;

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

/// The schema gains and task values the controller uses besides its
/// [`Device`]'s, read once from the parameter set.
#[derive(Clone, Copy, Debug)]
struct Gains {
    obstacle_gain: f32,
    obstacle_sphere: f32,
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
    graze_enter: f32,
    graze_exit: f32,
    /// The state bit published while following (`task.follower_state_bit`).
    follower_bit: u8,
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
    device: Device,
    gains: Gains,
    noise: Noise,
    mode: Mode,
}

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
            obstacle_gain: s.obstacle_gain.value,
            obstacle_sphere: s.obstacle_sphere.value,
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
            graze_enter: t.graze_enter_distance.value,
            graze_exit: t.graze_exit_radius.value,
            follower_bit: t.follower_state_bit.value as u8,
        };
        Controller {
            id,
            task,
            comm,
            device: Device::new(profile, params),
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
        let senses = Senses::new(p, inbox);
        for _ in 0..MAX_TRANSITIONS {
            let next = self.next_mode(&senses);
            if next == self.mode {
                break;
            }
            self.mode = next;
        }
        let velocity = self.velocity(&senses);
        let state = self.mode.state();
        let target = if let Mode::AcquireAttractor(k) = self.mode { k } else { NONE };
        Output::new(p, self.id, velocity, state, target, self.message(&senses, state))
    }

    /// The work this robot perceives itself, nearest first: an attractor
    /// (Forage, Consume) or an ungrazed area (Graze).
    fn perceived_work(&self, s: &Senses) -> Option<Mode> {
        match self.task {
            Task::Graze => s.nearest_area(&self.device).map(Mode::AcquireArea),
            Task::Forage | Task::Consume => s.nearest_attractor().map(Mode::AcquireAttractor),
        }
    }

    /// One pass of the transition rules from the current mode.
    fn next_mode(&self, s: &Senses) -> Mode {
        let (g, d) = (&self.gains, &self.device);
        if s.p.attached != NONE {
            return match self.task {
                Task::Consume => Mode::Consume,
                _ => Mode::Deliver,
            };
        }
        match self.mode {
            Mode::Deliver | Mode::Consume => Mode::Wander,
            Mode::Wander => self.perceived_work(s).or_else(|| self.heard_work(s)).unwrap_or(Mode::Wander),
            Mode::Follow { leader, .. } => {
                self.perceived_work(s).unwrap_or_else(|| s.track_leader(Some(leader)).map_or(Mode::Wander, follow))
            }
            Mode::SeekGoal { sender, goal } => self.perceived_work(s).unwrap_or_else(|| {
                let goal = s.track_goal(sender, goal);
                if s.pos.distance(goal) <= d.arrival { Mode::Wander } else { Mode::SeekGoal { sender, goal } }
            }),
            Mode::AcquireAttractor(k) => s.track_attractor(Some(k)).map_or(Mode::Wander, Mode::AcquireAttractor),
            Mode::AcquireArea(area) => match s.track_area(Some(area), d) {
                Some(c) if s.pos.distance(c) <= g.graze_enter => Mode::Graze,
                Some(c) => Mode::AcquireArea(c),
                None => Mode::Wander,
            },
            Mode::Graze => {
                let Some(view) = &s.graze else { return Mode::Wander };
                if s.ahead(d) || view.any_within(s.pos, g.graze_exit) { Mode::Graze } else { Mode::Wander }
            }
        }
    }

    /// What a wandering robot makes of what it heard.
    fn heard_work(&self, s: &Senses) -> Option<Mode> {
        match self.comm {
            CommLevel::None => None,
            CommLevel::State => s.nearest_busy().map(follow),
            CommLevel::Goal => s.nearest_goal(&self.device).map(|(sender, goal)| Mode::SeekGoal { sender, goal }),
        }
    }

    /// The summed, capped schema vector times the maximum velocity.
    fn velocity(&mut self, s: &Senses) -> Vec2 {
        let (g, d) = (self.gains, self.device);
        let (p, pos) = (s.p, s.pos);
        let (goal, robot_gain, noise_gain, persistence, probing) = match self.mode {
            Mode::Consume => return Vec2::ZERO,
            Mode::Wander => (None, g.robot_wander, g.noise_wander, g.persist_wander, false),
            Mode::AcquireAttractor(k) => {
                (s.attractor_position(k), g.robot_acquire, g.noise_busy, g.persist_busy, false)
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
            sum += probe(Vec2::from(p.heading), g.probe, s.ahead(&d));
        }
        sum += self.obstacle_repulsion(p, pos);
        for r in p.robots() {
            sum += d.robot_repulsion(pos, r.position, g.robot_sphere, robot_gain);
        }
        capped(sum, d.max_velocity)
    }

    fn obstacle_repulsion(&self, p: &Perception, pos: Vec2) -> Vec2 {
        self.device.obstacle_repulsion(p, pos, self.gains.obstacle_sphere, self.gains.obstacle_gain)
    }

    /// This step's radio message, by communication level.
    fn message(&self, s: &Senses, state: RobotState) -> Option<RadioMsg> {
        let busy = || match self.mode {
            Mode::Follow { .. } => self.gains.follower_bit,
            _ => state.is_busy() as u8,
        };
        let goal = || match self.mode {
            Mode::AcquireAttractor(k) => s.attractor_position(k),
            Mode::Deliver | Mode::Consume => s.attractor_position(s.p.attached),
            Mode::AcquireArea(c) => Some(c),
            Mode::Graze => Some(s.pos),
            Mode::Wander | Mode::Follow { .. } | Mode::SeekGoal { .. } => None,
        };
        broadcast(self.comm, s.p, self.id, busy, goal)
    }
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
