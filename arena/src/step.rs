//! One step as every runner takes it, whatever carries its messages: the
//! in-process `Sim` (`runner/src/sim.rs`), the arena process
//! ([`crate::node`]) and the socket benchmark (`bench/src/uds.rs`)
//! call these, so that they agree on the faults due at the step's start
//! and their order, on the radio conditions each slice carries, and on the
//! late command a robot's motors hold on to. The world state published
//! after the step is [`World::fill_state`].
//!
//! A step: the faults due ([`faults_due`]: planned kills, then the
//! restarted agents due back); every live robot's slice ([`slice`]); the
//! robots' answers ([`take_command`]); [`World::step`]. What is the
//! runner's own (how a kill is carried out, how a restarted agent is
//! waited for, how each fault is told) is a [`FaultSteps`]; what is told
//! of each is the typed [`Fault`] the bookkeeping gives back.

use crate::faults::Faults;
use crate::world::World;
use fleet_core::config::{Degradation, Kill};
use fleet_core::fault::{Fault, Source};
use fleet_core::wire::{Command, Perception};

/// Robot `robot`'s perception slice of the step about to be taken, into
/// `p`, with the step's radio conditions (`radio`, the run's degradation at
/// that step, which the live view may change as the run goes on).
#[inline]
pub fn slice(world: &World, robot: usize, radio: &Degradation, p: &mut Perception) {
    world.perceive(robot, p);
    (p.radio_drop_rate, p.radio_range) = (radio.drop_rate, radio.range);
}

/// Robot `robot`'s answer `command` to step `t`, into `commands`: unless
/// its command is late in this step (a real-time run's, replayed), when
/// the motors keep the last one.
#[inline]
pub fn take_command(faults: &Faults, robot: usize, t: u32, commands: &mut [Command], command: Command) {
    if !faults.held(robot, t) {
        commands[robot] = command;
    }
}

/// How a restarted agent due back turned out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Restart {
    /// It is there, running this incarnation.
    Joined(u32),
    /// None came: the robot stays down.
    Absent,
    /// The run was stopped while it was awaited.
    Stopped,
}

/// A runner's own part of a step's faults.
pub trait FaultSteps {
    type Error;
    /// The run's fault bookkeeping and world.
    fn state(&mut self) -> (&mut Faults, &mut World);
    /// Has the run been stopped?
    fn stopped(&self) -> bool;
    /// Carry out planned kill `k` at the start of step `t`, before it is
    /// recorded; `asked` is the kill as it is told. False: the run was
    /// stopped first, and the kill is not.
    fn kill(&mut self, k: &Kill, t: u32, asked: &Fault) -> Result<bool, Self::Error>;
    /// Kill `k` is recorded; `failed`: the robot's failure, if it was up
    /// and fails now.
    fn killed(&mut self, k: &Kill, t: u32, failed: Option<&Fault>) -> Result<(), Self::Error>;
    /// Robot `robot`'s restarted agent, due back at step `t` in incarnation
    /// `want` (or a later one).
    fn restarted(&mut self, robot: usize, t: u32, want: u32) -> Result<Restart, Self::Error>;
    /// Robot `robot` is back (`rejoined`: from which step, in which incarnation).
    fn rejoined(&mut self, robot: usize, rejoined: &Fault) -> Result<(), Self::Error>;
}

/// The planned faults due at the start of step `t`, in their order: kills
/// (from step 0, start-up, on), then the rejoins of restarted agents.
/// False: the run was stopped.
pub fn faults_due<R: FaultSteps>(r: &mut R, t: u32) -> Result<bool, R::Error> {
    let mut n = 0;
    while let Some(k) = r.state().0.kill_due(t, n) {
        n += 1;
        let asked = r.state().0.kill_asked(&k);
        if !r.kill(&k, t, &asked)? {
            return Ok(false);
        }
        let (faults, world) = r.state();
        // A robot already down (it died on its own) still counts as killed by the plan.
        let failed = faults.kill(world, &k, t);
        r.killed(&k, t, failed.as_ref())?;
    }
    if r.stopped() {
        return Ok(false);
    }
    let mut n = 0;
    while let Some(robot) = r.state().0.rejoin_due(t, n) {
        n += 1;
        let want = r.state().0.incarnation(robot) + 1;
        match r.restarted(robot, t, want)? {
            Restart::Joined(incarnation) => rejoin(r, robot, t, incarnation, Source::Planned)?,
            Restart::Absent => {}
            Restart::Stopped => return Ok(false),
        }
    }
    Ok(true)
}

/// Bring robot `robot` back at step `t`, its agent in `incarnation`
/// (restarted as `source` asked).
pub fn rejoin<R: FaultSteps>(
    r: &mut R,
    robot: usize,
    t: u32,
    incarnation: u32,
    source: Source,
) -> Result<(), R::Error> {
    let (faults, world) = r.state();
    let back = faults.rejoin(world, robot, t, incarnation, source);
    r.rejoined(robot, &back)
}
