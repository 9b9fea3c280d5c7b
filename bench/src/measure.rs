//! Measuring: each part of the suite run and timed, its figures returned
//! as values ([`super::figures`]); nothing here prints but the progress,
//! on stderr.

use super::args::{BenchArgs, Reads, Section};
use super::figures::*;
use super::floor::FloorMode;
use crate::Host;
use anyhow::{Result, anyhow, bail, ensure};
use fleet_core::behaviour::Behaviour;
use fleet_core::channels::WaitMode;
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;
use fleet_core::text::count;
use fleet_runner::launch::{LaunchOptions, Recording};
use fleet_runner::progress::{Kind, Progress, Ticking};
use fleet_runner::sim::{Setup, Sim};
use std::time::Instant;

/// How a benchmark's agents wake the arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Notify {
    /// They count their commands; the last of a step notifies (the fleet's way).
    Last,
    /// Every command notifies (`fleet run --notify-every-command`): the baseline.
    Every,
}

impl Notify {
    pub fn name(self) -> &'static str {
        match self {
            Notify::Last => "last",
            Notify::Every => "every",
        }
    }
}

/// One measurement of the suite: what [`all`] runs, one after another, and
/// what its progress names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measurement {
    InProcess {
        task: Task,
        comm: CommLevel,
    },
    Recording {
        robots: usize,
        pinned: bool,
    },
    Sweep,
    Floor(FloorMode),
    /// `spin`: in spin-then-block mode, else in event mode.
    Lockstep {
        robots: usize,
        pinned: bool,
        spin: bool,
    },
    Sockets {
        robots: usize,
        pinned: bool,
    },
    Payload {
        bytes: usize,
        polling: bool,
        reads: Reads,
    },
    DepthFleet {
        robots: usize,
    },
}

impl std::fmt::Display for Measurement {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let placed = |pinned: bool| if pinned { "pinned" } else { "unpinned" };
        let robots = |n: usize| count(n as u64, "robot");
        match *self {
            Measurement::InProcess { task, comm } => write!(f, "in-process, {task} with comm {comm}"),
            Measurement::Recording { robots: n, pinned } => write!(f, "recording, {}, {}", robots(n), placed(pinned)),
            Measurement::Sweep => write!(f, "sweep"),
            Measurement::Floor(mode) => write!(f, "floor, {}", mode.name()),
            Measurement::Lockstep { robots: n, pinned, spin } => {
                let wait = if spin { "spin-then-block" } else { "event" };
                write!(f, "lockstep, {}, {wait} wait, {}", robots(n), placed(pinned))
            }
            Measurement::Sockets { robots: n, pinned } => write!(f, "sockets, {}, {}", robots(n), placed(pinned)),
            Measurement::Payload { bytes, polling, reads } => {
                let size = super::args::PayloadSize(bytes);
                let wait = if polling { "polling" } else { "blocking" };
                write!(f, "payload, {size} bytes, {wait}, {} read", reads.name())
            }
            Measurement::DepthFleet { robots: n } => write!(f, "payload, a depth-image fleet of {}", robots(n)),
        }
    }
}

/// The measurements `args` asks for, in the suite's order.
pub fn plan(args: &BenchArgs) -> Vec<Measurement> {
    let wants = |s: Section| args.wants(s);
    let mut plan = Vec::new();
    if wants(Section::InProcess) {
        let tasks = if args.task.is_empty() { Task::ALL.to_vec() } else { args.task.clone() };
        let comms = if args.comm.is_empty() { CommLevel::ALL.to_vec() } else { args.comm.clone() };
        for &task in &tasks {
            plan.extend(comms.iter().map(|&comm| Measurement::InProcess { task, comm }));
        }
    }
    if wants(Section::Recording) {
        for &robots in &args.fleet_robots {
            plan.extend([false, true].map(|pinned| Measurement::Recording { robots, pinned }));
        }
    }
    if wants(Section::Sweep) {
        plan.push(Measurement::Sweep);
    }
    if wants(Section::Floor) || wants(Section::Lockstep) || wants(Section::Sockets) || wants(Section::Payload) {
        let modes = [FloorMode::Busy, FloorMode::Event, FloorMode::SocketBusy, FloorMode::Socket, FloorMode::Futex];
        plan.extend(modes.map(Measurement::Floor));
    }
    if wants(Section::Lockstep) {
        for &robots in &args.lockstep_robots {
            for pinned in [false, true] {
                plan.extend([false, true].map(|spin| Measurement::Lockstep { robots, pinned, spin }));
            }
        }
    }
    if wants(Section::Sockets) {
        for &robots in &args.lockstep_robots {
            plan.extend([false, true].map(|pinned| Measurement::Sockets { robots, pinned }));
        }
    }
    if wants(Section::Payload) {
        for &reads in &args.payload_reads {
            for size in &args.payload_sizes {
                plan.extend([true, false].map(|polling| Measurement::Payload { bytes: size.0, polling, reads }));
            }
        }
        if args.payload_robots > 0 {
            plan.push(Measurement::DepthFleet { robots: args.payload_robots });
        }
    }
    plan
}

