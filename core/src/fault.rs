//! A run's faults as typed values: what the arena's fault bookkeeping
//! yields (`fleet_arena::faults`), what the arena publishes (their wire
//! form, a [`FleetEvent`]), what the in-process runner and the live view
//! show, and what a recording holds on its `/faults` channel (their JSON
//! form), so that `fleet replay` reads a run's faults as they were, not
//! from the words of its `/events` lines.
//!
//! A [`Fault`] and its [`FleetEvent`] carry the same facts, and each reads
//! back as the other ([`Fault::event`], [`Fault::of`]): the step, the
//! robot, its agent's incarnation, who asked ([`Source`]), and what the
//! kind of fault needs (a failure's cause, the radio's new value).

use crate::wire::{EventKind, FailReason, FleetEvent, UnknownWireValue};
use serde::{Deserialize, Serialize};

crate::wire::wire_enum! {
    /// Who asked for a fault, or found it.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Source {
        /// The run's fault plan (`--kill`, `--kill-random`, `--restart`,
        /// and in a replay the faults it recorded).
        Planned = 0,
        /// A person, through the live view's services.
        Live = 1,
        /// The arena, which found it: an agent that died, hung or never
        /// started, a command that came late, an agent that came back by
        /// itself.
        Arena = 2,
        /// The launcher's side: Ctrl-C, SIGTERM or the live view's stop.
        Launcher = 3,
    }
}

/// One fault of a run, or a change to its conditions. `step` is the step
/// it takes effect in (a kill's: its planned step, 0 for start-up);
/// `incarnation` the robot's agent it concerns (0: its first).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "fault", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// Robot `robot`'s agent is to be killed (it fails in the next event,
    /// unless it was down already).
    Kill { step: u32, robot: u32, incarnation: u32, source: Source },
    /// Robot `robot` is marked failed from `step` on, for `cause`.
    Failed {
        step: u32,
        robot: u32,
        incarnation: u32,
        #[serde(with = "cause")]
        cause: FailReason,
        source: Source,
    },
    /// A restart of robot `robot`'s agent is asked (it rejoins once its
    /// next agent announces itself).
    Restart { step: u32, robot: u32, incarnation: u32, source: Source },
    /// Robot `robot` is back from `step` on, its agent in `incarnation`.
    Rejoined { step: u32, robot: u32, incarnation: u32, source: Source },
    /// Real time: robot `robot`'s command for `step` came after the step
    /// was applied; its motors kept the last one.
    Late { step: u32, robot: u32, incarnation: u32, source: Source },
    /// From `step` on the radio drops messages at `rate`.
    DropRate { step: u32, rate: f32, source: Source },
    /// From `step` on the radio's range is `range` feet.
    Range { step: u32, range: f32, source: Source },
    /// The run is paused before `step`.
    Pause { step: u32, source: Source },
    /// The run resumes with `step`.
    Resume { step: u32, source: Source },
    /// The run was stopped after `step` steps, before its end.
    Stop { step: u32, source: Source },
}

