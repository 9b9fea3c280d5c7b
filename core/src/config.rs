//! The configuration of one run, validated once so that the world's `step`
//! and the controller's `tick` cannot fail.

use crate::behaviour::Behaviour;
use crate::params::{Overrides, Params};
use crate::profile::{DeviceProfile, ProfileError};
use crate::seed::{derive, stream};
use crate::task::named_enum;
pub use crate::task::{CommLevel, Task};
use crate::text::count;
use crate::wire::{MAX_COMM_DELAY, MAX_ROBOTS};
use crate::world_file::{WorldFile, WorldFileError};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;

/// Which attractor-mass range a world draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MassVariant {
    /// Uniform in `[2, 8]`.
    Baseline,
    /// Uniform in `[1, 4]` (the paper's low-mass Consume variant).
    Low,
}

named_enum!(MassVariant, "mass variant", Baseline => "baseline", Low => "low");

/// Degradation of the radio (model.md section 5): defaults hear everything.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Degradation {
    /// Probability that one message-receiver pair is dropped, in `[0, 1]`.
    pub drop_rate: f32,
    /// A receiver ignores senders farther than this, in feet.
    pub range: f32,
    /// Messages published at step `t` are read at `t + 1 + delay`.
    pub delay: u32,
}

impl Default for Degradation {
    fn default() -> Self {
        Degradation { drop_rate: 0.0, range: 100.0, delay: 0 }
    }
}

impl Degradation {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(0.0..=1.0).contains(&self.drop_rate) {
            return Err(ConfigError::DropRate(self.drop_rate));
        }
        if !(self.range.is_finite() && self.range >= 0.0) {
            return Err(ConfigError::CommRange(self.range));
        }
        if self.delay > MAX_COMM_DELAY {
            return Err(ConfigError::CommDelay(self.delay));
        }
        Ok(())
    }
}

/// Why a run configuration was refused. Each variant carries the bad value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("robot count {0} is outside 1..={MAX_ROBOTS}")]
    Robots(usize),
    #[error("work level {0} is outside 1..=7")]
    Work(u32),
    #[error("drop rate {0} is outside 0..=1")]
    DropRate(f32),
    #[error("communication range {0} ft must be a non-negative number of feet")]
    CommRange(f32),
    #[error("communication delay {0} steps exceeds the maximum of {MAX_COMM_DELAY}")]
    CommDelay(u32),
    #[error("obstacle coverage {0} % is outside 0..100")]
    Obstacles(f32),
    #[error("max steps {0} must be at least 1")]
    MaxSteps(u32),
    #[error("{} given for {}: give one for all, or one per robot", count(*given as u64, "device profile"), count(*robots as u64, "robot"))]
    ProfileCount { given: usize, robots: usize },
    #[error("--kill names robot {robot}, but the fleet has robots 0..{robots}")]
    KillRobot { robot: usize, robots: usize },
    #[error("a late command of robot {robot} at step {step} names a robot outside the fleet's 0..{robots}")]
    LateRobot { robot: usize, step: u32, robots: usize },
    #[error("a rejoin of robot {robot} at step {step} names a robot outside the fleet's 0..{robots}")]
    RejoinRobot { robot: usize, step: u32, robots: usize },
    #[error("--kill at step {step} is past the end of the run (max steps {max_steps})")]
    KillStep { step: u32, max_steps: u32 },
    #[error("robot {robot} is killed at step {step} while it is still down from an earlier kill")]
    KillTwice { robot: usize, step: u32 },
    #[error("--kill-random {kills} asks for more robots than the fleet's {robots}")]
    KillRandom { kills: usize, robots: usize },
    #[error("--restart-delay {0} must be at least 1 step")]
    RestartDelay(u32),
    #[error("behaviour '{name}' is written for {theirs}, but the run's task is {task}")]
    BehaviourTask { name: String, theirs: Task, task: Task },
    #[error("{0}")]
    BehaviourLevel(String),
    #[error("radio schedule step {step}: drop rate {rate} is outside 0..=1")]
    ScheduleRate { step: u32, rate: f32 },
    #[error("radio schedule step {step}: range {range} ft must be a non-negative number of feet")]
    ScheduleRange { step: u32, range: f32 },
    #[error("robot {robot} rejoins at step {step}, but no kill of it comes before")]
    RejoinUnkilled { robot: usize, step: u32 },
    #[error("--robots {robots} does not match the world file {origin}, which starts {}", count(*starts as u64, "robot"))]
    WorldRobots { robots: usize, starts: usize, origin: String },
}

