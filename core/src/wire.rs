//! The fixed-size payloads of the hot path.
//!
//! Every payload is `#[repr(C)]` and `Copy`, with capacities bounded by the
//! constants below, so that it can be written in place into shared memory and
//! read there without serialization. The in-process runner passes exactly the
//! same structs, so both transports give the controller identical bytes.
//! Vectors are `[f32; 2]` here and `glam::Vec2` inside the cores.
//!
//! Field order is the protocol: a change to any payload (or to the set of
//! services) bumps [`PROTOCOL_VERSION`]. Every service carries the version as an attribute
//! and every payload's iceoryx2 type name carries it too, so processes of
//! different versions refuse to talk instead of misreading each other.

use iceoryx2::prelude::ZeroCopySend;

/// Bumped on every change to a payload's layout or meaning, or to the
/// services processes talk over (8: a [`FleetEvent`] says who asked for a
/// fault, [`FleetEvent::source`], and a robot's fault carries the
/// incarnation of its agent, [`crate::fault::Fault`]; 7: the arena publishes which process is
/// whose agent, [`AgentRoster`], and names foreign samples,
/// [`EventKind::Foreign`]; 6: the depth images of a profile with a depth
/// camera, [`DepthImage`], and an agent's `Hello` says whether it counts
/// its commands in the fleet's step count, [`crate::wake`]).
pub const PROTOCOL_VERSION: u32 = 8;

/// Most robots in one fleet.
pub const MAX_ROBOTS: usize = 128;
/// Most obstacles in one world; a perception slice can carry all of them.
pub const MAX_OBSTACLES: usize = 256;
/// Most attractors in one world (work levels use 1-7).
pub const MAX_ATTRACTORS: usize = 16;
/// Rays of the sonar ring (the Denning robots' 24 ultrasonic sensors).
pub const SONAR_RAYS: usize = 24;
/// The graze window reaches this many cells from the robot's cell in each
/// direction: 40 cells of 0.5 ft cover the 20 ft sensor range.
pub const GRAZE_WINDOW_RADIUS: usize = 40;
/// Rows (and columns) of the graze window.
pub const GRAZE_WINDOW: usize = 2 * GRAZE_WINDOW_RADIUS + 1;
/// Widest graze grid a world may have (cells per side).
pub const GRAZE_GRID_MAX: usize = 128;
/// Longest communication delay, in steps.
pub const MAX_COMM_DELAY: u32 = 32;

/// Marks "no attractor" in `i32` attractor fields.
pub const NONE: i32 = -1;

/// A byte on the wire that names no value of the enum it is read as (a
/// payload from a peer of another version, or garbage).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a {what}")]
pub struct UnknownWireValue {
    pub what: &'static str,
    pub value: u8,
}

/// A `#[repr(u8)]` enum carried in a `u8` field of a payload: the enum,
/// `ALL` (its values in wire order), and `TryFrom<u8>`, the one way a read
/// byte becomes a value. The payloads keep their `u8` fields (the layout is
/// the protocol); the conversion happens where a field is read.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[repr(u8)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value, )+
        }

        impl $name {
            /// Every value, in wire order.
            pub const ALL: [$name; [$(stringify!($variant)),+].len()] = [$($name::$variant),+];

            /// The value of a wire byte, if it names one.
            pub fn from_u8(v: u8) -> Option<$name> {
                $name::try_from(v).ok()
            }
        }

        impl TryFrom<u8> for $name {
            type Error = UnknownWireValue;
            fn try_from(value: u8) -> Result<$name, UnknownWireValue> {
                match value {
                    $( $value => Ok($name::$variant), )+
                    _ => Err(UnknownWireValue { what: stringify!($name), value }),
                }
            }
        }
    };
}

pub(crate) use wire_enum;

