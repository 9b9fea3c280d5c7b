//! The iceoryx2 services of a fleet: names, settings, nodes, and the
//! housekeeping of dead nodes.
//!
//! Every process opens every service through the one function here that
//! names it, so all of them ask for the same settings (iceoryx2 treats the
//! settings given on open as minimums, and the first process to open a
//! service creates it with its settings). Every name carries the fleet id,
//! and every iceoryx2 file the fleet's own prefix ([`config`],
//! [`crate::isolation`]), so fleets on one machine never see, open or clean
//! up each other's; every service carries the
//! protocol version as an attribute, so processes of different versions
//! refuse each other with a clear error.
//!
//! | service | kind | publishers / notifiers | subscribers / listeners |
//! | --- | --- | --- | --- |
//! | `fleet/ID/perception/I` | pub-sub `Perception` | arena | agent I, monitor |
//! | `fleet/ID/depth/I` | pub-sub `DepthImage` (a profile with a depth camera) | arena | agent I |
//! | `fleet/ID/command` | pub-sub `Command` | every agent | arena, monitor |
//! | `fleet/ID/radio` | pub-sub `RadioMsg` | every agent | every agent, monitor |
//! | `fleet/ID/hello` | pub-sub `Hello` | every agent | arena, launcher |
//! | `fleet/ID/roster` | pub-sub `AgentRoster` | arena | every agent |
//! | `fleet/ID/world` | pub-sub `WorldState` | arena | monitor, launcher |
//! | `fleet/ID/events` | pub-sub `FleetEvent` | arena | launcher, monitor |
//! | `fleet/ID/control` | pub-sub `Control` | launcher, monitor (the live view) | arena |
//! | `fleet/ID/tick` | event | arena | every agent |
//! | `fleet/ID/to-arena` | event | agents (id: robot; a counting agent only for a step's last command, [`crate::wake`]), launcher ([`CONTROL_EVENT`]) | arena |
//! | `fleet/ID/latency` | pub-sub `StepLatency` (with `--latency`) | arena | monitor |
//! | `fleet/ID/monitor` | pub-sub `MonitorStatus` | monitor | arena |
//! | `fleet/ID/to-launcher` | event | arena | launcher |
//! | `fleet/ID/to-monitor` | event (with a monitor) | arena | monitor |
//!
//! The services the monitor records (world, perception, command, radio, latency)
//! give every subscriber a buffer of [`MONITOR_WINDOW`] steps and some:
//! the arena never runs more than that ahead of the monitor, so no sample
//! can be pushed out of the monitor's buffers while it lives.

use crate::isolation;
use crate::wire::{
    AgentRoster, Command, Control, DepthImage, FleetEvent, Hello, MAX_ROBOTS, MonitorStatus, PROTOCOL_VERSION,
    Perception, RadioMsg, StepLatency, WorldState,
};
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::event_id::EventId;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::AttributeVerifier;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::fmt::Debug;

/// The iceoryx2 service variant fleets run on: inter-process, shared memory,
/// with no heap allocation per loaned sample ([`crate::ipc`]).
pub type Ipc = crate::ipc::Service;
pub type PubSub<T> = publish_subscribe::PortFactory<Ipc, T, ()>;
pub type Event = event::PortFactory<Ipc>;

pub use crate::isolation::FLEET_ID_MAX;

/// Agents a service must hold: every robot, and as many replacements whose
/// killed predecessors iceoryx2 has not cleaned up yet.
const AGENT_PORTS: usize = 2 * MAX_ROBOTS;
/// Ports of the other processes: arena, launcher, monitor, and spares for
/// tools that look at a running fleet.
const OTHER_PORTS: usize = 6;
/// Nodes that may open one service.
const MAX_NODES: usize = AGENT_PORTS + OTHER_PORTS;

/// How long a process waits for a connection (or service) that another is
/// still making before it gives up on it ([`config`]): long, because giving
/// up loses the connection for the whole run; only a process killed in the
/// middle of making one makes anybody wait it out.
pub const CREATION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// Steps the arena may run ahead of the monitor's last recorded step before
/// it waits for the monitor (lockstep mode).
pub const MONITOR_WINDOW: u32 = 64;
/// Subscriber buffer (per publisher) on the recorded services: a window of
/// steps, the step in flight, and slack.
const RECORDED_BUFFER: usize = MONITOR_WINDOW as usize + 4;

