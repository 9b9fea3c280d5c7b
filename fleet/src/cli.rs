//! The `fleet` command line: argument parsing and the subcommands' bodies.

use crate::sim::{Setup, Sim};
use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use fleet_core::config::{
    CommLevel, DEFAULT_RESTART_DELAY, Degradation, FaultPlan, Kill, MassVariant, RunConfig, Task,
};
use fleet_core::params::Params;
use std::path::PathBuf;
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

/// The exit status of `fleet sim` and `fleet run` for a run that ended
/// because every robot had failed with none to come back: nothing more
/// could happen in it.
pub const EXIT_ALL_FAILED: u8 = 3;
/// The exit status of a `fleet run` stopped by Ctrl-C or SIGTERM (the
/// convention for a process ended by SIGINT).
pub const EXIT_STOPPED: u8 = 130;

const SIM_EXIT: &str = "Exit status: 0 when the run completed or timed out; 3 when every robot had failed \
(killed, with no --restart) and the run ended at that step, as nothing more could happen; 1 on an error.";
const RUN_EXIT: &str = "Exit status: 0 when the run completed or timed out; 3 when every robot had failed \
(killed, crashed, hung or never started, with no --restart) and the run ended at that step, as nothing more \
could happen; 130 when stopped by Ctrl-C or SIGTERM; 1 on an error.";

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a fleet: the arena and one robot-agent per robot as processes
    /// over iceoryx2 shared memory, supervised, with fault injection.
    #[command(after_help = RUN_EXIT)]
    Run(RunCmd),
    /// Run one simulation in-process and print its result.
    #[command(after_help = SIM_EXIT)]
    Sim(SimArgs),
    /// Run a grid of runs (a preset such as the paper's whole study, or a
    /// grid file) in-process on all cores, one record per run, resumable.
    Sweep(SweepArgs),
    /// Make the tables and figures of a sweep folder (all its shards):
    /// REPORT.md, tables/*.csv, figures/*.svg; print the summaries.
    Report(ReportArgs),
    /// Measure: in-process robot-steps per second, a sweep's wall time,
    /// recording's cost, the machine's floor, lockstep step times, and
    /// iceoryx2 against Unix sockets; a table, or one JSON object.
    Bench(crate::bench::BenchArgs),
    /// Check a recording: magic, records, the CRCs of every chunk, the summary and
    /// the data section, chunk sizes and indexes, schemas, counts.
    Verify(FileArgs),
    /// Show a recording's channels, counts, duration, configuration, how the
    /// run ended and its result.
    Inspect(FileArgs),
    /// Draw a recording's run from above: obstacles, attractors, home base,
    /// each robot's path (dashed while wandering), as SVG or PNG.
    Plot(PlotArgs),
    /// Process role: the arena of a fleet (started by `fleet run`).
    Arena(fleet_arena::node::ArenaArgs),
    /// Process role: one robot's agent (started by `fleet run`).
    RobotAgent(fleet_agent::node::AgentArgs),
    /// Process role: the recorder of a fleet (started by `fleet run`).
    Monitor(fleet_monitor::node::MonitorArgs),
    /// Process role: the echoing peer of `fleet bench`'s floor measurement.
    #[command(hide = true)]
    FloorPeer(crate::floor::PeerArgs),
    /// Process role: one agent of `fleet bench`'s Unix-socket fleet.
    #[command(hide = true)]
    UdsAgent(crate::uds::AgentArgs),
}