/// One planned fault: robot `robot`'s agent is killed at the start of step
/// `step` (0: during start-up, before the first step).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Kill {
    pub robot: usize,
    pub step: u32,
}

impl FromStr for Kill {
    type Err = String;
    /// `ROBOT@STEP`, e.g. `2@150`.
    fn from_str(s: &str) -> Result<Kill, String> {
        let (r, t) = s.split_once('@').ok_or_else(|| format!("'{s}' is not ROBOT@STEP (for example 2@150)"))?;
        let robot = r.parse().map_err(|_| format!("'{r}' in '{s}' is not a robot index"))?;
        let step = t.parse().map_err(|_| format!("'{t}' in '{s}' is not a step number"))?;
        Ok(Kill { robot, step })
    }
}

/// A rejoin at a step of its own: robot `robot`'s restarted agent comes
/// back at the start of step `step` (a restart asked from the live view, as
/// its recording tells it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Rejoin {
    pub robot: usize,
    pub step: u32,
}

/// A command that came after its step (a real-time run, as its recording
/// tells it): robot `robot` kept its previous command in step `step`, though
/// its controller ran and its radio message went out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Late {
    pub robot: usize,
    pub step: u32,
}

/// Kills drawn from a run's seed (`--kill-random K[@STEP]`, a grid's
/// `kills`): `count` distinct robots, at step `at` or at seeded steps in
/// `1..=KILL_RANDOM_WINDOW`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RandomKills {
    pub count: usize,
    pub at: Option<u32>,
}

/// The faults of a run, known before it starts so that every transport
/// applies them at the same steps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultPlan {
    /// Sorted by step, then robot; the drawn kills of `random` included.
    pub kills: Vec<Kill>,
    /// The kills among `kills` drawn from the seed, as they were asked for
    /// (part of a sweep run's identity); absent when none were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomKills>,
    /// Killed agents are started again and rejoin in wander.
    pub restart: bool,
    /// Steps between a kill and the restarted agent's rejoining.
    pub restart_delay: u32,
    /// Rejoins at steps of their own, sorted by step: the first after a
    /// kill of its robot (and before the robot's next kill) is when that
    /// kill's robot comes back, whatever `restart` says. A run steered from
    /// the live view is replayed with these.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejoins: Vec<Rejoin>,
    /// Commands applied late, sorted by step then robot: a real-time run
    /// replayed keeps each robot's previous command where its run did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub late: Vec<Late>,
}

/// Steps within which `--kill-random` kills fall when no step is given
/// (chosen: runs of the paper's sizes are busy well past this point, so a
/// random kill hits a working fleet).
pub const KILL_RANDOM_WINDOW: u32 = 500;

/// Default steps between a kill and the restarted agent's rejoining (chosen:
/// one second at the robots' 10 Hz, the time a supervisor takes to notice a
/// crash and start a process again).
pub const DEFAULT_RESTART_DELAY: u32 = 10;