/// Event id of a tick: a new step's slices are published.
pub const TICK_EVENT: usize = 0;
/// Event id of a tick that tells the agents to exit.
pub const SHUTDOWN_EVENT: usize = 1;
/// Event id on `to-arena` of a control message from the launcher (agents use
/// their robot index).
pub const CONTROL_EVENT: usize = MAX_ROBOTS;
/// Event id on `to-arena` of new monitor progress.
pub const MONITOR_EVENT: usize = MAX_ROBOTS + 1;
/// Event id on `to-monitor` of a step to record, sent after every world
/// state: the monitor records while the fleet runs (on the core time the
/// fleet leaves idle while it waits for its wake-ups) instead of in batches
/// that let the arena run a whole window ahead and stop to wait for it.
/// It costs the arena no system call while the monitor is busy: iceoryx2
/// sends a listener nothing until it has read the last notification.
pub const RECORD_EVENT: usize = 1;
/// Event id on `to-monitor` of an arena waiting for the monitor.
pub const MONITOR_WAIT_EVENT: usize = 2;

/// Why a fleet's services could not be used: every iceoryx2 failure of a
/// fleet process comes back as one of these (binaries add context with
/// `anyhow`).
#[derive(Debug, thiserror::Error)]
pub enum ChannelError {
    #[error("fleet id '{0}' is invalid: use 1-32 letters, digits, '-' or '_'")]
    FleetId(String),
    /// A port of an open service could not be made.
    #[error("iceoryx2: cannot create a {port} on {service}: {detail}")]
    Port { service: String, port: &'static str, detail: String },
    /// Anything else: `what` names the operation and the service.
    #[error("iceoryx2: cannot {what}: {detail}")]
    Iceoryx { what: String, detail: String },
    /// The fleet's own shared memory ([`crate::wake`]): `what` names the
    /// operation and the file.
    #[error("cannot {what}: {detail}")]
    Shared { what: String, detail: String },
}

fn iox<E: Debug>(what: impl Into<String>) -> impl FnOnce(E) -> ChannelError {
    let what = what.into();
    move |e| ChannelError::Iceoryx { what, detail: format!("{e:?}") }
}

/// The error of a failed operation on a port (`what`: "publish on events",
/// say), for `map_err`. Nothing is allocated unless it fails: ports are
/// used every step.
pub fn failed<E: Debug>(what: &'static str) -> impl FnOnce(E) -> ChannelError {
    move |e| ChannelError::Iceoryx { what: what.into(), detail: format!("{e:?}") }
}

fn port_failed<E: Debug>(service: &ServiceName, port: &'static str) -> impl FnOnce(E) -> ChannelError {
    move |e| ChannelError::Port { service: service.as_str().to_string(), port, detail: format!("{e:?}") }
}

pub type Publisher<T> = iceoryx2::port::publisher::Publisher<Ipc, T, ()>;
pub type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>;
pub type Notifier = iceoryx2::port::notifier::Notifier<Ipc>;
pub type Listener = iceoryx2::port::listener::Listener<Ipc>;

/// A publisher on `service`.
pub fn publisher<T: Debug + ZeroCopySend>(service: &PubSub<T>) -> Result<Publisher<T>, ChannelError> {
    service.publisher_builder().create().map_err(port_failed(service.name(), "publisher"))
}

/// A subscriber to `service`.
pub fn subscriber<T: Debug + ZeroCopySend>(service: &PubSub<T>) -> Result<Subscriber<T>, ChannelError> {
    service.subscriber_builder().create().map_err(port_failed(service.name(), "subscriber"))
}

/// A notifier on `service`.
pub fn notifier(service: &Event) -> Result<Notifier, ChannelError> {
    service.notifier_builder().create().map_err(port_failed(service.name(), "notifier"))
}

/// A listener on `service`.
pub fn listener(service: &Event) -> Result<Listener, ChannelError> {
    service.listener_builder().create().map_err(port_failed(service.name(), "listener"))
}

/// Check a fleet id: it becomes part of service and node names.
pub fn validate_fleet_id(id: &str) -> Result<(), ChannelError> {
    if isolation::is_fleet_id(id) { Ok(()) } else { Err(ChannelError::FleetId(id.to_string())) }
}

/// The iceoryx2 configuration of fleet `fleet`'s processes: iceoryx2's
/// defaults, given explicitly so that no process looks for a config file,
/// with three changes.
///
/// - The fleet's own prefix ([`isolation::prefix`], `fleet.ID.`) for every
///   file: a fleet sees, opens and cleans up nothing of another fleet's.
/// - No process cleans up dead nodes on its own when it creates or drops a
///   node or opens a service: the launcher does, after each death it sees
///   ([`cleanup_dead_nodes`]), and removes every file of the fleet by name
///   once its processes are gone. (Many agents starting at once after a
///   kill would otherwise clean the same dead node concurrently, and
///   iceoryx2 0.10 can then leave a half-removed node behind.)
/// - [`CREATION_TIMEOUT`] for opening what another process is still making
///   (iceoryx2's default: 1 s). A publisher and a subscriber make their
///   connection from both ends, and the one that comes second waits for the
///   first to finish; 64 agents, the arena and the monitor making theirs at
///   once on a busy machine can take longer than a second, and iceoryx2
///   0.10 then gives up on that connection for good: it tries again only
///   when the service's list of subscribers (or publishers) changes, which
///   after start-up it does not. (Its `update_connections` retries nothing
///   either: the failed attempt has taken the change.) So every sample of
///   that publisher was lost to that subscriber for the whole run: a
///   recording without the commands of some robots.
///
/// The first call also sets iceoryx2's log level: `IOX2_LOG_LEVEL` if set,
/// else errors only. (Cleaning up a dead node whose details are unreadable
/// falls back to iceoryx2's global config and warns that no config file was
/// found; that is expected here, not worth a line on every run.)
pub fn config(fleet: &str) -> Result<Config, ChannelError> {
    static LOG: std::sync::Once = std::sync::Once::new();
    LOG.call_once(|| set_log_level_from_env_or(LogLevel::Error));
    validate_fleet_id(fleet)?;
    let mut c = Config::default();
    let prefix = isolation::prefix(fleet);
    c.global.prefix = FileName::new(prefix.as_bytes()).map_err(iox(format!("use the prefix '{prefix}'")))?;
    c.global.node.cleanup_dead_nodes_on_creation = false;
    c.global.node.cleanup_dead_nodes_on_destruction = false;
    c.global.service.cleanup_dead_nodes_on_open = false;
    c.global.creation_timeout = CREATION_TIMEOUT;
    Ok(c)
}

/// What runs in a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Launcher,
    Arena,
    Agent(usize),
    Monitor,
}

