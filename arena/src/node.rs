//! The arena process: ground truth on the fleet's iceoryx2 services. This is
//! the edge; the world itself is [`crate::world::World`], unchanged.
//!
//! Lockstep (the default): for step `t` the arena applies the faults planned
//! for `t`, arms the fleet's step count with the number of live robots
//! whose agents count their commands ([`fleet_core::wake`]), writes every
//! live robot's perception slice into a sample loaned from shared memory,
//! wakes the agents with one tick event, and waits for a command from every
//! live robot, up to a per-step deadline: woken once, by the agent whose
//! command is the step's last, and by every command of an agent that does
//! not count (its `Hello` says so). A robot whose
//! agent misses the deadline is checked with iceoryx2's node monitoring:
//! dead, it is marked failed and the fleet carries on; alive, the arena waits
//! another deadline, and after `--hang-limit` of them marks it failed as
//! hung. Then it applies all commands at once and publishes the world state.
//! The run ends when it completes, times out, or every robot has failed with
//! none to come back (`fleet_arena::outcome::over`, as in-process). The run's
//! result is a pure function of its setup, as in-process.
//!
//! With a monitor (`--monitor`), the arena waits for it to be ready before
//! the first step and never runs more than `MONITOR_WINDOW` steps ahead of
//! what it has recorded; before a planned kill and at the end it lets it
//! catch up completely, so that nothing a killed agent sent is lost. A
//! monitor that dies (or stops making progress for `MONITOR_HANG`) is let
//! go: the run goes on unrecorded.
//!
//! Real-time (`--rate HZ`): the step clock runs at a fixed rate; a command
//! that has not arrived when its step is applied is late, is counted, and the
//! robot keeps its previous command (a motor controller holds its setpoint).

// Robot indices address several parallel tables (world, inputs, missed):
// index loops read better here than zipped iterators.
#![allow(clippy::needless_range_loop)]

use crate::faults::Faults;
use crate::outcome::{over, run_result, scenario_of};
use crate::scenario::Scenario;
use crate::step::{self, FaultSteps, Restart};
use crate::world::World;
use anyhow::{Context, Result};
use clap::Args;
use fleet_core::channels::{
    self, ChannelError, Ipc, Listener, Liveness, MONITOR_WAIT_EVENT, MONITOR_WINDOW, Notifier, Publisher, RECORD_EVENT,
    Role, SHUTDOWN_EVENT, Subscriber, TICK_EVENT, WaitMode, event_id, spin_until,
};
use fleet_core::config::{Kill, Setup};
use fleet_core::fault::{Fault, FaultKind, Source};
use fleet_core::identity::{Roster, Verdict};
use fleet_core::latency::{LatencyReport, Profiler, now_ns};
use fleet_core::result::RunResult;
use fleet_core::wake::StepCount;
use fleet_core::wire::{
    AgentRoster, Command, Control, ControlKind, EventKind, FailReason, FleetEvent, Hello, MonitorStatus,
    PROTOCOL_VERSION, Perception, Port, RadioMsg, RobotStamps, StepLatency, WorldState,
};
use iceoryx2::prelude::Node;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

/// The options of the arena process.
#[derive(Args, Debug, Clone)]
pub struct ArenaArgs {
    /// The fleet to run.
    #[arg(long)]
    pub fleet_id: String,
    /// The run setup written by the launcher.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// Per-step deadline in lockstep, in ms: an agent that has not answered
    /// by then is checked for liveness.
    #[arg(long, default_value_t = 1000)]
    pub deadline_ms: u64,
    /// Missed deadlines after which a live but silent agent counts as hung.
    #[arg(long, default_value_t = 10)]
    pub hang_limit: u32,
    /// Real-time mode: run the step clock at this rate (steps per second).
    #[arg(long)]
    pub rate: Option<f64>,
    /// `event` (block on iceoryx2 events) or `spin:MICROS` (poll first).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
    /// How long to wait for every agent to announce itself, in seconds.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// How long to wait for the launcher to carry out a planned kill, in seconds.
    #[arg(long, default_value_t = 10)]
    pub kill_timeout: u64,
    /// A monitor records this fleet: wait until it is ready, and never run
    /// more than MONITOR_WINDOW steps ahead of what it has recorded.
    #[arg(long)]
    pub monitor: bool,
    /// A monitor watches this fleet without recording it (a live view
    /// only): wait until it is ready, then never wait for it again.
    #[arg(long, conflicts_with = "monitor")]
    pub watcher: bool,
    /// Latency profiling: stamp every slice, publish each step's samples
    /// and report their histograms.
    #[arg(long)]
    pub latency: bool,
}

/// Room for the live view's controls of one step boundary, made before the
/// first step (more grow it: they come from a person, not every step).
const LIVE_CONTROLS: usize = 64;
/// Foreign publishers named on the events (each once); past these the
/// arena only counts their samples: a hostile agent that makes publisher
/// after publisher does not flood the recording.
const FOREIGN_NAMED: u32 = 32;
/// How often a paused arena looks for its resumption.
const PAUSE_POLL: Duration = Duration::from_millis(100);

/// A live monitor that records nothing for this long is let go (long: on a
/// machine busy with other work a low-priority monitor can be slow).
const MONITOR_HANG: Duration = Duration::from_secs(30);
/// How often a waiting arena asks whether the monitor still lives.
const MONITOR_CHECK: Duration = Duration::from_millis(200);

/// What the arena knows of the monitor.
struct MonitorLink {
    ready: bool,
    /// The last step it has recorded entirely.
    recorded: Option<u32>,
    /// Gone, or never asked for: nobody to wait for.
    lost: bool,
    /// A watcher (`--watcher`): waited for once, at start-up.
    watcher: bool,
}

