//! A run's faults as typed values: what the arena's fault bookkeeping
//! yields (`fleet_arena::faults`), what the arena publishes (their wire
//! form, a [`FleetEvent`]), what the in-process runner and the live view
//! show, and what a recording holds on its `/faults` channel (their JSON
//! form), so that `fleet replay` reads a run's faults as they were, not
//! from the words of its `/events` lines.
//!
//! A [`Fault`] and its [`FleetEvent`] carry the same facts, and each reads
//! back as the other ([`Fault::event`], [`Fault::of`]): the step and who
//! asked ([`Source`]), which every fault has, and its [`FaultKind`] with
//! what that kind needs (the robot and its agent's incarnation, a
//! failure's cause, the radio's new value).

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

/// One fault of a run, or a change to its conditions: `step` is the step
/// it takes effect in (a kill's: its planned step, 0 for start-up),
/// `source` who asked for it or found it, `kind` what it is.
///
/// Its JSON (the `/faults` channel) is one flat object, the kind's name
/// first: `{"fault":"failed","step":31,"robot":1,"incarnation":0,
/// "cause":"killed","source":"planned"}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "json::Fault", into = "json::Fault")]
pub struct Fault {
    pub step: u32,
    pub source: Source,
    pub kind: FaultKind,
}

/// What a [`Fault`] is. A robot's kinds carry the robot and the
/// incarnation of its agent they concern (0: its first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultKind {
    /// Robot `robot`'s agent is to be killed (it fails in the next event,
    /// unless it was down already).
    Kill { robot: u32, incarnation: u32 },
    /// Robot `robot` is marked failed from the step on, for `cause`.
    Failed { robot: u32, incarnation: u32, cause: FailReason },
    /// A restart of robot `robot`'s agent is asked (it rejoins once its
    /// next agent announces itself).
    Restart { robot: u32, incarnation: u32 },
    /// Robot `robot` is back from the step on, its agent in `incarnation`.
    Rejoined { robot: u32, incarnation: u32 },
    /// Real time: robot `robot`'s command for the step came after the step
    /// was applied; its motors kept the last one.
    Late { robot: u32, incarnation: u32 },
    /// From the step on the radio drops messages at `rate`.
    DropRate { rate: f32 },
    /// From the step on the radio's range is `range` feet.
    Range { range: f32 },
    /// The run is paused before the step.
    Pause,
    /// The run resumes with the step.
    Resume,
    /// The run was stopped after `step` steps, before its end.
    Stop,
}

impl Fault {
    /// The robot it befalls, if one.
    pub fn robot(&self) -> Option<usize> {
        use FaultKind::*;
        match self.kind {
            Kill { robot, .. }
            | Failed { robot, .. }
            | Restart { robot, .. }
            | Rejoined { robot, .. }
            | Late { robot, .. } => Some(robot as usize),
            DropRate { .. } | Range { .. } | Pause | Resume | Stop => None,
        }
    }

    /// Its wire form (no wall clock: the publisher sets `wall_ns`).
    pub fn event(&self) -> FleetEvent {
        use FaultKind::*;
        let (kind, robot, value, reason) = match self.kind {
            Kill { robot, incarnation } => (EventKind::KillRequest, robot, incarnation, 0),
            Failed { robot, incarnation, cause } => (EventKind::RobotFailed, robot, incarnation, cause as u8),
            Restart { robot, incarnation } => (EventKind::RestartRequest, robot, incarnation, 0),
            Rejoined { robot, incarnation } => (EventKind::RobotRejoined, robot, incarnation, 0),
            Late { robot, incarnation } => (EventKind::LateCommand, robot, incarnation, 0),
            DropRate { rate } => (EventKind::DropRateSet, 0, rate.to_bits(), 0),
            Range { range } => (EventKind::RangeSet, 0, range.to_bits(), 0),
            Pause => (EventKind::Paused, 0, 0, 0),
            Resume => (EventKind::Resumed, 0, 0, 0),
            Stop => (EventKind::Stopped, 0, 0, 0),
        };
        let ev = FleetEvent::new(kind, self.step, robot as usize, value, reason);
        FleetEvent { source: self.source as u8, ..ev }
    }

