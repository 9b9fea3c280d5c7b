//! Whose samples the monitor records: the arena's (world states, events,
//! perception slices, latency), and each robot's commands and radio
//! messages from the agent the launcher started for it
//! ([`fleet_core::identity`], the roster the arena publishes). Anything
//! else is dropped and counted, as the arena and the agents drop it: the
//! recording holds what the fleet did, not what a stranger wrote into its
//! channels. The arena names strangers in `/events`; the monitor names each
//! one once on stderr (docs/runtime.md, "Trust").
//!
//! A verdict on a publisher is made at its first sample and kept (the
//! roster's table of fixed size): a sample costs a lookup.

use fleet_core::channels;
use fleet_core::identity::{Roster, Verdict};
use fleet_core::wire::AgentRoster;
use iceoryx2::identifiers::UniquePublisherId;

/// Strangers named on stderr, at most.
const NAMED: u32 = 8;

pub struct Origins {
    roster: Roster,
    named: u32,
}

impl Origins {
    /// For a fleet of `robots`, started by process `launcher`.
    pub fn new(robots: usize, launcher: u32) -> Origins {
        Origins { roster: Roster::new(robots, launcher), named: 0 }
    }

    /// A roster sample: taken if the arena published it.
    pub fn roster(&mut self, id: UniquePublisherId, roster: &AgentRoster) {
        if self.arena_sent(id, "roster") {
            self.roster.take(roster);
        }
    }

    /// Whether a sample of `what` from publisher `id` is the arena's (the
    /// launcher's side: [`Roster::check_fleet`]).
    pub fn arena_sent(&mut self, id: UniquePublisherId, what: &str) -> bool {
        match self.roster.check_fleet(id.value(), channels::publisher_pid(id)) {
            Verdict::Accept => true,
            Verdict::Foreign { pid, first: true, .. } => {
                self.name(pid, what, None);
                false
            }
            _ => false,
        }
    }

    /// Whether a sample of `what` in `robot`'s name from publisher `id` is
    /// from that robot's agent in charge. A replaced agent's late samples
    /// are dropped without a word, as the arena drops them. None: from an
    /// agent starting that no roster taken so far names (the roster that
    /// does may be waiting: take it, and ask again).
    pub fn agent_sent(&mut self, id: UniquePublisherId, robot: u32, what: &str) -> Option<bool> {
        Some(match self.roster.check(id.value(), channels::publisher_pid(id), robot, None) {
            Verdict::Accept => true,
            Verdict::Drop => false,
            Verdict::Untold => return None,
            Verdict::Foreign { pid, agent_of, first } => {
                if first {
                    self.name(pid, what, Some((robot, agent_of)));
                }
                false
            }
        })
    }

    fn name(&mut self, pid: u32, what: &str, robot: Option<(u32, Option<u32>)>) {
        if self.named >= NAMED {
            return;
        }
        self.named += 1;
        let who = match robot {
            None => format!("process {pid}, not the arena, sent a {what}"),
            Some((r, Some(j))) => format!("robot {j}'s agent (process {pid}) sent a {what} in robot {r}'s name"),
            Some((r, None)) => format!("process {pid}, no agent of this fleet, sent a {what} in robot {r}'s name"),
        };
        fleet_core::say!("monitor: {who}; it is not recorded, nor the rest from that publisher");
    }
}