#[derive(Args, Debug)]
pub struct RunCmd {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub launch: crate::launch::LaunchArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// What defines one run; shared by every subcommand that runs one.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Task: forage, consume or graze.
    #[arg(long, default_value = "forage")]
    pub task: Task,
    /// Communication level: none, state or goal.
    #[arg(long, default_value = "none")]
    pub comm: CommLevel,
    /// Number of robots.
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    pub robots: usize,
    /// Work level 1-7: attractors (forage, consume) or graze level (13.57 % each).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    pub work: u32,
    /// Base seed of the run.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Scenario index: another index gives another world.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub run: u32,
    /// Device profile: a built-in name (baseline, drv1, mrv2) or a TOML file;
    /// one for all robots or a comma-separated list with one per robot.
    #[arg(long, value_delimiter = ',', default_value = "baseline")]
    pub profile: Vec<String>,
    /// Obstacle coverage in percent [default: the parameter set's, 15].
    #[arg(long, value_name = "PCT", allow_negative_numbers = true)]
    pub obstacles: Option<f32>,
    /// Attractor masses: baseline [2, 8] or low [1, 4].
    #[arg(long, default_value = "baseline")]
    pub mass: MassVariant,
    /// Probability that a message is dropped for one receiver, 0-1.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub drop_rate: f32,
    /// Receivers ignore senders farther than this, in feet.
    #[arg(long, value_name = "FT", default_value_t = 100.0, allow_negative_numbers = true)]
    pub comm_range: f32,
    /// Messages are read this many steps late (0: the next step).
    #[arg(long, value_name = "K", default_value_t = 0, allow_negative_numbers = true)]
    pub comm_delay: u32,
    /// Timeout in steps [default: the parameter set's, 8000].
    #[arg(long, allow_negative_numbers = true)]
    pub max_steps: Option<u32>,
    /// A parameter file (a full, edited copy of params/model.toml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Change one value of the parameter set (after --params), NAME as
    /// --print-params lists it: `--set schema.noise_gain_busy=0.05`;
    /// repeatable. The value is checked as the parameter file's would be.
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = fleet_core::params::parse_override)]
    pub set: Vec<(String, toml::Value)>,
    /// Cut the radio from this step on (drop rate 1.0).
    #[arg(long, value_name = "STEP")]
    pub radio_off_at: Option<u32>,
    /// Drop-rate changes during the run, e.g. `100:0.5,300:0.9`.
    #[arg(long, value_name = "STEP:RATE", value_delimiter = ',', value_parser = parse_schedule_entry)]
    pub drop_schedule: Vec<(u32, f32)>,
    /// Kill robot ROBOT's agent at the start of step STEP (0: during
    /// start-up); repeatable. In `fleet run` a real SIGKILL.
    #[arg(long, value_name = "ROBOT@STEP")]
    pub kill: Vec<Kill>,
    /// Kill K robots chosen from the seed, at STEP or at seeded steps in
    /// 1..=500.
    #[arg(long, value_name = "K[@STEP]", value_parser = parse_kill_random)]
    pub kill_random: Option<(usize, Option<u32>)>,
    /// Start killed agents again; they rejoin in wander after the restart delay.
    #[arg(long)]
    pub restart: bool,
    /// Steps from a kill to the restarted agent's rejoining.
    #[arg(long, value_name = "STEPS", default_value_t = DEFAULT_RESTART_DELAY)]
    pub restart_delay: u32,
}

fn parse_schedule_entry(s: &str) -> Result<(u32, f32), String> {
    let (step, rate) = s.split_once(':').ok_or_else(|| format!("'{s}' is not STEP:RATE (for example 100:0.5)"))?;
    let step = step.parse().map_err(|_| format!("'{step}' in '{s}' is not a step number"))?;
    let rate: f32 = rate.parse().map_err(|_| format!("'{rate}' in '{s}' is not a drop rate"))?;
    if !(0.0..=1.0).contains(&rate) {
        return Err(format!("drop rate {rate} in '{s}' is outside 0..=1"));
    }
    Ok((step, rate))
}

fn parse_replicates(s: &str) -> Result<u32, String> {
    let n: u32 = s.parse().map_err(|_| format!("'{s}' is not a number of replicates"))?;
    if n == 0 {
        return Err("0 replicates would run nothing: give 1 (the protocol once) or more".into());
    }
    Ok(n)
}

fn parse_kill_random(s: &str) -> Result<(usize, Option<u32>), String> {
    let (k, at) = match s.split_once('@') {
        Some((k, at)) => (k, Some(at.parse().map_err(|_| format!("'{at}' in '{s}' is not a step number"))?)),
        None => (s, None),
    };
    let k = k.parse().map_err(|_| format!("'{k}' in '{s}' is not a number of robots"))?;
    Ok((k, at))
}

impl RunArgs {
    /// Resolve defaults from the parameter set and validate.
    pub fn setup(&self) -> Result<Setup> {
        let params = self.load_params()?;
        let w = &params.world;
        let mut config = RunConfig {
            task: self.task,
            comm: self.comm,
            robots: self.robots,
            work: self.work,
            seed: self.seed,
            run: self.run,
            obstacle_coverage_pct: self.obstacles.unwrap_or(params.obstacle_coverage_pct()),
            mass: self.mass,
            degradation: Degradation { drop_rate: self.drop_rate, range: self.comm_range, delay: self.comm_delay },
            radio_schedule: self.drop_schedule.iter().copied().chain(self.radio_off_at.map(|s| (s, 1.0))).collect(),
            max_steps: self.max_steps.unwrap_or(w.max_steps.value),
            faults: FaultPlan { kills: self.kill.clone(), restart: self.restart, restart_delay: self.restart_delay },
        };
        if let Some((k, at)) = self.kill_random {
            let random = FaultPlan::random_kills(k, at, config.robots, config.seed, config.run)?;
            config.faults.kills.extend(random);
        }
        Ok(Setup::new(config, params, &self.profile)?)
    }

