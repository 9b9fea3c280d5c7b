//! fleet's own protobuf messages (`/world`, `/commands`, `/radio`),
//! each defined once, in [`messages!`] below: that one definition yields
//! the `prost` struct that encodes it, its fields in the protobuf
//! descriptor that recordings carry as the channels' schema
//! ([`crate::schema::protobuf`] builds the `FileDescriptorSet` from
//! [`MESSAGES`]), its JSON form (what recordings held before these channels
//! were protobuf, and what `fleet bench --only recording` measures against
//! protobuf through [`crate::recorder::Encodings`]), its JSON Schema, and the
//! typed value that [`crate::recorded`] reads it back as, from protobuf or
//! from the JSON of older recordings.
//!
//! Adding a field to one of these messages touches this file (a line in
//! its definition, a line in [`Encoder`] that fills it) and the wire type it
//! comes from (`core/src/wire.rs`), besides the docs; the test
//! `every_channel_is_one_definition` (in [`crate::recorded`]) holds the
//! descriptor, the encoder's output decoded generically, the JSON form and
//! the reader's fields against each other for every channel.
//!
//! Encoding reuses the messages' buffers (robots, attractors, their state
//! strings, the fate lists) and the output buffer, so that once they have
//! grown an encoding does not allocate.

use crate::json::ToJson;
use fleet_core::wire::{Command, RadioMsg, RobotState, WorldState};
use prost::Message;

/// A field's type: a scalar, or a message of the package.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    U32,
    I32,
    U64,
    F32,
    Bool,
    Str,
    Msg(&'static str),
}

/// How often a field occurs. `Optional` is proto3's `optional`: its
/// absence is told (the JSON writes null).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    One,
    Optional,
    Repeated,
}