    /// The fault an event tells, if it tells one (none: a lifecycle event,
    /// or one whose kind, cause or source no fault has).
    pub fn of(ev: &FleetEvent) -> Option<Fault> {
        let (robot, incarnation) = (ev.robot, ev.value);
        let kind = match EventKind::from_u8(ev.kind)? {
            EventKind::KillRequest => FaultKind::Kill { robot, incarnation },
            EventKind::RobotFailed => FaultKind::Failed { robot, incarnation, cause: FailReason::from_u8(ev.reason)? },
            EventKind::RestartRequest => FaultKind::Restart { robot, incarnation },
            EventKind::RobotRejoined => FaultKind::Rejoined { robot, incarnation },
            EventKind::LateCommand => FaultKind::Late { robot, incarnation },
            EventKind::DropRateSet => FaultKind::DropRate { rate: f32::from_bits(ev.value) },
            EventKind::RangeSet => FaultKind::Range { range: f32::from_bits(ev.value) },
            EventKind::Paused => FaultKind::Pause,
            EventKind::Resumed => FaultKind::Resume,
            EventKind::Stopped => FaultKind::Stop,
            _ => return None,
        };
        Some(Fault { step: ev.step, source: Source::from_u8(ev.source)?, kind })
    }
}

/// A fault's JSON form: the kind's name as the tag `fault`, then the step,
/// the kind's fields and the source, in that order (what recordings hold).
mod json {
    use super::{FaultKind as K, Source};
    use crate::wire::FailReason;
    use serde::{Deserialize, Serialize};

    #[derive(Clone, Copy, Serialize, Deserialize)]
    #[serde(tag = "fault", rename_all = "snake_case", deny_unknown_fields)]
    pub enum Fault {
        Kill {
            step: u32,
            robot: u32,
            incarnation: u32,
            source: Source,
        },
        Failed {
            step: u32,
            robot: u32,
            incarnation: u32,
            #[serde(with = "cause")]
            cause: FailReason,
            source: Source,
        },
        Restart {
            step: u32,
            robot: u32,
            incarnation: u32,
            source: Source,
        },
        Rejoined {
            step: u32,
            robot: u32,
            incarnation: u32,
            source: Source,
        },
        Late {
            step: u32,
            robot: u32,
            incarnation: u32,
            source: Source,
        },
        DropRate {
            step: u32,
            rate: f32,
            source: Source,
        },
        Range {
            step: u32,
            range: f32,
            source: Source,
        },
        Pause {
            step: u32,
            source: Source,
        },
        Resume {
            step: u32,
            source: Source,
        },
        Stop {
            step: u32,
            source: Source,
        },
    }

    impl From<super::Fault> for Fault {
        fn from(f: super::Fault) -> Fault {
            let super::Fault { step, source, kind } = f;
            match kind {
                K::Kill { robot, incarnation } => Fault::Kill { step, robot, incarnation, source },
                K::Failed { robot, incarnation, cause } => Fault::Failed { step, robot, incarnation, cause, source },
                K::Restart { robot, incarnation } => Fault::Restart { step, robot, incarnation, source },
                K::Rejoined { robot, incarnation } => Fault::Rejoined { step, robot, incarnation, source },
                K::Late { robot, incarnation } => Fault::Late { step, robot, incarnation, source },
                K::DropRate { rate } => Fault::DropRate { step, rate, source },
                K::Range { range } => Fault::Range { step, range, source },
                K::Pause => Fault::Pause { step, source },
                K::Resume => Fault::Resume { step, source },
                K::Stop => Fault::Stop { step, source },
            }
        }
    }

    impl From<Fault> for super::Fault {
        fn from(f: Fault) -> super::Fault {
            let (step, source, kind) = match f {
                Fault::Kill { step, robot, incarnation, source } => (step, source, K::Kill { robot, incarnation }),
                Fault::Failed { step, robot, incarnation, cause, source } => {
                    (step, source, K::Failed { robot, incarnation, cause })
                }
                Fault::Restart { step, robot, incarnation, source } => {
                    (step, source, K::Restart { robot, incarnation })
                }
                Fault::Rejoined { step, robot, incarnation, source } => {
                    (step, source, K::Rejoined { robot, incarnation })
                }
                Fault::Late { step, robot, incarnation, source } => (step, source, K::Late { robot, incarnation }),
                Fault::DropRate { step, rate, source } => (step, source, K::DropRate { rate }),
                Fault::Range { step, range, source } => (step, source, K::Range { range }),
                Fault::Pause { step, source } => (step, source, K::Pause),
                Fault::Resume { step, source } => (step, source, K::Resume),
                Fault::Stop { step, source } => (step, source, K::Stop),
            };
            super::Fault { step, source, kind }
        }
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
}
#[cfg(test)]
mod tests {
    use super::*;

