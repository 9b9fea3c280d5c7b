//! Reading a recorded message back as a JSON value, whatever its channel's
//! encoding: `json` as it is, `protobuf` through the `FileDescriptorSet` the
//! channel's schema holds (the file's own, so a recording reads by what it
//! says it holds). The value is the one the channel's JSON shape would
//! give: the same field names, every field present (proto3 leaves out
//! zeros, empty strings and lists on the wire), a float as the shortest
//! decimal of its `f32`, a proto3 `optional` that is absent as null, and an
//! absent message field left out (`/commands`' `latency` when not
//! profiled). Recordings written before the bulk channels were protobuf
//! (all JSON) read the same way.

use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorSet};
use serde_json::{Map, Number, Value};
use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

/// Why a message cannot be read as a JSON value.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DecodeError(String);

fn fail<T>(what: impl Into<String>) -> Result<T, DecodeError> {
    Err(DecodeError(what.into()))
}

/// Decodes the messages of a file's channels, keeping each protobuf
/// schema's descriptors once read (by schema id).
#[derive(Default)]
pub struct Decoder {
    sets: BTreeMap<u16, FileDescriptorSet>,
}

impl Decoder {
    /// The message `data` of `channel` as a JSON value.
    pub fn value(&mut self, channel: &mcap::Channel<'_>, data: &[u8]) -> Result<Value, DecodeError> {
        let schema = channel.schema.as_deref();
        let schema = schema.map(|s| (s.id, s.name.as_str(), s.encoding.as_str(), &s.data[..]));
        self.decode(&channel.message_encoding, schema, data)
    }

    /// The message `data`, in `encoding`, of a channel whose schema is
    /// `schema` (id, name, encoding, data), as a JSON value.
    pub fn decode(
        &mut self,
        encoding: &str,
        schema: Option<(u16, &str, &str, &[u8])>,
        data: &[u8],
    ) -> Result<Value, DecodeError> {
        match encoding {
            "json" => serde_json::from_slice(data).or_else(|e| fail(format!("not JSON: {e}"))),
            "protobuf" => {
                let Some((id, name, schema_encoding, bytes)) = schema else {
                    return fail("a protobuf message whose channel has no schema");
                };
                if schema_encoding != "protobuf" {
                    return fail(format!("a protobuf message whose schema '{name}' is {schema_encoding}"));
                }
                let set = match self.sets.entry(id) {
                    Entry::Occupied(known) => known.into_mut(),
                    Entry::Vacant(new) => new.insert(
                        FileDescriptorSet::decode(bytes)
                            .or_else(|e| fail(format!("schema '{name}' is not a FileDescriptorSet: {e}")))?,
                    ),
                };
                protobuf(set, name, data)
            }
            other => fail(format!("message encoding '{other}' is neither json nor protobuf")),
        }
    }
}

/// The message `data` of type `name` (`package.Message`) of `set`, as a JSON value.
pub fn protobuf(set: &FileDescriptorSet, name: &str, data: &[u8]) -> Result<Value, DecodeError> {
    Reader { set }.message(name.trim_start_matches('.'), data)
}

/// One field's value on the wire.
#[derive(Clone, Copy)]
enum Wire<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    Len(&'a [u8]),
    Fixed32([u8; 4]),
}

fn varint(r: &mut &[u8]) -> Result<u64, DecodeError> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let Some((&b, rest)) = r.split_first() else { return fail("a varint runs past the message's end") };
        *r = rest;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    fail("a varint longer than 10 bytes")
}

fn take<'a>(r: &mut &'a [u8], n: usize) -> Result<&'a [u8], DecodeError> {
    if r.len() < n {
        return fail("a field runs past the message's end");
    }
    let (head, rest) = r.split_at(n);
    *r = rest;
    Ok(head)
}

fn wire<'a>(r: &mut &'a [u8], wire_type: u64) -> Result<Wire<'a>, DecodeError> {
    Ok(match wire_type {
        0 => Wire::Varint(varint(r)?),
        1 => Wire::Fixed64(take(r, 8)?.try_into().unwrap_or_default()),
        2 => {
            let n = varint(r)? as usize;
            Wire::Len(take(r, n)?)
        }
        5 => Wire::Fixed32(take(r, 4)?.try_into().unwrap_or_default()),
        other => return fail(format!("wire type {other} (groups are not read)")),
    })
}

/// An `f32` as JSON reads its shortest decimal (what the JSON writer writes).
fn float(x: f32) -> Value {
    x.to_string().parse::<f64>().ok().and_then(Number::from_f64).map_or(Value::Null, Value::Number)
}

struct Reader<'s> {
    set: &'s FileDescriptorSet,
}