impl FaultPlan {
    /// `k` distinct robots, drawn from the run's seeded kill stream, each
    /// killed at `at` or at a step uniform in `1..=KILL_RANDOM_WINDOW`.
    pub fn random_kills(
        k: usize,
        at: Option<u32>,
        robots: usize,
        seed: u64,
        run: u32,
    ) -> Result<Vec<Kill>, ConfigError> {
        if k > robots {
            return Err(ConfigError::KillRandom { kills: k, robots });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(derive(&[seed, run as u64, stream::KILLS]));
        let mut ids: Vec<usize> = (0..robots).collect();
        // Partial Fisher-Yates: the first k are a uniform sample.
        for i in 0..k {
            let j = i + rng.random_range(0..robots - i);
            ids.swap(i, j);
        }
        Ok(ids[..k]
            .iter()
            .map(|&robot| Kill { robot, step: at.unwrap_or_else(|| rng.random_range(1..=KILL_RANDOM_WINDOW)) })
            .collect())
    }

    /// The step at which a robot killed at `step` rejoins by the restart
    /// rule (`restart`, `restart_delay`), if it restarts.
    pub fn rejoin_step(&self, step: u32) -> Option<u32> {
        self.restart.then(|| step.max(1) + self.restart_delay)
    }

    /// The step at which the robot of kill `k` comes back, if it does: its
    /// own rejoin (see [`FaultPlan::rejoins`]), else the restart rule.
    pub fn back_at(&self, k: &Kill) -> Option<u32> {
        let from = k.step.max(1);
        let next_kill =
            self.kills.iter().filter(|e| e.robot == k.robot && e.step.max(1) > from).map(|e| e.step.max(1)).min();
        let own = self.rejoins.iter().filter(|r| r.robot == k.robot && r.step > from).map(|r| r.step).min();
        match own {
            Some(s) if next_kill.is_none_or(|n| s <= n) => Some(s),
            _ => self.rejoin_step(k.step),
        }
    }

    /// Does robot `robot` keep its previous command in step `t` (a planned
    /// late command)?
    pub fn late_at(&self, robot: usize, t: u32) -> bool {
        !self.late.is_empty() && self.late.binary_search_by_key(&(t, robot), |l| (l.step, l.robot)).is_ok()
    }

    /// Is the robot of a kill of `robot` at `step` started again? A kill
    /// the plan does not hold (one asked from the live view) follows the
    /// restart rule.
    pub fn restarts(&self, robot: usize, step: u32) -> bool {
        match self.kills.iter().find(|k| k.robot == robot && k.step == step) {
            Some(k) => self.back_at(k).is_some(),
            None => self.restart,
        }
    }

    /// The kills carried out at the start of step `t` (a start-up kill, step
    /// 0, takes effect at step 1).
    pub fn kills_at(&self, t: u32) -> impl Iterator<Item = &Kill> {
        self.kills.iter().filter(move |k| k.step.max(1) == t)
    }

    /// The robots whose restarted agents rejoin at the start of step `t`.
    pub fn rejoins_at(&self, t: u32) -> impl Iterator<Item = usize> + '_ {
        self.kills.iter().filter(move |k| self.back_at(k) == Some(t)).map(|k| k.robot)
    }

    /// Is `robot` down from a planned kill and due to rejoin after step `t`?
    pub fn awaiting_rejoin(&self, robot: usize, t: u32) -> bool {
        self.kills
            .iter()
            .any(|k| k.robot == robot && k.step.max(1) <= t && self.back_at(k).is_some_and(|back| back > t))
    }

    fn validate(&mut self, robots: usize, max_steps: u32) -> Result<(), ConfigError> {
        self.kills.sort_by_key(|k| (k.step, k.robot));
        self.rejoins.sort_by_key(|r| (r.step, r.robot));
        self.late.sort_by_key(|l| (l.step, l.robot));
        self.late.dedup();
        if let Some(l) = self.late.iter().find(|l| l.robot >= robots) {
            return Err(ConfigError::LateRobot { robot: l.robot, step: l.step, robots });
        }
        for r in &self.rejoins {
            if r.robot >= robots {
                return Err(ConfigError::RejoinRobot { robot: r.robot, step: r.step, robots });
            }
            if r.step > max_steps {
                return Err(ConfigError::KillStep { step: r.step, max_steps });
            }
            if !self.kills.iter().any(|k| k.robot == r.robot && k.step.max(1) < r.step) {
                return Err(ConfigError::RejoinUnkilled { robot: r.robot, step: r.step });
            }
        }
        if self.restart && self.restart_delay == 0 {
            return Err(ConfigError::RestartDelay(0));
        }
        for (i, k) in self.kills.iter().enumerate() {
            if k.robot >= robots {
                return Err(ConfigError::KillRobot { robot: k.robot, robots });
            }
            if k.step > max_steps {
                return Err(ConfigError::KillStep { step: k.step, max_steps });
            }
            let earlier = self.kills[..i].iter().rfind(|e| e.robot == k.robot);
            if let Some(e) = earlier {
                let still_down = match self.back_at(e) {
                    Some(back) => k.step < back,
                    None => true,
                };
                if still_down {
                    return Err(ConfigError::KillTwice { robot: k.robot, step: k.step });
                }
            }
        }
        Ok(())
    }
}

