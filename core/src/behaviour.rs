//! Behaviour files: a robot's finite state acceptor as data, in the paper's
//! own vocabulary (docs/behaviours.md describes the format).
//!
//! A behaviour names its states; per state, the motor schemas it switches
//! on with their gains and spheres, what it reports to the arena, what it
//! broadcasts, and its transitions with their perceptual triggers. This
//! module reads and checks a file; `fleet_agent::fsa` runs it. Every
//! mistake is refused here, before anything runs, with the file, line and
//! column: a value the interpreter reads is always there and in range.
//!
//! ```
//! use fleet_core::behaviour::Behaviour;
//! let text = r#"
//! name = "sit"
//! task = "forage"
//! initial = "rest"
//! [states.rest]
//! report = "wander"
//! "#;
//! let b = Behaviour::parse(text, "sit.toml").unwrap();
//! assert_eq!(b.states[b.initial].name, "rest");
//! let bad = Behaviour::parse(&text.replace("\"rest\"\n[", "\"nap\"\n["), "sit.toml").unwrap_err();
//! assert!(bad.to_string().starts_with("sit.toml:4:11: "), "{bad}");
//! ```

use crate::file::{self, At, FileError};
use crate::params::Params;
use crate::task::{CommLevel, Task};
use crate::wire::RobotState;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// The behaviour files shipped in `behaviours/`, by name: the paper's three
/// tasks as the built-in controller runs them.
pub const SHIPPED: &[(&str, &str)] = &[
    ("forage", include_str!("../../behaviours/forage.toml")),
    ("consume", include_str!("../../behaviours/consume.toml")),
    ("graze", include_str!("../../behaviours/graze.toml")),
];

/// A number in a behaviour file: a literal, or the name of a parameter of
/// the set (`schema.*`, `task.*`) whose value it takes, so that
/// `params/model.toml` stays the default and `--set` still reaches it.
#[derive(Clone, Debug, PartialEq)]
pub enum Num {
    Value(f64),
    Param(String),
}

impl Num {
    fn param(name: &str) -> Num {
        Num::Param(name.to_string())
    }

    /// Its value under `params` (a name was checked when the file was read).
    pub fn get(&self, params: &Params) -> f64 {
        match self {
            Num::Value(v) => *v,
            Num::Param(name) => params.number(name).expect("a checked parameter name"),
        }
    }
}

/// What move-to-goal heads for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// An attractor it perceives: kept while seen, else the nearest.
    Attractor,
    /// The home base.
    Home,
    /// A goal it heard (goal communication): its sender's latest.
    HeardGoal,
    /// A busy robot it heard (state communication): kept while heard busy,
    /// else the nearest busy one.
    Leader,
    /// An ungrazed area it perceives: kept while whole, else the nearest.
    Area,
}

/// One motor schema of a state, with its values.
#[derive(Clone, Debug, PartialEq)]
pub enum Schema {
    MoveToGoal { target: Target, gain: Num },
    AvoidStaticObstacle { gain: Num, sphere: Num },
    AvoidRobots { gain: Num, sphere: Num },
    Noise { gain: Num, persistence: Num },
    Probe { gain: Num },
}

/// A perceptual trigger of a transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    /// The robot holds an attractor.
    Attached,
    /// It holds none (any more): delivered at home base.
    Delivered,
    /// It holds none (any more): eaten up.
    Consumed,
    /// It perceives an attractor.
    AttractorInRange,
    /// It perceives an ungrazed area.
    AreaInRange,
    /// No ungrazed ground lies ahead within the swath.
    NothingAhead,
    /// Ungrazed ground lies within `within` (default `task.graze_exit_radius`).
    UngrazedNear,
    /// It heard a robot whose state bit is 1.
    HeardBusy,
    /// It heard a goal farther than `task.goal_arrival_distance`.
    HeardGoal,
    /// It is within `within` (default `task.goal_arrival_distance`) of its target.
    Arrived,
    /// Its state's target is gone: nothing of its kind perceived or heard.
    TargetLost,
    /// It has been in this state for `steps` steps.
    Timer,
}

