//! `fleet run`: the launcher and supervisor of a multi-process fleet.
//!
//! It cleans up what dead fleets left in iceoryx2, claims the fleet id,
//! writes the run's setup for its processes, starts the arena and one
//! robot-agent per robot (this same executable, in those roles), and then
//! supervises: it carries out the kills the arena asks for (a real SIGKILL),
//! restarts killed or crashed agents when asked to, tells the arena when an
//! agent exits on its own, forwards Ctrl-C as a stop, and finally collects
//! the arena's report. Unless told not to, it also starts the monitor,
//! which records the run to MCAP (by default under `runs/`); a monitor that
//! dies costs the recording, never the run. After the run nothing of the
//! fleet is left in iceoryx2 (it checks).
//!
//! A robot may run a program of its own as its agent (`--agent-command`,
//! [`crate::agent_command`]), supervised exactly as the built-in one; one
//! that cannot start, exits before it joins (announces itself) or does not
//! join within `--startup-timeout` fails the launch, named, and the fleet is
//! stopped as by Ctrl-C.
//!
//! Where the recording goes (the default name, the target's checks) is
//! [`target`]'s.

pub mod target;

use crate::agent_command::{AgentCommand, AgentCommands};
use anyhow::{Context, Result, anyhow, bail};
use fleet_agent::node::Misbehave;
use fleet_arena::node::ArenaReport;
use fleet_core::channels::{self, CONTROL_EVENT, Role, WaitMode, event_id};
use fleet_core::config::Setup;
use fleet_core::isolation;
use fleet_core::process::Binding;
use fleet_core::result::RunResult;
use fleet_core::text::count;
use fleet_core::wire::{Control, ControlKind, EventKind, FailReason, FleetEvent, Hello};
use fleet_monitor::node::{LiveView, MonitorReport};
use fleet_monitor::recorder::Compression;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Seconds agents get to exit after the run before they are killed.
const AGENT_EXIT_GRACE_SECS: u64 = 3;
/// Seconds the monitor gets to close its file after the run before it is killed.
const MONITOR_EXIT_GRACE_SECS: u64 = 30;
/// The longest a launcher waits for the claim of a fleet id held by
/// someone else: long enough for a killed fleet's monitor to close its
/// file and for another launcher's sweep to look at the claim, short enough
/// that a fleet id in use is refused at once.
const CLAIM_PATIENCE: Duration = Duration::from_secs(3);
/// The longest one iceoryx2 clean-up of dead nodes may take before the
/// launcher carries on without it.
const CLEANUP_PATIENCE: Duration = Duration::from_secs(2);
/// How long past `--startup-timeout` the launcher waits for an arena that
/// has not started, after the arena's own start-up limits.
const STARTUP_GRACE: Duration = Duration::from_secs(5);
/// How often an interrupted launcher asks the arena again to stop.
const STOP_REPEAT: Duration = Duration::from_millis(100);

/// Where a fleet's recording goes.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum Recording {
    /// No monitor process, no file.
    Off,
    /// `runs/TASK-COMM-Nr-wWORK-seedSEED-runRUN-HASH.mcap`.
    #[default]
    Default,
    /// This file.
    To(PathBuf),
}

/// Default per-step deadline of lockstep, in ms.
pub const DEFAULT_DEADLINE_MS: u64 = 1000;
/// Default missed deadlines after which a live but silent agent counts as hung.
pub const DEFAULT_HANG_LIMIT: u32 = 10;
/// Default limit of every wait of the start-up, in seconds.
pub const DEFAULT_STARTUP_TIMEOUT_SECS: u64 = 60;
/// Default interval at which the monitor looks for new messages, in ms.
pub const DEFAULT_MONITOR_POLL_MS: u64 = 5;
/// Default agents started per robot after its first, at most (chosen: a
/// run's planned kills rarely restart one robot more than a few times,
/// and a storm of kills or crashes ends here instead of going on).
pub const DEFAULT_MAX_RESTARTS: u32 = 10;

/// How to run a fleet, beyond the run itself: what `fleet run`'s options
/// give, and what a sweep or a benchmark sets in code.
#[derive(Clone, Debug)]
pub struct LaunchOptions {
    /// Names every service and node of the fleet [default: f<pid>].
    pub fleet_id: Option<String>,
    /// Lockstep per-step deadline, in ms (at least 1).
    pub deadline_ms: u64,
    /// Missed deadlines after which a live but silent agent counts as hung.
    pub hang_limit: u32,
    /// Real-time mode at this many steps per second; lockstep without.
    pub rate: Option<f64>,
    pub wait: WaitMode,
    /// The arena on the first allowed CPU, robot i's agent on the next ones.
    pub pin: bool,
    /// The limit of every wait of the start-up, in seconds.
    pub startup_timeout: u64,
    /// Agents started per robot after its first, at most.
    pub max_restarts: u32,
    pub record: Recording,
    /// Latency profiling: every message stamped, quantiles reported.
    pub latency: bool,
    pub compression: Compression,
    /// The recording holds the perception slices too (`--record-perception`).
    pub record_perception: bool,
    /// How often the monitor looks for new messages, in ms.
    pub monitor_poll_ms: u64,
    /// Test hook: agents that misbehave on purpose.
    pub misbehave: Vec<(usize, Misbehave)>,
    /// Benchmark baseline: the built-in agents notify the arena after every
    /// command instead of counting them ([`fleet_core::wake`]).
    pub notify_every_command: bool,
    /// Programs of one's own started in place of the built-in agent.
    pub agent_commands: AgentCommands,
    /// Serve the fleet live over the Foxglove WebSocket protocol here (the
    /// monitor's server; `fleet run --live`).
    pub live: Option<std::net::SocketAddr>,
    /// The live view may be served on an address other machines reach (`--live-expose`).
    pub live_expose: bool,
    /// Origins the live view lets in besides the apps' (`--live-origin`).
    pub live_origins: Vec<String>,
    /// Show the run's progress on stderr ([`crate::progress::RunProgress`]:
    /// a real-time run always, a recorded lockstep run on a terminal).
    pub progress: bool,
}