/// Everything that determines a run. The world depends only on `seed`,
/// `run`, `work`, `obstacle_coverage`, `mass` (and the parameter set); never
/// on `robots`, `comm` or the profiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub task: Task,
    pub comm: CommLevel,
    pub robots: usize,
    /// Attractor count (Forage, Consume) or graze level (Graze), 1-7.
    pub work: u32,
    pub seed: u64,
    /// Scenario index: another index, another world.
    pub run: u32,
    /// Share of the arena covered by obstacles, in percent.
    pub obstacle_coverage_pct: f32,
    pub mass: MassVariant,
    pub degradation: Degradation,
    /// Changes of the drop rate during the run: from step `.0` on, the drop
    /// rate is `.1` (sorted by step; `--radio-off-at S` is `(S, 1.0)`).
    pub radio_schedule: Vec<(u32, f32)>,
    /// Changes of the radio's range during the run: from step `.0` on, it
    /// is `.1` feet (sorted by step; a range set from the live view, as
    /// its recording tells it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub range_schedule: Vec<(u32, f32)>,
    pub max_steps: u32,
    pub faults: FaultPlan,
    /// Values of the parameter set changed for this run (`--set`, a grid
    /// study's `set`), applied when the run is set up; absent when none is.
    #[serde(default, skip_serializing_if = "Overrides::is_empty")]
    pub set: Overrides,
    /// The behaviour file the robots run (`--behaviour`), in place of the
    /// built-in controller; absent when they run the built-in one.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "crate::behaviour::as_text")]
    pub behaviour: Option<Arc<Behaviour>>,
    /// The world file of a hand-made scene (`--world`), in place of the
    /// generated world; it fixes the team size and the starts. Absent: the
    /// world generated from the seed, run, work level, coverage and mass.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "crate::world_file::as_text")]
    pub world: Option<Arc<WorldFile>>,
}

impl RunConfig {
    /// A run of `task` at `comm` with `robots` at work level `work`, and
    /// for everything else the baseline: the parameter set's obstacle
    /// coverage and timeout, baseline masses, a radio that hears
    /// everything, no faults, no changed parameter.
    pub fn new(
        params: &Params,
        task: Task,
        comm: CommLevel,
        robots: usize,
        work: u32,
        seed: u64,
        run: u32,
    ) -> RunConfig {
        RunConfig {
            task,
            comm,
            robots,
            work,
            seed,
            run,
            obstacle_coverage_pct: params.obstacle_coverage_pct(),
            mass: MassVariant::Baseline,
            degradation: Degradation::default(),
            radio_schedule: Vec::new(),
            range_schedule: Vec::new(),
            max_steps: params.world.max_steps.value,
            faults: FaultPlan { restart_delay: DEFAULT_RESTART_DELAY, ..FaultPlan::default() },
            set: Overrides::new(),
            behaviour: None,
            world: None,
        }
    }

    /// Add `count` kills drawn from the run's seed (see [`RandomKills`]),
    /// at `at` or at seeded steps; refused when there are not that many
    /// robots. The team size, seed and run index must be final.
    pub fn kill_random(&mut self, count: usize, at: Option<u32>) -> Result<(), ConfigError> {
        let drawn = FaultPlan::random_kills(count, at, self.robots, self.seed, self.run)?;
        self.faults.kills.extend(drawn);
        self.faults.random = (count > 0).then_some(RandomKills { count, at });
        Ok(())
    }

