//! The transport a user would otherwise reach for, for comparison: the same
//! lockstep loop (the same world, the same controllers, the same slices and
//! commands) over Unix domain sockets, each message serialized with
//! postcard and sent as a length-prefixed frame.
//!
//! The measuring process plays the arena: each step it perceives every
//! robot's slice into a reused `Perception`, serializes it (the meaningful
//! part: the counts' worth of each array) into a reused buffer and writes
//! it to that robot's socket; then it reads every robot's command and
//! applies the step. Each agent (`fleet uds-agent`, a process) reads its
//! frame, deserializes it, fills its own `Perception`, ticks its controller
//! and writes its command back. Without a radio (communication `none`):
//! this compares the transport of slices and commands. A robot whose
//! profile has a depth camera (`depth64`) gets its depth image first, each
//! step, as a frame of its own (rendered as the arena renders it,
//! serialized with postcard), which its agent deserializes into its own
//! `DepthImage` and checks against its checksum.

use crate::figures::{Stepping, UdsFigure};
use anyhow::{Context, Result, anyhow, bail, ensure};
use clap::Args;
use fleet_agent::brain::Brain;
use fleet_agent::control::Control;
use fleet_arena::outcome::{over, scenario_of};
use fleet_arena::step;
use fleet_arena::world::World;
use fleet_core::latency::{Quantiles, now_ns};
use fleet_core::wire::{AttractorSeen, Command, DepthImage, ObstacleSeen, Perception, RobotSeen};
use fleet_runner::sim::Setup;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command as Process, Stdio};
use std::time::Duration;

/// A perception slice as a serde type: the arrays cut to their counts,
/// borrowed from the slice when sending, owned when received.
#[derive(Serialize, Deserialize)]
struct Slice<'a> {
    step: u32,
    robot: u32,
    position: [f32; 2],
    heading: [f32; 2],
    home: [f32; 2],
    attached: i32,
    graze_origin: [i32; 2],
    graze_cell: f32,
    sonar_max_range: f32,
    obstacles: Cow<'a, [ObstacleSeen]>,
    attractors: Cow<'a, [AttractorSeen]>,
    robots: Cow<'a, [RobotSeen]>,
    sonar: Cow<'a, [f32]>,
    graze: Cow<'a, [[u64; 2]]>,
}

impl<'a> Slice<'a> {
    fn of(p: &'a Perception) -> Slice<'a> {
        Slice {
            step: p.step,
            robot: p.robot,
            position: p.position,
            heading: p.heading,
            home: p.home,
            attached: p.attached,
            graze_origin: p.graze_origin,
            graze_cell: p.graze_cell,
            sonar_max_range: p.sonar_max_range,
            obstacles: Cow::Borrowed(p.obstacles()),
            attractors: Cow::Borrowed(p.attractors()),
            robots: Cow::Borrowed(p.robots()),
            sonar: Cow::Borrowed(p.sonar()),
            graze: Cow::Borrowed(&p.graze[..p.n_graze_rows as usize]),
        }
    }

    fn write_into(&self, p: &mut Perception) {
        p.step = self.step;
        p.robot = self.robot;
        p.position = self.position;
        p.heading = self.heading;
        p.home = self.home;
        p.attached = self.attached;
        p.graze_origin = self.graze_origin;
        p.graze_cell = self.graze_cell;
        p.sonar_max_range = self.sonar_max_range;
        p.n_obstacles = self.obstacles.len() as u32;
        p.obstacles[..self.obstacles.len()].copy_from_slice(&self.obstacles);
        p.n_attractors = self.attractors.len() as u32;
        p.attractors[..self.attractors.len()].copy_from_slice(&self.attractors);
        p.n_robots = self.robots.len() as u32;
        p.robots[..self.robots.len()].copy_from_slice(&self.robots);
        p.n_sonar = self.sonar.len() as u32;
        p.sonar[..self.sonar.len()].copy_from_slice(&self.sonar);
        p.n_graze_rows = self.graze.len() as u32;
        p.graze[..self.graze.len()].copy_from_slice(&self.graze);
    }
}

/// A depth image as a serde type: the pixels borrowed when sending, owned
/// when received.
#[derive(Serialize, Deserialize)]
struct Image<'a> {
    step: u32,
    robot: u32,
    checksum: u64,
    depth: Cow<'a, [f32]>,
}

