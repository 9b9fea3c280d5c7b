//! The interpreter of behaviour files ([`fleet_core::behaviour`]): a
//! robot's finite state acceptor run from data.
//!
//! It works exactly as the built-in [`Controller`](crate::controller::Controller)
//! does, so that the paper's tasks written as files (`behaviours/*.toml`)
//! give every run of the built-in one, step for step: per tick at most
//! [`MAX_TRANSITIONS`] passes of the transition rules until the state (and
//! what it tracks) settles, then the state's schemas summed in the file's
//! order, capped at 1 and scaled by the robot's maximum velocity, then its
//! broadcast. Each pass checks the behaviour's `always` rules, then the
//! state's, in order; the first whose conditions all hold names the next
//! state, which starts tracking its target afresh; when none holds the state
//! stays and its target is tracked on (an attractor while it is seen, else
//! the nearest one; a leader while it is heard busy, else the nearest busy
//! robot; a heard goal by its sender's latest; an area while it is whole,
//! else the nearest).
//!
//! Every value is read once, when the robot's controller is built; a tick
//! allocates nothing.

use crate::control::{Control, Device, MAX_TRANSITIONS, Output, broadcast, capped};
use crate::schemas::{Noise, move_to_goal, probe};
use crate::senses::Senses;
use fleet_core::behaviour::{Behaviour, Cond, GoalFrom, MAX_CONDS, Rule, Schema, Target, Trigger};
use fleet_core::config::CommLevel;
use fleet_core::params::Params;
use fleet_core::profile::DeviceProfile;
use fleet_core::wire::{NONE, Perception, RadioMsg, RobotSeen, RobotState};
use glam::Vec2;

/// What a state's target is at the moment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Memory {
    /// The state has no target (or heads home, which needs no memory).
    None,
    /// The state's target is gone.
    Lost,
    Attractor(i32),
    Area(Vec2),
    Leader {
        leader: u32,
        at: Vec2,
    },
    Goal {
        sender: u32,
        goal: Vec2,
    },
}

/// A schema with its values read.
#[derive(Clone, Copy, Debug)]
enum Active {
    MoveToGoal { gain: f32 },
    AvoidStaticObstacle { gain: f32, sphere: f32 },
    AvoidRobots { gain: f32, sphere: f32 },
    Noise { gain: f32, persistence: u32 },
    Probe { gain: f32 },
}

#[derive(Clone, Debug)]
struct Step {
    /// The first `n` hold the rule's conditions.
    conds: [Cond; MAX_CONDS],
    n: usize,
    to: usize,
    within: f32,
    steps: u32,
}

#[derive(Clone, Debug)]
struct StateRun {
    report: RobotState,
    target: Option<Target>,
    schemas: Vec<Active>,
    /// The `always` rules, then the state's, those of other levels left out.
    rules: Vec<Step>,
    state_bit: u8,
    goal: Option<GoalFrom>,
    /// Does it probe (so that a tick asks whether ground lies ahead)?
    probes: bool,
}

/// One robot running a behaviour file.
#[derive(Debug)]
pub struct Fsa {
    id: u32,
    comm: CommLevel,
    device: Device,
    states: Vec<StateRun>,
    noise: Noise,
    state: usize,
    memory: Memory,
    /// The step it entered its state in.
    entered: u32,
}