    /// The drop rate is `rate` from `step` on, over any change planned for
    /// that step (a rate set from the live view). The schedule stays sorted.
    pub fn drop_rate_from(&mut self, step: u32, rate: f32) {
        insert_from(&mut self.radio_schedule, step, rate);
    }

    /// The radio's range is `range` feet from `step` on (as
    /// [`RunConfig::drop_rate_from`]).
    pub fn range_from(&mut self, step: u32, range: f32) {
        insert_from(&mut self.range_schedule, step, range);
    }

    /// The radio degradation in force when messages are read at `step`.
    #[inline]
    pub fn degradation_at(&self, step: u32) -> Degradation {
        let mut d = self.degradation;
        for &(from, rate) in &self.radio_schedule {
            if from <= step {
                d.drop_rate = rate;
            }
        }
        for &(from, range) in &self.range_schedule {
            if from <= step {
                d.range = range;
            }
        }
        d
    }

    /// Check every value; sorts the fault plan and the radio schedule.
    pub fn validate(&mut self) -> Result<(), ConfigError> {
        if self.robots == 0 || self.robots > MAX_ROBOTS {
            return Err(ConfigError::Robots(self.robots));
        }
        if !(1..=7).contains(&self.work) {
            return Err(ConfigError::Work(self.work));
        }
        if !(self.obstacle_coverage_pct.is_finite() && (0.0..100.0).contains(&self.obstacle_coverage_pct)) {
            return Err(ConfigError::Obstacles(self.obstacle_coverage_pct));
        }
        if self.max_steps == 0 {
            return Err(ConfigError::MaxSteps(self.max_steps));
        }
        self.radio_schedule.sort_by_key(|&(step, _)| step);
        for &(step, rate) in &self.radio_schedule {
            if !(0.0..=1.0).contains(&rate) {
                return Err(ConfigError::ScheduleRate { step, rate });
            }
        }
        self.range_schedule.sort_by_key(|&(step, _)| step);
        for &(step, range) in &self.range_schedule {
            if !(range.is_finite() && range >= 0.0) {
                return Err(ConfigError::ScheduleRange { step, range });
            }
        }
        if let Some(b) = &self.behaviour {
            if b.task != self.task {
                return Err(ConfigError::BehaviourTask { name: b.name.clone(), theirs: b.task, task: self.task });
            }
            b.check_level(self.comm).map_err(ConfigError::BehaviourLevel)?;
        }
        if let Some(w) = &self.world
            && w.starts.len() != self.robots
        {
            return Err(ConfigError::WorldRobots {
                robots: self.robots,
                starts: w.starts.len(),
                origin: w.origin.clone(),
            });
        }
        self.faults.validate(self.robots, self.max_steps)?;
        self.degradation.validate()
    }
}

/// Put `(step, value)` into a schedule sorted by step, after every entry
/// for `step` or before it: in force from `step`, over any entry for it.
fn insert_from(schedule: &mut Vec<(u32, f32)>, step: u32, value: f32) {
    let at = schedule.partition_point(|&(s, _)| s <= step);
    schedule.insert(at, (step, value));
}

/// Why a run could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Profile(#[from] ProfileError),
    #[error(transparent)]
    Params(#[from] crate::params::ParamsError),
    #[error("cannot read run setup {path}: {message}")]
    Read { path: String, message: String },
    #[error("refusing the run setup {path}: {why}")]
    Unsafe { path: String, why: String },
    #[error(transparent)]
    World(#[from] WorldFileError),
}

/// A validated run: configuration, parameter set and one device profile per
/// robot. This is what the launcher hands every process of a fleet, so that
/// all of them run with identical values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    pub config: RunConfig,
    pub params: Params,
    pub profiles: Vec<DeviceProfile>,
    /// The robots that run a program of their own as their agent (`fleet
    /// run --agent-command`), by robot, in id order: their commands are not
    /// the built-in controller's, so the setup alone does not replay them.
    /// Absent (empty) when every robot runs the built-in agent, as in every
    /// setup written before the field existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub own_agents: Vec<OwnAgent>,
}

/// A robot whose agent is a program of one's own, and that program's
/// command line as given.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct OwnAgent {
    pub robot: usize,
    pub command: String,
}