impl Default for LaunchOptions {
    fn default() -> Self {
        LaunchOptions {
            fleet_id: None,
            deadline_ms: DEFAULT_DEADLINE_MS,
            hang_limit: DEFAULT_HANG_LIMIT,
            rate: None,
            wait: WaitMode::Event,
            pin: false,
            startup_timeout: DEFAULT_STARTUP_TIMEOUT_SECS,
            max_restarts: DEFAULT_MAX_RESTARTS,
            record: Recording::Default,
            latency: false,
            compression: Compression::Zstd,
            record_perception: false,
            monitor_poll_ms: DEFAULT_MONITOR_POLL_MS,
            misbehave: Vec::new(),
            notify_every_command: false,
            agent_commands: AgentCommands::default(),
            live: None,
            live_expose: false,
            live_origins: Vec::new(),
            progress: false,
        }
    }
}

/// The result of `fleet run`: the run's result plus what the runtime saw.
#[derive(Clone, Debug, Serialize)]
pub struct LaunchReport {
    #[serde(flatten)]
    pub result: RunResult,
    pub fleet_id: String,
    pub transport: &'static str,
    pub mode: String,
    pub stopped: bool,
    pub missed_deadlines: u64,
    pub late_commands: u64,
    pub wall_seconds: f64,
    pub steps_per_second: f64,
    /// Agent processes started, restarts included.
    pub agents_started: usize,
    /// The recording, unless `--no-record`.
    pub recording: Option<RecordingInfo>,
    /// With `--live`: where it was served, and its services' token.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveView>,
    /// With `--latency`: per stage and robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency: Option<fleet_core::latency::LatencyReport>,
    /// Times the arena waited for commands over the run (about one a step
    /// when every agent counts its commands).
    pub arena_wakeups: u64,
    /// Steps whose commands were all in when the arena's wait for them ran
    /// out its deadline (a wake-up that never came).
    pub unwoken_steps: u64,
    /// Commands, hellos and controls the arena dropped because they came
    /// from a process not entitled to send them (docs/runtime.md, "Trust").
    pub foreign_samples: u64,
}

/// What became of a run's recording.
#[derive(Clone, Debug, Serialize)]
pub struct RecordingInfo {
    pub path: PathBuf,
    pub bytes: u64,
    /// Messages per channel, as the monitor counted them.
    pub messages: std::collections::BTreeMap<String, u64>,
    pub gaps: u64,
    /// The first gaps, described.
    pub gap_notes: Vec<String>,
    /// The run's end is in the file, which is closed properly.
    pub complete: bool,
    /// What went wrong with it, if anything.
    pub problem: Option<String>,
}

impl RecordingInfo {
    fn from_monitor(path: &Path, report: Option<MonitorReport>, problem: Option<String>) -> RecordingInfo {
        match report {
            Some(r) => RecordingInfo {
                path: r.path.unwrap_or_else(|| path.to_path_buf()),
                bytes: r.bytes,
                messages: r.summary.messages.into_iter().collect(),
                gaps: r.summary.gaps,
                gap_notes: r.summary.gap_notes,
                complete: r.summary.complete && problem.is_none(),
                problem: problem.or(r.cut_short),
            },
            None => RecordingInfo {
                path: path.to_path_buf(),
                bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
                messages: Default::default(),
                gaps: 0,
                gap_notes: Vec::new(),
                complete: false,
                problem: problem.or_else(|| Some("the monitor reported nothing".into())),
            },
        }
    }

    pub fn summary(&self) -> String {
        let total: u64 = self.messages.values().sum();
        match &self.problem {
            None => format!(
                "recorded {} ({:.1} MB) to {}, {}",
                count(total, "message"),
                self.bytes as f64 / 1e6,
                self.path.display(),
                count(self.gaps, "gap")
            ),
            Some(p) => format!("recording {} is incomplete: {p}", self.path.display()),
        }
    }
}

impl LaunchReport {
    pub fn summary(&self) -> String {
        let mut s = self.result.summary();
        let mode = if self.stopped { format!("{} (stopped)", self.mode) } else { self.mode.clone() };
        s += &format!(
            "\nfleet {}: {} ({} started), {}, {:.0} steps/s, {}, {}",
            self.fleet_id,
            count((self.result.robots + 1 + self.recording.is_some() as usize) as u64, "process"),
            count(self.agents_started as u64, "agent"),
            mode,
            self.steps_per_second,
            count(self.missed_deadlines, "missed deadline"),
            count(self.late_commands, "late command")
        );
        if let Some(l) = &self.latency {
            s += &format!("\n{}", l.table());
        }
        if let Some(r) = &self.recording {
            s += &format!("\n{}", r.summary());
        }
        s
    }
}

/// A child process and what it is.
struct Agent {
    child: Option<Child>,
    incarnation: u32,
    /// Killed by the launcher on purpose (its exit is no news).
    killed: bool,
    /// Its restarts are spent (`--max-restarts`), and this was said.
    spent: bool,
}

/// Reap an agent that has exited (or SIGKILL it first, `kill`), then end
/// every process of its session ([`fleet_core::process::kill_session`]):
/// what it forked dies with it, and holds none of the fleet's files or
/// the launcher's stderr after it.
fn end_agent(mut child: Child, kill: bool) {
    let session = child.id();
    if kill {
        fleet_core::process::kill_session(session);
        let _ = child.kill();
    }
    let _ = child.wait();
    fleet_core::process::kill_session(session);
}

