//! The communication model as a pure function (model.md section 5).
//!
//! [`receive`] decides, from the messages one step published, which of them
//! one robot hears: it drops each message-receiver pair with the drop rate
//! (by a deterministic hash of seed, step, sender and receiver, so the
//! decision does not depend on arrival order or transport), ignores senders
//! beyond the range, and never delivers a robot its own message. The delay
//! is the caller's choice of *which* step's messages to pass: those published
//! at `t - 1 - delay` are read at `t`. [`RadioRing`] keeps that history for
//! the in-process runner; the multi-process channel applies the same
//! [`receive`] on the receiving side.
//!
//! A message that comes over the radio from another process enters a ring
//! at one point, [`RadioRing::accept`], which refuses what no robot of the
//! fleet can have sent honestly ([`Refusal`]): a sender that is no robot,
//! a position or goal that is not a finite number, a step outside the
//! window the delay allows at the receiver, a second message of one sender
//! for one step. No message can then take another sender's place: each
//! sender has one slot per step, and a step's slot is taken over only by a
//! step the receiver will read after it. Whether the process that published
//! a message is the robot it names is the receiving edge's to check, beside
//! this one.

use fleet_core::config::{Degradation, Setup};
use fleet_core::seed::drop_draw;
use fleet_core::wire::{MAX_COMM_DELAY, MAX_ROBOTS, RadioMsg};
use glam::Vec2;

/// Why a message did not reach a receiver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    Delivered,
    /// The receiver's own message.
    Own,
    /// Dropped by the drop rate.
    Dropped,
    /// The sender was beyond the range.
    OutOfRange,
    /// Published before the receiver (a restarted agent) joined.
    BeforeJoin,
}

/// Who is receiving: the robot, where it stands, how far its radio reaches,
/// and the first step whose messages it can have heard (0 for an agent that
/// has run from the start; its rejoin step for a restarted one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Receiver {
    pub robot: u32,
    pub position: Vec2,
    pub range: f32,
    pub since: u32,
}

impl Receiver {
    /// Robot `robot` of the run `setup` describes, standing at `position`
    /// (its slice's), its radio's range its device profile's, hearing what
    /// was sent from step `since` on: how every runner and the recorder
    /// name a receiver.
    #[inline]
    pub fn of(setup: &Setup, robot: usize, position: [f32; 2], since: u32) -> Receiver {
        Receiver { robot: robot as u32, position: position.into(), range: setup.profiles[robot].comm_range, since }
    }
}

/// The fate of `msg` at the receiver.
#[inline]
pub fn fate(seed: u64, deg: &Degradation, rx: &Receiver, msg: &RadioMsg) -> Fate {
    if msg.sender == rx.robot {
        return Fate::Own;
    }
    if msg.step < rx.since {
        return Fate::BeforeJoin;
    }
    let range = deg.range.min(rx.range);
    let d2 = Vec2::from(msg.position).distance_squared(rx.position);
    // A position that is not a number is out of range.
    if d2.is_nan() || d2 > range * range {
        return Fate::OutOfRange;
    }
    if deg.drop_rate > 0.0 && drop_draw(seed, msg.step, msg.sender, rx.robot) < deg.drop_rate as f64 {
        return Fate::Dropped;
    }
    Fate::Delivered
}

/// Put into `inbox` the messages of `published` that the receiver hears, in
/// the order given. `inbox` is cleared first; it never grows past its
/// capacity when that is at least [`MAX_ROBOTS`].
pub fn receive(seed: u64, deg: &Degradation, rx: &Receiver, published: &[RadioMsg], inbox: &mut Vec<RadioMsg>) {
    inbox.clear();
    for m in published {
        if fate(seed, deg, rx, m) == Fate::Delivered {
            inbox.push(*m);
        }
    }
}

/// Why [`RadioRing::accept`] refused a message received from the radio.
/// Each names what no honest sender does; the sender is the message's own
/// `sender` field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Refusal {
    /// Its sender is no robot of the fleet.
    UnknownSender,
    /// Its position or goal is not a finite number.
    NotFinite,
    /// Published at a step after any the receiver can read before its slot
    /// comes round again (a step near `u32::MAX`, say).
    Future,
    /// Published at a step the receiver has read already: it is never heard.
    Past,
    /// A second message of its sender for one step: each sender has one.
    OverShare,
}

