//! What one fleet owns on the machine, how it claims it, and how what a dead
//! fleet left behind is removed.
//!
//! **Its own iceoryx2 prefix.** Every file iceoryx2 makes for fleet `ID` (the
//! shared-memory segments in `/dev/shm`, the service, node and event files
//! under iceoryx2's root folder `/tmp/iceoryx2`) starts with [`prefix`]
//! `fleet.ID.`. A fleet lists, opens and cleans up only files of its own
//! prefix, so nothing another fleet leaves behind (nor any program on
//! iceoryx2's default prefix `iox2_`) can make it wait. A fleet id has no
//! `.`, so no fleet's prefix begins another's.
//!
//! **A claim.** A fleet's launcher takes an exclusive `flock` on
//! `/tmp/iceoryx2/fleets/ID.lock` ([`Claim::take`]) before it makes
//! anything, and every process it starts inherits the locked descriptor
//! ([`Claim::fd`]): the kernel holds the claim while any process of the fleet
//! lives, and drops it when the last one ends, however it ends. A second
//! launcher of the same id is refused; a fleet whose claim nobody holds is
//! dead.
//!
//! **Clean-up by name.** The files of a dead fleet are removed by name
//! ([`Claim::wipe`], [`sweep_dead`]): no iceoryx2 call, so nothing waits on a
//! segment a killed process left half made (a 0-byte `.connection` of mode
//! 0200, which iceoryx2's own clean-up waits on for ever). The segments and
//! the files of iceoryx2's root folder go together, never one without the
//! other. A launcher removes what every dead fleet left before it starts,
//! and everything of its own fleet once its processes are gone.
//!
//! This module owns no iceoryx2 object: [`crate::channels`] builds the
//! fleet's iceoryx2 configuration from [`prefix`].

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest fleet id.
pub const FLEET_ID_MAX: usize = 32;

/// Is `id` a fleet id: 1 to [`FLEET_ID_MAX`] ASCII letters, digits, `-`
/// and `_` (it becomes part of file, service and node names)?
pub fn is_fleet_id(id: &str) -> bool {
    !id.is_empty() && id.len() <= FLEET_ID_MAX && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// The folder of POSIX shared memory on Linux, where iceoryx2's segments live.
pub const SHM_DIR: &str = "/dev/shm";
/// The folder of the claims, under iceoryx2's root folder. Its name has no
/// `.`, so it is never taken for a fleet's file.
const CLAIMS: &str = "fleets";
/// How often a launcher looks again at a claim held by someone else.
const CLAIM_RETRY: Duration = Duration::from_millis(10);

/// Why a fleet could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    #[error("fleet id '{fleet}' is already in use by a running fleet{}", holder(*.pid))]
    InUse { fleet: String, pid: Option<u32> },
    #[error("cannot claim fleet id '{fleet}' ({path}): {error}")]
    Io { fleet: String, path: String, error: std::io::Error },
}

fn holder(pid: Option<u32>) -> String {
    match pid {
        Some(pid) if Path::new(&format!("/proc/{pid}")).exists() => format!(" (its launcher is process {pid})"),
        Some(pid) => format!(" (its launcher, process {pid}, is gone; its processes are still ending)"),
        None => String::new(),
    }
}

/// The prefix of every iceoryx2 file of fleet `fleet`: `fleet.ID.`.
pub fn prefix(fleet: &str) -> String {
    format!("fleet.{fleet}.")
}

/// iceoryx2's root folder (`/tmp/iceoryx2/`), where its service, node and
/// event files live beside the segments of [`SHM_DIR`].
pub fn iceoryx2_root() -> PathBuf {
    let config = iceoryx2::config::Config::default();
    PathBuf::from(config.global.root_path().to_string())
}

/// The folders iceoryx2 puts a fleet's files in, each holding files named
/// with its prefix: the segments, the root (event sockets), the services'
/// static records and the nodes' monitors.
fn folders() -> [PathBuf; 4] {
    let root = iceoryx2_root();
    [PathBuf::from(SHM_DIR), root.join("services"), root.join("nodes"), root]
}

/// Every file and folder of fleet `fleet` on the machine: its iceoryx2
/// files (in the folders above and in the nodes' own folders) and its
/// launchers' setup folders. Sorted; empty once the fleet is gone.
pub fn files(fleet: &str) -> Vec<PathBuf> {
    let mut found = iceoryx2_files(&prefix(fleet));
    found.extend(setup_dirs(fleet));
    found.sort();
    found
}

/// The iceoryx2 files whose names start with `prefix` (a fleet's, or any
/// other, as iceoryx2's default `iox2_`), in `/dev/shm`, iceoryx2's root
/// folder and the nodes' own folders. Sorted.
pub fn iceoryx2_files(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for dir in folders() {
        found.extend(entries(&dir).into_iter().filter(|p| has_prefix(p, prefix)));
    }
    // Each node has a folder of its own, named by its id, holding files
    // named with its fleet's prefix.
    for node_dir in entries(&iceoryx2_root().join("nodes")).into_iter().filter(|p| is_real_dir(p)) {
        found.extend(entries(&node_dir).into_iter().filter(|p| has_prefix(p, prefix)));
    }
    found.sort();
    found
}

