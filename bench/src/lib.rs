//! `fleet bench`: figures measured on this machine, printed, never asserted,
//! and the process roles of its own fleets (`fleet floor-peer`, the floor's
//! and the payloads' echoing peer: [`floor::peer`], [`payload::peer`];
//! `fleet uds-agent`, an agent of the Unix-socket fleet: [`uds::agent`]),
//! which the `fleet` binary dispatches, hidden, as it does the runtime's.
//! It builds on `fleet-runner` (the in-process `Sim`, the launcher); the
//! one thing it needs of the `fleet` crate above it, a whole sweep, comes
//! in through [`Host`].
//!
//! `in-process` runs whole simulations (the same code sweeps run) and
//! reports robot-steps per second on one core: the steps of every run times
//! its robots, over the wall time of the runs.
//!
//! `sweep` times a whole sweep preset (the paper's by default) in-process,
//! records and all, with one job and with one per core.
//!
//! `floor` measures a raw iceoryx2 round trip between two processes
//! ([`crate::floor`]); `lockstep` the step time of profiled fleets of
//! several sizes, in event and spin-then-block mode, against it; `sockets`
//! the same lockstep run over Unix domain sockets with postcard
//! ([`crate::uds`]) against iceoryx2; `payload` payloads of 64 B to
//! 4 MB over iceoryx2 and a Unix socket, and a fleet carrying depth
//! images over both ([`crate::payload`]).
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

use anyhow::Result;
use figures::SweepFigure;
use fleet_runner::output::emit;
use std::path::Path;
use std::process::ExitCode;

/// What the benchmark needs of the crate above it, handed in by the
/// command line (a crate below `fleet` cannot call it).
pub struct Host {
    /// Run the sweep preset `preset` whole, in-process, with `jobs` jobs
    /// into the fresh folder `out`: its figure (`fleet::sweep::sweep`).
    pub sweep: fn(preset: &str, jobs: usize, out: &Path) -> Result<SweepFigure>,
}

/// Measure the parts asked for and print them, as tables or one JSON object.
pub fn run(args: BenchArgs, host: &Host) -> Result<ExitCode> {
    let scratch = scratch::Scratch::take()?;
    let figures = measure::all(&args, host);
    drop(scratch);
    let figures = figures?;
    if args.json {
        emit(&serde_json::to_string_pretty(&figures)?)?;
    } else {
        emit(&table::text(&args, &figures))?;
    }
    Ok(ExitCode::SUCCESS)
}
