//! `fleet bench`: figures measured on this machine, printed, never asserted.
//!
//! `in-process` runs whole simulations (the same code sweeps run) and
//! reports robot-steps per second on one core: the steps of every run times
//! its robots, over the wall time of the runs.
//!
//! `sweep` times a whole sweep preset (the paper's by default) in-process,
//! records and all, with one job and with one per core.
//!
//! `floor` measures a raw iceoryx2 round trip between two processes
//! ([`crate::bench::floor`]); `lockstep` the step time of profiled fleets of
//! several sizes, in event and spin-then-block mode, against it; `sockets`
//! the same lockstep run over Unix domain sockets with postcard
//! ([`crate::bench::uds`]) against iceoryx2; `payload` payloads of 64 B to
//! 4 MB over iceoryx2 and a Unix socket, and a fleet carrying depth
//! images over both ([`crate::bench::payload`]).
//!
//! `recording` runs real fleets in lockstep (`fleet run`, as processes) with
//! the monitor recording and without, alternately, in the same invocation,
//! unpinned and pinned (`--pin`), and reports the step rate of each and
//! what recording costs.

pub mod args;
pub mod figures;
pub mod floor;
pub mod measure;
pub mod payload;
pub mod scratch;
pub mod table;
pub mod uds;
pub mod watcher;

pub use args::{BenchArgs, Section};

use crate::output::emit;
use anyhow::Result;
use std::process::ExitCode;

/// Measure the parts asked for and print them, as tables or one JSON object.
pub fn run(args: BenchArgs) -> Result<ExitCode> {
    let scratch = scratch::Scratch::take()?;
    let figures = measure::all(&args);
    drop(scratch);
    let figures = figures?;
    if args.json {
        emit(&serde_json::to_string_pretty(&figures)?)?;
    } else {
        emit(&table::text(&args, &figures))?;
    }
    Ok(ExitCode::SUCCESS)
}