/// A field: its name, number, type and rule.
pub type Field = (&'static str, i32, Kind, Rule);

/// The Rust type of a protobuf scalar.
macro_rules! scalar {
    (uint32) => {
        u32
    };
    (int32) => {
        i32
    };
    (uint64) => {
        u64
    };
    (float) => {
        f32
    };
    (bool) => {
        bool
    };
    (string) => {
        String
    };
}

/// The descriptor's [`Kind`] of a protobuf scalar.
macro_rules! kind {
    (uint32) => {
        Kind::U32
    };
    (int32) => {
        Kind::I32
    };
    (uint64) => {
        Kind::U64
    };
    (float) => {
        Kind::F32
    };
    (bool) => {
        Kind::Bool
    };
    (string) => {
        Kind::Str
    };
}

/// One message, field by field: `name: TYPE = NUMBER`, TYPE a protobuf
/// scalar (`uint32`, `int32`, `uint64`, `float`, `bool`, `string`), `optional
/// SCALAR` (proto3 `optional`: JSON null when absent), `repeated SCALAR`,
/// `message M` (left out of the JSON when absent), `optional message M`
/// (JSON null when absent) or `repeated message M`. Each field is
/// gathered at once into the struct (with its `prost` attribute), the
/// descriptor's field list, the JSON writer and the list of its values.
macro_rules! message {
    // Every field gathered: the struct, its fields, its JSON.
    (@out [$(#[$m:meta])* $name:ident $proto:literal] [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*]) => {
        $(#[$m])*
        #[derive(Clone, PartialEq, ::prost::Message, ::serde::Deserialize)]
        #[cfg_attr(test, derive(::serde::Serialize))]
        #[serde(default)]
        pub struct $name { $($st)* }

        impl $name {
            /// The message's name in the package `fleet`.
            pub const NAME: &'static str = $proto;
            /// Its fields: name, number, type and rule.
            pub const FIELDS: &'static [Field] = &[$($desc)*];

            /// Its scalar fields (not those holding messages) by name, each
            /// value as text.
            pub fn scalars(&self) -> Vec<(&'static str, String)> {
                vec![$(message!(@val self $val)),*]
            }
        }

        impl ToJson for $name {
            fn to_json(&self, o: &mut Vec<u8>) {
                let mut sep = b'{';
                $(message!(@json self o sep $json);)*
                let _ = sep;
                o.push(b'}');
            }
        }
    };
    (@key $f:ident) => { concat!("\"", stringify!($f), "\":").as_bytes() };
    // A field always written.
    (@write $o:ident $sep:ident $f:ident $v:expr) => {
        $o.push($sep);
        $sep = b',';
        $o.extend_from_slice(message!(@key $f));
        ToJson::to_json($v, $o);
    };
    (@json $s:tt $o:ident $sep:ident (all $f:ident)) => { message!(@write $o $sep $f &$s.$f) };
    (@json $s:tt $o:ident $sep:ident (list $f:ident)) => { message!(@write $o $sep $f &$s.$f[..]) };
    (@json $s:tt $o:ident $sep:ident (some $f:ident)) => {
        if let Some(v) = &$s.$f {
            message!(@write $o $sep $f v);
        }
    };
    (@val $s:tt (show $f:ident)) => { (stringify!($f), $s.$f.to_string()) };
    (@val $s:tt (debug $f:ident)) => { (stringify!($f), format!("{:?}", $s.$f)) };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*]) => {
        message!(@out $head [$($st)*] [$($desc)*] [$($json)*] [$($val)*]);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : optional message $t:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)* #[prost(message, optional, tag = $n)] pub $f: Option<$t>,]
            [$($desc)* (stringify!($f), $n, Kind::Msg(stringify!($t)), Rule::Optional),]
            [$($json)* (all $f)]
            [$($val)*]
            $($($rest)*)?);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : repeated message $t:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)* #[prost(message, repeated, tag = $n)] pub $f: Vec<$t>,]
            [$($desc)* (stringify!($f), $n, Kind::Msg(stringify!($t)), Rule::Repeated),]
            [$($json)* (list $f)]
            [$($val)*]
            $($($rest)*)?);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : message $t:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)*
                #[prost(message, optional, tag = $n)]
                #[cfg_attr(test, serde(skip_serializing_if = "Option::is_none"))]
                pub $f: Option<$t>,]
            [$($desc)* (stringify!($f), $n, Kind::Msg(stringify!($t)), Rule::One),]
            [$($json)* (some $f)]
            [$($val)*]
            $($($rest)*)?);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : optional $k:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)* #[prost($k, optional, tag = $n)] pub $f: Option<scalar!($k)>,]
            [$($desc)* (stringify!($f), $n, kind!($k), Rule::Optional),]
            [$($json)* (all $f)]
            [$($val)* (debug $f)]
            $($($rest)*)?);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : repeated $k:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)* #[prost($k, repeated, tag = $n)] pub $f: Vec<scalar!($k)>,]
            [$($desc)* (stringify!($f), $n, kind!($k), Rule::Repeated),]
            [$($json)* (list $f)]
            [$($val)* (debug $f)]
            $($($rest)*)?);
    };
    (@go $head:tt [$($st:tt)*] [$($desc:tt)*] [$($json:tt)*] [$($val:tt)*] $f:ident : $k:ident = $n:literal $(, $($rest:tt)*)?) => {
        message!(@go $head
            [$($st)* #[prost($k, tag = $n)] pub $f: scalar!($k),]
            [$($desc)* (stringify!($f), $n, kind!($k), Rule::One),]
            [$($json)* (all $f)]
            [$($val)* (show $f)]
            $($($rest)*)?);
    };
}