/// What the arena reports when the run is over (one JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaReport {
    pub result: RunResult,
    /// Stopped before its end (Ctrl-C, or the launcher asked).
    pub stopped: bool,
    pub missed_deadlines: u64,
    pub late_commands: u64,
    pub wall_seconds: f64,
    pub steps_per_second: f64,
    /// With `--latency`: the histograms of every stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<LatencyReport>,
    /// Times the arena waited for commands, over the whole run: with
    /// counting agents about one a step.
    #[serde(default)]
    pub wakeups: u64,
    /// Steps whose commands were all in when the arena's wait for them ran
    /// out its deadline: the wake-up never came (0 unless an agent was
    /// kept from notifying for a whole deadline, or a notification is lost).
    #[serde(default)]
    pub unwoken_steps: u64,
    /// Commands and hellos dropped because they came from a process that
    /// is not the agent the launcher started for the robot they name
    /// ([`fleet_core::identity`]).
    #[serde(default)]
    pub foreign_samples: u64,
}

fn wall_ns() -> u64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// The arena's ports on its fleet, opened with one error path (as
/// iceoryx2's examples bundle a publisher, a notifier and a listener).
struct ArenaPorts {
    /// Robot `i`'s perception slices.
    slices: Vec<Publisher<Perception>>,
    commands: Subscriber<Command>,
    hello: Subscriber<Hello>,
    control: Subscriber<Control>,
    world: Publisher<WorldState>,
    /// Which process speaks for each robot, for the agents.
    roster: Publisher<AgentRoster>,
    /// The radio, only to name who sends in another's name.
    radio: Subscriber<RadioMsg>,
    /// With `--latency`: each step's samples.
    latency: Option<Publisher<StepLatency>>,
    events: Publisher<FleetEvent>,
    tick: Notifier,
    launcher: Notifier,
    /// With `--monitor`.
    to_monitor: Option<Notifier>,
    /// The one listener every input wakes.
    wake: Listener,
    /// With `--monitor`.
    monitor_status: Option<Subscriber<MonitorStatus>>,
    /// The agents count their commands here.
    step_count: StepCount,
    /// Last: the ports go before their node.
    _node: Node<Ipc>,
}

impl ArenaPorts {
    fn open(fleet: &str, robots: usize, latency: bool, monitor: bool) -> Result<ArenaPorts, ChannelError> {
        let node = channels::node(fleet, Role::Arena)?;
        let slices = (0..robots)
            .map(|i| channels::publisher(&channels::perception(&node, fleet, i)?))
            .collect::<Result<Vec<_>, ChannelError>>()?;
        let commands = channels::subscriber(&channels::commands(&node, fleet)?)?;
        let hello = channels::subscriber(&channels::hello(&node, fleet)?)?;
        let control = channels::subscriber(&channels::control(&node, fleet)?)?;
        let world = channels::publisher(&channels::world(&node, fleet)?)?;
        let roster = channels::publisher(&channels::roster(&node, fleet)?)?;
        let radio = channels::subscriber(&channels::radio(&node, fleet)?)?;
        let latency = latency.then(|| channels::publisher(&channels::latency(&node, fleet)?)).transpose()?;
        let events = channels::publisher(&channels::fleet_events(&node, fleet)?)?;
        let tick = channels::notifier(&channels::tick(&node, fleet)?)?;
        let launcher = channels::notifier(&channels::to_launcher(&node, fleet)?)?;
        let to_monitor = monitor.then(|| channels::notifier(&channels::to_monitor(&node, fleet)?)).transpose()?;
        let wake = channels::listener(&channels::to_arena(&node, fleet)?)?;
        let monitor_status =
            monitor.then(|| channels::subscriber(&channels::monitor_status(&node, fleet)?)).transpose()?;
        let step_count = StepCount::open(fleet, true)?;
        Ok(ArenaPorts {
            slices,
            commands,
            hello,
            control,
            world,
            roster,
            radio,
            latency,
            events,
            tick,
            launcher,
            to_monitor,
            wake,
            monitor_status,
            step_count,
            _node: node,
        })
    }

    /// Connect every publisher to every subscriber there is now, before the
    /// first step: a publisher otherwise connects to a new subscriber only
    /// as it sends. One that cannot be made (another process is making its
    /// side, and does not finish within
    /// [`fleet_core::channels::CREATION_TIMEOUT`]) is said, and the run
    /// goes on: iceoryx2 0.10 does not try it again (a second
    /// `update_connections` finds nothing changed and succeeds), so that
    /// subscriber misses that publisher's samples.
    fn connect(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let publishers: Vec<&dyn UpdateConnections> = self
            .slices
            .iter()
            .map(|p| p as &dyn UpdateConnections)
            .chain([&self.world as &dyn UpdateConnections, &self.events, &self.roster])
            .chain(self.latency.iter().map(|p| p as &dyn UpdateConnections))
            .collect();
        for p in publishers {
            if let Err(e) = p.update_connections() {
                fleet_core::say!(
                    "arena: a publisher could not connect to all its subscribers before the first step: {e:?}"
                );
            }
        }
    }

    /// Publish an event, and tell the launcher.
    fn emit(&self, kind: EventKind, step: u32, robot: usize, value: u32, reason: u8) -> Result<(), ChannelError> {
        self.publish(FleetEvent::new(kind, step, robot, value, reason))
    }

    /// Publish a fault (its wire form), and tell the launcher.
    fn fault(&self, f: &Fault) -> Result<(), ChannelError> {
        self.publish(f.event())
    }

    fn publish(&self, ev: FleetEvent) -> Result<(), ChannelError> {
        let ev = FleetEvent { wall_ns: wall_ns(), ..ev };
        self.events.send_copy(ev).map_err(channels::failed("publish an event"))?;
        self.launcher.notify().map_err(channels::failed("notify the launcher"))?;
        Ok(())
    }

    /// Wake the monitor, if there is one, with event `id`.
    fn tell_monitor(&self, id: usize) -> Result<(), ChannelError> {
        if let Some(n) = &self.to_monitor {
            n.notify_with_custom_event_id(event_id(id)).map_err(channels::failed("wake the monitor"))?;
        }
        Ok(())
    }

