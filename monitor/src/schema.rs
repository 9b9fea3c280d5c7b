//! The schemas of fleet's own channels.
//!
//! The bulk channels (`/world`, `/commands`, `/radio`) are protobuf, their
//! schema a `FileDescriptorSet` ([`protobuf`]); `/run`, `/faults`,
//! `/latency` and `/perception` are JSON with a JSON Schema (`jsonschema`). Both are what
//! Foxglove and other MCAP readers decode with no set-up. The JSON Schemas
//! of the bulk channels ([`WORLD`], [`COMMAND`], [`RADIO`]) describe the
//! same fields as their JSON shapes: what recordings made before the switch
//! to protobuf hold, and what [`crate::decode`] reads any of them as.
//!
//! The scene (`foxglove.SceneUpdate`) and `/events` (`foxglove.Log`) are
//! the Foxglove SDK's own types with the SDK's schemas
//! ([`crate::recorder::Sdk`]): nothing of them is written here.
//!
//! Every JSON Schema here is self-contained, in the shape the open-source
//! Foxglove and Lichtblick apps parse: no `$ref`, every array with `items`,
//! every object with `properties`, one type per field (a value that may be
//! absent says so in its description; JSON null is read as absent).

/// Name and schema text of one channel's message type.
pub struct SchemaDef {
    pub name: &'static str,
    pub text: &'static str,
}

/// `fleet.WorldState`: every robot and attractor after a step.
pub const WORLD: SchemaDef = SchemaDef {
    name: "fleet.WorldState",
    text: r##"{
  "title": "fleet.WorldState",
  "description": "Ground truth after a step (step 0: the start)",
  "type": "object",
  "properties": {
    "step": {"type": "integer"},
    "digest": {"type": "string", "description": "trajectory digest so far, 16 hex digits"},
    "completed": {"type": "boolean"},
    "removed": {"type": "integer", "description": "attractors delivered or consumed"},
    "grazed": {"type": "integer"}, "grazable": {"type": "integer"},
    "robots": {"type": "array", "items": {"type": "object", "properties": {
      "id": {"type": "integer"}, "x": {"type": "number"}, "y": {"type": "number"},
      "heading": {"type": "number", "description": "radians"},
      "state": {"type": "string"}, "failed": {"type": "boolean"}, "attached": {"type": "integer"}}}},
    "attractors": {"type": "array", "items": {"type": "object", "properties": {
      "id": {"type": "integer"}, "x": {"type": "number"}, "y": {"type": "number"}, "mass": {"type": "number"},
      "active": {"type": "boolean"}, "carriers": {"type": "integer"}}}}
  }
}"##,
};

/// `fleet.Command`: one robot's motor command.
pub const COMMAND: SchemaDef = SchemaDef {
    name: "fleet.Command",
    text: r##"{
  "title": "fleet.Command",
  "type": "object",
  "properties": {
    "step": {"type": "integer"}, "robot": {"type": "integer"},
    "vx": {"type": "number"}, "vy": {"type": "number"},
    "state": {"type": "string"}, "target": {"type": "integer"},
    "radio": {"type": "boolean", "description": "a radio message was sent this step"},
    "latency": {"type": "object", "description": "monotonic ns, when profiling", "properties": {
      "published": {"type": "integer"}, "received": {"type": "integer"},
      "computed": {"type": "integer"}, "sent": {"type": "integer"}}}
  }
}"##,
};

/// `fleet.StepLatency`: one step's latency samples (`fleet run --latency`).
pub const LATENCY: SchemaDef = SchemaDef {
    name: "fleet.StepLatency",
    text: r##"{
  "title": "fleet.StepLatency",
  "description": "One lockstep step's latencies, in microseconds of the machine's monotonic clock",
  "type": "object",
  "properties": {
    "step": {"type": "integer"},
    "step_us": {"type": "number", "description": "from the step's first slice published to the step applied"},
    "robots": {"type": "array", "description": "the robots that answered in the step", "items": {"type": "object", "properties": {
      "robot": {"type": "integer"},
      "perception_us": {"type": "number", "description": "slice published to received by the agent"},
      "compute_us": {"type": "number", "description": "slice received to controller done"},
      "command_us": {"type": "number", "description": "command published to received by the arena"},
      "round_trip_us": {"type": "number", "description": "slice published to command received by the arena"}}}}
  }
}"##,
};

