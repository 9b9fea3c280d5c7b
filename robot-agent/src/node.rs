//! The robot-agent process: one robot's controller on the fleet's iceoryx2
//! services. This is the edge; the controller itself is
//! [`crate::controller`], unchanged, or any type that implements
//! [`Control`] ([`run_with`]): the loop is generic over it, so a controller
//! of one's own runs with the same wake-ups, radio model, latency stamps
//! and liveness checks as the built-in, and costs no dynamic dispatch.
//!
//! Each step: wake on the arena's tick (blocking on its listener, so no core
//! spins unless `--wait spin:US` asks for it), take this robot's perception slice, read
//! the radio messages of step `t - 1 - delay` through the same pure
//! [`crate::radio::receive`] the in-process runner uses, tick the controller,
//! publish the radio message, then the command, then count it in the
//! fleet's step count ([`fleet_core::wake`]): only the agent whose command
//! is the step's last notifies the arena, so the arena wakes once a step
//! (`--notify-every-command`, a benchmark's baseline, notifies after every
//! command instead, and says so in its `Hello`). When idle it checks, a few
//! times a second, that the arena is alive, and exits with a message when
//! it is not.
//!
//! At its first slice every other process of the fleet has its ports open
//! (the arena steps only once every agent has announced itself and the
//! monitor is ready), so the agent then connects its publishers to every
//! subscriber there is ([`AgentPorts::connect`]) before it answers, and
//! says so if one cannot be made (iceoryx2 0.10 would otherwise drop that
//! subscriber's samples for the whole run without a word; the wait for a
//! connection another process is still making is
//! [`fleet_core::channels::CREATION_TIMEOUT`]).
//!
//! An agent of one's own is a `main` that parses [`AgentArgs`] (the
//! launcher's `--fleet-id`, `--setup`, `--robot`, `--incarnation` and
//! `--latency`) and hands them, with a constructor of its controller, to
//! [`main_with_controller`]; `fleet run --agent-command` starts it in place
//! of the built-in agent. The loop needs a running fleet, so this is not run
//! here (`examples/forager.rs` is a whole one):
//!
//! ```no_run
//! use clap::Parser;
//! use fleet_agent::control::{Control, Output};
//! use fleet_agent::node::{AgentArgs, main_with_controller};
//! use fleet_core::wire::{Command, Perception, RadioMsg};
//!
//! /// Stands still, forever in wander.
//! struct Still(u32);
//!
//! impl Control for Still {
//!     fn tick(&mut self, p: &Perception, _inbox: &[RadioMsg]) -> Output {
//!         Output { command: Command { step: p.step, robot: self.0, ..Command::IDLE }, message: None }
//!     }
//! }
//!
//! #[derive(Parser)]
//! struct Cli {
//!     #[command(flatten)]
//!     args: AgentArgs,
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     main_with_controller(Cli::parse().args, |_setup, robot, _incarnation| Ok(Still(robot as u32)))
//! }
//! ```

use crate::brain::Brain;
use crate::control::Control;
use crate::radio::{RadioRing, Receiver, receive};
use anyhow::{Context, Result, bail};
use clap::Args;
use fleet_core::channels::{
    self, ChannelError, Ipc, Listener, Liveness, Notifier, Publisher, Role, SHUTDOWN_EVENT, Subscriber, WaitMode,
    event_id, spin_until,
};
use fleet_core::config::{Degradation, Setup};
use fleet_core::identity::{Roster, Verdict};
use fleet_core::latency::now_ns;
use fleet_core::wake::StepCount;
use fleet_core::wire::{
    AgentRoster, Command, Hello, MAX_COMM_DELAY, MAX_ROBOTS, PROTOCOL_VERSION, Perception, RadioMsg,
};
use iceoryx2::prelude::Node;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often an agent repeats its announcement until the arena answers.
const ANNOUNCE_INTERVAL: Duration = Duration::from_millis(20);

