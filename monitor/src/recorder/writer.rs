//! The MCAP side of a recording: the file's options (chunking,
//! compression, profile), its metadata, its channels and their schemas,
//! message headers (log and publish time, sequence numbers, counts), the
//! order messages are written in, and the summary written on close.
//!
//! [`Channels`] writes messages already encoded; what they hold is
//! [`super::records`]' and [`super::scene`]'s business.

use super::trail::TRAIL_TOPICS;
use crate::schema::{FAULTS, LATENCY, PERCEPTION, RUN, SchemaDef, protobuf};
use fleet_core::config::Setup;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write the recording: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("cannot encode a message: {0}")]
    Json(#[from] serde_json::Error),
}

/// Chunk compression of a recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    Zstd,
    Lz4,
    None,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Compression, String> {
        match s {
            "zstd" => Ok(Compression::Zstd),
            "lz4" => Ok(Compression::Lz4),
            "none" => Ok(Compression::None),
            _ => Err(format!("compression '{s}' is not zstd, lz4 or none")),
        }
    }
}

impl std::fmt::Display for Compression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "none",
        })
    }
}

/// A recording's channels, in registration order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    Run = 0,
    World = 1,
    StaticScene = 2,
    SceneAttractors = 3,
    Scene = 4,
    Events = 5,
    Perception = 6,
    Commands = 7,
    Radio = 8,
    Latency = 9,
    Faults = 10,
    Tf = 11,
}

const N_TOPICS: usize = 12;

/// The channels of a recording, in registration order. The scene comes in
/// three topics: its fixed part (obstacles, home base, border), written
/// once; the attractors lying free, written when they change; and, written
/// every step, the robots, the attractors being carried or consumed (they
/// move or shrink every step) and the trail's level 0. A player that seeks shows the
/// last message of each topic, so all three stay in view wherever one seeks;
/// the trail's levels above 0 have topics of their own after these
/// ([`super::trail`]: `/scene/trail/1`, ..., as many as the run's longest
/// length needs), and so does `/tf`, the arena's frame, written once.
pub const TOPICS: [&str; N_TOPICS] = [
    "/run",
    "/world",
    "/scene/static",
    "/scene/attractors",
    "/scene",
    "/events",
    "/perception",
    "/commands",
    "/radio",
    "/latency",
    "/faults",
    "/tf",
];
/// How one channel's messages are encoded, with their schema.
#[derive(Clone, Copy)]
pub enum Def {
    /// JSON, described by a JSON Schema.
    Json(&'static SchemaDef),
    /// Protobuf: the message of this name in [`protobuf::descriptor`].
    Protobuf(&'static str),
    /// Protobuf: a message type of the Foxglove SDK (`foxglove::schemas`),
    /// with the SDK's own schema (its `FileDescriptorSet`).
    Foxglove(Sdk),
}

/// The Foxglove SDK's message types a recording holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sdk {
    /// `foxglove.SceneUpdate`: the scene topics.
    SceneUpdate,
    /// `foxglove.Log`: `/events`.
    Log,
    /// `foxglove.FrameTransform`: `/tf`.
    FrameTransform,
}

impl Sdk {
    /// The SDK's schema of this type.
    pub fn schema(self) -> &'static foxglove::Schema {
        use foxglove::Encode;
        use foxglove::schemas::{FrameTransform, Log, SceneUpdate};
        static SCHEMAS: std::sync::OnceLock<[foxglove::Schema; 3]> = std::sync::OnceLock::new();
        let [scene, log, tf] = SCHEMAS.get_or_init(|| {
            // Every message type of the SDK has a schema.
            let missing = || foxglove::Schema::new("", "", Vec::new());
            [
                SceneUpdate::get_schema().unwrap_or_else(missing),
                Log::get_schema().unwrap_or_else(missing),
                FrameTransform::get_schema().unwrap_or_else(missing),
            ]
        });
        match self {
            Sdk::SceneUpdate => scene,
            Sdk::Log => log,
            Sdk::FrameTransform => tf,
        }
    }
}

impl Def {
    /// The channel's message encoding.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Def::Json(_) => "json",
            Def::Protobuf(_) | Def::Foxglove(_) => "protobuf",
        }
    }

    /// The schema's name: its message type.
    pub fn schema_name(self) -> &'static str {
        match self {
            Def::Json(def) => def.name,
            Def::Protobuf(name) => name,
            Def::Foxglove(t) => &t.schema().name,
        }
    }

    /// The schema's encoding.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Def::Json(_) => "jsonschema",
            Def::Protobuf(_) => "protobuf",
            Def::Foxglove(t) => &t.schema().encoding,
        }
    }

    /// The schema's data: a JSON Schema's text, or a serialized `FileDescriptorSet`.
    pub fn schema_data(self) -> &'static [u8] {
        match self {
            Def::Json(def) => def.text.as_bytes(),
            Def::Protobuf(_) => protobuf::descriptor(),
            Def::Foxglove(t) => &t.schema().data,
        }
    }
}

