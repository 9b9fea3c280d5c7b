//! The arena process: ground truth on the fleet's iceoryx2 services. This is
//! the edge; the world itself is [`crate::world::World`], unchanged.
//!
//! Lockstep (the default): for step `t` the arena applies the faults planned
//! for `t`, writes every live robot's perception slice into a sample loaned
//! from shared memory, wakes the agents with one tick event, and waits for a
//! command from every live robot, up to a per-step deadline. A robot whose
//! agent misses the deadline is checked with iceoryx2's node monitoring:
//! dead, it is marked failed and the fleet carries on; alive, the arena waits
//! another deadline, and after `--hang-limit` of them marks it failed as
//! hung. Then it applies all commands at once and publishes the world state.
//! The run ends when it completes, times out, or every robot has failed with
//! none to come back (`fleet_arena::outcome::over`, as in-process). The run's
//! result is a pure function of its setup, as in-process.
//!
//! With a monitor (`--monitor`), the arena waits for it to be ready before
//! the first step and never runs more than `MONITOR_WINDOW` steps ahead of
//! what it has recorded; before a planned kill and at the end it lets it
//! catch up completely, so that nothing a killed agent sent is lost. A
//! monitor that dies (or stops making progress for `MONITOR_HANG`) is let
//! go: the run goes on unrecorded.
//!
//! Real-time (`--rate HZ`): the step clock runs at a fixed rate; a command
//! that has not arrived when its step is applied is late, is counted, and the
//! robot keeps its previous command (a motor controller holds its setpoint).

// Robot indices address several parallel tables (world, inputs, missed):
// index loops read better here than zipped iterators.
#![allow(clippy::needless_range_loop)]

use crate::outcome::{over, run_result, scenario_spec};
use crate::scenario::Scenario;
use crate::world::World;
use anyhow::{Context, Result, anyhow};
use clap::Args;
use fleet_core::channels::{
    self, Liveness, MONITOR_WAIT_EVENT, MONITOR_WINDOW, RECORD_EVENT, Role, SHUTDOWN_EVENT, TICK_EVENT, WaitMode,
    event_id, spin_until,
};
use fleet_core::config::Setup;
use fleet_core::latency::{LatencyReport, Profiler, now_ns};
use fleet_core::result::{FaultRecord, REJOINED, RunResult};
use fleet_core::wire::{
    AttractorTruth, Command, ControlKind, EventKind, FailReason, FleetEvent, MAX_ROBOTS, MonitorStatus,
    PROTOCOL_VERSION, Perception, RobotStamps, RobotTruth, StepLatency, WorldState,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

/// The options of the arena process.
#[derive(Args, Debug, Clone)]
pub struct ArenaArgs {
    /// The fleet to run.
    #[arg(long)]
    pub fleet_id: String,
    /// The run setup written by the launcher.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// Per-step deadline in lockstep, in ms: an agent that has not answered
    /// by then is checked for liveness.
    #[arg(long, default_value_t = 1000)]
    pub deadline_ms: u64,
    /// Missed deadlines after which a live but silent agent counts as hung.
    #[arg(long, default_value_t = 10)]
    pub hang_limit: u32,
    /// Real-time mode: run the step clock at this rate (steps per second).
    #[arg(long)]
    pub rate: Option<f64>,
    /// `event` (block on iceoryx2 events) or `spin:MICROS` (poll first).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
    /// How long to wait for every agent to announce itself, in seconds.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// How long to wait for the launcher to carry out a planned kill, in seconds.
    #[arg(long, default_value_t = 10)]
    pub kill_timeout: u64,
    /// A monitor records this fleet: wait until it is ready, and never run
    /// more than MONITOR_WINDOW steps ahead of what it has recorded.
    #[arg(long)]
    pub monitor: bool,
    /// Latency profiling: stamp every slice, publish each step's samples
    /// and report their histograms.
    #[arg(long)]
    pub latency: bool,
}

/// A live monitor that records nothing for this long is let go (long: on a
/// machine busy with other work a low-priority monitor can be slow).
const MONITOR_HANG: Duration = Duration::from_secs(30);
/// How often a waiting arena asks whether the monitor still lives.
const MONITOR_CHECK: Duration = Duration::from_millis(200);

/// What the arena knows of the monitor.
struct MonitorLink {
    ready: bool,
    /// The last step it has recorded entirely.
    recorded: Option<u32>,
    /// Gone, or never asked for: nobody to wait for.
    lost: bool,
}

/// What the arena reports when the run is over (one JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaReport {
    pub result: RunResult,
    /// Stopped before its end (Ctrl-C, or the launcher asked).
    pub stopped: bool,
    pub missed_deadlines: u64,
    pub late_commands: u64,
    pub wall_seconds: f64,
    pub steps_per_second: f64,
    /// With `--latency`: the histograms of every stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<LatencyReport>,
}

