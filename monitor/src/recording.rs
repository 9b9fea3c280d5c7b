//! What a recording holds and when: the step-by-step feed that both the
//! monitor process and the in-process runner (`fleet sim --record`) use, so
//! that the two record a run the same way.
//!
//! A runner feeds every message as it sees it: events, perception slices,
//! radio messages, commands, and the world state after each step, which
//! closes that step. Closing step `t` records the fate of every radio
//! message read in `t` at every robot that perceived in `t` (the same pure
//! function the agents apply), checks that nothing of the step is missing,
//! and records the world and the scene. At the end the result is rebuilt
//! from what was recorded: the last world state and the fault events; a
//! runner that stopped before the run's end says why
//! ([`Recording::cut_short`]), in a note and in the `/run` result.
//!
//! A gap is a message that should be there and is not: a world state out of
//! sequence; in a step, a slice or (in lockstep) a command of a robot the
//! world reports live; a radio message a command says was sent.
//!
//! A radio message no robot can have sent honestly is refused as the agents
//! refuse it ([`RadioRing::accept`]), so that no sender takes another's
//! place here either; the first refusal of each sender and reason is a note
//! naming the sender, and [`Recording::finish`] notes how many there were.

use crate::recorder::{Compression, RecordError, Recorder, RunMessage, describe};
use fleet_agent::radio::{Fate, RadioRing, Receiver, Refusal, fate};
use fleet_arena::outcome::{Outcome, result_of};
use fleet_arena::scenario::Scenario;
use fleet_core::channels::MONITOR_WINDOW;
use fleet_core::config::Setup;
use fleet_core::fault::{Fault, FaultKind};
use fleet_core::result::{FaultRecord, REJOINED, RunResult};
use fleet_core::text::count;
use fleet_core::wire::{
    Command, EventKind, FailReason, FleetEvent, MAX_COMM_DELAY, Perception, RadioMsg, StepLatency, WorldState,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// Steps of per-robot bookkeeping kept: more than a lagging monitor can
/// have open (the arena stays within `MONITOR_WINDOW` steps of it).
const BOOK_STEPS: usize = 256;
/// Gaps described one by one in the result; the rest are only counted.
const GAP_NOTES: usize = 20;

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// Messages per channel.
    pub messages: Vec<(String, u64)>,
    pub gaps: u64,
    /// The first gaps, described.
    pub gap_notes: Vec<String>,
    /// The run's end (its last world state and finish event) was recorded.
    pub complete: bool,
    /// The result rebuilt from the recording (none before the first world state).
    pub result: Option<RunResult>,
}

impl RecordingSummary {
    pub fn total(&self) -> u64 {
        self.messages.iter().map(|(_, n)| n).sum()
    }
}

/// A recording fed step by step.
pub struct Recording<W: Write + Seek> {
    rec: Recorder<W>,
    setup: Setup,
    scenario: Scenario,
    n: usize,
    /// Check commands too (lockstep: every live robot answers every step).
    lockstep: bool,
    /// Who says what was recorded: `monitor` or `sim`.
    source: &'static str,
    ring: RadioRing,
    /// Per (step mod BOOK_STEPS, robot): the step of the slice seen there
    /// and the robot's position in it.
    slices: Vec<(u32, [f32; 2])>,
    /// Per (step mod BOOK_STEPS, robot): the step of the command / radio
    /// message seen there.
    commands: Vec<u32>,
    radios: Vec<u32>,
    /// Per (step mod BOOK_STEPS, robot): the command says a radio message went out.
    said_radio: Vec<bool>,
    /// Per step mod BOOK_STEPS: the step of the latency sample seen there,
    /// when the fleet profiles (`expect_latency`).
    latency: Option<Vec<u32>>,
    /// Per robot: the steps it rejoined in (it hears only what was sent since).
    rejoins: Vec<Vec<u32>>,
    faults: Vec<FaultRecord>,
    /// The last step closed.
    closed: Option<u32>,
    last: Box<WorldState>,
    ended: bool,
    /// Why the recorder stopped before the run's end, if it did.
    cut_short: Option<String>,
    gaps: u64,
    gap_notes: Vec<String>,
    fates: [Vec<u32>; 3],
    /// Per (claimed sender, reason): radio messages refused.
    refused: BTreeMap<(u32, Refusal), u64>,
}

fn unseen() -> u32 {
    u32::MAX
}