/// The node name of `role` in fleet `fleet`: `fleet-ID-arena`,
/// `fleet-ID-agent-3`, ...
pub fn node_name(fleet: &str, role: Role) -> String {
    match role {
        Role::Launcher => format!("fleet-{fleet}-launcher"),
        Role::Arena => format!("fleet-{fleet}-arena"),
        Role::Agent(i) => format!("fleet-{fleet}-agent-{i}"),
        Role::Monitor => format!("fleet-{fleet}-monitor"),
    }
}

/// The kernel's name of a process in `role` ([`crate::process::set_name`]):
/// `fleet-arena`, `fleet-agent-3`, `fleet-monitor`; the launcher keeps the
/// name of the command that launched it.
pub fn process_name(role: Role) -> Option<String> {
    match role {
        Role::Launcher => None,
        Role::Arena => Some("fleet-arena".into()),
        Role::Agent(i) => Some(format!("fleet-agent-{i}")),
        Role::Monitor => Some("fleet-monitor".into()),
    }
}

/// Create the node of one fleet process, and name the calling thread after
/// its role ([`process_name`]). Creating a node also removes what dead nodes
/// left behind.
pub fn node(fleet: &str, role: Role) -> Result<Node<Ipc>, ChannelError> {
    validate_fleet_id(fleet)?;
    if let Some(name) = process_name(role) {
        crate::process::set_name(&name);
    }
    let name = node_name(fleet, role);
    let node_name = NodeName::new(&name).map_err(iox(format!("name a node '{name}'")))?;
    // Signals are fleet's own ([`termination_requested`]), not the node's.
    NodeBuilder::new()
        .name(&node_name)
        .config(&config(fleet)?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(iox(format!("create node {name}")))
}

fn service_name(fleet: &str, suffix: &str) -> Result<ServiceName, ChannelError> {
    let name = format!("fleet/{fleet}/{suffix}");
    ServiceName::new(&name).map_err(iox(format!("name the service {name}")))
}

fn protocol() -> Result<AttributeVerifier, ChannelError> {
    let key = "fleet-protocol".try_into().map_err(iox("name the protocol attribute"))?;
    let value = PROTOCOL_VERSION.to_string().as_str().try_into().map_err(iox("write the protocol attribute"))?;
    AttributeVerifier::new().require(&key, &value).map_err(iox("require the protocol attribute"))
}

/// Settings of one publish-subscribe service.
struct PubSubSpec {
    publishers: usize,
    subscribers: usize,
    buffer: usize,
    /// Samples each publisher keeps for subscribers that join later.
    history: usize,
}

fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    fleet: &str,
    suffix: &str,
    spec: PubSubSpec,
) -> Result<PubSub<T>, ChannelError> {
    node.service_builder(&service_name(fleet, suffix)?)
        .publish_subscribe::<T>()
        .max_publishers(spec.publishers)
        .max_subscribers(spec.subscribers)
        .subscriber_max_buffer_size(spec.buffer.max(spec.history))
        .history_size(spec.history)
        .max_nodes(MAX_NODES)
        .open_or_create_with_attributes(&protocol()?)
        .map_err(iox(format!("open the service fleet/{fleet}/{suffix}")))
}

