//! The end of a run: the agents and the monitor get their grace to exit,
//! the recording is closed or what a dead monitor wrote put in place, and
//! the arena's report becomes the [`LaunchReport`].

use super::report::{LaunchReport, RecordingInfo, mode, stopped_before_start};
use super::supervisor::Supervisor;
use anyhow::{Context, Result, anyhow, bail};
use fleet_arena::node::ArenaReport;
use fleet_monitor::node::{LiveView, MonitorReport};
use std::process::Child;
use std::time::{Duration, Instant};

/// Seconds agents get to exit after the run before they are killed.
const AGENT_EXIT_GRACE_SECS: u64 = 3;

/// Seconds the monitor gets to close its file after the run before it is killed.
const MONITOR_EXIT_GRACE_SECS: u64 = 30;

impl Supervisor<'_> {
    /// After the arena: the agents get a moment to exit (one that ignores
    /// the shutdown gets a SIGKILL), the monitor to close its file; then
    /// the arena's report.
    pub(super) fn end(mut self, arena_status: std::process::ExitStatus) -> Result<LaunchReport> {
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
