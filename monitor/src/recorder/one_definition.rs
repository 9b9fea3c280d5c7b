//! Every channel of fleet's own is one definition: its schema (the
//! protobuf descriptor recordings carry, or its JSON Schema), what the
//! recorder encodes, and what the recording reader ([`crate::typed`])
//! reads back hold the same fields, compared here channel by channel from
//! the channel list ([`super::DEFS`]), with samples that fill every field.
//!
//! What a new field touches: for `/world`, `/commands` and `/radio`, the
//! wire type it comes from (`core/src/wire.rs`) and `monitor/src/messages.rs`
//! (a line in the message's definition, which gives the struct, the
//! descriptor, the JSON form and the reader; a line in `Encoder`, which
//! fills it); `fleet replay` compares it with no change. For `/latency` and
//! `/perception`, the wire type and the record in `recorder/records.rs`
//! (which the reader reads `/latency` as), and the JSON Schema in
//! `schema.rs`: three files. This test adds nothing: it fails when the
//! three say different things.

use super::records::{self, Records, RunMessage};
use super::{DEFS, Def, Sdk, TOPICS};
use crate::messages::{self, Encoder, MESSAGES};
use crate::typed::{Typed, decode};
use fleet_core::fault::{Fault, FaultKind, Source};
use fleet_core::wire::{Command, FailReason, Perception, RadioMsg, StepLatency, WorldState};
use prost::Message;
use prost_types::FileDescriptorSet;
use prost_types::field_descriptor_proto::{Label, Type};
use serde_json::Value;
use std::collections::BTreeSet;

/// The paths of every key in `v`: `a`, `a.b`, `list[].c`.
fn keys(v: &Value, path: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(o) => {
            for (k, v) in o {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                out.insert(p.clone());
                keys(v, &p, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|v| keys(v, &format!("{path}[]"), out)),
        _ => {}
    }
}

/// The paths of every property a JSON Schema describes, as [`keys`] names them.
fn properties(s: &Value, path: &str, out: &mut BTreeSet<String>) {
    if let Some(props) = s.get("properties").and_then(Value::as_object) {
        for (k, v) in props {
            let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
            out.insert(p.clone());
            properties(v, &p, out);
        }
    }
    if let Some(items) = s.get("items") {
        properties(items, &format!("{path}[]"), out);
    }
}

/// The paths of every field of message `name` in the descriptor `set`.
fn fields(set: &FileDescriptorSet, name: &str, path: &str, out: &mut BTreeSet<String>) {
    let file = &set.file[0];
    let m = file.message_type.iter().find(|m| m.name() == name).unwrap_or_else(|| panic!("no message {name}"));
    for f in &m.field {
        let p = if path.is_empty() { f.name().to_string() } else { format!("{path}.{}", f.name()) };
        out.insert(p.clone());
        if f.r#type() == Type::Message {
            let inner = if f.label() == Label::Repeated { format!("{p}[]") } else { p };
            fields(set, f.type_name().trim_start_matches(".fleet."), &inner, out);
        }
    }
}

fn paths(values: &[Value]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    values.iter().for_each(|v| keys(v, "", &mut out));
    out
}

fn parse(bytes: &[u8]) -> Value {
    serde_json::from_slice(bytes).unwrap()
}