impl Fsa {
    /// Robot `id`'s acceptor of `behaviour` at level `comm`, with its noise
    /// generator seeded with `noise_seed`. The behaviour was checked when
    /// it was read (and the level by the run's configuration).
    pub fn new(
        id: u32,
        behaviour: &Behaviour,
        comm: CommLevel,
        noise_seed: u64,
        profile: &DeviceProfile,
        params: &Params,
    ) -> Fsa {
        let device = Device::new(profile, params);
        let f = |n: &fleet_core::behaviour::Num| n.get(params) as f32;
        let step = |r: &Rule| Step {
            conds: std::array::from_fn(|i| r.when.get(i).copied().unwrap_or(r.when[0])),
            n: r.when.len(),
            to: r.to,
            within: r.within.as_ref().map_or(0.0, f),
            steps: r.steps.as_ref().map_or(0, |n| n.get(params) as u32),
        };
        let here = |r: &&Rule| r.comm.is_empty() || r.comm.contains(&comm);
        let states = behaviour
            .states
            .iter()
            .map(|s| StateRun {
                report: s.report,
                target: s.target(),
                schemas: s
                    .schemas
                    .iter()
                    .map(|sc| match sc {
                        Schema::MoveToGoal { gain, .. } => Active::MoveToGoal { gain: f(gain) },
                        Schema::AvoidStaticObstacle { gain, sphere } => {
                            Active::AvoidStaticObstacle { gain: f(gain), sphere: f(sphere) }
                        }
                        Schema::AvoidRobots { gain, sphere } => {
                            Active::AvoidRobots { gain: f(gain), sphere: f(sphere) }
                        }
                        Schema::Noise { gain, persistence } => {
                            Active::Noise { gain: f(gain), persistence: persistence.get(params) as u32 }
                        }
                        Schema::Probe { gain } => Active::Probe { gain: f(gain) },
                    })
                    .collect(),
                rules: behaviour.always.iter().chain(&s.rules).filter(here).map(step).collect(),
                state_bit: s.state_bit.get(params) as u8,
                goal: s.goal,
                probes: s.schemas.iter().any(|sc| matches!(sc, Schema::Probe { .. })),
            })
            .collect();
        Fsa {
            id,
            comm,
            device,
            states,
            noise: Noise::new(noise_seed),
            state: behaviour.initial,
            memory: Memory::None,
            entered: 0,
        }
    }

    /// The index of its state in the behaviour's `states`.
    pub fn state(&self) -> usize {
        self.state
    }