impl<W: Write + Seek> Recording<W> {
    /// A recording of `setup` on `scenario` into `out`. `lockstep`: check
    /// commands too; `source`: who records (`monitor`, `sim`); `perception`:
    /// record the perception slices (they are checked for gaps and give the
    /// radio's fates either way).
    pub fn create(
        out: W,
        compression: Compression,
        setup: &Setup,
        scenario: &Scenario,
        lockstep: bool,
        source: &'static str,
        perception: bool,
    ) -> Result<Self, RecordError> {
        let n = setup.config.robots;
        Ok(Recording {
            rec: Recorder::create(out, compression, setup, scenario, perception)?,
            setup: setup.clone(),
            scenario: scenario.clone(),
            n,
            lockstep,
            source,
            // Messages wait here until read, while the monitor may lag a window behind.
            ring: RadioRing::spanning(MONITOR_WINDOW as usize + MAX_COMM_DELAY as usize + 4),
            slices: vec![(unseen(), [0.0; 2]); BOOK_STEPS * n],
            commands: vec![unseen(); BOOK_STEPS * n],
            radios: vec![unseen(); BOOK_STEPS * n],
            said_radio: vec![false; BOOK_STEPS * n],
            latency: None,
            rejoins: vec![Vec::new(); n],
            faults: Vec::new(),
            closed: None,
            last: Box::new(WorldState::EMPTY),
            ended: false,
            cut_short: None,
            gaps: 0,
            gap_notes: Vec::new(),
            fates: Default::default(),
            refused: BTreeMap::new(),
        })
    }

    fn book(&self, step: u32, robot: usize) -> usize {
        (step as usize % BOOK_STEPS) * self.n + robot
    }

    fn gap(&mut self, note: impl FnOnce() -> String) {
        self.gaps += 1;
        if self.gap_notes.len() < GAP_NOTES {
            self.gap_notes.push(note());
        }
    }

    /// From now on, show `tap` every message as it is written.
    pub fn set_tap(&mut self, tap: Box<dyn crate::recorder::Tap>) {
        self.rec.set_tap(tap);
    }

    /// Gaps found so far.
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// The last step whose world state is recorded.
    pub fn closed(&self) -> Option<u32> {
        self.closed
    }

    /// Has the run's finish (or stop) been recorded?
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// A lifecycle or fault event: its line on `/events`, and a fault's
    /// typed value ([`Fault::of`] the event) on `/faults`.
    pub fn event(&mut self, ev: &FleetEvent) -> Result<(), RecordError> {
        let (level, text) = describe(ev);
        self.rec.log(ev.step, level, "fleet", &text)?;
        if EventKind::from_u8(ev.kind) == Some(EventKind::Finished) {
            self.ended = true;
        }
        let Some(fault) = Fault::of(ev) else { return Ok(()) };
        self.rec.fault(&fault)?;
        let robot = fault.robot().filter(|&i| i < self.n);
        let record = |robot, step, event: &str| FaultRecord { robot, step, event: event.into() };
        let step = fault.step;
        match (fault.kind, robot) {
            // A planned kill counts as one even if the robot was down already.
            (FaultKind::Kill { .. }, Some(i)) => self.faults.push(record(i, step, FailReason::Killed.name())),
            (FaultKind::Failed { cause, .. }, Some(i)) if cause != FailReason::Killed => {
                self.faults.push(record(i, step, cause.name()))
            }
            (FaultKind::Rejoined { .. }, Some(i)) => {
                self.faults.push(record(i, step, REJOINED));
                self.rejoins[i].push(step);
            }
            (FaultKind::Stop, _) => self.ended = true,
            // The radio's fates from then on follow the live view's change.
            (FaultKind::DropRate { rate }, _) => self.setup.config.drop_rate_from(step, rate),
            (FaultKind::Range { range }, _) => self.setup.config.range_from(step, range),
            _ => {}
        }
        Ok(())
    }

    /// A note of the recorder's own (a log line at warning level).
    pub fn note(&mut self, step: u32, text: &str) -> Result<(), RecordError> {
        self.rec.log(step, 3, self.source, text)
    }

    /// The recorder stops before the run's end, for reason `why` (a clause:
    /// "the arena died"): a note after the last step recorded, and the
    /// reason in the `/run` result that [`Recording::finish`] writes.
    pub fn cut_short(&mut self, why: &str) -> Result<(), RecordError> {
        let step = self.closed.unwrap_or(0);
        self.note(step, &format!("the {} stopped before the run's end: {why}", self.source))?;
        self.cut_short = Some(why.to_string());
        Ok(())
    }

