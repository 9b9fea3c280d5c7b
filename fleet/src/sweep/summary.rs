//! What a sweep did: its summary, as JSON and as the line it prints.

use super::options::Transport;
use super::shard::Shard;
use fleet_core::text::count;
use serde::Serialize;
use std::fmt;
use std::path::PathBuf;

/// A value serialized as its text (`K/N` for a shard).
pub(crate) fn as_text<T: fmt::Display, S: serde::Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// What a sweep did.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSummary {
    pub grid: String,
    pub out: PathBuf,
    pub records: PathBuf,
    #[serde(serialize_with = "as_text")]
    pub shard: Shard,
    pub transport: Transport,
    pub jobs: usize,
    /// Replicates of the protocol in the grid.
    pub replicates: u32,
    /// The replicates the folder held before this sweep grew it (absent
    /// unless it did).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grown_from: Option<u32>,
    /// Runs of the whole grid, and of this shard.
    pub grid_runs: usize,
    pub shard_runs: usize,
    /// Runs of this shard already recorded before this sweep started.
    pub skipped: usize,
    pub ran: usize,
    pub timeouts: usize,
    /// Runs that ended because every robot had failed.
    pub all_failed: usize,
    pub robot_steps: u64,
    pub seconds: f64,
    pub robot_steps_per_second: f64,
}

impl SweepSummary {
    pub fn text(&self) -> String {
        let skipped = if self.skipped > 0 { format!(" ({} already recorded)", self.skipped) } else { String::new() };
        let shard = if self.shard == Shard::WHOLE { String::new() } else { format!(", shard {}", self.shard) };
        let all_failed = match self.all_failed {
            0 => String::new(),
            n => format!(", {n} in which every robot failed"),
        };
        let replicates = match (self.replicates, self.grown_from) {
            (1, _) => String::new(),
            (n, None) => format!(" ({n} replicates)"),
            (n, Some(had)) => format!(" (grown from {had} to {n} replicates)"),
        };
        format!(
            "sweep {}{replicates}{shard}: ran {} of {}{skipped} in {}, {} at a time ({}): {} robot-steps/s, {}{all_failed}\nrecords in {}; tables and figures: fleet report {}",
            self.grid,
            self.ran,
            count(self.shard_runs as u64, "run"),
            wall_time(self.seconds),
            self.jobs,
            match self.transport {
                Transport::InProcess => "in-process",
                Transport::Ipc => "through real fleets",
            },
            rate(self.robot_steps_per_second),
            count(self.timeouts as u64, "timeout"),
            self.records.display(),
            self.out.display(),
        )
    }
}

/// A wall time: `4.1 s`, and from a minute on also in minutes
/// (`312.4 s (5 min 12 s)`).
fn wall_time(seconds: f64) -> String {
    if seconds < 60.0 {
        return format!("{seconds:.1} s");
    }
    let whole = seconds.round() as u64;
    let (h, m, s) = (whole / 3600, whole / 60 % 60, whole % 60);
    let long = if h > 0 { format!("{h} h {m} min {s} s") } else { format!("{m} min {s} s") };
    format!("{seconds:.1} s ({long})")
}

/// A rate with a unit prefix: 5.28 M, 730 k.
fn rate(per_second: f64) -> String {
    if per_second >= 1e6 { format!("{:.2} M", per_second / 1e6) } else { format!("{:.0} k", per_second / 1e3) }
}