    fn publish_world(&self, world: &World) -> Result<(), ChannelError> {
        // SAFETY: WorldState is plain numbers; all-zero bytes are a valid value.
        let mut state = unsafe { channels::loan_zeroed(&self.world) }?;
        world.fill_state(state.payload_mut());
        state.send().map_err(channels::failed("publish the world state"))?;
        Ok(())
    }

    /// Take every control message, announcement and command that has come
    /// (controls first: they say which process is whose agent). Only the
    /// launcher's side sends controls, and only a robot's own agent speaks
    /// for it ([`fleet_core::identity`]): anything else is dropped, counted,
    /// and named once per publisher.
    fn pump(
        &self,
        inputs: &mut Inputs,
        t: u32,
        world: &World,
        faults: &Faults,
        args: &ArenaArgs,
    ) -> Result<(), ChannelError> {
        let n = inputs.fresh.len();
        while let Some(s) = self.control.receive().map_err(channels::failed("receive a control message"))? {
            let m = *s.payload();
            let i = m.robot as usize;
            if !inputs.roster.is_launcher_side(channels::publisher_pid(s.header().publisher_id())) {
                inputs.foreign_controls += 1;
                continue;
            }
            match ControlKind::try_from(m.kind) {
                Ok(ControlKind::Killed) if i < n => inputs.killed[i] = true,
                Ok(ControlKind::AgentExited) if i < n => inputs.exited[i] = true,
                Ok(ControlKind::AgentStarted) if i < n => {
                    inputs.roster.started(i, m.step, m.pid());
                    self.publish_roster(&inputs.roster)?;
                }
                Ok(ControlKind::NoRestart) if i < n => {
                    inputs.no_restart[i] = true;
                    self.emit(EventKind::RestartsSpent, t, i, m.step, 0)?;
                }
                Ok(ControlKind::Stop) => inputs.stop = true,
                Ok(ControlKind::MonitorExited) => inputs.monitor_exited = true,
                // Applied at the next step boundary ([`Arena::apply_live`]).
                Ok(ControlKind::Kill | ControlKind::Restart | ControlKind::SetDropRate | ControlKind::SetRange)
                | Ok(ControlKind::Pause | ControlKind::Resume) => inputs.live.push(m),
                _ => {}
            }
        }
        while let Some(s) = self.hello.receive().map_err(channels::failed("receive a hello"))? {
            let h = *s.payload();
            let i = h.robot as usize;
            if !self.speaks(inputs, &s, Port::Hello, t, h.robot, Some(h.incarnation))? {
                continue;
            }
            if h.protocol != PROTOCOL_VERSION {
                fleet_core::say!(
                    "arena: robot {i}'s agent speaks protocol {}, this arena {PROTOCOL_VERSION}; ignored",
                    h.protocol
                );
                continue;
            }
            if i < n && inputs.announced[i].is_none_or(|k| h.incarnation > k) {
                inputs.announced[i] = Some(h.incarnation);
                inputs.counts[i] = h.counts();
            }
        }
        while let Some(s) = self.commands.receive().map_err(channels::failed("receive a command"))? {
            let cmd = *s.payload();
            let i = cmd.robot as usize;
            if !self.speaks(inputs, &s, Port::Command, t, cmd.robot, None)? {
                continue;
            }
            if i < n && cmd.step == t && !world.robots()[i].failed && !inputs.fresh[i] {
                step::take_command(faults, i, t, &mut inputs.commands, cmd);
                inputs.fresh[i] = true;
                if args.latency {
                    inputs.arrived[i] = now_ns();
                }
            } else if i < n && cmd.step < t && args.rate.is_some() {
                inputs.late += 1;
            }
        }
        while let Some(s) = self.radio.receive().map_err(channels::failed("receive on the radio"))? {
            // The agents drop what is foreign; the arena names it.
            let _ = self.speaks(inputs, &s, Port::Radio, t, s.payload().sender, None)?;
        }
        Ok(())
    }

    /// Tell the agents which process speaks for each robot.
    fn publish_roster(&self, roster: &Roster) -> Result<(), ChannelError> {
        // SAFETY: AgentRoster is plain numbers; all-zero bytes are a valid value.
        let mut sample = unsafe { channels::loan_zeroed(&self.roster) }?;
        roster.fill(sample.payload_mut());
        sample.send().map_err(channels::failed("publish the roster"))?;
        Ok(())
    }

    /// Does sample `s`, in `robot`'s name (and for `incarnation`, a
    /// hello), come from that robot's agent? A foreign one is counted,
    /// and its publisher named on the events the first time (up to
    /// [`FOREIGN_NAMED`] publishers).
    fn speaks<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
        &self,
        inputs: &mut Inputs,
        s: &iceoryx2::sample::Sample<Ipc, T, ()>,
        port: Port,
        t: u32,
        robot: u32,
        incarnation: Option<u32>,
    ) -> Result<bool, ChannelError> {
        let id = s.header().publisher_id();
        match inputs.roster.check(id.value(), channels::publisher_pid(id), robot, incarnation) {
            Verdict::Accept => Ok(true),
            Verdict::Drop | Verdict::Untold => Ok(false),
            Verdict::Foreign { pid, agent_of, first } => {
                if first && inputs.foreign_named < FOREIGN_NAMED {
                    inputs.foreign_named += 1;
                    let who = match agent_of {
                        Some(j) => format!("robot {j}'s agent (process {pid})"),
                        None => format!("process {pid}, no agent of this fleet,"),
                    };
                    fleet_core::say!(
                        "arena: {who} sent a {} in robot {robot}'s name; it and the rest from that publisher are dropped",
                        port.name()
                    );
                    self.emit(EventKind::Foreign, t, robot as usize, pid, port as u8)?;
                }
                Ok(false)
            }
        }
    }

    /// Wait for input up to `until` (on the one listener every input
    /// wakes); false when SIGINT or SIGTERM has asked the run to stop (a
    /// signal that ends a wait is seen by the next one). Any other signal
    /// (a debugger attaching, say) only interrupts the wait.
    fn wait(&self, until: Instant, mode: WaitMode) -> Result<bool, ChannelError> {
        self.wait_for(until, mode, || self.commands.has_samples().unwrap_or(false))
    }

    /// [`ArenaPorts::wait`], spinning (in spin-then-block mode) until `ready`.
    fn wait_for(&self, until: Instant, mode: WaitMode, ready: impl FnMut() -> bool) -> Result<bool, ChannelError> {
        if channels::termination_requested() {
            return Ok(false);
        }
        let timeout = until.saturating_duration_since(Instant::now());
        if let WaitMode::SpinThenBlock(budget) = mode
            && spin_until(budget.min(timeout), ready)
        {
            // The notification is left unread: while it is, the agents'
            // next notifications cost no system call (iceoryx2 sends one
            // only to a listener that has read the last), and the one
            // blocking wait it shortens, once spinning fails, is harmless.
            return Ok(true);
        }
        channels::wait_on(&self.wake, timeout, |_| {})?;
        Ok(true)
    }
}

