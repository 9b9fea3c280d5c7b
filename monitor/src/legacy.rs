//! The legacy reader: the faults of a recording made before recordings held
//! them typed (before the `/faults` channel), read back from the words of
//! its `/events` lines. It is kept for those recordings alone: a recording
//! with a `/faults` channel is read from that channel, and its `/events`
//! lines are for people (they may be reworded freely).
//!
//! The words are those the recorder wrote then, written out here (not
//! taken from today's [`crate::recorder::describe`]), so that rewording a
//! line today changes nothing of how an old recording reads. Those lines
//! do not say the incarnation of a kill, a failure or a late command: it
//! reads as 0.

use fleet_core::fault::{Fault, FaultKind, Source};
use fleet_core::wire::FailReason;

/// How an old line said a change came from the live view: `... (live view)`.
const LIVE: &str = "live view";

/// The fault an old recording's `/events` line (`name`: who wrote it,
/// `message`: its text) tells, if it tells one.
pub fn read_line(name: &str, message: &str) -> Option<Fault> {
    (name == "fleet").then(|| fault_event(message)).flatten()
}

/// The fault one line of the old words tells.
fn fault_event(line: &str) -> Option<Fault> {
    let from = |what: &str, unit: &str| {
        let rest = line.strip_prefix(what)?.strip_suffix(')')?.strip_suffix(LIVE)?.strip_suffix(" (")?;
        let (value, step) = rest.split_once(" from step ")?;
        Some((step.parse::<u32>().ok()?, value.strip_suffix(unit)?.parse::<f32>().ok()?))
    };
    let source = Source::Live;
    if let Some((step, rate)) = from("drop rate set to ", "") {
        return Some(Fault { step, source, kind: FaultKind::DropRate { rate } });
    }
    if let Some((step, range)) = from("radio range set to ", " ft") {
        return Some(Fault { step, source, kind: FaultKind::Range { range } });
    }
    let rest = line.strip_prefix("robot ")?;
    let number = |s: &str| s.parse::<u32>().ok();
    if let Some((robot, step)) = rest.strip_suffix(" came late").and_then(|r| r.split_once("'s command for step ")) {
        let kind = FaultKind::Late { robot: number(robot)?, incarnation: 0 };
        return Some(Fault { step: number(step)?, source: Source::Arena, kind });
    }
    let (robot, rest) = rest.split_once(' ')?;
    let robot = number(robot)?;
    if let Some(rest) = rest.strip_prefix("killed at step ") {
        let (step, by) = rest.strip_suffix(')')?.split_once(" (")?;
        let source = if by == LIVE { Source::Live } else { Source::Planned };
        return Some(Fault { step: number(step)?, source, kind: FaultKind::Kill { robot, incarnation: 0 } });
    }
    if let Some(rest) = rest.strip_prefix("rejoined at step ") {
        let (step, k) = rest.split_once(" (incarnation ")?;
        let incarnation = number(k.strip_suffix(')')?)?;
        let kind = FaultKind::Rejoined { robot, incarnation };
        return Some(Fault { step: number(step)?, source: Source::Planned, kind });
    }
    let (step, why) = rest.strip_prefix("failed at step ")?.split_once(": ")?;
    // A planned kill's failure: the kill's own line says it.
    if why == FailReason::Killed.name() {
        return None;
    }
    // A cause no release wrote reads as a death: a failure no plan made, all the same.
    let cause = FailReason::ALL.into_iter().find(|r| r.name() == why).unwrap_or(FailReason::Died);
    Some(Fault { step: number(step)?, source: Source::Arena, kind: FaultKind::Failed { robot, incarnation: 0, cause } })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The old words, as the recorder wrote them before `/faults`.
    #[test]
    fn the_old_lines_read_back_as_the_faults_they_tell() {
        let read = |line: &str| read_line("fleet", line);
        let fault = |step, source, kind| Some(Fault { step, source, kind });
        let kill = |step, robot, source| fault(step, source, FaultKind::Kill { robot, incarnation: 0 });
        assert_eq!(read("robot 2 killed at step 0 (planned)"), kill(0, 2, Source::Planned));
        assert_eq!(read("robot 1 killed at step 31 (live view)"), kill(31, 1, Source::Live));
        for (text, rate) in [("0", 0.0f32), ("0.1", 0.1), ("0.35", 0.35), ("1", 1.0)] {
            let line = format!("drop rate set to {text} from step 12 (live view)");
            assert_eq!(read(&line), fault(12, Source::Live, FaultKind::DropRate { rate }), "{line}");
        }
        let range = read("radio range set to 7.25 ft from step 9 (live view)");
        assert_eq!(range, fault(9, Source::Live, FaultKind::Range { range: 7.25 }));
        let late = read("robot 2's command for step 14 came late");
        assert_eq!(late, fault(14, Source::Arena, FaultKind::Late { robot: 2, incarnation: 0 }));
        let back = read("robot 1 rejoined at step 40 (incarnation 3)");
        assert_eq!(back, fault(40, Source::Planned, FaultKind::Rejoined { robot: 1, incarnation: 3 }));
        let hung = read("robot 0 failed at step 7: hung");
        let failed = |cause| fault(7, Source::Arena, FaultKind::Failed { robot: 0, incarnation: 0, cause });
        assert_eq!(hung, failed(FailReason::Hung));
        assert_eq!(read("robot 0 failed at step 7: failed"), failed(FailReason::Died), "no release's cause");
        assert_eq!(read("robot 0 failed at step 7: killed"), None, "told by the kill's own line");
        for other in [
            "robot 1 restarted at step 9 (live view)",
            "paused before step 9 (live view)",
            "resumed at step 9 (live view)",
            "robot 1 stays down from step 9: its agent was restarted 10 times, the most --max-restarts allows",
            "process 4242 sent a command in robot 0's name at step 12: not its agent, dropped",
            "started with 3 robots",
            "robot 1 missed the deadline of step 5 (2 so far)",
            "robot 1 killed at step x (planned)",
        ] {
            assert_eq!(read(other), None, "{other}");
        }
        assert_eq!(read_line("monitor", "robot 2 killed at step 0 (planned)"), None, "only the fleet's own lines");
    }
}
