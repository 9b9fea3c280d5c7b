//! Who may speak for a robot: the agent the launcher started for it, and
//! nobody else.
//!
//! The launcher starts each agent as the leader of a session of its own
//! ([`crate::process::Binding::OwnSession`]) and tells the arena which
//! process that is, per robot and incarnation ([`Roster::started`]). A
//! sample's publisher names the process that made it
//! ([`crate::channels::publisher_pid`]), and that process's session names
//! the agent it belongs to ([`crate::process::lineage`]): a wrapper's child
//! counts as its agent, and no process can move into another's session.
//! So a sample in robot `i`'s name is taken only from the session of
//! robot `i`'s present agent (and a `Hello` only for its incarnation);
//! one from a replaced agent is late and dropped quietly; anything else is
//! foreign: dropped, counted, and named once per publisher.
//!
//! The verdict on a publisher is made once, at its first sample, and kept
//! in a table of fixed size made before the first step: a sample costs a
//! lookup, never an allocation. This module owns the table and the rules;
//! it publishes nothing (the arena says what it finds, [`crate::wire::EventKind::Foreign`]).
//!
//! What it cannot stop: a process of the same user that writes into the
//! fleet's shared memory or signals other processes directly (docs/runtime.md, "Trust").

use crate::process::lineage;
use crate::wire::AgentRoster;

/// What a publisher is to a robot's ports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Speaker {
    /// A process of the session of the agent the launcher started for
    /// `robot` in `incarnation`, still in charge of it.
    Agent { robot: u32, incarnation: u32 },
    /// A process of an agent the launcher has since replaced (or of one
    /// that has ended): what it sent is late.
    Former,
    /// A process in a session the launcher started whose start it has not
    /// told yet: looked at again at its next sample.
    Unknown,
    /// The launcher, or a process it started in its own session (the
    /// arena, the monitor): it speaks for the fleet, never for a robot.
    Launcher,
    /// Anything else.
    Foreign,
}

/// What to do with one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Accept,
    /// Late: dropped without a word.
    Drop,
    /// From a session the launcher started that no roster taken so far
    /// names: an agent starting. Dropped without a word, unless a roster
    /// waiting to be read names it (read it, and ask again).
    Untold,
    /// Dropped and counted; `first`: the first such sample of its
    /// publisher, to be named (process `pid`; `agent_of`: the robot whose
    /// agent sent it, if it is one).
    Foreign {
        pid: u32,
        agent_of: Option<u32>,
        first: bool,
    },
}

#[derive(Clone, Copy, Debug)]
struct Entry {
    /// A publisher's id; 0: free.
    id: u128,
    session: u32,
    speaker: Speaker,
    named: bool,
}

const FREE: Entry = Entry { id: 0, session: 0, speaker: Speaker::Unknown, named: false };

/// Publishers judged (open addressing, a power of two): every agent's
/// command and hello publisher over many restarts, and foreign ones.
const TABLE: usize = 2048;

/// The agents the launcher started, and the verdicts on every publisher
/// seen so far.
pub struct Roster {
    /// Per robot: the session and incarnation of its agent in charge.
    current: Vec<Option<(u32, u32)>>,
    /// Sessions of agents replaced (at most one per start).
    former: Vec<u32>,
    launcher: u32,
    launcher_session: u32,
    table: Vec<Entry>,
    used: usize,
    /// Foreign samples dropped so far.
    pub foreign: u64,
}

impl Roster {
    /// No agent started yet in a fleet of `robots`, whose launcher is
    /// process `launcher`.
    pub fn new(robots: usize, launcher: u32) -> Roster {
        Roster {
            current: vec![None; robots],
            former: Vec::with_capacity(4 * robots),
            launcher,
            launcher_session: lineage(launcher).map_or(0, |l| l.session),
            table: vec![FREE; TABLE],
            used: 0,
            foreign: 0,
        }
    }

