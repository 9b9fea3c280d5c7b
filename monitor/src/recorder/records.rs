//! The JSON shapes of the recording's JSON channels, one record type per
//! message: `/perception`, `/latency` and `/run`; their JSON Schemas are
//! in [`crate::schema`]. `/events` is the Foxglove SDK's own
//! `foxglove.Log` in protobuf ([`log`]), its words [`describe`]'s;
//! `/faults` is `fleet_core::fault::Fault` in JSON ([`fault`]). `/world`,
//! `/commands` and `/radio` are [`crate::messages`]' (protobuf, or their
//! JSON form).
//!
//! [`Records`] turns the fleet's wire messages into these records and
//! encodes them, reusing its buffers from message to message so that
//! recording a step does not allocate once they have grown. The scene's
//! shapes are in [`super::scene`]; writing messages is [`super::writer`]'s
//! business.

use super::scene::timestamp;
use crate::json::{self, json_object};
use fleet_core::wire::{FleetEvent, Perception, StepLatency};
use serde::Serialize;

/// One robot's latencies in a step, in microseconds.
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize)]
#[cfg_attr(test, derive(Serialize))]
pub struct RobotLatencyRecord {
    pub robot: usize,
    pub perception_us: f64,
    pub compute_us: f64,
    pub command_us: f64,
    pub round_trip_us: f64,
}
json_object!(RobotLatencyRecord { robot, perception_us, compute_us, command_us, round_trip_us });

/// `/latency`: one lockstep step's latencies, as written and as read back
/// ([`crate::recorded`]).
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize)]
#[cfg_attr(test, derive(Serialize))]
pub struct LatencyRecord {
    pub step: u32,
    pub step_us: f64,
    /// The robots that answered in the step.
    pub robots: Vec<RobotLatencyRecord>,
}
json_object!(LatencyRecord { step, step_us, robots });

#[cfg_attr(test, derive(Serialize))]
struct PerceptionRecord<'a> {
    step: u32,
    robot: u32,
    x: f32,
    y: f32,
    heading: f32,
    attached: i32,
    obstacles: u32,
    /// Ids of the attractors and robots in view (their positions are in `/world`).
    attractors: &'a [i32],
    robots: &'a [u32],
    sonar: &'a [f32],
    /// Ungrazed cells in the graze window.
    ungrazed: u32,
}
json_object!(PerceptionRecord<'a> { step, robot, x, y, heading, attached, obstacles, attractors, robots, sonar, ungrazed });

/// `/run`: the run's setup (its first message) and its result (its
/// last), as the recorder writes them (`S`: the setup, `R`: the result)
/// and as [`crate::recorded`] reads them back (both as JSON values).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RunMessage<S = serde_json::Value, R = serde_json::Value> {
    /// The run's setup, as the recording's metadata `fleet.setup` holds it.
    Setup { setup: S },
    /// The run's result (none if it ended before its first step), as
    /// `fleet sim --json` prints it.
    Result {
        #[serde(default)]
        result: Option<R>,
        /// Messages the recorder found missing.
        #[serde(default)]
        gaps: u64,
        /// The run's end was recorded.
        #[serde(default)]
        complete: bool,
        /// `monitor` (multi-process) or `sim` (in-process).
        #[serde(default)]
        recorder: String,
        /// Why the recorder stopped before the run's end.
        #[serde(default)]
        cut_short: Option<String>,
    },
    /// A kind of no release's (read, and passed over).
    #[serde(other)]
    Other,
}

/// Buffers reused from message to message.
#[derive(Default)]
pub(super) struct Records {
    /// The `/latency` record, reused.
    latency: LatencyRecord,
    seen_attractors: Vec<i32>,
    seen_robots: Vec<u32>,
}

impl Records {
    /// Encode what one robot perceived in a step (`/perception`) into `o`.
    pub(super) fn perception(&mut self, o: &mut Vec<u8>, p: &Perception) {
        self.seen_attractors.clear();
        self.seen_attractors.extend(p.attractors().iter().map(|a| a.id));
        self.seen_robots.clear();
        self.seen_robots.extend(p.robots().iter().map(|r| r.id));
        let rows = (p.n_graze_rows as usize).min(p.graze.len());
        let ungrazed = p.graze[..rows].iter().map(|r| r[0].count_ones() + r[1].count_ones()).sum();
        let rec = PerceptionRecord {
            step: p.step,
            robot: p.robot,
            x: p.position[0],
            y: p.position[1],
            heading: p.heading[1].atan2(p.heading[0]),
            attached: p.attached,
            obstacles: p.n_obstacles,
            attractors: &self.seen_attractors,
            robots: &self.seen_robots,
            sonar: p.sonar(),
            ungrazed,
        };
        json::encode(o, &rec);
    }

    /// Encode one step's latency samples (`/latency`) into `o`.
    pub(super) fn latency(&mut self, o: &mut Vec<u8>, l: &StepLatency) {
        let us = |ns: u64| ns as f64 / 1000.0;
        let rec = &mut self.latency;
        (rec.step, rec.step_us) = (l.step, us(l.t_applied.saturating_sub(l.t_begin)));
        rec.robots.clear();
        for (robot, stamps) in l.robots.iter().enumerate().take(l.n_robots as usize) {
            if let Some([perception, compute, command, round_trip]) = stamps.stages() {
                rec.robots.push(RobotLatencyRecord {
                    robot,
                    perception_us: us(perception),
                    compute_us: us(compute),
                    command_us: us(command),
                    round_trip_us: us(round_trip),
                });
            }
        }
        json::encode(o, &*rec);
    }
}

