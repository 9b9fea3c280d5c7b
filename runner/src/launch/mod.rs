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
//!
//! A robot may run a program of its own as its agent (`--agent-command`,
//! [`crate::agent_command`]), supervised exactly as the built-in one; one
//! that cannot start, exits before it joins (announces itself) or does not
//! join within `--startup-timeout` fails the launch, named, and the fleet is
//! stopped as by Ctrl-C.
//!
//! This module holds the entry point, [`launch`]: the checks of the
//! options, the fleet id's claim, the run's private folder ([`RunDir`]),
//! and the clean-up after the run. The rest is in rooms of its own:
//! [`options`] (how to run a fleet), [`target`] (where the recording goes:
//! the default name, the target's checks), [`processes`] (what each process
//! is started with, an agent's incarnations), [`ports`] (the launcher's
//! iceoryx2 ports), [`supervisor`] (one fleet under supervision), with its
//! phases [`startup`] (the start-up and the agents' announcements),
//! [`watch`] (a round of the watch: kills, restarts, exits) and [`end`]
//! (the end of the run), and [`report`] (the run's summary).

mod end;
mod options;
mod ports;
mod processes;
mod report;
mod startup;
mod supervisor;
pub mod target;
mod watch;

pub use options::{
    DEFAULT_DEADLINE_MS, DEFAULT_HANG_LIMIT, DEFAULT_MAX_RESTARTS, DEFAULT_MONITOR_POLL_MS,
    DEFAULT_STARTUP_TIMEOUT_SECS, LaunchOptions, Recording,
};
pub use report::{LaunchReport, RecordingInfo};

use anyhow::{Context, Result, bail};
use fleet_core::channels::{self, Role};
use fleet_core::config::Setup;
use fleet_core::isolation;
use processes::CLEANUP_PATIENCE;
use std::path::PathBuf;
use std::time::Duration;
use supervisor::supervise;

/// The longest a launcher waits for the claim of a fleet id held by
/// someone else: long enough for a killed fleet's monitor to close its
/// file and for another launcher's sweep to look at the claim, short enough
/// that a fleet id in use is refused at once.
const CLAIM_PATIENCE: Duration = Duration::from_secs(3);

/// Run one fleet to its end.
///
/// Start-up, in order: what dead fleets left is removed ([`isolation::sweep_dead`]),
/// the fleet id is claimed ([`isolation::Claim`], refused if a fleet of that
/// id runs), the setup is written to a private folder, and the processes
/// start, each bound to the launcher ([`fleet_core::process::supervised`]).
/// Every wait of it is bounded by `--startup-timeout`. After the run, when
/// every process is gone, every file of the fleet is removed.
pub fn launch(setup: &Setup, args: &LaunchOptions) -> Result<LaunchReport> {
    // First: a Ctrl-C from here on stops the fleet, and is never lost.
    channels::handle_termination();
    let fleet = args.fleet_id.clone().unwrap_or_else(|| format!("f{}", std::process::id()));
    channels::validate_fleet_id(&fleet)?;
    if let Some((r, _)) = args.misbehave.iter().find(|(r, _)| *r >= setup.config.robots) {
        bail!("--misbehave names robot {r}, but the fleet has robots 0..{}", setup.config.robots);
    }
    args.agent_commands.check(setup.config.robots)?;
    if let Some((r, own)) = args.misbehave.iter().find_map(|(r, _)| Some((r, args.agent_commands.of(*r)?))) {
        bail!("--misbehave names robot {r}, which runs the agent command {own}");
    }
    if let Some(hz) = args.rate
        && !(hz.is_finite() && hz > 0.0 && hz <= 100_000.0)
    {
        bail!("rate {hz} Hz is outside (0, 100000]");
    }
    let record = match &args.record {
        Recording::Off => None,
        Recording::To(p) => Some(p.clone()),
        Recording::Default => Some(target::default_path(setup)),
    };
    if let Some(path) = &record {
        // Fail before anything starts if the file cannot be written.
        target::check_target(path, &fleet)?;
    }
    let swept = isolation::sweep_dead();
    if !swept.is_empty() {
        fleet_core::say!("fleet: removed what {} dead fleet(s) left in iceoryx2: {}", swept.len(), swept.join(", "));
    }
    let patience = CLAIM_PATIENCE.min(Duration::from_secs(args.startup_timeout));
    let claim = isolation::Claim::take(&fleet, patience)?;
    // An earlier fleet of this id may have died between the sweep and the claim.
    claim.wipe();
    let report = {
        let node = channels::node(&fleet, Role::Launcher)?;
        // What every process (the monitor, and so the recording) reads
        // says which robots run programs of their own.
        let setup = &args.agent_commands.in_setup(setup);
        let dir = RunDir::new(&claim, setup)?;
        supervise(&node, &claim, setup, &dir.setup, args, record.as_deref())
    };
    // Every process is gone: what their nodes left goes through iceoryx2's
    // own clean-up first (bounded), then every file of the fleet by name.
    let _ = channels::cleanup_dead_nodes(&fleet, CLEANUP_PATIENCE);
    claim.wipe();
    report
}

/// The run's private folder, holding the setup for the processes: made
/// fresh by `mkdtemp` (mode 0700, never an existing folder or a link),
/// named after the fleet (`fleet.ID.XXXXXX` in the temporary folder) so
/// that the next launcher removes it if this one is killed, and removed
/// when the run is over.
pub struct RunDir {
    pub dir: PathBuf,
    /// The setup file.
    pub setup: PathBuf,
}

impl RunDir {
    /// A fresh folder for the run of the fleet `claim` holds.
    pub fn new(claim: &isolation::Claim, setup: &Setup) -> Result<RunDir> {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let template = std::env::temp_dir().join(isolation::prefix(claim.fleet()));
        let dir = fleet_core::process::private_dir(&template)
            .with_context(|| format!("cannot create a run folder {}XXXXXX", template.display()))?;
        let d = RunDir { setup: dir.join("setup.json"), dir };
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&d.setup)
            .with_context(|| format!("cannot write the run setup {}", d.setup.display()))?;
        file.write_all(setup.to_json().as_bytes()).context("cannot write the run setup")?;
        Ok(d)
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