/// Run one fleet to its end.
///
/// Start-up, in order: what dead fleets left is removed ([`isolation::sweep_dead`]),
/// the fleet id is claimed ([`isolation::Claim`], refused if a fleet of that
/// id runs), the setup is written to a private folder, and the processes
/// start, each bound to the launcher ([`fleet_core::process::supervised`]).
/// Every wait of it is bounded by `--startup-timeout`. After the run, when
/// every process is gone, every file of the fleet is removed.
pub fn launch(setup: &Setup, args: &LaunchOptions) -> Result<LaunchReport> {
    // First: a Ctrl-C from here on stops the fleet, and is never lost.
    channels::handle_termination();
    let fleet = args.fleet_id.clone().unwrap_or_else(|| format!("f{}", std::process::id()));
    channels::validate_fleet_id(&fleet)?;
    if let Some((r, _)) = args.misbehave.iter().find(|(r, _)| *r >= setup.config.robots) {
        bail!("--misbehave names robot {r}, but the fleet has robots 0..{}", setup.config.robots);
    }
    args.agent_commands.check(setup.config.robots)?;
    if let Some((r, own)) = args.misbehave.iter().find_map(|(r, _)| Some((r, args.agent_commands.of(*r)?))) {
        bail!("--misbehave names robot {r}, which runs the agent command {own}");
    }
    if let Some(hz) = args.rate
        && !(hz.is_finite() && hz > 0.0 && hz <= 100_000.0)
    {
        bail!("rate {hz} Hz is outside (0, 100000]");
    }
    let record = match &args.record {
        Recording::Off => None,
        Recording::To(p) => Some(p.clone()),
        Recording::Default => Some(target::default_path(setup)),
    };
    if let Some(path) = &record {
        // Fail before anything starts if the file cannot be written.
        target::check_target(path, &fleet)?;
    }
    let swept = isolation::sweep_dead();
    if !swept.is_empty() {
        fleet_core::say!("fleet: removed what {} dead fleet(s) left in iceoryx2: {}", swept.len(), swept.join(", "));
    }
    let patience = CLAIM_PATIENCE.min(Duration::from_secs(args.startup_timeout));
    let claim = isolation::Claim::take(&fleet, patience)?;
    // An earlier fleet of this id may have died between the sweep and the claim.
    claim.wipe();
    let report = {
        let node = channels::node(&fleet, Role::Launcher)?;
        // What every process (the monitor, and so the recording) reads
        // says which robots run programs of their own.
        let setup = &args.agent_commands.in_setup(setup);
        let dir = RunDir::new(&claim, setup)?;
        supervise(&node, &claim, setup, &dir.setup, args, record.as_deref())
    };
    // Every process is gone: what their nodes left goes through iceoryx2's
    // own clean-up first (bounded), then every file of the fleet by name.
    let _ = channels::cleanup_dead_nodes(&fleet, CLEANUP_PATIENCE);
    claim.wipe();
    report
}

/// The run's private folder, holding the setup for the processes: made
/// fresh by `mkdtemp` (mode 0700, never an existing folder or a link),
/// named after the fleet (`fleet.ID.XXXXXX` in the temporary folder) so
/// that the next launcher removes it if this one is killed, and removed
/// when the run is over.
pub(crate) struct RunDir {
    pub(crate) dir: PathBuf,
    /// The setup file.
    pub(crate) setup: PathBuf,
}

impl RunDir {
    /// A fresh folder for the run of the fleet `claim` holds.
    pub(crate) fn new(claim: &isolation::Claim, setup: &Setup) -> Result<RunDir> {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let template = std::env::temp_dir().join(isolation::prefix(claim.fleet()));
        let dir = fleet_core::process::private_dir(&template)
            .with_context(|| format!("cannot create a run folder {}XXXXXX", template.display()))?;
        let d = RunDir { setup: dir.join("setup.json"), dir };
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&d.setup)
            .with_context(|| format!("cannot write the run setup {}", d.setup.display()))?;
        file.write_all(setup.to_json().as_bytes()).context("cannot write the run setup")?;
        Ok(d)
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Agent {
    /// SIGKILL the agent's process (if it runs), reap it, and remove what
    /// its node left in iceoryx2.
    fn kill(&mut self, fleet: &Fleet) {
        self.killed = true;
        if let Some(child) = self.child.take() {
            end_agent(child, true);
        }
        fleet.clean();
    }

    /// Start the robot's next incarnation.
    fn restart(&mut self, fleet: &Fleet, robot: usize) -> Result<()> {
        self.incarnation += 1;
        self.child = Some(fleet.spawn_agent(robot, self.incarnation)?);
        self.killed = false;
        Ok(())
    }
}

/// Read a child's piped stdout to its end on a thread of its own (a child
/// never blocks on a full pipe); its report is the last line.
fn collect_stdout(child: &mut Child) -> std::thread::JoinHandle<String> {
    let mut out = child.stdout.take().expect("stdout is piped");
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    })
}

/// What every process the launcher starts is started with.
struct Fleet<'a> {
    id: &'a str,
    claim: &'a isolation::Claim,
    setup_path: &'a Path,
    args: &'a LaunchOptions,
    exe: PathBuf,
}