/// Every part `args` asks for ([`plan`]), measured in the suite's order,
/// with its progress on stderr unless `--quiet` ([`fleet_runner::progress`]).
pub fn all(args: &BenchArgs, host: &Host) -> Result<Figures> {
    let plan = plan(args);
    let progress = Ticking::new(Progress::new(Kind::Bench, plan.len() as u64, !args.quiet));
    let mut f = Figures::default();
    for (k, &m) in plan.iter().enumerate() {
        progress.begin(k as u64, &m.to_string());
        measure(args, host, m, &mut f)?;
    }
    progress.finish(plan.len() as u64);
    f.scaling = scaling(&f.sockets);
    Ok(f)
}

/// Measure `m`, adding its figure to `f` (a lockstep figure is set
/// against the floor measured before it).
fn measure(args: &BenchArgs, host: &Host, m: Measurement, f: &mut Figures) -> Result<()> {
    match m {
        Measurement::InProcess { task, comm } => {
            f.in_process.push(in_process(task, comm, args.robots, args.work, args.runs, args.repeat)?)
        }
        Measurement::Recording { robots, pinned } => {
            f.recording.push(recording(robots, args.fleet_steps, args.fleet_pairs, args.fleet_compression, pinned)?)
        }
        Measurement::Sweep => f.sweep = Some(sweep_bench(&args.sweep_preset, host)?),
        Measurement::Floor(mode) => {
            f.floor.push(FloorFigure { mode, round_trip: super::floor::round_trip(mode, args.floor_count)? })
        }
        Measurement::Lockstep { robots, pinned, spin } => {
            let setup = bench_run(robots, CommLevel::Goal, args.lockstep_steps)?;
            let (wait, floor) = if spin {
                let budget = std::time::Duration::from_micros(args.lockstep_spin as u64);
                (WaitMode::SpinThenBlock(budget), f.floor_p50(FloorMode::Busy))
            } else {
                (WaitMode::Event, f.floor_p50(FloorMode::Event))
            };
            f.lockstep.push(lockstep(&setup, wait, pinned, floor, Notify::Last)?);
        }
        Measurement::Sockets { robots, pinned } => {
            let figure = sockets(robots, args.lockstep_steps, pinned, f)?;
            f.sockets.push(figure);
        }
        Measurement::Payload { bytes, polling, reads } => {
            let count = args.payload_count.unwrap_or((args.floor_count / 10).max(100));
            let figure = super::payload::measure(bytes, polling, reads, count, |mode| f.floor_p50(mode))?;
            f.payload.push(figure);
        }
        Measurement::DepthFleet { robots } => f.depth_fleet.push(depth_fleet(robots, args.lockstep_steps)?),
    }
    Ok(())
}

/// The run the lockstep benchmarks time: Forage, work 7, seed 1, run 0,
/// `steps` steps at most, the baseline for everything else.
pub fn bench_run(robots: usize, comm: CommLevel, steps: u32) -> Result<Setup> {
    let params = Params::builtin();
    let mut config = RunConfig::new(&params, Task::Forage, comm, robots, 7, 1, 0);
    config.max_steps = steps;
    Ok(Setup::new(config, params, &[])?)
}