impl Refusal {
    pub const ALL: [Refusal; 5] =
        [Refusal::UnknownSender, Refusal::NotFinite, Refusal::Future, Refusal::Past, Refusal::OverShare];

    /// A clause: why a message was refused.
    pub fn describe(self) -> &'static str {
        match self {
            Refusal::UnknownSender => "its sender is no robot of the fleet",
            Refusal::NotFinite => "its position or goal is not a finite number",
            Refusal::Future => "its step lies beyond the steps the delay allows",
            Refusal::Past => "its step was read already",
            Refusal::OverShare => "its sender had sent its one message of that step",
        }
    }
}

/// The messages of the last `MAX_COMM_DELAY + 2` steps (the longest delay,
/// plus the step being published), for the in-process runner and each
/// agent. Allocated once; pushing and reading never allocate. The slot count
/// is rounded up to a power of two, so that finding a step's slot is a mask.
#[derive(Clone, Debug)]
pub struct RadioRing {
    slots: Vec<Vec<RadioMsg>>,
    /// The publish step each slot holds.
    steps: Vec<u32>,
}

impl Default for RadioRing {
    fn default() -> Self {
        RadioRing::new()
    }
}

impl RadioRing {
    pub fn new() -> RadioRing {
        RadioRing::spanning(MAX_COMM_DELAY as usize + 2)
    }

    /// A ring that holds the messages of at least `steps` consecutive steps
    /// (a recorder that lags behind the fleet needs more than an agent).
    pub fn spanning(steps: usize) -> RadioRing {
        let n = steps.max(1).next_power_of_two();
        RadioRing { slots: (0..n).map(|_| Vec::with_capacity(MAX_ROBOTS)).collect(), steps: vec![u32::MAX; n] }
    }

    #[inline]
    fn slot(&self, step: u32) -> usize {
        step as usize & (self.slots.len() - 1)
    }

    /// Start collecting the messages published at `step`.
    pub fn begin(&mut self, step: u32) {
        let k = self.slot(step);
        self.slots[k].clear();
        self.steps[k] = step;
    }

    /// Record one message published at the step last begun.
    pub fn push(&mut self, msg: RadioMsg) {
        let k = self.slot(msg.step);
        debug_assert_eq!(self.steps[k], msg.step);
        self.slots[k].push(msg);
    }

    /// The steps a message may be accepted for when the next step read is
    /// `next` with `delay`: from `next - 1 - delay` (read next) to the last
    /// step whose slot does not hold one still to be read.
    pub fn window(&self, next: u32, delay: u32) -> std::ops::RangeInclusive<u32> {
        let first = next.saturating_sub(1 + delay);
        first..=first.saturating_add(self.slots.len() as u32 - 1)
    }

    /// Take in a message received from the radio, in a fleet of `robots`,
    /// when the next step read is `next` with `delay` (see
    /// [`RadioRing::window`]): the one way in for what another process
    /// sent. A step in the window takes over the slot of the older step it
    /// shares, which is read already; each sender has one message a step;
    /// messages of one step are kept in sender order, so that the order
    /// they arrived in never matters.
    pub fn accept(&mut self, msg: RadioMsg, robots: u32, next: u32, delay: u32) -> Result<(), Refusal> {
        if msg.sender >= robots.min(MAX_ROBOTS as u32) {
            return Err(Refusal::UnknownSender);
        }
        if !msg.position.iter().chain(&msg.goal).all(|v| v.is_finite()) {
            return Err(Refusal::NotFinite);
        }
        let window = self.window(next, delay);
        if msg.step < *window.start() {
            return Err(Refusal::Past);
        }
        if msg.step > *window.end() {
            return Err(Refusal::Future);
        }
        let k = self.slot(msg.step);
        if self.steps[k] != msg.step {
            self.slots[k].clear();
            self.steps[k] = msg.step;
        }
        let slot = &mut self.slots[k];
        let at = slot.partition_point(|m| m.sender < msg.sender);
        // One message per sender, fewer senders than the slot holds.
        if slot.get(at).is_some_and(|m| m.sender == msg.sender) || slot.len() == slot.capacity() {
            return Err(Refusal::OverShare);
        }
        slot.insert(at, msg);
        Ok(())
    }