    /// The launcher started `robot`'s agent in `incarnation` as process
    /// `session` (a session leader): from now on it alone speaks for the
    /// robot; what the one before sent is late.
    pub fn started(&mut self, robot: usize, incarnation: u32, session: u32) {
        let Some(slot) = self.current.get_mut(robot) else { return };
        if let Some((old, _)) = slot.replace((session, incarnation))
            && old != session
        {
            self.former.push(old);
        }
        for e in self.table.iter_mut().filter(|e| e.id != 0) {
            if e.session == session {
                e.speaker = Speaker::Agent { robot: robot as u32, incarnation };
            } else if matches!(e.speaker, Speaker::Agent { robot: r, .. } if r as usize == robot) {
                e.speaker = Speaker::Former;
            }
        }
    }

    /// Take the arena's roster: every robot's agent in charge.
    pub fn take(&mut self, roster: &AgentRoster) {
        let n = (roster.n_robots as usize).min(self.current.len());
        for i in 0..n {
            let (session, k) = (roster.session[i], roster.incarnation[i]);
            if session != 0 && self.current[i] != Some((session, k)) {
                self.started(i, k, session);
            }
        }
    }

    /// The roster to publish: every robot's agent in charge.
    pub fn fill(&self, out: &mut AgentRoster) {
        out.n_robots = self.current.len() as u32;
        for (i, c) in self.current.iter().enumerate().take(out.session.len()) {
            (out.session[i], out.incarnation[i]) = c.unwrap_or((0, 0));
        }
    }

    /// Is process `pid` the launcher, or a process it started in its own
    /// session (the monitor, the arena): one whose controls count?
    pub fn is_launcher_side(&self, pid: u32) -> bool {
        pid == self.launcher
            || lineage(pid).is_some_and(|l| l.parent == self.launcher && l.session == self.launcher_session)
    }

    /// The verdict on a sample in `robot`'s name (a `Hello` also names its
    /// `incarnation`) from publisher `id`, made by process `pid`.
    pub fn check(&mut self, id: u128, pid: u32, robot: u32, incarnation: Option<u32>) -> Verdict {
        let (speaker, slot) = self.lookup(id, pid);
        let agent_of = match speaker {
            Speaker::Agent { robot: r, incarnation: k } if r == robot && incarnation.is_none_or(|i| i == k) => {
                return Verdict::Accept;
            }
            Speaker::Former => return Verdict::Drop,
            Speaker::Unknown => return Verdict::Untold,
            Speaker::Agent { robot: r, .. } => Some(r),
            Speaker::Foreign | Speaker::Launcher => None,
        };
        self.foreign_sample(pid, agent_of, slot)
    }

    /// The verdict on a sample of what only the launcher's side (the
    /// arena, the monitor) publishes, from publisher `id` made by process
    /// `pid`: accepted from that side alone ([`Roster::is_launcher_side`]),
    /// kept like any other verdict, and a stranger's first sample is
    /// `first` once, as in [`Roster::check`].
    pub fn check_fleet(&mut self, id: u128, pid: u32) -> Verdict {
        let (speaker, slot) = self.lookup(id, pid);
        let agent_of = match speaker {
            Speaker::Launcher => return Verdict::Accept,
            Speaker::Former => return Verdict::Drop,
            Speaker::Agent { robot, .. } => Some(robot),
            Speaker::Unknown | Speaker::Foreign => None,
        };
        self.foreign_sample(pid, agent_of, slot)
    }

    /// The kept verdict on publisher `id`, or one made now (and kept,
    /// unless it is to be made again).
    fn lookup(&mut self, id: u128, pid: u32) -> (Speaker, Option<usize>) {
        match self.find(id) {
            Some(k) => (self.table[k].speaker, Some(k)),
            None => {
                let (speaker, session) = self.judge(pid);
                (speaker, self.remember(id, session, speaker))
            }
        }
    }