/// What the arena has heard from agents and the launcher.
struct Inputs {
    fresh: Vec<bool>,
    commands: Vec<Command>,
    /// When each fresh command was received (monotonic ns; profiling only).
    arrived: Vec<u64>,
    /// Per robot: its latest announced agent counts its commands.
    counts: Vec<bool>,
    /// Latest incarnation announced per robot (`None`: none yet).
    announced: Vec<Option<u32>>,
    killed: Vec<bool>,
    exited: Vec<bool>,
    monitor_exited: bool,
    stop: bool,
    late: u64,
    /// The live view's controls not yet applied, in the order they came.
    live: Vec<Control>,
    /// Which process is whose agent, and the verdict on every publisher.
    roster: Roster,
    /// Control messages from a process not on the launcher's side.
    foreign_controls: u64,
    /// Foreign publishers named so far.
    foreign_named: u32,
    /// Per robot: the launcher starts no more agents for it.
    no_restart: Vec<bool>,
}

impl Inputs {
    fn new(n: usize) -> Inputs {
        Inputs {
            fresh: vec![false; n],
            commands: vec![Command::IDLE; n],
            arrived: vec![0; n],
            counts: vec![false; n],
            announced: vec![None; n],
            killed: vec![false; n],
            exited: vec![false; n],
            monitor_exited: false,
            stop: false,
            late: 0,
            live: Vec::with_capacity(LIVE_CONTROLS),
            roster: Roster::new(n, fleet_core::process::parent()),
            foreign_controls: 0,
            foreign_named: 0,
            no_restart: vec![false; n],
        }
    }
}

/// The arena process while it runs: its world, its ports, what it has heard
/// and what it keeps count of; one method per phase of a step.
struct Arena {
    args: ArenaArgs,
    setup: Setup,
    scenario: Scenario,
    world: World,
    /// Before the ports: its publishers go before their node.
    depth: crate::depth::DepthOut,
    ports: ArenaPorts,
    inputs: Inputs,
    link: MonitorLink,
    faults: Faults,
    /// Per robot: deadlines missed in a row.
    missed: Vec<u32>,
    missed_total: u64,
    /// With `--latency`: the histograms of every stage.
    profiler: Option<Profiler>,
    /// With profiling: when the step began (the rest is stamped into its sample).
    t_begin: u64,
    /// When the process started: start-up, agents and monitor together,
    /// takes at most `--startup-timeout` from here.
    started: Instant,
    /// Real time: when the step in progress is due.
    next_tick: Instant,
    /// Stopped before its end (Ctrl-C, or the launcher asked).
    stopped: bool,
    /// Paused from the live view.
    paused: bool,
    /// The run is over: the last wait for the monitor is not cut short by a stop.
    ending: bool,
    /// Per robot: a restart asked from the live view, its agent not yet back.
    restarting: Vec<bool>,
    /// Times [`Arena::collect`] waited for commands.
    wakeups: u64,
    /// Steps whose commands were all in when a wait ran out its deadline:
    /// a wake-up that never came.
    unwoken: u64,
    allocations: fleet_core::alloc::LoopCount,
}

/// Run the arena until the run completes, times out, loses every robot for
/// good or is stopped.
pub fn run(args: ArenaArgs) -> Result<ArenaReport> {
    // First: SIGINT and SIGTERM stop the run instead of the process.
    channels::handle_termination();
    let mut arena = Arena::new(args, Instant::now())?;
    arena.start_up()?;
    let start = Instant::now();
    arena.next_tick = Instant::now();
    while !arena.stopped && !over(&arena.world, &arena.setup.config) {
        arena.step()?;
        if !arena.stopped {
            arena.allocations.step();
        }
    }
    arena.allocations.report("arena");
    arena.finish(start)
}

impl Arena {
    fn new(args: ArenaArgs, started: Instant) -> Result<Arena> {
        let setup = Setup::from_file(&args.setup)?;
        let n = setup.config.robots;
        let scenario = scenario_of(&setup).context("cannot generate the world")?;
        let world = World::of_setup(&scenario, &setup)?;
        let ports = ArenaPorts::open(&args.fleet_id, n, args.latency, args.monitor || args.watcher)?;
        let depth = crate::depth::DepthOut::open(&ports._node, &args.fleet_id, &setup)?;
        let link =
            MonitorLink { ready: false, recorded: None, lost: ports.monitor_status.is_none(), watcher: args.watcher };
        Ok(Arena {
            profiler: args.latency.then(|| Profiler::new(n)),
            faults: Faults::new(&setup.config.faults, n),
            inputs: Inputs::new(n),
            missed: vec![0; n],
            missed_total: 0,
            t_begin: 0,
            started,
            next_tick: Instant::now(),
            stopped: false,
            paused: false,
            ending: false,
            restarting: vec![false; n],
            wakeups: 0,
            unwoken: 0,
            allocations: fleet_core::alloc::LoopCount::from_env(),
            args,
            setup,
            scenario,
            world,
            depth,
            ports,
            link,
        })
    }

