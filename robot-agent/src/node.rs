//! The robot-agent process: one robot's controller on the fleet's iceoryx2
//! services. This is the edge; the controller itself is
//! [`crate::controller`], unchanged.
//!
//! Each step: wake on the arena's tick (blocking on its listener, so no core
//! spins unless `--wait spin:US` asks for it), take this robot's perception slice, read
//! the radio messages of step `t - 1 - delay` through the same pure
//! [`crate::radio::receive`] the in-process runner uses, tick the controller,
//! publish the radio message, then the command, then notify the arena. When
//! idle it checks, a few times a second, that the arena is alive, and exits
//! with a message when it is not.

use crate::controller::Controller;
use crate::radio::{RadioRing, Receiver, receive};
use anyhow::{Result, bail};
use clap::Args;
use fleet_core::channels::{self, Liveness, Role, SHUTDOWN_EVENT, WaitMode, event_id, spin_until};
use fleet_core::config::Setup;
use fleet_core::latency::now_ns;
use fleet_core::seed::robot_noise;
use fleet_core::wire::{Hello, MAX_ROBOTS, PROTOCOL_VERSION, RadioMsg};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often an agent repeats its announcement until the arena answers.
const ANNOUNCE_INTERVAL: Duration = Duration::from_millis(20);

/// How a test agent misbehaves (the `--misbehave` test hook).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Misbehave {
    /// Abort the process when the slice of this step arrives.
    CrashAt(u32),
    /// Stop answering (but stay alive) from this step on.
    HangAt(u32),
    /// Work normally, but ignore the shutdown, SIGTERM and SIGINT, and the
    /// arena's death: only SIGKILL ends it.
    Stubborn,
    /// Open everything, then never announce itself: a start-up that does
    /// not end (only SIGKILL ends it).
    Silent,
}

impl std::str::FromStr for Misbehave {
    type Err = String;
    /// `crash@STEP`, `hang@STEP`, `stubborn` or `silent`.
    fn from_str(s: &str) -> Result<Misbehave, String> {
        match s {
            "stubborn" => return Ok(Misbehave::Stubborn),
            "silent" => return Ok(Misbehave::Silent),
            _ => {}
        }
        let (what, step) = s.split_once('@').ok_or_else(|| format!("'{s}' is not crash@STEP or hang@STEP"))?;
        let step = step.parse().map_err(|_| format!("'{step}' in '{s}' is not a step"))?;
        match what {
            "crash" => Ok(Misbehave::CrashAt(step)),
            "hang" => Ok(Misbehave::HangAt(step)),
            _ => Err(format!("'{what}' in '{s}' is neither crash nor hang")),
        }
    }
}

/// The options of one robot-agent process.
#[derive(Args, Debug, Clone)]
pub struct AgentArgs {
    /// The fleet to join.
    #[arg(long)]
    pub fleet_id: String,
    /// The run setup written by the launcher.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// Which robot this agent drives.
    #[arg(long)]
    pub robot: usize,
    /// 0 for the robot's first agent, then 1, 2, ... for restarts.
    #[arg(long, default_value_t = 0)]
    pub incarnation: u32,
    /// `event` (block on iceoryx2 events) or `spin:MICROS` (poll first).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
    /// How often an idle agent checks that the arena is alive, in ms.
    #[arg(long, default_value_t = 200)]
    pub liveness_ms: u64,
    /// How long to wait for the arena's first step, in seconds.
    #[arg(long, default_value_t = 60)]
    pub startup_timeout: u64,
    /// Stamp every command with the monotonic clock (latency profiling).
    #[arg(long)]
    pub latency: bool,
    /// Test hook: a deliberately misbehaving agent (`crash@STEP`,
    /// `hang@STEP`, `stubborn`).
    #[arg(long, hide = true)]
    pub misbehave: Option<Misbehave>,
}

