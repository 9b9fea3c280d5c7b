//! One arena wake-up per step: the agents count their commands in shared
//! memory, and only the last one of a step wakes the arena.
//!
//! Without it every agent notifies the arena after its command, and at 64
//! robots the arena is woken many times a step, each time to find some of
//! the commands in and go back to sleep. With it the arena writes, before a
//! step's slices go out, the step and how many of its live robots' agents
//! count ([`StepCount::arm`]); each counting agent, once its command is
//! published, takes one off ([`StepCount::count`]), and only the one that
//! takes the last notifies. The arena's deadline and liveness checks are
//! unchanged: an agent that dies or hangs before it counts leaves the
//! count above zero, and the deadline finds it, as it found its missing
//! command before.
//!
//! The count is one 64-bit word, step above and commands still to come
//! below, in a file of the fleet's own in `/dev/shm`
//! (`fleet.ID.step-count`: the fleet's prefix, so it goes with the fleet's
//! other files, [`crate::isolation`]). Whoever comes first makes it; the
//! arena removes it when it ends.
//!
//! Whatever goes wrong, an agent notifies: when the word is not of its
//! step, or already at zero (an agent the arena did not count for), it
//! notifies as one that does not count. So the arena can only undercount
//! safely: it counts an agent only if its `Hello` says it counts
//! ([`crate::wire::Hello::COUNTS`]); every other agent (one of another
//! language, say) notifies after every command, as before.

use crate::channels::ChannelError;
use crate::mapping::Mapping;
use std::fs::OpenOptions;
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Bytes the file holds: one cache line (only its first word is used).
const SIZE: usize = 64;

/// What [`StepCount::count`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counted {
    /// This command was the last one of the step the arena waits for:
    /// notify it.
    Last,
    /// Others are still to come: the last of them notifies.
    More,
    /// Not counted (the word is of another step, or at zero already):
    /// notify, as an agent that does not count does.
    Uncounted,
}

impl Counted {
    /// Must the agent that counted notify the arena?
    pub fn notify(self) -> bool {
        self != Counted::More
    }
}

/// The fleet's step count, mapped into this process.
pub struct StepCount {
    map: Mapping,
    /// The arena's: removed when it goes.
    path: Option<PathBuf>,
}

/// Where fleet `fleet`'s step count lives.
pub fn path(fleet: &str) -> PathBuf {
    PathBuf::from(crate::isolation::SHM_DIR).join(format!("{}step-count", crate::isolation::prefix(fleet)))
}

fn shm_error(what: &str, path: &std::path::Path, e: std::io::Error) -> ChannelError {
    ChannelError::Shared { what: format!("{what} {}", path.display()), detail: e.to_string() }
}

impl StepCount {
    /// Open fleet `fleet`'s step count, making it if it is not there yet;
    /// `owner`: the arena's, removed when it is dropped.
    pub fn open(fleet: &str, owner: bool) -> Result<StepCount, ChannelError> {
        crate::channels::validate_fleet_id(fleet)?;
        let path = path(fleet);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(&path)
            .map_err(|e| shm_error("open", &path, e))?;
        // Every opener sizes it: one that maps it before its maker has
        // would otherwise map past its end. Of the same size, a no-op.
        file.set_len(SIZE as u64).map_err(|e| shm_error("size", &path, e))?;
        let map = Mapping::of(&file, SIZE).map_err(|e| shm_error("map", &path, e))?;
        let count = StepCount { map, path: owner.then_some(path) };
        if owner {
            count.arm(0, 0);
        }
        Ok(count)
    }

    fn word(&self) -> &AtomicU64 {
        // SAFETY: mapped, page-aligned, SIZE bytes, for as long as self
        // lives; every process uses the word only atomically.
        unsafe { self.map.base().cast::<AtomicU64>().as_ref() }
    }

    /// The arena, before step `step`'s slices go out: `expect` counting
    /// agents are to answer it.
    pub fn arm(&self, step: u32, expect: u32) {
        self.word().store(((step as u64) << 32) | expect as u64, Ordering::SeqCst);
    }

    /// Commands of step `step` still to come from counting agents (None:
    /// the word is of another step).
    pub fn left(&self, step: u32) -> Option<u32> {
        let w = self.word().load(Ordering::Acquire);
        ((w >> 32) as u32 == step).then_some(w as u32)
    }

    /// A counting agent has published its command of step `step`: take
    /// one off, and say whether to notify the arena.
    pub fn count(&self, step: u32) -> Counted {
        let word = self.word();
        let mut now = word.load(Ordering::Acquire);
        loop {
            let (of, left) = ((now >> 32) as u32, now as u32);
            if of != step || left == 0 {
                return Counted::Uncounted;
            }
            match word.compare_exchange_weak(now, now - 1, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) if left == 1 => return Counted::Last,
                Ok(_) => return Counted::More,
                Err(seen) => now = seen,
            }
        }
    }
}

impl Drop for StepCount {
    fn drop(&mut self) {
        if let Some(path) = &self.path {
            let _ = std::fs::remove_file(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_last_command_of_the_armed_step_notifies() {
        let fleet = format!("wake-unit-{}", std::process::id());
        let claim = crate::isolation::Claim::take(&fleet, std::time::Duration::ZERO).unwrap();
        let arena = StepCount::open(&fleet, true).unwrap();
        let agent = StepCount::open(&fleet, false).unwrap();
        assert_eq!(agent.count(1), Counted::Uncounted, "nothing armed yet");
        arena.arm(1, 3);
        assert_eq!([agent.count(1), agent.count(1)], [Counted::More, Counted::More]);
        assert_eq!(arena.left(1), Some(1));
        assert_eq!(agent.count(1), Counted::Last);
        assert_eq!(arena.left(1), Some(0));
        // One more than the arena counted for, and a command of an old step.
        assert_eq!(agent.count(1), Counted::Uncounted);
        arena.arm(2, 1);
        assert_eq!(agent.count(1), Counted::Uncounted);
        assert_eq!(arena.left(1), None);
        assert!(Counted::Uncounted.notify() && Counted::Last.notify() && !Counted::More.notify());
        drop(agent);
        assert!(path(&fleet).exists());
        drop(arena);
        assert!(!path(&fleet).exists(), "the arena's goes with it");
        claim.wipe();
    }

    #[test]
    fn counts_from_many_threads_leave_one_last() {
        let fleet = format!("wake-threads-{}", std::process::id());
        let claim = crate::isolation::Claim::take(&fleet, std::time::Duration::ZERO).unwrap();
        let arena = StepCount::open(&fleet, true).unwrap();
        for step in 1..50 {
            arena.arm(step, 8);
            let last: usize = std::thread::scope(|s| {
                let handles: Vec<_> = (0..8)
                    .map(|_| {
                        let f = fleet.clone();
                        s.spawn(move || StepCount::open(&f, false).unwrap().count(step) == Counted::Last)
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap() as usize).sum()
            });
            assert_eq!(last, 1, "step {step}");
        }
        drop(arena);
        claim.wipe();
    }
}