/// `fleet.Perception`: what one robot perceived in a step.
pub const PERCEPTION: SchemaDef = SchemaDef {
    name: "fleet.Perception",
    text: r##"{
  "title": "fleet.Perception",
  "description": "One robot's perception slice: what it saw, by id and count (positions are in fleet.WorldState)",
  "type": "object",
  "properties": {
    "step": {"type": "integer"}, "robot": {"type": "integer"},
    "x": {"type": "number"}, "y": {"type": "number"}, "heading": {"type": "number", "description": "radians"},
    "attached": {"type": "integer"}, "obstacles": {"type": "integer"},
    "attractors": {"type": "array", "items": {"type": "integer"}, "description": "ids of the attractors in view"},
    "robots": {"type": "array", "items": {"type": "integer"}, "description": "ids of the robots in view"},
    "sonar": {"type": "array", "items": {"type": "number"}, "description": "ranges of the 24 rays, if a sonar ring"},
    "ungrazed": {"type": "integer", "description": "ungrazed cells in the graze window"}
  }
}"##,
};

/// `fleet.Radio`: one message sent, with its fate at every receiver.
pub const RADIO: SchemaDef = SchemaDef {
    name: "fleet.Radio",
    text: r##"{
  "title": "fleet.Radio",
  "type": "object",
  "properties": {
    "step": {"type": "integer", "description": "the step it was sent in"},
    "read_step": {"type": "integer", "description": "the step it was read in; null (absent) if the run ended first"},
    "sender": {"type": "integer"},
    "x": {"type": "number"}, "y": {"type": "number"},
    "busy": {"type": "boolean"}, "goal": {"type": "object", "description": "the goal's position, if one was sent; null (absent) if not", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}},
    "delivered": {"type": "array", "items": {"type": "integer"}},
    "dropped": {"type": "array", "items": {"type": "integer"}},
    "out_of_range": {"type": "array", "items": {"type": "integer"}}
  }
}"##,
};

/// `fleet.Fault`: one fault of the run, or a change to its conditions, as
/// typed data (`fleet_core::fault::Fault` in JSON): what `fleet replay`
/// builds a run's fault plan from. `/events` tells the same in words.
pub const FAULTS: SchemaDef = SchemaDef {
    name: "fleet.Fault",
    text: r##"{
  "title": "fleet.Fault",
  "description": "A fault or a change to the run's conditions, from the step it takes effect in",
  "type": "object",
  "properties": {
    "fault": {"type": "string", "enum": ["kill", "failed", "restart", "rejoined", "late", "drop_rate", "range", "pause", "resume", "stop"]},
    "step": {"type": "integer", "description": "the step it takes effect in; a kill's: its planned step, 0 for start-up"},
    "robot": {"type": "integer", "description": "kill, failed, restart, rejoined, late: the robot"},
    "incarnation": {"type": "integer", "description": "kill, failed, restart, rejoined, late: the robot's agent (0: its first)"},
    "cause": {"type": "string", "enum": ["killed", "died", "hung", "never_started"], "description": "failed: why"},
    "rate": {"type": "number", "description": "drop_rate: the radio's drop rate from then on, 0-1"},
    "range": {"type": "number", "description": "range: the radio's range from then on, in feet"},
    "source": {"type": "string", "enum": ["planned", "live", "arena", "launcher"], "description": "who asked for it (the fault plan, the live view, the launcher's side) or found it (the arena)"}
  }
}"##,
};

/// `fleet.Run`: the run's setup (first message) and result (last).
pub const RUN: SchemaDef = SchemaDef {
    name: "fleet.Run",
    text: r##"{
  "title": "fleet.Run",
  "type": "object",
  "properties": {
    "kind": {"type": "string", "enum": ["setup", "result"]},
    "setup": {"type": "object", "description": "kind setup: the run's setup, as the recording's metadata fleet.setup holds it", "properties": {
      "config": {"type": "object", "description": "the run's configuration: task, communication, robots, work, seed, ...", "properties": {}},
      "params": {"type": "object", "description": "the parameter set (params/model.toml)", "properties": {}}}},
    "result": {"type": "object", "description": "kind result: the run's result, as fleet sim --json prints it", "properties": {
      "steps": {"type": "integer"}, "completed": {"type": "boolean"}, "digest": {"type": "string"}}},
    "gaps": {"type": "integer", "description": "messages the recorder found missing"},
    "complete": {"type": "boolean", "description": "the run's end was recorded"},
    "recorder": {"type": "string", "description": "monitor (multi-process) or sim (in-process)"},
    "cut_short": {"type": "string", "description": "why the recorder stopped before the run's end; null (absent) if it did not"}
  }
}"##,
};