wire_enum! {
    /// A robot's behavioural state, as reported in its command. The paper's
    /// `acquire` covers [`RobotState::Acquire`], [`RobotState::Follow`] and
    /// [`RobotState::SeekGoal`]; fleet reports which of the three it is.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum RobotState {
        /// Searching: high-gain noise, no goal.
        Wander = 0,
        /// Heading for work it perceives itself (an attractor or ungrazed cell).
        Acquire = 1,
        /// State communication: following a busy robot it heard.
        Follow = 2,
        /// Goal communication: heading for a goal it heard.
        SeekGoal = 3,
        /// Forage: attached, carrying home.
        Deliver = 4,
        /// Consume: attached, eating.
        Consume = 5,
        /// Graze: marking the cells it passes.
        Graze = 6,
        /// The robot's agent died: it stands still and is perceived as a robot.
        Failed = 7,
    }
}

impl RobotState {
    pub fn name(self) -> &'static str {
        match self {
            RobotState::Wander => "wander",
            RobotState::Acquire => "acquire",
            RobotState::Follow => "follow",
            RobotState::SeekGoal => "seek_goal",
            RobotState::Deliver => "deliver",
            RobotState::Consume => "consume",
            RobotState::Graze => "graze",
            RobotState::Failed => "failed",
        }
    }

    /// Has the robot found work (the state-communication bit)?
    pub fn is_busy(self) -> bool {
        matches!(self, RobotState::Acquire | RobotState::Deliver | RobotState::Consume | RobotState::Graze)
    }
}

/// An obstacle as perceived: centre and radius.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("fleet.ObstacleSeen.v2")]
pub struct ObstacleSeen {
    pub centre: [f32; 2],
    pub radius: f32,
}

/// An active attractor as perceived.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("fleet.AttractorSeen.v2")]
pub struct AttractorSeen {
    pub id: i32,
    pub position: [f32; 2],
    pub mass: f32,
    /// 1 if at least one robot is attached to it.
    pub carried: u32,
}

/// Another robot as perceived: id and position, never its state.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("fleet.RobotSeen.v2")]
pub struct RobotSeen {
    pub id: u32,
    pub position: [f32; 2],
}

/// One robot's perception slice for one step: what it is told, nothing more.
///
/// Only the first `n_*` entries of each array are meaningful. The graze
/// window holds, for the cells within the attractor range of the robot, a 1
/// bit where a cell is grazable and not yet grazed; bit `c` of row `r`
/// (`graze[r][c / 64] >> (c % 64)`) is the cell `graze_origin + (c, r)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet.Perception.v5")]
pub struct Perception {
    /// Monotonic clock (ns) when the arena published this slice; 0 unless
    /// latency profiling is on.
    pub t_published: u64,
    /// The step this slice is for (the first step is 1).
    pub step: u32,
    pub robot: u32,
    pub position: [f32; 2],
    /// Unit direction of the robot's last non-zero move.
    pub heading: [f32; 2],
    pub home: [f32; 2],
    /// The attractor this robot is attached to, or [`NONE`].
    pub attached: i32,
    pub n_obstacles: u32,
    pub n_attractors: u32,
    pub n_robots: u32,
    /// [`SONAR_RAYS`] for a sonar ring, else 0.
    pub n_sonar: u32,
    /// [`GRAZE_WINDOW`] when the task is Graze, else 0.
    pub n_graze_rows: u32,
    /// Grid cell of the window's first bit.
    pub graze_origin: [i32; 2],
    /// Side of a graze cell, in feet.
    pub graze_cell: f32,
    /// The radio's drop rate in force this step, in `[0, 1]`: the simulated
    /// channel's, which the agent's receiving applies (a run's
    /// `--drop-rate` and schedule, or a rate set from the live view), not
    /// something the controller perceives.
    pub radio_drop_rate: f32,
    /// The radio's range in force this step, in feet (likewise).
    pub radio_range: f32,
    pub obstacles: [ObstacleSeen; MAX_OBSTACLES],
    pub attractors: [AttractorSeen; MAX_ATTRACTORS],
    pub robots: [RobotSeen; MAX_ROBOTS],
    /// Range to the nearest surface along ray `k` (angle `k * 15` degrees in
    /// the world frame), or the sonar's maximum range when nothing is hit.
    pub sonar: [f32; SONAR_RAYS],
    pub sonar_max_range: f32,
    pub graze: [[u64; 2]; GRAZE_WINDOW],
}

