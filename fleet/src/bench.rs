//! `fleet bench`: figures measured on this machine, printed, never asserted.
//!
//! The in-process benchmark runs whole simulations (the same code sweeps
//! run) and reports robot-steps per second on one core: the steps of every
//! run times its robots, over the wall time of the runs.

use crate::cli::emit;
use crate::sim::{Setup, Sim};
use anyhow::Result;
use clap::Args;
use fleet_services::config::{CommLevel, RunConfig, Task};
use fleet_services::params::Params;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Robots per run.
    #[arg(long, default_value_t = 5)]
    pub robots: usize,
    /// Work level (attractors, or graze level).
    #[arg(long, default_value_t = 7)]
    pub work: u32,
    /// Scenarios per task and communication level.
    #[arg(long, default_value_t = 30)]
    pub runs: u32,
    /// Time each cell this many times and report the fastest (the least
    /// disturbed by whatever else the machine does).
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
    /// Only these tasks (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',')]
    pub task: Vec<Task>,
    /// Only these communication levels (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',')]
    pub comm: Vec<CommLevel>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
pub struct InProcessFigure {
    pub task: String,
    pub comm: String,
    pub robots: usize,
    pub work: u32,
    pub runs: u32,
    pub robot_steps: u64,
    pub seconds: f64,
    pub robot_steps_per_second: f64,
}

/// Time `runs` whole runs of one cell on this thread, `repeat` times; the
/// fastest repetition counts.
pub fn in_process(
    task: Task,
    comm: CommLevel,
    robots: usize,
    work: u32,
    runs: u32,
    repeat: u32,
) -> Result<InProcessFigure> {
    let params = Params::builtin();
    let mut seconds = f64::INFINITY;
    let mut robot_steps = 0u64;
    for _ in 0..repeat.max(1) {
        let sims: Vec<Sim> = (0..runs)
            .map(|run| {
                let config = RunConfig::new(task, comm, robots, work, 1, run);
                Sim::new(Setup::new(config, params.clone(), &[])?)
            })
            .collect::<Result<_>>()?;
        // World generation is not part of the loop being measured.
        let start = Instant::now();
        robot_steps = 0;
        for sim in sims {
            let r = sim.run();
            robot_steps += r.steps as u64 * robots as u64;
        }
        seconds = seconds.min(start.elapsed().as_secs_f64());
    }
    Ok(InProcessFigure {
        task: task.to_string(),
        comm: comm.to_string(),
        robots,
        work,
        runs,
        robot_steps,
        seconds,
        robot_steps_per_second: robot_steps as f64 / seconds,
    })
}

pub fn run(args: BenchArgs) -> Result<ExitCode> {
    let mut figures = Vec::new();
    let tasks = if args.task.is_empty() { Task::ALL.to_vec() } else { args.task.clone() };
    let comms = if args.comm.is_empty() { CommLevel::ALL.to_vec() } else { args.comm.clone() };
    for &task in &tasks {
        for &comm in &comms {
            figures.push(in_process(task, comm, args.robots, args.work, args.runs, args.repeat)?);
        }
    }
    if args.json {
        emit(&serde_json::to_string_pretty(&serde_json::json!({ "in_process": figures }))?)?;
    } else {
        let mut text = format!(
            "in-process, one core: {} robots, work {}, {} scenarios per cell, fastest of {}\n",
            args.robots, args.work, args.runs, args.repeat
        );
        text += &format!("{:8} {:5} {:>12} {:>9} {:>16}\n", "task", "comm", "robot-steps", "seconds", "robot-steps/s");
        for f in &figures {
            text += &format!(
                "{:8} {:5} {:>12} {:>9.3} {:>16.0}\n",
                f.task, f.comm, f.robot_steps, f.seconds, f.robot_steps_per_second
            );
        }
        emit(text.trim_end())?;
    }
    Ok(ExitCode::SUCCESS)
}
