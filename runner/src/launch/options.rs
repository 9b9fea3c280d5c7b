//! How to run a fleet beyond the run itself: [`LaunchOptions`], what
//! `fleet run`'s options give and a sweep or a benchmark sets in code,
//! their defaults, and where the recording goes ([`Recording`]).

use crate::agent_command::AgentCommands;
use fleet_agent::node::Misbehave;
use fleet_core::channels::WaitMode;
use fleet_monitor::recorder::Compression;
use std::path::PathBuf;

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