    fn robots(&self) -> usize {
        self.setup.config.robots
    }

    /// Will the launcher start no further agent for robot `i` (no
    /// `--restart`, or its restarts are spent)?
    fn gets_no_agent(&self, i: usize) -> bool {
        !self.setup.config.faults.restart || self.inputs.no_restart[i]
    }

    fn pump(&mut self, t: u32) -> Result<()> {
        Ok(self.ports.pump(&mut self.inputs, t, &self.world, &self.faults, &self.args)?)
    }

    fn wait(&self, until: Instant) -> Result<bool> {
        Ok(self.ports.wait(until, self.args.wait)?)
    }

    /// Mark robot `i` failed from `step` on, unless it is down already.
    fn fail(&mut self, i: usize, step: u32, reason: FailReason) -> Result<()> {
        if let Some(failed) = self.faults.fail(&mut self.world, i, step, reason) {
            self.ports.fault(&failed)?;
        }
        Ok(())
    }

    /// Start-up: every agent announces itself (those planned to die during
    /// start-up are not waited for), the monitor is ready, the initial world
    /// is out.
    fn start_up(&mut self) -> Result<()> {
        let n = self.robots();
        let startup_end = self.started + Duration::from_secs(self.args.startup_timeout);
        let doomed = |i: usize| self.setup.config.faults.kills.iter().any(|k| k.robot == i && k.step == 0);
        let doomed: Vec<bool> = (0..n).map(doomed).collect();
        loop {
            self.pump(0)?;
            if self.inputs.stop {
                self.stopped = true;
                break;
            }
            // An agent that exited before it announced itself (and gets no
            // successor) is not waited for: it fails now, not at the timeout.
            let settled = |a: &Arena, i: usize| {
                doomed[i] || a.inputs.announced[i].is_some() || (a.inputs.exited[i] && a.gets_no_agent(i))
            };
            if (0..n).all(|i| settled(self, i)) || Instant::now() >= startup_end {
                break;
            }
            if !self.wait(startup_end.min(Instant::now() + Duration::from_millis(100)))? {
                self.stopped = true;
                break;
            }
        }
        // A fleet stopped during start-up has no robot that failed to start.
        let stopped = self.stopped;
        for i in (0..n).filter(|_| !stopped) {
            if !doomed[i] && self.inputs.announced[i].is_none() {
                match self.inputs.exited[i] {
                    true => fleet_core::say!("arena: robot {i}'s agent exited before it announced itself"),
                    false => fleet_core::say!(
                        "arena: robot {i}'s agent did not announce itself within {} s",
                        self.args.startup_timeout
                    ),
                }
                self.inputs.exited[i] = false;
                self.fail(i, 0, FailReason::NeverStarted)?;
            }
        }
        self.sync(None, 0)?;
        self.ports.connect();
        self.ports.publish_world(&self.world)?;
        self.ports.emit(EventKind::Started, 0, 0, n as u32, 0)?;
        Ok(())
    }

    /// One step: faults due, slices out, commands in, the world stepped and
    /// published. A stop ends it early, with the world unstepped.
    fn step(&mut self) -> Result<()> {
        let t = self.world.step_count() + 1;
        self.pump(t)?;
        self.apply_live(t)?;
        if self.inputs.stop || self.stopped {
            self.stopped = true;
            return Ok(());
        }
        if !self.link.lost
            && !self.link.watcher
            && t > MONITOR_WINDOW
            && self.link.recorded.is_none_or(|r| r < t - MONITOR_WINDOW)
        {
            self.sync(Some(t - MONITOR_WINDOW), t)?;
            if self.stopped {
                return Ok(());
            }
        }
        if step::faults_due(self, t)? && !self.stopped {
            self.unplanned_rejoins(t)?;
        }
        if self.stopped {
            return Ok(());
        }
        self.publish_slices(t)?;
        self.collect(t)?;
        if self.stopped {
            return Ok(());
        }
        self.count_late(t)?;
        self.world.step(&self.inputs.commands);
        self.publish_latency(t)?;
        self.ports.publish_world(&self.world)?;
        // A watcher looks when it likes: a wake-up per step would cost the loop.
        if !self.link.lost && !self.link.watcher {
            self.ports.tell_monitor(RECORD_EVENT)?;
        }
        Ok(())
    }

    /// The live view's controls, at the boundary before step `t`: a kill
    /// joins the plan for `t` (and is carried out as a planned one), a
    /// restart is asked of the launcher (the robot rejoins once its new
    /// agent has announced itself), a drop rate or range is in force from
    /// `t`, and a pause holds the run here, applying what else comes, until
    /// it is resumed or stopped. Each is announced on the events; a control
    /// that no longer applies (a kill of a robot that is down, a restart of
    /// one that is up or comes back by itself) is said and let be.
    ///
    /// One kill and one restart per robot, whatever arrives: a kill of a
    /// robot already to be killed before `t` (two clicks) is the same kill,
    /// and a restart asked while the last one's agent has not yet rejoined
    /// is the same restart. A stop ends a pause at once.
    fn apply_live(&mut self, t: u32) -> Result<()> {
        let n = self.robots();
        loop {
            for k in 0..self.inputs.live.len() {
                let m = self.inputs.live[k];
                let i = m.robot as usize;
                let down = |a: &Arena| a.world.robots()[i].failed;
                match ControlKind::try_from(m.kind) {
                    Ok(ControlKind::Kill) if i < n && !down(self) && !self.kill_planned(i, t) => {
                        self.faults.add_kill(Kill { robot: i, step: t });
                    }
                    Ok(ControlKind::Restart)
                        if i < n
                            && down(self)
                            && !self.faults.awaiting_rejoin(i, t)
                            && !self.restarting[i]
                            && !self.inputs.no_restart[i] =>
                    {
                        self.restarting[i] = true;
                        self.ports.fault(&self.faults.restart_asked(i, t))?;
                    }
                    Ok(ControlKind::SetDropRate) if (0.0..=1.0).contains(&m.value) => {
                        self.setup.config.drop_rate_from(t, m.value);
                        self.ports.fault(&Fault {
                            step: t,
                            source: Source::Live,
                            kind: FaultKind::DropRate { rate: m.value },
                        })?;
                    }
                    Ok(ControlKind::SetRange) if m.value.is_finite() && m.value >= 0.0 => {
                        self.setup.config.range_from(t, m.value);
                        self.ports.fault(&Fault {
                            step: t,
                            source: Source::Live,
                            kind: FaultKind::Range { range: m.value },
                        })?;
                    }
                    Ok(ControlKind::Pause) if !self.paused => {
                        self.paused = true;
                        self.ports.fault(&Fault { step: t, source: Source::Live, kind: FaultKind::Pause })?;
                    }
                    Ok(ControlKind::Resume) if self.paused => {
                        self.paused = false;
                        self.ports.fault(&Fault { step: t, source: Source::Live, kind: FaultKind::Resume })?;
                        // Real time starts its clock again.
                        self.next_tick = Instant::now();
                    }
                    Ok(ControlKind::Pause | ControlKind::Resume) => {}
                    _ => fleet_core::say!("arena: a live control ({m:?}) does not apply before step {t}; ignored"),
                }
            }
            self.inputs.live.clear();
            if !self.paused || self.inputs.stop {
                return Ok(());
            }
            if !self.wait(Instant::now() + PAUSE_POLL)? {
                self.stopped = true;
                return Ok(());
            }
            self.pump(t)?;
        }
    }