fn events(
    node: &Node<Ipc>,
    fleet: &str,
    suffix: &str,
    notifiers: usize,
    listeners: usize,
) -> Result<Event, ChannelError> {
    node.service_builder(&service_name(fleet, suffix)?)
        .event()
        .max_notifiers(notifiers)
        .max_listeners(listeners)
        .event_id_max_value(MONITOR_EVENT + 1)
        .max_nodes(MAX_NODES)
        .open_or_create_with_attributes(&protocol()?)
        .map_err(iox(format!("open the event service fleet/{fleet}/{suffix}")))
}

/// Robot `robot`'s perception slices.
pub fn perception(node: &Node<Ipc>, fleet: &str, robot: usize) -> Result<PubSub<Perception>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: 4 + OTHER_PORTS, buffer: RECORDED_BUFFER, history: 0 };
    pubsub(node, fleet, &format!("perception/{robot}"), spec)
}

/// Robot `robot`'s depth images (a profile with a depth camera): one per
/// step, read before the step's slice is answered.
pub fn depth(node: &Node<Ipc>, fleet: &str, robot: usize) -> Result<PubSub<DepthImage>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: 4 + OTHER_PORTS, buffer: 4, history: 0 };
    pubsub(node, fleet, &format!("depth/{robot}"), spec)
}