    pub fn load_params(&self) -> Result<Params> {
        let params = match &self.params {
            Some(path) => Params::from_file(path)?,
            None => Params::builtin(),
        };
        Ok(params.with_overrides(&self.set.iter().cloned().collect())?)
    }
}

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Print the parameter set (value, unit, source, reason) and exit.
    #[arg(long)]
    pub print_params: bool,
    /// Record the run to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Chunk compression of the recording: zstd, lz4 or none.
    #[arg(long, default_value = "zstd")]
    pub compression: fleet_monitor::recorder::Compression,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// A built-in grid: paper (the paper's 9,450 runs and low-mass Consume,
    /// base seed 1), paper-x8 (the same over base seeds 1-8), faults (drop
    /// rates, ranges, killed agents) or sensitivity (the paper's protocol
    /// with each chosen value moved alone).
    #[arg(long, conflicts_with = "grid")]
    pub preset: Option<String>,
    /// A grid file (TOML, as the presets in grids/).
    #[arg(long, value_name = "FILE")]
    pub grid: Option<PathBuf>,
    /// Run the grid's whole protocol R times, replicate r with base seed
    /// SEED + r - 1 [default: the grid's, 1 for most]. A folder swept
    /// with fewer replicates grows, keeping its records.
    #[arg(long, value_name = "R", value_parser = parse_replicates)]
    pub replicates: Option<u32>,
    /// The sweep folder: records, then the report [default: results/NAME].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at a time [default: one per core; 1 with --transport ipc].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Run only the K-th of N disjoint shares of the grid (K/N, e.g. 2/3);
    /// the report merges the shards found in the folder. `auto`: the share
    /// of this task of a batch scheduler's array job (Slurm:
    /// SLURM_ARRAY_TASK_ID, _MIN and _COUNT; a Kubernetes Indexed Job:
    /// JOB_COMPLETION_INDEX and FLEET_SHARDS).
    #[arg(long, value_name = "K/N|auto", default_value = "1/1")]
    pub shard: crate::sweep::ShardArg,
    /// in-process, or ipc: every run as a real fleet of processes (slow;
    /// for spot checks).
    #[arg(long, value_enum, default_value = "in-process")]
    pub transport: crate::sweep::Transport,
    /// A parameter file (a full, edited copy of params/model.toml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// With --transport ipc: run K of the grid is fleet ID-K [default: s<pid>].
    #[arg(long, value_name = "ID")]
    pub fleet_id: Option<String>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A sweep folder (`fleet sweep --out DIR`).
    pub dir: PathBuf,
    /// Print the summaries as one JSON object: speedup and performance
    /// ratios per task, as fractions, and the conclusions; with replicates
    /// each figure's mean over them, with variants the sensitivity table.
    #[arg(long)]
    pub json: bool,
    /// Also draw every figure as PNG (twice the SVG's size; needs a system
    /// font for the text).
    #[arg(long)]
    pub png: bool,
}

#[derive(Args, Debug)]
pub struct FileArgs {
    /// An MCAP recording.
    pub file: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// An MCAP recording.
    pub file: PathBuf,
    /// The picture to write: a .svg or .png file.
    #[arg(short, long, value_name = "OUT")]
    pub out: PathBuf,
    /// Width and height of the picture, in pixels.
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(100..=8000))]
    pub size: u32,
}

/// Print `text` and a newline on stdout. A closed pipe (`fleet ... | head`)
/// ends the output quietly instead of panicking.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other.context("cannot write to stdout")?),
    }
}

