//! The monitor process: records a running fleet from its iceoryx2 services
//! into MCAP, through the same [`Recording`] feed as `fleet sim --record`.
//!
//! It subscribes to the world state, every robot's perception slices, the
//! commands, the radio and the fleet's events, then tells the arena it is
//! ready. It wakes when the arena tells it something on its own event (a
//! step to record, after every world state; or that the arena waits for
//! it), and at the latest `--poll-ms` after its last look (blocking on its
//! one listener, as the arena and the agents do), takes everything that
//! has arrived, and feeds it in step order:
//! first it takes the world states that are there, then everything else,
//! which then holds every message published before those world states. After
//! each round it publishes how far it has recorded; in lockstep the arena
//! never runs more than `MONITOR_WINDOW` steps ahead of that, so with
//! buffers of that size nothing is pushed out (any gap is found and
//! reported). It closes a chunk at least every `--flush-ms`, so that a
//! killed monitor leaves a file readable up to then.
//!
//! It ends when the run's end is recorded, when the arena dies (recording
//! what it has), or shortly after SIGINT/SIGTERM; it then writes the summary
//! and prints one JSON line: where the file is, the counts, the gaps.

use crate::live::Live;
use crate::origins::Origins;
use crate::recorder::Compression;
use crate::recording::{Recording, RecordingSummary};
use anyhow::{Context, Result};
use clap::Args;
use fleet_arena::outcome::scenario_of;
use fleet_core::channels::{
    self, ChannelError, Ipc, Listener, Liveness, MONITOR_EVENT, MONITOR_WAIT_EVENT, Notifier, Publisher, Role,
    Subscriber, event_id,
};
use fleet_core::config::Setup;
use fleet_core::wire::{
    AgentRoster, Command, Control, FleetEvent, MonitorStatus, Perception, RadioMsg, StepLatency, WorldState,
};
use iceoryx2::prelude::Node;
use serde::{Deserialize, Serialize};
use std::io::BufWriter;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// How long the monitor goes on after SIGINT/SIGTERM, for the run's end.
const TERMINATION_GRACE: Duration = Duration::from_secs(2);
/// Quiet time after which the monitor asks whether the arena still lives.
const IDLE_CHECK: Duration = Duration::from_millis(200);

/// The options of the monitor process.
#[derive(Args, Debug, Clone)]
pub struct MonitorArgs {
    /// The fleet to record.
    #[arg(long)]
    pub fleet_id: String,
    /// The run setup written by the launcher.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// The MCAP file to write (none: a live view only, `--live`).
    #[arg(long, value_name = "FILE", required_unless_present = "live")]
    pub out: Option<PathBuf>,
    /// Serve the fleet live over the Foxglove WebSocket protocol at this
    /// address (port 0: one the system picks; the address and the services'
    /// token are printed, on stderr and as a JSON line on stdout).
    #[arg(long, value_name = "ADDR")]
    pub live: Option<std::net::SocketAddr>,
    /// Serve the live view on an address that is not loopback.
    #[arg(long, requires = "live")]
    pub live_expose: bool,
    /// Let browser pages of this origin connect to the live view, besides
    /// the Foxglove and Lichtblick apps'.
    #[arg(long, value_name = "ORIGIN", requires = "live")]
    pub live_origin: Vec<String>,
    /// Chunk compression: zstd, lz4 or none.
    #[arg(long, default_value = "zstd")]
    pub compression: Compression,
    /// The fleet runs in real time: a command may come after its step, so a
    /// missing command is not a gap.
    #[arg(long)]
    pub realtime: bool,
    /// The longest time between two looks for new messages, in ms.
    #[arg(long, default_value_t = 5)]
    pub poll_ms: u64,
    /// Close a chunk at least this often, in ms: a killed monitor loses at
    /// most this much.
    #[arg(long, default_value_t = 1000)]
    pub flush_ms: u64,
    /// How long to wait for the arena, in seconds.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// CPU priority: `low` (nice 10: the control loop's processes come
    /// first, and the arena's window makes the monitor catch up when they
    /// wait; a tenth of a core even on a machine busy with other work) or
    /// `normal`.
    #[arg(long, default_value = "low")]
    pub priority: Priority,
    /// The fleet profiles latency: record each step's samples.
    #[arg(long)]
    pub latency: bool,
    /// Record every perception slice (`/perception`) too. Without it they
    /// are checked for gaps but not written: `fleet replay FILE
    /// --perception` derives them from the rest of a lockstep recording.
    #[arg(long)]
    pub record_perception: bool,
}

