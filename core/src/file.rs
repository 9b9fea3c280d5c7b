//! What the project's own TOML files (behaviours, worlds) share: an error
//! that names the file, line and column; reading and parsing with it; and
//! a per-process cache by path (a sweep's runs name their file by path).
//!
//! Such a file may come from anyone: [`read`] refuses one larger than
//! [`MAX_FILE_BYTES`] (or not a regular file) before reading it, and
//! [`Lines`] finds a line and column in time logarithmic in the file, so
//! that naming where each of many entries was written stays linear.

use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Where in a file a value was written: line and column, from 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At {
    pub line: usize,
    pub column: usize,
}

impl At {
    /// The line and column of byte `span.start` of `text`.
    pub fn of(text: &str, span: Range<usize>) -> At {
        let before = &text[..span.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        At { line, column }
    }
}

/// Where lines begin in one text: line and column of many spans without
/// reading the text from its start for each.
pub struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    pub fn new(text: &str) -> Lines {
        let starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        Lines { starts }
    }

    /// [`At::of`] `text` (the text these lines are of) and `span`.
    pub fn at(&self, text: &str, span: Range<usize>) -> At {
        let at = span.start.min(text.len());
        let line = self.starts.partition_point(|&s| s <= at);
        let begins = self.starts[line - 1];
        let column = text.get(begins..at).map_or(at - begins, |l| l.chars().count()) + 1;
        At { line, column }
    }
}

/// The largest behaviour or world file read: far more than any needs (a
/// world of 128 robots and 256 obstacles, commented, is some 30 kB).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// A file refused: where, and what is wrong (line and column 0: the file
/// as a whole, one that cannot be read).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct FileError {
    pub origin: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.origin, self.line, self.column, self.message)
    }
}

impl FileError {
    pub fn at(origin: &str, at: At, message: impl Into<String>) -> FileError {
        FileError { origin: origin.to_string(), line: at.line, column: at.column, message: message.into() }
    }
}

/// The text of file `path`, a regular file of at most [`MAX_FILE_BYTES`];
/// `what` names the kind of file in the error.
pub fn read(path: &Path, what: &str) -> Result<String, FileError> {
    use std::io::Read;
    let refuse = |message: String| FileError { origin: path.display().to_string(), line: 0, column: 0, message };
    let cannot = |e: std::io::Error| refuse(format!("cannot read the {what}: {e}"));
    let meta = std::fs::metadata(path).map_err(cannot)?;
    if !meta.is_file() {
        return Err(refuse(format!("the {what} is not a regular file")));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(refuse(format!(
            "the {what} holds {} bytes, more than the {MAX_FILE_BYTES} one may hold",
            meta.len()
        )));
    }
    let mut text = String::new();
    let file = std::fs::File::open(path).map_err(cannot)?;
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(cannot)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(refuse(format!("the {what} holds more than the {MAX_FILE_BYTES} bytes one may hold")));
    }
    Ok(text)
}

/// `text` parsed as TOML into `T`; `origin` names it in the error.
pub fn parse<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, FileError> {
    toml::from_str(text)
        .map_err(|e| FileError::at(origin, At::of(text, e.span().unwrap_or(0..0)), e.message().trim_end()))
}

/// Files read once per process and path.
pub struct Cache<T>(OnceLock<Mutex<BTreeMap<PathBuf, Arc<T>>>>);

impl<T> Cache<T> {
    pub const fn new() -> Cache<T> {
        Cache(OnceLock::new())
    }

    /// The file at `path`, read by `read` the first time it is asked for.
    pub fn get(&self, path: &Path, read: impl FnOnce(&Path) -> Result<T, FileError>) -> Result<Arc<T>, FileError> {
        let map = self.0.get_or_init(|| Mutex::new(BTreeMap::new()));
        if let Some(t) = map.lock().expect("no reader panics").get(path) {
            return Ok(t.clone());
        }
        let t = Arc::new(read(path)?);
        map.lock().expect("no reader panics").insert(path.to_path_buf(), t.clone());
        Ok(t)
    }
}

impl<T> Default for Cache<T> {
    fn default() -> Self {
        Cache::new()
    }
}