const TRIGGERS: &[(&str, Trigger)] = &[
    ("attached", Trigger::Attached),
    ("delivered", Trigger::Delivered),
    ("consumed", Trigger::Consumed),
    ("attractor_in_range", Trigger::AttractorInRange),
    ("area_in_range", Trigger::AreaInRange),
    ("nothing_ahead", Trigger::NothingAhead),
    ("ungrazed_near", Trigger::UngrazedNear),
    ("heard_busy", Trigger::HeardBusy),
    ("heard_goal", Trigger::HeardGoal),
    ("arrived", Trigger::Arrived),
    ("target_lost", Trigger::TargetLost),
    ("timer", Trigger::Timer),
];

/// A trigger, or its negation (`not NAME`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cond {
    pub trigger: Trigger,
    pub negate: bool,
}

/// The most conditions one transition's `when` may list.
pub const MAX_CONDS: usize = 4;
/// The most states a behaviour may have: far more than a reactive robot
/// needs (the shipped ones have five), and a bound on the work of reading
/// a file, whose rules name states by name.
pub const MAX_STATES: usize = 64;

/// One transition: when every condition holds, go to state `to`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    pub when: Vec<Cond>,
    pub to: usize,
    /// The communication levels it applies at (all when empty).
    pub comm: Vec<CommLevel>,
    /// The distance of `arrived` and `ungrazed_near`, in ft.
    pub within: Option<Num>,
    /// The steps of `timer`.
    pub steps: Option<Num>,
}

/// Where a broadcast goal comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalFrom {
    /// The state's target (an attractor's perceived position, an area's centre, ...).
    Target,
    /// The attractor the robot holds.
    Attached,
    /// The robot's own position.
    Position,
}

/// One state of the acceptor.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub name: String,
    /// What its commands report to the arena (which attaches only to robots
    /// in `acquire` and grazes only under robots in `graze`).
    pub report: RobotState,
    /// Summed in this order.
    pub schemas: Vec<Schema>,
    /// Checked in this order, after the behaviour's `always` rules.
    pub rules: Vec<Rule>,
    /// The state bit sent at level `state`.
    pub state_bit: Num,
    /// The goal sent at level `goal`; none: nothing is sent in this state.
    pub goal: Option<GoalFrom>,
}

impl State {
    /// The target of its move-to-goal, if it has one.
    pub fn target(&self) -> Option<Target> {
        self.schemas.iter().find_map(|s| match s {
            Schema::MoveToGoal { target, .. } => Some(*target),
            _ => None,
        })
    }
}

/// A checked behaviour.
#[derive(Clone, Debug, PartialEq)]
pub struct Behaviour {
    pub name: String,
    pub description: String,
    /// The task whose arena rules it is written for.
    pub task: Task,
    /// The communication levels it runs at.
    pub comm: Vec<CommLevel>,
    pub initial: usize,
    pub states: Vec<State>,
    /// Rules checked first in every state.
    pub always: Vec<Rule>,
    /// The file's text, as it was read (a sweep folder keeps it).
    pub text: String,
}

/// A behaviour file refused: where, and what is wrong.
pub type BehaviourError = FileError;

