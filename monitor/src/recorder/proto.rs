//! Protobuf encodings of the bulk channels (`/world`, `/commands`,
//! `/radio`): what recordings hold; their schema, a `FileDescriptorSet`, is
//! [`crate::schema::protobuf`]. `fleet bench --only recording` measures them
//! against the JSON writer ([`super::records`]) through
//! [`super::Encodings`].
//!
//! The messages hold the same fields as the JSON records, under the same
//! names. Encoding reuses the messages' buffers (robots, attractors, their
//! state strings, the fate lists) and the output buffer, so that once they
//! have grown an encoding does not allocate.

use fleet_core::wire::{Command, RadioMsg, RobotState, WorldState};
use prost::Message;

#[derive(Clone, PartialEq, Message)]
pub struct Robot {
    #[prost(uint32, tag = "1")]
    pub id: u32,
    #[prost(float, tag = "2")]
    pub x: f32,
    #[prost(float, tag = "3")]
    pub y: f32,
    #[prost(float, tag = "4")]
    pub heading: f32,
    #[prost(string, tag = "5")]
    pub state: String,
    #[prost(bool, tag = "6")]
    pub failed: bool,
    #[prost(int32, tag = "7")]
    pub attached: i32,
}

#[derive(Clone, PartialEq, Message)]
pub struct Attractor {
    #[prost(uint32, tag = "1")]
    pub id: u32,
    #[prost(float, tag = "2")]
    pub x: f32,
    #[prost(float, tag = "3")]
    pub y: f32,
    #[prost(float, tag = "4")]
    pub mass: f32,
    #[prost(bool, tag = "5")]
    pub active: bool,
    #[prost(uint32, tag = "6")]
    pub carriers: u32,
}

#[derive(Clone, PartialEq, Message)]
pub struct World {
    #[prost(uint32, tag = "1")]
    pub step: u32,
    #[prost(string, tag = "2")]
    pub digest: String,
    #[prost(bool, tag = "3")]
    pub completed: bool,
    #[prost(uint32, tag = "4")]
    pub removed: u32,
    #[prost(uint32, tag = "5")]
    pub grazed: u32,
    #[prost(uint32, tag = "6")]
    pub grazable: u32,
    #[prost(message, repeated, tag = "7")]
    pub robots: Vec<Robot>,
    #[prost(message, repeated, tag = "8")]
    pub attractors: Vec<Attractor>,
}

#[derive(Clone, PartialEq, Message)]
pub struct CommandLatency {
    #[prost(uint64, tag = "1")]
    pub published: u64,
    #[prost(uint64, tag = "2")]
    pub received: u64,
    #[prost(uint64, tag = "3")]
    pub computed: u64,
    #[prost(uint64, tag = "4")]
    pub sent: u64,
}

