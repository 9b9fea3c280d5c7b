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

use crate::read::{MAX_RECORD_BYTES, Messages, Opened};
use crate::recorder::{Compression, write_options};
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::iter::Peekable;
use std::path::Path;
use std::sync::Arc;

/// The topic a spliced channel follows in the channel order (the
/// recorder's: `/perception` comes after `/events`).
const AFTER: &str = "/events";

/// The metadata record `index` points at in `opened`.
fn metadata(opened: &mut Opened, index: &mcap::records::MetadataIndex) -> Result<mcap::records::Metadata> {
    let p = &opened.path;
    if index.length > MAX_RECORD_BYTES || index.offset.saturating_add(index.length) > opened.len {
        bail!("{p}: its summary indexes a metadata record of {} bytes at byte {}", index.length, index.offset);
    }
    let mut record = vec![0; index.length as usize];
    opened.file.seek(SeekFrom::Start(index.offset)).with_context(|| format!("cannot read {p}"))?;
    opened.file.read_exact(&mut record).with_context(|| format!("cannot read {p}"))?;
    match record.split_first().map(|(&op, rest)| (op, rest.get(8..))) {
        Some((mcap::records::op::METADATA, Some(body))) => {
            match mcap::parse_record(mcap::records::op::METADATA, body) {
                Ok(mcap::records::Record::Metadata(m)) => Ok(m),
                _ => bail!("{p}: the metadata record at byte {} cannot be read", index.offset),
            }
        }
        _ => bail!("{p}: there is no metadata record at byte {}", index.offset),
    }
}

/// Write `out`: all of `original` plus channel `topic` of `donor`, zstd
/// compressed. Returns how many messages were added. `out` must not exist
/// (it is created new, never overwritten). Both files are read as streams,
/// side by side.
pub fn add_channel(original: &Path, donor: &Path, topic: &str, out: &Path) -> Result<u64> {
    let mut opened = crate::read::open(original)?;
    let summary =
        crate::read::summary(&mut opened)?.with_context(|| format!("{} has no summary", original.display()))?;
    if summary.channels.values().any(|c| c.topic == topic) {
        bail!("{} has a channel {topic} already", original.display());
    }
    let metadata = summary.metadata_indexes.iter().map(|ix| metadata(&mut opened, ix)).collect::<Result<Vec<_>>>()?;
    opened.file.seek(SeekFrom::Start(0)).with_context(|| format!("cannot read {}", original.display()))?;
    let added = Messages::of(donor, None)?.filter(|m| m.as_ref().map_or(true, |m| m.channel.topic == topic));
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let originals = Messages::new(opened, None);
    let written = write(&metadata, &summary, originals, added.peekable(), std::io::BufWriter::new(file));
    if written.is_err() {
        let _ = std::fs::remove_file(out);
    }
    written.with_context(|| format!("cannot write {}", out.display()))
}

/// One message read, or why none could be.
type Item = Result<mcap::Message<'static>, crate::check::VerifyError>;

fn write<W: std::io::Write + std::io::Seek>(
    metadata: &[mcap::records::Metadata],
    summary: &mcap::Summary,
    originals: impl Iterator<Item = Item>,
    mut next: Peekable<impl Iterator<Item = Item>>,
    to: W,
) -> Result<u64> {
    let mut w = write_options(Compression::Zstd).create(to)?;
    for m in metadata {
        w.write_metadata(m)?;
    }
    // (A donor that cannot be read says so at its first message.)
    let first_added = match next.peek() {
        Some(Ok(m)) => Some(m.channel.clone()),
        _ => None,
    };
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
            && let Some(first) = &first_added
        {
            added_id = Some(add(&mut w, first)?);
        }
    }
    if let (None, Some(first)) = (added_id, &first_added) {
        added_id = Some(add(&mut w, first)?);
    }
    let put = |w: &mut mcap::Writer<W>, m: &mcap::Message<'_>, channel_id: u16| {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data)
    };
    let mut added = 0;
    for m in originals {
        let m = m?;
        // Before a later step's messages, and before its own step's world state.
        let world = m.channel.topic == "/world";
        while let Some(a) = next
            .next_if(|a| a.as_ref().map_or(true, |a| a.log_time < m.log_time || (world && a.log_time == m.log_time)))
        {
            put(&mut w, &a?, added_id.unwrap_or_default())?;
            added += 1;
        }
        let id = *ids
            .get(&m.channel.id)
            .with_context(|| format!("a message on channel {}, which the summary does not hold", m.channel.id))?;
        put(&mut w, &m, id)?;
    }
    for a in next {
        put(&mut w, &a?, added_id.unwrap_or_default())?;
        added += 1;
    }
    w.finish()?;
    Ok(added)
}