impl Reader<'_> {
    fn descriptor(&self, name: &str) -> Result<&DescriptorProto, DecodeError> {
        for file in &self.set.file {
            let package = file.package();
            for m in &file.message_type {
                let full = if package.is_empty() { m.name().to_string() } else { format!("{package}.{}", m.name()) };
                if full == name {
                    return Ok(m);
                }
            }
        }
        fail(format!("the schema has no message '{name}'"))
    }

    fn message(&self, name: &str, data: &[u8]) -> Result<Value, DecodeError> {
        let d = self.descriptor(name)?;
        let mut out = Map::new();
        for f in &d.field {
            let default = match (f.label(), f.r#type()) {
                (Label::Repeated, _) => Value::Array(Vec::new()),
                _ if f.proto3_optional() => Value::Null,
                (_, Type::Message) => continue,
                (_, Type::String) => Value::String(String::new()),
                (_, Type::Bool) => Value::Bool(false),
                (_, Type::Float | Type::Double) => float(0.0),
                _ => Value::from(0),
            };
            out.insert(f.name().to_string(), default);
        }
        let mut r = data;
        while !r.is_empty() {
            let key = varint(&mut r)?;
            let w = wire(&mut r, key & 7)?;
            // A field this schema does not know is skipped, as protobuf does.
            let Some(f) = d.field.iter().find(|f| i64::from(f.number()) == (key >> 3) as i64) else { continue };
            if f.label() != Label::Repeated {
                let value = self.scalar(f, w)?;
                out.insert(f.name().to_string(), value);
                continue;
            }
            let mut elements = Vec::new();
            match w {
                Wire::Len(packed) if is_packable(f.r#type()) => {
                    let mut p = packed;
                    while !p.is_empty() {
                        let element = wire(&mut p, packed_wire_type(f.r#type()))?;
                        elements.push(self.scalar(f, element)?);
                    }
                }
                w => elements.push(self.scalar(f, w)?),
            }
            if let Some(Value::Array(list)) = out.get_mut(f.name()) {
                list.extend(elements);
            }
        }
        Ok(Value::Object(out))
    }

    fn scalar(&self, f: &FieldDescriptorProto, w: Wire<'_>) -> Result<Value, DecodeError> {
        Ok(match (f.r#type(), w) {
            (Type::Uint32, Wire::Varint(v)) => Value::from(v as u32),
            (Type::Uint64, Wire::Varint(v)) => Value::from(v),
            (Type::Int32 | Type::Enum, Wire::Varint(v)) => Value::from(v as i64 as i32),
            (Type::Int64, Wire::Varint(v)) => Value::from(v as i64),
            (Type::Sint32 | Type::Sint64, Wire::Varint(v)) => Value::from((v >> 1) as i64 ^ -((v & 1) as i64)),
            (Type::Bool, Wire::Varint(v)) => Value::Bool(v != 0),
            (Type::Float, Wire::Fixed32(b)) => float(f32::from_le_bytes(b)),
            (Type::Fixed32, Wire::Fixed32(b)) => Value::from(u32::from_le_bytes(b)),
            (Type::Sfixed32, Wire::Fixed32(b)) => Value::from(i32::from_le_bytes(b)),
            (Type::Double, Wire::Fixed64(b)) => {
                Number::from_f64(f64::from_le_bytes(b)).map_or(Value::Null, Value::Number)
            }
            (Type::Fixed64, Wire::Fixed64(b)) => Value::from(u64::from_le_bytes(b)),
            (Type::Sfixed64, Wire::Fixed64(b)) => Value::from(i64::from_le_bytes(b)),
            (Type::String, Wire::Len(s)) => match std::str::from_utf8(s) {
                Ok(s) => Value::String(s.to_string()),
                Err(_) => return fail(format!("field '{}' is not UTF-8", f.name())),
            },
            (Type::Message, Wire::Len(m)) => self.message(f.type_name().trim_start_matches('.'), m)?,
            (ty, _) => return fail(format!("field '{}' ({ty:?}) has the wrong wire type", f.name())),
        })
    }
}

/// A repeated field of this type may come packed.
fn is_packable(ty: Type) -> bool {
    !matches!(ty, Type::String | Type::Message | Type::Bytes | Type::Group)
}

/// The wire type of a packed element of this type.
fn packed_wire_type(ty: Type) -> u64 {
    match ty {
        Type::Float | Type::Fixed32 | Type::Sfixed32 => 5,
        Type::Double | Type::Fixed64 | Type::Sfixed64 => 1,
        _ => 0,
    }
}

/// The message `data` of `channel`, as a JSON value (one message; reading a
/// file, keep a [`Decoder`]).
pub fn value(channel: &mcap::Channel<'_>, data: &[u8]) -> Result<Value, DecodeError> {
    Decoder::default().value(channel, data)
}
