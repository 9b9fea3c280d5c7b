//! The summary of a run as a fleet: [`LaunchReport`] (the run's result
//! and what the runtime saw), [`RecordingInfo`] (what became of its
//! recording), their summary lines, and the report of a fleet stopped
//! before its arena started.

use super::options::LaunchOptions;
use anyhow::Result;
use fleet_core::config::Setup;
use fleet_core::result::RunResult;
use fleet_core::text::count;
use fleet_monitor::node::{LiveView, MonitorReport};
use serde::Serialize;
use std::path::{Path, PathBuf};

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
    pub(super) fn from_monitor(path: &Path, report: Option<MonitorReport>, problem: Option<String>) -> RecordingInfo {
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

/// The report of a fleet stopped (Ctrl-C, SIGTERM) before its arena started:
/// the world as it was generated, no step run.
pub(super) fn stopped_before_start(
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

pub(super) fn mode(args: &LaunchOptions) -> String {
    let clock = match args.rate {
        Some(hz) => format!("real time at {hz} Hz"),
        None => format!("lockstep, {} wait", args.wait),
    };
    clock + if args.pin { ", pinned" } else { "" }
}