/// Every robot's motor commands, to the arena.
pub fn commands(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<Command>, ChannelError> {
    // Real-time mode can leave a late command queued beside the next one.
    pubsub(
        node,
        fleet,
        "command",
        PubSubSpec { publishers: AGENT_PORTS, subscribers: OTHER_PORTS, buffer: RECORDED_BUFFER, history: 0 },
    )
}

/// The radio: every agent publishes and subscribes.
pub fn radio(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<RadioMsg>, ChannelError> {
    let spec = PubSubSpec {
        publishers: AGENT_PORTS,
        subscribers: AGENT_PORTS + OTHER_PORTS,
        buffer: RECORDED_BUFFER,
        history: 0,
    };
    pubsub(node, fleet, "radio", spec)
}

/// Agents announcing themselves to the arena.
pub fn hello(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<Hello>, ChannelError> {
    // An agent may announce itself before the arena subscribes: keep it.
    pubsub(
        node,
        fleet,
        "hello",
        PubSubSpec { publishers: AGENT_PORTS, subscribers: OTHER_PORTS, buffer: 4, history: 1 },
    )
}

/// Which process is whose agent, from the arena ([`AgentRoster`]): the
/// latest is kept for an agent that starts later.
pub fn roster(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<AgentRoster>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: AGENT_PORTS + OTHER_PORTS, buffer: 4, history: 1 };
    pubsub(node, fleet, "roster", spec)
}

/// The world state after every step.
pub fn world(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<WorldState>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: OTHER_PORTS, buffer: RECORDED_BUFFER, history: 0 };
    pubsub(node, fleet, "world", spec)
}

/// Lifecycle and fault events.
pub fn fleet_events(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<FleetEvent>, ChannelError> {
    pubsub(node, fleet, "events", PubSubSpec { publishers: 2, subscribers: OTHER_PORTS, buffer: 1024, history: 0 })
}

/// The launcher's messages to the arena (and the live view's). The
/// launcher says which process each agent is as it starts it, before the
/// arena may have subscribed: a history of the start-up's worth of them.
pub fn control(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<Control>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: OTHER_PORTS, buffer: 2 * MAX_ROBOTS, history: 2 * MAX_ROBOTS };
    pubsub(node, fleet, "control", spec)
}

/// Arena to monitor: each step's latency samples, when profiling.
pub fn latency(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<StepLatency>, ChannelError> {
    let spec = PubSubSpec { publishers: 2, subscribers: OTHER_PORTS, buffer: RECORDED_BUFFER, history: 0 };
    pubsub(node, fleet, "latency", spec)
}

/// The monitor's progress, for the arena.
pub fn monitor_status(node: &Node<Ipc>, fleet: &str) -> Result<PubSub<MonitorStatus>, ChannelError> {
    pubsub(node, fleet, "monitor", PubSubSpec { publishers: 2, subscribers: OTHER_PORTS, buffer: 4, history: 1 })
}

/// Arena to agents: a step's slices are out ([`TICK_EVENT`]), or exit
/// ([`SHUTDOWN_EVENT`]).
pub fn tick(node: &Node<Ipc>, fleet: &str) -> Result<Event, ChannelError> {
    events(node, fleet, "tick", 2, AGENT_PORTS + OTHER_PORTS)
}

/// Agents (event id: robot index) and the launcher ([`CONTROL_EVENT`]) to the arena.
pub fn to_arena(node: &Node<Ipc>, fleet: &str) -> Result<Event, ChannelError> {
    events(node, fleet, "to-arena", AGENT_PORTS + OTHER_PORTS, 2)
}

/// Arena to launcher: new events to read.
pub fn to_launcher(node: &Node<Ipc>, fleet: &str) -> Result<Event, ChannelError> {
    events(node, fleet, "to-launcher", 2, OTHER_PORTS)
}

/// Arena to monitor: a step to record ([`RECORD_EVENT`]), or the arena waits
/// for the monitor ([`MONITOR_WAIT_EVENT`]). The monitor has an event of its
/// own so that these wake no other process.
pub fn to_monitor(node: &Node<Ipc>, fleet: &str) -> Result<Event, ChannelError> {
    events(node, fleet, "to-monitor", 2, OTHER_PORTS)
}

/// How a process waits for its next input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitMode {
    /// Block on iceoryx2 events: no core is busy while waiting (the default).
    Event,
    /// Poll for this long before blocking: for machines with a core to
    /// spare, it saves the cost of waking a sleeping core.
    SpinThenBlock(std::time::Duration),
}

impl std::str::FromStr for WaitMode {
    type Err = String;
    /// `event`, or `spin:MICROS` (for example `spin:200`).
    fn from_str(s: &str) -> Result<WaitMode, String> {
        if s == "event" {
            return Ok(WaitMode::Event);
        }
        let micros = s
            .strip_prefix("spin:")
            .and_then(|us| us.parse::<u64>().ok())
            .filter(|&us| (1..=1_000_000).contains(&us))
            .ok_or_else(|| {
                format!("wait mode '{s}' is neither 'event' nor 'spin:MICROS' with 1-1000000 microseconds")
            })?;
        Ok(WaitMode::SpinThenBlock(std::time::Duration::from_micros(micros)))
    }
}

impl std::fmt::Display for WaitMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WaitMode::Event => f.write_str("event"),
            WaitMode::SpinThenBlock(d) => write!(f, "spin:{}", d.as_micros()),
        }
    }
}

/// Poll `ready` for up to `budget`; true as soon as it holds.
pub fn spin_until(budget: std::time::Duration, mut ready: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    loop {
        if ready() {
            return true;
        }
        if start.elapsed() >= budget {
            return false;
        }
        std::hint::spin_loop();
    }
}

