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

use crate::controller::{
    Control, MAX_TRANSITIONS, Output, attractor_position, nearest_attractor, nearest_busy, nearest_goal,
};
use crate::graze::{GrazeView, Patches};
use crate::schemas::{Noise, avoid_perceived_obstacles, avoid_static_obstacle, move_to_goal, probe};
use fleet_core::behaviour::{Behaviour, Cond, GoalFrom, MAX_CONDS, Rule, Schema, Target, Trigger};
use fleet_core::config::CommLevel;
use fleet_core::params::{Params, SphereFrom};
use fleet_core::profile::{DeviceProfile, PerceptionKind};
use fleet_core::wire::{Command, NONE, Perception, RadioMsg, RobotSeen, RobotState};
use glam::Vec2;
use std::cell::{Cell, OnceCell};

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

/// The robot's own values, from its device profile and the parameter set.
#[derive(Clone, Copy, Debug)]
struct Device {
    max_velocity: f32,
    clearance: f32,
    attractor_range: f32,
    sphere_from: SphereFrom,
    obstacle_margin: f32,
    inside: f32,
    graze_half_swath: f32,
    graze_area: usize,
    arrival: f32,
    sonar: bool,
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

/// What one tick has worked out about its slice and inbox, each at most once.
struct Senses<'a> {
    p: &'a Perception,
    pos: Vec2,
    inbox: &'a [RadioMsg],
    graze: Option<GrazeView<'a>>,
    patches: OnceCell<Patches>,
    ahead: Cell<Option<bool>>,
    nearest_attractor: Cell<Option<Option<i32>>>,
    nearest_area: Cell<Option<Option<Vec2>>>,
}

