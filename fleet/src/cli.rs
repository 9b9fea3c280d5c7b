//! The `fleet` command line: the commands and their dispatch. Each
//! command's arguments and body live in [`crate::commands`], the
//! arguments of a run in [`crate::args`].

use crate::commands;
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "fleet",
    version,
    about = "Zero-copy, multi-process runtime for teams of reactive robots (Balch & Arkin 1994)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

const SIM_EXIT: &str = "Exit status: 0 when the run completed or timed out; 3 when every robot had failed \
(killed, with no --restart) and the run ended at that step, as nothing more could happen; 1 on an error.";
const RUN_EXIT: &str = "Exit status: 0 when the run completed or timed out; 3 when every robot had failed \
(killed, crashed, hung or never started, with no --restart) and the run ended at that step, as nothing more \
could happen; 130 when stopped by Ctrl-C, SIGTERM or the live view's stop service; 1 on an error.";

const REPLAY_EXIT: &str = "Exit status: 0 when every recorded step matches; 4 when a step differs; 1 on an \
error (a missing, corrupt or truncated file, a recording without a setup, or one that cannot be replayed: \
an agent of one's own, a failure no plan made, recorded faults that disagree with the setup's).";

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a fleet: the arena and one robot-agent per robot as processes
    /// over iceoryx2 shared memory, supervised, with fault injection.
    #[command(after_help = RUN_EXIT)]
    Run(commands::run::RunCmd),
    /// Run one simulation in-process and print its result.
    #[command(after_help = SIM_EXIT)]
    Sim(commands::sim::SimArgs),
    /// Run a grid of runs (a preset such as the paper's whole study, or a
    /// grid file) in-process on all cores, one record per run, resumable.
    Sweep(commands::sweep::SweepArgs),
    /// Make the tables and figures of a sweep folder (all its shards):
    /// REPORT.md, tables/*.csv, figures/*.svg; print the summaries.
    Report(commands::report::ReportArgs),
    /// Measure: in-process robot-steps per second, a sweep's wall time,
    /// recording's cost, the machine's floor, lockstep step times, and
    /// iceoryx2 against Unix sockets; a table, or one JSON object.
    Bench(fleet_bench::BenchArgs),
    /// Check a recording: magic, records, the CRCs of every chunk, the summary and
    /// the data section, chunk sizes and indexes, schemas, counts.
    Verify(commands::verify::FileArgs),
    /// Show a recording's channels, counts, duration, configuration, how the
    /// run ended and its result.
    Inspect(commands::verify::FileArgs),
    /// Draw a recording's run from above: obstacles, attractors, home base,
    /// each robot's path (dashed while wandering), as SVG or PNG.
    Plot(commands::plot::PlotArgs),
    /// Run a recording's setup again, with the faults it recorded, and
    /// compare every step's world with the recorded one: print the first
    /// step that differs (and in what), or that all steps match.
    #[command(after_help = REPLAY_EXIT)]
    Replay(commands::replay::ReplayArgs),
    /// Process role: the arena of a fleet (started by `fleet run`).
    #[command(hide = true)]
    Arena(fleet_arena::node::ArenaArgs),
    /// Process role: one robot's agent (started by `fleet run`).
    #[command(hide = true)]
    RobotAgent(fleet_agent::node::AgentArgs),
    /// Process role: the recorder of a fleet (started by `fleet run`).
    #[command(hide = true)]
    Monitor(fleet_monitor::node::MonitorArgs),
    /// Process role: the echoing peer of `fleet bench`'s floor measurement.
    #[command(hide = true)]
    FloorPeer(fleet_bench::floor::PeerArgs),
    /// Process role: one agent of `fleet bench`'s Unix-socket fleet.
    #[command(hide = true)]
    UdsAgent(fleet_bench::uds::AgentArgs),
}

/// Parse the command line and run it.
pub fn main() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Run(args) => commands::run::run(args),
        Command::Sim(args) => commands::sim::run(args),
        Command::Sweep(args) => commands::sweep::run(args),
        Command::Report(args) => commands::report::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Verify(args) => commands::verify::run(args),
        Command::Inspect(args) => commands::inspect::run(args),
        Command::Plot(args) => commands::plot::run(args),
        Command::Replay(args) => commands::replay::run(args),
        Command::Arena(args) => Ok(fleet_arena::node::main_with(args)),
        Command::RobotAgent(args) => Ok(fleet_agent::node::main_with(args)),
        Command::Monitor(args) => Ok(fleet_monitor::node::main_with(args)),
        Command::FloorPeer(args) => {
            match args.payload {
                Some(bytes) => fleet_bench::payload::peer(&args, bytes)?,
                None => fleet_bench::floor::peer(args)?,
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::UdsAgent(args) => {
            fleet_bench::uds::agent(args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
