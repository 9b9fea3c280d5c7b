//! The schemas of fleet's own channels.
//!
//! The bulk channels (`/world`, `/commands`, `/radio`) are protobuf, their
//! schema a `FileDescriptorSet` ([`protobuf`]) built from the messages'
//! one definition ([`crate::messages`]); `/run`, `/faults`,
//! `/latency` and `/perception` are JSON with a JSON Schema (`jsonschema`). Both are what
//! Foxglove and other MCAP readers decode with no set-up. The JSON Schemas
//! of the bulk channels' JSON form ([`bulk_json_schema`], what recordings
//! made before the switch to protobuf hold) come from the same definition.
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

    pub use crate::messages::{Field, Kind, Rule};
    use Kind::*;
    use Rule::*;

    /// Every message: its name and its fields, as [`crate::messages`] defines them.
    pub use crate::messages::MESSAGES;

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

/// The JSON Schema of a bulk channel's JSON form (what recordings made
/// before these channels were protobuf hold), for its message `name`
/// (`fleet.WorldState`, `fleet.Command`, `fleet.Radio`; none for another),
/// from the messages' one definition: every field with its JSON type, a
/// message field as an object of its own fields, a repeated one as an
/// array. A field that may be absent is written null (or left out).
pub fn bulk_json_schema(name: &str) -> Option<String> {
    use protobuf::{Kind, MESSAGES};
    use serde_json::{Map, Value, json};
    fn object(fields: &[protobuf::Field]) -> Value {
        let mut properties = Map::new();
        for &(field, _, kind, rule) in fields {
            let one = match kind {
                Kind::U32 | Kind::I32 | Kind::U64 => json!({"type": "integer"}),
                Kind::F32 => json!({"type": "number"}),
                Kind::Bool => json!({"type": "boolean"}),
                Kind::Str => json!({"type": "string"}),
                Kind::Msg(m) => MESSAGES.iter().find(|(n, _)| *n == m).map_or(json!({}), |(_, f)| object(f)),
            };
            let value = match rule {
                protobuf::Rule::Repeated => json!({"type": "array", "items": one}),
                _ => one,
            };
            properties.insert(field.to_string(), value);
        }
        json!({"type": "object", "properties": properties})
    }
    let short = name.strip_prefix("fleet.")?;
    let (_, fields) = MESSAGES.iter().find(|(n, _)| *n == short)?;
    let mut schema = object(fields);
    schema["title"] = Value::from(name);
    Some(schema.to_string())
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
        use super::protobuf::{COMMAND, RADIO, WORLD};
        for name in [WORLD, COMMAND, RADIO] {
            let mut found = Vec::new();
            unreadable(&serde_json::from_str(&super::bulk_json_schema(name).unwrap()).unwrap(), name, &mut found);
            assert!(found.is_empty(), "{name}: {found:?}");
        }
        assert_eq!(super::bulk_json_schema("fleet.Run"), None);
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