/// Every message, in the descriptor's order: `Name as "ProtoName" { fields }`.
macro_rules! messages {
    ($($(#[$m:meta])* $name:ident as $proto:literal { $($body:tt)* })*) => {
        $(message!(@go [$(#[$m])* $name $proto] [] [] [] [] $($body)*);)*

        /// Every message of the package `fleet`, in the descriptor's
        /// order: its name and its fields.
        pub const MESSAGES: &[(&str, &[Field])] = &[$(($proto, $name::FIELDS)),*];
    };
}

messages! {
    /// One robot in `/world`.
    Robot as "Robot" {
        id: uint32 = 1,
        x: float = 2,
        y: float = 3,
        heading: float = 4,
        state: string = 5,
        failed: bool = 6,
        attached: int32 = 7,
    }
    /// One attractor in `/world`.
    Attractor as "Attractor" {
        id: uint32 = 1,
        x: float = 2,
        y: float = 3,
        mass: float = 4,
        active: bool = 5,
        carriers: uint32 = 6,
    }
    /// `/world`: every robot and attractor after a step.
    World as "WorldState" {
        step: uint32 = 1,
        digest: string = 2,
        completed: bool = 3,
        removed: uint32 = 4,
        grazed: uint32 = 5,
        grazable: uint32 = 6,
        robots: repeated message Robot = 7,
        attractors: repeated message Attractor = 8,
    }
    /// A command's monotonic timestamps (ns), when latency is profiled.
    CommandLatency as "CommandLatency" {
        published: uint64 = 1,
        received: uint64 = 2,
        computed: uint64 = 3,
        sent: uint64 = 4,
    }
    /// `/commands`: one robot's motor command.
    CommandMsg as "Command" {
        step: uint32 = 1,
        robot: uint32 = 2,
        vx: float = 3,
        vy: float = 4,
        state: string = 5,
        target: int32 = 6,
        radio: bool = 7,
        latency: message CommandLatency = 8,
    }
    /// A position.
    Xy as "Xy" {
        x: float = 1,
        y: float = 2,
    }
    /// `/radio`: one message sent, with its fate at every receiver.
    Radio as "Radio" {
        step: uint32 = 1,
        read_step: optional uint32 = 2,
        sender: uint32 = 3,
        x: float = 4,
        y: float = 5,
        busy: bool = 6,
        goal: optional message Xy = 7,
        delivered: repeated uint32 = 8,
        dropped: repeated uint32 = 9,
        out_of_range: repeated uint32 = 10,
    }
}

/// The messages, reused from encoding to encoding: each is filled from
/// its wire type here, then written in protobuf ([`protobuf`], what
/// recordings hold) or JSON ([`json`]).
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

/// Write `m` in protobuf into `o`, which is cleared first.
pub fn protobuf<M: Message>(m: &M, o: &mut Vec<u8>) {
    o.clear();
    // A Vec grows as needed: encoding into one cannot fail.
    let _ = m.encode(o);
}

/// Write `m` in JSON into `o`, which is cleared first: exactly what
/// serde_json writes for the same fields.
pub(crate) fn json<M: ToJson>(m: &M, o: &mut Vec<u8>) {
    crate::json::encode(o, m);
}

impl Encoder {
    /// `/world`: the world after a step.
    pub fn world(&mut self, s: &WorldState) -> &World {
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
        &self.world
    }

    /// `/commands`: one motor command.
    pub fn command(&mut self, c: &Command) -> &CommandMsg {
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
        &self.command
    }

    /// `/radio`: one radio message and its fates (delivered, dropped, out of range).
    pub fn radio(&mut self, m: &RadioMsg, read_step: Option<u32>, fates: [&[u32]; 3]) -> &Radio {
        let r = &mut self.radio;
        (r.step, r.read_step, r.sender) = (m.step, read_step, m.sender);
        (r.x, r.y, r.busy) = (m.position[0], m.position[1], m.busy == 1);
        r.goal = (m.has_goal == 1).then_some(Xy { x: m.goal[0], y: m.goal[1] });
        for (to, from) in [&mut r.delivered, &mut r.dropped, &mut r.out_of_range].into_iter().zip(fates) {
            to.clear();
            to.extend_from_slice(from);
        }
        &self.radio
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::same;
    use serde_json::Value;

    fn json_value<M: ToJson>(m: &M) -> Value {
        let mut o = Vec::new();
        json(m, &mut o);
        serde_json::from_slice(&o).unwrap()
    }

    fn world_state() -> WorldState {
        let mut s = WorldState::EMPTY;
        (s.step, s.digest, s.n_robots, s.n_attractors, s.removed, s.grazed, s.completed) = (7, 0xabc, 3, 2, 1, 5, 1);
        for (i, r) in s.robots[..3].iter_mut().enumerate() {
            (r.position, r.heading) = ([i as f32 + 0.25, -7.3], [0.6, -0.8]);
            (r.state, r.failed, r.attached) = (i as u8 + 1, (i == 2) as u8, i as i32 - 1);
        }
        s.attractors[1] = fleet_core::wire::AttractorTruth {
            position: [9.0, 1.5],
            mass: 1e-7,
            active: 1,
            carriers: 2,
            ..Default::default()
        };
        s
    }

    /// The JSON form of every message is what serde_json writes for the
    /// same struct, absent fields and all; and the reused messages hold
    /// nothing of the one before.
    #[test]
    fn every_message_is_written_in_json_as_serde_json_writes_it() {
        let (mut enc, mut s) = (Encoder::default(), world_state());
        for n in [3u32, 2] {
            s.n_robots = n;
            let w = enc.world(&s);
            same(w);
            assert_eq!(
                (w.robots.len(), w.digest.as_str(), w.attractors[1].carriers),
                (n as usize, "0000000000000abc", 2)
            );
        }
        let mut c = Command::IDLE;
        (c.step, c.robot, c.velocity, c.state, c.target, c.radio) = (4, 2, [0.5, -0.25], 3, 6, 1);
        for stamp in [0, 11] {
            c.t_published = stamp;
            let m = enc.command(&c);
            same(m);
            assert_eq!(m.latency.as_ref().map(|l| l.published), (stamp != 0).then_some(stamp));
        }
        let mut r =
            RadioMsg { step: 9, sender: 1, position: [2.0, 3.0], goal: [4.0, 5.0], has_goal: 1, ..Default::default() };
        for (read, fates) in [(Some(10), [&[0u32, 2][..], &[3], &[]]), (None, [&[][..], &[], &[4]])] {
            let m = enc.radio(&r, read, fates);
            same(m);
            assert_eq!((m.read_step, &m.delivered[..], m.goal.is_some()), (read, fates[0], r.has_goal == 1));
            r.has_goal = 0;
        }
    }

    proptest::proptest! {
        /// Any value of every field is written as serde_json writes it.
        #[test]
        fn any_values_are_written_as_serde_json_writes_them(
            f in proptest::array::uniform6(-100.0f32..100.0),
            k in proptest::prelude::any::<u32>(),
            flag in proptest::prelude::any::<bool>(),
        ) {
            let robot = Robot { id: k, x: f[0], y: f[1], heading: f[2], state: "acquire".into(), failed: flag, attached: -1 };
            let attractor = Attractor { id: 0, x: f[3], y: f[4], mass: f[5], active: !flag, carriers: k % 3 };
            let digest = "00ff00ff00ff00ff".into();
            same(&World { step: k, digest, completed: flag, removed: k % 7, grazed: k, grazable: k / 2, robots: vec![robot], attractors: vec![attractor] });
            let latency = flag.then_some(CommandLatency { published: k.into(), received: 2, computed: u64::MAX, sent: 0 });
            same(&CommandMsg { step: k, robot: 4, vx: f[0], vy: f[1], state: "deliver".into(), target: -1, radio: flag, latency });
            let goal = flag.then_some(Xy { x: f[2], y: f[3] });
            same(&Radio { step: k, read_step: flag.then_some(k), sender: 1, x: f[4], y: f[5], busy: flag, goal, delivered: vec![0, 2], dropped: vec![], out_of_range: vec![k] });
        }
    }

    /// Decoded through the `FileDescriptorSet` recordings carry (not these
    /// structs), every message is exactly the JSON value of its JSON form:
    /// the descriptor's names, numbers, types and optionality are those of
    /// the messages encoded.
    #[test]
    fn the_descriptor_reads_every_message_as_its_json_form() {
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
        let decoded = |name: &str, m: &dyn Fn(&mut Vec<u8>)| {
            let mut pb = Vec::new();
            m(&mut pb);
            crate::decode::protobuf(&set, name, &pb).unwrap()
        };
        let (mut enc, mut s) = (Encoder::default(), world_state());
        for step in [0, 3] {
            s.step = step;
            let w = enc.world(&s).clone();
            assert_eq!(decoded(WORLD, &|o| protobuf(&w, o)), json_value(&w));
        }
        let mut c = Command::IDLE;
        for (step, stamp) in [(0, 0), (5, 42)] {
            (c.step, c.robot, c.velocity, c.target, c.t_published, c.t_sent) = (step, 1, [0.3, -1.0], -1, stamp, stamp);
            let m = enc.command(&c).clone();
            assert_eq!(decoded(COMMAND, &|o| protobuf(&m, o)), json_value(&m));
        }
        let mut r = RadioMsg { step: 2, sender: 0, position: [1.5, 0.0], busy: 1, ..Default::default() };
        for (read, goal, fates) in [(None, 0, [&[][..], &[], &[]]), (Some(0), 1, [&[1, 2][..], &[0], &[7]])] {
            (r.has_goal, r.goal) = (goal, [0.0, -2.5]);
            let m = enc.radio(&r, read, fates).clone();
            assert_eq!(decoded(RADIO, &|o| protobuf(&m, o)), json_value(&m));
        }
        // A world state read as a radio message: its digest (a string) is
        // where a radio message has its read step (a number).
        let mut pb = Vec::new();
        protobuf(enc.world(&s), &mut pb);
        let wrong = crate::decode::protobuf(&set, RADIO, &pb).unwrap_err().to_string();
        assert!(wrong.contains("read_step") && wrong.contains("wrong wire type"), "{wrong}");
        assert!(crate::decode::protobuf(&set, "fleet.Nothing", &pb).is_err());
    }
}
