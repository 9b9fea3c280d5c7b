//! Recordings of fleet runs: MCAP files that standard tools open.
//!
//! This crate owns the recording format: the channels and their JSON
//! Schemas ([`schema`]), the writer over any `Write + Seek`
//! ([`recorder::Recorder`]), and reading a recording back to verify and
//! inspect it ([`check`]). [`recording::Recording`] is the step-by-step feed
//! both runners use: the monitor process ([`node`]) feeds it from the
//! fleet's iceoryx2 services, `fleet sim --record` from the in-process
//! runner.

pub mod check;
mod json;
pub mod node;
pub mod plot;
pub mod recorder;
pub mod recording;
pub mod schema;

use fleet_services::config::Setup;
use std::path::PathBuf;

/// Where `fleet run` records by default: under `runs/`, named after the
/// configuration and seed, plus 8 hex digits of a hash of the whole setup,
/// so that runs that differ in anything else (radio, faults, parameters,
/// profiles) never overwrite each other while a rerun of the same setup,
/// which gives the same run, replaces its recording.
pub fn default_path(setup: &Setup) -> PathBuf {
    let c = &setup.config;
    let words: Vec<u64> = setup.to_json().bytes().map(u64::from).collect();
    let hash = fleet_services::seed::derive(&words) as u32;
    PathBuf::from("runs")
        .join(format!("{}-{}-{}r-w{}-seed{}-run{}-{hash:08x}.mcap", c.task, c.comm, c.robots, c.work, c.seed, c.run))
}