fn wall_ns() -> u64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

macro_rules! iox {
    ($e:expr, $what:expr) => {
        $e.map_err(|e| anyhow!("{}: {:?}", $what, e))
    };
}

/// What the arena has heard from agents and the launcher.
struct Inputs {
    fresh: Vec<bool>,
    commands: Vec<Command>,
    /// When each fresh command was received (monotonic ns; profiling only).
    arrived: Vec<u64>,
    /// Latest incarnation announced per robot (`None`: none yet).
    announced: Vec<Option<u32>>,
    killed: Vec<bool>,
    exited: Vec<bool>,
    monitor_exited: bool,
    stop: bool,
    late: u64,
}

/// Run the arena until the run completes, times out, loses every robot for
/// good or is stopped.
pub fn run(args: ArenaArgs) -> Result<ArenaReport> {
    // First: SIGINT and SIGTERM stop the run instead of the process.
    channels::handle_termination();
    let arena_start = Instant::now();
    let startup_end = arena_start + Duration::from_secs(args.startup_timeout);
    let setup = Setup::from_file(&args.setup)?;
    let fleet = args.fleet_id.as_str();
    let c = setup.config.clone();
    let n = c.robots;
    let scenario = Scenario::generate(scenario_spec(&setup), &setup.params).context("cannot generate the world")?;
    let mut world = World::new(&scenario, setup.profiles.clone(), &setup.params)?;

    let node = channels::node(fleet, Role::Arena)?;
    let slice_pubs = (0..n)
        .map(|i| iox!(channels::perception(&node, fleet, i)?.publisher_builder().create(), "slice publisher"))
        .collect::<Result<Vec<_>>>()?;
    let cmd_in = iox!(channels::commands(&node, fleet)?.subscriber_builder().create(), "command subscriber")?;
    let hello_in = iox!(channels::hello(&node, fleet)?.subscriber_builder().create(), "hello subscriber")?;
    let control_in = iox!(channels::control(&node, fleet)?.subscriber_builder().create(), "control subscriber")?;
    let world_out = iox!(channels::world(&node, fleet)?.publisher_builder().create(), "world publisher")?;
    // With profiling: where each step's samples go, and their histograms.
    let mut profiling = match args.latency {
        true => {
            let out = iox!(channels::latency(&node, fleet)?.publisher_builder().create(), "latency publisher")?;
            Some((out, Profiler::new(n)))
        }
        false => None,
    };
    // With profiling: when the step began (the rest is stamped into its sample).
    let mut t_begin = 0u64;
    let events_out = iox!(channels::fleet_events(&node, fleet)?.publisher_builder().create(), "event publisher")?;
    let tick = iox!(channels::tick(&node, fleet)?.notifier_builder().create(), "tick notifier")?;
    let launcher = iox!(channels::to_launcher(&node, fleet)?.notifier_builder().create(), "launcher notifier")?;
    let to_monitor = match args.monitor {
        true => Some(iox!(channels::to_monitor(&node, fleet)?.notifier_builder().create(), "monitor notifier")?),
        false => None,
    };
    let tell_monitor = |id: usize| -> Result<()> {
        if let Some(n) = &to_monitor {
            iox!(n.notify_with_custom_event_id(event_id(id)), "wake the monitor")?;
        }
        Ok(())
    };
    let wake = iox!(channels::to_arena(&node, fleet)?.listener_builder().create(), "arena listener")?;
    let status_in = match args.monitor {
        true => Some(iox!(
            channels::monitor_status(&node, fleet)?.subscriber_builder().create(),
            "monitor status subscriber"
        )?),
        false => None,
    };
    let emit = |kind: EventKind, step: u32, robot: usize, value: u32, reason: u8| -> Result<()> {
        let ev = FleetEvent { wall_ns: wall_ns(), ..FleetEvent::new(kind, step, robot, value, reason) };
        iox!(events_out.send_copy(ev), "publish an event")?;
        iox!(launcher.notify(), "notify the launcher")?;
        Ok(())
    };
    let publish_world = |world: &World| -> Result<()> {
        // SAFETY: WorldState is plain numbers; all-zero bytes are a valid value.
        let mut state = unsafe { channels::loan_zeroed(&world_out) }?;
        fill_world_state(world, state.payload_mut());
        iox!(state.send(), "publish the world state")?;
        Ok(())
    };

    let mut inputs = Inputs {
        fresh: vec![false; n],
        commands: vec![Command::IDLE; n],
        arrived: vec![0; n],
        announced: vec![None; n],
        killed: vec![false; n],
        exited: vec![false; n],
        monitor_exited: false,
        stop: false,
        late: 0,
    };
    let pump = |inputs: &mut Inputs, t: u32, world: &World| -> Result<()> {
        while let Some(s) = iox!(cmd_in.receive(), "receive a command")? {
            let cmd = *s.payload();
            let i = cmd.robot as usize;
            if i < n && cmd.step == t && !world.robots()[i].failed && !inputs.fresh[i] {
                inputs.commands[i] = cmd;
                inputs.fresh[i] = true;
                if args.latency {
                    inputs.arrived[i] = now_ns();
                }
            } else if i < n && cmd.step < t && args.rate.is_some() {
                inputs.late += 1;
            }
        }
        while let Some(s) = iox!(hello_in.receive(), "receive a hello")? {
            let h = *s.payload();
            let i = h.robot as usize;
            if h.protocol != PROTOCOL_VERSION {
                eprintln!(
                    "arena: robot {i}'s agent speaks protocol {}, this arena {PROTOCOL_VERSION}; ignored",
                    h.protocol
                );
                continue;
            }
            if i < n && inputs.announced[i].is_none_or(|k| h.incarnation > k) {
                inputs.announced[i] = Some(h.incarnation);
            }
        }
        while let Some(s) = iox!(control_in.receive(), "receive a control message")? {
            let m = *s.payload();
            let i = m.robot as usize;
            match m.kind {
                k if k == ControlKind::Killed as u8 && i < n => inputs.killed[i] = true,
                k if k == ControlKind::AgentExited as u8 && i < n => inputs.exited[i] = true,
                k if k == ControlKind::Stop as u8 => inputs.stop = true,
                k if k == ControlKind::MonitorExited as u8 => inputs.monitor_exited = true,
                _ => {}
            }
        }
        Ok(())
    };
    // Wait for input up to `until` (on the one listener every input wakes);
    // false when SIGINT or SIGTERM has asked the run to stop (a signal that
    // ends a wait is seen by the next one). Any other signal (a debugger
    // attaching, say) only interrupts the wait.
    let wait = |until: Instant| -> Result<bool> {
        if channels::termination_requested() {
            return Ok(false);
        }
        let timeout = until.saturating_duration_since(Instant::now());
        if let WaitMode::SpinThenBlock(budget) = args.wait
            && spin_until(budget.min(timeout), || cmd_in.has_samples().unwrap_or(false))
        {
            // The notification is left unread: while it is, the agents'
            // next notifications cost no system call (iceoryx2 sends one
            // only to a listener that has read the last), and the one
            // blocking wait it shortens, once spinning fails, is harmless.
            return Ok(true);
        }
        channels::wait_on(&wake, timeout, |_| {})?;
        Ok(true)
    };

    // Wait until the monitor is ready (`need` None) or has recorded step
    // `need`; let it go if it dies or stops making progress.
    let sync = |link: &mut MonitorLink, inputs: &mut Inputs, need: Option<u32>, t: u32, world: &World| -> Result<()> {
        let Some(status_in) = &status_in else { return Ok(()) };
        // Start-up, agents and monitor together, takes at most --startup-timeout.
        let mut last_progress = match need {
            None => arena_start,
            Some(_) => Instant::now(),
        };
        let mut last_check = Instant::now();
        let patience = if need.is_none() { Duration::from_secs(args.startup_timeout) } else { MONITOR_HANG };
        loop {
            let before = link.recorded;
            while let Some(s) = iox!(status_in.receive(), "receive the monitor's status")? {
                let st: MonitorStatus = *s.payload();
                link.ready |= st.ready == 1;
                link.recorded = (st.recorded != MonitorStatus::NOTHING).then_some(st.recorded);
            }
            if link.lost {
                return Ok(());
            }
            let done = match need {
                None => link.ready,
                Some(k) => link.recorded.is_some_and(|r| r >= k),
            };
            if done {
                return Ok(());
            }
            if link.recorded != before {
                last_progress = Instant::now();
            }
            let why = if inputs.monitor_exited {
                Some("exited".to_string())
            } else if last_check.elapsed() >= MONITOR_CHECK {
                last_check = Instant::now();
                match channels::liveness(fleet, Role::Monitor)? {
                    Liveness::Dead => Some("died".to_string()),
                    // Before it is ready, an absent monitor may not have started yet.
                    Liveness::Absent if need.is_none() && last_progress.elapsed() < patience => None,
                    Liveness::Absent => Some("is gone".to_string()),
                    Liveness::Alive { .. } if last_progress.elapsed() >= patience => Some(match need {
                        None => format!("was not ready within {} s", patience.as_secs()),
                        Some(_) => format!("recorded nothing for {} s", patience.as_secs()),
                    }),
                    Liveness::Alive { .. } => None,
                }
            } else {
                None
            };
            if let Some(why) = why {
                eprintln!("arena: the monitor {why}; the run goes on unrecorded");
                link.lost = true;
                emit(EventKind::MonitorLost, t, 0, 0, 0)?;
                return Ok(());
            }
            tell_monitor(MONITOR_WAIT_EVENT)?;
            if !wait(Instant::now() + Duration::from_millis(50))? {
                // Interrupted: the end still waits for the monitor, without a wake-up.
                std::thread::sleep(Duration::from_millis(5));
            }
            pump(inputs, t, world)?;
        }
    };
    let mut link = MonitorLink { ready: false, recorded: None, lost: status_in.is_none() };

    let mut faults: Vec<FaultRecord> = Vec::new();
    let fail = |world: &mut World, faults: &mut Vec<FaultRecord>, i: usize, step: u32, reason: FailReason| {
        if world.robots()[i].failed {
            return Ok(());
        }
        world.fail_robot(i);
        faults.push(FaultRecord { robot: i, step, event: reason.name().into() });
        emit(EventKind::RobotFailed, step, i, 0, reason as u8)
    };
    let mut missed_total = 0u64;

    // Start-up: every agent announces itself (those planned to die during
    // start-up are not waited for).
    let doomed = |i: usize| c.faults.kills.iter().any(|k| k.robot == i && k.step == 0);
    let mut stopped = false;
    loop {
        pump(&mut inputs, 0, &world)?;
        if inputs.stop {
            stopped = true;
            break;
        }
        if (0..n).all(|i| doomed(i) || inputs.announced[i].is_some()) || Instant::now() >= startup_end {
            break;
        }
        if !wait(startup_end.min(Instant::now() + Duration::from_millis(100)))? {
            stopped = true;
            break;
        }
    }
    // A fleet stopped during start-up has no robot that failed to start.
    for i in (0..n).filter(|_| !stopped) {
        if !doomed(i) && inputs.announced[i].is_none() {
            eprintln!("arena: robot {i}'s agent did not announce itself within {} s", args.startup_timeout);
            fail(&mut world, &mut faults, i, 0, FailReason::NeverStarted)?;
        }
    }
    sync(&mut link, &mut inputs, None, 0, &world)?;
    // Incarnation each robot runs now.
    let mut incarnation = vec![0u32; n];
    publish_world(&world)?;
    emit(EventKind::Started, 0, 0, n as u32, 0)?;

    let start = Instant::now();
    let period = args.rate.map(|hz| Duration::from_secs_f64(1.0 / hz));
    let mut next_tick = Instant::now();
    let deadline = Duration::from_millis(args.deadline_ms.max(1));
    let mut missed = vec![0u32; n];
    let mut allocations = fleet_core::alloc::LoopCount::from_env();

    while !stopped && !over(&world, &c) {
        let t = world.step_count() + 1;
        pump(&mut inputs, t, &world)?;
        if inputs.stop {
            stopped = true;
            break;
        }
        if !link.lost && t > MONITOR_WINDOW && link.recorded.is_none_or(|r| r < t - MONITOR_WINDOW) {
            sync(&mut link, &mut inputs, Some(t - MONITOR_WINDOW), t, &world)?;
        }
        // Planned kills, carried out by the launcher once the monitor has
        // everything the agent sent.
        for k in c.faults.kills_at(t) {
            let i = k.robot;
            sync(&mut link, &mut inputs, Some(t - 1), t, &world)?;
            inputs.killed[i] = false;
            emit(EventKind::KillRequest, k.step, i, 0, 0)?;
            let until = Instant::now() + Duration::from_secs(args.kill_timeout);
            while !inputs.killed[i] && Instant::now() < until {
                if !wait(until)? {
                    stopped = true;
                    break;
                }
                pump(&mut inputs, t, &world)?;
            }
            if !inputs.killed[i] {
                eprintln!("arena: the launcher did not confirm the kill of robot {i}; the robot is stopped regardless");
            }
            // A robot already down (it died on its own) still counts as killed by the plan.
            faults.push(FaultRecord { robot: i, step: k.step, event: FailReason::Killed.name().into() });
            if !world.robots()[i].failed {
                world.fail_robot(i);
                emit(EventKind::RobotFailed, t, i, 0, FailReason::Killed as u8)?;
            }
        }
        let rejoin = |world: &mut World, faults: &mut Vec<FaultRecord>, i: usize, incarnation: u32| {
            world.restore_robot(i);
            faults.push(FaultRecord { robot: i, step: t, event: REJOINED.into() });
            emit(EventKind::RobotRejoined, t, i, incarnation, 0)
        };
        // Planned rejoins: wait for the restarted agent.
        for i in c.faults.rejoins_at(t) {
            let want = incarnation[i] + 1;
            let until = Instant::now() + Duration::from_secs(args.startup_timeout);
            while inputs.announced[i].is_none_or(|k| k < want) && Instant::now() < until {
                if !wait(until)? {
                    stopped = true;
                    break;
                }
                pump(&mut inputs, t, &world)?;
            }
            match inputs.announced[i] {
                Some(k) if k >= want => {
                    incarnation[i] = k;
                    missed[i] = 0;
                    rejoin(&mut world, &mut faults, i, k)?;
                }
                _ => eprintln!("arena: robot {i}'s restarted agent did not announce itself; it stays down"),
            }
        }
        // Unplanned restarts: a failed robot whose agent announced a new incarnation.
        for i in 0..n {
            if let Some(k) = inputs.announced[i].filter(|&k| k > incarnation[i])
                && world.robots()[i].failed
                && !c.faults.awaiting_rejoin(i, t)
            {
                incarnation[i] = k;
                missed[i] = 0;
                rejoin(&mut world, &mut faults, i, k)?;
            }
        }
        if stopped {
            break;
        }

        // Publish the slices, then wake every agent at once.
        if profiling.is_some() {
            t_begin = now_ns();
        }
        for (i, publisher) in slice_pubs.iter().enumerate() {
            inputs.fresh[i] = false;
            if world.robots()[i].failed {
                continue;
            }
            // SAFETY: Perception is plain numbers; all-zero bytes are a valid value.
            let mut slice = unsafe { channels::loan_zeroed(publisher) }?;
            let p: &mut Perception = slice.payload_mut();
            world.perceive(i, p);
            if args.latency {
                p.t_published = now_ns();
            }
            iox!(slice.send(), "publish a slice")?;
        }
        iox!(tick.notify_with_custom_event_id(event_id(TICK_EVENT)), "tick")?;

        // Collect the commands.
        let step_end = period.map(|p| {
            next_tick += p;
            next_tick
        });
        let mut step_deadline = Instant::now() + deadline;
        loop {
            pump(&mut inputs, t, &world)?;
            if inputs.stop {
                stopped = true;
                break;
            }
            for i in 0..n {
                if inputs.exited[i] && !inputs.fresh[i] {
                    inputs.exited[i] = false;
                    fail(&mut world, &mut faults, i, t, FailReason::Died)?;
                }
            }
            let pending = (0..n).any(|i| !world.robots()[i].failed && !inputs.fresh[i]);
            if !pending && step_end.is_none() {
                break;
            }
            let until = match step_end {
                Some(end) => end.min(step_deadline),
                None => step_deadline,
            };
            if Instant::now() >= until {
                if step_end.is_some_and(|end| Instant::now() >= end) {
                    break; // real time: the step is applied with what has arrived
                }
                for i in 0..n {
                    if world.robots()[i].failed || inputs.fresh[i] {
                        continue;
                    }
                    match channels::liveness(fleet, Role::Agent(i))? {
                        Liveness::Alive { .. } => {
                            missed[i] += 1;
                            missed_total += 1;
                            if let Some((_, p)) = profiling.as_mut() {
                                p.missed(i);
                            }
                            emit(EventKind::DeadlineMissed, t, i, missed[i], 0)?;
                            if missed[i] >= args.hang_limit {
                                fail(&mut world, &mut faults, i, t, FailReason::Hung)?;
                            }
                        }
                        Liveness::Dead | Liveness::Absent => {
                            // The launcher removes what it left in iceoryx2.
                            fail(&mut world, &mut faults, i, t, FailReason::Died)?;
                        }
                    }
                }
                step_deadline = Instant::now() + deadline;
                continue;
            }
            if !pending {
                // Real time, every command in: wait out the period.
                std::thread::sleep(until.saturating_duration_since(Instant::now()));
                continue;
            }
            if !wait(until)? {
                stopped = true;
                break;
            }
        }
        if stopped {
            break;
        }
        if period.is_some() {
            for i in 0..n {
                if !world.robots()[i].failed && !inputs.fresh[i] {
                    inputs.late += 1;
                    if let Some((_, p)) = profiling.as_mut() {
                        p.missed(i);
                    }
                    emit(EventKind::LateCommand, t, i, 0, 0)?;
                }
            }
        }
        world.step(&inputs.commands);
        if let Some((out, p)) = profiling.as_mut() {
            let t_applied = now_ns();
            // SAFETY: StepLatency is plain numbers; all-zero bytes are a valid value.
            let mut sample = unsafe { channels::loan_zeroed(out) }?;
            let stamps: &mut StepLatency = sample.payload_mut();
            stamps.t_begin = t_begin;
            stamps.t_applied = t_applied;
            stamps.step = t;
            stamps.n_robots = n as u32;
            for i in 0..n {
                let c = &inputs.commands[i];
                stamps.robots[i] = match inputs.fresh[i] {
                    true => RobotStamps {
                        t_published: c.t_published,
                        t_received: c.t_received,
                        t_computed: c.t_computed,
                        t_sent: c.t_sent,
                        t_arrived: inputs.arrived[i],
                    },
                    false => RobotStamps::default(),
                };
            }
            p.record(stamps);
            iox!(sample.send(), "publish a latency sample")?;
        }
        publish_world(&world)?;
        if !link.lost {
            tell_monitor(RECORD_EVENT)?;
        }
        allocations.step();
    }
    allocations.report("arena");

    let finished_kind = if stopped { EventKind::Stopped } else { EventKind::Finished };
    emit(finished_kind, world.step_count(), 0, world.completed() as u32, 0)?;
    // The agents' last messages must reach the monitor before they exit.
    sync(&mut link, &mut inputs, Some(world.step_count()), world.step_count(), &world)?;
    let _ = tick.notify_with_custom_event_id(event_id(SHUTDOWN_EVENT));
    let wall = start.elapsed().as_secs_f64();
    Ok(ArenaReport {
        result: run_result(&setup, &scenario, &world, &faults),
        stopped,
        missed_deadlines: missed_total,
        late_commands: inputs.late,
        wall_seconds: wall,
        steps_per_second: if wall > 0.0 { world.step_count() as f64 / wall } else { 0.0 },
        latency: profiling.map(|(_, p)| p.report()),
    })
}

