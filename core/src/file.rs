//! What the project's own TOML files (behaviours, worlds) share: an error
//! that names the file, line and column; reading and parsing with it; and
//! a per-process cache by path (a sweep's runs name their file by path).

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

/// The text of file `path`; `what` names the kind of file in the error.
pub fn read(path: &Path, what: &str) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|e| FileError {
        origin: path.display().to_string(),
        line: 0,
        column: 0,
        message: format!("cannot read the {what}: {e}"),
    })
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