/// The protobuf messages of the bulk channels (`/world`, `/commands`,
/// `/radio`): package `fleet`, proto3, as a `FileDescriptorSet` that MCAP
/// stores as each channel's schema (encoding `protobuf`, named after the
/// channel's message). The fields are those of the JSON shapes above, under
/// the same names; the messages are encoded by `recorder::proto`.
pub mod protobuf {
    use prost::Message;
    use prost_types::OneofDescriptorProto;
    use prost_types::field_descriptor_proto::{Label, Type};
    use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
    use std::sync::OnceLock;

    /// `/world`'s message.
    pub const WORLD: &str = "fleet.WorldState";
    /// `/commands`' message.
    pub const COMMAND: &str = "fleet.Command";
    /// `/radio`'s message.
    pub const RADIO: &str = "fleet.Radio";

    /// A field's type: a scalar, or a message of the package.
    #[derive(Clone, Copy)]
    enum Kind {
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
    #[derive(Clone, Copy, PartialEq)]
    enum Rule {
        One,
        Optional,
        Repeated,
    }

    use Kind::*;
    use Rule::*;

    /// A field: its name, number, type and rule.
    type Field = (&'static str, i32, Kind, Rule);

    /// Every message: its name and its fields.
    const MESSAGES: &[(&str, &[Field])] = &[
        (
            "Robot",
            &[
                ("id", 1, U32, One),
                ("x", 2, F32, One),
                ("y", 3, F32, One),
                ("heading", 4, F32, One),
                ("state", 5, Str, One),
                ("failed", 6, Bool, One),
                ("attached", 7, I32, One),
            ],
        ),
        (
            "Attractor",
            &[
                ("id", 1, U32, One),
                ("x", 2, F32, One),
                ("y", 3, F32, One),
                ("mass", 4, F32, One),
                ("active", 5, Bool, One),
                ("carriers", 6, U32, One),
            ],
        ),
        (
            "WorldState",
            &[
                ("step", 1, U32, One),
                ("digest", 2, Str, One),
                ("completed", 3, Bool, One),
                ("removed", 4, U32, One),
                ("grazed", 5, U32, One),
                ("grazable", 6, U32, One),
                ("robots", 7, Msg("Robot"), Repeated),
                ("attractors", 8, Msg("Attractor"), Repeated),
            ],
        ),
        (
            "CommandLatency",
            &[("published", 1, U64, One), ("received", 2, U64, One), ("computed", 3, U64, One), ("sent", 4, U64, One)],
        ),
        (
            "Command",
            &[
                ("step", 1, U32, One),
                ("robot", 2, U32, One),
                ("vx", 3, F32, One),
                ("vy", 4, F32, One),
                ("state", 5, Str, One),
                ("target", 6, I32, One),
                ("radio", 7, Bool, One),
                ("latency", 8, Msg("CommandLatency"), One),
            ],
        ),
        ("Xy", &[("x", 1, F32, One), ("y", 2, F32, One)]),
        (
            "Radio",
            &[
                ("step", 1, U32, One),
                ("read_step", 2, U32, Optional),
                ("sender", 3, U32, One),
                ("x", 4, F32, One),
                ("y", 5, F32, One),
                ("busy", 6, Bool, One),
                ("goal", 7, Msg("Xy"), Optional),
                ("delivered", 8, U32, Repeated),
                ("dropped", 9, U32, Repeated),
                ("out_of_range", 10, U32, Repeated),
            ],
        ),
    ];

    fn message(name: &str, fields: &[Field]) -> DescriptorProto {
        let mut oneofs = Vec::new();
        let field = fields
            .iter()
            .map(|&(field, number, kind, rule)| {
                let (ty, type_name) = match kind {
                    U32 => (Type::Uint32, None),
                    I32 => (Type::Int32, None),
                    U64 => (Type::Uint64, None),
                    F32 => (Type::Float, None),
                    Bool => (Type::Bool, None),
                    Str => (Type::String, None),
                    Msg(m) => (Type::Message, Some(format!(".fleet.{m}"))),
                };
                // proto3 `optional`: a synthetic oneof of its own, after any real one.
                let oneof_index = (rule == Optional).then(|| {
                    oneofs.push(OneofDescriptorProto { name: Some(format!("_{field}")), options: None });
                    oneofs.len() as i32 - 1
                });
                FieldDescriptorProto {
                    name: Some(field.into()),
                    number: Some(number),
                    label: Some(if rule == Repeated { Label::Repeated } else { Label::Optional } as i32),
                    r#type: Some(ty as i32),
                    type_name,
                    json_name: Some(json_name(field)),
                    oneof_index,
                    proto3_optional: (rule == Optional).then_some(true),
                    ..Default::default()
                }
            })
            .collect();
        DescriptorProto { name: Some(name.into()), field, oneof_decl: oneofs, ..Default::default() }
    }

    /// protoc's JSON name of a field: lower camel case.
    fn json_name(field: &str) -> String {
        let mut out = String::new();
        let mut upper = false;
        for c in field.chars() {
            match c {
                '_' => upper = true,
                c if upper => {
                    out.extend(c.to_uppercase());
                    upper = false;
                }
                c => out.push(c),
            }
        }
        out
    }

    /// The file `fleet.proto`, package `fleet`, holding every message.
    pub fn file() -> FileDescriptorSet {
        FileDescriptorSet {
            file: vec![FileDescriptorProto {
                name: Some("fleet.proto".into()),
                package: Some("fleet".into()),
                message_type: MESSAGES.iter().map(|(name, fields)| message(name, fields)).collect(),
                syntax: Some("proto3".into()),
                ..Default::default()
            }],
        }
    }

    /// The serialized `FileDescriptorSet`: the schema data of every bulk channel.
    pub fn descriptor() -> &'static [u8] {
        static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
        BYTES.get_or_init(|| file().encode_to_vec())
    }
}

#[cfg(test)]
mod tests {
    use crate::recorder::{DEFS, Def, TOPICS};
    use serde_json::Value;

