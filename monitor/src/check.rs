//! Reading a recording back: `fleet verify` (structure, the CRCs of every
//! chunk, of the data section and of the summary, every chunk's decompressed
//! size, the chunk indexes, schemas, per-channel counts) and `fleet inspect`
//! (channels, counts, duration, the run's configuration, how it ended and
//! its result).
//!
//! The file is opened as [`crate::read::open`] does (a regular file that
//! starts with the MCAP magic) and read as a stream, record by record, with
//! the `mcap` crate's [`LinearReader`], a bounded piece at a time: each
//! chunk's CRC is checked over its decompressed records before any of them
//! is decoded, and the summary's CRC at the footer; then the summary (read
//! from the footer back) has its chunk indexes held against the chunks'
//! headers, and a second pass checks the data section's CRC. In that order,
//! what is wrong in a chunk is named by chunk, though the data section's CRC
//! covers the chunks too.
//!
//! A file without its closing magic that ends before its data end (its
//! recorder was killed: it ends at a chunk, or inside one) is checked up to
//! its last whole chunk, and its report says where it ends
//! ([`Ending::Died`]); one that ends later is refused as truncated.

use crate::decode::Decoder;
pub use crate::read::VerifyError;
use crate::read::{MAX_RECORD_BYTES, Opened};
use crate::typed::{RunMessage, Typed};
use fleet_core::text::count;
use mcap::McapError;
use mcap::records::{ChunkHeader, Record, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

/// An MCAP record's opcode (1 byte) and body length (8 bytes), before its body.
const RECORD_PREFIX: usize = 1 + 8;
/// The most a chunk may hold decompressed, and so the longest record in one.
const MAX_CHUNK_BYTES: u64 = MAX_RECORD_BYTES;
/// The most the verifier asks of a file at once.
const READ_PIECE: usize = 1 << 20;
/// The offset of the summary CRC in the footer's body (after the summary's
/// start and the summary offsets' start).
const FOOTER_CRC_AT: usize = 8 + 8;

/// One channel of a verified recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelReport {
    pub topic: String,
    /// The schema's name (its message type).
    pub schema: String,
    /// The messages' encoding (`json`, `protobuf`).
    pub encoding: String,
    /// The schema's encoding (`jsonschema`, `protobuf`).
    pub schema_encoding: String,
    pub messages: u64,
}

/// The CRCs that held in a verified recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Crcs {
    /// Chunks checked, each over its decompressed records (a chunk without
    /// a CRC is refused).
    pub chunks: u32,
    /// The data section's and the summary's: false where the file carries
    /// none (a CRC of 0).
    pub data_section: bool,
    pub summary: bool,
}

/// What `fleet verify` found in a good recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub path: String,
    pub bytes: u64,
    /// The file was closed (data end, summary, footer, closing magic); if
    /// not (its recorder was killed), what is reported is what it holds up
    /// to `read_bytes`, the end of its last whole chunk.
    pub closed: bool,
    pub read_bytes: u64,
    pub messages: u64,
    pub chunks: u32,
    pub crcs: Crcs,
    /// Simulation time of the first and last message, in seconds.
    pub start_s: f64,
    pub end_s: f64,
    pub channels: Vec<ChannelReport>,
    /// The run's setup and result, from the `/run` channel.
    pub setup: Option<Value>,
    pub result: Option<Value>,
    /// How the run ended, from the `/run` channel's result record (none if
    /// it has none).
    pub ended: Option<Ending>,
}