/// One message of each protobuf channel, every field filled (the optional
/// ones present), in protobuf and in JSON, and the struct encoded.
fn protobuf_samples(topic: &str) -> Vec<(Vec<u8>, Vec<u8>, Typed)> {
    let mut enc = Encoder::default();
    let both = |m: &dyn Fn(&mut Vec<u8>, &mut Vec<u8>)| {
        let (mut pb, mut js) = (Vec::new(), Vec::new());
        m(&mut pb, &mut js);
        (pb, js)
    };
    match topic {
        "/world" => {
            let mut s = WorldState::EMPTY;
            (s.step, s.digest, s.n_robots, s.n_attractors, s.removed, s.grazed, s.grazable) = (4, 9, 2, 1, 1, 2, 3);
            (s.robots[1].failed, s.robots[0].attached, s.attractors[0].active) = (1, 0, 1);
            let w = enc.world(&s).clone();
            let (pb, js) = both(&|pb, js| {
                messages::protobuf(&w, pb);
                messages::json(&w, js);
            });
            vec![(pb, js, Typed::World(w))]
        }
        "/commands" => {
            let mut c = Command::IDLE;
            (c.step, c.robot, c.velocity, c.target, c.radio, c.t_published, c.t_sent) = (3, 1, [0.5, 1.0], 0, 1, 7, 9);
            let m = enc.command(&c).clone();
            let (pb, js) = both(&|pb, js| {
                messages::protobuf(&m, pb);
                messages::json(&m, js);
            });
            vec![(pb, js, Typed::Command(m))]
        }
        "/radio" => {
            let r = RadioMsg {
                step: 2,
                sender: 1,
                position: [1.0, 2.0],
                goal: [3.0, 4.0],
                has_goal: 1,
                busy: 1,
                ..Default::default()
            };
            let m = enc.radio(&r, Some(3), [&[0], &[2], &[3]]).clone();
            let (pb, js) = both(&|pb, js| {
                messages::protobuf(&m, pb);
                messages::json(&m, js);
            });
            vec![(pb, js, Typed::Radio(m))]
        }
        other => panic!("{other} is a protobuf channel of fleet's with no sample here: add one"),
    }
}

/// Messages of each JSON channel that fill every field between them.
fn json_samples(topic: &str) -> Vec<Vec<u8>> {
    let mut o = Vec::new();
    match topic {
        "/run" => {
            let setup = serde_json::json!({"config": {"seed": 1}, "params": {}});
            let result = serde_json::json!({"steps": 3, "completed": true, "digest": "00"});
            let cut = Some("the arena died".to_string());
            let messages = [
                RunMessage::Setup { setup },
                RunMessage::Result {
                    result: Some(result),
                    gaps: 1,
                    complete: true,
                    recorder: "sim".into(),
                    cut_short: cut,
                },
            ];
            messages
                .iter()
                .map(|m| {
                    records::run(&mut o, m).unwrap();
                    o.clone()
                })
                .collect()
        }
        "/faults" => {
            let (source, step, robot, incarnation) = (Source::Live, 5, 1, 2);
            let all = [
                FaultKind::Kill { robot, incarnation },
                FaultKind::Failed { robot, incarnation, cause: FailReason::Hung },
                FaultKind::Restart { robot, incarnation },
                FaultKind::Rejoined { robot, incarnation },
                FaultKind::Late { robot, incarnation },
                FaultKind::DropRate { rate: 0.5 },
                FaultKind::Range { range: 9.0 },
                FaultKind::Pause,
                FaultKind::Resume,
                FaultKind::Stop,
            ]
            .map(|kind| Fault { step, source, kind });
            all.iter()
                .map(|f| {
                    records::fault(&mut o, f).unwrap();
                    o.clone()
                })
                .collect()
        }
        "/latency" => {
            let mut l = StepLatency::EMPTY;
            (l.step, l.n_robots, l.t_begin, l.t_applied) = (6, 1, 100, 900);
            let r = &mut l.robots[0];
            (r.t_published, r.t_received, r.t_computed, r.t_sent, r.t_arrived) = (100, 200, 300, 400, 500);
            Records::default().latency(&mut o, &l);
            vec![o]
        }
        "/perception" => {
            Records::default().perception(&mut o, &Perception::EMPTY);
            vec![o]
        }
        other => panic!("{other} is a JSON channel of fleet's with no sample here: add one"),
    }
}