/// The monitor's CPU priority.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Priority {
    Low,
    Normal,
}

/// The nice value of a low-priority monitor: below the fleet, but not so far
/// that a machine busy with other work (parallel test runs, sweeps) starves
/// it (nice 19 gets about 1.5 % of a contended core, nice 10 about 10 %).
const LOW_NICE: i32 = 10;

/// Give this process a low priority. Failing is not fatal: the monitor
/// then records at normal priority and says so.
fn lower_priority() {
    // SAFETY: a plain system call on this process.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, LOW_NICE) } != 0 {
        fleet_core::say!("monitor: cannot lower its priority; it records at normal priority");
    }
}

/// Where the live view is served, and the token its services take: one
/// JSON line on stdout as soon as it serves (before [`MonitorReport`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveView {
    /// `ws://HOST:PORT`, the port chosen.
    pub url: String,
    /// What every service request carries as `"token"`.
    pub token: String,
}

/// What the monitor reports when it is done (one JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonitorReport {
    /// The recording (none: a live view only).
    pub path: Option<PathBuf>,
    pub bytes: u64,
    #[serde(flatten)]
    pub summary: RecordingSummary,
    /// Why it stopped before the run's end, if it did.
    pub cut_short: Option<String>,
}

/// Record fleet `--fleet-id` until its run is over.
pub fn run(args: MonitorArgs) -> Result<MonitorReport> {
    let files = args.out.as_ref().map(|out| (crate::partial_path(out, &args.fleet_id), out.clone()));
    let state = std::sync::Arc::new(AtomicU8::new(STARTING));
    watch_launcher(fleet_core::process::parent(), files.clone(), state.clone());
    let result = record(args, files.as_ref().map(|(partial, _)| partial.as_path()), &state);
    if let Some((partial, _)) = &files
        && result.is_err()
        && state.load(Ordering::SeqCst) == STARTING
    {
        // Nothing was recorded: no half-made file is left beside the target.
        let _ = std::fs::remove_file(partial);
    }
    state.store(DONE, Ordering::SeqCst);
    result
}

/// The monitor's progress, for [`watch_launcher`].
const STARTING: u8 = 0;
const RECORDING: u8 = 1;
const DONE: u8 = 2;
/// How long a monitor whose launcher died may take to close its file
/// before its watch ends the process.
const ORPHAN_GRACE: Duration = Duration::from_millis(500);
/// How often the watch looks at the launcher.
const ORPHAN_CHECK: Duration = Duration::from_millis(100);

/// A thread that ends this process if its launcher (`parent`) dies and the
/// monitor does not end by itself soon after. The recording loop notices a
/// dead launcher itself and closes the file; this is for a monitor stuck in
/// iceoryx2 (opening a segment a killed arena left half made waits for
/// ever): what it has recorded is put in place (readable up to its last
/// complete chunk), a file with nothing in it is removed, and it exits.
/// `files`: the partial file and its target, when the monitor records.
fn watch_launcher(parent: u32, files: Option<(PathBuf, PathBuf)>, state: std::sync::Arc<AtomicU8>) {
    let watch = move || {
        while !fleet_core::process::orphaned(parent) {
            if state.load(Ordering::SeqCst) == DONE {
                return;
            }
            std::thread::sleep(ORPHAN_CHECK);
        }
        std::thread::sleep(ORPHAN_GRACE);
        match (state.load(Ordering::SeqCst), &files) {
            (DONE, _) => return,
            (RECORDING, Some((partial, target))) => {
                let _ = crate::publish(partial, target);
            }
            (_, Some((partial, _))) => {
                let _ = std::fs::remove_file(partial);
            }
            (_, None) => {}
        }
        fleet_core::say!(
            "monitor: its launcher died and it did not finish within {} ms; exits",
            ORPHAN_GRACE.as_millis()
        );
        // SAFETY: ends the process at once, as a signal would; the main
        // thread may be stuck and must not run destructors beside this.
        unsafe { libc::_exit(1) };
    };
    let _ = std::thread::Builder::new().name("launcher-watch".into()).spawn(watch);
}

