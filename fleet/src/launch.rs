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

use crate::cli::RunArgs;
use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use fleet_agent::node::Misbehave;
use fleet_arena::node::ArenaReport;
use fleet_monitor::node::MonitorReport;
use fleet_monitor::recorder::Compression;
use fleet_services::channels::{self, CONTROL_EVENT, ChannelError, Role, WaitMode, event_id};
use fleet_services::config::Setup;
use fleet_services::result::RunResult;
use fleet_services::wire::{Control, ControlKind, EventKind, FailReason};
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

/// Options of `fleet run` beyond those of the run itself.
#[derive(Args, Debug, Clone)]
pub struct LaunchArgs {
    /// Fleet id: names every service and node of this fleet [default: f<pid>].
    #[arg(long)]
    pub fleet_id: Option<String>,
    /// Lockstep per-step deadline, in ms.
    #[arg(long, default_value_t = 1000)]
    pub deadline_ms: u64,
    /// Missed deadlines after which a live but silent agent counts as hung.
    #[arg(long, default_value_t = 10)]
    pub hang_limit: u32,
    /// Real-time mode: steps per second (e.g. 10, as on the robots); late
    /// commands are counted.
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// `event` (block on iceoryx2 events, the default) or `spin:MICROS`
    /// (poll that long before blocking; for machines with spare cores).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
    /// Pin the arena to the first CPU this command may use and robot i's
    /// agent to the next ones in turn (i + 1, modulo the CPUs): every
    /// process keeps its core, and a wake-up always crosses to another one
    /// (the scheduler otherwise moves a woken process as it sees fit). The
    /// monitor and the launcher are not pinned.
    #[arg(long)]
    pub pin: bool,
    /// Seconds to wait for the agents to start.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// Record the run to this MCAP file [default:
    /// runs/TASK-COMM-Nr-wWORK-seedSEED-runRUN-HASH.mcap].
    #[arg(long, value_name = "FILE", conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not record the run (no monitor process).
    #[arg(long)]
    pub no_record: bool,
    /// Latency profiling: every message stamped with the monotonic clock;
    /// report per stage and robot p50, p90, p99, p99.9 and max, and record
    /// the samples (`/latency`).
    #[arg(long)]
    pub latency: bool,
    /// Chunk compression of the recording: zstd, lz4 or none.
    #[arg(long, default_value = "zstd")]
    pub compression: Compression,
    /// Test hook: how often the monitor looks for new messages, in ms (a
    /// slow monitor lets the fleet run a whole window ahead of it).
    #[arg(long, hide = true, default_value_t = 5)]
    pub monitor_poll_ms: u64,
    /// Test hook: make robot R's agent misbehave (`R=crash@STEP`,
    /// `R=hang@STEP`, `R=stubborn`).
    #[arg(long, hide = true, value_parser = parse_misbehave)]
    pub misbehave: Vec<(usize, Misbehave)>,
}

fn parse_misbehave(s: &str) -> Result<(usize, Misbehave), String> {
    let (r, m) = s.split_once('=').ok_or_else(|| format!("'{s}' is not ROBOT=crash@STEP or ROBOT=hang@STEP"))?;
    Ok((r.parse().map_err(|_| format!("'{r}' is not a robot"))?, m.parse()?))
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
    /// With `--latency`: per stage and robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency: Option<fleet_services::latency::LatencyReport>,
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
                path: r.path,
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
                "recorded {total} messages ({:.1} MB) to {}, {} gaps",
                self.bytes as f64 / 1e6,
                self.path.display(),
                self.gaps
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
            "\nfleet {}: {} processes ({} agents started), {}, {:.0} steps/s, {} missed deadlines, {} late commands",
            self.fleet_id,
            self.result.robots + 1 + self.recording.is_some() as usize,
            self.agents_started,
            mode,
            self.steps_per_second,
            self.missed_deadlines,
            self.late_commands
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
}

/// Run a real fleet as `fleet run ARGS` would, from this process.
pub fn launch_with_args(args: &[String]) -> Result<LaunchReport> {
    use clap::Parser;
    let all = ["fleet", "run"].into_iter().map(String::from).chain(args.iter().cloned());
    let cli = crate::cli::Cli::try_parse_from(all)?;
    let crate::cli::Command::Run(cmd) = cli.command else { unreachable!("parsed as run") };
    launch(&cmd.run, &cmd.launch)
}