    /// One perceive-decide-act cycle.
    pub fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        let senses = Senses::new(p, inbox);
        for _ in 0..MAX_TRANSITIONS {
            let (state, memory) = self.next(&senses);
            if (state, memory) == (self.state, self.memory) {
                break;
            }
            if state != self.state {
                self.entered = p.step;
            }
            (self.state, self.memory) = (state, memory);
        }
        let velocity = self.velocity(&senses);
        let st = &self.states[self.state];
        let target = match (st.target, self.memory) {
            (Some(Target::Attractor), Memory::Attractor(k)) => k,
            _ => NONE,
        };
        Output::new(p, self.id, velocity, st.report, target, self.message(&senses))
    }

    /// One pass of the rules from the current state.
    fn next(&self, s: &Senses) -> (usize, Memory) {
        let st = &self.states[self.state];
        let tracked = st.target.map_or(Memory::None, |t| self.track(t, self.memory, s));
        for rule in &st.rules {
            if rule.conds[..rule.n].iter().all(|c| self.holds(c.trigger, rule, tracked, s) != c.negate) {
                let to = &self.states[rule.to];
                return (rule.to, to.target.map_or(Memory::None, |t| self.track(t, Memory::None, s)));
            }
        }
        (self.state, tracked)
    }

    /// Where a target of kind `target` is now, from what it was.
    #[inline(always)]
    fn track(&self, target: Target, was: Memory, s: &Senses) -> Memory {
        let tracked = match (target, was) {
            (Target::Home, _) => return Memory::None,
            (Target::Attractor, was) => {
                let was = if let Memory::Attractor(k) = was { Some(k) } else { None };
                s.track_attractor(was).map(Memory::Attractor)
            }
            (Target::Area, was) => {
                let was = if let Memory::Area(c) = was { Some(c) } else { None };
                s.track_area(was, &self.device).map(Memory::Area)
            }
            (Target::Leader, was) => {
                let was = if let Memory::Leader { leader, .. } = was { Some(leader) } else { None };
                s.track_leader(was).map(|(leader, at)| Memory::Leader { leader, at })
            }
            (Target::HeardGoal, Memory::Goal { sender, goal }) => {
                Some(Memory::Goal { sender, goal: s.track_goal(sender, goal) })
            }
            (Target::HeardGoal, _) => s.nearest_goal(&self.device).map(|(sender, goal)| Memory::Goal { sender, goal }),
        };
        tracked.unwrap_or(Memory::Lost)
    }

    #[inline]
    fn holds(&self, t: Trigger, rule: &Step, tracked: Memory, s: &Senses) -> bool {
        match t {
            Trigger::Attached => s.p.attached != NONE,
            Trigger::Delivered | Trigger::Consumed => s.p.attached == NONE,
            Trigger::AttractorInRange => s.nearest_attractor().is_some(),
            Trigger::AreaInRange => s.nearest_area(&self.device).is_some(),
            Trigger::NothingAhead => !s.ahead(&self.device),
            Trigger::UngrazedNear => s.graze.as_ref().is_some_and(|v| v.any_within(s.pos, rule.within)),
            Trigger::HeardBusy => s.inbox.iter().any(|m| m.busy == 1),
            Trigger::HeardGoal => s.nearest_goal(&self.device).is_some(),
            Trigger::Arrived => self.point(tracked, s).is_some_and(|c| s.pos.distance(c) <= rule.within),
            Trigger::TargetLost => tracked == Memory::Lost,
            Trigger::Timer => s.p.step.saturating_sub(self.entered) >= rule.steps,
        }
    }

    /// Where a tracked target is.
    fn point(&self, m: Memory, s: &Senses) -> Option<Vec2> {
        match (m, self.states[self.state].target) {
            (Memory::Attractor(k), _) => s.attractor_position(k),
            (Memory::Area(c), _) | (Memory::Leader { at: c, .. }, _) | (Memory::Goal { goal: c, .. }, _) => Some(c),
            (Memory::None, Some(Target::Home)) => Some(Vec2::from(s.p.home)),
            (Memory::None | Memory::Lost, _) => None,
        }
    }

    /// The state's schemas summed in order, capped, times the maximum velocity.
    fn velocity(&mut self, s: &Senses) -> Vec2 {
        let d = self.device;
        let goal = self.point(self.memory, s);
        let ahead = self.states[self.state].probes && s.ahead(&d);
        let Fsa { states, noise, .. } = self;
        // The first term is the sum's start, as the built-in controller's
        // noise is: 0 + x is not x for x = -0.
        let mut sum: Option<Vec2> = None;
        let add = |sum: &mut Option<Vec2>, v: Vec2| *sum = Some(sum.map_or(v, |s| s + v));
        for schema in states[self.state].schemas.iter() {
            match *schema {
                Active::Noise { gain, persistence } => add(&mut sum, noise.sample(gain, persistence)),
                Active::MoveToGoal { gain } => {
                    if let Some(goal) = goal {
                        add(&mut sum, move_to_goal(s.pos, goal, gain));
                    }
                }
                Active::Probe { gain } => add(&mut sum, probe(Vec2::from(s.p.heading), gain, ahead)),
                Active::AvoidStaticObstacle { gain, sphere } => {
                    add(&mut sum, d.obstacle_repulsion(s.p, s.pos, sphere, gain))
                }
                Active::AvoidRobots { gain, sphere } => {
                    let mut robots = s.p.robots().iter();
                    let first = |r: &RobotSeen| d.robot_repulsion(s.pos, r.position, sphere, gain);
                    let mut acc = match sum {
                        Some(acc) => acc,
                        None => match robots.next() {
                            Some(r) => first(r),
                            None => continue,
                        },
                    };
                    for r in robots {
                        acc += first(r);
                    }
                    sum = Some(acc);
                }
            }
        }
        capped(sum.unwrap_or(Vec2::ZERO), d.max_velocity)
    }

    fn message(&self, s: &Senses) -> Option<RadioMsg> {
        let st = &self.states[self.state];
        let goal = || match st.goal? {
            GoalFrom::Target => self.point(self.memory, s),
            GoalFrom::Attached => s.attractor_position(s.p.attached),
            GoalFrom::Position => Some(s.pos),
        };
        broadcast(self.comm, s.p, self.id, || st.state_bit, goal)
    }
}

impl Control for Fsa {
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        Fsa::tick(self, p, inbox)
    }
}