// What the file says, with where it says it.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDoc {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    task: Spanned<String>,
    initial: Spanned<String>,
    #[serde(default)]
    comm: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    always: Vec<Spanned<RuleDoc>>,
    states: Spanned<BTreeMap<Spanned<String>, Spanned<StateDoc>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StateDoc {
    report: Spanned<String>,
    #[serde(default)]
    schemas: Vec<Spanned<SchemaDoc>>,
    #[serde(default)]
    transitions: Vec<Spanned<RuleDoc>>,
    #[serde(default)]
    broadcast: Option<Spanned<BroadcastDoc>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SchemaDoc {
    schema: Spanned<String>,
    target: Option<Spanned<String>>,
    gain: Option<Spanned<toml::Value>>,
    sphere: Option<Spanned<toml::Value>>,
    persistence: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RuleDoc {
    when: Spanned<toml::Value>,
    to: Spanned<String>,
    comm: Option<Spanned<toml::Value>>,
    within: Option<Spanned<toml::Value>>,
    steps: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BroadcastDoc {
    state_bit: Option<Spanned<toml::Value>>,
    goal: Option<Spanned<String>>,
}

const REPORTS: &[(&str, RobotState)] = &[
    ("wander", RobotState::Wander),
    ("acquire", RobotState::Acquire),
    ("follow", RobotState::Follow),
    ("seek_goal", RobotState::SeekGoal),
    ("deliver", RobotState::Deliver),
    ("consume", RobotState::Consume),
    ("graze", RobotState::Graze),
];

const SCHEMAS: &[&str] = &["move_to_goal", "avoid_static_obstacle", "avoid_robots", "noise", "probe"];

const TARGETS: &[(&str, Target)] = &[
    ("attractor", Target::Attractor),
    ("home", Target::Home),
    ("heard_goal", Target::HeardGoal),
    ("leader", Target::Leader),
    ("area", Target::Area),
];

const GOALS: &[(&str, GoalFrom)] =
    &[("target", GoalFrom::Target), ("attached", GoalFrom::Attached), ("position", GoalFrom::Position)];

fn names<T>(table: &[(&str, T)]) -> String {
    table.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

fn lookup<T: Copy>(table: &[(&str, T)], name: &str) -> Option<T> {
    table.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
}

/// Reads one file: turns byte spans into line and column.
struct Reader<'a> {
    text: &'a str,
    origin: &'a str,
    params: &'a Params,
}

impl Reader<'_> {
    fn error(&self, span: Range<usize>, message: impl Into<String>) -> BehaviourError {
        FileError::at(self.origin, At::of(self.text, span), message)
    }

    /// A non-negative, finite number or a parameter's name; `what` names it.
    fn num(&self, v: &Spanned<toml::Value>, what: &str) -> Result<Num, BehaviourError> {
        let x = match v.get_ref() {
            toml::Value::Float(x) => *x,
            toml::Value::Integer(i) => *i as f64,
            toml::Value::String(name) => {
                return match self.params.number(name) {
                    Some(x) if x >= 0.0 => Ok(Num::Param(name.clone())),
                    Some(x) => Err(self.error(v.span(), format!("{what} '{name}' is {x}, below 0"))),
                    None => Err(self.error(
                        v.span(),
                        format!("{what}: '{name}' is not a number of the parameter set (fleet sim --print-params lists them: schema.* and task.*)"),
                    )),
                };
            }
            other => {
                return Err(self.error(v.span(), format!("{what} must be a number or a parameter's name, not {other}")));
            }
        };
        if !x.is_finite() {
            return Err(self.error(v.span(), format!("{what} {x} is not a finite number")));
        }
        if x < 0.0 {
            return Err(self.error(v.span(), format!("{what} {x} is negative")));
        }
        Ok(Num::Value(x))
    }

    fn num_or(&self, v: &Option<Spanned<toml::Value>>, what: &str, default: &str) -> Result<Num, BehaviourError> {
        v.as_ref().map_or(Ok(Num::param(default)), |v| self.num(v, what))
    }

    /// A whole number: a count of steps.
    fn count(&self, v: &Spanned<toml::Value>, what: &str) -> Result<Num, BehaviourError> {
        let n = self.num(v, what)?;
        let x = n.get(self.params);
        if x.fract() != 0.0 || x > u32::MAX as f64 {
            return Err(self.error(v.span(), format!("{what} {x} is not a whole number of steps")));
        }
        Ok(n)
    }

    fn schema(&self, doc: &Spanned<SchemaDoc>) -> Result<Schema, BehaviourError> {
        let d = doc.get_ref();
        let kind = d.schema.get_ref().as_str();
        let not_for = |key: &str, v: Option<Range<usize>>| match v {
            Some(span) => Err(self.error(span, format!("schema {kind} takes no {key}"))),
            None => Ok(()),
        };
        let gain = |default: Option<&str>| match (&d.gain, default) {
            (Some(v), _) => self.num(v, &format!("the gain of {kind}")),
            (None, Some(name)) => Ok(Num::param(name)),
            (None, None) => Err(self.error(doc.span(), format!("schema {kind} needs a gain"))),
        };
        let span = |v: &Option<Spanned<toml::Value>>| v.as_ref().map(Spanned::span);
        if kind != "move_to_goal" {
            not_for("target", d.target.as_ref().map(Spanned::span))?;
        }
        if kind != "noise" {
            not_for("persistence", span(&d.persistence))?;
        }
        if !matches!(kind, "avoid_static_obstacle" | "avoid_robots") {
            not_for("sphere", span(&d.sphere))?;
        }
        Ok(match kind {
            "move_to_goal" => {
                let t = d.target.as_ref().ok_or_else(|| {
                    self.error(doc.span(), format!("schema move_to_goal needs a target ({})", names(TARGETS)))
                })?;
                let target = lookup(TARGETS, t.get_ref()).ok_or_else(|| {
                    self.error(
                        t.span(),
                        format!("unknown target '{}' (expected one of: {})", t.get_ref(), names(TARGETS)),
                    )
                })?;
                Schema::MoveToGoal { target, gain: gain(Some("schema.goal_gain"))? }
            }
            "avoid_static_obstacle" => Schema::AvoidStaticObstacle {
                gain: gain(Some("schema.obstacle_gain"))?,
                sphere: self.num_or(&d.sphere, "the sphere of avoid_static_obstacle", "schema.obstacle_sphere")?,
            },
            "avoid_robots" => Schema::AvoidRobots {
                gain: gain(None)?,
                sphere: self.num_or(&d.sphere, "the sphere of avoid_robots", "schema.robot_sphere")?,
            },
            "noise" => {
                let persistence = d
                    .persistence
                    .as_ref()
                    .ok_or_else(|| self.error(doc.span(), "schema noise needs a persistence (steps)"))?;
                Schema::Noise { gain: gain(None)?, persistence: self.count(persistence, "the persistence of noise")? }
            }
            "probe" => Schema::Probe { gain: gain(Some("schema.probe_gain"))? },
            other => {
                return Err(self.error(
                    d.schema.span(),
                    format!("unknown schema '{other}' (expected one of: {})", SCHEMAS.join(", ")),
                ));
            }
        })
    }

    fn levels(&self, v: &Spanned<toml::Value>) -> Result<Vec<CommLevel>, BehaviourError> {
        let words: Vec<&toml::Value> = match v.get_ref() {
            toml::Value::Array(a) => a.iter().collect(),
            one => vec![one],
        };
        words
            .into_iter()
            .map(|w| {
                let s = w.as_str().ok_or_else(|| self.error(v.span(), "comm must name levels: none, state, goal"))?;
                s.parse::<CommLevel>().map_err(|e| self.error(v.span(), e))
            })
            .collect()
    }

    fn conds(&self, v: &Spanned<toml::Value>) -> Result<Vec<Cond>, BehaviourError> {
        let words: Vec<&toml::Value> = match v.get_ref() {
            toml::Value::Array(a) if !a.is_empty() && a.len() <= MAX_CONDS => a.iter().collect(),
            toml::Value::Array(a) if a.len() > MAX_CONDS => {
                return Err(self.error(v.span(), format!("'when' lists {} triggers; at most {MAX_CONDS}", a.len())));
            }
            toml::Value::Array(_) => return Err(self.error(v.span(), "'when' lists no trigger")),
            one => vec![one],
        };
        words
            .into_iter()
            .map(|w| {
                let s = w.as_str().ok_or_else(|| self.error(v.span(), "a trigger is a name, like \"attached\""))?;
                let (negate, name) = match s.strip_prefix("not ") {
                    Some(rest) => (true, rest.trim()),
                    None => (false, s.trim()),
                };
                let trigger = lookup(TRIGGERS, name).ok_or_else(|| {
                    self.error(v.span(), format!("unknown trigger '{name}' (expected one of: {})", names(TRIGGERS)))
                })?;
                Ok(Cond { trigger, negate })
            })
            .collect()
    }

    /// One transition of state `from` (None: an `always` rule), whose
    /// target is `target`.
    fn rule(
        &self,
        doc: &Spanned<RuleDoc>,
        states: &[&str],
        from: Option<(&str, Option<Target>)>,
    ) -> Result<Rule, BehaviourError> {
        let d = doc.get_ref();
        let when = self.conds(&d.when)?;
        let to = states.iter().position(|s| *s == d.to.get_ref()).ok_or_else(|| {
            self.error(
                d.to.span(),
                format!(
                    "transition to '{}', a state that does not exist (states: {})",
                    d.to.get_ref(),
                    states.join(", ")
                ),
            )
        })?;
        let has = |t: Trigger| when.iter().any(|c| c.trigger == t);
        let needs_within = has(Trigger::Arrived) || has(Trigger::UngrazedNear);
        if let (Some(w), false) = (&d.within, needs_within) {
            return Err(self.error(w.span(), "'within' belongs to the triggers arrived and ungrazed_near"));
        }
        if let (Some(s), false) = (&d.steps, has(Trigger::Timer)) {
            return Err(self.error(s.span(), "'steps' belongs to the trigger timer"));
        }
        for t in [Trigger::Arrived, Trigger::TargetLost] {
            let targetless = match from {
                Some((_, target)) => target.is_none(),
                None => true,
            };
            if has(t) && targetless {
                let which = from.map_or("an always rule".to_string(), |(s, _)| format!("state '{s}'"));
                return Err(self.error(
                    d.when.span(),
                    format!("{which} has no target (no move_to_goal), so '{}' cannot happen there", trigger_name(t)),
                ));
            }
        }
        let within = match (&d.within, has(Trigger::Arrived), has(Trigger::UngrazedNear)) {
            (Some(w), _, _) => Some(self.num(w, "'within'")?),
            (None, true, _) => Some(Num::param("task.goal_arrival_distance")),
            (None, false, true) => Some(Num::param("task.graze_exit_radius")),
            (None, false, false) => None,
        };
        let steps = match (&d.steps, has(Trigger::Timer)) {
            (Some(s), _) => Some(self.count(s, "'steps'")?),
            (None, true) => return Err(self.error(d.when.span(), "the trigger timer needs 'steps'")),
            (None, false) => None,
        };
        let comm = d.comm.as_ref().map_or(Ok(Vec::new()), |c| self.levels(c))?;
        Ok(Rule { when, to, comm, within, steps })
    }
}

fn trigger_name(t: Trigger) -> &'static str {
    TRIGGERS.iter().find(|(_, v)| *v == t).map_or("?", |(n, _)| n)
}

/// Which targets a task's world can give.
fn target_fits(task: Task, target: Target) -> bool {
    match target {
        Target::Attractor => task != Task::Graze,
        Target::Area => task == Task::Graze,
        Target::Home | Target::HeardGoal | Target::Leader => true,
    }
}

impl Behaviour {
    /// Read and check a behaviour file against the shipped parameter set.
    pub fn from_file(path: &Path) -> Result<Behaviour, BehaviourError> {
        Behaviour::parse(&file::read(path, "behaviour file")?, &path.display().to_string())
    }

    /// A shipped behaviour by name (see [`SHIPPED`]).
    pub fn shipped(name: &str) -> Option<Behaviour> {
        let (_, text) = SHIPPED.iter().find(|(n, _)| *n == name)?;
        Some(Behaviour::parse(text, &format!("behaviours/{name}.toml")).expect("a shipped behaviour is valid"))
    }

    /// [`Behaviour::from_file`], read once per process and path: a sweep's
    /// runs name their behaviour by its path.
    pub fn cached(path: &Path) -> Result<std::sync::Arc<Behaviour>, BehaviourError> {
        static READ: file::Cache<Behaviour> = file::Cache::new();
        READ.get(path, Behaviour::from_file)
    }

    /// Read and check behaviour-file text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Behaviour, BehaviourError> {
        let params = Params::builtin();
        let r = Reader { text, origin, params: &params };
        let doc: FileDoc = file::parse(text, origin)?;
        r.behaviour(doc)
    }
}