type Rec = Recording<Sink>;

/// Where the recording goes: its file, or nowhere (a live view only: the
/// recording's bookkeeping and encodings are the live view's too).
enum Sink {
    File(BufWriter<std::fs::File>),
    Discard { pos: u64, len: u64 },
}

impl std::io::Write for Sink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        match self {
            Sink::File(f) => f.write(b),
            Sink::Discard { pos, len } => {
                *pos += b.len() as u64;
                *len = (*len).max(*pos);
                Ok(b.len())
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::File(f) => f.flush(),
            Sink::Discard { .. } => Ok(()),
        }
    }
}

impl std::io::Seek for Sink {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        use std::io::SeekFrom;
        match self {
            Sink::File(f) => f.seek(to),
            Sink::Discard { pos, len } => {
                let at = match to {
                    SeekFrom::Start(n) => Some(n),
                    SeekFrom::End(d) => len.checked_add_signed(d),
                    SeekFrom::Current(d) => pos.checked_add_signed(d),
                };
                *pos = at.ok_or_else(|| std::io::Error::other("seek before the start"))?;
                Ok(*pos)
            }
        }
    }
}

/// The monitor's ports on its fleet, opened with one error path.
struct Ports {
    world_in: Subscriber<WorldState>,
    events_in: Subscriber<FleetEvent>,
    commands_in: Subscriber<Command>,
    radio_in: Subscriber<RadioMsg>,
    /// Who speaks for each robot, from the arena: what is recorded of
    /// commands and radio messages ([`Origins`]).
    roster_in: Subscriber<AgentRoster>,
    latency_in: Option<Subscriber<StepLatency>>,
    slices_in: Vec<Subscriber<Perception>>,
    status_out: Publisher<MonitorStatus>,
    /// With `--live`: the live view's controls, to the arena.
    control_out: Option<Publisher<Control>>,
    to_arena: Notifier,
    woken: Listener,
}

impl Ports {
    fn open(node: &Node<Ipc>, fleet: &str, robots: usize, latency: bool, live: bool) -> Result<Ports, ChannelError> {
        let latency_in = latency.then(|| channels::subscriber(&channels::latency(node, fleet)?)).transpose()?;
        let control_out = live.then(|| channels::publisher(&channels::control(node, fleet)?)).transpose()?;
        Ok(Ports {
            world_in: channels::subscriber(&channels::world(node, fleet)?)?,
            events_in: channels::subscriber(&channels::fleet_events(node, fleet)?)?,
            commands_in: channels::subscriber(&channels::commands(node, fleet)?)?,
            radio_in: channels::subscriber(&channels::radio(node, fleet)?)?,
            roster_in: channels::subscriber(&channels::roster(node, fleet)?)?,
            latency_in,
            slices_in: (0..robots)
                .map(|i| channels::subscriber(&channels::perception(node, fleet, i)?))
                .collect::<Result<Vec<_>, ChannelError>>()?,
            status_out: channels::publisher(&channels::monitor_status(node, fleet)?)?,
            control_out,
            to_arena: channels::notifier(&channels::to_arena(node, fleet)?)?,
            woken: channels::listener(&channels::to_monitor(node, fleet)?)?,
        })
    }

    /// Tell the arena how far the recording has come.
    fn publish(&self, rec: &Rec) -> Result<()> {
        let status = MonitorStatus {
            recorded: rec.closed().unwrap_or(MonitorStatus::NOTHING),
            gaps: rec.gaps().min(u32::MAX as u64) as u32,
            ready: 1,
            _pad: [0; 3],
        };
        self.status_out.send_copy(status).map_err(channels::failed("publish the monitor's status"))?;
        Ok(())
    }