#[derive(Clone, PartialEq, Message)]
pub struct CommandMsg {
    #[prost(uint32, tag = "1")]
    pub step: u32,
    #[prost(uint32, tag = "2")]
    pub robot: u32,
    #[prost(float, tag = "3")]
    pub vx: f32,
    #[prost(float, tag = "4")]
    pub vy: f32,
    #[prost(string, tag = "5")]
    pub state: String,
    #[prost(int32, tag = "6")]
    pub target: i32,
    #[prost(bool, tag = "7")]
    pub radio: bool,
    #[prost(message, optional, tag = "8")]
    pub latency: Option<CommandLatency>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Xy {
    #[prost(float, tag = "1")]
    pub x: f32,
    #[prost(float, tag = "2")]
    pub y: f32,
}

#[derive(Clone, PartialEq, Message)]
pub struct Radio {
    #[prost(uint32, tag = "1")]
    pub step: u32,
    #[prost(uint32, optional, tag = "2")]
    pub read_step: Option<u32>,
    #[prost(uint32, tag = "3")]
    pub sender: u32,
    #[prost(float, tag = "4")]
    pub x: f32,
    #[prost(float, tag = "5")]
    pub y: f32,
    #[prost(bool, tag = "6")]
    pub busy: bool,
    #[prost(message, optional, tag = "7")]
    pub goal: Option<Xy>,
    #[prost(uint32, repeated, tag = "8")]
    pub delivered: Vec<u32>,
    #[prost(uint32, repeated, tag = "9")]
    pub dropped: Vec<u32>,
    #[prost(uint32, repeated, tag = "10")]
    pub out_of_range: Vec<u32>,
}

/// The messages, reused from encoding to encoding.
#[derive(Default)]
pub struct Encoder {
    world: World,
    command: CommandMsg,
    radio: Radio,
}

fn set(s: &mut String, to: &str) {
    s.clear();
    s.push_str(to);
}

fn finish<M: Message>(m: &M, o: &mut Vec<u8>) {
    o.clear();
    // A Vec grows as needed: encoding into one cannot fail.
    let _ = m.encode(o);
}

impl Encoder {
    /// Encode the world after a step into `o`.
    pub fn world(&mut self, o: &mut Vec<u8>, s: &WorldState) {
        let w = &mut self.world;
        w.step = s.step;
        w.digest.clear();
        use std::fmt::Write as _;
        let _ = write!(w.digest, "{:016x}", s.digest);
        (w.completed, w.removed, w.grazed, w.grazable) = (s.completed == 1, s.removed, s.grazed, s.grazable);
        let robots = &s.robots[..s.n_robots as usize];
        w.robots.resize_with(robots.len(), Robot::default);
        for (i, (r, out)) in robots.iter().zip(&mut w.robots).enumerate() {
            out.id = i as u32;
            (out.x, out.y) = (r.position[0], r.position[1]);
            out.heading = r.heading[1].atan2(r.heading[0]);
            set(&mut out.state, RobotState::from_u8(r.state).unwrap_or(RobotState::Wander).name());
            (out.failed, out.attached) = (r.failed == 1, r.attached);
        }
        let attractors = &s.attractors[..s.n_attractors as usize];
        w.attractors.resize_with(attractors.len(), Attractor::default);
        for (i, (a, out)) in attractors.iter().zip(&mut w.attractors).enumerate() {
            out.id = i as u32;
            (out.x, out.y, out.mass) = (a.position[0], a.position[1], a.mass);
            (out.active, out.carriers) = (a.active == 1, a.carriers);
        }
        finish(&self.world, o);
    }

    /// Encode one motor command into `o`.
    pub fn command(&mut self, o: &mut Vec<u8>, c: &Command) {
        let m = &mut self.command;
        (m.step, m.robot, m.vx, m.vy) = (c.step, c.robot, c.velocity[0], c.velocity[1]);
        set(&mut m.state, c.state().name());
        (m.target, m.radio) = (c.target, c.radio == 1);
        m.latency = (c.t_published != 0).then_some(CommandLatency {
            published: c.t_published,
            received: c.t_received,
            computed: c.t_computed,
            sent: c.t_sent,
        });
        finish(&self.command, o);
    }

    /// Encode one radio message and its fates into `o`.
    pub fn radio(&mut self, o: &mut Vec<u8>, m: &RadioMsg, read_step: Option<u32>, fates: [&[u32]; 3]) {
        let r = &mut self.radio;
        (r.step, r.read_step, r.sender) = (m.step, read_step, m.sender);
        (r.x, r.y, r.busy) = (m.position[0], m.position[1], m.busy == 1);
        r.goal = (m.has_goal == 1).then_some(Xy { x: m.goal[0], y: m.goal[1] });
        for (to, from) in [&mut r.delivered, &mut r.dropped, &mut r.out_of_range].into_iter().zip(fates) {
            to.clear();
            to.extend_from_slice(from);
        }
        finish(&self.radio, o);
    }
}

#[cfg(test)]
mod tests {
    use super::super::records::{self, Records};
    use super::*;
    use serde_json::Value;