impl Setup {
    /// Apply the run's `set` to the parameter set `base`, resolve
    /// `profile_names` (none: baseline; one: for every robot; or one per
    /// robot) and validate everything.
    pub fn new(config: RunConfig, base: Params, profile_names: &[String]) -> Result<Setup, SetupError> {
        let params = if config.set.is_empty() { base } else { base.with_overrides(&config.set)? };
        Setup::with_params(config, params, profile_names)
    }

    /// As [`Setup::new`] with `params` the run's own parameter set, its
    /// `set` already applied (a sweep works out each variant's set once,
    /// not once per run).
    /// A world file's arena size and home base replace the parameter set's,
    /// and the file is checked against the result.
    pub fn with_params(
        mut config: RunConfig,
        mut params: Params,
        profile_names: &[String],
    ) -> Result<Setup, SetupError> {
        if let Some(w) = &config.world {
            w.apply(&mut params);
            params.validate()?;
            w.check(&params, config.task)?;
        }
        config.validate()?;
        let names: Vec<&str> = match profile_names.len() {
            0 => vec!["baseline"; config.robots],
            1 => vec![profile_names[0].as_str(); config.robots],
            n if n == config.robots => profile_names.iter().map(String::as_str).collect(),
            given => return Err(ConfigError::ProfileCount { given, robots: config.robots }.into()),
        };
        let mut resolved: Vec<(&str, DeviceProfile)> = Vec::new();
        let mut profiles = Vec::with_capacity(names.len());
        for name in names {
            let p = match resolved.iter().find(|(n, _)| *n == name) {
                Some((_, p)) => p.clone(),
                None => {
                    let p = DeviceProfile::load(name, &params)?;
                    resolved.push((name, p.clone()));
                    p
                }
            };
            profiles.push(p);
        }
        Ok(Setup { config, params, profiles, own_agents: Vec::new() })
    }

