//! The watch, one round at a time: a signal or a failed launch asks the
//! arena to stop; the arena's kill requests and hung agents are carried
//! out, and the agents restarted as the run says (at most
//! `--max-restarts`); agents and a monitor that exit on their own are told
//! to the arena.

use super::processes::end_agent;
use super::startup::exited_before_joining;
use super::supervisor::Supervisor;
use anyhow::{Result, anyhow, bail};
use fleet_core::channels;
use fleet_core::wire::{Control, ControlKind, EventKind, FailReason};
use std::process::Child;
use std::time::{Duration, Instant};

/// How long past `--startup-timeout` the launcher waits for an arena that
/// has not started, after the arena's own start-up limits.
const STARTUP_GRACE: Duration = Duration::from_secs(5);

/// How often an interrupted launcher asks the arena again to stop.
const STOP_REPEAT: Duration = Duration::from_millis(100);

impl Supervisor<'_> {
    /// One round of the watch: wait for news (at most 50 ms), then act on
    /// a signal, the arena's events, agents and a monitor that exited.
    /// `Some` once the arena has exited.
    pub(super) fn round(&mut self) -> Result<Option<std::process::ExitStatus>> {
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
    pub(super) fn spawned(&mut self, i: usize, incarnation: u32, pid: u32) -> Result<()> {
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
    pub(super) fn publish_partial(&mut self) {
        if let (Some(partial), Some(path)) = (self.procs.partial.take(), self.record) {
            let _ = fleet_monitor::publish(&partial, path);
        }
    }
}
