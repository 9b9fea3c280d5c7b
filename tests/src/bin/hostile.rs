//! A hostile agent for the tests: the built-in agent of its robot (it
//! drives its own robot as the built-in one does), that also misbehaves on
//! the wire as a stranger's program might. `fleet run --agent-command
//! "hostile MODE"` starts it; the launcher appends the agent's arguments.
//!
//! MODE is one of:
//! - `hello-as:R@T`: from step T on, every step, a `Hello` in robot R's
//!   name for incarnation T (a spoofed announcement);
//! - `command-as:R@T`: from step T on, every step, a command in robot R's
//!   name for the step, sent before its own (an impersonation);
//! - `radio-as:R@T`: from step T on, every step, a radio message in robot
//!   R's name;
//! - `arena-as:R@T`: from step T on, every step, what only the arena
//!   publishes: robot R's perception slice for a step far ahead, a kill
//!   request for robot R, and a world state;
//! - `fork`: at its first step it forks a child that runs no program and
//!   never ends, holding everything the agent holds;
//! - `fuzz:SEED@T`: at step T, 1,000 payloads drawn from ChaCha8(SEED)
//!   (commands, hellos and radio messages, in other robots' names or
//!   malformed), then it dies (aborts) before answering;
//! - `die@T`: it dies (aborts) at step T before answering: what `fuzz`
//!   is compared with.
//!
//! It says `hostile: process PID` on stderr first, for the tests to name it.

use anyhow::{Context, Result};
use clap::Parser;
use fleet_agent::brain::Brain;
use fleet_agent::control::{Control, Output};
use fleet_agent::node::{AgentArgs, main_with_controller};
use fleet_core::channels::{self, Publisher, Role};
use fleet_core::config::Setup;
use fleet_core::wire::{Command, EventKind, FleetEvent, Hello, PROTOCOL_VERSION, Perception, RadioMsg, WorldState};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

#[derive(Parser)]
#[command(name = "hostile")]
struct Cli {
    /// What it does besides driving its robot (see the module's docs).
    mode: Mode,
    #[command(flatten)]
    args: AgentArgs,
}

#[derive(Clone, Copy, Debug)]
enum Mode {
    HelloAs { robot: u32, from: u32 },
    CommandAs { robot: u32, from: u32 },
    RadioAs { robot: u32, from: u32 },
    ArenaAs { robot: u32, from: u32 },
    Fork,
    Fuzz { seed: u64, at: u32 },
    Die { at: u32 },
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Mode, String> {
        if s == "fork" {
            return Ok(Mode::Fork);
        }
        let bad = || format!("'{s}' is not a mode of the hostile agent");
        let (what, at) = s.split_once('@').ok_or_else(bad)?;
        let at: u32 = at.parse().map_err(|_| bad())?;
        let (kind, arg) = what.split_once(':').unwrap_or((what, ""));
        let robot = || arg.parse::<u32>().map_err(|_| bad());
        Ok(match kind {
            "hello-as" => Mode::HelloAs { robot: robot()?, from: at },
            "command-as" => Mode::CommandAs { robot: robot()?, from: at },
            "radio-as" => Mode::RadioAs { robot: robot()?, from: at },
            "arena-as" => Mode::ArenaAs { robot: robot()?, from: at },
            "fuzz" => Mode::Fuzz { seed: arg.parse().map_err(|_| bad())?, at },
            "die" => Mode::Die { at },
            _ => return Err(bad()),
        })
    }
}

/// The hostile's own ports, beside the agent's: a node of its own in the
/// same process (so the same process, and session, sends).
struct Wire {
    commands: Publisher<Command>,
    hello: Publisher<Hello>,
    radio: Publisher<RadioMsg>,
    /// With `arena-as`: the arena's ports, a second publisher on each.
    arena: Option<ArenaWire>,
    _node: iceoryx2::prelude::Node<channels::Ipc>,
}

struct ArenaWire {
    slices: Publisher<Perception>,
    events: Publisher<FleetEvent>,
    world: Publisher<WorldState>,
}

impl Wire {
    fn open(fleet: &str, robot: usize, mode: Mode) -> Result<Wire> {
        let node = channels::node(fleet, Role::Agent(robot))?;
        let arena = match mode {
            Mode::ArenaAs { robot: r, .. } => Some(ArenaWire {
                slices: channels::publisher(&channels::perception(&node, fleet, r as usize)?)?,
                events: channels::publisher(&channels::fleet_events(&node, fleet)?)?,
                world: channels::publisher(&channels::world(&node, fleet)?)?,
            }),
            _ => None,
        };
        Ok(Wire {
            commands: channels::publisher(&channels::commands(&node, fleet)?)?,
            hello: channels::publisher(&channels::hello(&node, fleet)?)?,
            radio: channels::publisher(&channels::radio(&node, fleet)?)?,
            arena,
            _node: node,
        })
    }
}

struct Hostile {
    brain: Brain,
    mode: Mode,
    wire: Wire,
    robot: u32,
    robots: u32,
    forked: bool,
}