/// Run one fleet to its end.
pub fn launch(run: &RunArgs, args: &LaunchArgs) -> Result<LaunchReport> {
    let setup = run.setup()?;
    let fleet = args.fleet_id.clone().unwrap_or_else(|| format!("f{}", std::process::id()));
    channels::validate_fleet_id(&fleet)?;
    if let Some((r, _)) = args.misbehave.iter().find(|(r, _)| *r >= setup.config.robots) {
        bail!("--misbehave names robot {r}, but the fleet has robots 0..{}", setup.config.robots);
    }
    if let Some(hz) = args.rate
        && !(hz.is_finite() && hz > 0.0 && hz <= 100_000.0)
    {
        bail!("rate {hz} Hz is outside (0, 100000]");
    }
    let record = match (&args.record, args.no_record) {
        (_, true) => None,
        (Some(p), false) => Some(p.clone()),
        (None, false) => Some(fleet_monitor::default_path(&setup)),
    };
    // What killed fleets left behind goes first, through iceoryx2's own clean-up.
    let cleaned = channels::cleanup_dead_nodes(None)?;
    if !cleaned.is_empty() {
        eprintln!("fleet: cleaned up {} dead iceoryx2 node(s) of earlier runs", cleaned.len());
    }
    if let Some(node) = channels::fleet_alive(&fleet)? {
        return Err(ChannelError::InUse(fleet.clone())).with_context(|| format!("node {node} is running"));
    }
    if let Some(path) = &record {
        // Fail before anything starts if the file cannot be written.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .with_context(|| format!("cannot write the recording {}", path.display()))?;
    }

    let report = {
        let node = channels::node(&fleet, Role::Launcher)?;
        // Claim the id atomically: only one launcher can create the claim service.
        let _claim = claim(&node, &fleet)?;
        let dir = RunDir::new(&fleet, &setup)?;
        supervise(&node, &fleet, &setup, &dir.setup, args, record.as_deref())
    };
    // Everything of the fleet is gone once its processes and ports are.
    let _ = channels::cleanup_dead_nodes(Some(&format!("fleet-{fleet}-")));
    let left = channels::fleet_resources(&fleet)?;
    if !left.is_empty() {
        eprintln!("fleet: warning: fleet {fleet} left iceoryx2 resources behind: {left:?}");
    }
    report
}

/// Create the fleet's claim service; it exists while the launcher holds the
/// returned factory, and a second launcher with the same id cannot create it.
fn claim(node: &Node<channels::Ipc>, fleet: &str) -> Result<channels::Event> {
    let name: ServiceName = format!("fleet/{fleet}/claim").as_str().try_into().map_err(|e| anyhow!("{e:?}"))?;
    node.service_builder(&name)
        .event()
        .max_nodes(4)
        .create()
        .map_err(|_| ChannelError::InUse(fleet.to_string()))
        .map_err(anyhow::Error::from)
}

/// The run's temporary folder, holding the setup for the processes; removed
/// when the run is over.
pub(crate) struct RunDir {
    pub(crate) dir: PathBuf,
    /// The setup file.
    pub(crate) setup: PathBuf,
}