/// Parse the command line and run it.
pub fn main() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(args),
        Command::Sim(args) => sim(args),
        Command::Sweep(args) => sweep(args),
        Command::Report(args) => {
            let report = crate::report::Report::build(&args.dir)?;
            let written = report.write(args.png)?;
            if args.json {
                emit(&serde_json::to_string(&report.json())?)?;
            } else {
                let missing = report.missing();
                let note =
                    if missing > 0 { format!(" ({missing} runs of the grid are missing)") } else { String::new() };
                let sensitivity =
                    report.sensitivity.as_ref().map(|s| format!("\n{}", s.markdown())).unwrap_or_default();
                emit(&format!(
                    "{}{}\nwrote {} with {} and {}, from {} runs{note}",
                    written.summary.trim_end(),
                    sensitivity.trim_end(),
                    written.report.display(),
                    count(written.tables, "table"),
                    count(written.figures, "figure"),
                    report.recorded
                ))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => crate::bench::run(args),
        Command::Verify(args) => {
            let report = fleet_monitor::check::verify(&args.file)?;
            emit(&if args.json { serde_json::to_string(&report)? } else { report.verdict() })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Inspect(args) => {
            let report = fleet_monitor::check::verify(&args.file)
                .with_context(|| format!("{} cannot be inspected", args.file.display()))?;
            emit(&if args.json { serde_json::to_string(&report)? } else { report.inspection() })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Plot(args) => {
            let drawn = fleet_monitor::plot::plot(&args.file, &args.out, args.size)
                .with_context(|| format!("{} cannot be plotted", args.file.display()))?;
            emit(&format!("wrote {} ({} robots, {} steps)", drawn.out.display(), drawn.robots, drawn.steps))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Arena(args) => Ok(fleet_arena::node::main_with(args)),
        Command::RobotAgent(args) => Ok(fleet_agent::node::main_with(args)),
        Command::Monitor(args) => Ok(fleet_monitor::node::main_with(args)),
        Command::FloorPeer(args) => {
            crate::floor::peer(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::UdsAgent(args) => {
            crate::uds::agent(args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn run(args: RunCmd) -> Result<ExitCode> {
    let report = crate::launch::launch(&args.run, &args.launch)?;
    if args.json {
        emit(&serde_json::to_string(&report).context("cannot encode the result")?)?;
    } else {
        emit(&report.summary())?;
    }
    Ok(if report.stopped { ExitCode::from(EXIT_STOPPED) } else { exit_code(&report.result) })
}

/// The exit status of a run that was not stopped: see [`EXIT_ALL_FAILED`].
fn exit_code(result: &fleet_core::result::RunResult) -> ExitCode {
    if result.all_failed_at.is_some() { ExitCode::from(EXIT_ALL_FAILED) } else { ExitCode::SUCCESS }
}

fn sim(args: SimArgs) -> Result<ExitCode> {
    if args.print_params {
        let params = args.run.load_params()?;
        print_params(&params, args.json)?;
        return Ok(ExitCode::SUCCESS);
    }
    let setup = args.run.setup()?;
    let sim = Sim::new(setup)?;
    let result = match &args.record {
        Some(path) => {
            let (result, summary) = crate::record::run_recorded(sim, path, args.compression)?;
            eprintln!("recorded {} messages to {}", summary.total(), path.display());
            result
        }
        None => sim.run(),
    };
    if args.json {
        emit(&serde_json::to_string(&result).context("cannot encode the result")?)?;
    } else {
        emit(&result.summary())?;
    }
    Ok(exit_code(&result))
}

/// `1 table`, `4 tables`.
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

fn sweep(args: SweepArgs) -> Result<ExitCode> {
    use crate::sweep::{Grid, SweepOptions, Transport};
    use std::io::IsTerminal;
    let mut grid = Grid::load(args.preset.as_deref(), args.grid.as_deref())?;
    if let Some(r) = args.replicates {
        grid.replicates = r;
        grid.check(&format!("grid '{}' with --replicates {r}", grid.name))?;
    }
    let params = match &args.params {
        Some(path) => Params::from_file(path)?,
        None => Params::builtin(),
    };
    let cores = fleet_core::process::cores();
    let jobs = args.jobs.map_or(
        match args.transport {
            Transport::InProcess => cores,
            Transport::Ipc => 1,
        },
        |j| j as usize,
    );
    let out = args.out.unwrap_or_else(|| PathBuf::from("results").join(&grid.name));
    let opts = SweepOptions {
        grid,
        params,
        out,
        shard: args.shard.resolve().map_err(anyhow::Error::msg)?,
        transport: args.transport,
        jobs,
        fleet_id: args.fleet_id.unwrap_or_else(|| format!("s{}", std::process::id())),
        progress: !args.quiet && std::io::stderr().is_terminal(),
    };
    let summary = crate::sweep::sweep(&opts)?;
    emit(&if args.json { serde_json::to_string(&summary)? } else { summary.text() })?;
    Ok(ExitCode::SUCCESS)
}

fn print_params(params: &Params, json: bool) -> Result<()> {
    let lines = params.lines();
    if json {
        let rows: Vec<serde_json::Value> = lines
            .iter()
            .map(|l| {
                serde_json::json!({
                    "name": l.name,
                    "value": l.value.parse::<serde_json::Value>().unwrap_or(serde_json::Value::String(l.value.clone())),
                    "unit": l.unit,
                    "source": l.source.to_string(),
                    "doc": l.doc,
                })
            })
            .collect();
        return emit(&serde_json::to_string_pretty(&rows)?);
    }
    let width = lines.iter().map(|l| l.name.len()).max().unwrap_or(0);
    let vwidth = lines.iter().map(|l| l.value.len() + l.unit.len() + 1).max().unwrap_or(0);
    let mut text = String::new();
    for l in &lines {
        let value = format!("{} {}", l.value, l.unit);
        text += &format!("{:width$}  {:vwidth$}  {:6}  {}\n", l.name, value, l.source.to_string(), l.doc);
    }
    emit(text.trim_end())
}
