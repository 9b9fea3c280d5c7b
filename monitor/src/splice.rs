//! A recording written again with one channel more, taken from another
//! recording of the same run: how `fleet replay FILE --perception` puts the
//! perception slices it derived beside everything the original holds.
//!
//! The new file holds the original's metadata, its schemas and channels in
//! their order (the new channel where the recorder puts it, after
//! `/events`), and every message as it was (log and publish time, sequence
//! number, bytes); the added channel's messages come from the other file
//! just as they are there, each written before the first message of a later
//! step and before the world state of its own step (as the recorder orders
//! them).

use crate::recorder::{Compression, write_options};
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// The topic a spliced channel follows in the channel order (the
/// recorder's: `/perception` comes after `/events`).
const AFTER: &str = "/events";

/// The messages of `topic` in `path`, in file order.
fn messages_of<'a>(bytes: &'a [u8], path: &Path, topic: &str) -> Result<Vec<mcap::Message<'a>>> {
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(bytes).with_context(|| format!("cannot read {}", path.display()))? {
        let m = m.with_context(|| format!("cannot read {}", path.display()))?;
        if m.channel.topic == topic {
            out.push(m);
        }
    }
    Ok(out)
}

/// Write `out`: all of `original` plus channel `topic` of `donor`, zstd
/// compressed. Returns how many messages were added. `out` must not exist
/// (it is created new, never overwritten).
pub fn add_channel(original: &Path, donor: &Path, topic: &str, out: &Path) -> Result<u64> {
    let bytes = std::fs::read(original).with_context(|| format!("cannot read {}", original.display()))?;
    let donor_bytes = std::fs::read(donor).with_context(|| format!("cannot read {}", donor.display()))?;
    let added = messages_of(&donor_bytes, donor, topic)?;
    let summary = mcap::Summary::read(&bytes)
        .with_context(|| format!("cannot read {}", original.display()))?
        .with_context(|| format!("{} has no summary", original.display()))?;
    if summary.channels.values().any(|c| c.topic == topic) {
        bail!("{} has a channel {topic} already", original.display());
    }
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let written = write(&bytes, &summary, &added, std::io::BufWriter::new(file));
    if written.is_err() {
        let _ = std::fs::remove_file(out);
    }
    written.with_context(|| format!("cannot write {}", out.display()))
}

fn write<W: std::io::Write + std::io::Seek>(
    bytes: &[u8],
    summary: &mcap::Summary,
    added: &[mcap::Message<'_>],
    to: W,
) -> Result<u64> {
    let mut w = write_options(Compression::Zstd).create(to)?;
    for index in &summary.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(bytes, index)?)?;
    }
    // Channels in the original's order, the new one after AFTER (or last).
    let mut ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut added_id = None;
    let add = |w: &mut mcap::Writer<W>, c: &Arc<mcap::Channel<'_>>| -> Result<u16> {
        let schema = match &c.schema {
            Some(s) => w.add_schema(&s.name, &s.encoding, &s.data)?,
            None => 0,
        };
        Ok(w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?)
    };
    // Never a hash map's order into the file: by id, the order they were added in.
    let mut channels: Vec<_> = summary.channels.iter().collect();
    channels.sort_by_key(|(id, _)| **id);
    for (id, c) in channels {
        ids.insert(*id, add(&mut w, c)?);
        if c.topic == AFTER
            && let Some(m) = added.first()
        {
            added_id = Some(add(&mut w, &m.channel)?);
        }
    }
    if let (None, Some(m)) = (added_id, added.first()) {
        added_id = Some(add(&mut w, &m.channel)?);
    }
    let mut next = added.iter().peekable();
    let put = |w: &mut mcap::Writer<W>, m: &mcap::Message<'_>, channel_id: u16| {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data)
    };
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        // Before a later step's messages, and before its own step's world state.
        let world = m.channel.topic == "/world";
        while let Some(a) = next.next_if(|a| a.log_time < m.log_time || (world && a.log_time == m.log_time)) {
            put(&mut w, a, added_id.unwrap_or_default())?;
        }
        put(&mut w, &m, ids[&m.channel.id])?;
    }
    for a in next {
        put(&mut w, a, added_id.unwrap_or_default())?;
    }
    w.finish()?;
    Ok(added.len() as u64)
}