impl Fleet<'_> {
    /// `fleet ROLE --fleet-id ID --setup FILE --startup-timeout S`.
    fn command(&self, role: &str) -> Command {
        let mut cmd = Command::new(&self.exe);
        cmd.arg(role)
            .args(["--fleet-id", self.id])
            .arg("--setup")
            .arg(self.setup_path)
            .args(["--startup-timeout", &self.args.startup_timeout.to_string()])
            .stdin(Stdio::null());
        cmd
    }

    /// Start `cmd` bound to this launcher: it holds the fleet's claim and
    /// gets `on_launcher_death` if the launcher dies.
    fn spawn(&self, cmd: &mut Command, on_launcher_death: libc::c_int, binding: Binding, what: &str) -> Result<Child> {
        fleet_core::process::supervised(cmd, self.claim.fd(), on_launcher_death, binding);
        cmd.spawn().with_context(|| format!("cannot start {what}"))
    }

    /// Start robot `robot`'s agent in its `incarnation`: the built-in one,
    /// or the robot's `--agent-command`, bound to the launcher alike.
    fn spawn_agent(&self, robot: usize, incarnation: u32) -> Result<Child> {
        let args = self.args;
        let (mut cmd, what) = match args.agent_commands.of(robot) {
            Some(own) => {
                let mut cmd = own.command(self.id, self.setup_path, robot, incarnation, args.latency);
                // What it prints goes to the launcher's stderr: its stdout is the report's.
                let stderr = std::os::fd::AsFd::as_fd(&std::io::stderr()).try_clone_to_owned();
                cmd.stdin(Stdio::null()).stdout(stderr.map_or_else(|_| Stdio::null(), Stdio::from));
                (cmd, format!("the agent command {own} of robot {robot}"))
            }
            None => (self.builtin_agent(robot, incarnation), format!("the agent of robot {robot}")),
        };
        // An agent has nothing to save, and one that hangs or ignores
        // SIGTERM must not outlive its launcher either. A session of its
        // own: it, and what it forks, speak for its robot alone, and end with it.
        let child = self.spawn(&mut cmd, libc::SIGKILL, Binding::OwnSession, &what)?;
        if args.pin {
            pin(child.id(), 1 + robot);
        }
        Ok(child)
    }

    /// `fleet robot-agent ...`: the built-in agent of robot `robot`.
    fn builtin_agent(&self, robot: usize, incarnation: u32) -> Command {
        let args = self.args;
        let mut cmd = self.command("robot-agent");
        cmd.args(["--robot", &robot.to_string(), "--incarnation", &incarnation.to_string()])
            .args(["--wait", &args.wait.to_string()])
            .stdout(Stdio::null());
        if args.latency {
            cmd.arg("--latency");
        }
        if args.notify_every_command {
            cmd.arg("--notify-every-command");
        }
        if let Some((_, m)) = args.misbehave.iter().find(|(r, _)| *r == robot)
            && incarnation == 0
        {
            cmd.args(["--misbehave", &m.to_string()]);
        }
        cmd
    }

    /// Start the monitor: recording to `path`, serving the live view, or both.
    fn spawn_monitor(&self, path: Option<&Path>) -> Result<Child> {
        let args = self.args;
        let mut cmd = self.command("monitor");
        if let Some(path) = path {
            cmd.arg("--out").arg(path);
        }
        if let Some(addr) = args.live {
            cmd.args(["--live", &addr.to_string()]);
            if args.live_expose {
                cmd.arg("--live-expose");
            }
            for origin in &args.live_origins {
                cmd.args(["--live-origin", origin]);
            }
        }
        cmd.args(["--compression", &args.compression.to_string()])
            .args(["--poll-ms", &args.monitor_poll_ms.to_string()])
            .stdout(Stdio::piped());
        if args.rate.is_some() {
            cmd.arg("--realtime");
        }
        if args.latency {
            cmd.arg("--latency");
        }
        if args.record_perception && path.is_some() {
            cmd.arg("--record-perception");
        }
        // SIGTERM: the monitor closes its file before it exits.
        self.spawn(&mut cmd, libc::SIGTERM, Binding::Shared, "the monitor")
    }

    /// Start the arena; `monitor`: one records the fleet (waited for), or
    /// only watches it (`Watch`: waited for until it is ready).
    fn spawn_arena(&self, monitor: MonitorRole) -> Result<Child> {
        let args = self.args;
        let mut cmd = self.command("arena");
        cmd.args(["--deadline-ms", &args.deadline_ms.to_string(), "--hang-limit", &args.hang_limit.to_string()])
            .args(["--wait", &args.wait.to_string()])
            .stdout(Stdio::piped());
        if let Some(hz) = args.rate {
            cmd.args(["--rate", &hz.to_string()]);
        }
        match monitor {
            MonitorRole::Records => cmd.arg("--monitor"),
            MonitorRole::Watches => cmd.arg("--watcher"),
            MonitorRole::None => &mut cmd,
        };
        if args.latency {
            cmd.arg("--latency");
        }
        // Its report would have no reader: the run ends with its launcher.
        let child = self.spawn(&mut cmd, libc::SIGKILL, Binding::Shared, "the arena")?;
        if args.pin {
            pin(child.id(), 0);
        }
        Ok(child)
    }

    /// Remove what the fleet's dead nodes left, through iceoryx2's own
    /// clean-up, for at most [`CLEANUP_PATIENCE`]; one that does not end in
    /// time is said and let be (the files go by name after the run).
    fn clean(&self) {
        match channels::cleanup_dead_nodes(self.id, CLEANUP_PATIENCE) {
            Ok(Some(_)) => {}
            Ok(None) => fleet_core::say!(
                "fleet: iceoryx2's clean-up of fleet {}'s dead nodes did not end within {} s; the run goes on, and the fleet's files are removed after it",
                self.id,
                CLEANUP_PATIENCE.as_secs()
            ),
            Err(e) => fleet_core::say!("fleet: cannot clean up fleet {}'s dead nodes: {e}", self.id),
        }
    }
}

/// What the fleet's monitor process does, if there is one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum MonitorRole {
    None,
    /// It records (and may serve the live view too): the arena keeps within its window.
    Records,
    /// It only serves the live view: the arena never waits for it once it is ready.
    Watches,
}

/// With `--pin`: pin process `pid` to the `k`-th CPU (modulo their number)
/// of those this command may use. A process that cannot be pinned runs
/// unpinned, with a warning: the run itself is the same either way.
fn pin(pid: u32, k: usize) {
    use fleet_core::process::{allowed_cpus, placement};
    let pinned = allowed_cpus().and_then(|cpus| fleet_core::process::pin(pid, &[placement(&cpus, k)?]));
    if let Err(e) = pinned {
        fleet_core::say!("fleet: cannot pin process {pid} ({e}); it runs unpinned");
    }
}

/// The processes of a running fleet. Whatever is still running when this
/// is dropped (a start-up that failed, an error of the launcher) is killed
/// and reaped, and an unfinished recording removed: an error never leaves
/// a process behind.
struct Processes {
    monitor: Option<Child>,
    /// Where the monitor writes until it closes the file.
    partial: Option<PathBuf>,
    arena: Option<Child>,
    agents: Vec<Agent>,
}

impl Drop for Processes {
    fn drop(&mut self) {
        let agents: Vec<Child> = self.agents.iter_mut().filter_map(|a| a.child.take()).collect();
        let sessions: Vec<u32> = agents.iter().map(Child::id).collect();
        fleet_core::process::kill_sessions(&sessions);
        for mut child in agents {
            let _ = child.kill();
            let _ = child.wait();
        }
        fleet_core::process::kill_sessions(&sessions);
        for mut child in self.arena.take().into_iter().chain(self.monitor.take()) {
            let _ = child.kill();
            let _ = child.wait();
        }
        if let Some(partial) = self.partial.take() {
            let _ = std::fs::remove_file(partial);
        }
    }
}