/// Run one agent until the arena says the run is over (Ok), the arena dies
/// (an error naming it), or the process is interrupted (Ok).
pub fn run(args: AgentArgs) -> Result<()> {
    // First: SIGINT and SIGTERM end the loop, not the process.
    channels::handle_termination();
    let setup = Setup::from_file(&args.setup)?;
    let c = &setup.config;
    let robot = args.robot;
    if robot >= c.robots || robot >= MAX_ROBOTS {
        bail!("robot {robot} is not in this fleet of {} robots", c.robots);
    }
    let fleet = args.fleet_id.as_str();
    let node = channels::node(fleet, Role::Agent(robot))?;
    let slices = channels::perception(&node, fleet, robot)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to robot {robot}'s slices: {e:?}"))?;
    let commands =
        channels::commands(&node, fleet)?.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let radio = channels::radio(&node, fleet)?;
    let radio_out = radio.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let radio_in = radio.subscriber_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let hello = channels::hello(&node, fleet)?.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let tick = channels::tick(&node, fleet)?.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let to_arena =
        channels::to_arena(&node, fleet)?.notifier_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;

    let profile = &setup.profiles[robot];
    let noise = robot_noise(c.seed, c.run, robot as u32, args.incarnation);
    let mut controller = Controller::with_noise_seed(robot as u32, c.task, c.comm, noise, profile, &setup.params);
    let mut ring = RadioRing::new();
    let mut inbox: Vec<RadioMsg> = Vec::with_capacity(MAX_ROBOTS);

    let me = Hello {
        robot: robot as u32,
        incarnation: args.incarnation,
        pid: std::process::id(),
        protocol: PROTOCOL_VERSION,
    };
    // The arena may not be subscribed yet: announce until its first slice arrives.
    let announce = || -> Result<()> {
        hello.send_copy(me).map_err(|e| anyhow::anyhow!("cannot announce robot {robot} to the arena: {e:?}"))?;
        to_arena.notify_with_custom_event_id(event_id(robot)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok(())
    };
    if args.misbehave == Some(Misbehave::Silent) {
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
    announce()?;

    // The only wait: the tick listener, with a timeout for whichever comes
    // first of the next liveness check and the next announcement.
    let idle = Duration::from_millis(args.liveness_ms.max(10));
    let mut next_check = Instant::now() + idle;
    let mut next_announce = Some(Instant::now() + ANNOUNCE_INTERVAL);
    let started = Instant::now();
    let mut seen_arena = false;
    let mut last_step = 0u32;
    let mut last_slice = Instant::now();
    let stubborn = args.misbehave == Some(Misbehave::Stubborn);
    // SIGINT or SIGTERM ends the agent (this call also installs their handlers).
    let ending = || channels::termination_requested() && !stubborn;
    let _ = ending();
    let mut allocations = fleet_core::alloc::LoopCount::from_env();
    let who = format!("robot-agent {robot}");
    // A restarted agent hears nothing published before the step it rejoins in.
    let mut since: Option<u32> = (args.incarnation == 0).then_some(0);

    loop {
        let mut shutdown = false;
        let ready_early = match args.wait {
            WaitMode::SpinThenBlock(budget) => spin_until(budget, || slices.has_samples().unwrap_or(false)),
            WaitMode::Event => false,
        };
        let on_tick = |id| shutdown |= id == event_id(SHUTDOWN_EVENT);
        // A slice found by spinning leaves its notification unread: while it
        // is, the arena's next ticks cost it no system call, and the one
        // blocking wait it shortens (after a spin that found nothing) only
        // loops once more. A shutdown comes without a slice, so it is
        // always read by a wait.
        if !ready_early {
            // A signal that ends this wait is seen here on the next turn.
            if ending() {
                break;
            }
            let until = next_announce.map_or(next_check, |a| a.min(next_check));
            channels::wait_on(&tick, until.saturating_duration_since(Instant::now()), on_tick)
                .map_err(|e| anyhow::anyhow!("waiting for the arena failed: {e}"))?;
        }
        if shutdown && !stubborn {
            break;
        }
        let now = Instant::now();
        let check = now >= next_check;
        if check {
            next_check = now + idle;
        }
        if next_announce.is_some_and(|a| now >= a) {
            next_announce = Some(now + ANNOUNCE_INTERVAL);
            announce()?;
        }
        while let Some(sample) = slices.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            let t_received = if args.latency { now_ns() } else { 0 };
            let p = sample.payload();
            if p.step <= last_step {
                continue;
            }
            seen_arena = true;
            last_slice = now;
            next_announce = None;
            last_step = p.step;
            match args.misbehave {
                Some(Misbehave::CrashAt(s)) if p.step >= s => std::process::abort(),
                Some(Misbehave::HangAt(s)) if p.step >= s => loop {
                    std::thread::sleep(Duration::from_secs(3600));
                },
                _ => {}
            }
            let since = *since.get_or_insert(p.step);
            while let Some(m) = radio_in.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
                let _ = ring.insert(*m.payload());
            }
            let deg = c.degradation_at(p.step);
            let rx = Receiver { robot: robot as u32, position: p.position.into(), range: profile.comm_range, since };
            receive(c.seed, &deg, &rx, ring.readable(p.step, deg.delay), &mut inbox);
            let mut out = controller.tick(p, &inbox);
            if args.latency {
                out.command.t_published = p.t_published;
                out.command.t_received = t_received;
                out.command.t_computed = now_ns();
            }
            if let Some(m) = out.message {
                radio_out.send_copy(m).map_err(|e| anyhow::anyhow!("cannot send on the radio: {e:?}"))?;
            }
            let cmd = commands.loan_uninit().map_err(|e| anyhow::anyhow!("{e:?}"))?;
            if args.latency {
                out.command.t_sent = now_ns();
            }
            cmd.write_payload(out.command).send().map_err(|e| anyhow::anyhow!("cannot send the command: {e:?}"))?;
            to_arena.notify_with_custom_event_id(event_id(robot)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            allocations.step();
        }
        // Only an idle agent asks after the arena: listing nodes is not free,
        // and a fleet that steps is alive.
        if check && last_slice.elapsed() >= idle && !stubborn {
            match channels::liveness(fleet, Role::Arena)? {
                Liveness::Alive { .. } => seen_arena = true,
                Liveness::Dead => bail!("the arena of fleet '{fleet}' died; robot-agent {robot} exits"),
                Liveness::Absent if seen_arena => {
                    bail!("the arena of fleet '{fleet}' is gone; robot-agent {robot} exits")
                }
                Liveness::Absent if started.elapsed() > Duration::from_secs(args.startup_timeout) => {
                    bail!("no arena for fleet '{fleet}' after {} s; robot-agent {robot} exits", args.startup_timeout)
                }
                Liveness::Absent => {}
            }
        }
    }
    allocations.report(&who);
    Ok(())
}

/// The thin `main` of the `robot-agent` binary and of `fleet robot-agent`.
pub fn main_with(args: AgentArgs) -> std::process::ExitCode {
    fleet_core::process::exit_with::<()>("robot-agent", run(args).map(|()| None))
}