/// A failure's cause in JSON: its [`FailReason::name`].
mod cause {
    use crate::wire::FailReason;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(c: &FailReason, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(c.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<FailReason, D::Error> {
        let name = String::deserialize(d)?;
        FailReason::ALL.into_iter().find(|r| r.name() == name).ok_or_else(|| {
            let names: Vec<&str> = FailReason::ALL.iter().map(|r| r.name()).collect();
            serde::de::Error::custom(format!("cause '{name}' is none of {}", names.join(", ")))
        })
    }
}

impl Fault {
    /// The step it takes effect in.
    pub fn step(&self) -> u32 {
        match *self {
            Fault::Kill { step, .. }
            | Fault::Failed { step, .. }
            | Fault::Restart { step, .. }
            | Fault::Rejoined { step, .. }
            | Fault::Late { step, .. }
            | Fault::DropRate { step, .. }
            | Fault::Range { step, .. }
            | Fault::Pause { step, .. }
            | Fault::Resume { step, .. }
            | Fault::Stop { step, .. } => step,
        }
    }

    /// The robot it befalls, if one.
    pub fn robot(&self) -> Option<usize> {
        match *self {
            Fault::Kill { robot, .. }
            | Fault::Failed { robot, .. }
            | Fault::Restart { robot, .. }
            | Fault::Rejoined { robot, .. }
            | Fault::Late { robot, .. } => Some(robot as usize),
            _ => None,
        }
    }

    /// Who asked for it, or found it.
    pub fn source(&self) -> Source {
        match *self {
            Fault::Kill { source, .. }
            | Fault::Failed { source, .. }
            | Fault::Restart { source, .. }
            | Fault::Rejoined { source, .. }
            | Fault::Late { source, .. }
            | Fault::DropRate { source, .. }
            | Fault::Range { source, .. }
            | Fault::Pause { source, .. }
            | Fault::Resume { source, .. }
            | Fault::Stop { source, .. } => source,
        }
    }

    /// Its wire form (no wall clock: the publisher sets `wall_ns`).
    pub fn event(&self) -> FleetEvent {
        let robot = |kind, step, robot: u32, incarnation, reason: u8| {
            FleetEvent::new(kind, step, robot as usize, incarnation, reason)
        };
        let ev = match *self {
            Fault::Kill { step, robot: r, incarnation, .. } => robot(EventKind::KillRequest, step, r, incarnation, 0),
            Fault::Failed { step, robot: r, incarnation, cause, .. } => {
                robot(EventKind::RobotFailed, step, r, incarnation, cause as u8)
            }
            Fault::Restart { step, robot: r, incarnation, .. } => {
                robot(EventKind::RestartRequest, step, r, incarnation, 0)
            }
            Fault::Rejoined { step, robot: r, incarnation, .. } => {
                robot(EventKind::RobotRejoined, step, r, incarnation, 0)
            }
            Fault::Late { step, robot: r, incarnation, .. } => robot(EventKind::LateCommand, step, r, incarnation, 0),
            Fault::DropRate { step, rate, .. } => FleetEvent::new(EventKind::DropRateSet, step, 0, rate.to_bits(), 0),
            Fault::Range { step, range, .. } => FleetEvent::new(EventKind::RangeSet, step, 0, range.to_bits(), 0),
            Fault::Pause { step, .. } => FleetEvent::new(EventKind::Paused, step, 0, 0, 0),
            Fault::Resume { step, .. } => FleetEvent::new(EventKind::Resumed, step, 0, 0, 0),
            Fault::Stop { step, .. } => FleetEvent::new(EventKind::Stopped, step, 0, 0, 0),
        };
        FleetEvent { source: self.source() as u8, ..ev }
    }

    /// The fault an event tells, if it tells one (none: a lifecycle event,
    /// or one whose kind, cause or source no fault has).
    pub fn of(ev: &FleetEvent) -> Option<Fault> {
        let (step, robot, incarnation) = (ev.step, ev.robot, ev.value);
        let source = Source::from_u8(ev.source)?;
        Some(match EventKind::from_u8(ev.kind)? {
            EventKind::KillRequest => Fault::Kill { step, robot, incarnation, source },
            EventKind::RobotFailed => {
                Fault::Failed { step, robot, incarnation, cause: FailReason::from_u8(ev.reason)?, source }
            }
            EventKind::RestartRequest => Fault::Restart { step, robot, incarnation, source },
            EventKind::RobotRejoined => Fault::Rejoined { step, robot, incarnation, source },
            EventKind::LateCommand => Fault::Late { step, robot, incarnation, source },
            EventKind::DropRateSet => Fault::DropRate { step, rate: f32::from_bits(ev.value), source },
            EventKind::RangeSet => Fault::Range { step, range: f32::from_bits(ev.value), source },
            EventKind::Paused => Fault::Pause { step, source },
            EventKind::Resumed => Fault::Resume { step, source },
            EventKind::Stopped => Fault::Stop { step, source },
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One fault of every kind and source.
    fn every_fault() -> Vec<Fault> {
        let mut all = Vec::new();
        for source in Source::ALL {
            let (step, robot, incarnation) = (17, 2, 3);
            all.extend([
                Fault::Kill { step, robot, incarnation, source },
                Fault::Restart { step, robot, incarnation, source },
                Fault::Rejoined { step, robot, incarnation, source },
                Fault::Late { step, robot, incarnation, source },
                Fault::DropRate { step, rate: 0.35, source },
                Fault::Range { step, range: 12.5, source },
                Fault::Pause { step, source },
                Fault::Resume { step, source },
                Fault::Stop { step, source },
            ]);
            all.extend(FailReason::ALL.map(|cause| Fault::Failed { step, robot, incarnation, cause, source }));
        }
        all
    }

    #[test]
    fn every_fault_reads_back_from_its_event_and_from_its_json() {
        for f in every_fault() {
            let ev = f.event();
            assert_eq!(Fault::of(&ev), Some(f), "{ev:?}");
            assert_eq!((ev.step, ev.robot, ev.source), (f.step(), f.robot().unwrap_or(0) as u32, f.source() as u8));
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Fault>(&json).unwrap(), f, "{json}");
        }
    }

    #[test]
    fn the_json_names_the_fault_and_its_fields() {
        let f =
            Fault::Failed { step: 31, robot: 1, incarnation: 0, cause: FailReason::Killed, source: Source::Planned };
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(
            json,
            r#"{"fault":"failed","step":31,"robot":1,"incarnation":0,"cause":"killed","source":"planned"}"#
        );
        let radio = Fault::DropRate { step: 9, rate: 0.25, source: Source::Live };
        assert_eq!(
            serde_json::to_string(&radio).unwrap(),
            r#"{"fault":"drop_rate","step":9,"rate":0.25,"source":"live"}"#
        );
        let bad = r#"{"fault":"failed","step":1,"robot":0,"incarnation":0,"cause":"tired","source":"arena"}"#;
        let e = serde_json::from_str::<Fault>(bad).unwrap_err().to_string();
        assert!(e.contains("cause 'tired' is none of killed, died, hung, never_started"), "{e}");
    }

    #[test]
    fn lifecycle_events_are_no_faults() {
        for kind in [EventKind::Started, EventKind::AgentReady, EventKind::Finished, EventKind::Foreign] {
            assert_eq!(Fault::of(&FleetEvent::new(kind, 3, 0, 1, 0)), None, "{kind:?}");
        }
        let unknown_source = FleetEvent { source: 9, ..FleetEvent::new(EventKind::KillRequest, 3, 0, 0, 0) };
        assert_eq!(Fault::of(&unknown_source), None);
    }
}
