//! Where `fleet bench` keeps its files, and how it ends early.
//!
//! Its files (the floor's socket and futex file, the sweep figure's
//! folders) go in one private folder named as a fleet's setup folder,
//! `fleet.benchPID.XXXXXX`, under a claim of the id `benchPID` held while
//! the benchmark lives: a benchmark that ends removes it, and one killed
//! (SIGKILL included) leaves it to the clean-up of dead fleets that the next
//! fleet command runs, as a killed fleet's. Its peers get SIGKILL when it
//! dies (`PR_SET_PDEATHSIG`). SIGTERM and Ctrl-C end it within about a
//! second: the fleet it may be running stops as `fleet run` does, the
//! folder is removed, and it exits with 130.

use anyhow::{Context, Result};
use fleet_core::isolation::Claim;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

/// The benchmark's folder, once made.
static FOLDER: OnceLock<PathBuf> = OnceLock::new();

/// The benchmark's claim and folder, removed when dropped.
pub struct Scratch {
    _claim: Claim,
}

impl Scratch {
    /// Claim `benchPID`, make its folder, and end the benchmark on SIGTERM
    /// or SIGINT. What dead fleets left (a killed benchmark's folder among
    /// them) is removed first.
    pub fn take() -> Result<Scratch> {
        fleet_core::isolation::sweep_dead();
        let id = format!("bench{}", std::process::id());
        let claim = Claim::take(&id, Duration::ZERO).context("cannot claim the benchmark's files")?;
        let template = std::env::temp_dir().join(fleet_core::isolation::prefix(&id));
        let dir = fleet_core::process::private_dir(&template)
            .with_context(|| format!("cannot create a folder {}XXXXXX", template.display()))?;
        let _ = FOLDER.set(dir);
        std::thread::Builder::new()
            .name("bench-signals".into())
            .spawn(|| {
                while !fleet_core::channels::termination_requested() {
                    std::thread::sleep(Duration::from_millis(50));
                }
                // A fleet being measured sees the request too, and stops; then the folder goes.
                std::thread::sleep(Duration::from_millis(800));
                remove();
                fleet_core::say!("fleet bench: stopped");
                std::process::exit(i32::from(fleet_runner::output::EXIT_STOPPED));
            })
            .context("cannot start the benchmark's signal watcher")?;
        Ok(Scratch { _claim: claim })
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        remove();
    }
}

fn remove() {
    if let Some(dir) = FOLDER.get() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A path `name` in the benchmark's folder (the temporary folder if
/// [`Scratch::take`] did not run, as in unit tests).
pub fn path(name: &str) -> PathBuf {
    FOLDER.get().cloned().unwrap_or_else(std::env::temp_dir).join(name)
}