/// The setup folders of fleet `fleet`'s launchers in the temporary folder
/// (`fleet.ID.XXXXXX`), those this user owns.
fn setup_dirs(fleet: &str) -> Vec<PathBuf> {
    let prefix = prefix(fleet);
    // SAFETY: a plain system call.
    let me = unsafe { libc::geteuid() };
    entries(&std::env::temp_dir())
        .into_iter()
        .filter(|p| has_prefix(p, &prefix))
        .filter(|p| std::fs::symlink_metadata(p).is_ok_and(|m| m.is_dir() && m.uid() == me))
        .collect()
}

fn entries(dir: &Path) -> Vec<PathBuf> {
    let Ok(read) = std::fs::read_dir(dir) else { return Vec::new() };
    read.flatten().map(|e| e.path()).collect()
}

fn has_prefix(path: &Path, prefix: &str) -> bool {
    path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix))
}

fn is_real_dir(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir())
}

/// Remove every file of fleet `fleet` (see [`files`]) and the folders of
/// its nodes once they are empty; returns how many entries were removed.
/// Only for a fleet nobody runs: hence private, reached through a [`Claim`].
///
/// Only the folders that held this fleet's node files are removed, never
/// an empty folder as such: another fleet's process may have just made its
/// node's folder and not yet written into it.
fn remove_files(fleet: &str) -> usize {
    let nodes = iceoryx2_root().join("nodes");
    let mut removed = 0;
    let mut node_dirs = BTreeSet::new();
    for path in files(fleet) {
        let gone = match is_real_dir(&path) {
            true => std::fs::remove_dir_all(&path),
            false => std::fs::remove_file(&path),
        };
        // Someone else (iceoryx2 itself, another sweep) may have removed it first.
        if gone.is_ok() {
            removed += 1;
        }
        if let Some(dir) = path.parent().filter(|d| d.parent() == Some(nodes.as_path())) {
            node_dirs.insert(dir.to_path_buf());
        }
    }
    for dir in node_dirs {
        // Fails, as it should, unless the folder is empty.
        let _ = std::fs::remove_dir(&dir);
    }
    removed
}

/// An exclusive claim on a fleet id: while it is held, by the launcher or by
/// any process that inherited its descriptor, no other launcher runs a
/// fleet of that id and no sweep removes its files.
#[derive(Debug)]
pub struct Claim {
    fleet: String,
    path: PathBuf,
    file: File,
}

impl Claim {
    /// Claim fleet id `fleet`, waiting up to `patience` for a holder to let
    /// go (a dead fleet's last process ending, or another launcher's sweep
    /// looking at it). The id must be valid ([`crate::channels::validate_fleet_id`]).
    pub fn take(fleet: &str, patience: Duration) -> Result<Claim, ClaimError> {
        let dir = iceoryx2_root().join(CLAIMS);
        let path = dir.join(format!("{fleet}.lock"));
        let io = |error: std::io::Error| ClaimError::Io {
            fleet: fleet.to_string(),
            path: path.display().to_string(),
            error,
        };
        std::fs::create_dir_all(&dir).map_err(io)?;
        let until = Instant::now() + patience;
        loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o644)
                .custom_flags(libc::O_NOFOLLOW)
                .open(&path)
                .map_err(io)?;
            // SAFETY: a valid descriptor; flock only locks it.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
                // The lock is on the file this path names now, not on one
                // a former holder removed after we opened it.
                let same = std::fs::symlink_metadata(&path)
                    .is_ok_and(|m| file.metadata().is_ok_and(|f| f.ino() == m.ino() && f.dev() == m.dev()));
                if same {
                    let mut claim = Claim { fleet: fleet.to_string(), path: path.clone(), file };
                    claim.write_holder().map_err(io)?;
                    return Ok(claim);
                }
                continue;
            }
            let error = std::io::Error::last_os_error();
            if error.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(io(error));
            }
            if Instant::now() >= until {
                let pid = std::fs::read_to_string(&path).ok().and_then(|s| s.trim().parse().ok());
                return Err(ClaimError::InUse { fleet: fleet.to_string(), pid });
            }
            std::thread::sleep(CLAIM_RETRY);
        }
    }

    /// The claim file holds the pid of its launcher, for the message a
    /// second launcher gets.
    fn write_holder(&mut self) -> std::io::Result<()> {
        self.file.set_len(0)?;
        self.file.write_all(format!("{}\n", std::process::id()).as_bytes())?;
        Ok(())
    }

    /// The locked descriptor, for the processes of the fleet to inherit
    /// ([`crate::process::supervised`]).
    pub fn fd(&self) -> RawFd {
        self.file.as_raw_fd()
    }

    pub fn fleet(&self) -> &str {
        &self.fleet
    }

    /// Remove every file of the fleet: what a dead fleet of this id left,
    /// before a run; everything left once the run's processes are gone,
    /// after it. Returns how many entries were removed.
    pub fn wipe(&self) -> usize {
        remove_files(&self.fleet)
    }
}