    /// What the open-source Foxglove/Lichtblick schema parser cannot read in
    /// `s` (at `path`), or nothing.
    fn unreadable(s: &Value, path: &str, found: &mut Vec<String>) {
        let Some(o) = s.as_object() else { return };
        for key in ["$ref", "$defs", "definitions", "oneOf", "anyOf", "allOf"] {
            if o.contains_key(key) {
                found.push(format!("{path}: {key}"));
            }
        }
        match o.get("type") {
            Some(Value::String(t)) if t == "array" => match o.get("items") {
                Some(items) => unreadable(items, &format!("{path}[]"), found),
                None => found.push(format!("{path}: an array without items")),
            },
            Some(Value::String(t)) if t == "object" => match o.get("properties").and_then(Value::as_object) {
                Some(props) => {
                    for (k, v) in props {
                        unreadable(v, &format!("{path}.{k}"), found);
                    }
                }
                None => found.push(format!("{path}: an object without properties")),
            },
            Some(Value::String(_)) => {}
            Some(other) => found.push(format!("{path}: type {other} is not one type")),
            None => found.push(format!("{path}: no type")),
        }
    }

    #[test]
    fn every_json_schema_a_recording_writes_is_self_contained_with_one_type_per_field() {
        let mut json = 0;
        for (topic, def) in TOPICS.iter().zip(DEFS) {
            if let Def::Json(d) = def {
                let v: Value = serde_json::from_str(d.text).unwrap_or_else(|e| panic!("{topic}: {e}"));
                let mut found = Vec::new();
                unreadable(&v, topic, &mut found);
                assert!(found.is_empty(), "{topic} ({}): {found:?}", d.name);
                json += 1;
            }
        }
        assert_eq!(json, 4, "/run, /faults, /latency and /perception are JSON");
        // The JSON shapes of the bulk channels (what older recordings hold) too.
        for d in [&super::WORLD, &super::COMMAND, &super::RADIO] {
            let mut found = Vec::new();
            unreadable(&serde_json::from_str(d.text).unwrap(), d.name, &mut found);
            assert!(found.is_empty(), "{}: {found:?}", d.name);
        }
    }

    #[test]
    fn the_checker_finds_what_the_apps_cannot_parse() {
        let bad = serde_json::json!({"type": "object", "$defs": {}, "properties": {
            "a": {"type": "array"}, "o": {"type": "object"}, "t": {"type": ["string", "null"]},
            "r": {"$ref": "#/$defs/x"}}});
        let mut found = Vec::new();
        unreadable(&bad, "x", &mut found);
        assert_eq!(found.len(), 6, "{found:?}");
    }
}