    fn f(v: &Value) -> f32 {
        v.as_f64().unwrap() as f32
    }

    fn json(bytes: &[u8]) -> Value {
        serde_json::from_slice(bytes).unwrap()
    }

    /// The protobuf messages decode to the same fields, with the same
    /// values, as the JSON records of the same wire messages.
    #[test]
    fn every_bulk_message_holds_what_its_json_record_holds() {
        let mut s = WorldState::EMPTY;
        (s.step, s.digest, s.n_robots, s.n_attractors, s.removed, s.grazed, s.completed) = (7, 0xabc, 3, 2, 1, 5, 1);
        for (i, r) in s.robots[..3].iter_mut().enumerate() {
            (r.position, r.heading) = ([i as f32 + 0.25, 3.5], [0.6, -0.8]);
            (r.state, r.failed, r.attached) = (i as u8 + 1, (i == 2) as u8, i as i32 - 1);
        }
        s.attractors[1] = fleet_core::wire::AttractorTruth {
            position: [9.0, 1.5],
            mass: 2.5,
            active: 1,
            carriers: 2,
            ..Default::default()
        };
        let (mut enc, mut recs, mut pb, mut js) = (Encoder::default(), Records::default(), Vec::new(), Vec::new());
        // Twice: the reused messages hold nothing of the one before.
        for n in [3u32, 2] {
            s.n_robots = n;
            enc.world(&mut pb, &s);
            recs.world(&mut js, &s);
            let (w, j) = (World::decode(&pb[..]).unwrap(), json(&js));
            assert_eq!(
                (w.step, w.digest.as_str(), w.completed, w.removed, w.grazed),
                (7, "0000000000000abc", true, 1, 5)
            );
            assert_eq!(j["digest"], w.digest);
            assert_eq!(w.robots.len(), n as usize);
            for (r, jr) in w.robots.iter().zip(j["robots"].as_array().unwrap()) {
                assert_eq!(r.id as u64, jr["id"].as_u64().unwrap());
                assert_eq!(
                    (r.x, r.y, r.heading),
                    // The JSON writes an f32's shortest decimal: read back as an f32, the same value.
                    (f(&jr["x"]), f(&jr["y"]), f(&jr["heading"]))
                );
                assert_eq!(
                    (r.state.as_str(), r.failed, r.attached as i64),
                    (jr["state"].as_str().unwrap(), jr["failed"].as_bool().unwrap(), jr["attached"].as_i64().unwrap())
                );
            }
            let a = &w.attractors[1];
            assert_eq!((a.id, a.x, a.y, a.mass, a.active, a.carriers), (1, 9.0, 1.5, 2.5, true, 2));
            assert_eq!(j["attractors"][1]["carriers"], 2);
        }

        let mut c = Command::IDLE;
        (c.step, c.robot, c.velocity, c.state, c.target, c.radio) = (4, 2, [0.5, -0.25], 3, 6, 1);
        for stamped in [false, true] {
            c.t_published = if stamped { 11 } else { 0 };
            enc.command(&mut pb, &c);
            records::command(&mut js, &c);
            let (m, j) = (CommandMsg::decode(&pb[..]).unwrap(), json(&js));
            assert_eq!((m.step, m.robot, m.vx, m.vy, m.target, m.radio), (4, 2, 0.5, -0.25, 6, true));
            assert_eq!(m.state, j["state"].as_str().unwrap());
            assert_eq!(m.latency.map(|l| l.published), j.get("latency").map(|l| l["published"].as_u64().unwrap()));
        }

        let mut r =
            RadioMsg { step: 9, sender: 1, position: [2.0, 3.0], goal: [4.0, 5.0], has_goal: 1, ..Default::default() };
        for (read, fates) in [(Some(10), [&[0u32, 2][..], &[3], &[]]), (None, [&[][..], &[], &[4]])] {
            enc.radio(&mut pb, &r, read, fates);
            records::radio(&mut js, &r, read, fates[0], fates[1], fates[2]);
            let (m, j) = (Radio::decode(&pb[..]).unwrap(), json(&js));
            assert_eq!((m.step, m.read_step, m.sender, m.x, m.y, m.busy), (9, read, 1, 2.0, 3.0, false));
            assert_eq!(m.read_step.map(u64::from), j["read_step"].as_u64());
            assert_eq!(m.goal.as_ref().map(|g| (g.x, g.y)), (r.has_goal == 1).then_some((4.0, 5.0)));
            assert_eq!((&m.delivered[..], &m.dropped[..], &m.out_of_range[..]), (fates[0], fates[1], fates[2]));
            r.has_goal = 0;
        }
    }