/// How a recorded run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "how", rename_all = "snake_case")]
pub enum Ending {
    /// The run's end is recorded: it completed its task, ran out of steps,
    /// or was stopped (Ctrl-C, SIGTERM) after `steps` steps.
    Completed {
        steps: u64,
    },
    TimedOut {
        steps: u64,
    },
    Stopped {
        steps: u64,
    },
    /// The recorder stopped before the run's end, for the reason it gives
    /// (a clause: "the arena died"), after the last step it recorded (none
    /// if it recorded no world state).
    CutShort {
        why: Option<String>,
        step: Option<u64>,
    },
    /// The recorder died before it closed the file (a killed monitor): the
    /// file ends at its last whole chunk, whose last world state is of
    /// `step` (none if it holds none).
    Died {
        step: Option<u64>,
    },
}

impl Ending {
    /// Read from the `/run` channel's result record: `complete` says the
    /// run's end is recorded, `result` holds the outcome and the steps,
    /// `cut_short` the recorder's reason.
    fn of(result: Option<&Value>, complete: bool, cut_short: Option<&str>) -> Ending {
        let result = result.filter(|r| !r.is_null());
        let flag = |key: &str| result.and_then(|r| r.get(key)).and_then(Value::as_bool) == Some(true);
        let steps = result.and_then(|r| r.get("steps")).and_then(Value::as_u64);
        match (complete, steps) {
            (true, Some(steps)) if flag("completed") => Ending::Completed { steps },
            (true, Some(steps)) if flag("timed_out") => Ending::TimedOut { steps },
            (true, Some(steps)) => Ending::Stopped { steps },
            _ => Ending::CutShort { why: cut_short.map(str::to_string), step: steps },
        }
    }

    /// One line: how the run ended.
    pub fn describe(&self) -> String {
        match self {
            Ending::Completed { steps } => format!("completed after {steps} steps"),
            Ending::TimedOut { steps } => format!("timed out after {steps} steps"),
            Ending::Stopped { steps } => {
                format!("stopped at step {steps} (Ctrl-C, SIGTERM or the live view's stop), before its end")
            }
            Ending::CutShort { why, step } => {
                let why = why.as_deref().unwrap_or("the recorder stopped before the run's end (it gives no reason)");
                match step {
                    Some(step) => format!("{why} after step {step} (the recording stops there)"),
                    None => format!("{why}, before the first step (the recording holds none)"),
                }
            }
            Ending::Died { step } => {
                let what = "the monitor died before closing the file, which is read up to its last whole chunk";
                match step {
                    Some(step) => format!("ends at step {step}: {what}"),
                    None => format!("ends before its first step: {what}"),
                }
            }
        }
    }
}

/// Why a [`drive`] stopped early: the reader's error, with the offset of the
/// record it was reading, or what the caller found wrong.
enum Halt {
    Mcap { error: McapError, at: usize },
    Found(String),
    Io(std::io::Error),
}

/// Run `reader` over `input`, fed as it asks, a bounded piece at a time,
/// and hand every record it yields to `on_record` with its opcode, its
/// offset and its body; the records lie one after the other from offset
/// `first`. Returns where the last one ends.
fn drive(
    reader: &mut LinearReader,
    input: &mut impl Read,
    first: usize,
    mut on_record: impl FnMut(u8, usize, &[u8]) -> Result<(), String>,
) -> Result<usize, Halt> {
    let mut at = first;
    while let Some(event) = reader.next_event() {
        match event {
            Err(error) => return Err(Halt::Mcap { error, at }),
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // Never more at once than a piece: a corrupt length may ask for anything.
                let buf = reader.insert(need.clamp(1, READ_PIECE));
                let n = input.read(buf).map_err(Halt::Io)?;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                on_record(opcode, at, data).map_err(Halt::Found)?;
                at += RECORD_PREFIX + data.len();
            }
        }
    }
    Ok(at)
}

