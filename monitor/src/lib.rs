//! Recordings of fleet runs: MCAP files that standard tools open.
//!
//! This crate owns the recording format: the channels and their JSON
//! Schemas ([`schema`]), the writer over any `Write + Seek`
//! ([`recorder::Recorder`]), and reading a recording back to verify and
//! inspect it ([`check`]). It owns no transport: `fleet sim --record` feeds
//! the recorder from the in-process runner.

pub mod check;
pub mod recorder;
pub mod recording;
pub mod schema;