    /// Count a foreign sample; `first` the first time for its publisher.
    fn foreign_sample(&mut self, pid: u32, agent_of: Option<u32>, slot: Option<usize>) -> Verdict {
        self.foreign += 1;
        let first = match slot {
            Some(k) => !std::mem::replace(&mut self.table[k].named, true),
            None => true,
        };
        Verdict::Foreign { pid, agent_of, first }
    }

    /// What process `pid` is, and its session.
    fn judge(&self, pid: u32) -> (Speaker, u32) {
        // Gone: an agent that has ended, or a stranger that has.
        let Some(l) = lineage(pid) else { return (Speaker::Former, 0) };
        let s = l.session;
        if pid == self.launcher || (l.parent == self.launcher && s == self.launcher_session) {
            return (Speaker::Launcher, s);
        }
        if let Some((robot, k)) = self
            .current
            .iter()
            .enumerate()
            .find_map(|(r, c)| c.filter(|(session, _)| *session == s).map(|(_, k)| (r, k)))
        {
            return (Speaker::Agent { robot: robot as u32, incarnation: k }, s);
        }
        if self.former.contains(&s) {
            return (Speaker::Former, s);
        }
        // A session the launcher started, not yet told: an agent starting.
        if s != self.launcher_session && lineage(s).is_some_and(|leader| leader.parent == self.launcher) {
            return (Speaker::Unknown, s);
        }
        (Speaker::Foreign, s)
    }

