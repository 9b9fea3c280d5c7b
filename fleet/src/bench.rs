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
//! ([`crate::floor`]); `lockstep` the step time of profiled fleets of
//! several sizes, in event and spin-then-block mode, against it; `sockets`
//! the same lockstep run over Unix domain sockets with postcard
//! ([`crate::uds`]) against iceoryx2.
//!
//! `recording` runs real fleets in lockstep (`fleet run`, as processes) with
//! the monitor recording and without, alternately, in the same invocation,
//! unpinned and pinned (`--pin`), and reports the step rate of each and
//! what recording costs.

use crate::cli::emit;
use crate::sim::{Setup, Sim};
use anyhow::Result;
use clap::Args;
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// A part of the benchmark suite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Section {
    /// Robot-steps per second of whole runs in-process, per task and level.
    InProcess,
    /// Lockstep step rate of real fleets with and without recording.
    Recording,
    /// Wall time of a whole sweep preset on one core and on all of them.
    Sweep,
    /// The floor: a raw round trip between two processes on two CPUs over
    /// iceoryx2 (polling, and with event wake-ups), over a Unix stream
    /// socket (polling, and blocking), and through a futex.
    Floor,
    /// The fleet's lockstep step time (p50, p99) for several sizes, in
    /// event and in spin-then-block mode, against the floor.
    Lockstep,
    /// The same lockstep loop over Unix domain sockets with postcard,
    /// against iceoryx2, for the same fleet sizes, each against its floor.
    Sockets,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Only these parts (comma-separated) [default: all].
    #[arg(long, value_delimiter = ',', value_enum)]
    pub only: Vec<Section>,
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
    /// Recording: fleet sizes to measure (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,5,16")]
    pub fleet_robots: Vec<usize>,
    /// Recording: steps per pair of measurements (forage, goal
    /// communication, work 7; as many scenarios as it takes).
    #[arg(long, default_value_t = 3000)]
    pub fleet_steps: u32,
    /// Recording: pairs of runs (off, then on) per fleet size and placement
    /// (unpinned, pinned); the medians count.
    #[arg(long, default_value_t = 5)]
    pub fleet_pairs: u32,
    /// Recording: chunk compression of the recordings (zstd, lz4, none).
    #[arg(long, default_value = "zstd")]
    pub fleet_compression: fleet_monitor::recorder::Compression,
    /// Floor: round trips per mode.
    #[arg(long, default_value_t = 20_000)]
    pub floor_count: u32,
    /// Lockstep: fleet sizes (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,5,16,64")]
    pub lockstep_robots: Vec<usize>,
    /// Lockstep: steps per fleet (forage, goal communication, work 7, seed 1).
    #[arg(long, default_value_t = 2000)]
    pub lockstep_steps: u32,
    /// Lockstep: the spin budget of spin-then-block mode, in microseconds.
    #[arg(long, default_value_t = 50)]
    pub lockstep_spin: u32,
    /// Sweep: the preset to time.
    #[arg(long, default_value = "paper")]
    pub sweep_preset: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// One floor measurement.
#[derive(Debug, Serialize)]
pub struct FloorFigure {
    pub mode: crate::floor::FloorMode,
    pub round_trip: fleet_core::latency::Quantiles,
}

/// What one timed lockstep run gave, whatever carried it.
#[derive(Debug, Serialize)]
pub struct Stepping {
    pub robots: usize,
    pub steps: u32,
    pub steps_per_second: f64,
    /// From the first slice sent to the step applied.
    pub step: fleet_core::latency::Quantiles,
    /// The trajectory digest: the same run gives the same one.
    pub digest: String,
}

impl Stepping {
    /// Whether `other` ran the very run this did.
    pub fn same_run(&self, other: &Stepping) -> bool {
        self.digest == other.digest && self.steps == other.steps
    }
}