    /// One robot's perception slice (recorded only with `perception`).
    pub fn perception(&mut self, p: &Perception) -> Result<(), RecordError> {
        self.rec.perception(p);
        let i = p.robot as usize;
        if i < self.n {
            let k = self.book(p.step, i);
            self.slices[k] = (p.step, p.position);
        }
        Ok(())
    }

    /// One radio message, as sent; its fate is recorded when it is read.
    /// One the radio refuses is not recorded: a note names its sender.
    pub fn radio(&mut self, m: &RadioMsg) -> Result<(), RecordError> {
        let next = self.closed.map_or(0, |c| c + 1);
        let delay = self.setup.config.degradation.delay.min(MAX_COMM_DELAY);
        match self.ring.accept(*m, self.n as u32, next, delay) {
            Ok(()) => {}
            // Sent after its readers' step was closed (real time only, where
            // an agent may lag): its fates are unknown here. Once per sender
            // and step, as long as the book remembers the step.
            Err(Refusal::Past)
                if !self.lockstep
                    && m.step as usize + BOOK_STEPS > next as usize
                    && self.radios[self.book(m.step, m.sender as usize)] != m.step =>
            {
                let k = self.book(m.step, m.sender as usize);
                self.radios[k] = m.step;
                return self.rec.radio(m, None, &[], &[], &[]);
            }
            Err(why) => return self.refuse(m, why),
        }
        let k = self.book(m.step, m.sender as usize);
        self.radios[k] = m.step;
        Ok(())
    }

    /// Count a refused radio message; the first of its sender and reason
    /// is a note naming the sender.
    fn refuse(&mut self, m: &RadioMsg, why: Refusal) -> Result<(), RecordError> {
        let n = self.refused.entry((m.sender, why)).or_default();
        *n += 1;
        if *n > 1 {
            return Ok(());
        }
        let at = self.closed.map_or(0, |c| c + 1);
        let text = format!(
            "{} sent a radio message the radio refuses (step {}, at step {at}): {}; later ones of it for that reason are counted at the end",
            claimed(m.sender, self.n),
            m.step,
            why.describe()
        );
        self.note(at, &text)
    }