    /// Send the live view's accepted requests to the arena.
    fn forward(&self, live: &Live) -> Result<()> {
        let Some(out) = &self.control_out else { return Ok(()) };
        let mut sent = false;
        for c in live.requests() {
            out.send_copy(c).map_err(channels::failed("send a live control to the arena"))?;
            sent = true;
        }
        if sent {
            let notify = self.to_arena.notify_with_custom_event_id(event_id(channels::CONTROL_EVENT));
            notify.map_err(channels::failed("notify the arena"))?;
        }
        Ok(())
    }

    fn take_roster(&self, origins: &mut Origins) -> Result<()> {
        while let Some(s) = self.roster_in.receive().map_err(channels::failed("receive the roster"))? {
            origins.roster(s.header().publisher_id(), s.payload());
        }
        Ok(())
    }

    /// [`Origins::agent_sent`], with the roster taken again for an agent
    /// starting: the arena publishes the roster that names it before that
    /// agent can send anything, but it may have come after this round's look.
    fn agent_sent(
        &self,
        origins: &mut Origins,
        id: iceoryx2::identifiers::UniquePublisherId,
        robot: u32,
        what: &str,
    ) -> Result<bool> {
        if let Some(ok) = origins.agent_sent(id, robot, what) {
            return Ok(ok);
        }
        self.take_roster(origins)?;
        Ok(origins.agent_sent(id, robot, what).unwrap_or(false))
    }

    /// Take everything that has arrived and feed it in step order: the
    /// world states first (into `worlds`), then everything else, which then
    /// holds every message published before those world states, then the
    /// world states. The live view, if any, picks its frame's step before
    /// anything is fed, and sees every event. Only what the arena and each
    /// robot's agent sent is taken ([`Origins`]); the roster first, which
    /// the arena publishes before an agent it names can send anything.
    /// Returns how many messages came.
    fn take(
        &self,
        rec: &mut Rec,
        worlds: &mut Vec<WorldState>,
        origins: &mut Origins,
        mut live: Option<&mut Live>,
    ) -> Result<usize> {
        worlds.clear();
        let robots = self.slices_in.len();
        self.take_roster(origins)?;
        while let Some(s) = self.world_in.receive().map_err(channels::failed("receive a world state"))? {
            if origins.arena_sent(s.header().publisher_id(), "world state") {
                worlds.push(*s.payload());
            }
        }
        if let Some(live) = live.as_deref_mut() {
            live.pick(worlds, Instant::now());
        }
        let mut got = worlds.len();
        while let Some(s) = self.events_in.receive().map_err(channels::failed("receive an event"))? {
            if !origins.arena_sent(s.header().publisher_id(), "fleet event") {
                continue;
            }
            rec.event(s.payload())?;
            if let Some(live) = live.as_deref_mut() {
                live.event(s.payload());
            }
            got += 1;
        }
        for sub in &self.slices_in {
            while let Some(s) = sub.receive().map_err(channels::failed("receive a slice"))? {
                if !origins.arena_sent(s.header().publisher_id(), "perception slice") {
                    continue;
                }
                rec.perception(s.payload())?;
                got += 1;
            }
        }
        while let Some(s) = self.radio_in.receive().map_err(channels::failed("receive a radio message"))? {
            // A sender that is no robot is the radio's to refuse, and the
            // recording's to say (`Recording::radio`).
            let sender = s.payload().sender;
            if (sender as usize) < robots
                && !self.agent_sent(origins, s.header().publisher_id(), sender, "radio message")?
            {
                continue;
            }
            rec.radio(s.payload())?;
            got += 1;
        }
        while let Some(s) = self.commands_in.receive().map_err(channels::failed("receive a command"))? {
            if !self.agent_sent(origins, s.header().publisher_id(), s.payload().robot, "command")? {
                continue;
            }
            rec.command(s.payload())?;
            got += 1;
        }
        if let Some(sub) = &self.latency_in {
            while let Some(s) = sub.receive().map_err(channels::failed("receive latency samples"))? {
                if !origins.arena_sent(s.header().publisher_id(), "latency sample") {
                    continue;
                }
                rec.latency(s.payload())?;
                got += 1;
            }
        }
        for s in worlds.iter() {
            rec.world(s)?;
        }
        Ok(got)
    }
}