/// Run `spec` as one profiled, unrecorded lockstep fleet; `floor` is the
/// p50 round trip to compare its step with; `notify`: whether the agents
/// count their commands (the fleet's way) or notify after every one (the
/// baseline it is measured against).
pub fn lockstep(
    setup: &Setup,
    wait: WaitMode,
    pinned: bool,
    floor: Option<f64>,
    notify: Notify,
) -> Result<LockstepFigure> {
    let robots = setup.config.robots;
    let id = format!(
        "bl{}-{robots}-{}-{}-{}-{}",
        std::process::id(),
        wait.to_string().replace(':', ""),
        setup.config.comm,
        pinned as u8,
        notify as u8
    );
    let opts = LaunchOptions {
        fleet_id: Some(id),
        record: Recording::Off,
        latency: true,
        wait,
        pin: pinned,
        notify_every_command: notify == Notify::Every,
        ..LaunchOptions::default()
    };
    let r = fleet_runner::launch::launch(setup, &opts)?;
    let latency = r.latency.ok_or_else(|| anyhow!("a profiled fleet reported no latency"))?;
    Ok(LockstepFigure {
        run: Stepping {
            robots,
            steps: r.result.steps,
            steps_per_second: r.steps_per_second,
            step: latency.step,
            digest: r.result.digest.clone(),
        },
        wait: wait.to_string(),
        notify: notify.name(),
        wakeups_per_step: r.arena_wakeups as f64 / r.result.steps.max(1) as f64,
        unwoken_steps: r.unwoken_steps,
        pinned,
        processes_per_core: (robots + 1) as f64 / fleet_core::process::cores() as f64,
        vs_floor: floor.filter(|&b| b > 0.0).map(|b| latency.step.p50_us / b),
    })
}

/// One run of `robots` (no communication) over iceoryx2, the same with
/// every agent notifying the arena after every command (the baseline), and
/// over Unix sockets, one after another, placed alike; each against its
/// floor in `measured`.
pub fn sockets(robots: usize, steps: u32, pinned: bool, measured: &Figures) -> Result<SocketsFigure> {
    let setup = bench_run(robots, CommLevel::None, steps)?;
    let iox = lockstep(&setup, WaitMode::Event, pinned, None, Notify::Last)?;
    let every = lockstep(&setup, WaitMode::Event, pinned, None, Notify::Every)?;
    let uds = super::uds::lockstep(&setup, pinned)?;
    for (other, what) in [(&uds.run, "socket"), (&every.run, "notify-every-command")] {
        ensure!(
            other.same_run(&iox.run),
            "the {what} fleet of {robots} robots ran another run than the iceoryx2 fleet ({} vs {} steps)",
            other.steps,
            iox.run.steps
        );
    }
    let ratio = uds.run.step.p50_us / iox.run.step.p50_us;
    let every_ratio = uds.run.step.p50_us / every.run.step.p50_us;
    let over = |mode, p50: f64| measured.floor_p50(mode).map(|f| p50 / f);
    let iceoryx2_vs_floor = over(FloorMode::Event, iox.run.step.p50_us);
    let sockets_vs_floor = over(FloorMode::Socket, uds.run.step.p50_us);
    Ok(SocketsFigure {
        iceoryx2: iox,
        iceoryx2_every: every,
        sockets: uds,
        ratio,
        every_ratio,
        iceoryx2_vs_floor,
        sockets_vs_floor,
    })
}

/// For each placement: the p50 step of the largest fleet of `sockets` over
/// that of the smallest, per transport (none with fewer than two sizes).
pub fn scaling(sockets: &[SocketsFigure]) -> Vec<ScalingFigure> {
    let mut out = Vec::new();
    for pinned in [false, true] {
        let placed = || sockets.iter().filter(|f| f.iceoryx2.pinned == pinned);
        let robots = |f: &SocketsFigure| f.iceoryx2.run.robots;
        let (Some(small), Some(large)) = (placed().min_by_key(|f| robots(f)), placed().max_by_key(|f| robots(f)))
        else {
            continue;
        };
        if robots(small) == robots(large) {
            continue;
        }
        let over = |p50: fn(&SocketsFigure) -> f64| p50(large) / p50(small);
        out.push(ScalingFigure {
            pinned,
            robots: robots(large),
            of_robots: robots(small),
            iceoryx2: over(|f| f.iceoryx2.run.step.p50_us),
            iceoryx2_every: over(|f| f.iceoryx2_every.run.step.p50_us),
            sockets: over(|f| f.sockets.run.step.p50_us),
        });
    }
    out
}

