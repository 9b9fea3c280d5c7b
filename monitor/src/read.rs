//! Opening a recording to read it, and reading it as a stream: what every
//! reader of a recording (`fleet verify`, `inspect`, `plot`, `replay`, the
//! splice of `replay --perception`) goes through, so that none of them
//! trusts a file further than this.
//!
//! [`open`] refuses what is not a regular file (a FIFO, a device such as
//! `/dev/zero`, a directory) before reading a byte, and a file that does not
//! start with the MCAP magic after reading eight; it never blocks (a FIFO is
//! opened without waiting for a writer). [`Messages`] then reads the file
//! front to back through the `mcap` crate's sans-io reader, a bounded piece
//! at a time: a chunk is read whole and its CRC checked before any message
//! in it is handed out, so nothing of a chunk cut short is, and no record
//! longer than [`MAX_RECORD_BYTES`] is taken in. [`summary`] reads the
//! summary section from the footer back, without the data before it.
//!
//! A recording whose recorder was killed ends at a chunk or inside one (whose
//! length the writer had yet to fill in), with no data end, summary or
//! closing magic: a reader told where its last whole chunk ends reads it
//! that far and stops there without an error.

use crate::recorder::CHUNK_SIZE;
use mcap::McapError;
use mcap::sans_io::LinearReaderOptions;
use mcap::sans_io::message_reader::{MessageReadEvent, MessageReader};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Why a recording failed verification.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("cannot read {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path} is not an MCAP file: {what}")]
    NotMcap { path: String, what: &'static str },
    #[error("{path} is not a regular file but {kind}: a recording is read from a file")]
    NotAFile { path: String, kind: &'static str },
    #[error("{path} is truncated or was not closed: {what}")]
    Truncated { path: String, what: String },
    #[error("{path} is corrupt: {what}")]
    Corrupt { path: String, what: String },
}

/// The longest record a reader takes in, and so the most a chunk may hold
/// decompressed: far more than the recorder's chunks (closed once past
/// `CHUNK_SIZE`, by at most one message), and a bound on what a flipped bit
/// or a hostile length makes a reader allocate.
pub const MAX_RECORD_BYTES: u64 = 64 * CHUNK_SIZE;
/// The most a reader asks of the file at once.
const READ_PIECE: usize = 1 << 20;

/// A recording opened for reading: a regular file that starts with the
/// MCAP magic.
pub struct Opened {
    pub file: File,
    /// The path, as errors name it.
    pub path: String,
    pub len: u64,
    /// It ends with the MCAP magic (a file whose recorder was killed does not).
    pub ends_with_magic: bool,
}

/// What a file that is not a regular one is.
fn kind(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Open `path` to read a recording: a regular file (checked on the opened
/// file, which a FIFO's open does not wait for) that starts with the MCAP
/// magic.
pub fn open(path: &Path) -> Result<Opened, VerifyError> {
    use std::os::unix::fs::OpenOptionsExt;
    let p = path.display().to_string();
    let io = |error| VerifyError::Io { path: p.clone(), error };
    let mut file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(VerifyError::NotAFile { path: p, kind: kind(meta.file_type()) });
    }
    let len = meta.len();
    let mut magic = [0u8; 8];
    let starts = len >= magic.len() as u64 && file.read_exact(&mut magic).is_ok() && magic == *mcap::MAGIC;
    if !starts {
        return Err(VerifyError::NotMcap { path: p, what: "the MCAP magic is missing at its start" });
    }
    let mut ends_with_magic = false;
    if len >= 2 * magic.len() as u64 {
        file.seek(SeekFrom::End(-(magic.len() as i64))).map_err(io)?;
        file.read_exact(&mut magic).map_err(io)?;
        ends_with_magic = magic == *mcap::MAGIC;
    }
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    Ok(Opened { file, path: p, len, ends_with_magic })
}

/// The messages of a recording in file order, read as a stream (see the
/// module's docs). With `until` (a file whose recorder died: the end of its
/// last whole chunk, as [`crate::check::verify`] finds it), the file is
/// read that far, and its end there is the end of the messages.
pub struct Messages {
    reader: MessageReader,
    file: File,
    path: String,
    until: Option<u64>,
    fed: u64,
    done: bool,
}

impl Messages {
    /// The messages of `path` (opened as [`open`] does).
    pub fn of(path: &Path, until: Option<u64>) -> Result<Messages, VerifyError> {
        Ok(Messages::new(open(path)?, until))
    }

    pub fn new(opened: Opened, until: Option<u64>) -> Messages {
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES as usize);
        Messages {
            reader: MessageReader::new_with_options(options),
            file: opened.file,
            path: opened.path,
            until,
            fed: 0,
            done: false,
        }
    }
}

impl Iterator for Messages {
    type Item = Result<mcap::Message<'static>, VerifyError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let corrupt = |path: &str, what: String| VerifyError::Corrupt { path: path.to_string(), what };
        loop {
            match self.reader.next_event() {
                None => {
                    self.done = true;
                    return None;
                }
                Some(Ok(MessageReadEvent::ReadRequest(want))) => {
                    let room = self.until.map_or(u64::MAX, |u| u.saturating_sub(self.fed));
                    let buf = self.reader.insert(want.clamp(1, READ_PIECE).min(room as usize));
                    match self.file.read(buf) {
                        Ok(n) => {
                            self.fed += n as u64;
                            self.reader.notify_read(n);
                        }
                        Err(error) => {
                            self.done = true;
                            return Some(Err(VerifyError::Io { path: self.path.clone(), error }));
                        }
                    }
                }
                Some(Ok(MessageReadEvent::Message(m))) => return Some(Ok(m)),
                // Read up to the end of the last whole chunk.
                Some(Err(McapError::UnexpectedEof)) if self.until.is_some() => {
                    self.done = true;
                    return None;
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(corrupt(&self.path, format!("it cannot be read: {e}"))));
                }
            }
        }
    }
}

/// The summary section of an opened recording, read from its footer back
/// (none if the footer says it has none).
pub fn summary(opened: &mut Opened) -> Result<Option<mcap::Summary>, VerifyError> {
    let (path, file) = (&opened.path, &mut opened.file);
    let io = |error| VerifyError::Io { path: path.clone(), error };
    let options =
        SummaryReaderOptions::default().with_file_size(opened.len).with_record_length_limit(MAX_RECORD_BYTES as usize);
    let mut reader = SummaryReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(SummaryReadEvent::ReadRequest(want)) => {
                let buf = reader.insert(want.clamp(1, READ_PIECE));
                let n = file.read(buf).map_err(io)?;
                reader.notify_read(n);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let at = file.seek(to).map_err(io)?;
                reader.notify_seeked(at);
            }
            Err(e) => {
                return Err(VerifyError::Corrupt {
                    path: path.clone(),
                    what: format!("its summary cannot be read: {e}"),
                });
            }
        }
    }
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    Ok(reader.finish())
}
