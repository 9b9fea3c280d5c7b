//! Recordings of fleet runs: MCAP files that standard tools open.
//!
//! This crate owns the recording format: the channels and their schemas
//! ([`schema`]: JSON Schemas, and a protobuf `FileDescriptorSet` for the
//! bulk channels), the writer over any `Write + Seek`
//! ([`recorder::Recorder`]), reading a recorded message back as a JSON
//! value whatever its encoding ([`decode`]), opening and streaming a
//! recording for every reader ([`read`]), and reading a recording back
//! to verify and inspect it ([`check`]), and the faults of recordings made
//! before they were recorded typed, from their words ([`legacy`]).
//! [`recording::Recording`] is the step-by-step feed
//! both runners use: the monitor process ([`node`]) feeds it from the
//! fleet's iceoryx2 services, `fleet sim --record` from the in-process
//! runner.

pub mod check;
pub mod decode;
mod json;
pub mod legacy;
pub mod live;
pub mod messages;
pub mod node;
mod origins;
pub mod plot;
pub mod read;
pub mod recorded;
pub mod recorder;
pub mod recording;
pub mod schema;
pub mod splice;
pub mod typed;

use std::path::{Path, PathBuf};

/// Where fleet `fleet`'s monitor writes a recording bound for `target`
/// while it runs: a hidden file of that fleet beside the target, renamed
/// onto it once closed ([`publish`]; where a recording goes is the
/// launcher's policy, `runner/src/launch/target.rs`). Two fleets bound for one target never
/// write into one file; each rename leaves a whole recording in place.
pub fn partial_path(target: &Path, fleet: &str) -> PathBuf {
    let name = target.file_name().map_or_else(|| "recording".into(), |n| n.to_string_lossy().into_owned());
    target.with_file_name(format!(".{name}.{fleet}.partial"))
}

/// Create (or empty) the partial file `path`, refusing to follow a link.
pub fn open_partial(path: &Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new().write(true).create(true).truncate(true).custom_flags(libc::O_NOFOLLOW).open(path)
}

/// Why a recording's target cannot take a recording.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    #[error("cannot record to {path}: it is not a regular file")]
    NotAFile { path: String },
    #[error("cannot record to {path}: {error}")]
    Io { path: String, error: std::io::Error },
}

/// Put the closed recording `partial` in place at `target` (an atomic
/// rename: a reader sees the old file or the new one, never half of one).
pub fn publish(partial: &Path, target: &Path) -> Result<(), TargetError> {
    if let Ok(m) = std::fs::metadata(target)
        && !m.is_file()
    {
        return Err(TargetError::NotAFile { path: target.display().to_string() });
    }
    std::fs::rename(partial, target).map_err(|error| TargetError::Io { path: target.display().to_string(), error })
}
