//! `fleet run`: a fleet of processes, launched and supervised.

use crate::agent_command::{self, AgentCommand, AgentCommands};
use crate::args::RunArgs;
use crate::launch::{
    DEFAULT_DEADLINE_MS, DEFAULT_HANG_LIMIT, DEFAULT_MAX_RESTARTS, DEFAULT_MONITOR_POLL_MS,
    DEFAULT_STARTUP_TIMEOUT_SECS, LaunchOptions, Recording,
};
use crate::output::{EXIT_STOPPED, emit, exit_code};
use anyhow::{Context, Result};
use clap::Args;
use fleet_agent::node::Misbehave;
use fleet_core::channels::WaitMode;
use fleet_monitor::recorder::Compression;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct RunCmd {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub launch: LaunchArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// Options of `fleet run` beyond those of the run itself.
#[derive(Args, Debug, Clone)]
pub struct LaunchArgs {
    /// Fleet id: names every service and node of this fleet [default: f<pid>].
    #[arg(long)]
    pub fleet_id: Option<String>,
    /// Lockstep per-step deadline, in ms (at least 1).
    #[arg(long, default_value_t = DEFAULT_DEADLINE_MS, value_parser = clap::value_parser!(u64).range(1..))]
    pub deadline_ms: u64,
    /// Missed deadlines after which a live but silent agent counts as hung
    /// (at least 1).
    #[arg(long, default_value_t = DEFAULT_HANG_LIMIT, value_parser = clap::value_parser!(u32).range(1..))]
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
    /// Seconds the start-up may take, every step of it (claiming the fleet
    /// id, the processes starting, the agents announcing themselves, the
    /// monitor getting ready); at least 1.
    #[arg(long, default_value_t = DEFAULT_STARTUP_TIMEOUT_SECS, value_parser = clap::value_parser!(u64).range(1..))]
    pub startup_timeout: u64,
    /// Agents started per robot after its first, at most: restarts after a
    /// kill (--restart, planned or from the live view), a crash or a hang.
    /// Past it the robot stays down, and the run says so.
    #[arg(long, default_value_t = DEFAULT_MAX_RESTARTS)]
    pub max_restarts: u32,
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
    /// Run the program CMD as every robot's agent (`CMD`) or as robot
    /// ROBOT's (`ROBOT=CMD`, before the one for all; repeatable), in place
    /// of the built-in agent.
    ///
    /// CMD is split into words as a shell would (quotes, backslashes), but
    /// there is no shell: write `sh -c 'exec ...'` for one. The launcher
    /// appends `--fleet-id ID --setup FILE --robot N --incarnation K` (and
    /// `--latency` when profiling) and sets the same in the environment:
    /// FLEET_ID, FLEET_SETUP, FLEET_ROBOT, FLEET_INCARNATION, FLEET_LATENCY
    /// (1 or 0). What it prints on stdout goes to fleet's stderr. It is
    /// supervised as the built-in agent is (deadlines, hangs, --kill,
    /// --restart, --pin, the claim). One that cannot start, exits before it
    /// has announced itself, or has not announced itself within
    /// --startup-timeout fails the run, named, with nothing left behind.
    #[arg(long, value_name = "[ROBOT=]CMD", value_parser = agent_command::parse_value)]
    pub agent_command: Vec<(Option<usize>, AgentCommand)>,
    /// Chunk compression of the recording: zstd, lz4 or none.
    #[arg(long, default_value = "zstd")]
    pub compression: Compression,
    /// Record every perception slice (`/perception`) too, as before. Without
    /// it a lockstep recording leaves them out: `fleet replay FILE
    /// --perception` derives them, message for message.
    #[arg(long, conflicts_with = "no_record")]
    pub record_perception: bool,
    /// Serve the fleet live over the Foxglove WebSocket protocol while it
    /// runs, at ADDR (HOST:PORT, or a port on 127.0.0.1; port 0 picks a
    /// free one; the address is printed, even with -q), given bare the
    /// Foxglove app's [default: 127.0.0.1:8765]. Channels as recorded, at
    /// most 30 frames a second; services kill, restart, set_drop_rate,
    /// set_comm_range, pause, resume and stop, applied at the next step
    /// boundary and recorded, each taking the token printed with the
    /// address. Browser pages are let in from the Foxglove and Lichtblick
    /// apps and http://localhost:* only. Works with and without a
    /// recording; with --rate a person can watch.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_LIVE_ADDR, value_parser = parse_live)]
    pub live: Option<SocketAddr>,
    /// Serve --live on an address other machines reach (0.0.0.0, a LAN
    /// address): anyone who reaches it watches the fleet, and with the
    /// token steers it. Without it such an address is refused.
    #[arg(long, requires = "live")]
    pub live_expose: bool,
    /// Let browser pages of ORIGIN (as `https://host[:port]`) connect to
    /// --live, besides the apps'; may be repeated.
    #[arg(long, value_name = "ORIGIN", requires = "live", value_parser = parse_origin)]
    pub live_origin: Vec<String>,
    /// No progress on stderr (a real-time run shows its step: a bar on a
    /// terminal, otherwise a line every 5 s; a recorded lockstep run a bar
    /// on a terminal).
    #[arg(long, short)]
    pub quiet: bool,
    /// Test hook: how often the monitor looks for new messages, in ms (a
    /// slow monitor lets the fleet run a whole window ahead of it).
    #[arg(long, hide = true, default_value_t = DEFAULT_MONITOR_POLL_MS)]
    pub monitor_poll_ms: u64,
    /// Test hook: make robot R's agent misbehave (`R=crash@STEP`,
    /// `R=hang@STEP`, `R=stubborn`, `R=silent`, `R=mute-radio`,
    /// `R=poison-radio`).
    #[arg(long, hide = true, value_parser = parse_misbehave)]
    pub misbehave: Vec<(usize, Misbehave)>,
    /// Benchmark baseline: the built-in agents notify the arena after every
    /// command instead of counting them (the arena wakes once a step).
    #[arg(long, hide = true)]
    pub notify_every_command: bool,
}

/// Where `--live` serves without an address: the Foxglove app's default.
const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";

/// `HOST:PORT` (resolved) or `PORT` (on 127.0.0.1).
fn parse_live(s: &str) -> Result<SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    let mut found = s.to_socket_addrs().map_err(|e| format!("'{s}' is not HOST:PORT or a port: {e}"))?;
    found.next().ok_or_else(|| format!("'{s}' names no address"))
}