/// SIGINT or SIGTERM seen by [`on_termination`].
static TERMINATION: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_termination(_: libc::c_int) {
    // Only an atomic store: all a signal handler may do.
    TERMINATION.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Make SIGINT and SIGTERM ask this process to end ([`termination_requested`])
/// instead of ending it. Call it first thing in every fleet process: a
/// signal that comes before is the default's (the process ends), and one
/// that comes after is never lost.
///
/// iceoryx2 0.10 has handlers of its own, installed the first time it is
/// used, and it forgets a signal it has caught whenever it creates a
/// zeroed segment (it resets its last-signal slot around the memset): a
/// Ctrl-C during start-up went unseen. So its handlers are installed first
/// (that happens once per process), and ours then replace them for these
/// two signals; its others (SIGBUS while zeroing a segment) stay.
pub fn handle_termination() {
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
        for signal in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed sigaction with a handler that only stores an
            // atomic, and an empty mask. SA_RESTART: a system call the signal
            // interrupts is carried on, so that iceoryx2 does not fail a
            // segment it is making with `Interrupt` (ppoll, where fleet
            // waits, returns at once all the same: it is never restarted).
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_termination as *const () as libc::sighandler_t;
                action.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut action.sa_mask);
                libc::sigaction(signal, &action, std::ptr::null_mut());
            }
        }
        // One that came while iceoryx2's handlers were the only ones is
        // in iceoryx2's slot.
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            TERMINATION.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    });
}

/// Whether SIGINT or SIGTERM asked this process to end since
/// [`handle_termination`] (which the first call makes sure of); once seen,
/// a request stays seen.
pub fn termination_requested() -> bool {
    handle_termination();
    TERMINATION.load(std::sync::atomic::Ordering::Relaxed)
}

/// Block on `listener` for up to `timeout`, and hand every event id that
/// woke it to `on`. A signal ends the wait early; whether it asked the
/// process to end is [`termination_requested`]'s to say (a signal that
/// lands after the caller's look and before the poll is seen when the wait
/// ends, at the latest after `timeout`).
///
/// This is how every fleet process waits, the cheapest way iceoryx2 0.10
/// allows: iceoryx2's own look at what has come (a non-blocking read), and
/// only if nothing has, `ppoll` on the listener's socket and another look.
/// (A WaitSet allocates on every wait; the listener's own timed wait
/// switches its socket between blocking and non-blocking and sets a
/// timeout each time: two or three system calls more per wake-up.)
///
/// The first look is not optional. iceoryx2 sends a notification's datagram
/// only to a listener it believes has read the last one; a read that takes
/// the datagram of a notifier still between its send and its bookkeeping
/// leaves that belief standing with nothing on the socket, and from then
/// on no notifier sends anything. Only iceoryx2's read clears it: a bare
/// `ppoll` would sleep out every timeout.
pub fn wait_on(
    listener: &Listener,
    timeout: std::time::Duration,
    mut on: impl FnMut(EventId),
) -> Result<(), ChannelError> {
    let mut woken = false;
    take(listener, |id| {
        woken = true;
        on(id)
    })?;
    // The socket takes its timeout in whole microseconds: a shorter wait only looks.
    if woken || timeout < std::time::Duration::from_micros(1) {
        return Ok(());
    }
    // SAFETY: the listener owns its socket for as long as it lives, and
    // `poll` only looks at it.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut poll = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    let wait = libc::timespec {
        tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    let ready = unsafe { libc::ppoll(&mut poll, 1, &wait, std::ptr::null()) };
    if ready < 0 {
        let e = std::io::Error::last_os_error();
        return match e.kind() {
            std::io::ErrorKind::Interrupted => Ok(()),
            _ => Err(ChannelError::Iceoryx { what: "wait for an event".into(), detail: e.to_string() }),
        };
    }
    if poll.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0 {
        let detail = format!("the listener's socket reports poll events {:#x}", poll.revents);
        return Err(ChannelError::Iceoryx { what: "wait for an event".into(), detail });
    }
    if ready > 0 {
        take(listener, on)?;
    }
    Ok(())
}

/// Take the notifications `listener` has already received, without waiting.
fn take(listener: &Listener, mut on: impl FnMut(EventId)) -> Result<(), ChannelError> {
    use iceoryx2::port::listener::ListenerWaitError;
    match listener.try_wait(|e| on(e.id)) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(iox("read events")(e)),
    }
}

/// Loan a sample of `publisher` with every byte of its payload zero, to be
/// filled in place.
///
/// # Safety
/// All-zero bytes must be a valid `T` (true of the wire's payloads: plain
/// numbers and arrays of them).
pub unsafe fn loan_zeroed<T: Debug + ZeroCopySend>(
    publisher: &Publisher<T>,
) -> Result<iceoryx2::sample_mut::SampleMut<Ipc, T, ()>, ChannelError> {
    // The error is made only on failure: this runs every step.
    let mut sample = publisher.loan_uninit().map_err(failed("loan a sample"))?;
    // SAFETY: the caller vouches that zero bytes are a valid T.
    unsafe {
        sample.payload_mut().as_mut_ptr().write_bytes(0, 1);
        Ok(sample.assume_init())
    }
}

