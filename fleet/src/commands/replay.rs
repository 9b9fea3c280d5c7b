//! `fleet replay`: a recording's run again, compared step by step.

use crate::output::{EXIT_DIFFERS, emit};
use crate::sweep::Transport;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// An MCAP recording (`fleet sim --record`, `fleet run`).
    pub file: PathBuf,
    /// in-process, or ipc: the run as a real fleet of processes (as `fleet
    /// run` starts it, recorded to a temporary file).
    #[arg(long, value_enum, default_value = "in-process")]
    pub transport: Transport,
    /// Fleet id of the replaying fleet, with `--transport ipc` [default: f<pid>].
    #[arg(long)]
    pub fleet_id: Option<String>,
    /// Derive the perception slices the recording leaves out (a recording
    /// made without --record-perception): replay it with them recorded, and,
    /// if the replay matches, write a new recording holding everything FILE
    /// does plus /perception.
    #[arg(long)]
    pub perception: bool,
    /// With --perception: the new recording [default: FILE's name with
    /// .perception.mcap, beside it]; it must not exist.
    #[arg(long, value_name = "OUT", requires = "perception")]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of the verdict.
    #[arg(long)]
    pub json: bool,
}

/// Replay the file and print the verdict.
pub fn run(args: ReplayArgs) -> Result<ExitCode> {
    if args.perception {
        let derived = crate::replay::derive_perception(&args.file, args.transport, args.fleet_id, args.out)?;
        emit(&if args.json { serde_json::to_string(&derived)? } else { derived.summary() })?;
        return Ok(ExitCode::SUCCESS);
    }
    let verdict = crate::replay::replay(&args.file, args.transport, args.fleet_id)?;
    emit(&if args.json { serde_json::to_string(&verdict)? } else { verdict.summary() })?;
    Ok(if verdict.difference.is_some() { ExitCode::from(EXIT_DIFFERS) } else { ExitCode::SUCCESS })
}