#[test]
fn every_channel_is_one_definition() {
    let set = FileDescriptorSet::decode(crate::schema::protobuf::descriptor()).unwrap();
    let (mut protobuf, mut json, mut sdk) = (0, 0, 0);
    for (topic, def) in TOPICS.iter().copied().zip(DEFS) {
        match def {
            Def::Protobuf(name) => {
                protobuf += 1;
                let short = name.trim_start_matches("fleet.");
                assert!(MESSAGES.iter().any(|(n, _)| *n == short), "{topic}: {name} is not one of messages.rs'");
                let mut described = BTreeSet::new();
                fields(&set, short, "", &mut described);
                let mut json_schema = BTreeSet::new();
                properties(&parse(crate::schema::bulk_json_schema(name).unwrap().as_bytes()), "", &mut json_schema);
                for (pb, js, written) in protobuf_samples(topic) {
                    // The encoder's output read through the descriptor, not the struct.
                    let generic = crate::decode::protobuf(&set, name, &pb).unwrap();
                    assert_eq!(
                        paths(std::slice::from_ref(&generic)),
                        described,
                        "{topic}: the encoder and the descriptor"
                    );
                    assert_eq!(paths(&[parse(&js)]), described, "{topic}: the JSON form and the descriptor");
                    assert_eq!(json_schema, described, "{topic}: the JSON Schema and the descriptor");
                    assert_eq!(generic, parse(&js), "{topic}: protobuf and JSON hold the same values");
                    // The reader reads back every field written, from either encoding.
                    assert_eq!(decode(topic, "protobuf", &pb).unwrap(), written, "{topic}: the reader (protobuf)");
                    assert_eq!(decode(topic, "json", &js).unwrap(), written, "{topic}: the reader (JSON)");
                }
            }
            Def::Json(schema) => {
                json += 1;
                let mut described = BTreeSet::new();
                properties(&parse(schema.text.as_bytes()), "", &mut described);
                let samples = json_samples(topic);
                let values: Vec<Value> = samples.iter().map(|s| parse(s)).collect();
                // `/run`'s setup and result are described where they are defined (the setup, `fleet sim --json`).
                let open = |p: &String| topic == "/run" && (p.starts_with("setup.") || p.starts_with("result."));
                let written: BTreeSet<String> = paths(&values).into_iter().filter(|p| !open(p)).collect();
                let described: BTreeSet<String> = described.into_iter().filter(|p| !open(p)).collect();
                assert_eq!(written, described, "{topic}: what the recorder writes and its JSON Schema");
                for (bytes, value) in samples.iter().zip(&values) {
                    // The reader's type reads every field back, written again the same.
                    let again = match decode(topic, "json", bytes).unwrap() {
                        Typed::Run(m) => serde_json::to_value(m).unwrap(),
                        Typed::Fault(f) => serde_json::to_value(f).unwrap(),
                        Typed::Latency(l) => {
                            let mut o = Vec::new();
                            crate::json::encode(&mut o, &l);
                            parse(&o)
                        }
                        // Copied as it is (`fleet replay --perception`'s splice), never read as a type.
                        Typed::Other if topic == "/perception" => value.clone(),
                        other => panic!("{topic} read as {other:?}"),
                    };
                    assert_eq!(&again, value, "{topic}: the reader");
                }
            }
            Def::Foxglove(Sdk::SceneUpdate | Sdk::Log) => sdk += 1,
        }
    }
    assert_eq!((protobuf, json, sdk), (3, 4, 4), "every channel is checked");
}

/// The test can fail: a descriptor that says one field more than the
/// messages, or a JSON Schema that misses one, is told apart.
#[test]
fn a_field_said_in_one_place_only_is_found() {
    let set = FileDescriptorSet::decode(crate::schema::protobuf::descriptor()).unwrap();
    let mut described = BTreeSet::new();
    fields(&set, "Radio", "", &mut described);
    let (pb, _, _) = protobuf_samples("/radio").remove(0);
    let mut more = set.clone();
    let radio = more.file[0].message_type.iter_mut().find(|m| m.name() == "Radio").unwrap();
    let mut extra = radio.field[0].clone();
    (extra.name, extra.number) = (Some("power".into()), Some(99));
    radio.field.push(extra);
    let generic = crate::decode::protobuf(&more, "fleet.Radio", &pb).unwrap();
    let mut widened = BTreeSet::new();
    fields(&more, "Radio", "", &mut widened);
    assert_ne!(widened, described);
    assert!(paths(&[generic]).contains("power"), "an absent scalar reads as its default");
    let mut schema = BTreeSet::new();
    let text = super::super::schema::LATENCY.text.replace("\"compute_us\"", "\"compute_ms\"");
    properties(&parse(text.as_bytes()), "", &mut schema);
    assert_ne!(schema, paths(&[parse(&json_samples("/latency")[0])]));
}