impl<'a> Image<'a> {
    fn of(d: &'a DepthImage) -> Image<'a> {
        Image { step: d.step, robot: d.robot, checksum: d.checksum, depth: Cow::Borrowed(d.depth.as_flattened()) }
    }

    /// Into `d`, if it is a whole image.
    fn write_into(&self, d: &mut DepthImage) -> Result<()> {
        let pixels = d.depth.as_flattened_mut();
        ensure!(self.depth.len() == pixels.len(), "a depth image of {} pixels", self.depth.len());
        pixels.copy_from_slice(&self.depth);
        (d.step, d.robot, d.checksum) = (self.step, self.robot, self.checksum);
        Ok(())
    }
}

fn send(stream: &mut UnixStream, bytes: &[u8]) -> std::io::Result<()> {
    stream.write_all(&(bytes.len() as u32).to_le_bytes())?;
    stream.write_all(bytes)
}

fn receive(stream: &mut UnixStream, buf: &mut Vec<u8>) -> std::io::Result<()> {
    let mut len = [0u8; 4];
    stream.read_exact(&mut len)?;
    buf.resize(u32::from_le_bytes(len) as usize, 0);
    stream.read_exact(buf)
}

/// The agent's options (`fleet uds-agent`, hidden).
#[derive(Args, Debug, Clone)]
pub struct AgentArgs {
    #[arg(long)]
    pub socket: PathBuf,
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    #[arg(long)]
    pub robot: usize,
}

/// One agent: connect, say who it is, then answer every slice until the
/// arena hangs up.
pub fn agent(args: AgentArgs) -> Result<()> {
    let setup = Setup::from_file(&args.setup)?;
    let i = args.robot;
    let mut controller = Brain::for_robot(&setup, i, 0);
    let mut stream =
        UnixStream::connect(&args.socket).with_context(|| format!("cannot connect to {}", args.socket.display()))?;
    send(&mut stream, &(i as u32).to_le_bytes())?;
    let (mut frame, mut out) = (Vec::new(), Vec::new());
    let mut p = Box::new(Perception::EMPTY);
    let camera = setup.profiles[i].depth_camera;
    let mut image = Box::new(DepthImage::EMPTY);
    loop {
        if camera {
            if receive(&mut stream, &mut frame).is_err() {
                return Ok(()); // the arena is done
            }
            let read: Image = postcard::from_bytes(&frame).map_err(|e| anyhow!("a bad depth image: {e}"))?;
            read.write_into(&mut image)?;
            ensure!(image.intact(), "robot {i}'s depth image of step {} arrived damaged", image.step);
        }
        if receive(&mut stream, &mut frame).is_err() {
            return Ok(()); // the arena is done
        }
        let slice: Slice = postcard::from_bytes(&frame).map_err(|e| anyhow!("a bad slice: {e}"))?;
        slice.write_into(&mut p);
        ensure!(
            !camera || image.step == p.step,
            "robot {i}'s depth image is of step {}, its slice {}",
            image.step,
            p.step
        );
        let command = controller.tick(&p, &[]).command;
        out.clear();
        let bytes = postcard::to_extend(&command, std::mem::take(&mut out)).map_err(|e| anyhow!("{e}"))?;
        send(&mut stream, &bytes)?;
        out = bytes;
    }
}

/// Kill and reap every agent when dropped.
struct Agents(Vec<Child>);

impl Drop for Agents {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Run `setup` in lockstep over Unix sockets and time every step. With
/// `pinned`, placed as `fleet run --pin` places a fleet: this thread (the
/// arena) on the first CPU it may use, agent i on the next ones in turn;
/// the thread's CPUs are given back afterwards.
pub fn lockstep(setup: &Setup, pinned: bool) -> Result<UdsFigure> {
    // Claimed as a fleet is, so that no launcher's sweep takes its folder for a dead fleet's.
    let claim = fleet_core::isolation::Claim::take(&format!("uds{}", std::process::id()), Duration::ZERO)?;
    let dir = fleet_runner::launch::RunDir::new(&claim, setup)?;
    let cpus = fleet_core::process::allowed_cpus()?;
    let result = run_in(&dir, setup, pinned.then_some(cpus.as_slice()));
    if pinned {
        fleet_core::process::pin(0, &cpus)?;
    }
    result
}

fn run_in(dir: &fleet_runner::launch::RunDir, setup: &Setup, pin_to: Option<&[usize]>) -> Result<UdsFigure> {
    let n = setup.config.robots;
    let socket = dir.dir.join("arena.sock");
    let setup_path = &dir.setup;
    let listener = UnixListener::bind(&socket).with_context(|| format!("cannot listen on {}", socket.display()))?;
    let exe = std::env::current_exe().context("cannot find the fleet executable")?;
    let mut agents = Agents(Vec::with_capacity(n));
    for i in 0..n {
        let child = Process::new(&exe)
            .arg("uds-agent")
            .arg("--socket")
            .arg(&socket)
            .arg("--setup")
            .arg(setup_path)
            .args(["--robot", &i.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .context("cannot start a socket agent")?;
        if let Some(cpus) = pin_to {
            fleet_core::process::pin(child.id(), &[fleet_core::process::placement(cpus, 1 + i)?])?;
        }
        agents.0.push(child);
    }
    if let Some(cpus) = pin_to {
        fleet_core::process::pin(0, &[fleet_core::process::placement(cpus, 0)?])?;
    }
    let mut streams: Vec<Option<UnixStream>> = (0..n).map(|_| None).collect();
    let mut id = Vec::new();
    for _ in 0..n {
        let (mut s, _) = listener.accept()?;
        s.set_read_timeout(Some(Duration::from_secs(30)))?;
        receive(&mut s, &mut id)?;
        let i = u32::from_le_bytes(id[..4].try_into()?) as usize;
        ensure!(i < n && streams[i].is_none(), "a socket agent said it is robot {i}");
        streams[i] = Some(s);
    }
    let mut streams: Vec<UnixStream> = streams.into_iter().map(|s| s.expect("every agent connected")).collect();
    let scenario = scenario_of(setup)?;
    let mut world = World::of_setup(&scenario, setup)?;
    let mut p = Box::new(Perception::EMPTY);
    let mut image = Box::new(DepthImage::EMPTY);
    let cameras: Vec<bool> = setup.profiles.iter().map(|p| p.depth_camera).collect();
    let (mut out, mut frame) = (Vec::new(), Vec::new());
    let mut commands = vec![Command::IDLE; n];
    let mut h = fleet_core::latency::histogram();
    let (mut bytes, mut slices) = (0u64, 0u64);
    let start = std::time::Instant::now();
    while !over(&world, &setup.config) {
        let t0 = now_ns();
        let radio = setup.config.degradation_at(world.step_count() + 1);
        for (i, s) in streams.iter_mut().enumerate() {
            if cameras[i] {
                fleet_arena::depth::image(&world, i, &mut image);
                out.clear();
                let b =
                    postcard::to_extend(&Image::of(&image), std::mem::take(&mut out)).map_err(|e| anyhow!("{e}"))?;
                send(s, &b)?;
                out = b;
            }
            step::slice(&world, i, &radio, &mut p);
            out.clear();
            let b = postcard::to_extend(&Slice::of(&p), std::mem::take(&mut out)).map_err(|e| anyhow!("{e}"))?;
            send(s, &b)?;
            bytes += b.len() as u64;
            slices += 1;
            out = b;
        }
        for (i, s) in streams.iter_mut().enumerate() {
            receive(s, &mut frame).with_context(|| format!("socket agent {i} went silent"))?;
            commands[i] = postcard::from_bytes(&frame).map_err(|e| anyhow!("a bad command: {e}"))?;
        }
        world.step(&commands);
        h.saturating_record(now_ns() - t0);
    }
    let wall = start.elapsed().as_secs_f64();
    drop(streams);
    for c in &mut agents.0 {
        let status = c.wait()?;
        if !status.success() {
            bail!("a socket agent failed: {status}");
        }
    }
    agents.0.clear();
    let steps = world.step_count();
    Ok(UdsFigure {
        run: Stepping {
            robots: n,
            steps,
            step: Quantiles::of(&h),
            steps_per_second: steps as f64 / wall,
            digest: format!("{:016x}", world.digest()),
        },
        slice_bytes: bytes as f64 / slices.max(1) as f64,
    })
}
