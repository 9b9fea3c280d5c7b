//! The schemas of every channel a recording holds.
//!
//! The bulk channels (`/world`, `/commands`, `/radio`) are protobuf, their
//! schema a `FileDescriptorSet` ([`protobuf`]); the others are JSON with a
//! JSON Schema (`jsonschema`). Both are what Foxglove and other MCAP
//! readers decode with no set-up. The JSON Schemas of the bulk channels
//! ([`WORLD`], [`COMMAND`], [`RADIO`]) describe the same fields as their
//! JSON shapes: what recordings made before the switch to protobuf hold,
//! and what [`crate::decode`] reads any of them as. The world is also published as
//! `foxglove.SceneUpdate` and events as `foxglove.Log`: Foxglove recognises
//! those names and shows them in its 3D and Log panels. Their schemas here
//! describe the subset of each well-known message that fleet writes, with the
//! field names and types of the well-known definitions.

/// Name and schema text of one channel's message type.
pub struct SchemaDef {
    pub name: &'static str,
    pub text: &'static str,
}

/// `foxglove.SceneUpdate`: entities with spheres, cylinders, lines and texts.
pub const SCENE_UPDATE: SchemaDef = SchemaDef {
    name: "foxglove.SceneUpdate",
    text: r##"{
  "title": "foxglove.SceneUpdate",
  "description": "An update to the entities displayed in a 3D scene",
  "$comment": "The subset of the well-known foxglove.SceneUpdate that fleet writes",
  "type": "object",
  "$defs": {
    "time": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "vector3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
    "point3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
    "quaternion": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}},
    "pose": {"type": "object", "properties": {"position": {"$ref": "#/$defs/vector3"}, "orientation": {"$ref": "#/$defs/quaternion"}}},
    "color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}},
    "sphere": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "size": {"$ref": "#/$defs/vector3"}, "color": {"$ref": "#/$defs/color"}}},
    "cylinder": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "size": {"$ref": "#/$defs/vector3"}, "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}, "color": {"$ref": "#/$defs/color"}}},
    "line": {"type": "object", "properties": {
      "type": {"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"},
      "pose": {"$ref": "#/$defs/pose"}, "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"},
      "points": {"type": "array", "items": {"$ref": "#/$defs/point3"}},
      "color": {"$ref": "#/$defs/color"}, "colors": {"type": "array", "items": {"$ref": "#/$defs/color"}},
      "indices": {"type": "array", "items": {"type": "integer"}}}},
    "text": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "billboard": {"type": "boolean"}, "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "color": {"$ref": "#/$defs/color"}, "text": {"type": "string"}}},
    "entity": {"type": "object", "properties": {
      "timestamp": {"$ref": "#/$defs/time"}, "frame_id": {"type": "string"}, "id": {"type": "string"},
      "lifetime": {"$ref": "#/$defs/time"}, "frame_locked": {"type": "boolean"},
      "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
      "arrows": {"type": "array"}, "cubes": {"type": "array"},
      "spheres": {"type": "array", "items": {"$ref": "#/$defs/sphere"}},
      "cylinders": {"type": "array", "items": {"$ref": "#/$defs/cylinder"}},
      "lines": {"type": "array", "items": {"$ref": "#/$defs/line"}},
      "triangles": {"type": "array"},
      "texts": {"type": "array", "items": {"$ref": "#/$defs/text"}},
      "models": {"type": "array"}}}
  },
  "properties": {
    "deletions": {"type": "array", "items": {"type": "object", "properties": {"timestamp": {"$ref": "#/$defs/time"}, "type": {"type": "integer"}, "id": {"type": "string"}}}},
    "entities": {"type": "array", "items": {"$ref": "#/$defs/entity"}}
  }
}"##,
};

/// `foxglove.Log`: one line of the Log panel.
pub const LOG: SchemaDef = SchemaDef {
    name: "foxglove.Log",
    text: r##"{
  "title": "foxglove.Log",
  "description": "A log message",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
    "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
    "message": {"type": "string"},
    "name": {"type": "string"},
    "file": {"type": "string"},
    "line": {"type": "integer", "minimum": 0}
  }
}"##,
};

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
    "read_step": {"type": ["integer", "null"], "description": "the step it was read in; null if the run ended first"},
    "sender": {"type": "integer"},
    "x": {"type": "number"}, "y": {"type": "number"},
    "busy": {"type": "boolean"}, "goal": {"type": ["object", "null"], "properties": {"x": {"type": "number"}, "y": {"type": "number"}}},
    "delivered": {"type": "array", "items": {"type": "integer"}},
    "dropped": {"type": "array", "items": {"type": "integer"}},
    "out_of_range": {"type": "array", "items": {"type": "integer"}}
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
    "setup": {"type": "object"},
    "result": {"type": "object"},
    "gaps": {"type": "integer", "description": "messages the recorder found missing"},
    "complete": {"type": "boolean", "description": "the run's end was recorded"},
    "recorder": {"type": "string", "description": "monitor (multi-process) or sim (in-process)"},
    "cut_short": {"type": ["string", "null"], "description": "why the recorder stopped before the run's end"}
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