impl Drop for Claim {
    /// The claim file goes with the claim (while it is still this claim's:
    /// removed while locked, it is never removed from under a newer holder).
    fn drop(&mut self) {
        let ours = std::fs::symlink_metadata(&self.path)
            .is_ok_and(|m| self.file.metadata().is_ok_and(|f| f.ino() == m.ino() && f.dev() == m.dev()));
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The fleet ids that have files or a claim file on the machine, sorted.
fn known_fleets() -> BTreeSet<String> {
    let id_of = |name: &str| -> Option<String> {
        let rest = name.strip_prefix("fleet.")?;
        let id = &rest[..rest.find('.')?];
        is_fleet_id(id).then(|| id.to_string())
    };
    let names = |dir: &Path| -> Vec<String> {
        entries(dir).iter().filter_map(|p| p.file_name()?.to_str().map(str::to_string)).collect()
    };
    let mut ids = BTreeSet::new();
    let root = iceoryx2_root();
    for name in names(&root.join(CLAIMS)) {
        if let Some(id) = name.strip_suffix(".lock").filter(|id| is_fleet_id(id)) {
            ids.insert(id.to_string());
        }
    }
    let mut dirs = folders().to_vec();
    dirs.push(std::env::temp_dir());
    dirs.extend(entries(&root.join("nodes")).into_iter().filter(|p| is_real_dir(p)));
    for dir in dirs {
        ids.extend(names(&dir).iter().filter_map(|n| id_of(n)));
    }
    ids
}

/// Remove what every dead fleet on the machine left behind (a fleet is dead
/// when nobody holds its claim); returns the ids of those whose files were
/// removed. Fleets that run are not touched, and nothing here waits: a
/// claim held by someone is skipped at once.
pub fn sweep_dead() -> Vec<String> {
    let mut swept = Vec::new();
    for fleet in known_fleets() {
        if let Ok(claim) = Claim::take(&fleet, Duration::ZERO) {
            claim.wipe();
            swept.push(fleet);
        }
    }
    swept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(test: &str) -> String {
        format!("iso{}-{test}", std::process::id())
    }

    #[test]
    fn prefixes_never_begin_one_another() {
        assert_eq!(prefix("a"), "fleet.a.");
        assert!(!prefix("a1").starts_with(&prefix("a")));
        assert!(!prefix("a-b").starts_with(&prefix("a")));
    }

    #[test]
    fn a_claim_excludes_a_second_one_and_goes_with_its_holder() {
        let fleet = id("claim");
        let first = Claim::take(&fleet, Duration::ZERO).unwrap();
        let e = Claim::take(&fleet, Duration::from_millis(30)).unwrap_err();
        assert!(matches!(e, ClaimError::InUse { pid: Some(p), .. } if p == std::process::id()), "{e}");
        assert!(e.to_string().contains(&fleet), "{e}");
        drop(first);
        assert!(!iceoryx2_root().join(CLAIMS).join(format!("{fleet}.lock")).exists());
        drop(Claim::take(&fleet, Duration::ZERO).unwrap());
    }

    #[test]
    fn a_dead_fleets_files_are_swept_and_a_live_ones_kept() {
        let (dead, live) = (id("dead"), id("live"));
        let holder = Claim::take(&live, Duration::ZERO).unwrap();
        let plant = |fleet: &str| {
            let shm = Path::new(SHM_DIR).join(format!("{}connection", prefix(fleet)));
            std::fs::write(&shm, b"").unwrap();
            // The debris that blocked iceoryx2's own clean-up: write-only, empty.
            std::fs::set_permissions(&shm, std::os::unix::fs::PermissionsExt::from_mode(0o200)).unwrap();
            let node_dir = iceoryx2_root().join("nodes").join(format!("9{}", std::process::id()));
            std::fs::create_dir_all(&node_dir).unwrap();
            std::fs::write(node_dir.join(format!("{}node.details", prefix(fleet))), b"x").unwrap();
            shm
        };
        let (dead_shm, live_shm) = (plant(&dead), plant(&live));
        let swept = sweep_dead();
        assert!(swept.contains(&dead), "{swept:?}");
        assert!(!swept.contains(&live), "{swept:?}");
        assert!(files(&dead).is_empty() && !dead_shm.exists());
        assert!(live_shm.exists());
        assert_eq!(holder.wipe(), 2, "{:?}", files(&live));
        assert!(files(&live).is_empty());
    }
}