    /// Is robot `i` among the kills due at the start of step `t`?
    fn kill_planned(&self, i: usize, t: u32) -> bool {
        (0..).map_while(|k| self.faults.kill_due(t, k)).any(|kill| kill.robot == i)
    }

    /// Wait until `done` or `until`, taking what comes meanwhile; a stop
    /// ends the wait at once.
    fn wait_while(&mut self, until: Instant, t: u32, done: impl Fn(&Arena) -> bool) -> Result<()> {
        while !done(self) && Instant::now() < until {
            if !self.wait(until)? {
                self.stopped = true;
                break;
            }
            self.pump(t)?;
            if self.inputs.stop {
                self.stopped = true;
                break;
            }
        }
        Ok(())
    }

    /// The unplanned rejoins of step `t`: a failed robot whose agent
    /// announced a new incarnation (the launcher restarted a crashed or
    /// hung one).
    fn unplanned_rejoins(&mut self, t: u32) -> Result<()> {
        for i in 0..self.robots() {
            if let Some(k) = self.faults.came_back(&self.world, i, t, self.inputs.announced[i]) {
                // Asked from the live view, or restarted by the launcher after a death or a hang.
                let source = if self.restarting[i] { Source::Live } else { Source::Arena };
                step::rejoin(self, i, t, k, source)?;
            }
        }
        Ok(())
    }

    /// Publish every live robot's slice of step `t`, then wake every agent
    /// at once.
    fn publish_slices(&mut self, t: u32) -> Result<()> {
        if self.profiler.is_some() {
            self.t_begin = now_ns();
        }
        let radio = self.setup.config.degradation_at(t);
        let counting = (0..self.robots()).filter(|&i| !self.world.robots()[i].failed && self.inputs.counts[i]).count();
        // Before any slice: an agent may answer before the last is out.
        self.ports.step_count.arm(t, counting as u32);
        for (i, publisher) in self.ports.slices.iter().enumerate() {
            self.inputs.fresh[i] = false;
            if self.world.robots()[i].failed {
                continue;
            }
            // A camera's image goes first: it is there when the slice is.
            self.depth.publish(i, &self.world)?;
            // SAFETY: Perception is plain numbers; all-zero bytes are a valid value.
            let mut slice = unsafe { channels::loan_zeroed(publisher) }?;
            let p: &mut Perception = slice.payload_mut();
            step::slice(&self.world, i, &radio, p);
            if self.args.latency {
                p.t_published = now_ns();
            }
            slice.send().map_err(channels::failed("publish a slice"))?;
        }
        self.ports.tick.notify_with_custom_event_id(event_id(TICK_EVENT)).map_err(channels::failed("tick"))?;
        Ok(())
    }

    /// Collect the commands of step `t`: until every live robot's has come
    /// (lockstep) or the step's time is up (real time). An agent that
    /// exited, or misses the deadline, is seen to ([`Arena::check_silent`]).
    fn collect(&mut self, t: u32) -> Result<()> {
        let step_end = self.args.rate.map(|hz| {
            self.next_tick += Duration::from_secs_f64(1.0 / hz);
            self.next_tick
        });
        let deadline = Duration::from_millis(self.args.deadline_ms.max(1));
        let mut step_deadline = Instant::now() + deadline;
        let mut slept_out = false;
        loop {
            self.pump(t)?;
            if self.inputs.stop {
                self.stopped = true;
                return Ok(());
            }
            for i in 0..self.robots() {
                if self.inputs.exited[i] && !self.inputs.fresh[i] {
                    self.inputs.exited[i] = false;
                    self.fail(i, t, FailReason::Died)?;
                }
            }
            let pending = (0..self.robots()).any(|i| !self.world.robots()[i].failed && !self.inputs.fresh[i]);
            if !pending && step_end.is_none() {
                // Every command was in, and no agent's notification came.
                self.unwoken += slept_out as u64;
                return Ok(());
            }
            let until = match step_end {
                Some(end) => end.min(step_deadline),
                None => step_deadline,
            };
            if Instant::now() >= until {
                if step_end.is_some_and(|end| Instant::now() >= end) {
                    return Ok(()); // real time: the step is applied with what has arrived
                }
                self.check_silent(t)?;
                step_deadline = Instant::now() + deadline;
                continue;
            }
            if !pending {
                // Real time, every command in: wait out the period.
                std::thread::sleep(until.saturating_duration_since(Instant::now()));
                continue;
            }
            self.wakeups += 1;
            if !self.wait_commands(until, t)? {
                self.stopped = true;
                return Ok(());
            }
            slept_out = Instant::now() >= until;
        }
    }