/// How a test agent misbehaves (the `--misbehave` test hook).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Misbehave {
    /// Abort the process when the slice of this step arrives.
    CrashAt(u32),
    /// Stop answering (but stay alive) from this step on.
    HangAt(u32),
    /// Work normally, but ignore the shutdown, SIGTERM and SIGINT, and the
    /// arena's death: only SIGKILL ends it.
    Stubborn,
    /// Open everything, then never announce itself: a start-up that does
    /// not end (only SIGKILL ends it).
    Silent,
    /// Work normally, but send no radio message (the baseline of
    /// [`Misbehave::PoisonRadio`]).
    MuteRadio,
    /// Work normally, but instead of its radio message send, every step,
    /// messages no radio may take: steps near `u32::MAX`, a step read long
    /// ago, senders that are no robot, positions and goals that are not
    /// numbers (issue 31's radio poison).
    PoisonRadio,
}

impl std::fmt::Display for Misbehave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Misbehave::CrashAt(s) => write!(f, "crash@{s}"),
            Misbehave::HangAt(s) => write!(f, "hang@{s}"),
            Misbehave::Stubborn => f.write_str("stubborn"),
            Misbehave::Silent => f.write_str("silent"),
            Misbehave::MuteRadio => f.write_str("mute-radio"),
            Misbehave::PoisonRadio => f.write_str("poison-radio"),
        }
    }
}

impl std::str::FromStr for Misbehave {
    type Err = String;
    /// `crash@STEP`, `hang@STEP`, `stubborn`, `silent`, `mute-radio` or
    /// `poison-radio`.
    fn from_str(s: &str) -> Result<Misbehave, String> {
        match s {
            "stubborn" => return Ok(Misbehave::Stubborn),
            "silent" => return Ok(Misbehave::Silent),
            "mute-radio" => return Ok(Misbehave::MuteRadio),
            "poison-radio" => return Ok(Misbehave::PoisonRadio),
            _ => {}
        }
        let (what, step) = s.split_once('@').ok_or_else(|| format!("'{s}' is not crash@STEP or hang@STEP"))?;
        let step = step.parse().map_err(|_| format!("'{step}' in '{s}' is not a step"))?;
        match what {
            "crash" => Ok(Misbehave::CrashAt(step)),
            "hang" => Ok(Misbehave::HangAt(step)),
            _ => Err(format!("'{what}' in '{s}' is neither crash nor hang")),
        }
    }
}

/// The options of one robot-agent process.
#[derive(Args, Debug, Clone)]
pub struct AgentArgs {
    /// The fleet to join.
    #[arg(long)]
    pub fleet_id: String,
    /// The run setup written by the launcher.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// Which robot this agent drives.
    #[arg(long)]
    pub robot: usize,
    /// 0 for the robot's first agent, then 1, 2, ... for restarts.
    #[arg(long, default_value_t = 0)]
    pub incarnation: u32,
    /// `event` (block on iceoryx2 events) or `spin:MICROS` (poll first).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
    /// How often an idle agent checks that the arena is alive, in ms.
    #[arg(long, default_value_t = 200)]
    pub liveness_ms: u64,
    /// How long to wait for the arena's first step, in seconds.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// Stamp every command with the monotonic clock (latency profiling).
    #[arg(long)]
    pub latency: bool,
    /// Test hook: a deliberately misbehaving agent (`crash@STEP`,
    /// `hang@STEP`, `stubborn`).
    #[arg(long, hide = true)]
    pub misbehave: Option<Misbehave>,
    /// Benchmark baseline: do not count commands in the fleet's step
    /// count; notify the arena after every command.
    #[arg(long, hide = true)]
    pub notify_every_command: bool,
}

/// One agent's ports on its fleet, opened with one error path.
struct AgentPorts {
    slices: Subscriber<Perception>,
    commands: Publisher<Command>,
    radio_out: Publisher<RadioMsg>,
    radio_in: Subscriber<RadioMsg>,
    /// Which process speaks for each robot, from the arena.
    roster: Subscriber<AgentRoster>,
    hello: Publisher<Hello>,
    tick: Listener,
    to_arena: Notifier,
    /// The fleet's step count, unless this agent notifies after every command.
    count: Option<StepCount>,
    /// Last: the ports go before their node.
    _node: Node<Ipc>,
}