/// Why the arena can no longer be recorded, if it cannot: dead, gone after
/// it was seen, or never there within `--startup-timeout`.
fn arena_lost(fleet: &str, seen: &mut bool, started: Instant, startup_timeout: u64) -> Result<Option<String>> {
    Ok(match channels::liveness(fleet, Role::Arena)? {
        Liveness::Alive { .. } => {
            *seen = true;
            None
        }
        Liveness::Dead => Some("the arena died".to_string()),
        Liveness::Absent if *seen => Some("the arena is gone".to_string()),
        Liveness::Absent if started.elapsed() > Duration::from_secs(startup_timeout) => {
            Some(format!("no arena after {startup_timeout} s"))
        }
        Liveness::Absent => None,
    })
}

fn record(args: MonitorArgs, partial: Option<&Path>, state: &AtomicU8) -> Result<MonitorReport> {
    // First: from here SIGINT and SIGTERM close the recording instead of ending the process.
    channels::handle_termination();
    // Before the live view's threads start: they inherit it.
    if args.priority == Priority::Low {
        lower_priority();
    }
    let setup = Setup::from_file(&args.setup)?;
    let fleet = args.fleet_id.as_str();
    let scenario = scenario_of(&setup).context("cannot generate the world")?;
    // The launcher that started this monitor; a new parent means it died.
    let launcher = fleet_core::process::parent();
    // Bound first: an address in use fails the launch before the fleet runs.
    let access = crate::live::gate::Access { expose: args.live_expose, origins: args.live_origin.clone() };
    let live = args.live.map(|addr| Live::serve(addr, access, fleet, &setup, &scenario)).transpose()?;
    if let Some(live) = &live {
        // Said even to a quiet launcher: without it nobody can connect.
        let view = LiveView { url: format!("ws://{}", live.addr()), token: live.token().to_string() };
        fleet_core::say!("monitor: live view of fleet {fleet} on {}", view.url);
        fleet_core::say!(
            "monitor: its services take \"token\": \"{}\" in every request (kill: {{\"token\": \"{}\", \"robot\": 0}}); watching needs none",
            view.token,
            view.token
        );
        println!("{}", serde_json::to_string(&view).context("cannot encode the live view's address")?);
    }
    let (sink, compression) = match partial {
        Some(partial) => {
            let file = crate::open_partial(partial).with_context(|| format!("cannot create {}", partial.display()))?;
            (Sink::File(BufWriter::new(file)), args.compression)
        }
        None => (Sink::Discard { pos: 0, len: 0 }, Compression::None),
    };
    let mut rec =
        Recording::create(sink, compression, &setup, &scenario, !args.realtime, "monitor", args.record_perception)?;
    if args.latency {
        rec.expect_latency();
    }
    if let Some(live) = &live {
        rec.set_tap(live.tap());
    }
    let node = channels::node(fleet, Role::Monitor)?;
    let ports = Ports::open(&node, fleet, setup.config.robots, args.latency, live.is_some())?;
    ports.publish(&rec)?;

    let now = Instant::now();
    let mut monitor = Monitor {
        reported: (rec.closed(), rec.gaps()),
        worlds: Vec::with_capacity(channels::MONITOR_WINDOW as usize * 2),
        ports,
        rec,
        live,
        origins: Origins::new(setup.config.robots, launcher),
        launcher,
        started: now,
        seen_arena: false,
        last_input: now,
        last_check: now,
        last_flush: now,
        stop_by: None,
    };
    state.store(RECORDING, Ordering::SeqCst);
    let cut_short = loop {
        if let ControlFlow::Break(cut_short) = monitor.round(&args)? {
            break cut_short;
        }
    };
    let mut rec = monitor.rec;
    if let Some(why) = &cut_short {
        rec.cut_short(why)?;
    }
    let summary = rec.finish()?;
    let Some((partial, out)) = partial.zip(args.out) else {
        return Ok(MonitorReport { path: None, bytes: 0, summary, cut_short });
    };
    crate::publish(partial, &out)?;
    let bytes = std::fs::metadata(&out).map_or(0, |m| m.len());
    Ok(MonitorReport { path: Some(out), bytes, summary, cut_short })
}