impl RunDir {
    /// A fresh folder for run `name` (a fleet id) of this process.
    pub(crate) fn new(name: &str, setup: &Setup) -> Result<RunDir> {
        let dir = std::env::temp_dir().join(format!("fleet-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let d = RunDir { setup: dir.join("setup.json"), dir };
        std::fs::write(&d.setup, setup.to_json()).context("cannot write the run setup")?;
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
    fn kill(&mut self, fleet: &str) {
        self.killed = true;
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = channels::cleanup_dead_nodes(Some(&format!("fleet-{fleet}-")));
    }

    /// Start the robot's next incarnation.
    fn restart(&mut self, fleet: &str, setup_path: &Path, robot: usize, args: &LaunchArgs) -> Result<()> {
        self.incarnation += 1;
        self.child = Some(spawn_agent(fleet, setup_path, robot, self.incarnation, args)?);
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

fn spawn_agent(fleet: &str, setup_path: &Path, robot: usize, incarnation: u32, args: &LaunchArgs) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("robot-agent")
        .args(["--fleet-id", fleet, "--robot", &robot.to_string(), "--incarnation", &incarnation.to_string()])
        .arg("--setup")
        .arg(setup_path)
        .args(["--wait", &args.wait.to_string(), "--startup-timeout", &args.startup_timeout.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    if args.latency {
        cmd.arg("--latency");
    }
    if let Some((_, m)) = args.misbehave.iter().find(|(r, _)| *r == robot)
        && incarnation == 0
    {
        let text = match m {
            Misbehave::CrashAt(s) => format!("crash@{s}"),
            Misbehave::HangAt(s) => format!("hang@{s}"),
            Misbehave::Stubborn => "stubborn".to_string(),
        };
        cmd.args(["--misbehave", &text]);
    }
    let child = cmd.spawn().with_context(|| format!("cannot start the agent of robot {robot}"))?;
    if args.pin {
        pin(child.id(), 1 + robot);
    }
    Ok(child)
}

/// With `--pin`: pin process `pid` to the `k`-th CPU (modulo their number)
/// of those this command may use. A process that cannot be pinned runs
/// unpinned, with a warning: the run itself is the same either way.
fn pin(pid: u32, k: usize) {
    use fleet_services::process::{allowed_cpus, placement};
    let pinned = allowed_cpus().and_then(|cpus| fleet_services::process::pin(pid, &[placement(&cpus, k)?]));
    if let Err(e) = pinned {
        eprintln!("fleet: cannot pin process {pid} ({e}); it runs unpinned");
    }
}

fn supervise(
    node: &Node<channels::Ipc>,
    fleet: &str,
    setup: &Setup,
    setup_path: &Path,
    args: &LaunchArgs,
    record: Option<&Path>,
) -> Result<LaunchReport> {
    let c = &setup.config;
    let n = c.robots;
    let events_in = channels::fleet_events(node, fleet)?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let control_out = channels::control(node, fleet)?.publisher_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let to_arena = channels::to_arena(node, fleet)?.notifier_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let woken = channels::to_launcher(node, fleet)?.listener_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let hellos = channels::hello(node, fleet)?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let tell_arena = |kind: ControlKind, robot: usize| -> Result<()> {
        control_out
            .send_copy(Control { robot: robot as u32, step: 0, kind: kind as u8, _pad: [0; 3] })
            .map_err(|e| anyhow!("{e:?}"))?;
        to_arena.notify_with_custom_event_id(event_id(CONTROL_EVENT)).map_err(|e| anyhow!("{e:?}"))?;
        Ok(())
    };

    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    // The monitor first: the arena waits until it has subscribed to everything.
    let mut monitor = match record {
        Some(path) => {
            let mut cmd = Command::new(&exe);
            cmd.arg("monitor")
                .args(["--fleet-id", fleet])
                .arg("--setup")
                .arg(setup_path)
                .arg("--out")
                .arg(path)
                .args(["--compression", &args.compression.to_string()])
                .args(["--startup-timeout", &args.startup_timeout.to_string()])
                .args(["--poll-ms", &args.monitor_poll_ms.to_string()])
                .stdin(Stdio::null())
                .stdout(Stdio::piped());
            if args.rate.is_some() {
                cmd.arg("--realtime");
            }
            if args.latency {
                cmd.arg("--latency");
            }
            let mut child = cmd.spawn().context("cannot start the monitor")?;
            let reader = collect_stdout(&mut child);
            Some((child, reader, path.to_path_buf()))
        }
        None => None,
    };
    let mut monitor_problem: Option<String> = None;
    let mut monitor_gone = false;
    let mut arena_cmd = Command::new(exe);
    arena_cmd
        .arg("arena")
        .args(["--fleet-id", fleet])
        .arg("--setup")
        .arg(setup_path)
        .args(["--deadline-ms", &args.deadline_ms.to_string(), "--hang-limit", &args.hang_limit.to_string()])
        .args(["--wait", &args.wait.to_string(), "--startup-timeout", &args.startup_timeout.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped());
    if let Some(hz) = args.rate {
        arena_cmd.args(["--rate", &hz.to_string()]);
    }
    if monitor.is_some() {
        arena_cmd.arg("--monitor");
    }
    if args.latency {
        arena_cmd.arg("--latency");
    }
    let mut arena = arena_cmd.spawn().context("cannot start the arena")?;
    if args.pin {
        pin(arena.id(), 0);
    }
    let reader = collect_stdout(&mut arena);

    let mut agents: Vec<Agent> = Vec::with_capacity(n);
    let mut started = 0usize;
    for i in 0..n {
        let mut child = spawn_agent(fleet, setup_path, i, 0, args)?;
        started += 1;
        let doomed = c.faults.kills.iter().any(|k| k.robot == i && k.step == 0);
        if doomed {
            // Killed during start-up, as planned: a real SIGKILL once the
            // agent has announced itself, before the first step. (A process
            // killed in the middle of opening its services leaves records
            // that iceoryx2 0.10 cannot remove, so the kill waits for the
            // announcement; the agent is still starting up.)
            let until = Instant::now() + Duration::from_secs(args.startup_timeout);
            'announced: while Instant::now() < until && child.try_wait()?.is_none() {
                while let Some(h) = hellos.receive().map_err(|e| anyhow!("{e:?}"))? {
                    if h.payload().robot as usize == i {
                        break 'announced;
                    }
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            let _ = child.kill();
            let _ = child.wait();
            let _ = channels::cleanup_dead_nodes(Some(&format!("fleet-{fleet}-")));
        }
        agents.push(Agent { child: if doomed { None } else { Some(child) }, incarnation: 0, killed: doomed });
    }

    let mut interrupted = false;
    // Set once the arena reports the end: agents exiting now are shutting down.
    let mut finishing = false;
    let arena_status;
    loop {
        channels::wait_on(&woken, Duration::from_millis(50), |_| {})?;
        if channels::termination_requested() && !interrupted {
            // Ctrl-C or SIGTERM: ask the arena to stop where it is.
            interrupted = true;
            let _ = tell_arena(ControlKind::Stop, 0);
        }
        while let Some(sample) = events_in.receive().map_err(|e| anyhow!("{e:?}"))? {
            let ev = *sample.payload();
            let i = ev.robot as usize;
            match EventKind::from_u8(ev.kind) {
                Some(EventKind::KillRequest) if i < n => {
                    agents[i].kill(fleet);
                    tell_arena(ControlKind::Killed, i)?;
                    if c.faults.restart {
                        agents[i].restart(fleet, setup_path, i, args)?;
                        started += 1;
                    }
                }
                Some(EventKind::Finished | EventKind::Stopped) => finishing = true,
                Some(EventKind::RobotFailed) if i < n && ev.reason == FailReason::Hung as u8 => {
                    // Alive but silent: it will not come back by itself.
                    agents[i].kill(fleet);
                    if c.faults.restart {
                        agents[i].restart(fleet, setup_path, i, args)?;
                        started += 1;
                    }
                }
                _ => {}
            }
        }
        // Agents that exited on their own: a crash, unless the run is ending.
        for (i, a) in agents.iter_mut().enumerate() {
            let status = match a.child.as_mut() {
                Some(child) => child.try_wait().ok().flatten(),
                None => None,
            };
            let Some(status) = status else { continue };
            a.child = None;
            if !a.killed && !finishing && !status.success() {
                let _ = channels::cleanup_dead_nodes(Some(&format!("fleet-{fleet}-")));
                let _ = tell_arena(ControlKind::AgentExited, i);
                if c.faults.restart && !interrupted {
                    a.restart(fleet, setup_path, i, args)?;
                    started += 1;
                }
            }
        }
        // The monitor exits once it has recorded the end; earlier, the run
        // goes on unrecorded.
        if !monitor_gone
            && let Some((child, _, _)) = monitor.as_mut()
            && let Some(status) = child.try_wait()?
        {
            monitor_gone = true;
            if !status.success() {
                let problem =
                    format!("the monitor died during the run ({status}); the file ends at its last complete chunk");
                eprintln!("fleet: {problem}");
                monitor_problem = Some(problem);
                let _ = channels::cleanup_dead_nodes(Some(&format!("fleet-{fleet}-")));
            }
            tell_arena(ControlKind::MonitorExited, 0)?;
        }
        if let Some(status) = arena.try_wait()? {
            arena_status = status;
            break;
        }
    }

    // The arena has told the agents to exit; give them a moment, then make
    // sure (an agent that ignores the shutdown gets a SIGKILL).
    let grace = Instant::now() + Duration::from_secs(AGENT_EXIT_GRACE_SECS);
    for a in agents.iter_mut() {
        if let Some(mut child) = a.child.take() {
            loop {
                if child.try_wait().ok().flatten().is_some() {
                    break;
                }
                if Instant::now() > grace {
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    // The monitor closes its file once it has recorded the end (or seen the arena go).
    let recording = monitor.map(|(mut child, reader, path)| {
        let until = Instant::now() + Duration::from_secs(MONITOR_EXIT_GRACE_SECS);
        while child.try_wait().ok().flatten().is_none() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        if child.try_wait().ok().flatten().is_none() {
            let _ = child.kill();
            monitor_problem.get_or_insert_with(|| {
                format!("the monitor did not finish within {MONITOR_EXIT_GRACE_SECS} s and was killed")
            });
        }
        let _ = child.wait();
        let out = reader.join().unwrap_or_default();
        let report = out.lines().last().and_then(|l| serde_json::from_str::<MonitorReport>(l).ok());
        RecordingInfo::from_monitor(&path, report, monitor_problem.take())
    });
    let out = reader.join().unwrap_or_default();
    if !arena_status.success() {
        bail!("the arena of fleet {fleet} failed ({arena_status}); see its message above");
    }
    let line = out.lines().last().ok_or_else(|| anyhow!("the arena of fleet {fleet} reported nothing"))?;
    let report: ArenaReport =
        serde_json::from_str(line).with_context(|| format!("the arena's report is not valid: {line}"))?;
    Ok(LaunchReport {
        result: report.result,
        fleet_id: fleet.to_string(),
        transport: "ipc",
        mode: match args.rate {
            Some(hz) => format!("real time at {hz} Hz"),
            None => format!("lockstep, {} wait", args.wait),
        } + if args.pin { ", pinned" } else { "" },
        stopped: report.stopped || interrupted,
        missed_deadlines: report.missed_deadlines,
        late_commands: report.late_commands,
        wall_seconds: report.wall_seconds,
        steps_per_second: report.steps_per_second,
        agents_started: started,
        recording,
        latency: report.latency,
    })
}