    fn slot(id: u128) -> usize {
        let h = (id as u64 ^ (id >> 64) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        (h >> 52) as usize & (TABLE - 1)
    }

    fn find(&self, id: u128) -> Option<usize> {
        let mut k = Roster::slot(id);
        loop {
            match self.table[k].id {
                0 => return None,
                x if x == id => return Some(k),
                _ => k = (k + 1) & (TABLE - 1),
            }
        }
    }

    /// Keep the verdict on a new publisher (not one still unknown: it is
    /// judged again). A full table starts afresh: verdicts can be made again.
    fn remember(&mut self, id: u128, session: u32, speaker: Speaker) -> Option<usize> {
        if speaker == Speaker::Unknown || id == 0 {
            return None;
        }
        if self.used >= TABLE * 3 / 4 {
            self.table.fill(FREE);
            self.used = 0;
        }
        let mut k = Roster::slot(id);
        while self.table[k].id != 0 {
            k = (k + 1) & (TABLE - 1);
        }
        self.table[k] = Entry { id, session, speaker, named: false };
        self.used += 1;
        Some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An agent as the launcher starts one: a child leading a session of
    /// its own. (Not this test process: under a container's process
    /// namespace its session can be one whose leader is outside, read as 0.)
    struct Agent(std::process::Child);

    impl Agent {
        fn start() -> Agent {
            use std::os::unix::process::CommandExt;
            let mut cmd = std::process::Command::new("sleep");
            cmd.arg("30");
            // SAFETY: setsid is async-signal-safe and allocates nothing.
            unsafe {
                cmd.pre_exec(|| if libc::setsid() < 0 { Err(std::io::Error::last_os_error()) } else { Ok(()) });
            }
            Agent(cmd.spawn().expect("start sleep"))
        }

        /// Its pid, and its session (the same: it leads it).
        fn ids(&self) -> (u32, u32) {
            let pid = self.0.id();
            let session = lineage(pid).expect("the agent runs").session;
            assert_eq!(session, pid, "a session leader");
            (pid, session)
        }
    }

    impl Drop for Agent {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    #[test]
    fn only_the_agent_started_for_a_robot_speaks_for_it() {
        let agent = Agent::start();
        let (pid, session) = agent.ids();
        let mut roster = Roster::new(3, crate::process::parent());
        // Not yet told (and not a session the launcher started): foreign.
        assert_eq!(roster.check(11, pid, 1, None), Verdict::Foreign { pid, agent_of: None, first: true });
        assert_eq!(roster.check(11, pid, 1, None), Verdict::Foreign { pid, agent_of: None, first: false });
        roster.started(1, 0, session);
        assert_eq!(roster.check(11, pid, 1, None), Verdict::Accept, "a verdict is made again once told");
        assert_eq!(roster.check(12, pid, 1, Some(0)), Verdict::Accept);
        assert_eq!(roster.check(12, pid, 1, Some(3)), Verdict::Foreign { pid, agent_of: Some(1), first: true });
        assert_eq!(roster.check(13, pid, 2, None), Verdict::Foreign { pid, agent_of: Some(1), first: true });
        // Replaced: what it sends is late.
        roster.started(1, 1, u32::MAX - 7);
        assert_eq!(roster.check(11, pid, 1, None), Verdict::Drop);
        assert_eq!(roster.check(14, pid, 1, None), Verdict::Drop);
        assert_eq!(roster.foreign, 4);
        // A process that is gone is no agent's now.
        assert_eq!(roster.check(15, u32::MAX, 0, None), Verdict::Drop);
    }

    #[test]
    fn a_roster_read_back_is_the_same_roster() {
        let agent = Agent::start();
        let (pid, session) = agent.ids();
        let mut arena = Roster::new(3, crate::process::parent());
        arena.started(2, 1, session);
        let mut out = Box::new(AgentRoster::EMPTY);
        arena.fill(&mut out);
        assert_eq!((out.n_robots, out.session[2], out.incarnation[2], out.session[0]), (3, session, 1, 0));
        let mut agent = Roster::new(3, crate::process::parent());
        agent.take(&out);
        assert_eq!(agent.check(5, pid, 2, Some(1)), Verdict::Accept);
        assert_eq!(agent.check(5, pid, 0, None), Verdict::Foreign { pid, agent_of: Some(2), first: true });
    }

    #[test]
    fn a_full_table_starts_afresh_and_keeps_judging() {
        let agent = Agent::start();
        let (pid, session) = agent.ids();
        let mut roster = Roster::new(1, crate::process::parent());
        roster.started(0, 0, session);
        for id in 1..(2 * TABLE as u128) {
            assert_eq!(roster.check(id, pid, 0, None), Verdict::Accept);
        }
        assert!(roster.used <= TABLE * 3 / 4);
    }

    #[test]
    fn only_the_launchers_side_publishes_for_the_fleet() {
        let agent = Agent::start();
        let (pid, _) = agent.ids();
        let mut roster = Roster::new(1, std::process::id());
        assert_eq!(roster.check_fleet(21, std::process::id()), Verdict::Accept);
        assert_eq!(roster.check_fleet(21, 0), Verdict::Accept, "the verdict is kept per publisher");
        let stranger = Verdict::Foreign { pid, agent_of: None, first: true };
        assert_eq!(roster.check_fleet(22, pid), stranger, "an agent leads a session of its own");
        // Not yet told: an agent starting, judged again at its next sample.
        roster.started(0, 0, pid);
        assert_eq!(
            roster.check_fleet(23, pid),
            Verdict::Foreign { pid, agent_of: Some(0), first: true },
            "nor its agent"
        );
        let again = Verdict::Foreign { pid, agent_of: Some(0), first: false };
        assert_eq!(roster.check_fleet(23, pid), again, "named once");
        assert_eq!(roster.check(23, pid, 0, None), Verdict::Accept);
        assert_eq!(
            roster.check(21, std::process::id(), 0, None),
            Verdict::Foreign { pid: std::process::id(), agent_of: None, first: true }
        );
    }

    #[test]
    fn the_launcher_and_its_own_session_count_as_the_launcher() {
        let roster = Roster::new(1, std::process::id());
        assert!(roster.is_launcher_side(std::process::id()));
        let child = std::process::Command::new("sleep").arg("5").spawn().unwrap();
        assert!(roster.is_launcher_side(child.id()), "a child in the launcher's session");
        let mut child = child;
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(!Roster::new(1, std::process::id()).is_launcher_side(1));
    }
}