impl Reader<'_> {
    fn behaviour(&self, doc: FileDoc) -> Result<Behaviour, BehaviourError> {
        let task: Task = doc.task.get_ref().parse().map_err(|e| self.error(doc.task.span(), e))?;
        let comm = match &doc.comm {
            None => CommLevel::ALL.to_vec(),
            Some(c) => c
                .get_ref()
                .iter()
                .map(|l| l.get_ref().parse::<CommLevel>().map_err(|e| self.error(l.span(), e)))
                .collect::<Result<_, _>>()?,
        };
        if let Some(extra) = doc.states.get_ref().keys().nth(MAX_STATES) {
            return Err(self.error(extra.span(), format!("more than {MAX_STATES} states")));
        }
        let names: Vec<&str> = doc.states.get_ref().keys().map(|k| k.get_ref().as_str()).collect();
        if names.is_empty() {
            return Err(self.error(doc.states.span(), "the behaviour has no state"));
        }
        let initial = names.iter().position(|s| *s == doc.initial.get_ref()).ok_or_else(|| {
            self.error(
                doc.initial.span(),
                format!("initial state '{}' does not exist (states: {})", doc.initial.get_ref(), names.join(", ")),
            )
        })?;
        let always = doc.always.iter().map(|r| self.rule(r, &names, None)).collect::<Result<Vec<_>, _>>()?;
        let mut states = Vec::with_capacity(names.len());
        for (name, s) in doc.states.get_ref() {
            states.push(self.state(name, s, &names, task, &comm)?);
        }
        let b = Behaviour {
            name: doc.name.get_ref().clone(),
            description: doc.description,
            task,
            comm,
            initial,
            states,
            always,
            text: self.text.to_string(),
        };
        if let Some(lost) = b.unreachable() {
            let (key, _) = doc.states.get_ref().iter().nth(lost).expect("a state of the file");
            return Err(self.error(
                key.span(),
                format!("state '{}' is never reached: no transition from the initial state leads to it", key.get_ref()),
            ));
        }
        Ok(b)
    }

    fn state(
        &self,
        name: &Spanned<String>,
        doc: &Spanned<StateDoc>,
        names: &[&str],
        task: Task,
        comm: &[CommLevel],
    ) -> Result<State, BehaviourError> {
        let d = doc.get_ref();
        let report = lookup(REPORTS, d.report.get_ref()).ok_or_else(|| {
            self.error(
                d.report.span(),
                format!("unknown report '{}' (expected one of: {})", d.report.get_ref(), names_of(REPORTS)),
            )
        })?;
        let schemas = d.schemas.iter().map(|s| self.schema(s)).collect::<Result<Vec<_>, _>>()?;
        let goals: Vec<_> = d.schemas.iter().filter(|s| s.get_ref().schema.get_ref() == "move_to_goal").collect();
        if let Some(second) = goals.get(1) {
            return Err(self.error(second.span(), format!("state '{}' has two move_to_goal schemas", name.get_ref())));
        }
        let state = State {
            name: name.get_ref().clone(),
            report,
            schemas,
            rules: Vec::new(),
            state_bit: Num::Value(0.0),
            goal: None,
        };
        let target = state.target();
        if let (Some(t), Some(doc)) = (target, goals.first())
            && !target_fits(task, t)
        {
            let at = doc.get_ref().target.as_ref().map_or(doc.span(), Spanned::span);
            return Err(self.error(at, format!("a {task} world has no {} to head for", target_word(t))));
        }
        let rules = d
            .transitions
            .iter()
            .map(|r| self.rule(r, names, Some((name.get_ref(), target))))
            .collect::<Result<Vec<_>, _>>()?;
        let (state_bit, goal) = match &d.broadcast {
            None => (Num::Value(0.0), None),
            Some(b) => self.broadcast(b, name.get_ref(), target, comm)?,
        };
        Ok(State { rules, state_bit, goal, ..state })
    }

    fn broadcast(
        &self,
        b: &Spanned<BroadcastDoc>,
        state: &str,
        target: Option<Target>,
        comm: &[CommLevel],
    ) -> Result<(Num, Option<GoalFrom>), BehaviourError> {
        let d = b.get_ref();
        let carries = |level: CommLevel| comm.contains(&level);
        let state_bit = match &d.state_bit {
            None => Num::Value(0.0),
            Some(v) => {
                if !carries(CommLevel::State) {
                    return Err(self.error(
                        v.span(),
                        format!("state '{state}' broadcasts a state bit, but this behaviour runs only at {}: only level state carries one", levels(comm)),
                    ));
                }
                let n = self.num(v, "the state bit")?;
                let x = n.get(self.params);
                if x != 0.0 && x != 1.0 {
                    return Err(self.error(v.span(), format!("the state bit is one bit: 0 or 1, not {x}")));
                }
                n
            }
        };
        let goal = match &d.goal {
            None => None,
            Some(g) => {
                if !carries(CommLevel::Goal) {
                    return Err(self.error(
                        g.span(),
                        format!("state '{state}' broadcasts a goal, but this behaviour runs only at {}: only level goal carries one", levels(comm)),
                    ));
                }
                let from = lookup(GOALS, g.get_ref()).ok_or_else(|| {
                    self.error(g.span(), format!("unknown goal '{}' (expected one of: {})", g.get_ref(), names(GOALS)))
                })?;
                if from == GoalFrom::Target && target.is_none() {
                    return Err(self.error(
                        g.span(),
                        format!(
                            "state '{state}' broadcasts its target as its goal, but it has no target (no move_to_goal)"
                        ),
                    ));
                }
                Some(from)
            }
        };
        Ok((state_bit, goal))
    }
}