impl Perception {
    /// An empty slice (all counts zero).
    pub const EMPTY: Perception = Perception {
        t_published: 0,
        step: 0,
        robot: 0,
        position: [0.0; 2],
        heading: [1.0, 0.0],
        home: [0.0; 2],
        attached: NONE,
        n_obstacles: 0,
        n_attractors: 0,
        n_robots: 0,
        n_sonar: 0,
        n_graze_rows: 0,
        graze_origin: [0; 2],
        graze_cell: 0.0,
        radio_drop_rate: 0.0,
        radio_range: 0.0,
        obstacles: [ObstacleSeen { centre: [0.0; 2], radius: 0.0 }; MAX_OBSTACLES],
        attractors: [AttractorSeen { id: NONE, position: [0.0; 2], mass: 0.0, carried: 0 }; MAX_ATTRACTORS],
        robots: [RobotSeen { id: 0, position: [0.0; 2] }; MAX_ROBOTS],
        sonar: [0.0; SONAR_RAYS],
        sonar_max_range: 0.0,
        graze: [[0; 2]; GRAZE_WINDOW],
    };

    pub fn obstacles(&self) -> &[ObstacleSeen] {
        &self.obstacles[..self.n_obstacles as usize]
    }
    pub fn attractors(&self) -> &[AttractorSeen] {
        &self.attractors[..self.n_attractors as usize]
    }
    pub fn robots(&self) -> &[RobotSeen] {
        &self.robots[..self.n_robots as usize]
    }
    pub fn sonar(&self) -> &[f32] {
        &self.sonar[..self.n_sonar as usize]
    }

    /// Is window cell `(col, row)` ungrazed (and seen)?
    #[inline]
    pub fn graze_bit(&self, col: usize, row: usize) -> bool {
        row < self.n_graze_rows as usize && col < GRAZE_WINDOW && (self.graze[row][col / 64] >> (col % 64)) & 1 == 1
    }
}

/// A robot's motor command for one step.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("fleet.Command.v2")]
pub struct Command {
    /// Latency timestamps (monotonic ns), 0 unless profiling is on: the
    /// slice's publication (echoed), its receipt by the agent, the
    /// controller's end, and this command's publication.
    pub t_published: u64,
    pub t_received: u64,
    pub t_computed: u64,
    pub t_sent: u64,
    pub step: u32,
    pub robot: u32,
    /// Commanded velocity in ft/step; its length is at most the profile's
    /// maximum velocity.
    pub velocity: [f32; 2],
    /// The controller's [`RobotState`] during this step.
    pub state: u8,
    /// 1 if the agent published a radio message for this step (published
    /// before the command), so that a recorder can tell a lost message
    /// from one never sent.
    pub radio: u8,
    pub _pad: [u8; 2],
    /// The attractor the robot is acquiring (it attaches on reaching it), or
    /// [`NONE`].
    pub target: i32,
}

impl Command {
    /// A robot standing still in wander.
    pub const IDLE: Command = Command {
        t_published: 0,
        t_received: 0,
        t_computed: 0,
        t_sent: 0,
        step: 0,
        robot: 0,
        velocity: [0.0; 2],
        state: RobotState::Wander as u8,
        radio: 0,
        _pad: [0; 2],
        target: NONE,
    };

    /// The state the command reports: one no agent may report
    /// ([`RobotState::Failed`], the arena's own, or a byte naming no
    /// state) reads as wander.
    pub fn state(&self) -> RobotState {
        match RobotState::from_u8(self.state) {
            Some(RobotState::Failed) | None => RobotState::Wander,
            Some(s) => s,
        }
    }
}

/// One robot's radio message for one step (model.md section 5).
///
/// State communication sets `busy`; goal communication sets `has_goal` and
/// `goal`. Both carry the sender's position.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet.RadioMsg.v2")]
pub struct RadioMsg {
    /// The step the message was published in; it is read at `step + 1 + delay`.
    pub step: u32,
    pub sender: u32,
    pub position: [f32; 2],
    pub goal: [f32; 2],
    /// 1 if the sender has found work (state communication).
    pub busy: u8,
    /// 1 if `goal` holds the position of the sender's work (goal communication).
    pub has_goal: u8,
    pub _pad: [u8; 2],
}