    /// One fault of every kind and source.
    fn every_fault() -> Vec<Fault> {
        let (step, robot, incarnation) = (17, 2, 3);
        let mut kinds = vec![
            FaultKind::Kill { robot, incarnation },
            FaultKind::Restart { robot, incarnation },
            FaultKind::Rejoined { robot, incarnation },
            FaultKind::Late { robot, incarnation },
            FaultKind::DropRate { rate: 0.35 },
            FaultKind::Range { range: 12.5 },
            FaultKind::Pause,
            FaultKind::Resume,
            FaultKind::Stop,
        ];
        kinds.extend(FailReason::ALL.map(|cause| FaultKind::Failed { robot, incarnation, cause }));
        Source::ALL.into_iter().flat_map(|source| kinds.iter().map(move |&kind| Fault { step, source, kind })).collect()
    }

    #[test]
    fn every_fault_reads_back_from_its_event_and_from_its_json() {
        for f in every_fault() {
            let ev = f.event();
            assert_eq!(Fault::of(&ev), Some(f), "{ev:?}");
            assert_eq!((ev.step, ev.robot, ev.source), (f.step, f.robot().unwrap_or(0) as u32, f.source as u8));
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Fault>(&json).unwrap(), f, "{json}");
        }
    }

    #[test]
    fn the_json_names_the_fault_and_its_fields() {
        let kind = FaultKind::Failed { robot: 1, incarnation: 0, cause: FailReason::Killed };
        let f = Fault { step: 31, source: Source::Planned, kind };
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(
            json,
            r#"{"fault":"failed","step":31,"robot":1,"incarnation":0,"cause":"killed","source":"planned"}"#
        );
        let radio = Fault { step: 9, source: Source::Live, kind: FaultKind::DropRate { rate: 0.25 } };
        assert_eq!(
            serde_json::to_string(&radio).unwrap(),
            r#"{"fault":"drop_rate","step":9,"rate":0.25,"source":"live"}"#
        );
        let bad = r#"{"fault":"failed","step":1,"robot":0,"incarnation":0,"cause":"tired","source":"arena"}"#;
        let e = serde_json::from_str::<Fault>(bad).unwrap_err().to_string();
        assert!(e.contains("cause 'tired' is none of killed, died, hung, never_started"), "{e}");
    }

    #[test]
    fn every_kind_writes_the_json_recordings_hold() {
        let (step, source, robot, incarnation) = (5, Source::Arena, 2, 1);
        let cause = FailReason::Hung;
        let json = [
            (FaultKind::Kill { robot, incarnation }, r#""fault":"kill","step":5,"robot":2,"incarnation":1"#),
            (
                FaultKind::Failed { robot, incarnation, cause },
                r#""fault":"failed","step":5,"robot":2,"incarnation":1,"cause":"hung""#,
            ),
            (FaultKind::Restart { robot, incarnation }, r#""fault":"restart","step":5,"robot":2,"incarnation":1"#),
            (FaultKind::Rejoined { robot, incarnation }, r#""fault":"rejoined","step":5,"robot":2,"incarnation":1"#),
            (FaultKind::Late { robot, incarnation }, r#""fault":"late","step":5,"robot":2,"incarnation":1"#),
            (FaultKind::DropRate { rate: 0.5 }, r#""fault":"drop_rate","step":5,"rate":0.5"#),
            (FaultKind::Range { range: 8.0 }, r#""fault":"range","step":5,"range":8.0"#),
            (FaultKind::Pause, r#""fault":"pause","step":5"#),
            (FaultKind::Resume, r#""fault":"resume","step":5"#),
            (FaultKind::Stop, r#""fault":"stop","step":5"#),
        ];
        for (kind, fields) in json {
            let f = Fault { step, source, kind };
            assert_eq!(serde_json::to_string(&f).unwrap(), format!(r#"{{{fields},"source":"arena"}}"#), "{f:?}");
        }
        let extra = r#"{"fault":"pause","step":1,"robot":0,"source":"live"}"#;
        let e = serde_json::from_str::<Fault>(extra).unwrap_err().to_string();
        assert!(e.contains("unknown field `robot`"), "{e}");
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
