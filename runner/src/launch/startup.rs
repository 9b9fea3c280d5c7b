//! The start-up: the monitor, the arena and one agent per robot started in
//! that order; the handshake of the agents' announcements (a start-up kill
//! waits for its agent's, an agent command that exits before it, or does
//! not announce itself within `--startup-timeout`, fails the launch, named).

use super::processes::{Agent, MonitorRole, collect_stdout, end_agent};
use super::supervisor::Supervisor;
use crate::agent_command::AgentCommand;
use anyhow::{Result, anyhow, bail};
use fleet_core::channels;
use std::time::{Duration, Instant};

impl Supervisor<'_> {
    /// Start the monitor (first: the arena waits until it has subscribed to
    /// everything), the arena, and one agent per robot.
    pub(super) fn start(&mut self) -> Result<()> {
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

    /// Is robot `i`'s agent, in its present incarnation, one that has
    /// announced itself?
    pub(super) fn joined(&self, i: usize, incarnation: u32) -> bool {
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

    /// Past `--startup-timeout`, an agent command whose agent has not
    /// announced itself fails the launch, with every such robot named; they
    /// are killed (the arena is then stopped).
    pub(super) fn on_startup_timeout(&mut self) {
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
}

/// "the agent command 'X' of robot 1 exited with status 3 before it joined".
pub(super) fn exited_before_joining(own: &AgentCommand, robot: usize, status: std::process::ExitStatus) -> String {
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