    /// Wait for step `t`'s commands up to `until`: spinning (in
    /// spin-then-block mode) until every counting agent has counted, or,
    /// while an agent that does not count is still to answer, until any
    /// command is in; then blocking until the last counting agent or any
    /// other notifies. False as [`ArenaPorts::wait`].
    fn wait_commands(&self, until: Instant, t: u32) -> Result<bool> {
        let foreign = (0..self.robots())
            .any(|i| !self.world.robots()[i].failed && !self.inputs.fresh[i] && !self.inputs.counts[i]);
        let ports = &self.ports;
        let ready = || match foreign {
            true => ports.commands.has_samples().unwrap_or(false),
            false => ports.step_count.left(t) == Some(0),
        };
        Ok(ports.wait_for(until, self.args.wait, ready)?)
    }

    /// A deadline of step `t` passed: every live robot whose command has
    /// not come is asked after. Dead, it fails; alive, it has missed a
    /// deadline, and after `--hang-limit` of them it fails as hung.
    fn check_silent(&mut self, t: u32) -> Result<()> {
        for i in 0..self.robots() {
            if self.world.robots()[i].failed || self.inputs.fresh[i] {
                continue;
            }
            match channels::liveness(&self.args.fleet_id, Role::Agent(i))? {
                Liveness::Alive { .. } => {
                    self.missed[i] += 1;
                    self.missed_total += 1;
                    if let Some(p) = self.profiler.as_mut() {
                        p.missed(i);
                    }
                    self.ports.emit(EventKind::DeadlineMissed, t, i, self.missed[i], 0)?;
                    if self.missed[i] >= self.args.hang_limit {
                        self.fail(i, t, FailReason::Hung)?;
                    }
                }
                Liveness::Dead | Liveness::Absent => {
                    // The launcher removes what it left in iceoryx2.
                    self.fail(i, t, FailReason::Died)?;
                }
            }
        }
        Ok(())
    }

    /// Real time: every live robot whose command for step `t` has not come
    /// is late, and keeps its previous command.
    fn count_late(&mut self, t: u32) -> Result<()> {
        if self.args.rate.is_none() {
            return Ok(());
        }
        for i in 0..self.robots() {
            if !self.world.robots()[i].failed && !self.inputs.fresh[i] {
                self.inputs.late += 1;
                if let Some(p) = self.profiler.as_mut() {
                    p.missed(i);
                }
                self.ports.fault(&self.faults.late(i, t))?;
            }
        }
        Ok(())
    }

    /// With profiling: publish step `t`'s latency sample and count it.
    fn publish_latency(&mut self, t: u32) -> Result<()> {
        let (Some(out), Some(p)) = (&self.ports.latency, self.profiler.as_mut()) else { return Ok(()) };
        let t_applied = now_ns();
        // SAFETY: StepLatency is plain numbers; all-zero bytes are a valid value.
        let mut sample = unsafe { channels::loan_zeroed(out) }?;
        let stamps: &mut StepLatency = sample.payload_mut();
        stamps.t_begin = self.t_begin;
        stamps.t_applied = t_applied;
        stamps.step = t;
        stamps.n_robots = self.inputs.commands.len() as u32;
        for (i, c) in self.inputs.commands.iter().enumerate() {
            stamps.robots[i] = match self.inputs.fresh[i] {
                true => RobotStamps {
                    t_published: c.t_published,
                    t_received: c.t_received,
                    t_computed: c.t_computed,
                    t_sent: c.t_sent,
                    t_arrived: self.inputs.arrived[i],
                },
                false => RobotStamps::default(),
            };
        }
        p.record(stamps);
        sample.send().map_err(channels::failed("publish a latency sample"))?;
        Ok(())
    }

    /// Wait until the monitor is ready (`need` None) or has recorded step
    /// `need` (`t`: the step in progress); let it go if it dies or stops
    /// making progress.
    fn sync(&mut self, need: Option<u32>, t: u32) -> Result<()> {
        // A watcher is waited for once, until it is ready.
        if self.ports.monitor_status.is_none() || (self.link.watcher && need.is_some()) {
            return Ok(());
        }
        // Start-up, agents and monitor together, takes at most --startup-timeout.
        let mut last_progress = match need {
            None => self.started,
            Some(_) => Instant::now(),
        };
        let mut last_check = Instant::now();
        let patience = if need.is_none() { Duration::from_secs(self.args.startup_timeout) } else { MONITOR_HANG };
        loop {
            let before = self.link.recorded;
            if let Some(status_in) = &self.ports.monitor_status {
                self.link.take(status_in)?;
            }
            if self.link.lost || self.link.has(need) {
                return Ok(());
            }
            if self.link.recorded != before {
                last_progress = Instant::now();
            }
            let why = if self.inputs.monitor_exited {
                Some("exited".to_string())
            } else if last_check.elapsed() >= MONITOR_CHECK {
                last_check = Instant::now();
                monitor_gone(&self.args.fleet_id, need, last_progress, patience)?
            } else {
                None
            };
            if let Some(why) = why {
                fleet_core::say!("arena: the monitor {why}; the run goes on unrecorded");
                self.link.lost = true;
                self.ports.emit(EventKind::MonitorLost, t, 0, 0, 0)?;
                return Ok(());
            }
            // A stop is honoured at once, except at the end, where the
            // monitor still gets what there is (bounded as ever).
            if self.inputs.stop && !self.ending {
                self.stopped = true;
                return Ok(());
            }
            self.ports.tell_monitor(MONITOR_WAIT_EVENT)?;
            if !self.wait(Instant::now() + Duration::from_millis(50))? {
                // Interrupted: the end still waits for the monitor, without a wake-up.
                std::thread::sleep(Duration::from_millis(5));
            }
            self.pump(t)?;
        }
    }