/// One robot's ground truth in the world state.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet.RobotTruth.v2")]
pub struct RobotTruth {
    pub position: [f32; 2],
    pub heading: [f32; 2],
    /// A [`RobotState`].
    pub state: u8,
    pub failed: u8,
    pub _pad: [u8; 2],
    pub attached: i32,
}

/// One attractor's ground truth in the world state.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("fleet.AttractorTruth.v2")]
pub struct AttractorTruth {
    pub position: [f32; 2],
    pub mass: f32,
    pub active: u8,
    pub _pad: [u8; 3],
    pub carriers: u32,
}

/// The whole world after a step, for the monitor and the launcher.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet.WorldState.v2")]
pub struct WorldState {
    pub digest: u64,
    /// Steps applied so far (0: the initial state).
    pub step: u32,
    pub n_robots: u32,
    pub n_attractors: u32,
    pub completed: u8,
    pub _pad: [u8; 3],
    /// Attractors delivered or consumed so far.
    pub removed: u32,
    pub grazed: u32,
    pub grazable: u32,
    pub robots: [RobotTruth; MAX_ROBOTS],
    pub attractors: [AttractorTruth; MAX_ATTRACTORS],
}

impl WorldState {
    pub const EMPTY: WorldState = WorldState {
        digest: 0,
        step: 0,
        n_robots: 0,
        n_attractors: 0,
        completed: 0,
        _pad: [0; 3],
        removed: 0,
        grazed: 0,
        grazable: 0,
        robots: [RobotTruth {
            position: [0.0; 2],
            heading: [0.0; 2],
            state: 0,
            failed: 0,
            _pad: [0; 2],
            attached: NONE,
        }; MAX_ROBOTS],
        attractors: [AttractorTruth { position: [0.0; 2], mass: 0.0, active: 0, _pad: [0; 3], carriers: 0 };
            MAX_ATTRACTORS],
    };
}

wire_enum! {
    /// What a [`FleetEvent`] reports.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum EventKind {
        /// The arena has every agent and starts stepping.
        Started = 0,
        /// An agent announced itself (`value`: its incarnation).
        AgentReady = 1,
        /// The arena asks the launcher to kill `robot`'s agent now (a planned
        /// fault, or one asked from the live view: `source`; `value`: the
        /// incarnation killed; `step`: the kill's planned step, 0 for start-up).
        KillRequest = 2,
        /// `robot` is marked failed from `step` on (`reason`: a [`FailReason`];
        /// `value`: its agent's incarnation).
        RobotFailed = 3,
        /// `robot` rejoined in wander at `step` (`value`: the incarnation).
        RobotRejoined = 4,
        /// `robot` missed the step's deadline (`value`: missed deadlines so far).
        DeadlineMissed = 5,
        /// Real-time mode: `robot`'s command for `step` came after the step was applied.
        LateCommand = 6,
        /// The run is over (`value`: 1 completed, 0 timed out).
        Finished = 7,
        /// The run was stopped before its end (Ctrl-C).
        Stopped = 8,
        /// The monitor died or stopped answering; the run goes on unrecorded.
        MonitorLost = 9,
        /// The arena asks the launcher to start `robot`'s next agent (a
        /// restart asked from the live view); it rejoins once announced
        /// (`value`: the incarnation that is down).
        RestartRequest = 10,
        /// From `step` on the radio drops messages at rate `value` (the
        /// `f32` bits), as asked from the live view.
        DropRateSet = 11,
        /// From `step` on the radio's range is `value` (the `f32` bits) feet,
        /// as asked from the live view.
        RangeSet = 12,
        /// The run is paused before `step` (asked from the live view).
        Paused = 13,
        /// The run resumes with `step`.
        Resumed = 14,
        /// A sample in `robot`'s name came from a process that is not the
        /// agent the launcher started for it (`value`: that process's pid;
        /// `reason`: a [`Port`]); it and every later one of that publisher
        /// are dropped. Said once per publisher.
        Foreign = 15,
        /// `robot`'s agent was restarted `value` times, the most
        /// `--max-restarts` allows: it stays down.
        RestartsSpent = 16,
    }
}