fn names_of(table: &[(&str, RobotState)]) -> String {
    names(table)
}

fn levels(comm: &[CommLevel]) -> String {
    let v: Vec<&str> = comm.iter().map(|c| c.name()).collect();
    format!("level{} {}", if v.len() == 1 { "" } else { "s" }, v.join(", "))
}

fn target_word(t: Target) -> &'static str {
    match t {
        Target::Attractor => "attractor",
        Target::Area => "ungrazed area",
        Target::Home => "home base",
        Target::HeardGoal => "heard goal",
        Target::Leader => "leader",
    }
}

impl Behaviour {
    /// The first state no transition from the initial state reaches.
    fn unreachable(&self) -> Option<usize> {
        let mut seen = vec![false; self.states.len()];
        let mut todo = vec![self.initial];
        seen[self.initial] = true;
        while let Some(s) = todo.pop() {
            for r in self.states[s].rules.iter().chain(&self.always) {
                if !seen[r.to] {
                    seen[r.to] = true;
                    todo.push(r.to);
                }
            }
        }
        seen.iter().position(|s| !s)
    }

    /// Can it run at level `comm`? An error naming the levels it can.
    pub fn check_level(&self, comm: CommLevel) -> Result<(), String> {
        if self.comm.contains(&comm) {
            Ok(())
        } else {
            Err(format!("behaviour '{}' runs at {}, not at level {comm}", self.name, levels(&self.comm)))
        }
    }
}

/// The setup file carries a behaviour as its text and name: every process
/// reads it again, so a fleet's agents run exactly what the launcher read.
pub mod as_text {
    use super::Behaviour;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::sync::Arc;

    #[derive(Serialize, Deserialize)]
    struct Carried {
        name: String,
        text: String,
    }

    pub fn serialize<S: Serializer>(b: &Option<Arc<Behaviour>>, s: S) -> Result<S::Ok, S::Error> {
        b.as_ref().map(|b| Carried { name: b.name.clone(), text: b.text.clone() }).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Arc<Behaviour>>, D::Error> {
        let carried = Option::<Carried>::deserialize(d)?;
        carried.map(|c| Behaviour::parse(&c.text, &c.name).map(Arc::new).map_err(serde::de::Error::custom)).transpose()
    }
}
