//! What a sweep is asked to do: its options, and how its runs are carried
//! out.

use super::grid::Grid;
use super::shard::Shard;
use fleet_core::params::Params;
use serde::Serialize;
use std::path::PathBuf;

/// How the runs of a sweep are carried out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// The in-process runner, one run per core at a time.
    InProcess,
    /// A real fleet of processes per run (`fleet run --no-record`).
    Ipc,
}

/// Options of one sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub grid: Grid,
    pub params: Params,
    pub out: PathBuf,
    pub shard: Shard,
    /// With `--shard auto` under Slurm: the first task ID of the array,
    /// which a folder's first shard records (see [`Layout`]).
    pub slurm_first: Option<usize>,
    pub transport: Transport,
    /// Runs at a time.
    pub jobs: usize,
    /// With the ipc transport, run `k` of the grid is fleet `{fleet_id}-{k}`.
    pub fleet_id: String,
    /// Show progress on stderr ([`crate::progress`]: a bar on a terminal,
    /// else a line per 5 % of the runs).
    pub progress: bool,
}