impl AgentPorts {
    fn open(fleet: &str, robot: usize, counts: bool) -> Result<AgentPorts, ChannelError> {
        let node = channels::node(fleet, Role::Agent(robot))?;
        let slices = channels::subscriber(&channels::perception(&node, fleet, robot)?)?;
        let commands = channels::publisher(&channels::commands(&node, fleet)?)?;
        let radio = channels::radio(&node, fleet)?;
        let radio_out = channels::publisher(&radio)?;
        let radio_in = channels::subscriber(&radio)?;
        let roster = channels::subscriber(&channels::roster(&node, fleet)?)?;
        let hello = channels::publisher(&channels::hello(&node, fleet)?)?;
        let tick = channels::listener(&channels::tick(&node, fleet)?)?;
        let to_arena = channels::notifier(&channels::to_arena(&node, fleet)?)?;
        let count = counts.then(|| StepCount::open(fleet, false)).transpose()?;
        Ok(AgentPorts { slices, commands, radio_out, radio_in, roster, hello, tick, to_arena, count, _node: node })
    }

    /// Connect the publishers to every subscriber there is now, and say
    /// which could not be (iceoryx2 0.10 does not try again: a second
    /// `update_connections` finds nothing changed and succeeds).
    fn connect(&self, robot: usize) {
        use iceoryx2::port::update_connections::UpdateConnections;
        // The notifier too: a counting agent may first notify many steps
        // in, and connecting then would allocate in the step loop.
        let ports = [
            (&self.commands as &dyn UpdateConnections, "commands"),
            (&self.radio_out, "radio"),
            (&self.to_arena, "to-arena"),
        ];
        for (p, what) in ports {
            if let Err(e) = p.update_connections() {
                fleet_core::say!(
                    "robot-agent {robot}: its {what} publisher could not connect to every subscriber: {e:?}"
                );
            }
        }
    }

    /// Robot `robot`'s command of step `step` is out: count it, and wake
    /// the arena if it was the step's last, or is not counted.
    fn command_sent(&self, step: u32, robot: usize) -> Result<(), ChannelError> {
        match &self.count {
            Some(count) if !count.count(step).notify() => Ok(()),
            _ => self.notify_arena(robot),
        }
    }

    /// Announce `me` to the arena (it may not be subscribed yet: this is
    /// repeated until its first slice arrives).
    fn announce(&self, me: Hello) -> Result<(), ChannelError> {
        self.hello.send_copy(me).map_err(channels::failed("announce the robot to the arena"))?;
        self.notify_arena(me.robot as usize)
    }

    fn notify_arena(&self, robot: usize) -> Result<(), ChannelError> {
        self.to_arena.notify_with_custom_event_id(event_id(robot)).map_err(channels::failed("notify the arena"))?;
        Ok(())
    }
}

/// One agent while it runs: its controller, its ports, and what it keeps
/// track of between ticks.
struct Agent<C> {
    args: AgentArgs,
    setup: Setup,
    /// A depth camera's images (before the ports: it goes before their node).
    depth: Option<crate::depth::DepthIn>,
    ports: AgentPorts,
    controller: C,
    ring: RadioRing,
    inbox: Vec<RadioMsg>,
    /// Who speaks for each robot on the radio ([`Agent::hear_radio`]).
    senders: Senders,
    me: Hello,
    /// How often an idle agent asks after the arena.
    idle: Duration,
    next_check: Instant,
    /// Until the arena's first slice: when to announce again.
    next_announce: Option<Instant>,
    started: Instant,
    seen_arena: bool,
    /// A slice has come: the publishers have been connected.
    seen_slice: bool,
    last_step: u32,
    last_slice: Instant,
    /// A restarted agent hears nothing published before the step it rejoins in.
    since: Option<u32>,
    allocations: fleet_core::alloc::LoopCount,
}

/// What builds the built-in controller of a robot for [`run_with`]: the
/// compiled one, or the run's behaviour file (`--behaviour`).
pub fn builtin(setup: &Setup, robot: usize, incarnation: u32) -> Result<Brain> {
    Ok(Brain::for_robot(setup, robot, incarnation))
}

/// Run one agent with the built-in [`Brain`] until the arena says the
/// run is over (Ok), the arena dies (an error naming it), or the process is
/// interrupted (Ok).
pub fn run(args: AgentArgs) -> Result<()> {
    run_with(args, builtin)
}

