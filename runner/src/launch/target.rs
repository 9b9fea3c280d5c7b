//! Where a fleet's recording goes: the launcher's policy. By default under
//! `runs/`, named after the setup ([`default_path`]); a target is checked
//! before anything starts ([`check_target`]). Writing it is the monitor's:
//! a hidden partial file of its fleet beside the target
//! (`fleet_monitor::partial_path`), renamed onto it once closed
//! (`fleet_monitor::publish`, by the monitor, or by the launcher for a
//! monitor that died).

use fleet_core::config::Setup;
use fleet_monitor::{TargetError, open_partial, partial_path};
use std::path::{Path, PathBuf};

/// Where `fleet run` records by default: under `runs/`, named after the
/// configuration and seed, plus 8 hex digits of a hash of the whole setup,
/// so that runs that differ in anything else (radio, faults, parameters,
/// profiles) never overwrite each other while a rerun of the same setup,
/// which gives the same run, replaces its recording.
pub fn default_path(setup: &Setup) -> PathBuf {
    let c = &setup.config;
    let words: Vec<u64> = setup.to_json().bytes().map(u64::from).collect();
    let hash = fleet_core::seed::derive(&words) as u32;
    PathBuf::from("runs")
        .join(format!("{}-{}-{}r-w{}-seed{}-run{}-{hash:08x}.mcap", c.task, c.comm, c.robots, c.work, c.seed, c.run))
}

/// Check that `target` can take a recording of fleet `fleet`, before
/// anything starts: its folder exists (it is made if missing) and takes a
/// new file, and the target is a regular file or does not exist (a device
/// such as `/dev/full`, a folder or a fifo is refused: a recording is
/// renamed onto its target, never written through it).
pub fn check_target(target: &Path, fleet: &str) -> Result<(), TargetError> {
    let io = |error| TargetError::Io { path: target.display().to_string(), error };
    if let Ok(m) = std::fs::metadata(target)
        && !m.is_file()
    {
        return Err(TargetError::NotAFile { path: target.display().to_string() });
    }
    if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let probe = partial_path(target, fleet);
    open_partial(&probe).map_err(io)?;
    std::fs::remove_file(&probe).map_err(io)
}