/// The encoding and schema of each channel, in registration order: the bulk
/// channels (`/world`, `/commands`, `/radio`) in protobuf, which costs less
/// time and fewer bytes than JSON (`fleet bench --only recording` holds the
/// two against each other); the scene and `/events` as the Foxglove SDK's
/// own types, in protobuf with the SDK's schemas, which every
/// Foxglove-compatible app reads; the rest in JSON.
pub const DEFS: [Def; N_TOPICS] = [
    Def::Json(&RUN),
    Def::Protobuf(protobuf::WORLD),
    Def::Foxglove(Sdk::SceneUpdate),
    Def::Foxglove(Sdk::SceneUpdate),
    Def::Foxglove(Sdk::SceneUpdate),
    Def::Foxglove(Sdk::Log),
    Def::Json(&PERCEPTION),
    Def::Protobuf(protobuf::COMMAND),
    Def::Protobuf(protobuf::RADIO),
    Def::Json(&LATENCY),
    Def::Json(&FAULTS),
    Def::Foxglove(Sdk::FrameTransform),
];

/// The encoding and schema of the trail's level topics ([`TRAIL_TOPICS`]).
pub const TRAIL_DEF: Def = Def::Foxglove(Sdk::SceneUpdate);

/// zstd worker threads: none; the recorder compresses on its own thread
/// (the machine's cores belong to the fleet, and a worker would cost a copy
/// and a hand-off per chunk segment).
const COMPRESSION_THREADS: u32 = 0;
/// zstd level: 1, the fastest; recordings compress well anyway.
pub(super) const ZSTD_LEVEL: u32 = 1;
/// Chunk size before compression.
pub(crate) const CHUNK_SIZE: u64 = 1 << 20;

/// The MCAP options of a recording: chunked, compressed with `compression`, profile `fleet`.
pub fn write_options(compression: Compression) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(match compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        })
        .compression_level(ZSTD_LEVEL)
        .compression_threads(COMPRESSION_THREADS)
        .chunk_size(Some(CHUNK_SIZE))
        .profile("fleet")
        .library(concat!("fleet ", env!("CARGO_PKG_VERSION")))
}

/// What else sees every message as it is written, with its topic and log
/// step (the live view: [`crate::live`]). It is called on the recorder's
/// thread, once per message: it must not block.
pub trait Tap: Send {
    fn message(&mut self, topic: Topic, log_step: u32, data: &[u8]);
}

/// The step period of `setup`'s runs, in ns: through the value's shortest
/// decimal form, so that 0.1 (an f32) is 0.1 s, not 0.100000001 s.
pub fn period_ns(setup: &Setup) -> u64 {
    let period = setup.params.world.step_period.value;
    (period.to_string().parse::<f64>().unwrap_or(period as f64) * 1e9).round() as u64
}

/// A message held back until its step is closed.
struct Held {
    topic: Topic,
    log_step: u32,
    publish_step: u32,
    data: Vec<u8>,
}

/// The channels of an MCAP file being written.
///
/// Messages are written in log-time order: one whose step is later than the
/// last world state recorded waits until that step's world state comes
/// (a monitor that lags takes messages of several steps at once).
pub(super) struct Channels<W: Write + Seek> {
    w: mcap::Writer<W>,
    channel_ids: [u16; N_TOPICS],
    sequence: [u32; N_TOPICS],
    counts: [u64; N_TOPICS],
    /// The trail's level topics: channel, sequence and count of each.
    trails: Vec<(u16, u32, u64)>,
    period_ns: u64,
    /// The step of the last world state written.
    closed: Option<u32>,
    held: Vec<Held>,
    /// Buffers of written held messages, for reuse.
    spare: Vec<Vec<u8>>,
    tap: Option<Box<dyn Tap>>,
}

impl<W: Write + Seek> Channels<W> {
    /// Start an MCAP file for a recording of `setup`: its options, the
    /// setup as metadata, and every channel with its schema (`/perception`
    /// only if `perception`: a recording without it has no such channel),
    /// then the trail's `trail_topics` level topics.
    pub(super) fn create(
        out: W,
        compression: Compression,
        setup: &Setup,
        perception: bool,
        trail_topics: usize,
    ) -> Result<Self, RecordError> {
        let mut w = write_options(compression).create(out)?;
        // Metadata first: written later, it would close a chunk holding only
        // the schema and channel records.
        let mut meta = BTreeMap::new();
        meta.insert("setup".to_string(), serde_json::to_string(setup)?);
        w.write_metadata(&mcap::records::Metadata { name: "fleet.setup".into(), metadata: meta })?;
        let mut channel_ids = [0u16; N_TOPICS];
        for (k, def) in DEFS.iter().enumerate() {
            if k == Topic::Perception as usize && !perception {
                continue;
            }
            let schema = w.add_schema(def.schema_name(), def.schema_encoding(), def.schema_data())?;
            channel_ids[k] = w.add_channel(schema, TOPICS[k], def.message_encoding(), &BTreeMap::new())?;
        }
        let mut trails = Vec::new();
        if trail_topics > 0 {
            let def = TRAIL_DEF;
            let schema = w.add_schema(def.schema_name(), def.schema_encoding(), def.schema_data())?;
            for topic in &TRAIL_TOPICS[..trail_topics.min(TRAIL_TOPICS.len())] {
                trails.push((w.add_channel(schema, topic, def.message_encoding(), &BTreeMap::new())?, 0, 0));
            }
        }
        let period_ns = period_ns(setup);
        Ok(Channels {
            w,
            channel_ids,
            sequence: [0; N_TOPICS],
            counts: [0; N_TOPICS],
            trails,
            period_ns,
            closed: None,
            held: Vec::new(),
            spare: Vec::new(),
            tap: None,
        })
    }