    /// The run is over: say so, let the monitor catch up, tell the agents
    /// to exit, and report.
    fn finish(mut self, start: Instant) -> Result<ArenaReport> {
        let steps = self.world.step_count();
        self.ending = true;
        match self.stopped {
            true => self.ports.fault(&Fault { step: steps, source: Source::Launcher, kind: FaultKind::Stop })?,
            false => self.ports.emit(EventKind::Finished, steps, 0, self.world.completed() as u32, 0)?,
        }
        // The agents' last messages must reach the monitor before they exit.
        self.sync(Some(steps), steps)?;
        let _ = self.ports.tick.notify_with_custom_event_id(event_id(SHUTDOWN_EVENT));
        let wall = start.elapsed().as_secs_f64();
        Ok(ArenaReport {
            result: run_result(&self.setup, &self.scenario, &self.world, self.faults.records()),
            stopped: self.stopped,
            missed_deadlines: self.missed_total,
            late_commands: self.inputs.late,
            wall_seconds: wall,
            steps_per_second: if wall > 0.0 { steps as f64 / wall } else { 0.0 },
            latency: self.profiler.map(|p| p.report()),
            wakeups: self.wakeups,
            unwoken_steps: self.unwoken,
            foreign_samples: self.inputs.roster.foreign + self.inputs.foreign_controls,
        })
    }
}

impl MonitorLink {
    /// Take the monitor's latest status.
    fn take(&mut self, status_in: &Subscriber<MonitorStatus>) -> Result<(), ChannelError> {
        while let Some(s) = status_in.receive().map_err(channels::failed("receive the monitor's status"))? {
            let st: MonitorStatus = *s.payload();
            self.ready |= st.ready == 1;
            self.recorded = (st.recorded != MonitorStatus::NOTHING).then_some(st.recorded);
        }
        Ok(())
    }

    /// Is the monitor ready (`need` None), or has it recorded step `need`?
    fn has(&self, need: Option<u32>) -> bool {
        match need {
            None => self.ready,
            Some(k) => self.recorded.is_some_and(|r| r >= k),
        }
    }
}

/// The arena's part of a step's faults: the launcher carries out a kill
/// once the monitor has everything the agent sent, a restarted agent is
/// waited for until it announces itself, and each is said on the events.
impl FaultSteps for Arena {
    type Error = anyhow::Error;

    fn state(&mut self) -> (&mut Faults, &mut World) {
        (&mut self.faults, &mut self.world)
    }

    fn stopped(&self) -> bool {
        self.stopped
    }

    fn kill(&mut self, k: &Kill, t: u32, asked: &Fault) -> Result<bool> {
        let i = k.robot;
        self.sync(Some(t - 1), t)?;
        if self.stopped {
            return Ok(false);
        }
        self.inputs.killed[i] = false;
        self.ports.fault(asked)?;
        let until = Instant::now() + Duration::from_secs(self.args.kill_timeout);
        self.wait_while(until, t, |a| a.inputs.killed[i])?;
        if !self.inputs.killed[i] && !self.stopped {
            fleet_core::say!(
                "arena: the launcher did not confirm the kill of robot {i}; the robot is stopped regardless"
            );
        }
        Ok(true)
    }

    fn killed(&mut self, _: &Kill, _: u32, failed: Option<&Fault>) -> Result<()> {
        if let Some(failed) = failed {
            self.ports.fault(failed)?;
        }
        Ok(())
    }

    fn restarted(&mut self, i: usize, t: u32, want: u32) -> Result<Restart> {
        let until = Instant::now() + Duration::from_secs(self.args.startup_timeout);
        // A stop ends the wait at once; so does the launcher's word
        // that no agent comes (its restarts are spent).
        self.wait_while(until, t, |a| a.inputs.announced[i].is_some_and(|k| k >= want) || a.inputs.no_restart[i])?;
        if self.stopped {
            return Ok(Restart::Stopped);
        }
        Ok(match self.inputs.announced[i] {
            Some(k) if k >= want => Restart::Joined(k),
            _ if self.inputs.no_restart[i] => Restart::Absent,
            _ => {
                fleet_core::say!("arena: robot {i}'s restarted agent did not announce itself; it stays down");
                Restart::Absent
            }
        })
    }

    fn rejoined(&mut self, i: usize, rejoined: &Fault) -> Result<()> {
        self.missed[i] = 0;
        self.restarting[i] = false;
        // The new agent has subscribed to the roster by now: hand it the
        // latest (iceoryx2 delivers a publisher's history only when it looks).
        use iceoryx2::port::update_connections::UpdateConnections;
        if let Err(e) = self.ports.roster.update_connections() {
            fleet_core::say!("arena: robot {i}'s new agent may not get the roster: {e:?}");
        }
        self.ports.fault(rejoined)?;
        Ok(())
    }
}

/// Why a monitor that has not made progress since `last_progress` is let
/// go, if it is (`need`: as in [`Arena::sync`]).
fn monitor_gone(fleet: &str, need: Option<u32>, last_progress: Instant, patience: Duration) -> Result<Option<String>> {
    Ok(match channels::liveness(fleet, Role::Monitor)? {
        Liveness::Dead => Some("died".to_string()),
        // Before it is ready, an absent monitor may not have started yet.
        Liveness::Absent if need.is_none() && last_progress.elapsed() < patience => None,
        Liveness::Absent => Some("is gone".to_string()),
        Liveness::Alive { .. } if last_progress.elapsed() >= patience => Some(match need {
            None => format!("was not ready within {} s", patience.as_secs()),
            Some(_) => format!("recorded nothing for {} s", patience.as_secs()),
        }),
        Liveness::Alive { .. } => None,
    })
}

/// The thin `main` of the `arena` binary and of `fleet arena`: run, print
/// the report as one JSON line, map errors to a message and exit code 1.
pub fn main_with(args: ArenaArgs) -> std::process::ExitCode {
    fleet_core::process::exit_with("arena", run(args).map(Some))
}
