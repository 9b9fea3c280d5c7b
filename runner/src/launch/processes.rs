//! The fleet's processes: what each is started with ([`Fleet`]: the
//! arena, the monitor, a robot's built-in agent or its agent command, each
//! bound to the launcher and optionally pinned), an agent and its
//! incarnations ([`Agent`]: killed, restarted, ended with its session), and
//! [`Processes`], which kills and reaps whatever still runs when it is
//! dropped.

use super::options::LaunchOptions;
use anyhow::{Context, Result};
use fleet_core::channels;
use fleet_core::isolation;
use fleet_core::process::Binding;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The longest one iceoryx2 clean-up of dead nodes may take before the
/// launcher carries on without it.
pub(super) const CLEANUP_PATIENCE: Duration = Duration::from_secs(2);

/// A child process and what it is.
pub(super) struct Agent {
    pub(super) child: Option<Child>,
    pub(super) incarnation: u32,
    /// Killed by the launcher on purpose (its exit is no news).
    pub(super) killed: bool,
    /// Its restarts are spent (`--max-restarts`), and this was said.
    pub(super) spent: bool,
}

/// Reap an agent that has exited (or SIGKILL it first, `kill`), then end
/// every process of its session ([`fleet_core::process::kill_session`]):
/// what it forked dies with it, and holds none of the fleet's files or
/// the launcher's stderr after it.
pub(super) fn end_agent(mut child: Child, kill: bool) {
    let session = child.id();
    if kill {
        fleet_core::process::kill_session(session);
        let _ = child.kill();
    }
    let _ = child.wait();
    fleet_core::process::kill_session(session);
}

impl Agent {
    /// SIGKILL the agent's process (if it runs), reap it, and remove what
    /// its node left in iceoryx2.
    pub(super) fn kill(&mut self, fleet: &Fleet) {
        self.killed = true;
        if let Some(child) = self.child.take() {
            end_agent(child, true);
        }
        fleet.clean();
    }

    /// Start the robot's next incarnation.
    pub(super) fn restart(&mut self, fleet: &Fleet, robot: usize) -> Result<()> {
        self.incarnation += 1;
        self.child = Some(fleet.spawn_agent(robot, self.incarnation)?);
        self.killed = false;
        Ok(())
    }
}

/// Read a child's piped stdout to its end on a thread of its own (a child
/// never blocks on a full pipe); its report is the last line.
pub(super) fn collect_stdout(child: &mut Child) -> std::thread::JoinHandle<String> {
    let mut out = child.stdout.take().expect("stdout is piped");
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    })
}

/// What every process the launcher starts is started with.
pub(super) struct Fleet<'a> {
    pub(super) id: &'a str,
    pub(super) claim: &'a isolation::Claim,
    pub(super) setup_path: &'a Path,
    pub(super) args: &'a LaunchOptions,
    pub(super) exe: PathBuf,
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
    pub(super) fn spawn_agent(&self, robot: usize, incarnation: u32) -> Result<Child> {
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
    pub(super) fn spawn_monitor(&self, path: Option<&Path>) -> Result<Child> {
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
    pub(super) fn spawn_arena(&self, monitor: MonitorRole) -> Result<Child> {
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
    pub(super) fn clean(&self) {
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
pub(super) enum MonitorRole {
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
pub(super) struct Processes {
    pub(super) monitor: Option<Child>,
    /// Where the monitor writes until it closes the file.
    pub(super) partial: Option<PathBuf>,
    pub(super) arena: Option<Child>,
    pub(super) agents: Vec<Agent>,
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