/// The report of a fleet stopped (Ctrl-C, SIGTERM) before its arena started:
/// the world as it was generated, no step run.
fn stopped_before_start(
    setup: &Setup,
    fleet: &str,
    args: &LaunchOptions,
    agents_started: usize,
) -> Result<LaunchReport> {
    let sim = crate::sim::Sim::new(setup.clone())?;
    Ok(LaunchReport {
        result: sim.result(),
        fleet_id: fleet.to_string(),
        transport: "ipc",
        mode: mode(args),
        stopped: true,
        missed_deadlines: 0,
        late_commands: 0,
        wall_seconds: 0.0,
        steps_per_second: 0.0,
        agents_started,
        recording: None,
        live: None,
        latency: None,
        arena_wakeups: 0,
        unwoken_steps: 0,
        foreign_samples: 0,
    })
}

fn mode(args: &LaunchOptions) -> String {
    let clock = match args.rate {
        Some(hz) => format!("real time at {hz} Hz"),
        None => format!("lockstep, {} wait", args.wait),
    };
    clock + if args.pin { ", pinned" } else { "" }
}

/// The launcher's ports on its fleet, opened with one error path.
struct Ports {
    events_in: iceoryx2::port::subscriber::Subscriber<channels::Ipc, FleetEvent, ()>,
    control_out: iceoryx2::port::publisher::Publisher<channels::Ipc, Control, ()>,
    to_arena: iceoryx2::port::notifier::Notifier<channels::Ipc>,
    woken: iceoryx2::port::listener::Listener<channels::Ipc>,
    hellos: iceoryx2::port::subscriber::Subscriber<channels::Ipc, Hello, ()>,
}

impl Ports {
    fn open(node: &Node<channels::Ipc>, id: &str) -> Result<Ports> {
        fn port<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> anyhow::Error {
            move |e| anyhow!("cannot open the launcher's {what}: {e:?}")
        }
        Ok(Ports {
            events_in: channels::fleet_events(node, id)?.subscriber_builder().create().map_err(port("events"))?,
            control_out: channels::control(node, id)?.publisher_builder().create().map_err(port("control"))?,
            to_arena: channels::to_arena(node, id)?.notifier_builder().create().map_err(port("notifier"))?,
            woken: channels::to_launcher(node, id)?.listener_builder().create().map_err(port("listener"))?,
            hellos: channels::hello(node, id)?.subscriber_builder().create().map_err(port("hellos"))?,
        })
    }

    fn tell_arena(&self, kind: ControlKind, robot: usize) -> Result<()> {
        self.send(Control::new(kind, robot, 0, 0.0))
    }

    fn send(&self, control: Control) -> Result<()> {
        self.control_out.send_copy(control).map_err(|e| anyhow!("{e:?}"))?;
        self.to_arena.notify_with_custom_event_id(event_id(CONTROL_EVENT)).map_err(|e| anyhow!("{e:?}"))?;
        Ok(())
    }

    /// Note every announcement that has come from the agent the launcher
    /// started for its robot and incarnation (`started`: per robot, the
    /// session and incarnation of the agent in charge): per robot, the
    /// latest incarnation that announced itself. Any other is not the
    /// launcher's to judge (the arena names it) and is let be.
    fn hear(&self, announced: &mut [Option<u32>], started: &[Option<(u32, u32)>]) -> Result<()> {
        while let Some(h) = self.hellos.receive().map_err(|e| anyhow!("{e:?}"))? {
            let Hello { robot, incarnation, .. } = *h.payload();
            let pid = channels::publisher_pid(h.header().publisher_id());
            let session = fleet_core::process::lineage(pid).map(|l| l.session);
            let own = started.get(robot as usize).copied().flatten() == session.map(|s| (s, incarnation));
            if let Some(latest) = announced.get_mut(robot as usize)
                && own
                && latest.is_none_or(|k| incarnation > k)
            {
                *latest = Some(incarnation);
            }
        }
        Ok(())
    }
}

/// One fleet under supervision: its processes and what has been seen of
/// them. One method per phase: start, a round of the watch, the end.
struct Supervisor<'a> {
    fleet: Fleet<'a>,
    ports: Ports,
    setup: &'a Setup,
    record: Option<&'a Path>,
    procs: Processes,
    monitor_out: Option<std::thread::JoinHandle<String>>,
    arena_out: Option<std::thread::JoinHandle<String>>,
    launched: Instant,
    /// Agent processes started, restarts included.
    started: usize,
    interrupted: bool,
    last_stop: Option<Instant>,
    /// The arena has reported its first step.
    running: bool,
    /// The arena has reported the end.
    finishing: bool,
    monitor_problem: Option<String>,
    /// Per robot, the latest incarnation that announced itself.
    announced: Vec<Option<u32>>,
    /// Per robot: the session (the pid it was started as) and incarnation
    /// of its agent in charge, as the arena is told.
    sessions: Vec<Option<(u32, u32)>>,
    /// Why the launch fails (an agent command that did not start or join):
    /// the fleet is being stopped, and this is the error it ends with.
    failure: Option<anyhow::Error>,
    /// The run's progress on stderr, if shown.
    progress: Option<crate::progress::RunProgress>,
}

fn supervise(
    node: &Node<channels::Ipc>,
    claim: &isolation::Claim,
    setup: &Setup,
    setup_path: &Path,
    args: &LaunchOptions,
    record: Option<&Path>,
) -> Result<LaunchReport> {
    let id = claim.fleet();
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let fleet = Fleet { id, claim, setup_path, args, exe };
    let ports = Ports::open(node, id)?;
    if channels::termination_requested() {
        return stopped_before_start(setup, id, args, 0);
    }
    let n = setup.config.robots;
    // Before the arena starts, which connects to it before its first step.
    let progress = crate::progress::RunProgress::open(node, id, setup, args.rate, record.is_some(), args.progress)?;
    let mut s = Supervisor {
        fleet,
        ports,
        setup,
        record,
        procs: Processes { monitor: None, partial: None, arena: None, agents: Vec::with_capacity(n) },
        monitor_out: None,
        arena_out: None,
        launched: Instant::now(),
        started: 0,
        interrupted: false,
        last_stop: None,
        running: false,
        finishing: false,
        monitor_problem: None,
        announced: vec![None; n],
        sessions: vec![None; n],
        failure: None,
        progress,
    };
    s.start()?;
    let arena_status = loop {
        if let Some(status) = s.round()? {
            break status;
        }
    };
    let progress = s.progress.take();
    let report = s.end(arena_status);
    if let Some(p) = progress {
        p.finish(report.as_ref().ok().map(|r| r.result.steps));
    }
    report
}