/// Copy the world into a world-state payload.
pub fn fill_world_state(world: &World, out: &mut WorldState) {
    out.digest = world.digest();
    out.step = world.step_count();
    out.n_robots = world.robots().len().min(MAX_ROBOTS) as u32;
    out.completed = world.completed() as u8;
    out.removed = world.removed();
    if let Some(g) = world.grid() {
        out.grazed = g.grazed();
        out.grazable = g.grazable();
    }
    for (slot, r) in out.robots.iter_mut().zip(world.robots()) {
        *slot = RobotTruth {
            position: r.position.into(),
            heading: r.heading.into(),
            state: r.state as u8,
            failed: r.failed as u8,
            _pad: [0; 2],
            attached: r.attached,
        };
    }
    out.n_attractors = world.attractors().len().min(out.attractors.len()) as u32;
    for (slot, a) in out.attractors.iter_mut().zip(world.attractors()) {
        *slot = AttractorTruth {
            position: a.position.into(),
            mass: a.mass,
            active: a.active as u8,
            _pad: [0; 3],
            carriers: a.carriers,
        };
    }
}

/// The thin `main` of the `arena` binary and of `fleet arena`: run, print
/// the report as one JSON line, map errors to a message and exit code 1.
pub fn main_with(args: ArenaArgs) -> std::process::ExitCode {
    fleet_core::process::exit_with("arena", run(args).map(Some))
}