/// The little-endian `u32` at `at` in `body`, 0 if `body` is too short.
fn le_u32(body: &[u8], at: usize) -> u32 {
    body.get(at..at + 4).map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// What the records of the data section say, gathered as they are read.
#[derive(Default)]
struct Contents {
    /// The topic, message encoding and schema id of every channel declared so far.
    topics: BTreeMap<u16, (String, String, u16)>,
    /// Every schema declared so far: name, encoding, data.
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    decoder: Decoder,
    /// Messages per channel.
    counts: BTreeMap<u16, u64>,
    /// The first and last message's log time.
    times: Option<(u64, u64)>,
    /// The step of the last world state.
    last_world: Option<u64>,
    setup: Option<Value>,
    /// The `/run` channel's result record.
    run_result: Option<RunMessage>,
}

impl Contents {
    /// Take in one record of the data section, in a chunk or not: a schema,
    /// a channel or a message (each decoding, by its channel's encoding and
    /// schema, as a JSON value); other records say nothing here.
    fn take(&mut self, opcode: u8, body: &[u8]) -> Result<(), String> {
        if opcode != op::CHANNEL && opcode != op::MESSAGE && opcode != op::SCHEMA {
            return Ok(());
        }
        match mcap::parse_record(opcode, body).map_err(|e| format!("a record cannot be read: {e}"))? {
            Record::Schema { header, data } => {
                self.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                self.topics.insert(c.id, (c.topic, c.message_encoding, c.schema_id));
            }
            Record::Message { header, data } => {
                let id = header.channel_id;
                let (topic, encoding, schema_id) = self.topics.get(&id).ok_or_else(|| {
                    format!("a message is on channel {id}, which no channel record before it declares")
                })?;
                *self.counts.entry(id).or_default() += 1;
                let t = header.log_time;
                self.times = Some(self.times.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                let schema = self.schemas.get(schema_id).map(|(n, e, d)| (*schema_id, n.as_str(), e.as_str(), &d[..]));
                self.decoder
                    .decode(encoding, schema, &data)
                    .map_err(|e| format!("a message on {topic} cannot be read: {e}"))?;
                // fleet's `/run` and `/world` as their types ([`crate::typed`]).
                if topic != "/run" && topic != "/world" {
                    return Ok(());
                }
                match crate::typed::decode(topic, encoding, &data)? {
                    Typed::World(w) => self.last_world = Some(w.step.into()),
                    Typed::Run(RunMessage::Setup { setup }) => self.setup = Some(setup),
                    Typed::Run(run @ RunMessage::Result { .. }) => self.run_result = Some(run),
                    _ => {}
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// Check chunk `k` (counted from 1), the record `record` at byte `at` of
/// the file: that it has a CRC and a sane size, that its decompressed
/// records match the CRC (checked before any of them is decoded) and fill
/// exactly the size its header gives; then take in its records. Returns its
/// header.
fn check_chunk(k: usize, at: usize, body: &[u8], contents: &mut Contents) -> Result<ChunkHeader, String> {
    let header = match mcap::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => header,
        Ok(other) => {
            return Err(format!("chunk {k} (at byte {at}) reads as a record of opcode {:#04x}", other.opcode()));
        }
        Err(e) => return Err(format!("chunk {k} (at byte {at}) has a header that cannot be read: {e}")),
    };
    let stored = if header.compression.is_empty() { "uncompressed" } else { header.compression.as_str() };
    let size = header.uncompressed_size;
    let place = format!("chunk {k} (at byte {at}, {stored}, {size} bytes of records)");
    if header.uncompressed_crc == 0 {
        return Err(format!("{place} carries no CRC (0), so its records cannot be checked"));
    }
    if size > MAX_CHUNK_BYTES {
        return Err(format!("{place} is larger than a chunk may be ({MAX_CHUNK_BYTES} bytes)"));
    }
    if header.compression.is_empty() && size != header.compressed_size {
        return Err(format!(
            "{place} is stored uncompressed, yet its header gives {} bytes stored",
            header.compressed_size
        ));
    }
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_CHUNK_BYTES as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut prefix = [op::CHUNK; RECORD_PREFIX];
    prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut record = std::io::Cursor::new(prefix).chain(body);
    let end = drive(&mut reader, &mut record, 0, |opcode, inner, body| {
        contents.take(opcode, body).map_err(|what| format!("{place}, at byte {inner} of its records: {what}"))
    })
    .map_err(|halt| match halt {
        Halt::Found(what) => what,
        Halt::Mcap { error: McapError::BadChunkCrc { saved, calculated }, .. } => {
            format!("{place} fails its CRC: saved {saved:#010x}, computed {calculated:#010x}")
        }
        Halt::Mcap { error, .. } => format!("{place} cannot be read: {error}"),
        Halt::Io(error) => format!("{place} cannot be read: {error}"),
    })?;
    // The reader decompresses exactly `size` bytes (failing if the stream
    // holds fewer) and checks the CRC over them; the records must fill them.
    // A stream that goes on past them goes unnoticed: its records are not read.
    if end as u64 != size {
        return Err(format!("{place} holds records of {end} bytes"));
    }
    Ok(header)
}

/// Check a recording end to end: magic at both ends; every record in
/// order; every chunk's CRC over its decompressed records, and its
/// decompressed size; the summary's CRC and the data section's (where the
/// file has them); the summary's chunk indexes against the chunks' headers;
/// every message decoding by its channel's encoding and schema (JSON, or
/// protobuf through its FileDescriptorSet); and the
/// per-channel counts of the statistics equal to the messages there. A file
/// whose recorder died is checked up to its last whole chunk (see the
/// module's docs). The file is read as a stream: what is held at once is
/// a chunk and what the report gathers, never the file.
pub fn verify(path: &Path) -> Result<Report, VerifyError> {
    let mut opened = crate::read::open(path)?;
    let p = opened.path.clone();
    let corrupt = |what: String| VerifyError::Corrupt { path: p.clone(), what };
    // First every record and chunk, and the summary's CRC: what is wrong in
    // a chunk is found there, by chunk, before the data section's CRC (which
    // covers the chunks too) is checked.
    let mut walk = Walk::default();
    let read = walk.records(&mut opened);
    if !opened.ends_with_magic {
        return match read {
            // Killed before it closed the file: it ends at a chunk or in one
            // (whose length the writer had yet to fill in: u64::MAX).
            Err(Halt::Mcap { error: McapError::UnexpectedEof | McapError::RecordTooLarge { .. }, at })
                if walk.summary_start.is_none() && !walk.chunks.is_empty() =>
            {
                Ok(walk.unclosed(opened, at as u64))
            }
            Err(Halt::Found(what)) => Err(corrupt(what)),
            _ => Err(VerifyError::Truncated { path: p, what: "the closing MCAP magic is missing".into() }),
        };
    }
    read.map_err(|halt| corrupt(walk.describe(halt)))?;
    let summary = crate::read::summary(&mut opened)?
        .ok_or_else(|| VerifyError::Truncated { path: p.clone(), what: "it has no summary section".into() })?;
    let stats = summary.stats.clone().ok_or_else(|| corrupt("its summary has no statistics".into()))?;
    walk.against(&summary, &stats).map_err(corrupt)?;
    // Then the data section's CRC, over everything before the data end: what
    // it finds lies outside the chunks' records and headers (a message
    // index, the header, metadata).
    let data_crc = data_section_crc(&mut opened).map_err(|halt| corrupt(walk.describe(halt)))?;
    walk.counts(&summary, &stats).map_err(corrupt)?;

    let mut channels: Vec<ChannelReport> = summary
        .channels
        .values()
        .map(|c| ChannelReport {
            topic: c.topic.clone(),
            schema: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            encoding: c.message_encoding.clone(),
            schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
            messages: walk.contents.counts.get(&c.id).copied().unwrap_or(0),
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let contents = walk.contents;
    Ok(Report {
        path: p,
        bytes: opened.len,
        closed: true,
        read_bytes: opened.len,
        messages: stats.message_count,
        chunks: stats.chunk_count,
        crcs: Crcs { chunks: walk.chunks.len() as u32, data_section: data_crc != 0, summary: walk.summary_crc != 0 },
        start_s: stats.message_start_time as f64 / 1e9,
        end_s: stats.message_end_time as f64 / 1e9,
        channels,
        setup: contents.setup,
        result: match &contents.run_result {
            // Recorded as null when the run ended before its first step.
            Some(RunMessage::Result { result, .. }) => Some(result.clone().unwrap_or(Value::Null)),
            _ => None,
        },
        ended: match &contents.run_result {
            Some(RunMessage::Result { result, complete, cut_short, .. }) => {
                Some(Ending::of(result.as_ref(), *complete, cut_short.as_deref()))
            }
            _ => None,
        },
    })
}

/// What the first pass over a file's records found.
#[derive(Default)]
struct Walk {
    contents: Contents,
    /// Each chunk by offset: its number, its record's length and its header.
    chunks: BTreeMap<u64, (usize, u64, ChunkHeader)>,
    /// Where the summary section begins (after the data end).
    summary_start: Option<usize>,
    /// The footer's summary CRC (0: none).
    summary_crc: u32,
}

impl Walk {
    /// Read every record of the file, each chunk checked ([`check_chunk`]),
    /// the summary's CRC validated.
    fn records(&mut self, opened: &mut Opened) -> Result<usize, Halt> {
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true)
            .with_record_length_limit(opened.len.min(MAX_RECORD_BYTES) as usize);
        let file = &mut opened.file;
        drive(&mut LinearReader::new_with_options(options), file, mcap::MAGIC.len(), |opcode, at, body| {
            let len = RECORD_PREFIX + body.len();
            match opcode {
                _ if self.summary_start.is_some() => {
                    if opcode == op::FOOTER {
                        self.summary_crc = le_u32(body, FOOTER_CRC_AT);
                    }
                    Ok(())
                }
                op::CHUNK => {
                    let k = self.chunks.len() + 1;
                    let header = check_chunk(k, at, body, &mut self.contents)?;
                    self.chunks.insert(at as u64, (k, len as u64, header));
                    Ok(())
                }
                op::DATA_END => {
                    self.summary_start = Some(at + len);
                    Ok(())
                }
                _ => self
                    .contents
                    .take(opcode, body)
                    .map_err(|what| format!("the record at byte {at} (in the data section): {what}")),
            }
        })
    }

    /// The report of a file whose recorder died, read up to byte `end` (the
    /// end of its last whole record): what its chunks hold.
    fn unclosed(self, opened: Opened, end: u64) -> Report {
        let contents = self.contents;
        let mut channels: Vec<ChannelReport> = contents
            .topics
            .iter()
            .map(|(id, (topic, encoding, schema))| ChannelReport {
                topic: topic.clone(),
                schema: contents.schemas.get(schema).map(|s| s.0.clone()).unwrap_or_default(),
                schema_encoding: contents.schemas.get(schema).map(|s| s.1.clone()).unwrap_or_default(),
                encoding: encoding.clone(),
                messages: contents.counts.get(id).copied().unwrap_or(0),
            })
            .collect();
        channels.sort_by(|a, b| a.topic.cmp(&b.topic));
        let (start, end_t) = contents.times.unwrap_or((0, 0));
        Report {
            path: opened.path,
            bytes: opened.len,
            closed: false,
            read_bytes: end,
            messages: contents.counts.values().sum(),
            chunks: self.chunks.len() as u32,
            crcs: Crcs { chunks: self.chunks.len() as u32, data_section: false, summary: false },
            start_s: start as f64 / 1e9,
            end_s: end_t as f64 / 1e9,
            channels,
            setup: contents.setup,
            result: None,
            ended: Some(Ending::Died { step: contents.last_world }),
        }
    }

    fn section(&self, at: usize) -> &'static str {
        match self.summary_start {
            Some(start) if at >= start => "in the summary",
            _ => "in the data section",
        }
    }

    /// What a reading that stopped says, naming the section and the bytes.
    fn describe(&self, halt: Halt) -> String {
        match halt {
            Halt::Found(what) => what,
            Halt::Mcap { error: McapError::BadDataCrc { saved, calculated }, at } => {
                format!(
                    "its data section (bytes 0-{at}) fails its CRC: saved {saved:#010x}, computed {calculated:#010x}"
                )
            }
            Halt::Mcap { error: McapError::BadSummaryCrc { saved, calculated }, at } => {
                let from = self.summary_start.unwrap_or(0);
                format!(
                    "its summary (bytes {from}-{at}) fails its CRC: saved {saved:#010x}, computed {calculated:#010x}"
                )
            }
            Halt::Mcap { error: McapError::UnexpectedEof, at } => {
                format!("the record at byte {at} ({}) runs past the end of the file", self.section(at))
            }
            Halt::Mcap { error: McapError::RecordTooLarge { opcode, len }, at } => format!(
                "the record at byte {at} ({}, opcode {opcode:#04x}) claims {len} bytes, more than the file holds or a record may be ({MAX_RECORD_BYTES} bytes)",
                self.section(at)
            ),
            Halt::Io(error) => format!("it cannot be read: {error}"),
            Halt::Mcap { error, at } => {
                format!("the record at byte {at} ({}) cannot be read: {error}", self.section(at))
            }
        }
    }

    /// The summary (whose CRC holds, if it has one) against what was read:
    /// a schema for every channel; its chunk indexes say what each chunk's
    /// header must, down to the fields no chunk CRC covers; its count of
    /// chunks is what the file holds.
    fn against(&self, summary: &mcap::Summary, stats: &mcap::records::Statistics) -> Result<(), String> {
        for ch in summary.channels.values() {
            if !ch.schema.as_ref().is_some_and(|s| !s.name.is_empty() && !s.data.is_empty()) {
                return Err(format!("channel {} has no schema", ch.topic));
            }
        }
        for ix in &summary.chunk_indexes {
            let at = ix.chunk_start_offset;
            let Some((k, len, h)) = self.chunks.get(&at) else {
                return Err(format!("its summary indexes a chunk at byte {at}, where there is none"));
            };
            let fields = [
                ("record length", len.to_string(), ix.chunk_length.to_string()),
                ("compression", h.compression.clone(), ix.compression.clone()),
                ("stored size", h.compressed_size.to_string(), ix.compressed_size.to_string()),
                ("decompressed size", h.uncompressed_size.to_string(), ix.uncompressed_size.to_string()),
                ("first message time", h.message_start_time.to_string(), ix.message_start_time.to_string()),
                ("last message time", h.message_end_time.to_string(), ix.message_end_time.to_string()),
            ];
            if let Some((field, header, index)) = fields.iter().find(|(_, header, index)| header != index) {
                return Err(format!(
                    "chunk {k} (at byte {at}): its header and its index in the summary disagree on its {field}: {header} and {index}"
                ));
            }
        }
        if summary.chunk_indexes.len() != self.chunks.len() || stats.chunk_count as usize != self.chunks.len() {
            return Err(format!(
                "it holds {} chunks, its summary indexes {} and counts {}",
                self.chunks.len(),
                summary.chunk_indexes.len(),
                stats.chunk_count
            ));
        }
        Ok(())
    }

    /// The statistics' count of each channel's messages is what the file holds.
    fn counts(&self, summary: &mcap::Summary, stats: &mcap::records::Statistics) -> Result<(), String> {
        for (id, &n) in &stats.channel_message_counts {
            let found = self.contents.counts.get(id).copied().unwrap_or(0);
            if found != n {
                let topic = summary.channels.get(id).map_or("?".to_string(), |c| c.topic.clone());
                return Err(format!("channel {topic}: the statistics count {n} messages, the file holds {found}"));
            }
        }
        Ok(())
    }
}

/// Validate the data section's CRC (a second pass over the file); returns
/// the saved CRC (0: none).
fn data_section_crc(opened: &mut Opened) -> Result<u32, Halt> {
    use std::io::Seek;
    let mut data_crc = 0;
    let options = LinearReaderOptions::default()
        .with_emit_chunks(true)
        .with_validate_data_section_crc(true)
        .with_record_length_limit(opened.len.min(MAX_RECORD_BYTES) as usize);
    opened.file.seek(std::io::SeekFrom::Start(0)).map_err(Halt::Io)?;
    let file = &mut opened.file;
    drive(&mut LinearReader::new_with_options(options), file, mcap::MAGIC.len(), |opcode, _, body| {
        if opcode == op::DATA_END {
            data_crc = le_u32(body, 0);
        }
        Ok(())
    })?;
    Ok(data_crc)
}

impl Report {
    /// What `fleet verify` prints: the counts, and what was checked.
    pub fn verdict(&self) -> String {
        if !self.closed {
            let ending = self.ended.as_ref().map_or(String::new(), Ending::describe);
            return format!(
                "{}: {ending} (byte {} of {}): {} on {} in {}; checked: every chunk's CRC and decompressed size, a schema for every channel, every message decoding by its channel's encoding and schema (no summary, statistics or data section CRC: the file was never closed)",
                self.path,
                self.read_bytes,
                self.bytes,
                count(self.messages, "message"),
                count(self.channels.len() as u64, "channel"),
                count(self.chunks as u64, "chunk"),
            );
        }
        let crc = |checked: bool, what: &str| match checked {
            true => format!("the {what}'s CRC"),
            false => format!("no {what} CRC (the file has none)"),
        };
        format!(
            "{}: ok: {} on {} in {}, {}; checked: every chunk's CRC and decompressed size, {}, {}, the chunk indexes, a schema for every channel, every message decoding by its channel's encoding and schema, every channel's count against the statistics",
            self.path,
            count(self.messages, "message"),
            count(self.channels.len() as u64, "channel"),
            count(self.chunks as u64, "chunk"),
            count(self.bytes, "byte"),
            crc(self.crcs.data_section, "data section"),
            crc(self.crcs.summary, "summary"),
        ) + &self.schemas()
    }

    /// The line naming each channel's schema and its encoding:
    /// `schemas: /commands fleet.Command (protobuf), ...`.
    fn schemas(&self) -> String {
        let each: Vec<String> =
            self.channels.iter().map(|c| format!("{} {} ({})", c.topic, c.schema, c.schema_encoding)).collect();
        format!("\nschemas: {}", each.join(", "))
    }

    /// What `fleet inspect` prints.
    pub fn inspection(&self) -> String {
        let mut s = format!(
            "{}\n{}, {} in {}, simulation time {:.1}-{:.1} s\n\nchannels:\n",
            self.path,
            count(self.bytes, "byte"),
            count(self.messages, "message"),
            count(self.chunks as u64, "chunk"),
            self.start_s,
            self.end_s
        );
        for c in &self.channels {
            let word = if c.messages == 1 { "message " } else { "messages" };
            s += &format!(
                "  {:18} {:22} {:>8} {word} ({}, schema {})\n",
                c.topic, c.schema, c.messages, c.encoding, c.schema_encoding
            );
        }
        if let Some(cfg) = self.setup.as_ref().and_then(|v| v.get("config")) {
            s += &format!("\nconfiguration: {cfg}\n");
        }
        match &self.ended {
            Some(e) => s += &format!("ended: {}\n", e.describe()),
            None => s += "ended: not recorded\n",
        }
        match &self.result {
            Some(r) => s += &format!("result: {r}"),
            None => s += "result: none recorded",
        }
        s
    }
}