/// The monitor while it records: its ports, its recording, and when it
/// last heard from the fleet or looked after it.
struct Monitor {
    ports: Ports,
    rec: Rec,
    /// With `--live`.
    live: Option<Live>,
    /// Whose samples are recorded.
    origins: Origins,
    /// The launcher that started this monitor.
    launcher: u32,
    /// The world states of the round (reused).
    worlds: Vec<WorldState>,
    started: Instant,
    seen_arena: bool,
    last_input: Instant,
    last_check: Instant,
    last_flush: Instant,
    /// After SIGINT/SIGTERM: when the monitor gives up waiting for the end.
    stop_by: Option<Instant>,
    /// The recorded step and gaps last published.
    reported: (Option<u32>, u64),
}

impl Monitor {
    /// One round: wait for the fleet, record what came, tell the arena.
    /// Breaks when the recording is over (with why, if it was cut short).
    fn round(&mut self, args: &MonitorArgs) -> Result<ControlFlow<Option<String>>> {
        let poll = Duration::from_millis(args.poll_ms.max(1));
        let mut arena_waits = false;
        channels::wait_on(&self.ports.woken, poll, |id| arena_waits |= id == event_id(MONITOR_WAIT_EVENT))
            .context("wait for the fleet")?;
        if channels::termination_requested() {
            self.stop_by.get_or_insert(Instant::now() + TERMINATION_GRACE);
        }
        if fleet_core::process::orphaned(self.launcher) {
            // The launcher was killed, and the fleet with it: close the file now.
            return Ok(ControlFlow::Break(Some("the launcher died".to_string())));
        }
        let got = self.ports.take(&mut self.rec, &mut self.worlds, &mut self.origins, self.live.as_mut())?;
        if let Some(live) = &mut self.live {
            live.show(Instant::now(), self.rec.ended());
            self.ports.forward(live)?;
        }
        let rec = &mut self.rec;
        // Published when it changes, and whenever the arena waits: iceoryx2
        // hands a late subscriber the history only with the next sample.
        if (rec.closed(), rec.gaps()) != self.reported || arena_waits {
            self.reported = (rec.closed(), rec.gaps());
            self.ports.publish(rec)?;
        }
        // Wake the arena only when it waits for us: a wake-up it did not ask
        // for would cost the control loop.
        if arena_waits {
            let notify = self.ports.to_arena.notify_with_custom_event_id(event_id(MONITOR_EVENT));
            notify.map_err(channels::failed("notify the arena"))?;
        }
        if self.last_flush.elapsed() >= Duration::from_millis(args.flush_ms) {
            rec.flush()?;
            self.last_flush = Instant::now();
        }
        if got > 0 {
            self.seen_arena = true;
            self.last_input = Instant::now();
        }
        if rec.ended() && rec.closed().is_some() && self.worlds.is_empty() && got == 0 {
            // The end is recorded and nothing more came in a whole round.
            return Ok(ControlFlow::Break(None));
        }
        if self.stop_by.is_some_and(|t| Instant::now() >= t) {
            return Ok(ControlFlow::Break(Some("the monitor was interrupted".to_string())));
        }
        if self.last_input.elapsed() >= IDLE_CHECK && self.last_check.elapsed() >= IDLE_CHECK {
            self.last_check = Instant::now();
            if let Some(why) = arena_lost(&args.fleet_id, &mut self.seen_arena, self.started, args.startup_timeout)? {
                return Ok(ControlFlow::Break(Some(why)));
            }
        }
        Ok(ControlFlow::Continue(()))
    }
}

/// The thin `main` of the `monitor` binary and of `fleet monitor`: run,
/// print the report as one JSON line, map errors to a message and exit code 1.
pub fn main_with(args: MonitorArgs) -> std::process::ExitCode {
    fleet_core::process::exit_with("monitor", run(args).map(Some))
}