/// [`run`] with a controller of one's own: `make` builds it from the run's
/// setup, the robot's index and its incarnation (0 first, then 1, 2, ...
/// for restarts), once, before any iceoryx2 port is opened (an error of
/// `make` ends the agent with its message, leaving nothing behind). Each
/// step the loop calls its [`Control::tick`] with the robot's slice and the
/// messages it heard, in place in shared memory, and sends what it returns.
///
/// A controller is a plain value, ticked here as the loop ticks it:
///
/// ```
/// use fleet_agent::control::{Control, Output};
/// use fleet_core::wire::{Command, Perception, RadioMsg, RobotState};
///
/// /// Heads straight for home, whatever is in the way.
/// struct Homing(u32);
///
/// impl Control for Homing {
///     fn tick(&mut self, p: &Perception, _inbox: &[RadioMsg]) -> Output {
///         let to_home = glam::Vec2::from(p.home) - glam::Vec2::from(p.position);
///         let command = Command {
///             step: p.step,
///             robot: self.0,
///             velocity: to_home.clamp_length_max(2.0).into(),
///             state: RobotState::Deliver as u8,
///             ..Command::IDLE
///         };
///         Output { command, message: None }
///     }
/// }
///
/// let mut slice = Box::new(Perception::EMPTY);
/// slice.step = 1;
/// slice.position = [10.0, 32.0];
/// slice.home = [32.0, 32.0];
/// let out = Homing(0).tick(&slice, &[]);
/// assert_eq!(out.command.velocity, [2.0, 0.0]);
/// assert_eq!(out.command.state(), RobotState::Deliver);
/// ```
///
/// (`fleet_agent::node::run_with(args, |_, robot, _| Ok(Homing(robot as
/// u32)))` would then run it as robot `args.robot` of a fleet.)
pub fn run_with<C: Control>(args: AgentArgs, make: impl FnOnce(&Setup, usize, u32) -> Result<C>) -> Result<()> {
    // First: SIGINT and SIGTERM end the loop, not the process.
    channels::handle_termination();
    let mut agent = Agent::new(args, make)?;
    if agent.args.misbehave == Some(Misbehave::Silent) {
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
    agent.ports.announce(agent.me)?;
    agent.started_now();
    // SIGINT or SIGTERM ends the agent (this call also installs their handlers).
    let _ = agent.ending();
    // Made before the loop: the loop's count ends with the report.
    let who = format!("robot-agent {}", agent.args.robot);
    while agent.turn()? {}
    agent.allocations.report(&who);
    if let Some(d) = &agent.depth {
        d.report();
    }
    Ok(())
}

impl<C: Control> Agent<C> {
    fn new(args: AgentArgs, make: impl FnOnce(&Setup, usize, u32) -> Result<C>) -> Result<Agent<C>> {
        let setup = Setup::from_file(&args.setup)?;
        let c = &setup.config;
        let robot = args.robot;
        if robot >= c.robots || robot >= MAX_ROBOTS {
            bail!("robot {robot} is not in this fleet of {} robots", c.robots);
        }
        let controller = make(&setup, robot, args.incarnation).context("cannot make the robot's controller")?;
        let ports = AgentPorts::open(&args.fleet_id, robot, !args.notify_every_command)?;
        let depth = crate::depth::DepthIn::open(&ports._node, &args.fleet_id, &setup, robot)?;
        let me = Hello {
            robot: robot as u32,
            incarnation: args.incarnation,
            pid: std::process::id(),
            protocol: PROTOCOL_VERSION,
            flags: if ports.count.is_some() { Hello::COUNTS } else { 0 },
        };
        let now = Instant::now();
        Ok(Agent {
            depth,
            ports,
            controller,
            ring: RadioRing::new(),
            inbox: Vec::with_capacity(MAX_ROBOTS),
            senders: Senders::new(c.robots, robot),
            me,
            idle: Duration::from_millis(args.liveness_ms.max(10)),
            next_check: now,
            next_announce: None,
            started: now,
            seen_arena: false,
            seen_slice: false,
            last_step: 0,
            last_slice: now,
            since: (args.incarnation == 0).then_some(0),
            allocations: fleet_core::alloc::LoopCount::from_env(),
            args,
            setup,
        })
    }

    /// The clocks of the loop start after the first announcement.
    fn started_now(&mut self) {
        let now = Instant::now();
        self.next_check = now + self.idle;
        self.next_announce = Some(now + ANNOUNCE_INTERVAL);
        self.started = now;
        self.last_slice = now;
    }

    fn stubborn(&self) -> bool {
        self.args.misbehave == Some(Misbehave::Stubborn)
    }

    /// Has SIGINT or SIGTERM asked this agent to end?
    fn ending(&self) -> bool {
        channels::termination_requested() && !self.stubborn()
    }

    /// One turn of the loop: wait for a tick (or the next check), answer
    /// every new slice, ask after the arena when idle. False: the agent ends.
    fn turn(&mut self) -> Result<bool> {
        let mut shutdown = false;
        let ready_early = match self.args.wait {
            WaitMode::SpinThenBlock(budget) => spin_until(budget, || self.ports.slices.has_samples().unwrap_or(false)),
            WaitMode::Event => false,
        };
        let on_tick = |id| shutdown |= id == event_id(SHUTDOWN_EVENT);
        // A slice found by spinning leaves its notification unread: while it
        // is, the arena's next ticks cost it no system call, and the one
        // blocking wait it shortens (after a spin that found nothing) only
        // loops once more. A shutdown comes without a slice, so it is
        // always read by a wait.
        if !ready_early {
            // A signal that ends this wait is seen here on the next turn.
            if self.ending() {
                return Ok(false);
            }
            let until = self.next_announce.map_or(self.next_check, |a| a.min(self.next_check));
            channels::wait_on(&self.ports.tick, until.saturating_duration_since(Instant::now()), on_tick)
                .context("waiting for the arena failed")?;
        }
        if shutdown && !self.stubborn() {
            return Ok(false);
        }
        let now = Instant::now();
        let check = now >= self.next_check;
        if check {
            self.next_check = now + self.idle;
        }
        if self.next_announce.is_some_and(|a| now >= a) {
            self.next_announce = Some(now + ANNOUNCE_INTERVAL);
            self.ports.announce(self.me)?;
        }
        // A slice is taken only from the arena: the roster says whose side it is on.
        if !self.senders.known {
            self.take_roster()?;
        }
        while let Some(sample) = self.ports.slices.receive().map_err(channels::failed("receive a slice"))? {
            let t_received = if self.args.latency { now_ns() } else { 0 };
            let p = sample.payload();
            if p.step <= self.last_step || !self.senders.arena_sent(sample.header().publisher_id()) {
                continue;
            }
            if !self.seen_slice {
                self.seen_slice = true;
                self.ports.connect(self.args.robot);
            }
            self.seen_arena = true;
            self.last_slice = now;
            self.next_announce = None;
            self.last_step = p.step;
            self.answer(p, t_received)?;
            self.allocations.step();
        }
        // Only an idle agent asks after the arena: listing nodes is not free,
        // and a fleet that steps is alive.
        if check && self.last_slice.elapsed() >= self.idle && !self.stubborn() {
            return self.check_arena();
        }
        Ok(true)
    }

    /// Answer slice `p` (received at `t_received`, when profiling): hear
    /// the radio, tick the controller, send its message and its command.
    fn answer(&mut self, p: &Perception, t_received: u64) -> Result<()> {
        match self.args.misbehave {
            Some(Misbehave::CrashAt(s)) if p.step >= s => std::process::abort(),
            Some(Misbehave::HangAt(s)) if p.step >= s => loop {
                std::thread::sleep(Duration::from_secs(3600));
            },
            _ => {}
        }
        if let Some(d) = self.depth.as_mut() {
            d.read(p.step)?;
        }
        let since = *self.since.get_or_insert(p.step);
        self.hear(p.step)?;
        let c = &self.setup.config;
        // The radio's conditions come with the slice: the arena's, which
        // the live view may change while the run goes on.
        let deg = Degradation { drop_rate: p.radio_drop_rate, range: p.radio_range, delay: c.degradation.delay };
        let rx = Receiver::of(&self.setup, self.args.robot, p.position, since);
        receive(c.seed, &deg, &rx, self.ring.readable(p.step, deg.delay), &mut self.inbox);
        let mut out = self.controller.tick(p, &self.inbox);
        let latency = self.args.latency;
        if latency {
            out.command.t_published = p.t_published;
            out.command.t_received = t_received;
            out.command.t_computed = now_ns();
        }
        match (out.message, self.args.misbehave) {
            // Its command says no message went out: none did.
            (_, Some(Misbehave::MuteRadio)) => out.command.radio = 0,
            (_, Some(Misbehave::PoisonRadio)) => {
                out.command.radio = 0;
                self.poison(p.step)?;
            }
            (Some(m), _) => {
                self.ports.radio_out.send_copy(m).map_err(channels::failed("send on the radio"))?;
            }
            (None, _) => {}
        }
        let cmd = self.ports.commands.loan_uninit().map_err(channels::failed("loan a command"))?;
        if latency {
            out.command.t_sent = now_ns();
        }
        cmd.write_payload(out.command).send().map_err(channels::failed("send the command"))?;
        // Counted for the slice's step, whatever step the controller wrote.
        self.ports.command_sent(p.step, self.args.robot)?;
        Ok(())
    }

    /// Take in what came over the radio before the slice of step `next`:
    /// only messages from the process that speaks for their `sender` (the
    /// arena's roster, [`fleet_core::identity`]; another's is dropped, and
    /// its publisher named once), and of those only what a robot can have
    /// sent honestly ([`RadioRing::accept`]; a refused message is simply
    /// not heard, and the monitor names its sender). The roster is read
    /// after the radio: a message the replaced agent sent before it was
    /// replaced counts, as in-process (every message of the last step is in
    /// before this step's slice).
    fn hear(&mut self, next: u32) -> Result<()> {
        // An agent that starts late has a roster waiting (history 1).
        if !self.senders.known {
            self.take_roster()?;
        }
        let (robots, delay) = (self.setup.config.robots as u32, self.setup.config.degradation.delay);
        while let Some(m) = self.ports.radio_in.receive().map_err(channels::failed("receive on the radio"))? {
            let msg = *m.payload();
            let id = m.header().publisher_id();
            let pid = channels::publisher_pid(id);
            let trusted = match self.senders.trusts(id.value(), pid, msg.sender) {
                Some(ok) => ok,
                // A new agent whose roster has come after this look began:
                // the arena publishes it before that agent can send.
                None => {
                    self.take_roster()?;
                    self.senders.trusts(id.value(), pid, msg.sender).unwrap_or(false)
                }
            };
            if trusted {
                let _ = self.ring.accept(msg, robots, next, delay);
            }
        }
        self.take_roster()
    }

    fn take_roster(&mut self) -> Result<()> {
        while let Some(r) = self.ports.roster.receive().map_err(channels::failed("receive the roster"))? {
            let from = channels::publisher_pid(r.header().publisher_id());
            self.senders.take(from, r.payload());
        }
        Ok(())
    }

    /// [`Misbehave::PoisonRadio`]: at step `t`, send what the radio must
    /// refuse; a quarter of a ring's worth of steps near `u32::MAX` each
    /// step, so that every four steps they would cover all of a ring.
    fn poison(&mut self, t: u32) -> Result<()> {
        let me = RadioMsg { step: t, sender: self.me.robot, busy: 1, has_goal: 1, ..RadioMsg::default() };
        let robots = self.setup.config.robots as u32;
        // Fewer than a subscriber's buffer holds of one publisher's samples.
        let future = (0..16).map(|k| RadioMsg { step: u32::MAX - (16 * (t % 4) + k), ..me });
        let long_ago = 2 * MAX_COMM_DELAY + 8;
        let past = t.checked_sub(long_ago).filter(|&s| s > 0).map(|step| RadioMsg { step, ..me });
        let strangers = (0..40).map(|k| RadioMsg { sender: robots + k, ..me });
        let not_numbers = [RadioMsg { position: [f32::NAN, 0.0], ..me }, RadioMsg { goal: [0.0, f32::INFINITY], ..me }];
        for m in future.chain(past).chain(strangers).chain(not_numbers) {
            self.ports.radio_out.send_copy(m).map_err(channels::failed("send on the radio"))?;
        }
        Ok(())
    }

    /// Is the arena still there? False if it has ended (it removed its
    /// node: the run is over, and this agent missed the shutdown, which
    /// iceoryx2 does not send to a listener that has not read the last
    /// tick); an error naming it if it died, or was never there within
    /// `--startup-timeout`.
    fn check_arena(&mut self) -> Result<bool> {
        let (fleet, robot) = (self.args.fleet_id.as_str(), self.args.robot);
        match channels::liveness(fleet, Role::Arena)? {
            Liveness::Alive { .. } => self.seen_arena = true,
            Liveness::Dead => bail!("the arena of fleet '{fleet}' died; robot-agent {robot} exits"),
            // An arena that failed says so itself, and the launcher reports it.
            Liveness::Absent if self.seen_arena => return Ok(false),
            Liveness::Absent if self.started.elapsed() > Duration::from_secs(self.args.startup_timeout) => {
                let timeout = self.args.startup_timeout;
                bail!("no arena for fleet '{fleet}' after {timeout} s; robot-agent {robot} exits")
            }
            Liveness::Absent => {}
        }
        Ok(true)
    }
}

/// Who speaks for each robot on the radio: the arena's roster, taken only
/// from the launcher's side (the arena; never an agent, which leads a
/// session of its own). Until a roster has come (an agent started by hand,
/// without a launcher) every message is taken.
struct Senders {
    roster: Roster,
    robot: usize,
    known: bool,
    named: u32,
}

impl Senders {
    fn new(robots: usize, robot: usize) -> Senders {
        // The launcher started this agent's session: it is its leader's parent.
        let launcher = fleet_core::process::lineage(std::process::id())
            .and_then(|me| fleet_core::process::lineage(me.session))
            .map_or(0, |leader| leader.parent);
        Senders { roster: Roster::new(robots, launcher), robot, known: false, named: 0 }
    }

    fn take(&mut self, from: u32, roster: &AgentRoster) {
        if self.roster.is_launcher_side(from) {
            self.roster.take(roster);
            self.known = true;
        }
    }

    /// Whether a slice from publisher `id` is the arena's: another process
    /// of the fleet's user can make a port on this robot's slices too, and
    /// one slice far ahead would make the agent deaf to the arena's.
    fn arena_sent(&mut self, id: iceoryx2::identifiers::UniquePublisherId) -> bool {
        if !self.known {
            return true;
        }
        let verdict = self.roster.check_fleet(id.value(), channels::publisher_pid(id));
        if verdict == Verdict::Accept {
            return true;
        }
        if let Verdict::Foreign { pid, first: true, .. } = verdict
            && self.named < 8
        {
            self.named += 1;
            fleet_core::say!(
                "robot-agent {}: process {pid} sent a perception slice in the arena's place; it and the rest from that publisher are dropped",
                self.robot
            );
        }
        false
    }

    /// Whether a radio message in `sender`'s name from publisher `id`
    /// (process `pid`) is heard; None: from an agent starting that the
    /// roster taken so far does not name.
    fn trusts(&mut self, id: u128, pid: u32, sender: u32) -> Option<bool> {
        if !self.known {
            return Some(true);
        }
        Some(match self.roster.check(id, pid, sender, None) {
            Verdict::Accept => true,
            Verdict::Drop => false,
            Verdict::Untold => return None,
            Verdict::Foreign { pid, first, .. } => {
                if first && self.named < 8 {
                    self.named += 1;
                    fleet_core::say!(
                        "robot-agent {}: process {pid} sent a radio message in robot {sender}'s name; it is not that robot's agent, and what it sends is dropped",
                        self.robot
                    );
                }
                false
            }
        })
    }
}

/// The thin `main` of the `robot-agent` binary and of `fleet robot-agent`.
pub fn main_with(args: AgentArgs) -> std::process::ExitCode {
    main_with_controller(args, builtin)
}

/// The thin `main` of an agent with a controller of its own (see
/// [`run_with`]): runs it, prints an error with its causes, exits 0 or 1.
pub fn main_with_controller<C: Control>(
    args: AgentArgs,
    make: impl FnOnce(&Setup, usize, u32) -> Result<C>,
) -> std::process::ExitCode {
    fleet_core::process::exit_with::<()>("robot-agent", run_with(args, make).map(|()| None))
}