    /// Write the setup as JSON (for the processes of a fleet).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a setup serializes")
    }

    /// Read a setup written by [`Setup::to_json`], validating it again.
    ///
    /// The file must be this user's own, as the launcher makes it: a regular
    /// file, not a link, in a folder that is not a link, that this user
    /// owns and nobody else may write. (A setup in a folder another user
    /// made first could point a process anywhere.)
    pub fn from_file(path: &Path) -> Result<Setup, SetupError> {
        use std::io::Read;
        use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
        let read = |message: String| SetupError::Read { path: path.display().to_string(), message };
        let unsafe_ = |why: String| SetupError::Unsafe { path: path.display().to_string(), why };
        // SAFETY: a plain system call.
        let me = unsafe { libc::geteuid() };
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let d = std::fs::symlink_metadata(dir).map_err(|e| read(e.to_string()))?;
        if !d.is_dir() {
            return Err(unsafe_(format!("its folder {} is a link, not a folder", dir.display())));
        }
        if d.uid() != me {
            return Err(unsafe_(format!("its folder {} belongs to user {}, not to user {me}", dir.display(), d.uid())));
        }
        if d.mode() & 0o022 != 0 {
            return Err(unsafe_(format!(
                "others may write its folder {} (mode {:o})",
                dir.display(),
                d.mode() & 0o777
            )));
        }
        let mut file =
            std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW).open(path).map_err(|e| {
                match e.raw_os_error() {
                    Some(libc::ELOOP) => unsafe_("it is a link".into()),
                    _ => read(e.to_string()),
                }
            })?;
        let m = file.metadata().map_err(|e| read(e.to_string()))?;
        if !m.is_file() || m.uid() != me {
            return Err(unsafe_(format!("it is not a regular file of user {me}")));
        }
        let mut text = String::new();
        file.read_to_string(&mut text).map_err(|e| read(e.to_string()))?;
        let mut setup: Setup = serde_json::from_str(&text).map_err(|e| read(e.to_string()))?;
        setup.config.validate()?;
        setup.params.validate()?;
        if let Some(w) = &setup.config.world {
            w.check(&setup.params, setup.config.task)?;
        }
        if setup.profiles.len() != setup.config.robots {
            return Err(ConfigError::ProfileCount { given: setup.profiles.len(), robots: setup.config.robots }.into());
        }
        Ok(setup)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_errors_name_the_value() {
        assert_eq!("graze".parse::<Task>(), Ok(Task::Graze));
        assert_eq!("goal".parse::<CommLevel>(), Ok(CommLevel::Goal));
        let e = "fly".parse::<Task>().unwrap_err();
        assert!(e.contains("'fly'") && e.contains("forage"), "{e}");
    }

    #[test]
    fn validation_names_bad_values() {
        let ok = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 3, 3, 1, 0);
        assert!(ok.clone().validate().is_ok());
        let mut c = ok.clone();
        c.robots = 0;
        assert_eq!(c.validate(), Err(ConfigError::Robots(0)));
        let mut c = ok.clone();
        c.work = 8;
        assert!(c.validate().unwrap_err().to_string().contains('8'));
        let mut c = ok.clone();
        c.degradation.drop_rate = 1.5;
        assert_eq!(c.validate().unwrap_err().to_string(), "drop rate 1.5 is outside 0..=1");
        let mut c = ok.clone();
        c.degradation.drop_rate = f32::NAN;
        assert!(c.validate().is_err());
        let mut c = ok.clone();
        c.degradation.delay = 33;
        assert!(c.validate().is_err());
        let mut c = ok;
        c.obstacle_coverage_pct = -1.0;
        assert!(c.validate().is_err());
    }

    #[test]
    fn kills_are_checked_and_sorted() {
        let base = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 3, 3, 1, 0);
        let with = |kills: Vec<Kill>, restart: bool| {
            let mut c = base.clone();
            c.faults.kills = kills;
            c.faults.restart = restart;
            c.validate().map(|_| c.faults.kills)
        };
        assert_eq!("2@150".parse::<Kill>(), Ok(Kill { robot: 2, step: 150 }));
        assert!("2".parse::<Kill>().unwrap_err().contains("ROBOT@STEP"));
        assert!("x@3".parse::<Kill>().unwrap_err().contains("'x'"));
        let sorted = with(vec![Kill { robot: 1, step: 90 }, Kill { robot: 0, step: 10 }], false).unwrap();
        assert_eq!(sorted[0], Kill { robot: 0, step: 10 });
        let e = with(vec![Kill { robot: 3, step: 10 }], false).unwrap_err();
        assert_eq!(e.to_string(), "--kill names robot 3, but the fleet has robots 0..3");
        let e = with(vec![Kill { robot: 0, step: 9000 }], false).unwrap_err();
        assert!(e.to_string().contains("9000"), "{e}");
        assert!(with(vec![Kill { robot: 0, step: 10 }, Kill { robot: 0, step: 50 }], false).is_err());
        assert!(with(vec![Kill { robot: 0, step: 10 }, Kill { robot: 0, step: 15 }], true).is_err());
        assert!(with(vec![Kill { robot: 0, step: 10 }, Kill { robot: 0, step: 50 }], true).is_ok());
        // A rejoin of its own needs a kill before it, and lets the robot be killed again after.
        let mut c = base.clone();
        c.faults.kills = vec![Kill { robot: 0, step: 10 }, Kill { robot: 0, step: 50 }];
        c.faults.rejoins = vec![Rejoin { robot: 0, step: 20 }];
        assert!(c.validate().is_ok());
        c.faults.rejoins = vec![Rejoin { robot: 1, step: 20 }];
        assert_eq!(c.validate().unwrap_err(), ConfigError::RejoinUnkilled { robot: 1, step: 20 });
        c.range_schedule = vec![(5, f32::NAN)];
        c.faults.rejoins.clear();
        assert!(c.validate().unwrap_err().to_string().contains("range NaN ft"));
    }

    #[test]
    fn the_plan_says_what_is_due_when() {
        let plan = FaultPlan {
            kills: vec![Kill { robot: 2, step: 0 }, Kill { robot: 1, step: 30 }],
            random: None,
            restart: true,
            restart_delay: 10,
            rejoins: Vec::new(),
            late: vec![Late { robot: 0, step: 12 }],
        };
        assert!(plan.late_at(0, 12) && !plan.late_at(0, 13) && !plan.late_at(1, 12));
        assert_eq!(plan.kills_at(1).map(|k| k.robot).collect::<Vec<_>>(), vec![2]);
        assert_eq!(plan.kills_at(30).map(|k| k.robot).collect::<Vec<_>>(), vec![1]);
        assert_eq!(plan.kills_at(0).count(), 0);
        assert_eq!(plan.rejoins_at(11).collect::<Vec<_>>(), vec![2]);
        assert_eq!(plan.rejoins_at(40).collect::<Vec<_>>(), vec![1]);
        assert!(plan.awaiting_rejoin(1, 35) && !plan.awaiting_rejoin(1, 40) && !plan.awaiting_rejoin(1, 29));
        let no_restart = FaultPlan { restart: false, ..plan.clone() };
        assert_eq!(no_restart.rejoins_at(11).count(), 0);
        assert!(!no_restart.awaiting_rejoin(1, 35));
        // A rejoin of its own overrides the rule for its kill only.
        let own = FaultPlan { rejoins: vec![Rejoin { robot: 1, step: 33 }], ..plan.clone() };
        assert_eq!(own.rejoins_at(33).collect::<Vec<_>>(), vec![1]);
        assert_eq!(own.rejoins_at(40).count(), 0);
        assert_eq!(own.rejoins_at(11).collect::<Vec<_>>(), vec![2]);
        assert!(own.awaiting_rejoin(1, 32) && !own.awaiting_rejoin(1, 33));
        let own = FaultPlan { rejoins: vec![Rejoin { robot: 1, step: 77 }], ..no_restart.clone() };
        assert_eq!(own.rejoins_at(77).collect::<Vec<_>>(), vec![1]);
        assert!(own.restarts(1, 30) && !own.restarts(2, 0) && !own.restarts(0, 50));
        assert!(plan.restarts(0, 50), "a kill the plan does not hold follows the rule");
    }

    #[test]
    fn random_kills_are_seeded_and_distinct() {
        let a = FaultPlan::random_kills(3, None, 5, 7, 0).unwrap();
        assert_eq!(a, FaultPlan::random_kills(3, None, 5, 7, 0).unwrap());
        let mut robots: Vec<usize> = a.iter().map(|k| k.robot).collect();
        robots.sort();
        robots.dedup();
        assert_eq!(robots.len(), 3);
        assert!(a.iter().all(|k| (1..=KILL_RANDOM_WINDOW).contains(&k.step)));
        assert!(FaultPlan::random_kills(2, Some(40), 5, 7, 0).unwrap().iter().all(|k| k.step == 40));
        assert!(FaultPlan::random_kills(6, None, 5, 7, 0).is_err());
    }

    #[test]
    fn a_setup_read_back_has_its_parameter_set_checked_again() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("fleet-setup-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        let config = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 2, 1, 1, 0);
        let mut setup = Setup::new(config, Params::builtin(), &[]).unwrap();
        let path = dir.join("setup.json");
        std::fs::write(&path, setup.to_json()).unwrap();
        assert_eq!(Setup::from_file(&path).unwrap(), setup);
        setup.params.task.consume_rate.value = -1.0;
        std::fs::write(&path, setup.to_json()).unwrap();
        let e = Setup::from_file(&path).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("task.consume_rate") && e.contains("-1"), "{e}");
    }

    #[test]
    fn radio_schedule_changes_the_drop_rate() {
        let mut c = RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::Goal, 3, 3, 1, 0);
        c.radio_schedule = vec![(200, 1.0), (100, 0.5)];
        c.validate().unwrap();
        assert_eq!(c.degradation_at(99).drop_rate, 0.0);
        assert_eq!(c.degradation_at(100).drop_rate, 0.5);
        assert_eq!(c.degradation_at(250).drop_rate, 1.0);
        c.radio_schedule = vec![(5, 2.0)];
        assert!(c.validate().is_err());
    }
}