    /// From now on, show `tap` every message written.
    pub(super) fn set_tap(&mut self, tap: Box<dyn Tap>) {
        self.tap = Some(tap);
    }

    /// Simulation time of `step`, in ns.
    pub(super) fn time_ns(&self, step: u32) -> u64 {
        step as u64 * self.period_ns
    }

    /// The step of the last world state written.
    pub(super) fn closed(&self) -> Option<u32> {
        self.closed
    }

    /// Close `step`: write the messages held for it and before, and from
    /// now on write those of steps up to it at once. Called as its world
    /// state comes, before that is written.
    pub(super) fn close(&mut self, step: u32) -> Result<(), RecordError> {
        self.release(Some(step))?;
        self.closed = Some(step);
        Ok(())
    }

    /// Write the message `data` now, or hold it until its step is closed
    /// (the world and scene topics are written at once: they close a step).
    pub(super) fn put(
        &mut self,
        topic: Topic,
        log_step: u32,
        publish_step: u32,
        data: &[u8],
    ) -> Result<(), RecordError> {
        if self.closed.is_none_or(|c| log_step > c)
            && !matches!(topic, Topic::World | Topic::Scene | Topic::StaticScene | Topic::SceneAttractors | Topic::Tf)
        {
            let mut held = self.spare.pop().unwrap_or_default();
            held.clear();
            held.extend_from_slice(data);
            self.held.push(Held { topic, log_step, publish_step, data: held });
            return Ok(());
        }
        let header = self.header(topic, log_step, publish_step);
        self.w.write_to_known_channel(&header, data)?;
        if let Some(tap) = &mut self.tap {
            tap.message(topic, log_step, data);
        }
        Ok(())
    }

    /// Write trail level `level`'s message `data` (levels 1 and up), logged
    /// at `step`: at once, like the scene's other topics.
    pub(super) fn put_trail(&mut self, level: usize, step: u32, data: &[u8]) -> Result<(), RecordError> {
        let log_time = self.time_ns(step);
        let Some((channel_id, sequence, count)) = level.checked_sub(1).and_then(|k| self.trails.get_mut(k)) else {
            return Ok(());
        };
        *sequence = sequence.wrapping_add(1);
        *count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: *channel_id,
            sequence: *sequence,
            log_time,
            publish_time: log_time,
        };
        self.w.write_to_known_channel(&header, data)?;
        Ok(())
    }

    fn header(&mut self, topic: Topic, log_step: u32, publish_step: u32) -> mcap::records::MessageHeader {
        let ch = topic as usize;
        self.sequence[ch] = self.sequence[ch].wrapping_add(1);
        self.counts[ch] += 1;
        mcap::records::MessageHeader {
            channel_id: self.channel_ids[ch],
            sequence: self.sequence[ch],
            log_time: self.time_ns(log_step),
            publish_time: self.time_ns(publish_step),
        }
    }

    /// Write the held messages of steps up to `step` (all: `None`), in the
    /// order they came.
    pub(super) fn release(&mut self, step: Option<u32>) -> Result<(), RecordError> {
        if self.held.is_empty() {
            return Ok(());
        }
        let held = std::mem::take(&mut self.held);
        for h in held {
            if step.is_none_or(|s| h.log_step <= s) {
                let header = self.header(h.topic, h.log_step, h.publish_step);
                self.w.write_to_known_channel(&header, &h.data)?;
                if let Some(tap) = &mut self.tap {
                    tap.message(h.topic, h.log_step, &h.data);
                }
                self.spare.push(h.data);
            } else {
                self.held.push(h);
            }
        }
        Ok(())
    }

    /// Close the current chunk and write it out.
    pub(super) fn flush(&mut self) -> Result<(), RecordError> {
        self.w.flush()?;
        Ok(())
    }

    /// Messages written so far, per topic (a held one counts once written),
    /// the trail's levels last.
    pub(super) fn counts(&self) -> Vec<(&'static str, u64)> {
        let trails = TRAIL_TOPICS.iter().copied().zip(self.trails.iter().map(|t| t.2));
        TOPICS.iter().copied().zip(self.counts).chain(trails).collect()
    }

    /// Write what is held, the summary (with statistics and indexes), and
    /// close the file.
    pub(super) fn finish(mut self) -> Result<Vec<(&'static str, u64)>, RecordError> {
        self.release(None)?;
        self.w.finish()?;
        Ok(self.counts())
    }
}