wire_enum! {
    /// Where a [`EventKind::Foreign`] sample came in.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Port {
        Command = 0,
        Hello = 1,
        Radio = 2,
    }
}

impl Port {
    pub fn name(self) -> &'static str {
        match self {
            Port::Command => "command",
            Port::Hello => "hello",
            Port::Radio => "radio message",
        }
    }
}

wire_enum! {
    /// Why a robot was marked failed.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum FailReason {
        /// Killed by the launcher as planned (`--kill`, `--kill-random`).
        Killed = 0,
        /// Its agent process died (iceoryx2 reports its node dead, or it exited).
        Died = 1,
        /// Its agent stayed alive but answered no step for the hang limit.
        Hung = 2,
        /// Its agent never announced itself during start-up.
        NeverStarted = 3,
    }
}

impl FailReason {
    pub fn name(self) -> &'static str {
        match self {
            FailReason::Killed => "killed",
            FailReason::Died => "died",
            FailReason::Hung => "hung",
            FailReason::NeverStarted => "never_started",
        }
    }
}

/// A lifecycle or fault event, published by the arena. A fault's event is
/// the wire form of a [`crate::fault::Fault`], which reads it back whole.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("fleet.FleetEvent.v3")]
pub struct FleetEvent {
    /// Wall clock (ns since the Unix epoch) when it happened.
    pub wall_ns: u64,
    pub step: u32,
    pub robot: u32,
    pub value: u32,
    /// An [`EventKind`].
    pub kind: u8,
    /// A [`FailReason`] for [`EventKind::RobotFailed`].
    pub reason: u8,
    /// Who asked for a fault: a [`crate::fault::Source`] (0, planned, for
    /// the events that are no fault).
    pub source: u8,
    pub _pad: u8,
}

impl FleetEvent {
    /// An event of `kind` at `step` (no wall clock: set `wall_ns` where one is read).
    pub fn new(kind: EventKind, step: u32, robot: usize, value: u32, reason: u8) -> FleetEvent {
        FleetEvent { wall_ns: 0, step, robot: robot as u32, value, kind: kind as u8, reason, source: 0, _pad: 0 }
    }
}

wire_enum! {
    /// What the launcher tells the arena.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum ControlKind {
        /// The agent of `robot` was killed as the arena asked (its process is gone).
        Killed = 0,
        /// The agent process of `robot` exited on its own.
        AgentExited = 1,
        /// Stop the run now (Ctrl-C).
        Stop = 2,
        /// The monitor process exited: stop waiting for it.
        MonitorExited = 3,
        /// From the live view (the monitor): kill `robot` at the next step.
        Kill = 4,
        /// From the live view: start `robot`'s next agent (it is down).
        Restart = 5,
        /// From the live view: the drop rate is `value` from the next step.
        SetDropRate = 6,
        /// From the live view: the radio's range is `value` feet from the next step.
        SetRange = 7,
        /// From the live view: step no further until resumed.
        Pause = 8,
        /// From the live view: step on.
        Resume = 9,
        /// The launcher started `robot`'s agent in incarnation `step`, as
        /// process `value` (its `u32` bits; [`Control::pid`]), leader of a
        /// session of its own: only that session speaks for the robot.
        AgentStarted = 10,
        /// The launcher starts no more agents for `robot` (`--max-restarts`).
        NoRestart = 11,
    }
}

/// A message to the arena: from the launcher, or from the live view.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("fleet.Control.v5")]
pub struct Control {
    pub robot: u32,
    pub step: u32,
    /// The rate or range of [`ControlKind::SetDropRate`] and
    /// [`ControlKind::SetRange`].
    pub value: f32,
    /// A [`ControlKind`].
    pub kind: u8,
    pub _pad: [u8; 3],
}

impl Control {
    /// A control of `kind` about `robot`.
    pub fn new(kind: ControlKind, robot: usize, step: u32, value: f32) -> Control {
        Control { robot: robot as u32, step, value, kind: kind as u8, _pad: [0; 3] }
    }

    /// [`ControlKind::AgentStarted`]: robot `robot`'s agent of
    /// `incarnation` is process `pid`.
    pub fn agent_started(robot: usize, incarnation: u32, pid: u32) -> Control {
        Control::new(ControlKind::AgentStarted, robot, incarnation, f32::from_bits(pid))
    }