/// One fleet's lockstep step time.
#[derive(Debug, Serialize)]
pub struct LockstepFigure {
    #[serde(flatten)]
    pub run: Stepping,
    pub wait: String,
    /// Run with `--pin`: the arena and each agent on a core of their own
    /// (round robin), so that every wake-up crosses cores.
    pub pinned: bool,
    /// Processes per core (the arena and one agent per robot).
    pub processes_per_core: f64,
    /// p50 step over the p50 floor round trip of the matching mode (event
    /// for event, busy for spin).
    pub vs_floor: Option<f64>,
}

/// iceoryx2 against Unix sockets with postcard, one fleet size.
#[derive(Debug, Serialize)]
pub struct SocketsFigure {
    pub iceoryx2: LockstepFigure,
    pub sockets: crate::uds::UdsFigure,
    /// Socket p50 step over iceoryx2's: above 1, iceoryx2 is faster.
    pub ratio: f64,
    /// iceoryx2's p50 step over the floor's event round trip.
    pub iceoryx2_vs_floor: Option<f64>,
    /// The sockets' p50 step over the floor's socket round trip.
    pub sockets_vs_floor: Option<f64>,
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// The run the lockstep benchmarks time: Forage, work 7, seed 1, run 0,
/// `steps` steps at most, the baseline for everything else.
pub fn bench_run(robots: usize, comm: CommLevel, steps: u32) -> crate::sweep::RunSpec {
    let mut spec = crate::sweep::RunSpec::baseline(Task::Forage, comm, robots, 7, 1, 0, &Params::builtin());
    spec.max_steps = steps;
    spec
}

/// Run `spec` as one profiled, unrecorded lockstep fleet; `floor` is the
/// p50 round trip to compare its step with.
pub fn lockstep(spec: &crate::sweep::RunSpec, wait: &str, pinned: bool, floor: Option<f64>) -> Result<LockstepFigure> {
    let robots = spec.robots;
    let id = format!("bl{}-{robots}-{}-{}-{}", std::process::id(), wait.replace(':', ""), spec.comm, pinned as u8);
    let mut args = spec.cli_args();
    args.extend(["--no-record", "--latency", "--wait", wait, "--fleet-id", &id].map(String::from));
    if pinned {
        args.push("--pin".into());
    }
    let r = crate::launch::launch_with_args(&args)?;
    let latency = r.latency.ok_or_else(|| anyhow::anyhow!("a profiled fleet reported no latency"))?;
    Ok(LockstepFigure {
        run: Stepping {
            robots,
            steps: r.result.steps,
            steps_per_second: r.steps_per_second,
            step: latency.step,
            digest: r.result.digest.clone(),
        },
        wait: wait.to_string(),
        pinned,
        processes_per_core: (robots + 1) as f64 / fleet_core::process::cores() as f64,
        vs_floor: floor.filter(|&b| b > 0.0).map(|b| latency.step.p50_us / b),
    })
}

/// The wall time of a whole sweep with some number of jobs.
#[derive(Debug, Serialize)]
pub struct SweepFigure {
    pub preset: String,
    pub jobs: usize,
    pub runs: usize,
    pub robot_steps: u64,
    /// From the grid's expansion to the last record written.
    pub seconds: f64,
    pub robot_steps_per_second: f64,
}

/// A sweep preset timed on one core and on all cores.
#[derive(Debug, Serialize)]
pub struct SweepBench {
    pub one: SweepFigure,
    pub all: SweepFigure,
    /// Time on one core over `cores` times the time on `cores` cores (1:
    /// perfectly parallel).
    pub parallel_efficiency: f64,
}

/// Run the whole preset into fresh temporary folders, one job, then one
/// per core.
pub fn sweep_bench(preset: &str) -> Result<SweepBench> {
    let grid = crate::sweep::Grid::load(Some(preset), None)?;
    let cores = fleet_core::process::cores();
    let time = |jobs: usize| -> Result<SweepFigure> {
        let out = std::env::temp_dir().join(format!("fleet-bench-sweep-{}-{jobs}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let opts = crate::sweep::SweepOptions {
            grid: grid.clone(),
            params: Params::builtin(),
            out: out.clone(),
            shard: crate::sweep::Shard::WHOLE,
            transport: crate::sweep::Transport::InProcess,
            jobs,
            fleet_id: String::new(),
            progress: false,
        };
        let s = crate::sweep::sweep(&opts);
        let _ = std::fs::remove_dir_all(&out);
        let s = s?;
        Ok(SweepFigure {
            preset: preset.into(),
            jobs,
            runs: s.ran,
            robot_steps: s.robot_steps,
            seconds: s.seconds,
            robot_steps_per_second: s.robot_steps_per_second,
        })
    };
    let one = time(1)?;
    let all = time(cores)?;
    let parallel_efficiency = one.seconds / (cores as f64 * all.seconds);
    Ok(SweepBench { one, all, parallel_efficiency })
}

/// The cost of recording a lockstep fleet of one size.
#[derive(Debug, Serialize)]
pub struct RecordingFigure {
    pub compression: String,
    pub robots: usize,
    /// Run with `--pin` (the arena and the agents each on a CPU of their own,
    /// as far as there are CPUs; the monitor where the scheduler puts it).
    pub pinned: bool,
    pub steps: u32,
    pub pairs: u32,
    /// Median steps per second without and with the monitor.
    pub off_steps_per_second: f64,
    pub on_steps_per_second: f64,
    /// 1 - on / off: the share of the step rate recording costs.
    pub cost: f64,
    /// Messages and bytes recorded per pair.
    pub messages: u64,
    pub bytes: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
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

/// Alternate runs without and with recording of one fleet size: each pair
/// runs the same scenarios (seeds 1, 2, ... until `steps` steps are done),
/// first unrecorded, then recorded; a rate is the pair's steps over the
/// wall time of their step loops (start-up excluded, the recording's final
/// catch-up included).
pub fn recording(
    robots: usize,
    steps: u32,
    pairs: u32,
    compression: fleet_monitor::recorder::Compression,
    pinned: bool,
) -> Result<RecordingFigure> {
    let dir = std::env::temp_dir().join(format!("fleet-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("bench.mcap");
    let (mut off, mut on) = (Vec::new(), Vec::new());
    let (mut messages, mut bytes, mut done) = (0, 0, 0);
    for k in 0..pairs.max(1) {
        let mut totals = [(0u64, 0f64); 2];
        let mut seed = 1u64;
        while totals[0].0 < steps as u64 {
            for record in [false, true] {
                let mut args: Vec<String> =
                    ["--task", "forage", "--comm", "goal", "--work", "7"].iter().map(|s| s.to_string()).collect();
                args.extend(["--robots".into(), robots.to_string(), "--seed".into(), seed.to_string()]);
                args.extend(["--fleet-id".into(), format!("b{}-{k}-{seed}-{}", std::process::id(), record as u8)]);
                if pinned {
                    args.push("--pin".into());
                }
                if record {
                    args.extend(["--record".into(), file.to_string_lossy().into_owned()]);
                    args.extend(["--compression".into(), compression.to_string()]);
                } else {
                    args.push("--no-record".into());
                }
                let r = crate::launch::launch_with_args(&args)?;
                let t = &mut totals[record as usize];
                t.0 += r.result.steps as u64;
                t.1 += r.wall_seconds;
                if let Some(rec) = &r.recording {
                    messages += rec.messages.values().sum::<u64>();
                    bytes += rec.bytes;
                }
            }
            seed += 1;
        }
        done = totals[0].0;
        off.push(totals[0].0 as f64 / totals[0].1);
        on.push(totals[1].0 as f64 / totals[1].1);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (off, on) = (median(off), median(on));
    let n = pairs.max(1) as u64;
    Ok(RecordingFigure {
        compression: compression.to_string(),
        robots,
        pinned,
        steps: done as u32,
        pairs,
        off_steps_per_second: off,
        on_steps_per_second: on,
        cost: if off > 0.0 { 1.0 - on / off } else { 0.0 },
        messages: messages / n,
        bytes: bytes / n,
    })
}

pub fn run(args: BenchArgs) -> Result<ExitCode> {
    let wants = |s: Section| args.only.is_empty() || args.only.contains(&s);
    let mut figures = Vec::new();
    let tasks = if args.task.is_empty() { Task::ALL.to_vec() } else { args.task.clone() };
    let comms = if args.comm.is_empty() { CommLevel::ALL.to_vec() } else { args.comm.clone() };
    if wants(Section::InProcess) {
        for &task in &tasks {
            for &comm in &comms {
                figures.push(in_process(task, comm, args.robots, args.work, args.runs, args.repeat)?);
            }
        }
    }
    let mut rec = Vec::new();
    if wants(Section::Recording) {
        for &n in &args.fleet_robots {
            for pinned in [false, true] {
                rec.push(recording(n, args.fleet_steps, args.fleet_pairs, args.fleet_compression, pinned)?);
            }
        }
    }
    let sweep = if wants(Section::Sweep) { Some(sweep_bench(&args.sweep_preset)?) } else { None };
    let mut floor = Vec::new();
    if wants(Section::Floor) || wants(Section::Lockstep) || wants(Section::Sockets) {
        use crate::floor::FloorMode;
        for mode in [FloorMode::Busy, FloorMode::Event, FloorMode::SocketBusy, FloorMode::Socket, FloorMode::Futex] {
            floor.push(FloorFigure { mode, round_trip: crate::floor::round_trip(mode, args.floor_count)? });
        }
    }
    let floor_p50 = |mode| floor.iter().find(|x: &&FloorFigure| x.mode == mode).map(|x| x.round_trip.p50_us);
    let mut steps = Vec::new();
    if wants(Section::Lockstep) {
        let spin = format!("spin:{}", args.lockstep_spin);
        let waits = [
            (String::from("event"), floor_p50(crate::floor::FloorMode::Event)),
            (spin, floor_p50(crate::floor::FloorMode::Busy)),
        ];
        for &n in &args.lockstep_robots {
            let spec = bench_run(n, CommLevel::Goal, args.lockstep_steps);
            for pinned in [false, true] {
                for (wait, floor) in &waits {
                    steps.push(lockstep(&spec, wait, pinned, *floor)?);
                }
            }
        }
    }
    let mut sockets = Vec::new();
    if wants(Section::Sockets) {
        for &n in &args.lockstep_robots {
            // One run, over both transports, placed alike.
            let spec = bench_run(n, CommLevel::None, args.lockstep_steps);
            let setup = Setup::new(spec.config()?, Params::builtin(), &[])?;
            for pinned in [false, true] {
                let iox = lockstep(&spec, "event", pinned, None)?;
                let uds = crate::uds::lockstep(&setup, pinned)?;
                anyhow::ensure!(
                    uds.run.same_run(&iox.run),
                    "the socket fleet of {n} robots ran another run than the iceoryx2 fleet ({} vs {} steps)",
                    uds.run.steps,
                    iox.run.steps
                );
                let ratio = uds.run.step.p50_us / iox.run.step.p50_us;
                let over = |mode, p50: f64| floor_p50(mode).map(|f| p50 / f);
                let iceoryx2_vs_floor = over(crate::floor::FloorMode::Event, iox.run.step.p50_us);
                let sockets_vs_floor = over(crate::floor::FloorMode::Socket, uds.run.step.p50_us);
                sockets.push(SocketsFigure { iceoryx2: iox, sockets: uds, ratio, iceoryx2_vs_floor, sockets_vs_floor });
            }
        }
    }
    if args.json {
        let all = serde_json::json!({
            "in_process": figures, "recording": rec, "sweep": sweep, "floor": floor, "lockstep": steps,
            "sockets": sockets,
        });
        emit(&serde_json::to_string_pretty(&all)?)?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut text = String::new();
    if !figures.is_empty() {
        text += &format!(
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
    }
    if !rec.is_empty() {
        text += &format!(
            "\nrecording ({}), lockstep fleets (forage, goal, work 7), median of {} pairs off/on:\n",
            args.fleet_compression, args.fleet_pairs
        );
        text += &format!(
            "{:>6} {:>9} {:>6} {:>12} {:>12} {:>7} {:>9} {:>9}\n",
            "robots", "placement", "steps", "off steps/s", "on steps/s", "cost", "messages", "MB"
        );
        for f in &rec {
            text += &format!(
                "{:>6} {:>9} {:>6} {:>12.0} {:>12.0} {:>6.1}% {:>9} {:>9.2}\n",
                f.robots,
                if f.pinned { "pinned" } else { "unpinned" },
                f.steps,
                f.off_steps_per_second,
                f.on_steps_per_second,
                100.0 * f.cost,
                f.messages,
                f.bytes as f64 / 1e6
            );
        }
    }
    if !floor.is_empty() {
        text += &format!(
            "\nfloor: a raw round trip between two processes on two CPUs (iceoryx2 polling and with events; a Unix stream socket polling and blocking; a futex), {} round trips (us):\n",
            args.floor_count
        );
        text += &format!("{:>11} {:>9} {:>9} {:>9} {:>9}\n", "mode", "p50", "p90", "p99", "max");
        for f in &floor {
            let q = &f.round_trip;
            text += &format!(
                "{:>11} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
                f.mode.name(),
                q.p50_us,
                q.p90_us,
                q.p99_us,
                q.max_us
            );
        }
    }
    if !steps.is_empty() {
        text += &format!(
            "\nlockstep step time, profiled fleets (forage, goal, work 7, {} steps), us:\n",
            args.lockstep_steps
        );
        text += &format!(
            "{:>6} {:>9} {:>6} {:>9} {:>9} {:>11} {:>10} {:>9}\n",
            "robots", "wait", "pinned", "p50", "p99", "steps/s", "procs/core", "vs floor"
        );
        for f in &steps {
            let vs = f.vs_floor.map_or("-".to_string(), |v| format!("{v:.2}x"));
            let pinned = yes_no(f.pinned);
            let r = &f.run;
            text += &format!(
                "{:>6} {:>9} {:>6} {:>9.1} {:>9.1} {:>11.0} {:>10.1} {:>9}\n",
                r.robots, f.wait, pinned, r.step.p50_us, r.step.p99_us, r.steps_per_second, f.processes_per_core, vs
            );
        }
    }
    if !sockets.is_empty() {
        text += &format!(
            "\niceoryx2 vs Unix sockets + postcard, lockstep (forage, no communication, work 7, {} steps), us:\n",
            args.lockstep_steps
        );
        text += &format!(
            "{:>6} {:>6} {:>11} {:>10} {:>10} {:>10} {:>10} {:>9} {:>10} {:>10}\n",
            "robots",
            "pinned",
            "slice bytes",
            "iox2 p50",
            "iox2 p99",
            "uds p50",
            "uds p99",
            "uds/iox2",
            "iox2/floor",
            "uds/floor"
        );
        let times = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.2}x"));
        for f in &sockets {
            text += &format!(
                "{:>6} {:>6} {:>11.0} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>8.2}x {:>10} {:>10}\n",
                f.sockets.run.robots,
                yes_no(f.iceoryx2.pinned),
                f.sockets.slice_bytes,
                f.iceoryx2.run.step.p50_us,
                f.iceoryx2.run.step.p99_us,
                f.sockets.run.step.p50_us,
                f.sockets.run.step.p99_us,
                f.ratio,
                times(f.iceoryx2_vs_floor),
                times(f.sockets_vs_floor)
            );
        }
    }
    if let Some(b) = &sweep {
        text += &format!("\nsweep --preset {}, in-process, whole grid:\n", args.sweep_preset);
        text +=
            &format!("{:>5} {:>7} {:>14} {:>9} {:>16}\n", "jobs", "runs", "robot-steps", "seconds", "robot-steps/s");
        for f in [&b.one, &b.all] {
            text += &format!(
                "{:>5} {:>7} {:>14} {:>9.2} {:>16.0}\n",
                f.jobs, f.runs, f.robot_steps, f.seconds, f.robot_steps_per_second
            );
        }
        text += &format!(
            "parallel efficiency {:.2} (time on 1 core / ({} x time on {}))\n",
            b.parallel_efficiency, b.all.jobs, b.all.jobs
        );
    }
    emit(text.trim())?;
    Ok(ExitCode::SUCCESS)
}