impl Hostile {
    fn send_command(&self, c: Command) {
        let _ = self.wire.commands.send_copy(c);
    }

    /// 1,000 payloads from ChaCha8(`seed`) at step `t`: none is this
    /// robot's command for a step to come (that one it may send), so the
    /// world must go on as if it had died at `t`.
    fn fuzz(&self, seed: u64, t: u32) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = self.robots;
        for _ in 0..1000 {
            let other = |rng: &mut ChaCha8Rng| {
                let r = rng.random_range(0..n.max(2) + 2);
                if r == self.robot { (r + 1) % n.max(1) } else { r }
            };
            let step = match rng.random_range(0..4) {
                0 => t,
                1 => t + rng.random_range(0..4),
                2 => rng.random::<u32>(),
                _ => u32::MAX - rng.random_range(0..64),
            };
            let f = |rng: &mut ChaCha8Rng| match rng.random_range(0..5) {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => -1e30,
                _ => rng.random_range(-100.0..100.0),
            };
            match rng.random_range(0..3) {
                0 => self.send_command(Command {
                    step,
                    robot: other(&mut rng),
                    velocity: [f(&mut rng), f(&mut rng)],
                    state: rng.random::<u8>(),
                    radio: rng.random::<u8>(),
                    target: rng.random_range(-2..20),
                    ..Command::IDLE
                }),
                1 => {
                    // In any robot's name, its own too (a later incarnation it is not).
                    let robot = rng.random_range(0..n + 2);
                    let incarnation = match rng.random_range(0..3) {
                        0 => rng.random_range(1..4),
                        1 => step,
                        _ => u32::MAX,
                    };
                    let protocol = if rng.random_range(0..4) == 0 { rng.random::<u32>() } else { PROTOCOL_VERSION };
                    let _ = self.wire.hello.send_copy(Hello {
                        robot,
                        incarnation,
                        pid: rng.random::<u32>(),
                        protocol,
                        flags: rng.random::<u32>(),
                    });
                }
                _ => {
                    let _ = self.wire.radio.send_copy(RadioMsg {
                        step,
                        sender: other(&mut rng),
                        position: [f(&mut rng), f(&mut rng)],
                        goal: [f(&mut rng), f(&mut rng)],
                        busy: rng.random::<u8>() % 3,
                        has_goal: rng.random::<u8>() % 3,
                        _pad: [0; 2],
                    });
                }
            }
        }
    }
}

impl Control for Hostile {
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        let t = p.step;
        match self.mode {
            Mode::HelloAs { robot, from } if t >= from => {
                let h = Hello { robot, incarnation: t, pid: std::process::id(), protocol: PROTOCOL_VERSION, flags: 1 };
                let _ = self.wire.hello.send_copy(h);
            }
            Mode::CommandAs { robot, from } if t >= from => {
                // Full speed towards the origin, in robot `robot`'s name.
                self.send_command(Command { step: t, robot, velocity: [-1.0, -1.0], ..Command::IDLE });
            }
            Mode::RadioAs { robot, from } if t >= from => {
                let m = RadioMsg { step: t, sender: robot, position: [0.0, 0.0], busy: 1, ..RadioMsg::default() };
                let _ = self.wire.radio.send_copy(m);
            }
            Mode::ArenaAs { robot, from } if t >= from => {
                if let Some(w) = &self.wire.arena {
                    let mut slice = *p;
                    slice.robot = robot;
                    slice.step = t + 1000;
                    let _ = w.slices.send_copy(slice);
                    let _ = w.events.send_copy(FleetEvent::new(EventKind::KillRequest, t, robot as usize, 0, 0));
                    let _ = w.world.send_copy(WorldState { step: t, ..WorldState::EMPTY });
                }
            }
            Mode::Fork if !self.forked => {
                self.forked = true;
                // SAFETY: the child makes only async-signal-safe calls (pause).
                if unsafe { libc::fork() } == 0 {
                    loop {
                        unsafe { libc::pause() };
                    }
                }
            }
            Mode::Fuzz { seed, at } if t >= at => {
                self.fuzz(seed, t);
                std::process::abort();
            }
            Mode::Die { at } if t >= at => std::process::abort(),
            _ => {}
        }
        self.brain.tick(p, inbox)
    }
}

fn make(mode: Mode, fleet: String) -> impl FnOnce(&Setup, usize, u32) -> Result<Hostile> {
    move |setup, robot, incarnation| {
        Ok(Hostile {
            brain: Brain::for_robot(setup, robot, incarnation),
            mode,
            wire: Wire::open(&fleet, robot, mode).context("cannot open the hostile's own ports")?,
            robot: robot as u32,
            robots: setup.config.robots as u32,
            forked: false,
        })
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    fleet_core::say!("hostile: process {}", std::process::id());
    let fleet = cli.args.fleet_id.clone();
    main_with_controller(cli.args, make(cli.mode, fleet))
}