    /// Radio messages refused, per claimed sender and reason, in that order.
    pub fn refused(&self) -> impl Iterator<Item = (u32, Refusal, u64)> + '_ {
        self.refused.iter().map(|(&(sender, why), &n)| (sender, why, n))
    }

    /// The fleet profiles latency: every step has a latency sample, and a
    /// missing one is a gap.
    pub fn expect_latency(&mut self) {
        self.latency = Some(vec![unseen(); BOOK_STEPS]);
    }

    /// One step's latency samples.
    pub fn latency(&mut self, l: &StepLatency) -> Result<(), RecordError> {
        self.rec.latency(l)?;
        if let Some(seen) = self.latency.as_mut() {
            seen[l.step as usize % BOOK_STEPS] = l.step;
        }
        Ok(())
    }

    /// One motor command.
    pub fn command(&mut self, c: &Command) -> Result<(), RecordError> {
        self.rec.command(c)?;
        let i = c.robot as usize;
        if i < self.n {
            let k = self.book(c.step, i);
            self.commands[k] = c.step;
            self.said_radio[k] = c.radio == 1;
        }
        Ok(())
    }

    /// The first step whose messages robot `i` hears at step `t`.
    fn since(&self, i: usize, t: u32) -> u32 {
        self.rejoins[i].iter().copied().filter(|&s| s <= t).max().unwrap_or(0)
    }

    /// The world state after a step: closes the step.
    pub fn world(&mut self, s: &WorldState) -> Result<(), RecordError> {
        let t = s.step;
        match self.closed {
            Some(c) if t <= c => {
                self.gap(|| format!("world state of step {t} after that of step {c}"));
                return Ok(());
            }
            Some(c) if t > c + 1 => {
                self.gaps += (t - c - 2) as u64;
                self.gap(|| format!("world states of steps {}-{}", c + 1, t - 1));
            }
            None if t > 0 => self.gap(|| format!("world states of steps 0-{}", t - 1)),
            _ => {}
        }
        if t > 0 {
            if self.latency.as_ref().is_some_and(|seen| seen[t as usize % BOOK_STEPS] != t) {
                self.gap(|| format!("the latency samples of step {t}"));
            }
            self.read_radio(t)?;
            for i in 0..(s.n_robots as usize).min(self.n) {
                let k = self.book(t, i);
                // Checked here, not on the command: the two come on different
                // services, and only the world state orders them.
                if self.commands[k] == t && self.said_radio[k] && self.radios[k] != t {
                    self.gap(|| format!("robot {i}'s radio message of step {t}"));
                }
                if s.robots[i].failed == 1 {
                    continue;
                }
                if self.slices[k].0 != t {
                    self.gap(|| format!("robot {i}'s perception slice of step {t}"));
                }
                if self.lockstep && self.commands[k] != t {
                    self.gap(|| format!("robot {i}'s command of step {t}"));
                }
            }
        }
        self.rec.world(s)?;
        self.closed = Some(t);
        *self.last = *s;
        Ok(())
    }

    /// Record the fates of the messages read in step `t`.
    fn read_radio(&mut self, t: u32) -> Result<(), RecordError> {
        let c = &self.setup.config;
        let deg = c.degradation_at(t);
        let msgs = self.ring.readable(t, deg.delay);
        if msgs.is_empty() {
            return Ok(());
        }
        let msgs: Vec<RadioMsg> = msgs.to_vec();
        for m in &msgs {
            for f in &mut self.fates {
                f.clear();
            }
            for i in 0..self.n {
                let (step, position) = self.slices[self.book(t, i)];
                if step != t {
                    continue;
                }
                let rx = Receiver::of(&self.setup, i, position, self.since(i, t));
                match fate(c.seed, &deg, &rx, m) {
                    Fate::Delivered => self.fates[0].push(i as u32),
                    Fate::Dropped => self.fates[1].push(i as u32),
                    Fate::OutOfRange => self.fates[2].push(i as u32),
                    Fate::Own | Fate::BeforeJoin => {}
                }
            }
            let [d, x, o] = &self.fates;
            self.rec.radio(m, Some(t), d, x, o)?;
        }
        Ok(())
    }

    /// Close the current chunk (see [`Recorder::flush`]).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.rec.flush()
    }

    /// Messages recorded so far, per topic.
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        self.rec.counts()
    }

    /// Record the messages never read (the run ended first) and the result
    /// rebuilt from the recording, write the summary and close the file.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        self.rec.release_all()?;
        let step = self.closed.unwrap_or(0);
        let refused: Vec<String> = self
            .refused()
            .map(|(sender, why, n)| {
                format!(
                    "{} sent {} the radio refused: {}",
                    claimed(sender, self.n),
                    count(n, "radio message"),
                    why.describe()
                )
            })
            .collect();
        for text in &refused {
            self.note(step, text)?;
        }
        let result = match self.closed {
            Some(end) => {
                let delay = self.setup.config.degradation.delay.min(MAX_COMM_DELAY);
                for sent in end.saturating_sub(delay)..=end {
                    let msgs: Vec<RadioMsg> = self.ring.readable(sent + 1 + delay, delay).to_vec();
                    for m in &msgs {
                        self.rec.radio(m, None, &[], &[], &[])?;
                    }
                }
                Some(result_of(&self.setup, &self.scenario, Outcome::of_state(&self.last), &self.faults))
            }
            None => None,
        };
        let complete = self.ended && result.is_some();
        let (gaps, recorder, cut_short) = (self.gaps, self.source.to_string(), self.cut_short.clone());
        let body =
            RunMessage::<(), &RunResult>::Result { result: result.as_ref(), gaps, complete, recorder, cut_short };
        self.rec.run_message(step, &body)?;
        let counts = self.rec.finish()?;
        Ok(RecordingSummary {
            messages: counts.into_iter().map(|(t, n)| (t.to_string(), n)).collect(),
            gaps: self.gaps,
            gap_notes: self.gap_notes,
            complete,
            result,
        })
    }
}

/// Who a radio message says sent it: robot `sender`, or, past the fleet's
/// `n` robots, no robot.
fn claimed(sender: u32, n: usize) -> String {
    match sender as usize {
        i if i < n => format!("robot {i}"),
        _ => format!("a sender calling itself robot {sender} (no robot of this fleet)"),
    }
}