/// Run the whole preset into fresh temporary folders, one job, then one
/// per core (the sweep itself is the `fleet` crate's: [`Host::sweep`]).
pub fn sweep_bench(preset: &str, host: &Host) -> Result<SweepBench> {
    let cores = fleet_core::process::cores();
    let time = |jobs: usize| -> Result<SweepFigure> {
        let out = super::scratch::path(&format!("sweep-{jobs}"));
        let _ = std::fs::remove_dir_all(&out);
        let s = (host.sweep)(preset, jobs, &out);
        let _ = std::fs::remove_dir_all(&out);
        s
    };
    let one = time(1)?;
    let all = time(cores)?;
    let parallel_efficiency = one.seconds / (cores as f64 * all.seconds);
    Ok(SweepBench { one, all, parallel_efficiency })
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

/// Time `runs` whole runs of one cell on this thread, `repeat` times, with
/// the built-in controller and with the shipped behaviour file of the task
/// (`behaviours/TASK.toml`) in turn; the fastest repetition of each counts.
/// Both must run the same steps (the file is the controller as data).
pub fn in_process(
    task: Task,
    comm: CommLevel,
    robots: usize,
    work: u32,
    runs: u32,
    repeat: u32,
) -> Result<InProcessFigure> {
    let params = Params::builtin();
    let file = std::sync::Arc::new(Behaviour::shipped(task.name()).expect("every task has its shipped file"));
    let time = |behaviour: Option<&std::sync::Arc<Behaviour>>| -> Result<(f64, u64)> {
        let sims: Vec<Sim> = (0..runs)
            .map(|run| {
                let mut config = RunConfig::new(&params, task, comm, robots, work, 1, run);
                config.behaviour = behaviour.cloned();
                Sim::new(Setup::new(config, params.clone(), &[])?)
            })
            .collect::<Result<_>>()?;
        // World generation is not part of the loop being measured.
        let start = Instant::now();
        let steps: u64 = sims.into_iter().map(|sim| sim.run().steps as u64 * robots as u64).sum();
        Ok((start.elapsed().as_secs_f64(), steps))
    };
    let (mut seconds, mut file_seconds) = (f64::INFINITY, f64::INFINITY);
    let mut robot_steps = 0;
    for _ in 0..repeat.max(1) {
        let (s, steps) = time(None)?;
        let (fs, file_steps) = time(Some(&file))?;
        ensure!(
            steps == file_steps,
            "{task} {comm}: behaviours/{task}.toml ran {file_steps} robot-steps, the built-in controller {steps}"
        );
        (seconds, file_seconds, robot_steps) = (seconds.min(s), file_seconds.min(fs), steps);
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
        behaviour_seconds: file_seconds,
        behaviour_robot_steps_per_second: robot_steps as f64 / file_seconds,
        behaviour_cost_pct: 100.0 * (file_seconds / seconds - 1.0),
    })
}

/// How a run of the recording benchmark is watched.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Watch {
    /// Neither recorded nor served.
    Off,
    /// Recorded as before the perception slices were left out
    /// (`--record-perception`): the baseline of the recording's cost.
    Baseline,
    /// Recorded as by default (no perception slices).
    Recorded,
    /// Recorded and served live (`--live`), no client connected.
    Live,
    /// Recorded and served live, one client subscribed to every channel.
    Watched,
}