fn memo<T: Copy>(cell: &Cell<Option<T>>, f: impl FnOnce() -> T) -> T {
    if let Some(v) = cell.get() {
        return v;
    }
    let v = f();
    cell.set(Some(v));
    v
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
        let t = &params.task;
        let device = Device {
            max_velocity: profile.max_velocity,
            clearance: profile.clearance,
            attractor_range: profile.attractor_range,
            sphere_from: params.obstacle_sphere_from(),
            obstacle_margin: params.schema.obstacle_min_margin.value,
            inside: params.schema.inside_magnitude.value,
            graze_half_swath: t.graze_swath.value / 2.0,
            graze_area: t.graze_area_cells.value as usize,
            arrival: t.goal_arrival_distance.value,
            sonar: profile.perception == PerceptionKind::Sonar24,
        };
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
        let senses = Senses {
            p,
            pos: Vec2::from(p.position),
            inbox,
            graze: GrazeView::new(p),
            patches: OnceCell::new(),
            ahead: Cell::new(None),
            nearest_attractor: Cell::new(None),
            nearest_area: Cell::new(None),
        };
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
        let message = self.message(&senses);
        let command = Command {
            t_published: p.t_published,
            t_received: 0,
            t_computed: 0,
            t_sent: 0,
            step: p.step,
            robot: self.id,
            velocity: velocity.into(),
            state: st.report as u8,
            radio: message.is_some() as u8,
            _pad: [0; 2],
            target,
        };
        Output { command, message }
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
        let or_lost = |m: Option<Memory>| m.unwrap_or(Memory::Lost);
        match target {
            Target::Home => Memory::None,
            Target::Attractor => match was {
                Memory::Attractor(k) if s.p.attractors().iter().any(|a| a.id == k) => was,
                _ => or_lost(self.nearest_attractor(s).map(Memory::Attractor)),
            },
            Target::Area => {
                let Some(view) = &s.graze else { return Memory::Lost };
                match was {
                    Memory::Area(c) if self.area_intact(view, c, s) => was,
                    _ => or_lost(self.nearest_area(s).map(Memory::Area)),
                }
            }
            Target::Leader => {
                let heard = match was {
                    Memory::Leader { leader, .. } => s.inbox.iter().find(|m| m.sender == leader && m.busy == 1),
                    _ => None,
                };
                match heard {
                    Some(m) => Memory::Leader { leader: m.sender, at: m.position.into() },
                    None => or_lost(nearest_busy(s.inbox, s.pos).map(|(leader, at)| Memory::Leader { leader, at })),
                }
            }
            Target::HeardGoal => match was {
                Memory::Goal { sender, goal } => {
                    let goal = s
                        .inbox
                        .iter()
                        .find(|m| m.sender == sender && m.has_goal == 1)
                        .map_or(goal, |m| Vec2::from(m.goal));
                    Memory::Goal { sender, goal }
                }
                _ => or_lost(self.nearest_goal(s).map(|(sender, goal)| Memory::Goal { sender, goal })),
            },
        }
    }

    #[inline]
    fn holds(&self, t: Trigger, rule: &Step, tracked: Memory, s: &Senses) -> bool {
        match t {
            Trigger::Attached => s.p.attached != NONE,
            Trigger::Delivered | Trigger::Consumed => s.p.attached == NONE,
            Trigger::AttractorInRange => self.nearest_attractor(s).is_some(),
            Trigger::AreaInRange => self.nearest_area(s).is_some(),
            Trigger::NothingAhead => !self.ahead(s),
            Trigger::UngrazedNear => s.graze.as_ref().is_some_and(|v| v.any_within(s.pos, rule.within)),
            Trigger::HeardBusy => s.inbox.iter().any(|m| m.busy == 1),
            Trigger::HeardGoal => self.nearest_goal(s).is_some(),
            Trigger::Arrived => self.point(tracked, s).is_some_and(|c| s.pos.distance(c) <= rule.within),
            Trigger::TargetLost => tracked == Memory::Lost,
            Trigger::Timer => s.p.step.saturating_sub(self.entered) >= rule.steps,
        }
    }

    /// Where a tracked target is.
    fn point(&self, m: Memory, s: &Senses) -> Option<Vec2> {
        match (m, self.states[self.state].target) {
            (Memory::Attractor(k), _) => attractor_position(s.p, k),
            (Memory::Area(c), _) | (Memory::Leader { at: c, .. }, _) | (Memory::Goal { goal: c, .. }, _) => Some(c),
            (Memory::None, Some(Target::Home)) => Some(Vec2::from(s.p.home)),
            (Memory::None | Memory::Lost, _) => None,
        }
    }

    fn nearest_attractor(&self, s: &Senses) -> Option<i32> {
        memo(&s.nearest_attractor, || nearest_attractor(s.p, s.pos))
    }

    fn nearest_goal(&self, s: &Senses) -> Option<(u32, Vec2)> {
        nearest_goal(s.inbox, s.pos, self.device.arrival)
    }

    fn nearest_area(&self, s: &Senses) -> Option<Vec2> {
        memo(&s.nearest_area, || {
            let view = s.graze.as_ref()?;
            match self.device.graze_area {
                1 => view.nearest(s.pos),
                side => s.patches.get_or_init(|| Patches::new(view, side)).nearest(s.pos),
            }
        })
    }

    fn area_intact(&self, view: &GrazeView, centre: Vec2, s: &Senses) -> bool {
        match self.device.graze_area {
            1 => view.ungrazed_at(centre),
            side => s.patches.get_or_init(|| Patches::new(view, side)).whole_at(centre),
        }
    }

    fn ahead(&self, s: &Senses) -> bool {
        let d = &self.device;
        memo(&s.ahead, || {
            s.graze
                .as_ref()
                .is_some_and(|v| v.any_ahead(s.pos, Vec2::from(s.p.heading), d.graze_half_swath, d.attractor_range))
        })
    }

    /// The state's schemas summed in order, capped, times the maximum velocity.
    fn velocity(&mut self, s: &Senses) -> Vec2 {
        let d = self.device;
        let goal = self.point(self.memory, s);
        let ahead = self.states[self.state].probes && self.ahead(s);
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
                    let sphere = (sphere, d.obstacle_margin, d.sphere_from);
                    let v = avoid_perceived_obstacles(s.p, s.pos, d.sonar, d.clearance, sphere, gain, d.inside);
                    add(&mut sum, v)
                }
                Active::AvoidRobots { gain, sphere } => {
                    let mut robots = s.p.robots().iter();
                    let first = |r: &RobotSeen| {
                        avoid_static_obstacle(s.pos, r.position.into(), 0.0, sphere, gain, d.inside, 0.0)
                    };
                    let mut acc = match sum {
                        Some(acc) => acc,
                        None => match robots.next() {
                            Some(r) => first(r),
                            None => continue,
                        },
                    };
                    for r in robots {
                        acc += avoid_static_obstacle(s.pos, r.position.into(), 0.0, sphere, gain, d.inside, 0.0);
                    }
                    sum = Some(acc);
                }
            }
        }
        let mut sum = sum.unwrap_or(Vec2::ZERO);
        if sum.length_squared() > 1.0 {
            sum = sum.normalize();
        }
        sum * d.max_velocity
    }

    fn message(&self, s: &Senses) -> Option<RadioMsg> {
        let st = &self.states[self.state];
        let base = RadioMsg { step: s.p.step, sender: self.id, position: s.pos.into(), ..RadioMsg::default() };
        match self.comm {
            CommLevel::None => None,
            CommLevel::State => Some(RadioMsg { busy: st.state_bit, ..base }),
            CommLevel::Goal => {
                let goal = match st.goal? {
                    GoalFrom::Target => self.point(self.memory, s),
                    GoalFrom::Attached => attractor_position(s.p, s.p.attached),
                    GoalFrom::Position => Some(s.pos),
                }?;
                Some(RadioMsg { busy: 1, has_goal: 1, goal: goal.into(), ..base })
            }
        }
    }
}

impl Control for Fsa {
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        Fsa::tick(self, p, inbox)
    }
}