    /// The pid of an [`ControlKind::AgentStarted`].
    pub fn pid(&self) -> u32 {
        self.value.to_bits()
    }
}

/// Which process speaks for each robot ([`crate::identity`]), published by
/// the arena whenever the launcher starts an agent (history 1: a new
/// subscriber gets the latest): robot `i`'s agent is the session of
/// process `session[i]` (0: none yet), in `incarnation[i]`. The agents
/// drop radio messages from any other process in a robot's name.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("fleet.AgentRoster.v1")]
pub struct AgentRoster {
    pub n_robots: u32,
    pub _pad: u32,
    pub session: [u32; MAX_ROBOTS],
    pub incarnation: [u32; MAX_ROBOTS],
}

impl AgentRoster {
    pub const EMPTY: AgentRoster =
        AgentRoster { n_robots: 0, _pad: 0, session: [0; MAX_ROBOTS], incarnation: [0; MAX_ROBOTS] };
}

/// An agent announcing itself to the arena.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("fleet.Hello.v3")]
pub struct Hello {
    pub robot: u32,
    /// 0 for the first agent of a robot, then 1, 2, ... for restarts.
    pub incarnation: u32,
    pub pid: u32,
    pub protocol: u32,
    /// [`Hello::COUNTS`], or 0.
    pub flags: u32,
}

impl Hello {
    /// In [`Hello::flags`]: this agent counts its commands in the fleet's
    /// step count and notifies the arena only for the last command of a
    /// step ([`crate::wake`]). Without it, it notifies after every command.
    pub const COUNTS: u32 = 1;

    /// Does this agent count its commands?
    pub fn counts(&self) -> bool {
        self.flags & Hello::COUNTS != 0
    }
}

/// One robot's timestamps in one step (monotonic ns; all 0 when the robot
/// did not answer in the step): the slice's publication by the arena, its
/// receipt by the agent, the controller's end, the command's publication,
/// and its receipt by the arena.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("fleet.RobotStamps.v3")]
pub struct RobotStamps {
    pub t_published: u64,
    pub t_received: u64,
    pub t_computed: u64,
    pub t_sent: u64,
    pub t_arrived: u64,
}

/// A step's latency samples, published by the arena (when profiling)
/// after the step is applied and before its world state.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet.StepLatency.v3")]
pub struct StepLatency {
    pub step: u32,
    pub n_robots: u32,
    /// The arena starts publishing the step's slices.
    pub t_begin: u64,
    /// The arena has applied the step.
    pub t_applied: u64,
    pub robots: [RobotStamps; MAX_ROBOTS],
}

impl StepLatency {
    pub const EMPTY: StepLatency = StepLatency {
        step: 0,
        n_robots: 0,
        t_begin: 0,
        t_applied: 0,
        robots: [RobotStamps { t_published: 0, t_received: 0, t_computed: 0, t_sent: 0, t_arrived: 0 }; MAX_ROBOTS],
    };
}

/// The monitor's progress, for the arena (history 1: the latest counts).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("fleet.MonitorStatus.v2")]
pub struct MonitorStatus {
    /// The last step whose world state and every message before it are
    /// recorded; [`MonitorStatus::NOTHING`] before the initial state.
    pub recorded: u32,
    /// Messages found missing so far.
    pub gaps: u32,
    /// 1 once every subscription is open.
    pub ready: u8,
    pub _pad: [u8; 3],
}

impl MonitorStatus {
    pub const NOTHING: u32 = u32::MAX;
}

/// Columns of a depth image.
pub const DEPTH_WIDTH: usize = 64;
/// Rows of a depth image.
pub const DEPTH_HEIGHT: usize = 64;