/// An event id as iceoryx2 wants it.
pub fn event_id(id: usize) -> EventId {
    EventId::new(id)
}

/// The process that made the publisher of a sample (iceoryx2 0.10 makes
/// a port's id from its maker's pid, its creation time and a counter,
/// [`iceoryx2_bb_posix::unique_system_id::UniqueSystemId`]): who a sample
/// comes from, read without a system call. A process that uses iceoryx2
/// cannot make a port in another's name; one that writes into the shared
/// memory itself can write anything (docs/runtime.md, "Trust").
pub fn publisher_pid(id: iceoryx2::identifiers::UniquePublisherId) -> u32 {
    iceoryx2_bb_posix::unique_system_id::UniqueSystemId::from(id.value()).pid().value() as u32
}

/// The state of one named node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Liveness {
    Alive { pid: u32 },
    Dead,
    Absent,
}

/// Look up the node of `role` in fleet `fleet`.
pub fn liveness(fleet: &str, role: Role) -> Result<Liveness, ChannelError> {
    let name = node_name(fleet, role);
    let name = name.as_str();
    let mut found = Liveness::Absent;
    Node::<Ipc>::list(&config(fleet)?, |state| {
        match &state {
            NodeState::Alive(view) => {
                if let Some(d) = view.details().as_ref().filter(|d| d.name().as_str() == name) {
                    found = Liveness::Alive { pid: d.process_id().value() as u32 };
                    return CallbackProgression::Stop;
                }
            }
            NodeState::Dead(view) => {
                if view.details().as_ref().is_some_and(|d| d.name().as_str() == name) {
                    found = Liveness::Dead;
                    return CallbackProgression::Stop;
                }
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    // The error is made only on failure: an idle agent asks this often.
    .map_err(failed("list nodes"))?;
    Ok(found)
}

/// Remove what fleet `fleet`'s dead nodes left behind, through iceoryx2's
/// own clean-up, for up to `patience`; returns the names of the nodes
/// cleaned, or `None` if the clean-up did not end in time.
///
/// iceoryx2 0.10 waits without end on a segment a process was killed in
/// the middle of making (it opens it until its permissions say it is
/// done), so the clean-up runs on a thread of its own: a launcher that has
/// waited long enough carries on (the fleet's services have room for the
/// uncleaned ports of a robot's replacements), and the thread ends when the
/// launcher removes the fleet's files by name after the run.
pub fn cleanup_dead_nodes(fleet: &str, patience: std::time::Duration) -> Result<Option<Vec<String>>, ChannelError> {
    let config = config(fleet)?;
    let (done, cleaned) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("iceoryx2-cleanup".into())
        .spawn(move || {
            let _ = done.send(remove_dead_nodes(&config));
        })
        .map_err(|e| ChannelError::Iceoryx {
            what: "start the clean-up of dead nodes".into(),
            detail: e.to_string(),
        })?;
    match cleaned.recv_timeout(patience) {
        Ok(result) => result.map(Some),
        Err(_) => Ok(None),
    }
}

fn remove_dead_nodes(config: &Config) -> Result<Vec<String>, ChannelError> {
    let mut dead = Vec::new();
    Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let name = view.details().as_ref().map(|d| d.name().as_str().to_string()).unwrap_or_default();
            dead.push((name, view));
        }
        CallbackProgression::Continue
    })
    .map_err(iox("list nodes"))?;
    let mut cleaned = Vec::new();
    for (name, view) in dead {
        // Another process may be cleaning the same node; either way it ends up gone.
        if view.blocking_remove_stale_resources(std::time::Duration::from_secs(2)).is_ok() {
            cleaned.push(name);
        }
    }
    Ok(cleaned)
}

/// What of fleet `fleet` exists in iceoryx2 right now: node names (with
/// "(dead)" for dead ones) and service names.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FleetResources {
    pub nodes: Vec<String>,
    pub services: Vec<String>,
}

impl FleetResources {
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty() && self.services.is_empty()
    }
}