/// `scheme://host[:port]`, as a browser sends it in `Origin`.
fn parse_origin(s: &str) -> Result<String, String> {
    match s.trim_end_matches('/').split_once("://") {
        Some((scheme, host)) if !scheme.is_empty() && !host.is_empty() && !host.contains('/') => Ok(s.to_string()),
        _ => Err(format!("'{s}' is not an origin (scheme://host[:port], as https://viewer.example.org)")),
    }
}

fn parse_misbehave(s: &str) -> Result<(usize, Misbehave), String> {
    let (r, m) = s.split_once('=').ok_or_else(|| format!("'{s}' is not ROBOT=crash@STEP or ROBOT=hang@STEP"))?;
    Ok((r.parse().map_err(|_| format!("'{r}' is not a robot"))?, m.parse()?))
}

impl LaunchArgs {
    /// The launch these options ask for.
    pub fn options(&self) -> LaunchOptions {
        LaunchOptions {
            fleet_id: self.fleet_id.clone(),
            deadline_ms: self.deadline_ms,
            hang_limit: self.hang_limit,
            rate: self.rate,
            wait: self.wait,
            pin: self.pin,
            startup_timeout: self.startup_timeout,
            max_restarts: self.max_restarts,
            record: match (&self.record, self.no_record) {
                (_, true) => Recording::Off,
                (Some(path), false) => Recording::To(path.clone()),
                (None, false) => Recording::Default,
            },
            latency: self.latency,
            compression: self.compression,
            record_perception: self.record_perception,
            monitor_poll_ms: self.monitor_poll_ms,
            misbehave: self.misbehave.clone(),
            notify_every_command: self.notify_every_command,
            agent_commands: AgentCommands(self.agent_command.clone()),
            live: self.live,
            live_expose: self.live_expose,
            live_origins: self.live_origin.clone(),
            progress: !self.quiet,
        }
    }
}

/// Set the run up, launch it, print its report.
pub fn run(args: RunCmd) -> Result<ExitCode> {
    if let Some(addr) = args.launch.live
        && let Some(why) = fleet_monitor::live::gate::refuse_address(addr, args.launch.live_expose)
    {
        anyhow::bail!("--live {addr}: {why}");
    }
    let report = crate::launch::launch(&args.run.setup()?, &args.launch.options())?;
    if args.json {
        emit(&serde_json::to_string(&report).context("cannot encode the result")?)?;
    } else {
        emit(&report.summary())?;
    }
    Ok(if report.stopped { ExitCode::from(EXIT_STOPPED) } else { exit_code(&report.result) })
}