/// Encode a log line (`/events`) at `ns` into `o`.
pub(super) fn log(o: &mut Vec<u8>, ns: u64, level: u8, source: &str, message: &str) {
    use prost::Message;
    let log = foxglove::schemas::Log {
        timestamp: Some(timestamp(ns)),
        level: i32::from(level),
        message: message.into(),
        name: source.into(),
        ..Default::default()
    };
    o.clear();
    // A Vec grows as needed: encoding into one cannot fail.
    let _ = log.encode(o);
}

/// The log line of a fleet event: level and text.
pub fn describe(ev: &FleetEvent) -> (u8, String) {
    use fleet_core::wire::{EventKind, FailReason};
    let (r, s) = (ev.robot, ev.step);
    match EventKind::from_u8(ev.kind) {
        Some(EventKind::Started) => (2, format!("started with {}", fleet_core::text::count(ev.value as u64, "robot"))),
        Some(EventKind::AgentReady) => (2, format!("robot {r}'s agent is ready (incarnation {})", ev.value)),
        Some(EventKind::KillRequest) => {
            let live = ev.source == fleet_core::fault::Source::Live as u8;
            (3, format!("robot {r} killed at step {s} ({})", if live { LIVE } else { "planned" }))
        }
        Some(EventKind::RobotFailed) => {
            let why = FailReason::from_u8(ev.reason).map_or("failed", FailReason::name);
            (if why == "killed" { 3 } else { 4 }, format!("robot {r} failed at step {s}: {why}"))
        }
        Some(EventKind::RobotRejoined) => (2, format!("robot {r} rejoined at step {s} (incarnation {})", ev.value)),
        Some(EventKind::DeadlineMissed) => {
            (3, format!("robot {r} missed the deadline of step {s} ({} so far)", ev.value))
        }
        Some(EventKind::LateCommand) => (3, format!("robot {r}'s command for step {s} came late")),
        Some(EventKind::Finished) => {
            let end = if ev.value == 1 { "completed" } else { "timed out" };
            (2, format!("{end} after {}", fleet_core::text::count(s as u64, "step")))
        }
        Some(EventKind::Stopped) => (3, format!("stopped at step {s}")),
        Some(EventKind::MonitorLost) => (4, format!("the monitor was lost at step {s}")),
        Some(EventKind::RestartRequest) => (2, format!("robot {r} restarted at step {s} ({LIVE})")),
        Some(EventKind::DropRateSet) => {
            (3, format!("drop rate set to {} from step {s} ({LIVE})", f32::from_bits(ev.value)))
        }
        Some(EventKind::RangeSet) => {
            (3, format!("radio range set to {} ft from step {s} ({LIVE})", f32::from_bits(ev.value)))
        }
        Some(EventKind::Paused) => (2, format!("paused before step {s} ({LIVE})")),
        Some(EventKind::Resumed) => (2, format!("resumed at step {s} ({LIVE})")),
        Some(EventKind::Foreign) => {
            let port = fleet_core::wire::Port::from_u8(ev.reason).map_or("sample", fleet_core::wire::Port::name);
            (4, format!("process {} sent a {port} in robot {r}'s name at step {s}: not its agent, dropped", ev.value))
        }
        Some(EventKind::RestartsSpent) => (
            4,
            format!(
                "robot {r} stays down from step {s}: its agent was restarted {} times, the most --max-restarts allows",
                ev.value
            ),
        ),
        None => (3, format!("unknown event {} at step {s}", ev.kind)),
    }
}

/// Who asked for a change, as its line says.
const LIVE: &str = "live view";

/// Encode a fault (`/faults`) into `o`, through serde_json: a run has few.
pub(super) fn fault(o: &mut Vec<u8>, f: &fleet_core::fault::Fault) -> serde_json::Result<()> {
    o.clear();
    serde_json::to_writer(o, f)
}

/// Encode a `/run` message into `o` (through serde_json: it is written
/// twice a run).
pub(super) fn run<S: Serialize, R: Serialize>(o: &mut Vec<u8>, m: &RunMessage<S, R>) -> serde_json::Result<()> {
    o.clear();
    serde_json::to_writer(o, m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::same;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_record_is_written_as_serde_json_writes_it(
            f in proptest::array::uniform8(-100.0f32..100.0),
            k in any::<u32>(),
            id in -1i32..20,
        ) {
            let samples = [RobotLatencyRecord {
                robot: 1, perception_us: f[0] as f64, compute_us: 0.125, command_us: 1e-7, round_trip_us: k as f64,
            }];
            same(&LatencyRecord { step: k, step_us: f[1] as f64 * 3.0, robots: samples.to_vec() });
            same(&PerceptionRecord {
                step: k,
                robot: 2,
                x: f[0],
                y: f[1],
                heading: f[2],
                attached: id,
                obstacles: 17,
                attractors: &[1, id, 4],
                robots: &[0, k],
                sonar: &f,
                ungrazed: k % 100,
            });
        }
    }
}