/// A depth image of the world from a robot's pose (a profile with
/// `depth_camera = true`), published by the arena beside the robot's slice
/// of the same step. `depth[row][col]` is the distance in feet, along the
/// floor, to the first surface seen through that pixel (row 0 at the top,
/// column 0 at the left), or 0 where the camera sees nothing within its
/// range. `checksum` is [`DepthImage::checksum_of`] the pixels, so that a
/// reader can tell the image arrived whole.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet.DepthImage.v1")]
pub struct DepthImage {
    /// The step of the slice it goes with.
    pub step: u32,
    pub robot: u32,
    pub checksum: u64,
    pub depth: [[f32; DEPTH_WIDTH]; DEPTH_HEIGHT],
}

impl DepthImage {
    pub const EMPTY: DepthImage =
        DepthImage { step: 0, robot: 0, checksum: 0, depth: [[0.0; DEPTH_WIDTH]; DEPTH_HEIGHT] };

    /// FNV-1a over the pixels' bits, row by row: every pixel is read, and
    /// a changed or moved pixel changes it.
    pub fn checksum_of(depth: &[[f32; DEPTH_WIDTH]; DEPTH_HEIGHT]) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for v in depth.as_flattened() {
            h = (h ^ v.to_bits() as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        h
    }

    /// Whether the pixels match the checksum.
    pub fn intact(&self) -> bool {
        DepthImage::checksum_of(&self.depth) == self.checksum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_pixel_changes_the_checksum() {
        let mut d = Box::new(DepthImage::EMPTY);
        d.depth[3][5] = 2.5;
        d.checksum = DepthImage::checksum_of(&d.depth);
        assert!(d.intact());
        d.depth[3][5] = 2.25;
        assert!(!d.intact());
        (d.depth[3][5], d.depth[5][3]) = (0.0, 2.5);
        assert!(!d.intact(), "a moved pixel is seen");
        assert_eq!(std::mem::size_of::<DepthImage>(), 16 + 4 * DEPTH_WIDTH * DEPTH_HEIGHT);
    }

    #[test]
    fn states_round_trip() {
        for s in RobotState::ALL {
            assert_eq!(RobotState::from_u8(s as u8), Some(s));
        }
        assert_eq!(RobotState::from_u8(200), None);
        assert_eq!(RobotState::try_from(8), Err(UnknownWireValue { what: "RobotState", value: 8 }));
        assert!(!RobotState::Follow.is_busy() && !RobotState::SeekGoal.is_busy());
        let reported = |state: u8| Command { state, ..Command::IDLE }.state();
        assert_eq!((reported(RobotState::Failed as u8), reported(200)), (RobotState::Wander, RobotState::Wander));
        assert_eq!(reported(RobotState::Graze as u8), RobotState::Graze);
        assert!(RobotState::Acquire.is_busy() && RobotState::Graze.is_busy());
    }

    #[test]
    fn wire_enums_round_trip() {
        fn check<E: Copy + PartialEq + std::fmt::Debug + TryFrom<u8>>(all: &[E], byte: impl Fn(E) -> u8) {
            for (i, &v) in all.iter().enumerate() {
                assert_eq!(byte(v) as usize, i, "{v:?}: values are dense, in wire order");
                assert!(E::try_from(byte(v)).is_ok_and(|w| w == v), "{v:?}");
            }
            assert!(E::try_from(all.len() as u8).is_err());
        }
        check(&EventKind::ALL, |v| v as u8);
        check(&FailReason::ALL, |v| v as u8);
        check(&ControlKind::ALL, |v| v as u8);
        check(&Port::ALL, |v| v as u8);
        assert_eq!(ControlKind::try_from(12).unwrap_err().to_string(), "12 is not a ControlKind");
        assert_eq!(Control::agent_started(3, 2, 4_000_123).pid(), 4_000_123, "a pid survives the f32 field");
    }

    #[test]
    fn payload_sizes_are_fixed() {
        // The layout is the protocol: these sizes change only with PROTOCOL_VERSION.
        assert_eq!(std::mem::size_of::<Command>(), 56);
        assert_eq!(std::mem::size_of::<RadioMsg>(), 28);
        assert_eq!(std::mem::size_of::<Hello>(), 20);
        assert_eq!(std::mem::size_of::<FleetEvent>(), 24);
        assert_eq!(std::mem::size_of::<AgentRoster>(), 8 + 8 * MAX_ROBOTS);
        assert!(std::mem::size_of::<Perception>() < 8 * 1024);
    }
}