    /// The messages read at `step` with `delay`: those published at
    /// `step - 1 - delay` (none before the first step).
    pub fn readable(&self, step: u32, delay: u32) -> &[RadioMsg] {
        let Some(sent) = step.checked_sub(1 + delay) else { return &[] };
        let k = self.slot(sent);
        if self.steps[k] == sent { &self.slots[k] } else { &[] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(step: u32, sender: u32, x: f32) -> RadioMsg {
        RadioMsg { step, sender, position: [x, 0.0], busy: 1, ..RadioMsg::default() }
    }

    fn rx(robot: u32, at: f32) -> Receiver {
        Receiver { robot, position: Vec2::new(at, 0.0), range: 100.0, since: 0 }
    }

    fn heard(deg: Degradation, receiver: u32, at: f32, msgs: &[RadioMsg]) -> Vec<u32> {
        let mut inbox = Vec::with_capacity(MAX_ROBOTS);
        receive(9, &deg, &rx(receiver, at), msgs, &mut inbox);
        inbox.iter().map(|m| m.sender).collect()
    }

    #[test]
    fn defaults_hear_everyone_but_oneself() {
        let msgs = [msg(4, 0, 0.0), msg(4, 1, 50.0), msg(4, 2, 90.0)];
        assert_eq!(heard(Degradation::default(), 1, 50.0, &msgs), vec![0, 2]);
    }

    #[test]
    fn drop_rate_one_hears_nothing_zero_hears_all() {
        let msgs: Vec<RadioMsg> = (0..20).map(|s| msg(7, s, 1.0)).collect();
        let all = Degradation { drop_rate: 1.0, ..Degradation::default() };
        for r in 0..20 {
            assert!(heard(all, r, 0.0, &msgs).is_empty());
            assert_eq!(heard(Degradation::default(), r, 0.0, &msgs).len(), 19);
        }
    }

    #[test]
    fn drops_are_deterministic_and_near_the_rate() {
        let deg = Degradation { drop_rate: 0.5, ..Degradation::default() };
        let msgs: Vec<RadioMsg> = (0..100).map(|s| msg(3, s, 0.0)).collect();
        let a = heard(deg, 200, 0.0, &msgs);
        assert_eq!(a, heard(deg, 200, 0.0, &msgs));
        assert!((35..=65).contains(&a.len()), "{}", a.len());
        // Another receiver or step draws independently.
        assert_ne!(a, heard(deg, 201, 0.0, &msgs));
    }

    #[test]
    fn range_cuts_far_senders() {
        let msgs = [msg(1, 0, 0.0), msg(1, 1, 15.0), msg(1, 2, 30.0)];
        let deg = Degradation { range: 20.0, ..Degradation::default() };
        assert_eq!(heard(deg, 9, 0.0, &msgs), vec![0, 1]);
        let mut inbox = Vec::new();
        // The receiver's own radio range counts too.
        receive(9, &Degradation::default(), &Receiver { range: 10.0, ..rx(9, 0.0) }, &msgs, &mut inbox);
        assert_eq!(inbox.len(), 1);
    }

    #[test]
    fn a_rejoined_receiver_hears_nothing_from_before() {
        let msgs = [msg(4, 0, 0.0), msg(5, 1, 0.0)];
        let mut inbox = Vec::new();
        receive(9, &Degradation::default(), &Receiver { since: 5, ..rx(2, 0.0) }, &msgs, &mut inbox);
        assert_eq!(inbox.iter().map(|m| m.sender).collect::<Vec<_>>(), vec![1]);
        assert_eq!(fate(9, &Degradation::default(), &Receiver { since: 5, ..rx(2, 0.0) }, &msgs[0]), Fate::BeforeJoin);
    }

    #[test]
    fn accept_orders_by_sender_and_replaces_old_steps() {
        let mut ring = RadioRing::new();
        for sender in [5, 1, 3] {
            ring.accept(msg(7, sender, 0.0), 10, 8, 0).unwrap();
        }
        assert_eq!(ring.readable(8, 0).iter().map(|m| m.sender).collect::<Vec<_>>(), vec![1, 3, 5]);
        let len = (MAX_COMM_DELAY + 2).next_power_of_two();
        assert_eq!(ring.accept(msg(7 + len, 2, 0.0), 10, 8, 0), Err(Refusal::Future), "its slot is still to be read");
        ring.accept(msg(7 + len, 2, 0.0), 10, 9, 0).unwrap();
        assert!(ring.readable(8, 0).is_empty(), "once step 7 is read, a newer step takes its slot");
        assert_eq!(ring.accept(msg(7, 9, 0.0), 10, 9, 0), Err(Refusal::Past));
        assert_eq!(ring.readable(len + 8, 0).len(), 1);
    }

    #[test]
    fn steps_near_the_end_of_time_take_no_slot() {
        // The attack of issue 31: a ring's worth of steps near u32::MAX.
        let mut ring = RadioRing::new();
        for k in 0..64 {
            assert_eq!(ring.accept(msg(u32::MAX - k, 3, 0.0), 4, 12, 2), Err(Refusal::Future));
        }
        for step in 9..=12 {
            ring.accept(msg(step, 1, 0.0), 4, 12, 2).unwrap();
        }
        for step in 9..=12 {
            assert_eq!(ring.readable(step + 3, 2).len(), 1, "step {step} is still there");
        }
        // The window ends before the slot of the next step read comes round.
        let w = ring.window(12, 2);
        assert_eq!((*w.start(), *w.end() as usize), (9, 9 + ring.slots.len() - 1));
        assert_eq!(ring.window(0, 5), 0..=(ring.slots.len() as u32 - 1));
    }

    #[test]
    fn each_sender_has_one_message_a_step() {
        let mut ring = RadioRing::new();
        ring.accept(msg(5, 2, 1.0), 4, 6, 0).unwrap();
        for _ in 0..300 {
            assert_eq!(ring.accept(msg(5, 2, 9.0), 4, 6, 0), Err(Refusal::OverShare));
        }
        for sender in 4..304 {
            assert_eq!(ring.accept(msg(5, sender, 0.0), 4, 6, 0), Err(Refusal::UnknownSender));
        }
        for sender in [0, 1, 3] {
            ring.accept(msg(5, sender, 0.0), 4, 6, 0).unwrap();
        }
        let heard: Vec<_> = ring.readable(6, 0).iter().map(|m| (m.sender, m.position[0])).collect();
        assert_eq!(heard, vec![(0, 0.0), (1, 0.0), (2, 1.0), (3, 0.0)], "the first of sender 2 is kept");
    }

    #[test]
    fn numbers_that_are_not_finite_are_refused_and_never_in_range() {
        let mut ring = RadioRing::new();
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let m = RadioMsg { position: [bad, 0.0], ..msg(1, 0, 0.0) };
            assert_eq!(ring.accept(m, 4, 2, 0), Err(Refusal::NotFinite));
            let m = RadioMsg { goal: [0.0, bad], has_goal: 1, ..msg(1, 0, 0.0) };
            assert_eq!(ring.accept(m, 4, 2, 0), Err(Refusal::NotFinite));
            let m = RadioMsg { position: [0.0, bad], ..msg(1, 0, 0.0) };
            assert_eq!(fate(9, &Degradation::default(), &rx(1, 0.0), &m), Fate::OutOfRange);
        }
        assert!(ring.readable(2, 0).is_empty());
    }

    #[test]
    fn delay_shifts_by_k_steps() {
        let mut ring = RadioRing::new();
        for step in 1..=10 {
            ring.begin(step);
            ring.push(msg(step, 0, 0.0));
        }
        assert_eq!(ring.readable(11, 0)[0].step, 10);
        assert_eq!(ring.readable(11, 3)[0].step, 7);
        assert!(ring.readable(3, 5).is_empty(), "nothing was published before step 1");
        assert!(ring.readable(1, 0).is_empty());
        // The longest delay survives beginning the current step.
        let mut ring = RadioRing::new();
        for step in 1..=40 {
            let old = ring.readable(step, MAX_COMM_DELAY).first().map(|m| m.step);
            ring.begin(step);
            ring.push(msg(step, 0, 0.0));
            assert_eq!(old, step.checked_sub(MAX_COMM_DELAY + 1).filter(|&s| s > 0));
        }
    }
}
