//! One fleet under supervision: [`Supervisor`], its processes and what
//! has been seen of them, and [`supervise`], which starts the fleet, runs
//! the watch round by round until the arena exits, and ends it. Its phases
//! are methods in the rooms beside this one: [`super::startup`] (the
//! start-up and the agents' announcements), [`super::watch`] (a round of
//! the watch: kills, restarts, exits), [`super::end`] (the end and the
//! report).

use super::options::LaunchOptions;
use super::ports::Ports;
use super::processes::{Fleet, Processes};
use super::report::{LaunchReport, stopped_before_start};
use anyhow::{Context, Result};
use fleet_core::channels;
use fleet_core::config::Setup;
use fleet_core::isolation;
use iceoryx2::prelude::*;
use std::path::Path;
use std::time::Instant;

/// One fleet under supervision: its processes and what has been seen of
/// them. One method per phase: start, a round of the watch, the end.
pub(super) struct Supervisor<'a> {
    pub(super) fleet: Fleet<'a>,
    pub(super) ports: Ports,
    pub(super) setup: &'a Setup,
    pub(super) record: Option<&'a Path>,
    pub(super) procs: Processes,
    pub(super) monitor_out: Option<std::thread::JoinHandle<String>>,
    pub(super) arena_out: Option<std::thread::JoinHandle<String>>,
    pub(super) launched: Instant,
    /// Agent processes started, restarts included.
    pub(super) started: usize,
    pub(super) interrupted: bool,
    pub(super) last_stop: Option<Instant>,
    /// The arena has reported its first step.
    pub(super) running: bool,
    /// The arena has reported the end.
    pub(super) finishing: bool,
    pub(super) monitor_problem: Option<String>,
    /// Per robot, the latest incarnation that announced itself.
    pub(super) announced: Vec<Option<u32>>,
    /// Per robot: the session (the pid it was started as) and incarnation
    /// of its agent in charge, as the arena is told.
    pub(super) sessions: Vec<Option<(u32, u32)>>,
    /// Why the launch fails (an agent command that did not start or join):
    /// the fleet is being stopped, and this is the error it ends with.
    pub(super) failure: Option<anyhow::Error>,
    /// The run's progress on stderr, if shown.
    pub(super) progress: Option<crate::progress::RunProgress>,
}

pub(super) fn supervise(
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
    /// The launch fails with `e` (the first failure is the one reported):
    /// the fleet is stopped as by Ctrl-C, and ends with this error.
    pub(super) fn fail(&mut self, e: anyhow::Error) {
        self.failure.get_or_insert(e);
    }
}