impl Supervisor<'_> {
    /// Start the monitor (first: the arena waits until it has subscribed to
    /// everything), the arena, and one agent per robot.
    fn start(&mut self) -> Result<()> {
        let live = self.fleet.args.live.is_some();
        if self.record.is_some() || live {
            let mut child = self.fleet.spawn_monitor(self.record)?;
            self.monitor_out = Some(collect_stdout(&mut child));
            self.procs.monitor = Some(child);
            self.procs.partial = self.record.map(|path| fleet_monitor::partial_path(path, self.fleet.id));
        }
        let role = match (self.record.is_some(), live) {
            (true, _) => MonitorRole::Records,
            (false, true) => MonitorRole::Watches,
            (false, false) => MonitorRole::None,
        };
        let mut arena = self.fleet.spawn_arena(role)?;
        self.arena_out = Some(collect_stdout(&mut arena));
        self.procs.arena = Some(arena);
        for i in 0..self.setup.config.robots {
            let mut agent = Agent { child: None, incarnation: 0, killed: true, spent: false };
            // Interrupted or failed: start no more; the arena is told to stop.
            if !channels::termination_requested() && self.failure.is_none() {
                match self.start_agent(i) {
                    Ok(started) => agent = started,
                    Err(e) => self.fail(e),
                }
            }
            self.procs.agents.push(agent);
        }
        Ok(())
    }

    /// The launch fails with `e` (the first failure is the one reported):
    /// the fleet is stopped as by Ctrl-C, and ends with this error.
    fn fail(&mut self, e: anyhow::Error) {
        self.failure.get_or_insert(e);
    }

    /// Is robot `i`'s agent, in its present incarnation, one that has
    /// announced itself?
    fn joined(&self, i: usize, incarnation: u32) -> bool {
        self.announced[i].is_some_and(|k| k >= incarnation)
    }

    /// Start robot `i`'s first agent; one planned to die during start-up
    /// (a kill at step 0) is killed, for real, once it has announced itself,
    /// before the first step. (A process killed in the middle of opening its
    /// services leaves records that iceoryx2 0.10 cannot remove, so the kill
    /// waits for the announcement; the agent is still starting up.)
    /// An agent command that exits before it announced itself, or does not
    /// announce itself in time, fails the launch.
    fn start_agent(&mut self, i: usize) -> Result<Agent> {
        let mut child = self.fleet.spawn_agent(i, 0)?;
        self.started += 1;
        self.spawned(i, 0, child.id())?;
        if !self.setup.config.faults.kills.iter().any(|k| k.robot == i && k.step == 0) {
            return Ok(Agent { child: Some(child), incarnation: 0, killed: false, spent: false });
        }
        let until = self.launched + Duration::from_secs(self.fleet.args.startup_timeout);
        let mut exited = None;
        while Instant::now() < until && !channels::termination_requested() {
            exited = child.try_wait()?;
            self.ports.hear(&mut self.announced, &self.sessions)?;
            if self.joined(i, 0) || exited.is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        end_agent(child, true);
        self.fleet.clean();
        if let Some(own) = self.fleet.args.agent_commands.of(i)
            && !self.joined(i, 0)
            && !channels::termination_requested()
        {
            bail!(
                "{}",
                match exited {
                    Some(status) => exited_before_joining(own, i, status),
                    None => never_joined(&[(i, own)], self.fleet.args.startup_timeout),
                }
            );
        }
        Ok(Agent { child: None, incarnation: 0, killed: true, spent: false })
    }

    /// One round of the watch: wait for news (at most 50 ms), then act on
    /// a signal, the arena's events, agents and a monitor that exited.
    /// `Some` once the arena has exited.
    fn round(&mut self) -> Result<Option<std::process::ExitStatus>> {
        channels::wait_on(&self.ports.woken, Duration::from_millis(50), |_| {})?;
        self.interrupted |= channels::termination_requested();
        // Ctrl-C, SIGTERM or a failed launch: ask the arena to stop where it
        // is, again until it ends (one asked before it listened would be lost).
        if (self.interrupted || self.failure.is_some())
            && !self.finishing
            && self.last_stop.is_none_or(|t| t.elapsed() >= STOP_REPEAT)
        {
            let _ = self.ports.tell_arena(ControlKind::Stop, 0);
            self.last_stop = Some(Instant::now());
        }
        self.on_events()?;
        // iceoryx2 hands a publisher's history (the agents' starts) to a
        // subscriber that came later only when the publisher looks: an
        // arena that subscribed after them gets them here.
        if !self.running {
            use iceoryx2::port::update_connections::UpdateConnections;
            let _ = self.ports.control_out.update_connections();
        }
        self.ports.hear(&mut self.announced, &self.sessions)?;
        self.on_agent_exits()?;
        self.on_startup_timeout();
        self.on_monitor_exit()?;
        if let Some(p) = &mut self.progress {
            p.poll();
        }
        if let Some(status) = self.procs.arena.as_mut().map(|a| a.try_wait()).transpose()?.flatten() {
            self.procs.arena = None;
            return Ok(Some(status));
        }
        // The arena's own start-up limits (the agents' announcements, the
        // monitor's readiness) come first, each with its message; this one
        // is for an arena that cannot even say what it waits for.
        let limit = Duration::from_secs(self.fleet.args.startup_timeout) + STARTUP_GRACE;
        if !self.running && !self.finishing && !self.interrupted && self.launched.elapsed() > limit {
            if let Some(failure) = self.failure.take() {
                return Err(failure);
            }
            bail!(
                "the arena of fleet {} did not start within {} s (it waits for every agent to announce itself{}); the fleet is stopped",
                self.fleet.id,
                limit.as_secs(),
                if self.procs.monitor.is_some() { " and for the monitor to be ready" } else { "" }
            );
        }
        Ok(None)
    }

    /// Past `--startup-timeout`, an agent command whose agent has not
    /// announced itself fails the launch, with every such robot named; they
    /// are killed (the arena is then stopped).
    fn on_startup_timeout(&mut self) {
        let timeout = self.fleet.args.startup_timeout;
        // (The arena, whose clock started a moment later, may have begun
        // the run without it: then the run is stopped.)
        let waiting = !self.finishing && !self.interrupted && self.failure.is_none();
        if !waiting || self.launched.elapsed() < Duration::from_secs(timeout) {
            return;
        }
        let args = self.fleet.args;
        let first = |a: &Agent| a.child.is_some() && a.incarnation == 0;
        let silent: Vec<(usize, &AgentCommand)> = (0..self.procs.agents.len())
            .filter(|&i| first(&self.procs.agents[i]) && !self.joined(i, 0))
            .filter_map(|i| Some((i, args.agent_commands.of(i)?)))
            .collect();
        if silent.is_empty() {
            return;
        }
        for &(i, _) in &silent {
            self.procs.agents[i].kill(&self.fleet);
        }
        self.fail(anyhow!("{}", never_joined(&silent, timeout)));
    }

    /// Carry out what the arena asks and notes: planned kills, hung agents
    /// (killed, and restarted with `--restart`), its start and its end.
    /// Only the arena's events count: another process of the fleet's user
    /// can make an events port too (docs/runtime.md, "Trust").
    fn on_events(&mut self) -> Result<()> {
        let n = self.setup.config.robots;
        let arena = self.procs.arena.as_ref().map(Child::id);
        while let Some(sample) = self.ports.events_in.receive().map_err(|e| anyhow!("{e:?}"))? {
            if Some(channels::publisher_pid(sample.header().publisher_id())) != arena {
                continue;
            }
            let ev = *sample.payload();
            let i = ev.robot as usize;
            match EventKind::from_u8(ev.kind) {
                Some(EventKind::Started) => self.running = true,
                Some(EventKind::Finished | EventKind::Stopped) => self.finishing = true,
                Some(EventKind::KillRequest) if i < n => {
                    self.procs.agents[i].kill(&self.fleet);
                    self.ports.tell_arena(ControlKind::Killed, i)?;
                    let again = self.setup.config.faults.restarts(i, ev.step);
                    self.restart_if(again, i)?;
                }
                Some(EventKind::RobotFailed) if i < n && ev.reason == FailReason::Hung as u8 => {
                    // Alive but silent: it will not come back by itself.
                    self.procs.agents[i].kill(&self.fleet);
                    self.restart_if(self.setup.config.faults.restart, i)?;
                }
                // From the live view: a robot that is down gets its next agent.
                Some(EventKind::RestartRequest) if i < n && self.procs.agents[i].child.is_none() => {
                    self.restart_if(true, i)?;
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Robot `i`'s agent of `incarnation` has started as `child`: only its
    /// session speaks for the robot now, and the arena is told so.
    fn spawned(&mut self, i: usize, incarnation: u32, pid: u32) -> Result<()> {
        self.sessions[i] = Some((pid, incarnation));
        self.ports.send(Control::agent_started(i, incarnation, pid))
    }

    /// If `again` (`--restart`, say), start robot `i`'s next agent, unless
    /// it has had `--max-restarts` (the robot stays down, and the arena is
    /// told); one that cannot start fails the launch.
    fn restart_if(&mut self, again: bool, i: usize) -> Result<()> {
        if !again || self.failure.is_some() {
            return Ok(());
        }
        let (done, max) = (self.procs.agents[i].incarnation, self.fleet.args.max_restarts);
        if done >= max {
            if !std::mem::replace(&mut self.procs.agents[i].spent, true) {
                fleet_core::say!(
                    "fleet: robot {i}'s agent was restarted {done} times, the most --max-restarts {max} allows; the robot stays down"
                );
                self.ports.send(Control::new(ControlKind::NoRestart, i, done, 0.0))?;
            }
            return Ok(());
        }
        match self.procs.agents[i].restart(&self.fleet, i) {
            Ok(()) => {
                self.started += 1;
                let agent = &self.procs.agents[i];
                let pid = agent.child.as_ref().map_or(0, Child::id);
                self.spawned(i, agent.incarnation, pid)?;
            }
            Err(e) => self.fail(e),
        }
        Ok(())
    }

    /// Agents that exited on their own: a crash, unless the run is ending;
    /// the arena is told at once, and with `--restart` a new agent starts.
    /// An agent command that exits before it has joined fails the launch.
    fn on_agent_exits(&mut self) -> Result<()> {
        for i in 0..self.procs.agents.len() {
            let a = &mut self.procs.agents[i];
            let Some(status) = a.child.as_mut().and_then(|c| c.try_wait().ok().flatten()) else { continue };
            // Whatever it forked goes with it.
            if let Some(child) = a.child.take() {
                end_agent(child, false);
            }
            let (killed, incarnation) = (a.killed, a.incarnation);
            if let Some(own) = self.fleet.args.agent_commands.of(i)
                && !killed
                && !self.finishing
                && !self.interrupted
            {
                // Its announcement, if it made one, came before its exit.
                self.ports.hear(&mut self.announced, &self.sessions)?;
                if !self.joined(i, incarnation) {
                    self.fail(anyhow!("{}", exited_before_joining(own, i, status)));
                    continue;
                }
            }
            if !killed && !self.finishing && !status.success() {
                self.fleet.clean();
                let _ = self.ports.tell_arena(ControlKind::AgentExited, i);
                if !self.interrupted {
                    self.restart_if(self.setup.config.faults.restart, i)?;
                }
            }
        }
        Ok(())
    }

    /// The monitor exits once it has recorded the end; one that dies earlier
    /// costs the recording (what it wrote is put in place), not the run,
    /// unless it could not even start.
    fn on_monitor_exit(&mut self) -> Result<()> {
        let Some(status) = self.procs.monitor.as_mut().map(|c| c.try_wait()).transpose()?.flatten() else {
            return Ok(());
        };
        self.procs.monitor = None;
        if !status.success() {
            if !self.running && !self.interrupted {
                // Its message is above: a run asked to be recorded does not start unrecorded.
                bail!("the monitor of fleet {} failed before the run started ({status})", self.fleet.id);
            }
            let problem =
                format!("the monitor died during the run ({status}); the file ends at its last complete chunk");
            fleet_core::say!("fleet: {problem}");
            self.monitor_problem = Some(problem);
            self.publish_partial();
            self.fleet.clean();
        }
        self.ports.tell_arena(ControlKind::MonitorExited, 0)
    }

    /// What a monitor that did not close its file wrote is the recording,
    /// up to its last complete chunk.
    fn publish_partial(&mut self) {
        if let (Some(partial), Some(path)) = (self.procs.partial.take(), self.record) {
            let _ = fleet_monitor::publish(&partial, path);
        }
    }

    /// After the arena: the agents get a moment to exit (one that ignores
    /// the shutdown gets a SIGKILL), the monitor to close its file; then
    /// the arena's report.
    fn end(mut self, arena_status: std::process::ExitStatus) -> Result<LaunchReport> {
        let grace = Instant::now() + Duration::from_secs(AGENT_EXIT_GRACE_SECS);
        let mut sessions = Vec::with_capacity(self.procs.agents.len());
        for (i, a) in self.procs.agents.iter_mut().enumerate() {
            let Some(child) = a.child.take() else { continue };
            let pid = child.id();
            if !exit_within(child, grace) {
                fleet_core::say!(
                    "fleet: robot {i}'s agent (process {pid}) did not exit within {AGENT_EXIT_GRACE_SECS} s of the run's end; killed"
                );
            }
            sessions.push(pid);
        }
        // Whatever they forked goes with them.
        fleet_core::process::kill_sessions(&sessions);
        let (recording, live) = self.close_monitor();
        if let Some(failure) = self.failure.take() {
            // A launch that failed leaves no recording.
            if let Some(r) = &recording {
                let _ = std::fs::remove_file(&r.path);
            }
            return Err(failure);
        }
        let out = self.arena_out.take().map(|r| r.join().unwrap_or_default()).unwrap_or_default();
        let (id, args) = (self.fleet.id, self.fleet.args);
        if !arena_status.success() && self.interrupted && !self.running {
            // Interrupted before its first step, it may fail in the middle of
            // making its services: the fleet was stopped during start-up.
            return Ok(LaunchReport { recording, live, ..stopped_before_start(self.setup, id, args, self.started)? });
        }
        if !arena_status.success() {
            bail!("the arena of fleet {id} failed ({arena_status}); see its message above");
        }
        let line = out.lines().last().ok_or_else(|| anyhow!("the arena of fleet {id} reported nothing"))?;
        let report: ArenaReport =
            serde_json::from_str(line).with_context(|| format!("the arena's report is not valid: {line}"))?;
        Ok(LaunchReport {
            result: report.result,
            fleet_id: id.to_string(),
            transport: "ipc",
            mode: mode(args),
            stopped: report.stopped || self.interrupted,
            missed_deadlines: report.missed_deadlines,
            late_commands: report.late_commands,
            wall_seconds: report.wall_seconds,
            steps_per_second: report.steps_per_second,
            agents_started: self.started,
            recording,
            live,
            latency: report.latency,
            arena_wakeups: report.wakeups,
            unwoken_steps: report.unwoken_steps,
            foreign_samples: report.foreign_samples,
        })
    }

    /// The monitor closes its file once it has recorded the end (or seen the
    /// arena go); one that does not within its grace is killed. What became
    /// of the recording, unless there was none, and where the live view
    /// was served, if it was.
    fn close_monitor(&mut self) -> (Option<RecordingInfo>, Option<LiveView>) {
        let live_of = |out: &str| out.lines().find_map(|l| serde_json::from_str::<LiveView>(l).ok());
        let Some(path) = self.record else {
            // A live view only: it ends with the run, and has nothing to put in place.
            if let Some(child) = self.procs.monitor.take() {
                exit_within(child, Instant::now() + Duration::from_secs(MONITOR_EXIT_GRACE_SECS));
            }
            let out = self.monitor_out.take().map(|r| r.join().unwrap_or_default()).unwrap_or_default();
            return (None, live_of(&out));
        };
        let Some(reader) = self.monitor_out.take() else { return (None, None) };
        if let Some(mut child) = self.procs.monitor.take() {
            let until = Instant::now() + Duration::from_secs(MONITOR_EXIT_GRACE_SECS);
            while child.try_wait().ok().flatten().is_none() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(10));
            }
            if child.try_wait().ok().flatten().is_none() {
                let _ = child.kill();
                self.monitor_problem.get_or_insert_with(|| {
                    format!("the monitor did not finish within {MONITOR_EXIT_GRACE_SECS} s and was killed")
                });
            }
            if child.wait().is_ok_and(|s| !s.success()) {
                // Killed or failed: what it wrote is the recording so far.
                self.publish_partial();
            }
        }
        // A monitor that closed its file has put it in place itself.
        self.procs.partial = None;
        let out = reader.join().unwrap_or_default();
        let report = out.lines().last().and_then(|l| serde_json::from_str::<MonitorReport>(l).ok());
        (Some(RecordingInfo::from_monitor(path, report, self.monitor_problem.take())), live_of(&out))
    }
}

/// "the agent command 'X' of robot 1 exited with status 3 before it joined".
fn exited_before_joining(own: &AgentCommand, robot: usize, status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    let how = match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => format!("was ended by signal {signal}"),
        (None, None) => format!("ended ({status})"),
    };
    format!("the agent command {own} of robot {robot} {how} before it joined (announced itself to the arena)")
}

/// "the agent command 'X' of robot 2 did not join within S s", for each.
fn never_joined(silent: &[(usize, &AgentCommand)], timeout: u64) -> String {
    let each: Vec<String> = silent.iter().map(|(i, own)| format!("the agent command {own} of robot {i}")).collect();
    format!(
        "{} did not join (announce itself to the arena) within the start-up timeout of {timeout} s",
        each.join(" and ")
    )
}

/// Wait for `child` to exit until `grace`, then SIGKILL it; reap it either
/// way. Whether it exited by itself in time.
fn exit_within(mut child: Child, grace: Instant) -> bool {
    let mut in_time = true;
    while child.try_wait().ok().flatten().is_none() {
        if Instant::now() > grace {
            let _ = child.kill();
            in_time = false;
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.wait();
    in_time
}