/// Alternate runs of one fleet size without recording, recorded with the
/// perception slices (the baseline: `--record-perception`), recorded as by
/// default, recorded with the live view served, and with it watched by a
/// client: each round
/// runs the same scenarios (seeds 1, 2, ... until `steps` steps are done)
/// in each way in turn; a rate is the round's steps over the wall time of
/// their step loops (start-up excluded, the recording's final catch-up
/// included).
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
    const WAYS: [Watch; 5] = [Watch::Off, Watch::Baseline, Watch::Recorded, Watch::Live, Watch::Watched];
    let mut rates: [Vec<f64>; 5] = Default::default();
    // Messages and bytes recorded, by default and in the baseline.
    let (mut recorded, mut baseline) = ((0, 0), (0, 0));
    let (mut done, mut seen) = (0, 0);
    let params = Params::builtin();
    for k in 0..pairs.max(1) {
        let mut totals = [(0u64, 0f64); 5];
        let mut seed = 1u64;
        while totals[0].0 < steps as u64 {
            let config = RunConfig::new(&params, Task::Forage, CommLevel::Goal, robots, 7, seed, 0);
            let setup = Setup::new(config, params.clone(), &[])?;
            for (w, way) in WAYS.into_iter().enumerate() {
                let port = match way {
                    Watch::Live | Watch::Watched => Some(super::watcher::free_port()?),
                    _ => None,
                };
                let opts = LaunchOptions {
                    fleet_id: Some(format!("b{}-{k}-{seed}-{w}", std::process::id())),
                    pin: pinned,
                    record: if way == Watch::Off { Recording::Off } else { Recording::To(file.clone()) },
                    compression,
                    record_perception: way == Watch::Baseline,
                    live: port.map(|p| std::net::SocketAddr::from(([127, 0, 0, 1], p))),
                    ..LaunchOptions::default()
                };
                let watcher = port.filter(|_| way == Watch::Watched).map(super::watcher::Watcher::start);
                let r = fleet_runner::launch::launch(&setup, &opts);
                seen += watcher.map_or(0, |w| w.finish());
                let r = r?;
                // A run stopped before its first step (Ctrl-C) adds no steps: the
                // round would never end.
                if r.result.steps == 0 {
                    let _ = std::fs::remove_dir_all(&dir);
                    anyhow::bail!("a recording benchmark run was stopped before its first step");
                }
                let t = &mut totals[w];
                t.0 += r.result.steps as u64;
                t.1 += r.wall_seconds;
                let into = match way {
                    Watch::Recorded => Some(&mut recorded),
                    Watch::Baseline => Some(&mut baseline),
                    _ => None,
                };
                if let (Some(rec), Some((messages, bytes))) = (&r.recording, into) {
                    *messages += rec.messages.values().sum::<u64>();
                    *bytes += rec.bytes;
                }
            }
            seed += 1;
        }
        done = totals[0].0;
        for (rate, (s, secs)) in rates.iter_mut().zip(totals) {
            rate.push(s as f64 / secs);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let encodings = if pinned { Vec::new() } else { encodings(robots, steps.min(ENCODING_STEPS))? };
    let [off, base, on, live, watched] = rates.map(median);
    let n = pairs.max(1) as u64;
    let cost = |base: f64, with: f64| if base > 0.0 { 1.0 - with / base } else { 0.0 };
    Ok(RecordingFigure {
        compression: compression.to_string(),
        robots,
        pinned,
        steps: done as u32,
        pairs,
        off_steps_per_second: off,
        baseline_steps_per_second: base,
        baseline_cost: cost(off, base),
        on_steps_per_second: on,
        cost: cost(off, on),
        live_steps_per_second: live,
        watched_steps_per_second: watched,
        live_cost: cost(on, live),
        watched_cost: cost(on, watched),
        watched_messages: seen / n,
        messages: recorded.0 / n,
        bytes: recorded.1 / n,
        baseline_messages: baseline.0 / n,
        baseline_bytes: baseline.1 / n,
        encodings,
    })
}

/// A fleet of `robots` (no communication) with and without depth images,
/// over iceoryx2 and over Unix sockets, in turn; every run must be the
/// same run (the camera changes nothing the controller sees).
pub fn depth_fleet(robots: usize, steps: u32) -> Result<DepthFleetFigure> {
    let plain = bench_run(robots, CommLevel::None, steps)?;
    let camera = fleet_runner::sim::Setup::new(plain.config.clone(), plain.params.clone(), &["depth64".to_string()])?;
    let wait = WaitMode::Event;
    let iceoryx2 = lockstep(&plain, wait, false, None, Notify::Last)?;
    let iceoryx2_image = lockstep(&camera, wait, false, None, Notify::Last)?;
    let sockets = super::uds::lockstep(&plain, false)?;
    let sockets_image = super::uds::lockstep(&camera, false)?;
    for (what, run) in [
        ("with images", &iceoryx2_image.run),
        ("over sockets", &sockets.run),
        ("over sockets with images", &sockets_image.run),
    ] {
        if !run.same_run(&iceoryx2.run) {
            bail!(
                "the depth fleet of {robots} robots {what} ran another run ({} vs {} steps)",
                run.steps,
                iceoryx2.run.steps
            );
        }
    }
    let p50 = |q: &fleet_core::latency::Quantiles| q.p50_us;
    Ok(DepthFleetFigure {
        robots,
        image_bytes: std::mem::size_of::<fleet_core::wire::DepthImage>(),
        image_cost_iceoryx2_us: p50(&iceoryx2_image.run.step) - p50(&iceoryx2.run.step),
        image_cost_sockets_us: p50(&sockets_image.run.step) - p50(&sockets.run.step),
        ratio: p50(&sockets_image.run.step) / p50(&iceoryx2_image.run.step),
        iceoryx2,
        iceoryx2_image,
        sockets,
        sockets_image,
    })
}

/// Steps of the in-process run whose messages the encodings are measured on.
const ENCODING_STEPS: u32 = 1000;
/// Encode each channel's messages again until this much time has passed.
const ENCODING_TIME: std::time::Duration = std::time::Duration::from_millis(100);

/// The bulk channels' messages of an in-process run.
#[derive(Default)]
struct Samples {
    worlds: Vec<fleet_core::wire::WorldState>,
    commands: Vec<fleet_core::wire::Command>,
    radio: Vec<fleet_core::wire::RadioMsg>,
}

impl fleet_runner::sim::StepObserver for Samples {
    fn radio(&mut self, m: &fleet_core::wire::RadioMsg) {
        self.radio.push(*m);
    }
}

/// `/world`, `/commands` and `/radio` of the first `steps` steps of the
/// recording benchmark's first run with `robots` robots, each encoded in
/// JSON and in protobuf: time per message and bytes, raw and after zstd. A
/// radio message's fates are taken as delivered to every other robot (the
/// most a message carries).
fn encodings(robots: usize, steps: u32) -> Result<Vec<EncodingFigure>> {
    use fleet_monitor::recorder::{Encoding, Encodings};
    let params = Params::builtin();
    let mut config = RunConfig::new(&params, Task::Forage, CommLevel::Goal, robots, 7, 1, 0);
    config.max_steps = config.max_steps.min(steps);
    let mut sim = Sim::new(Setup::new(config, params, &[])?)?;
    let mut s = Samples::default();
    let mut state = Box::new(fleet_core::wire::WorldState::EMPTY);
    while !sim.finished() {
        let step = sim.step_observed(&mut s).step;
        s.commands.extend(sim.commands().iter().filter(|c| c.step == step));
        sim.world().fill_state(&mut state);
        s.worlds.push(*state);
    }
    let everyone: Vec<u32> = (0..robots as u32).collect();
    let mut enc = Encodings::default();
    let mut figure =
        |channel: &str, n: usize, one: &mut dyn for<'a> FnMut(&'a mut Encodings, Encoding, usize) -> &'a [u8]| {
            let mut sizes = [(0u64, 0u64); 2];
            let mut ns = [0f64; 2];
            for (k, e) in [Encoding::Json, Encoding::Protobuf].into_iter().enumerate() {
                // The sizes: the messages one after another, in chunks of the recorder's size.
                let mut chunk = Vec::new();
                for i in 0..n {
                    let bytes = one(&mut enc, e, i);
                    sizes[k].0 += bytes.len() as u64;
                    chunk.extend_from_slice(bytes);
                    if chunk.len() >= 1 << 20 || i + 1 == n {
                        sizes[k].1 += fleet_monitor::recorder::zstd_len(&chunk)? as u64;
                        chunk.clear();
                    }
                }
                let (start, mut done) = (Instant::now(), 0u64);
                while start.elapsed() < ENCODING_TIME {
                    for i in 0..n {
                        std::hint::black_box(one(&mut enc, e, i).len());
                    }
                    done += n as u64;
                }
                ns[k] = start.elapsed().as_nanos() as f64 / done.max(1) as f64;
            }
            Ok::<_, anyhow::Error>(EncodingFigure {
                channel: channel.into(),
                messages: n as u64,
                json_ns_per_message: ns[0],
                protobuf_ns_per_message: ns[1],
                json_bytes: sizes[0].0,
                protobuf_bytes: sizes[1].0,
                json_zstd_bytes: sizes[0].1,
                protobuf_zstd_bytes: sizes[1].1,
            })
        };
    let worlds = figure("/world", s.worlds.len(), &mut |enc, e, i| enc.world(e, &s.worlds[i]))?;
    let commands = figure("/commands", s.commands.len(), &mut |enc, e, i| enc.command(e, &s.commands[i]))?;
    let radio = figure("/radio", s.radio.len(), &mut |enc, e, i| {
        let m = &s.radio[i];
        enc.radio(e, m, Some(m.step + 1), [&everyone[..], &[], &[]])
    })?;
    Ok(vec![worlds, commands, radio])
}
