//! Reading a recording back: `fleet verify` (structure, CRCs, schemas,
//! per-channel counts) and `fleet inspect` (channels, counts, duration, the
//! run's configuration and result).

use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Why a recording failed verification.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("cannot read {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path} is not an MCAP file: {what}")]
    NotMcap { path: String, what: &'static str },
    #[error("{path} is truncated or was not closed: {what}")]
    Truncated { path: String, what: String },
    #[error("{path} is corrupt: {what}")]
    Corrupt { path: String, what: String },
}

/// One channel of a verified recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelReport {
    pub topic: String,
    pub schema: String,
    pub encoding: String,
    pub messages: u64,
}

/// What `fleet verify` found in a good recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub path: String,
    pub bytes: u64,
    pub messages: u64,
    pub chunks: u32,
    /// Simulation time of the first and last message, in seconds.
    pub start_s: f64,
    pub end_s: f64,
    pub channels: Vec<ChannelReport>,
    /// The run's setup and result, from the `/run` channel.
    pub setup: Option<Value>,
    pub result: Option<Value>,
}

/// Check a recording's structure end to end: magic at both ends, the
/// summary, every chunk (decompressed, CRC checked), every message decoding
/// as JSON against a declared schema, and the per-channel counts of the
/// statistics equal to the messages actually there.
pub fn verify(path: &Path) -> Result<Report, VerifyError> {
    let p = path.display().to_string();
    let buf = std::fs::read(path).map_err(|error| VerifyError::Io { path: p.clone(), error })?;
    if buf.len() < mcap::MAGIC.len() || &buf[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(VerifyError::NotMcap { path: p, what: "the MCAP magic is missing at its start" });
    }
    if &buf[buf.len() - mcap::MAGIC.len()..] != mcap::MAGIC {
        return Err(VerifyError::Truncated { path: p, what: "the closing MCAP magic is missing".into() });
    }
    let summary = mcap::Summary::read(&buf)
        .map_err(|e| VerifyError::Corrupt { path: p.clone(), what: format!("its summary cannot be read: {e}") })?
        .ok_or_else(|| VerifyError::Truncated { path: p.clone(), what: "it has no summary section".into() })?;
    let stats = summary
        .stats
        .clone()
        .ok_or_else(|| VerifyError::Corrupt { path: p.clone(), what: "its summary has no statistics".into() })?;
    for ch in summary.channels.values() {
        let ok = ch.schema.as_ref().is_some_and(|s| !s.name.is_empty() && !s.data.is_empty());
        if !ok {
            return Err(VerifyError::Corrupt { path: p.clone(), what: format!("channel {} has no schema", ch.topic) });
        }
    }
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut setup = None;
    let mut result = None;
    for m in
        mcap::MessageStream::new(&buf).map_err(|e| VerifyError::Corrupt { path: p.clone(), what: format!("{e}") })?
    {
        let m =
            m.map_err(|e| VerifyError::Corrupt { path: p.clone(), what: format!("a record cannot be read: {e}") })?;
        *counts.entry(m.channel.id).or_default() += 1;
        let value: Value = serde_json::from_slice(&m.data).map_err(|e| VerifyError::Corrupt {
            path: p.clone(),
            what: format!("a message on {} is not JSON: {e}", m.channel.topic),
        })?;
        if m.channel.topic == "/run" {
            match value.get("kind").and_then(Value::as_str) {
                Some("setup") => setup = value.get("setup").cloned(),
                Some("result") => result = value.get("result").cloned(),
                _ => {}
            }
        }
    }
    for (id, &n) in &stats.channel_message_counts {
        let found = counts.get(id).copied().unwrap_or(0);
        if found != n {
            let topic = summary.channels.get(id).map_or("?".to_string(), |c| c.topic.clone());
            return Err(VerifyError::Corrupt {
                path: p,
                what: format!("channel {topic}: the statistics count {n} messages, the file holds {found}"),
            });
        }
    }
    let mut channels: Vec<ChannelReport> = summary
        .channels
        .values()
        .map(|c| ChannelReport {
            topic: c.topic.clone(),
            schema: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            encoding: c.message_encoding.clone(),
            messages: counts.get(&c.id).copied().unwrap_or(0),
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(Report {
        path: p,
        bytes: buf.len() as u64,
        messages: stats.message_count,
        chunks: stats.chunk_count,
        start_s: stats.message_start_time as f64 / 1e9,
        end_s: stats.message_end_time as f64 / 1e9,
        channels,
        setup,
        result,
    })
}

impl Report {
    /// What `fleet verify` prints.
    pub fn verdict(&self) -> String {
        format!(
            "{}: ok: {} messages on {} channels in {} chunks, {} bytes; every channel has a schema, every chunk its CRC, every count matches",
            self.path,
            self.messages,
            self.channels.len(),
            self.chunks,
            self.bytes
        )
    }

    /// What `fleet inspect` prints.
    pub fn inspection(&self) -> String {
        let mut s = format!(
            "{}\n{} bytes, {} messages in {} chunks, simulation time {:.1}-{:.1} s\n\nchannels:\n",
            self.path, self.bytes, self.messages, self.chunks, self.start_s, self.end_s
        );
        for c in &self.channels {
            s += &format!("  {:18} {:22} {:>8} messages ({})\n", c.topic, c.schema, c.messages, c.encoding);
        }
        if let Some(cfg) = self.setup.as_ref().and_then(|v| v.get("config")) {
            s += &format!("\nconfiguration: {cfg}\n");
        }
        match &self.result {
            Some(r) => s += &format!("result: {r}"),
            None => s += "result: none recorded",
        }
        s
    }
}