    /// Decoded through the `FileDescriptorSet` recordings carry (not these
    /// structs), every message is exactly the JSON value its JSON record
    /// parses to: the descriptor's names, numbers, types and optionality
    /// are those of the messages encoded here.
    #[test]
    fn the_descriptor_reads_every_bulk_message_as_its_json_record() {
        use crate::schema::protobuf::{COMMAND, RADIO, WORLD, descriptor};
        let set = prost_types::FileDescriptorSet::decode(descriptor()).unwrap();
        let file = &set.file[0];
        assert_eq!((file.package(), file.syntax()), ("fleet", "proto3"));
        // Every message type a field names is in the file.
        for m in &file.message_type {
            for f in m.field.iter().filter(|f| f.type_name.is_some()) {
                let name = f.type_name().trim_start_matches(".fleet.");
                assert!(file.message_type.iter().any(|t| t.name() == name), "{}.{}", m.name(), f.name());
            }
        }
        let decoded = |name: &str, pb: &[u8]| crate::decode::protobuf(&set, name, pb).unwrap();

        let mut s = WorldState::EMPTY;
        (s.step, s.digest, s.n_robots, s.n_attractors, s.grazable) = (3, u64::MAX, 2, 2, 9);
        s.robots[0] =
            fleet_core::wire::RobotTruth { position: [0.1, -7.3], heading: [0.0, 1.0], attached: -1, ..s.robots[0] };
        s.robots[1].failed = 1;
        s.attractors[0].mass = 1e-7;
        let (mut enc, mut recs, mut pb, mut js) = (Encoder::default(), Records::default(), Vec::new(), Vec::new());
        for step in [0, 3] {
            s.step = step;
            enc.world(&mut pb, &s);
            recs.world(&mut js, &s);
            assert_eq!(decoded(WORLD, &pb), json(&js));
        }
        let mut c = Command::IDLE;
        for (step, stamp) in [(0, 0), (5, 42)] {
            (c.step, c.robot, c.velocity, c.target, c.t_published, c.t_sent) = (step, 1, [0.3, -1.0], -1, stamp, stamp);
            enc.command(&mut pb, &c);
            records::command(&mut js, &c);
            assert_eq!(decoded(COMMAND, &pb), json(&js));
        }
        let mut r = RadioMsg { step: 2, sender: 0, position: [1.5, 0.0], busy: 1, ..Default::default() };
        for (read, goal, fates) in [(None, 0, [&[][..], &[], &[]]), (Some(0), 1, [&[1, 2][..], &[0], &[7]])] {
            (r.has_goal, r.goal) = (goal, [0.0, -2.5]);
            enc.radio(&mut pb, &r, read, fates);
            records::radio(&mut js, &r, read, fates[0], fates[1], fates[2]);
            assert_eq!(decoded(RADIO, &pb), json(&js));
        }
        // A world state read as a radio message: its digest (a string) is
        // where a radio message has its read step (a number).
        enc.world(&mut pb, &s);
        let wrong = crate::decode::protobuf(&set, RADIO, &pb).unwrap_err().to_string();
        assert!(wrong.contains("read_step") && wrong.contains("wrong wire type"), "{wrong}");
        assert!(crate::decode::protobuf(&set, "fleet.Nothing", &pb).is_err());
    }
}