/// List fleet `fleet`'s nodes and services, sorted.
pub fn fleet_resources(fleet: &str) -> Result<FleetResources, ChannelError> {
    let node_prefix = format!("fleet-{fleet}-");
    let service_prefix = format!("fleet/{fleet}/");
    let mut r = FleetResources::default();
    let config = config(fleet)?;
    Node::<Ipc>::list(&config, |state| {
        let (view_name, dead) = match &state {
            NodeState::Alive(v) => (v.details().as_ref().map(|d| d.name().as_str().to_string()), false),
            NodeState::Dead(v) => (v.details().as_ref().map(|d| d.name().as_str().to_string()), true),
            _ => (None, false),
        };
        if let Some(name) = view_name.filter(|n| n.starts_with(&node_prefix)) {
            r.nodes.push(if dead { format!("{name} (dead)") } else { name });
        }
        CallbackProgression::Continue
    })
    .map_err(iox("list nodes"))?;
    Ipc::list(&config, |s| {
        let name = s.static_details.name().as_str().to_string();
        if name.starts_with(&service_prefix) {
            r.services.push(name);
        }
        CallbackProgression::Continue
    })
    .map_err(iox("list services"))?;
    r.nodes.sort();
    r.services.sort();
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fleet_ids_are_checked() {
        assert!(validate_fleet_id("run-42_a").is_ok());
        for bad in ["", "a/b", "has space", &"x".repeat(33)] {
            let e = validate_fleet_id(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn wait_modes_parse() {
        assert_eq!("event".parse::<WaitMode>(), Ok(WaitMode::Event));
        assert_eq!("spin:200".parse::<WaitMode>(), Ok(WaitMode::SpinThenBlock(std::time::Duration::from_micros(200))));
        assert_eq!("spin:200".parse::<WaitMode>().unwrap().to_string(), "spin:200");
        for bad in ["spin", "spin:0", "spin:x", "busy"] {
            assert!(bad.parse::<WaitMode>().unwrap_err().contains(bad));
        }
    }

    #[test]
    fn names_carry_the_fleet_id() {
        assert_eq!(node_name("t1", Role::Agent(3)), "fleet-t1-agent-3");
        assert_eq!(node_name("t1", Role::Arena), "fleet-t1-arena");
    }

    #[test]
    fn process_names_fit_the_kernel_and_differ() {
        let mut names: Vec<String> =
            (0..crate::wire::MAX_ROBOTS).filter_map(|i| process_name(Role::Agent(i))).collect();
        names.extend([Role::Arena, Role::Monitor].into_iter().filter_map(process_name));
        assert!(names.iter().all(|n| n.len() <= 15), "{names:?}");
        let count = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), count);
        assert_eq!(process_name(Role::Launcher), None);
    }

    /// Services sized for a full fleet open, carry samples, and leave
    /// nothing behind.
    #[test]
    fn services_open_for_a_full_fleet_and_clean_up() {
        let fleet = format!("unit{}", std::process::id());
        let claim = isolation::Claim::take(&fleet, std::time::Duration::ZERO).unwrap();
        {
            let node = node(&fleet, Role::Arena).unwrap();
            let radio = radio(&node, &fleet).unwrap();
            // Each connection costs a file handle, so one process holding
            // both ends of many is far dearer than a fleet, where every agent
            // has one publisher and one subscriber; the e2e tests run 64 agents.
            let publishers: Vec<_> = (0..24).map(|_| radio.publisher_builder().create().unwrap()).collect();
            let subscribers: Vec<_> = (0..24).map(|_| radio.subscriber_builder().create().unwrap()).collect();
            publishers[3].send_copy(RadioMsg { sender: 3, ..RadioMsg::default() }).unwrap();
            assert!(subscribers.iter().all(|s| s.receive().unwrap().is_some_and(|m| m.payload().sender == 3)));
            let _ =
                (perception(&node, &fleet, 0).unwrap(), commands(&node, &fleet).unwrap(), tick(&node, &fleet).unwrap());
            let r = fleet_resources(&fleet).unwrap();
            assert_eq!(r.nodes, vec![format!("fleet-{fleet}-arena")]);
            assert!(r.services.contains(&format!("fleet/{fleet}/radio")), "{r:?}");
            assert_eq!(liveness(&fleet, Role::Arena).unwrap(), Liveness::Alive { pid: std::process::id() });
        }
        assert!(fleet_resources(&fleet).unwrap().is_empty());
        assert_eq!(liveness(&fleet, Role::Arena).unwrap(), Liveness::Absent);
        // What iceoryx2 keeps of a prefix for good (its global management
        // segment) goes with the fleet's files.
        claim.wipe();
        assert_eq!(isolation::files(&fleet), Vec::<std::path::PathBuf>::new());
    }
}
