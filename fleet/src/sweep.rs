//! `fleet sweep`: a grid of runs, run in-process on all cores (or through
//! real fleets), one record per run appended to a folder as it finishes.
//!
//! A grid (a TOML file; the presets are in `grids/`) is a list of studies,
//! each a product of factor lists. Expanding it gives every run once (runs
//! two studies share, such as the baseline cell of a fault study, are run
//! once), in a fixed order: the `k`-th of `N` shards takes the runs whose
//! index is `k - 1` modulo `N`.
//!
//! The folder holds `sweep.json` (the grid and the parameter set; a resumed
//! or sharded sweep must match it), for a sharded sweep `shards.json` (its
//! number of shards, and the first task of the Slurm array that started
//! it: [`Layout`]), and the records as JSON Lines, one file per shard
//! (`runs.jsonl`, or `runs-K-of-N.jsonl`). A sweep started again skips
//! every run already recorded in any of them; a record cut short by an
//! interruption is dropped and run again. A folder of another sweep
//! (another `sweep.json`, records without one, or a record that is not a
//! run of the grid) is refused before anything in it is touched.
//!
//! Many processes write one folder at once (the tasks of an array job, on
//! as many nodes): `sweep.json` and `shards.json` are made whole under a
//! scratch name of the process's own and linked into place, so the first
//! writer's stands and a later one reads it back and compares; each records
//! file is written under an exclusive `flock`, which a second writer of the
//! same shard waits for, and only under it is a cut last line removed.

use crate::launch::{LaunchOptions, Recording};
use crate::progress::{Kind, Progress};
use crate::sim::{Setup, Sim};
use anyhow::{Context, Result, bail, ensure};
use fleet_core::behaviour::Behaviour;
use fleet_core::config::{CommLevel, DEFAULT_RESTART_DELAY, Degradation, FaultPlan, MassVariant, RunConfig, Task};
use fleet_core::params::{Overrides, Params};
use fleet_core::result::REJOINED;
use fleet_core::text::count;
use fleet_core::wire::FailReason;
use fleet_core::world_file::WorldFile;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

/// The built-in grids, by name.
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../grids/paper.toml")),
    ("paper-x8", include_str!("../../grids/paper-x8.toml")),
    ("faults", include_str!("../../grids/faults.toml")),
    ("sensitivity", include_str!("../../grids/sensitivity.toml")),
];

/// The factor a study varies, for the report's curves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Factor {
    DropRate,
    CommRange,
    Kills,
}

impl Factor {
    pub fn name(self) -> &'static str {
        match self {
            Factor::DropRate => "drop_rate",
            Factor::CommRange => "comm_range",
            Factor::Kills => "kills",
        }
    }

    /// The axis label of the report's curves.
    pub fn label(self) -> &'static str {
        match self {
            Factor::DropRate => "message drop rate",
            Factor::CommRange => "communication range (ft)",
            Factor::Kills => "agents killed",
        }
    }

    /// This factor's value in a run.
    pub fn of(self, spec: &RunKey) -> f64 {
        match self {
            Factor::DropRate => spec.drop_rate as f64,
            Factor::CommRange => spec.comm_range as f64,
            Factor::Kills => spec.kills as f64,
        }
    }
}

fn baseline_mass() -> Vec<MassVariant> {
    vec![MassVariant::Baseline]
}
fn no_drop() -> Vec<f32> {
    vec![Degradation::default().drop_rate]
}
fn full_range() -> Vec<f32> {
    vec![Degradation::default().range]
}
fn no_delay() -> Vec<u32> {
    vec![Degradation::default().delay]
}
fn no_kills() -> Vec<usize> {
    vec![0]
}

/// One study of a grid: the product of its factor lists. Factors left out
/// take the baseline (model.md), obstacles and timeout the parameter set's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub name: String,
    /// The factor the report draws curves of (none: heat maps of cells).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<Factor>,
    pub task: Vec<Task>,
    pub comm: Vec<CommLevel>,
    pub robots: Vec<usize>,
    pub work: Vec<u32>,
    #[serde(default = "baseline_mass")]
    pub mass: Vec<MassVariant>,
    /// Obstacle coverage, percent [default: the parameter set's].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacles: Option<Vec<f32>>,
    #[serde(default = "no_drop")]
    pub drop_rate: Vec<f32>,
    #[serde(default = "full_range")]
    pub comm_range: Vec<f32>,
    #[serde(default = "no_delay")]
    pub comm_delay: Vec<u32>,
    /// Agents killed per run (robots drawn from the run's seed); a count
    /// that would leave no robot alive is skipped for that team size.
    #[serde(default = "no_kills")]
    pub kills: Vec<usize>,
    /// The step the kills happen at [default: seeded steps in 1..=500].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kill_step: Option<u32>,
    /// Killed agents are restarted.
    #[serde(default)]
    pub restart: bool,
    /// Timeout in steps [default: the parameter set's].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u32>,
    /// Values of the parameter set changed for this study's runs, by name
    /// (`SECTION.NAME`): a variant of the model. Every run of the study
    /// carries them, so a run is shared with another study only when both
    /// change the same values alike.
    #[serde(default, skip_serializing_if = "Overrides::is_empty")]
    pub set: Overrides,
    /// Behaviour files (`fleet sweep --behaviour` adds to every study's):
    /// the runs of a file's task run it in place of the built-in controller.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub behaviour: Vec<PathBuf>,
    /// A world file (docs/worlds.md): every run of the study in this
    /// hand-made scene in place of the generated worlds. Its starts fix the
    /// team size (the study's `robots` must list only that count) and its
    /// attractors the work of Forage and Consume (their `work` is ignored);
    /// the run index still seeds the robots' noise, so the runs differ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<PathBuf>,
}

impl Study {
    /// Is this study a variant of the model (does it change a parameter)?
    pub fn is_variant(&self) -> bool {
        !self.set.is_empty()
    }
}

fn one() -> u32 {
    1
}
fn is_one(n: &u32) -> bool {
    *n == 1
}

/// A sweep: studies over `runs` scenarios each (run index `0..runs`, base
/// seed `seed`), the whole of it `replicates` times over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub seed: u64,
    pub runs: u32,
    /// The protocol is run this many times, replicate `r` (from 0) with
    /// base seed `seed + r`: replicate 0 is the protocol itself.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub replicates: u32,
    /// Parameters a sensitivity study leaves at their value on purpose,
    /// each with the reason (the report lists them).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub not_run: std::collections::BTreeMap<String, String>,
    #[serde(rename = "study")]
    pub studies: Vec<Study>,
}

/// Everything that determines one run of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunKey {
    pub task: Task,
    pub comm: CommLevel,
    pub robots: usize,
    pub work: u32,
    pub seed: u64,
    pub run: u32,
    pub mass: MassVariant,
    pub obstacles: f32,
    pub drop_rate: f32,
    pub comm_range: f32,
    pub comm_delay: u32,
    pub kills: usize,
    pub kill_step: Option<u32>,
    pub restart: bool,
    pub max_steps: u32,
    /// Values of the parameter set changed for this run (its study's
    /// `set`); absent when none is, so that every other run's key is what
    /// it was before the field existed.
    #[serde(default, skip_serializing_if = "Overrides::is_empty")]
    pub set: Overrides,
    /// The behaviour file the run's robots run, by its path; absent for
    /// the built-in controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behaviour: Option<PathBuf>,
    /// The world file of the run's scene, by its path; absent for a
    /// generated world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<PathBuf>,
}

/// What a sweep keeps of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    #[serde(flatten)]
    pub key: RunKey,
    pub steps: u32,
    pub completed: bool,
    pub timed_out: bool,
    /// The run ended at this step because every robot had failed (see
    /// `RunResult::all_failed_at`); absent otherwise, so that every other
    /// record is what it was before the key existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub all_failed_at: Option<u32>,
    pub digest: String,
}

impl Record {
    /// The record of run `spec` that ended in `r`.
    pub fn of(spec: &RunKey, r: fleet_core::result::RunResult) -> Record {
        Record {
            key: spec.clone(),
            steps: r.steps,
            completed: r.completed,
            timed_out: r.timed_out,
            all_failed_at: r.all_failed_at,
            digest: r.digest,
        }
    }

    /// Did the run fail its task: timed out, or lost every robot? A run
    /// whose robots all failed could only have timed out had it gone on.
    pub fn failed(&self) -> bool {
        self.timed_out || self.all_failed_at.is_some()
    }

    /// The steps the run counts for in the report's performance: the steps
    /// it took (the timeout for a run that timed out), and the timeout for
    /// one whose robots all failed, which would have run to it.
    pub fn performance_steps(&self) -> u32 {
        if self.all_failed_at.is_some() { self.key.max_steps } else { self.steps }
    }
}

impl RunKey {
    /// The key of the run `config` describes. A sweep's runs have no kills
    /// but those drawn from the seed, which the key holds as they were
    /// asked for.
    pub fn of(config: &RunConfig) -> RunKey {
        let random = config.faults.random;
        RunKey {
            task: config.task,
            comm: config.comm,
            robots: config.robots,
            work: config.work,
            seed: config.seed,
            run: config.run,
            mass: config.mass,
            obstacles: config.obstacle_coverage_pct,
            drop_rate: config.degradation.drop_rate,
            comm_range: config.degradation.range,
            comm_delay: config.degradation.delay,
            kills: random.map_or(0, |k| k.count),
            kill_step: random.and_then(|k| k.at),
            restart: config.faults.restart,
            max_steps: config.max_steps,
            set: config.set.clone(),
            behaviour: None,
            world: config.world.as_ref().map(|w| PathBuf::from(&w.origin)),
        }
    }

    /// The run's identity in a sweep folder: its JSON (fixed field order).
    pub fn id(&self) -> String {
        serde_json::to_string(self).expect("a run key serializes")
    }

    /// The run's cell: everything but the scenario index.
    pub fn cell(&self) -> RunKey {
        RunKey { run: 0, ..self.clone() }
    }

    /// The run this key names, checked: the one way from a grid's row (or
    /// a record) to a [`RunConfig`].
    pub fn config(&self) -> Result<RunConfig> {
        let mut c = RunConfig {
            task: self.task,
            comm: self.comm,
            robots: self.robots,
            work: self.work,
            seed: self.seed,
            run: self.run,
            obstacle_coverage_pct: self.obstacles,
            mass: self.mass,
            degradation: Degradation { drop_rate: self.drop_rate, range: self.comm_range, delay: self.comm_delay },
            radio_schedule: Vec::new(),
            range_schedule: Vec::new(),
            max_steps: self.max_steps,
            faults: FaultPlan { restart: self.restart, restart_delay: DEFAULT_RESTART_DELAY, ..FaultPlan::default() },
            set: self.set.clone(),
            behaviour: match &self.behaviour {
                Some(path) => Some(Behaviour::cached(path)?),
                None => None,
            },
            world: match &self.world {
                Some(path) => Some(WorldFile::cached(path)?),
                None => None,
            },
        };
        c.kill_random(self.kills, self.kill_step)?;
        c.validate()?;
        Ok(c)
    }
}

impl Grid {
    /// A preset by name, or a grid file.
    pub fn load(preset: Option<&str>, file: Option<&Path>) -> Result<Grid> {
        match (preset, file) {
            (Some(name), None) => {
                let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name) else {
                    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
                    bail!("unknown preset '{name}' (expected one of: {})", names.join(", "));
                };
                Grid::parse(text, &format!("preset {name}"))
            }
            (None, Some(path)) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read grid file {}", path.display()))?;
                Grid::parse(&text, &path.display().to_string())
            }
            (Some(_), Some(_)) => bail!("give --preset or --grid, not both"),
            (None, None) => {
                let names: Vec<String> = PRESETS.iter().map(|(n, _)| format!("--preset {n}")).collect();
                bail!("give a grid: {} or --grid FILE", names.join(", "))
            }
        }
    }

    /// A grid from its TOML text, checked; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Grid> {
        let mut grid: Grid = toml::from_str(text).with_context(|| format!("{origin} is not a valid grid"))?;
        for s in &mut grid.studies {
            s.set = dotted(std::mem::take(&mut s.set), "");
        }
        grid.check(origin)?;
        Ok(grid)
    }

    /// Refuse a grid that cannot be run: no runs, no studies, an empty
    /// factor list, or a grid or study name that is not a plain name (the
    /// grid's name is the default sweep folder, `results/NAME`, and a
    /// study's names the report's figures).
    pub fn check(&self, origin: &str) -> Result<()> {
        check_plain_name("grid", &self.name).with_context(|| origin.to_string())?;
        ensure!(self.runs >= 1, "{origin}: runs {} must be at least 1", self.runs);
        ensure!(
            self.replicates >= 1,
            "{origin}: replicates {} must be at least 1 (1: the protocol once, with base seed {})",
            self.replicates,
            self.seed
        );
        ensure!(
            self.seed.checked_add(self.replicates as u64 - 1).is_some(),
            "{origin}: base seed {} and {} replicates run past the largest seed",
            self.seed,
            self.replicates
        );
        ensure!(!self.studies.is_empty(), "{origin}: a grid needs at least one [[study]]");
        for s in &self.studies {
            check_plain_name("study", &s.name).with_context(|| origin.to_string())?;
            for (what, empty) in [
                ("task", s.task.is_empty()),
                ("comm", s.comm.is_empty()),
                ("robots", s.robots.is_empty()),
                ("work", s.work.is_empty()),
                ("mass", s.mass.is_empty()),
                ("drop_rate", s.drop_rate.is_empty()),
                ("comm_range", s.comm_range.is_empty()),
                ("comm_delay", s.comm_delay.is_empty()),
                ("kills", s.kills.is_empty()),
            ] {
                ensure!(!empty, "{origin}: study '{}' has an empty {what} list", s.name);
            }
        }
        Ok(())
    }

    /// Every run of the grid, once, in the grid's order (replicate
    /// outermost, so the protocol's own runs come first and more
    /// replicates only add runs at the end); each checked.
    pub fn expand(&self, params: &Params) -> Result<Vec<RunKey>> {
        for name in self.not_run.keys() {
            ensure!(
                params.value(name).is_some(),
                "grid '{}': not_run names {name}, which is not a parameter",
                self.name
            );
        }
        let mut seen = BTreeSet::new();
        let mut out = Vec::new();
        for r in 0..self.replicates {
            for s in &self.studies {
                for spec in self.study_runs(s, params, r)? {
                    spec.config().with_context(|| format!("study '{}': impossible run {}", s.name, spec.id()))?;
                    if seen.insert(spec.id()) {
                        out.push(spec);
                    }
                }
            }
        }
        Ok(out)
    }

    /// The parameter set of a study's runs: `params` with its `set`.
    pub fn study_params(&self, s: &Study, params: &Params) -> Result<Params> {
        params.with_overrides(&s.set).with_context(|| format!("grid '{}', study '{}'", self.name, s.name))
    }

    /// The base seed of replicate `r` (from 0).
    pub fn replicate_seed(&self, r: u32) -> u64 {
        self.seed + r as u64
    }

    /// The runs of one study in replicate `r` (unchecked, possibly shared
    /// with other studies), in the order task, comm, mass, obstacles, drop
    /// rate, range, delay, kills, robots, work, run (the first outermost).
    /// Refused if the study's `set` cannot change `params`.
    pub fn study_runs(&self, s: &Study, params: &Params, replicate: u32) -> Result<Vec<RunKey>> {
        let params = &self.study_params(s, params)?;
        let default_obstacles = [params.obstacle_coverage_pct()];
        let seed = self.replicate_seed(replicate);
        let mut first = RunKey::of(&RunConfig::new(params, Task::Forage, CommLevel::None, 1, 1, seed, 0));
        first.set = s.set.clone();
        if let Some(m) = s.max_steps {
            first.max_steps = m;
        }
        let runs: Vec<u32> = (0..self.runs).collect();
        let mut out = vec![first];
        product(&mut out, &s.task, |r, v| r.task = v);
        let mut files = Vec::with_capacity(s.behaviour.len());
        for path in &s.behaviour {
            let b = Behaviour::cached(path).with_context(|| format!("grid '{}', study '{}'", self.name, s.name))?;
            ensure!(
                s.task.contains(&b.task),
                "grid '{}', study '{}': behaviour {} is for {}, a task the study does not run",
                self.name,
                s.name,
                path.display(),
                b.task
            );
            ensure!(
                !files.iter().any(|(t, _)| *t == b.task),
                "grid '{}', study '{}': two behaviour files for {}",
                self.name,
                s.name,
                b.task
            );
            files.push((b.task, path.clone()));
        }
        for r in &mut out {
            r.behaviour = files.iter().find(|(t, _)| *t == r.task).map(|(_, p)| p.clone());
        }
        product(&mut out, &s.comm, |r, v| r.comm = v);
        product(&mut out, &s.mass, |r, v| r.mass = v);
        product(&mut out, s.obstacles.as_deref().unwrap_or(&default_obstacles), |r, v| r.obstacles = v);
        product(&mut out, &s.drop_rate, |r, v| r.drop_rate = v);
        product(&mut out, &s.comm_range, |r, v| r.comm_range = v);
        product(&mut out, &s.comm_delay, |r, v| r.comm_delay = v);
        product(&mut out, &s.kills, |r, k| {
            r.kills = k;
            r.kill_step = if k > 0 { s.kill_step } else { None };
            r.restart = k > 0 && s.restart;
        });
        product(&mut out, &s.robots, |r, v| r.robots = v);
        // A kill count that would leave no robot alive is skipped.
        out.retain(|r| r.kills == 0 || r.kills < r.robots);
        product(&mut out, &s.work, |r, v| r.work = v);
        if let Some(path) = &s.world {
            let w = WorldFile::cached(path).with_context(|| format!("grid '{}', study '{}'", self.name, s.name))?;
            for r in &mut out {
                r.world = Some(path.clone());
                r.obstacles = w.coverage_pct();
                if r.task != Task::Graze {
                    r.work = w.attractors.len() as u32;
                }
            }
            // Forage and Consume's work levels are now the file's: one of each.
            let mut seen = BTreeSet::new();
            out.retain(|r| seen.insert(r.id()));
        }
        product(&mut out, &runs, |r, v| r.run = v);
        Ok(out)
    }
}

/// A `set` table with nested tables (`{ schema = { noise_gain_busy = 0.05 } }`,
/// as TOML reads `schema.noise_gain_busy = 0.05` unquoted) flattened into
/// dotted names. No parameter's value is a table, so nothing is lost.
fn dotted(set: Overrides, prefix: &str) -> Overrides {
    let mut out = Overrides::new();
    for (k, v) in set {
        let name = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) => out.extend(dotted(t.into_iter().collect(), &name)),
            v => {
                out.insert(name, v);
            }
        }
    }
    out
}

/// The characters a grid or study name may have besides ASCII letters and
/// digits: names become file and folder names.
const NAME_PUNCTUATION: &[char] = &['-', '_', '.'];

/// Refuse a `what` name (grid, study) that is not a plain name: one path
/// component of ASCII letters, digits, `-`, `_` and `.`, but not `.` or
/// `..` alone.
fn check_plain_name(what: &str, name: &str) -> Result<()> {
    let allowed = "a name is made of letters, digits, '-', '_' and '.'";
    ensure!(!name.is_empty(), "the {what} name is empty: {allowed}");
    ensure!(
        !(name == "." || name == ".." || name.contains(['/', '\\'])),
        "{what} name '{name}' leaves the output folder: {allowed}, and is not '.' or '..'"
    );
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || NAME_PUNCTUATION.contains(c))) {
        bail!("{what} name '{name}' has {c:?}, which a name may not have: {allowed}");
    }
    Ok(())
}

/// Replace every run by one per value of a factor, set by `set`.
fn product<T: Copy>(runs: &mut Vec<RunKey>, values: &[T], set: impl Fn(&mut RunKey, T)) {
    let mut out = Vec::with_capacity(runs.len() * values.len());
    for r in runs.iter() {
        for &v in values {
            let mut r = r.clone();
            set(&mut r, v);
            out.push(r);
        }
    }
    *runs = out;
}

/// A share of a sweep: the `k`-th of `n` (1-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { k: 1, n: 1 };

    pub fn takes(self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// The records file this shard appends to.
    pub fn file_name(self) -> String {
        if self.n == 1 { "runs.jsonl".into() } else { format!("runs-{}-of-{}.jsonl", self.k, self.n) }
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (k, n) = s.split_once('/').ok_or_else(|| format!("'{s}' is not K/N (for example 2/3)"))?;
        let k: usize = k.parse().map_err(|_| format!("'{k}' in '{s}' is not a shard number"))?;
        let n: usize = n.parse().map_err(|_| format!("'{n}' in '{s}' is not a number of shards"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("shard {s}: K must be in 1..=N and N at least 1"));
        }
        Ok(Shard { k, n })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// `--shard`: a share given as `K/N`, or `auto`: the share a batch
/// scheduler's array job gives this task ([`Shard::from_scheduler`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardArg {
    Given(Shard),
    Auto,
}

impl FromStr for ShardArg {
    type Err = String;
    fn from_str(s: &str) -> Result<ShardArg, String> {
        match s {
            "auto" => Ok(ShardArg::Auto),
            _ => s.parse().map(ShardArg::Given),
        }
    }
}

impl ShardArg {
    /// The share, with `auto` read from this process's environment and the
    /// layout of the folder it writes to (`layout`: its `shards.json`, if
    /// it has one; see [`Shard::from_array`]). Also the first task ID of a
    /// Slurm array, for the folder's layout. Reads only.
    pub fn resolve(self, layout: Option<&Layout>) -> Result<(Shard, Option<usize>), String> {
        let (shard, first) = match self {
            ShardArg::Given(s) => (s, None),
            ShardArg::Auto => Shard::from_array(&Array::from_env(|name| std::env::var(name).ok())?, layout)?,
        };
        shard.fits(layout)?;
        Ok((shard, first))
    }
}

impl Shard {
    /// Refuse a share of another split than the folder's (the whole, 1/1,
    /// fits any: it runs whatever no shard recorded).
    pub fn fits(self, layout: Option<&Layout>) -> Result<(), String> {
        match layout {
            Some(l) if self.n > 1 && self.n != l.shards => Err(format!(
                "shard {self}: this folder's sweep is split into {} shards (its {LAYOUT}), not {}; give --shard K/{} (a whole sweep, 1/1, may still fill in what they left)",
                l.shards, self.n, l.shards
            )),
            _ => Ok(()),
        }
    }
}

/// The variable a Kubernetes Indexed Job is told its number of shards in
/// (Kubernetes gives each pod its index, `JOB_COMPLETION_INDEX`, but not the
/// job's `completions`; the job's manifest sets this to the same number).
pub const K8S_SHARDS_VAR: &str = "FLEET_SHARDS";

/// A sharded folder's `shards.json`: how many shards its sweep is split
/// into, written by the first shard that starts (whole or not at all), so
/// that a task resubmitted alone takes its share of that split and not of
/// its own job, and a task of another split is refused.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    pub shards: usize,
    /// The first task ID of the Slurm array that started the folder: task
    /// ID `I` is shard `I - first + 1`, in whatever job it runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_first: Option<usize>,
}

pub const LAYOUT: &str = "shards.json";

impl Layout {
    /// The layout of folder `dir`, if it has one.
    pub fn read(dir: &Path) -> Result<Option<Layout>> {
        let path = dir.join(LAYOUT);
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                Ok(Some(serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))?))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }
}

/// What a batch scheduler tells a task of an array job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Array {
    /// Slurm: `SLURM_ARRAY_TASK_ID`, `_MIN` (0 if unset), `_MAX` (the
    /// last task given `_COUNT`, if unset), `_COUNT` and `_STEP` (1 if unset).
    Slurm { id: usize, min: usize, max: usize, count: usize, step: usize },
    /// A Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` and [`K8S_SHARDS_VAR`].
    Kubernetes { index: usize, shards: usize },
}

impl Array {
    /// The array this task is part of, from the scheduler's variables
    /// (`env` looks one up).
    pub fn from_env(env: impl Fn(&str) -> Option<String>) -> Result<Array, String> {
        let number = |name: &str| -> Result<Option<usize>, String> {
            env(name).map(|v| v.trim().parse::<usize>().map_err(|_| format!("{name}={v} is not a number"))).transpose()
        };
        if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
            let count = number("SLURM_ARRAY_TASK_COUNT")?
                .ok_or("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
            let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
            let max = number("SLURM_ARRAY_TASK_MAX")?.unwrap_or((min + count.max(1) - 1) * step.max(1));
            return Ok(Array::Slurm { id, min, max, count, step });
        }
        if let Some(index) = number("JOB_COMPLETION_INDEX")? {
            let shards = number(K8S_SHARDS_VAR)?.ok_or(format!(
                "--shard auto: JOB_COMPLETION_INDEX is set but {K8S_SHARDS_VAR} (the job's completions) is not"
            ))?;
            return Ok(Array::Kubernetes { index, shards });
        }
        Err(format!(
            "--shard auto: no batch scheduler's array variables are set (Slurm: SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT; a Kubernetes Indexed Job: JOB_COMPLETION_INDEX and {K8S_SHARDS_VAR}); give --shard K/N"
        ))
    }
}

impl Shard {
    /// The share of a task of `array` in a folder of `layout` (none: a
    /// folder no shard has started), and the first task ID of a Slurm
    /// array that the folder's layout is to record:
    ///
    /// - Slurm, in a folder started by a Slurm array: task ID `I` is shard
    ///   `I - first + 1` of the folder's `N`, whatever job it runs in (a task
    ///   resubmitted alone, `sbatch --array=7`, is shard 8/16, not 1/1);
    ///   an ID outside that array is refused.
    /// - Slurm otherwise: K = ID - MIN + 1, N = COUNT, for an array without
    ///   a step or gaps only (`--array=A-B`: MAX - MIN + 1 = COUNT): others
    ///   are refused, with the command that works.
    /// - Kubernetes: K = INDEX + 1, N = FLEET_SHARDS (an index ≥ N is refused).
    pub fn from_array(array: &Array, layout: Option<&Layout>) -> Result<(Shard, Option<usize>), String> {
        let shard = |k: usize, n: usize, from: &str| -> Result<Shard, String> {
            if n == 0 || k == 0 || k > n {
                return Err(format!("--shard auto: {from} gives shard {k} of {n}, outside 1..={n}"));
            }
            Ok(Shard { k, n })
        };
        if let (Array::Slurm { id, .. }, Some(Layout { shards, slurm_first: Some(first) })) = (array, layout) {
            let (id, first, shards) = (*id, *first, *shards);
            let last = first + shards - 1;
            if !(first..=last).contains(&id) {
                return Err(format!(
                    "--shard auto: Slurm task {id} is outside the array {first}-{last} this folder's sweep was started with (its {LAYOUT}); resubmit tasks of that array (sbatch --array=K, or scontrol requeue JOBID_K), or give another --out"
                ));
            }
            let from = format!("Slurm task {id} of the folder's array {first}-{last}");
            return Ok((shard(id - first + 1, shards, &from)?, Some(first)));
        }
        match *array {
            Array::Slurm { id, min, max, count, step } => {
                let whole = "submit the whole array as --array=A-B (each task then resumes its shard), or resume one task with scontrol requeue JOBID_K";
                if step != 1 {
                    return Err(format!(
                        "--shard auto: a Slurm array with step {step} cannot be mapped onto shards; {whole}"
                    ));
                }
                if max < min || max - min + 1 != count {
                    return Err(format!(
                        "--shard auto: a Slurm array with gaps (tasks {min} to {max}, {count} of them) cannot be mapped onto shards; {whole}"
                    ));
                }
                let k = id
                    .checked_sub(min)
                    .ok_or(format!("--shard auto: SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}"))?
                    + 1;
                Ok((shard(k, count, &format!("Slurm (task {id}, first {min}, {count} tasks)"))?, Some(min)))
            }
            Array::Kubernetes { index, shards } => {
                Ok((shard(index + 1, shards, &format!("Kubernetes (index {index}, {K8S_SHARDS_VAR}={shards})"))?, None))
            }
        }
    }
}

/// How the runs of a sweep are carried out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// The in-process runner, one run per core at a time.
    InProcess,
    /// A real fleet of processes per run (`fleet run --no-record`).
    Ipc,
}

/// What a sweep folder's `sweep.json` holds.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub fleet_version: String,
    pub grid: Grid,
    pub params: Params,
}

pub const MANIFEST: &str = "sweep.json";

impl Manifest {
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{} is not a sweep folder: cannot read {}", dir.display(), path.display()))?;
        let manifest: Manifest =
            serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))?;
        manifest.grid.check(&path.display().to_string())?;
        Ok(manifest)
    }
}

/// Every record in a sweep folder, from all its records files, in file
/// name order then line order. A last line cut short (an interrupted
/// sweep) is skipped; any other unreadable line is an error.
pub fn read_records(dir: &Path) -> Result<Vec<Record>> {
    Ok(read_records_files(dir)?.into_iter().flat_map(|(_, records, _)| records).collect())
}

/// Each records file of a folder (in name order) with its records and the
/// length of its intact part.
fn read_records_files(dir: &Path) -> Result<Vec<(PathBuf, Vec<Record>, u64)>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read sweep folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("runs") && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let (records, intact) = read_records_file(&path)?;
            Ok((path, records, intact))
        })
        .collect()
}

/// The records of one file and the length of its intact part.
fn read_records_file(path: &Path) -> Result<(Vec<Record>, u64)> {
    let file = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut reader = std::io::BufReader::new(file);
    let (mut out, mut intact, mut line, mut number) = (Vec::new(), 0u64, String::new(), 0);
    loop {
        line.clear();
        let n = reader.read_line(&mut line).with_context(|| format!("cannot read {}", path.display()))?;
        if n == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') {
            // The last record was being written when the sweep stopped.
            break;
        }
        let record: Record = serde_json::from_str(&line)
            .with_context(|| format!("{} line {number} is not a run record", path.display()))?;
        out.push(record);
        intact += n as u64;
    }
    Ok((out, intact))
}

/// Options of one sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub grid: Grid,
    pub params: Params,
    pub out: PathBuf,
    pub shard: Shard,
    /// With `--shard auto` under Slurm: the first task ID of the array,
    /// which a folder's first shard records (see [`Layout`]).
    pub slurm_first: Option<usize>,
    pub transport: Transport,
    /// Runs at a time.
    pub jobs: usize,
    /// With the ipc transport, run `k` of the grid is fleet `{fleet_id}-{k}`.
    pub fleet_id: String,
    /// Show progress on stderr ([`crate::progress`]: a bar on a terminal,
    /// else a line per 5 % of the runs).
    pub progress: bool,
}

/// A value serialized as its text (`K/N` for a shard).
pub(crate) fn as_text<T: fmt::Display, S: serde::Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// What a sweep did.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSummary {
    pub grid: String,
    pub out: PathBuf,
    pub records: PathBuf,
    #[serde(serialize_with = "as_text")]
    pub shard: Shard,
    pub transport: Transport,
    pub jobs: usize,
    /// Replicates of the protocol in the grid.
    pub replicates: u32,
    /// The replicates the folder held before this sweep grew it (absent
    /// unless it did).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grown_from: Option<u32>,
    /// Runs of the whole grid, and of this shard.
    pub grid_runs: usize,
    pub shard_runs: usize,
    /// Runs of this shard already recorded before this sweep started.
    pub skipped: usize,
    pub ran: usize,
    pub timeouts: usize,
    /// Runs that ended because every robot had failed.
    pub all_failed: usize,
    pub robot_steps: u64,
    pub seconds: f64,
    pub robot_steps_per_second: f64,
}

impl SweepSummary {
    pub fn text(&self) -> String {
        let skipped = if self.skipped > 0 { format!(" ({} already recorded)", self.skipped) } else { String::new() };
        let shard = if self.shard == Shard::WHOLE { String::new() } else { format!(", shard {}", self.shard) };
        let all_failed = match self.all_failed {
            0 => String::new(),
            n => format!(", {n} in which every robot failed"),
        };
        let replicates = match (self.replicates, self.grown_from) {
            (1, _) => String::new(),
            (n, None) => format!(" ({n} replicates)"),
            (n, Some(had)) => format!(" (grown from {had} to {n} replicates)"),
        };
        format!(
            "sweep {}{replicates}{shard}: ran {} of {}{skipped} in {}, {} at a time ({}): {} robot-steps/s, {}{all_failed}\nrecords in {}; tables and figures: fleet report {}",
            self.grid,
            self.ran,
            count(self.shard_runs as u64, "run"),
            wall_time(self.seconds),
            self.jobs,
            match self.transport {
                Transport::InProcess => "in-process",
                Transport::Ipc => "through real fleets",
            },
            rate(self.robot_steps_per_second),
            count(self.timeouts as u64, "timeout"),
            self.records.display(),
            self.out.display(),
        )
    }
}

/// A wall time: `4.1 s`, and from a minute on also in minutes
/// (`312.4 s (5 min 12 s)`).
fn wall_time(seconds: f64) -> String {
    if seconds < 60.0 {
        return format!("{seconds:.1} s");
    }
    let whole = seconds.round() as u64;
    let (h, m, s) = (whole / 3600, whole / 60 % 60, whole % 60);
    let long = if h > 0 { format!("{h} h {m} min {s} s") } else { format!("{m} min {s} s") };
    format!("{seconds:.1} s ({long})")
}

/// A rate with a unit prefix: 5.28 M, 730 k.
fn rate(per_second: f64) -> String {
    if per_second >= 1e6 { format!("{:.2} M", per_second / 1e6) } else { format!("{:.0} k", per_second / 1e3) }
}

/// Run one run on this thread, on the base parameter set `params`.
pub fn run_in_process(spec: &RunKey, params: &Params) -> Result<Record> {
    let setup = Setup::new(spec.config()?, params.clone(), &[])?;
    Ok(Record::of(spec, Sim::new(setup)?.run()))
}

/// Run one run on this thread with its own parameter set (`set` applied).
fn run_with(spec: &RunKey, params: Params) -> Result<Record> {
    let setup = Setup::with_params(spec.config()?, params, &[])?;
    Ok(Record::of(spec, Sim::new(setup)?.run()))
}

/// The parameter set of every variant of a sweep (each distinct `set` of
/// its runs), worked out once rather than once per run.
struct Variants(Vec<(Overrides, Params)>);

impl Variants {
    fn of(runs: &[&RunKey], params: &Params) -> Result<Variants> {
        let mut out: Vec<(Overrides, Params)> = Vec::new();
        for spec in runs {
            if !out.iter().any(|(set, _)| *set == spec.set) {
                out.push((spec.set.clone(), params.with_overrides(&spec.set)?));
            }
        }
        Ok(Variants(out))
    }

    fn params(&self, spec: &RunKey) -> &Params {
        &self.0.iter().find(|(set, _)| *set == spec.set).expect("every run's variant is known").1
    }
}

/// Run one run as a real fleet of processes (no recording), with its own
/// parameter set `params` (`set` applied), as fleet `fleet_id`.
pub fn run_ipc(spec: &RunKey, params: Params, fleet_id: &str) -> Result<Record> {
    let setup = Setup::with_params(spec.config()?, params, &[])?;
    let opts = LaunchOptions { fleet_id: Some(fleet_id.into()), record: Recording::Off, ..LaunchOptions::default() };
    let r = crate::launch::launch(&setup, &opts)?.result;
    ensure!(
        !r.faults.iter().any(|f| f.event != FailReason::Killed.name() && f.event != REJOINED),
        "run {} had faults {:?} it did not plan",
        spec.id(),
        r.faults
    );
    Ok(Record::of(spec, r))
}

/// What a sweep folder already holds.
struct Found {
    /// The replicates of its `sweep.json`, where the grid given is that
    /// grid with more of them.
    grown_from: Option<u32>,
}

/// What sweep folder `dir` holds (nothing if it does not exist yet), once
/// it is known to hold a sweep of `manifest`'s grid and parameter set, or
/// nothing: its `sweep.json` is that sweep's, or the same with fewer
/// replicates (a sweep grown), and every record in it is a run of `runs`.
/// Reads only.
fn check_folder(dir: &Path, manifest: &Manifest, runs: &[RunKey]) -> Result<Found> {
    let mut grown_from = None;
    if !dir.exists() {
        return Ok(Found { grown_from });
    }
    let given = &manifest.grid.name;
    let files = read_records_files(dir)?;
    if dir.join(MANIFEST).exists() {
        let found = Manifest::read(dir)?;
        let (had, wants) = (found.grid.replicates, manifest.grid.replicates);
        let but_replicates = Grid { replicates: wants, ..found.grid.clone() } == manifest.grid;
        if but_replicates && wants < had {
            bail!(
                "{} holds a sweep of grid '{given}' with {had} replicates, and {wants} given would leave out its replicates {} to {had} (a sweep folder can grow, not shrink); give --replicates {had} or more, or another --out",
                dir.display(),
                wants + 1
            );
        }
        if but_replicates && wants > had {
            grown_from = Some(had);
        } else if found.grid != manifest.grid {
            let same_name = if found.grid.name == *given { " (another grid of that name)" } else { "" };
            bail!(
                "{} holds a sweep of another grid: grid '{}' in its {MANIFEST}, grid '{given}' given{same_name}; give another --out, or the same grid and parameters to resume it",
                dir.display(),
                found.grid.name
            );
        }
        ensure!(
            found.params == manifest.params,
            "{} holds a sweep of grid '{given}' with another parameter set; give another --out, or the same parameters to resume it",
            dir.display()
        );
    } else if let Some((path, _, _)) = files.first() {
        bail!(
            "{} holds records ({}) but no {MANIFEST}: they are of no known grid, and grid '{given}' is not run over them; give another --out",
            dir.display(),
            path.display()
        );
    }
    let keys: BTreeSet<String> = runs.iter().map(RunKey::id).collect();
    for (path, records, _) in &files {
        if let Some((line, r)) = records.iter().enumerate().find(|(_, r)| !keys.contains(&r.key.id())) {
            bail!(
                "{} holds a record of another grid: {} line {} is not a run of grid '{given}' (the grid given, and the one in its {MANIFEST}): {}; give another --out",
                dir.display(),
                path.display(),
                line + 1,
                r.key.id()
            );
        }
    }
    Ok(Found { grown_from })
}

/// Run a sweep (or what is left of it) into its folder.
pub fn sweep(opts: &SweepOptions) -> Result<SweepSummary> {
    use rayon::prelude::*;
    let all = opts.grid.expand(&opts.params)?;
    if opts.transport == Transport::Ipc {
        let last = format!("{}-{}", opts.fleet_id, all.len().saturating_sub(1));
        fleet_core::channels::validate_fleet_id(&last).context("--fleet-id cannot name the sweep's fleets")?;
    }
    let mine: Vec<(usize, &RunKey)> = all.iter().enumerate().filter(|(i, _)| opts.shard.takes(*i)).collect();
    let manifest = Manifest {
        fleet_version: env!("CARGO_PKG_VERSION").into(),
        grid: opts.grid.clone(),
        params: opts.params.clone(),
    };
    // Nothing is written before the folder is known to hold this sweep, or nothing.
    let found = check_folder(&opts.out, &manifest, &all)?;
    let variants = Variants::of(&mine.iter().map(|(_, s)| *s).collect::<Vec<_>>(), &opts.params)?;
    let grown_from = found.grown_from;
    let (records_path, file, done) = open_folder(opts, &manifest, found)?;
    let pending: Vec<(usize, &RunKey)> = mine.iter().copied().filter(|(_, s)| !done.contains(&s.id())).collect();
    let skipped = mine.len() - pending.len();
    // Held (and its lock) until the sweep ends.
    let mut file = std::io::BufWriter::new(file);
    let mut bar = Progress::new(Kind::Sweep, pending.len() as u64, opts.progress);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(opts.jobs).build()?;
    let variants = &variants;
    let start = Instant::now();
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Record>>(1024);
    let (mut ran, mut timeouts, mut all_failed, mut robot_steps) = (0usize, 0usize, 0usize, 0u64);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let result: Result<()> = std::thread::scope(|scope| {
        let failed = &failed;
        let pending = &pending;
        let worker = scope.spawn(move || {
            pool.install(|| {
                pending.par_iter().for_each_with(tx, |tx, &(i, spec)| {
                    if failed.load(std::sync::atomic::Ordering::Relaxed) {
                        return;
                    }
                    let params = variants.params(spec).clone();
                    let r = match opts.transport {
                        Transport::InProcess => run_with(spec, params),
                        Transport::Ipc => run_ipc(spec, params, &format!("{}-{i}", opts.fleet_id)),
                    };
                    let _ = tx.send(r.with_context(|| format!("run {} failed", spec.id())));
                })
            })
        });
        let mut first_error = None;
        for r in rx {
            match r {
                Ok(record) => {
                    let line = serde_json::to_string(&record)?;
                    writeln!(file, "{line}")
                        .and_then(|_| file.flush())
                        .with_context(|| format!("cannot write {}", records_path.display()))?;
                    ran += 1;
                    timeouts += record.timed_out as usize;
                    all_failed += record.all_failed_at.is_some() as usize;
                    robot_steps += record.steps as u64 * record.key.robots as u64;
                    bar.set(ran as u64);
                }
                Err(e) => {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
        worker.join().expect("the sweep's workers do not panic");
        first_error.map_or(Ok(()), Err)
    });
    let seconds = start.elapsed().as_secs_f64();
    result.with_context(|| {
        format!(
            "the sweep stopped after {ran} new runs (kept in {}; the same command resumes it)",
            records_path.display()
        )
    })?;
    bar.finish(ran as u64);
    Ok(SweepSummary {
        grid: opts.grid.name.clone(),
        out: opts.out.clone(),
        records: records_path,
        shard: opts.shard,
        transport: opts.transport,
        jobs: opts.jobs,
        replicates: opts.grid.replicates,
        grown_from,
        grid_runs: all.len(),
        shard_runs: mine.len(),
        skipped,
        ran,
        timeouts,
        all_failed,
        robot_steps,
        seconds,
        robot_steps_per_second: if seconds > 0.0 { robot_steps as f64 / seconds } else { 0.0 },
    })
}

/// Make the checked folder ready for this sweep's records: its `sweep.json`
/// written (new, or grown to more replicates) and, for a shard, its
/// `shards.json`; this shard's records file opened and locked (a second
/// writer of the same shard, such as an array submitted twice, waits here
/// for the first to end), and then, under the lock, cut back to its intact
/// part. Returns that file and the keys of every run recorded in any
/// records file of the folder, read under the lock.
fn open_folder(
    opts: &SweepOptions,
    manifest: &Manifest,
    found: Found,
) -> Result<(PathBuf, std::fs::File, BTreeSet<String>)> {
    std::fs::create_dir_all(&opts.out).with_context(|| format!("cannot create sweep folder {}", opts.out.display()))?;
    let manifest_path = opts.out.join(MANIFEST);
    let text = serde_json::to_string_pretty(manifest)? + "\n";
    if found.grown_from.is_some() {
        replace_file(&manifest_path, &text)?;
    } else if let Some(theirs) = create_file(&manifest_path, &text)?
        && theirs != text
    {
        // Written by another sweep since the folder was checked.
        let found = Manifest::read(&opts.out)?;
        bail!(
            "{} was started at the same moment by a sweep of another grid or parameter set (grid '{}' in its {MANIFEST}, grid '{}' given); give another --out",
            opts.out.display(),
            found.grid.name,
            manifest.grid.name
        );
    }
    if opts.shard.n > 1 {
        let ours = Layout { shards: opts.shard.n, slurm_first: opts.slurm_first };
        let path = opts.out.join(LAYOUT);
        if let Some(theirs) = create_file(&path, &(serde_json::to_string(&ours)? + "\n"))? {
            let theirs: Layout =
                serde_json::from_str(&theirs).with_context(|| format!("{} is corrupt", path.display()))?;
            let first_differs = matches!((theirs.slurm_first, ours.slurm_first), (Some(a), Some(b)) if a != b);
            ensure!(
                theirs.shards == ours.shards && !first_differs,
                "{}: another array started this folder at the same moment, split into {} shards{}; this task's is {} shards{}: submit one array per folder",
                path.display(),
                theirs.shards,
                theirs.slurm_first.map(|f| format!(" from Slurm task {f}")).unwrap_or_default(),
                ours.shards,
                ours.slurm_first.map(|f| format!(" from Slurm task {f}")).unwrap_or_default(),
            );
        }
    }
    let records_path = opts.out.join(opts.shard.file_name());
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .read(true)
        .open(&records_path)
        .with_context(|| format!("cannot write {}", records_path.display()))?;
    lock(&file, &records_path)?;
    // Under the lock: what is recorded now, and this file's cut last line removed.
    let mut done = BTreeSet::new();
    for (path, records, intact) in read_records_files(&opts.out)? {
        if path == records_path && file.metadata()?.len() > intact {
            file.set_len(intact).with_context(|| format!("cannot repair {}", path.display()))?;
        }
        done.extend(records.iter().map(|r| r.key.id()));
    }
    Ok((records_path, file, done))
}

/// Take `file`'s exclusive lock (`flock`, which Linux also keeps on NFS),
/// waiting for a sweep that holds it, and saying so.
fn lock(file: &std::fs::File, path: &Path) -> Result<()> {
    use std::os::fd::AsRawFd as _;
    let fd = file.as_raw_fd();
    // SAFETY: flock on a descriptor this function borrows.
    if unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
        return Err(e).with_context(|| format!("cannot lock {}", path.display()));
    }
    fleet_core::say!(
        "fleet: another sweep writes {} (the same shard started twice?); waiting for it to end, then running what it left",
        path.display()
    );
    loop {
        // SAFETY: as above.
        if unsafe { libc::flock(fd, libc::LOCK_EX) } == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
}

/// A scratch name beside `path` that no other process or thread uses:
/// `NAME.PID-N.part`.
fn scratch_name(path: &Path) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}-{n}.part", std::process::id()));
    path.with_file_name(name)
}

/// Create `path` holding `text`, whole or not at all (a scratch file
/// linked into place). If another process made it first: `Some(its text)`.
fn create_file(path: &Path, text: &str) -> Result<Option<String>> {
    let scratch = scratch_name(path);
    std::fs::write(&scratch, text).with_context(|| format!("cannot write {}", scratch.display()))?;
    let linked = std::fs::hard_link(&scratch, path);
    let _ = std::fs::remove_file(&scratch);
    match linked {
        Ok(()) => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            Ok(Some(std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?))
        }
        Err(e) => Err(e).with_context(|| format!("cannot write {}", path.display())),
    }
}

/// Replace `path` by `text` whole or not at all (a sweep grown rewrites
/// its `sweep.json`): a scratch file renamed over it.
fn replace_file(path: &Path, text: &str) -> Result<()> {
    let scratch = scratch_name(path);
    std::fs::write(&scratch, text)
        .and_then(|_| std::fs::rename(&scratch, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&scratch);
        })
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slurm(id: usize, min: usize, max: usize, count: usize, step: usize) -> Array {
        Array::Slurm { id, min, max, count, step }
    }

    #[test]
    fn a_schedulers_array_gives_disjoint_shards_that_cover_the_grid() {
        let env = |vars: Vec<(&'static str, String)>| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.clone())
        };
        // Slurm --array=1-4 and a Kubernetes Indexed Job of 4 completions.
        let slurm: Vec<Shard> = (1..=4)
            .map(|id| {
                let vars = vec![
                    ("SLURM_ARRAY_TASK_ID", id.to_string()),
                    ("SLURM_ARRAY_TASK_MIN", "1".into()),
                    ("SLURM_ARRAY_TASK_MAX", "4".into()),
                    ("SLURM_ARRAY_TASK_COUNT", "4".into()),
                ];
                Shard::from_array(&Array::from_env(env(vars)).unwrap(), None).unwrap().0
            })
            .collect();
        let k8s: Vec<Shard> = (0..4)
            .map(|i| {
                let vars = vec![("JOB_COMPLETION_INDEX", i.to_string()), (K8S_SHARDS_VAR, "4".into())];
                Shard::from_array(&Array::from_env(env(vars)).unwrap(), None).unwrap().0
            })
            .collect();
        assert_eq!(slurm, k8s);
        for run in 0..1000 {
            assert_eq!(slurm.iter().filter(|s| s.takes(run)).count(), 1, "run {run}");
        }
        let refused = |vars: Vec<(&'static str, String)>, needle: &str| {
            let e = Array::from_env(env(vars)).and_then(|a| Shard::from_array(&a, None)).unwrap_err();
            assert!(e.contains(needle), "{e}");
        };
        refused(vec![], "no batch scheduler");
        refused(vec![("SLURM_ARRAY_TASK_ID", "3".into())], "SLURM_ARRAY_TASK_COUNT");
        refused(vec![("SLURM_ARRAY_TASK_ID", "4".into()), ("SLURM_ARRAY_TASK_COUNT", "4".into())], "shard 5 of 4");
        refused(
            vec![
                ("SLURM_ARRAY_TASK_ID", "2".into()),
                ("SLURM_ARRAY_TASK_COUNT", "4".into()),
                ("SLURM_ARRAY_TASK_STEP", "2".into()),
            ],
            "step 2",
        );
        refused(vec![("JOB_COMPLETION_INDEX", "x".into())], "JOB_COMPLETION_INDEX=x");
        refused(vec![("JOB_COMPLETION_INDEX", "0".into())], K8S_SHARDS_VAR);
        // FLEET_SHARDS below the job's completions: the indexes past it are refused.
        refused(vec![("JOB_COMPLETION_INDEX", "8".into()), (K8S_SHARDS_VAR, "8".into())], "shard 9 of 8");
        assert_eq!("auto".parse::<ShardArg>(), Ok(ShardArg::Auto));
        assert_eq!("2/3".parse::<ShardArg>(), Ok(ShardArg::Given(Shard { k: 2, n: 3 })));
    }

    /// Every Slurm array tried on a real cluster: what each task gives in a
    /// fresh folder, and in a folder an array 0-15 started.
    #[test]
    fn slurm_shards_come_from_the_array_that_started_the_folder() {
        let fresh = |a: Array| Shard::from_array(&a, None);
        let of16 = Layout { shards: 16, slurm_first: Some(0) };
        let started = |a: Array| Shard::from_array(&a, Some(&of16));
        let s = |k, n| Shard { k, n };
        // Contiguous, from 0 and from elsewhere: K = ID - MIN + 1, the first ID recorded.
        assert_eq!(fresh(slurm(0, 0, 15, 16, 1)), Ok((s(1, 16), Some(0))));
        assert_eq!(fresh(slurm(15, 0, 15, 16, 1)), Ok((s(16, 16), Some(0))));
        assert_eq!(fresh(slurm(7, 6, 8, 3, 1)), Ok((s(2, 3), Some(6))));
        // A single index in a fresh folder is the whole; in a started one, its own shard.
        assert_eq!(fresh(slurm(7, 7, 7, 1, 1)), Ok((s(1, 1), Some(7))));
        assert_eq!(started(slurm(7, 7, 7, 1, 1)), Ok((s(8, 16), Some(0))));
        // A list (--array=3,7): refused in a fresh folder, each its shard in a started one.
        assert!(fresh(slurm(3, 3, 7, 2, 1)).unwrap_err().contains("with gaps (tasks 3 to 7, 2 of them)"));
        assert_eq!(started(slurm(3, 3, 7, 2, 1)), Ok((s(4, 16), Some(0))));
        assert_eq!(started(slurm(7, 3, 7, 2, 1)), Ok((s(8, 16), Some(0))));
        // Gaps (--array=0,1,3) and a step (--array=0-6:2) in a fresh folder: refused, saying what works.
        for a in [slurm(0, 0, 3, 3, 1), slurm(3, 0, 3, 3, 1), slurm(2, 0, 6, 4, 2)] {
            let e = fresh(a).unwrap_err();
            assert!(e.contains("--array=A-B") && e.contains("scontrol requeue"), "{e}");
        }
        // The whole array again: the same shards.
        for id in 0..16 {
            assert_eq!(started(slurm(id, 0, 15, 16, 1)).unwrap().0, s(id + 1, 16));
        }
        // A task outside the folder's array.
        let e = started(slurm(16, 16, 16, 1, 1)).unwrap_err();
        assert!(e.contains("Slurm task 16 is outside the array 0-15"), "{e}");
        // A folder of an array from 4: task 7 is shard 4.
        let from4 = Layout { shards: 4, slurm_first: Some(4) };
        assert_eq!(Shard::from_array(&slurm(7, 7, 7, 1, 1), Some(&from4)), Ok((s(4, 4), Some(4))));
        // A Kubernetes index in a folder of 16: its shard; FLEET_SHARDS otherwise is refused.
        let k8s = |index, shards| {
            let (shard, first) = Shard::from_array(&Array::Kubernetes { index, shards }, Some(&of16))?;
            shard.fits(Some(&of16)).map(|()| (shard, first))
        };
        assert_eq!(k8s(3, 16), Ok((s(4, 16), None)));
        assert!(k8s(3, 8).unwrap_err().contains("split into 16 shards"));
        // Given: another N is refused, the whole is not.
        assert!(ShardArg::Given(s(1, 4)).resolve(Some(&of16)).unwrap_err().contains("split into 16 shards"));
        assert_eq!(ShardArg::Given(s(1, 1)).resolve(Some(&of16)), Ok((s(1, 1), None)));
    }

    const GRID: &str = r#"
name = "plain"
seed = 1
runs = 1
[[study]]
name = "cells"
task = ["forage"]
comm = ["none"]
robots = [1]
work = [1]
"#;

    fn error(text: &str) -> String {
        format!("{:#}", Grid::parse(text, "g.toml").unwrap_err())
    }

    #[test]
    fn grid_and_study_names_are_plain_names() {
        assert_eq!(Grid::parse(GRID, "g.toml").unwrap().name, "plain");
        for name in ["paper-2.v1_b", "..x", "a..b"] {
            Grid::parse(&GRID.replace("\"plain\"", &format!("{name:?}")), "g.toml").unwrap();
        }
        for name in ["g/../../x", "..", ".", "/tmp/x", "a\\b"] {
            let e = error(&GRID.replace("\"plain\"", &format!("{name:?}")));
            assert!(e.contains(&format!("grid name '{name}' leaves the output folder")), "{e}");
            assert!(e.starts_with("g.toml: "), "{e}");
        }
        let e = error(&GRID.replace("\"plain\"", "\"a b\""));
        assert!(e.contains("grid name 'a b' has ' '"), "{e}");
        let e = error(&GRID.replace("\"plain\"", "\"\""));
        assert!(e.contains("the grid name is empty"), "{e}");
        let e = error(&GRID.replace("\"cells\"", "\"../cells\""));
        assert!(e.contains("study name '../cells' leaves the output folder"), "{e}");
    }

    fn options(grid: &Grid, out: &Path) -> SweepOptions {
        SweepOptions {
            grid: grid.clone(),
            params: Params::builtin(),
            out: out.to_path_buf(),
            shard: Shard::WHOLE,
            slurm_first: None,
            transport: Transport::InProcess,
            jobs: 1,
            fleet_id: "unused".into(),
            progress: false,
        }
    }

    /// Every file of `dir` with its bytes, by name.
    fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
        let mut out: Vec<_> =
            std::fs::read_dir(dir).unwrap().flatten().map(|e| (e.path(), std::fs::read(e.path()).unwrap())).collect();
        out.sort();
        out
    }

    /// The check and opening `sweep` does before its first run.
    fn open(opts: &SweepOptions) -> Result<(PathBuf, std::fs::File, BTreeSet<String>)> {
        let all = opts.grid.expand(&opts.params)?;
        let manifest = Manifest { fleet_version: "t".into(), grid: opts.grid.clone(), params: opts.params.clone() };
        let found = check_folder(&opts.out, &manifest, &all)?;
        open_folder(opts, &manifest, found)
    }

    /// A record line of each run of `grid` (results made up: only keys count here).
    fn lines(grid: &Grid) -> Vec<String> {
        let runs = grid.expand(&Params::builtin()).unwrap();
        let record = |key: RunKey| Record {
            key,
            steps: 1,
            completed: true,
            timed_out: false,
            all_failed_at: None,
            digest: "00".into(),
        };
        runs.into_iter().map(|k| serde_json::to_string(&record(k)).unwrap() + "\n").collect()
    }

    #[test]
    fn a_second_writer_of_a_shard_waits_and_never_cuts_the_first_ones_records() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-two-writers-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let grid = Grid::parse(&GRID.replace("runs = 1", "runs = 8"), "g.toml").unwrap();
        let lines = lines(&grid);
        let opts = options(&grid, &dir);
        let (path, mut first, done) = open(&opts).unwrap();
        assert!(done.is_empty());
        use std::io::Write as _;
        first.write_all(lines[0].as_bytes()).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let second = {
            let opts = opts.clone();
            std::thread::spawn(move || {
                let opened = open(&opts).map(|(_, _, done)| done);
                tx.send(()).unwrap();
                opened
            })
        };
        // The second waits for the first, which goes on appending meanwhile,
        // and ends in the middle of a line (as a killed sweep does).
        assert!(rx.recv_timeout(std::time::Duration::from_millis(300)).is_err(), "the second writer did not wait");
        for l in &lines[1..5] {
            first.write_all(l.as_bytes()).unwrap();
        }
        first.write_all(&lines[5].as_bytes()[..20]).unwrap();
        drop(first);
        let done = second.join().unwrap().unwrap();
        assert_eq!(done.len(), 5, "the second sees every whole record of the first");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), lines[..5].concat(), "only the cut line is removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sixteen_shards_starting_at_once_make_one_folder() {
        let root = std::env::temp_dir().join(format!("fleet-sweep-sixteen-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let grid = Grid::parse(&GRID.replace("runs = 1", "runs = 32"), "g.toml").unwrap();
        let (mut failures, mut tries) = (Vec::new(), 0);
        for t in 0..100 {
            let dir = root.join(t.to_string());
            let barrier = std::sync::Arc::new(std::sync::Barrier::new(16));
            let handles: Vec<_> = (1..=16)
                .map(|k| {
                    let opts = SweepOptions { shard: Shard { k, n: 16 }, slurm_first: Some(0), ..options(&grid, &dir) };
                    let barrier = barrier.clone();
                    std::thread::spawn(move || {
                        barrier.wait();
                        open(&opts).map(|(path, _, _)| path)
                    })
                })
                .collect();
            for h in handles {
                tries += 1;
                if let Err(e) = h.join().unwrap() {
                    failures.push(format!("{e:#}"));
                }
            }
            let names: Vec<String> =
                std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into()).collect();
            assert_eq!(names.len(), 18, "sweep.json, shards.json and 16 records files, no scratch file: {names:?}");
            assert_eq!(Layout::read(&dir).unwrap(), Some(Layout { shards: 16, slurm_first: Some(0) }));
            Manifest::read(&dir).unwrap();
        }
        assert_eq!((tries, failures.len()), (1600, 0), "{failures:?}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_folder_of_another_grid_is_refused_and_left_as_it_was() {
        let root = std::env::temp_dir().join(format!("fleet-sweep-conflict-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let a = Grid::parse(&GRID.replace("[\"none\"]", "[\"none\", \"goal\"]"), "a.toml").unwrap();
        let b = Grid::parse(&GRID.replace("\"plain\"", "\"other\""), "b.toml").unwrap();
        let (of_a, no_manifest, foreign) = (root.join("a"), root.join("no-manifest"), root.join("foreign"));
        assert_eq!(sweep(&options(&a, &of_a)).unwrap().ran, 2);
        // The same grid again: nothing to run, nothing refused.
        assert_eq!(sweep(&options(&a, &of_a)).unwrap().skipped, 2);
        let refused = |grid: &Grid, dir: &Path| {
            let before = contents(dir);
            let e = format!("{:#}", sweep(&options(grid, dir)).unwrap_err());
            assert_eq!(contents(dir), before, "a refused sweep touched {}", dir.display());
            e
        };
        let e = refused(&b, &of_a);
        assert!(e.contains(&format!("{} holds a sweep of another grid", of_a.display())), "{e}");
        assert!(e.contains("grid 'plain' in its sweep.json, grid 'other' given"), "{e}");
        let mut changed = a.clone();
        changed.studies[0].robots = vec![2];
        assert!(refused(&changed, &of_a).contains("(another grid of that name)"));
        // Records without a sweep.json.
        std::fs::create_dir_all(&no_manifest).unwrap();
        std::fs::copy(of_a.join("runs.jsonl"), no_manifest.join("runs.jsonl")).unwrap();
        let e = refused(&b, &no_manifest);
        assert!(e.contains("holds records") && e.contains("but no sweep.json") && e.contains("'other'"), "{e}");
        // Grid b's folder with a record of grid a in a shard's file.
        sweep(&options(&b, &foreign)).unwrap();
        std::fs::copy(of_a.join("runs.jsonl"), foreign.join("runs-2-of-2.jsonl")).unwrap();
        let e = refused(&b, &foreign);
        assert!(e.contains("holds a record of another grid") && e.contains("runs-2-of-2.jsonl line "), "{e}");
        assert!(e.contains("is not a run of grid 'other'") && e.contains(r#""comm":"goal""#), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn replicates_repeat_the_protocol_with_the_next_seeds_replicate_outermost() {
        let params = Params::builtin();
        let one = Grid::parse(&GRID.replace("runs = 1", "runs = 2"), "g.toml").unwrap();
        assert_eq!(one.replicates, 1);
        let three = Grid { replicates: 3, ..one.clone() };
        let runs = three.expand(&params).unwrap();
        let seeds: Vec<(u64, u32)> = runs.iter().map(|r| (r.seed, r.run)).collect();
        assert_eq!(seeds, [(1, 0), (1, 1), (2, 0), (2, 1), (3, 0), (3, 1)]);
        // The protocol's own runs come first, exactly as without replicates.
        assert_eq!(runs[..2], one.expand(&params).unwrap()[..]);
        // One replicate is not written, so old sweep.json files compare equal.
        let json = |g: &Grid| serde_json::to_string(g).unwrap();
        assert!(!json(&one).contains("replicates") && json(&three).contains(r#""replicates":3"#));
        assert_eq!(serde_json::from_str::<Grid>(&json(&one)).unwrap(), one);
        let e = error(&GRID.replace("runs = 1", "runs = 1\nreplicates = 0"));
        assert!(e.contains("replicates 0 must be at least 1"), "{e}");
        let e = format!("{:#}", Grid { seed: u64::MAX, replicates: 2, ..one }.check("g.toml").unwrap_err());
        assert!(e.contains("base seed 18446744073709551615 and 2 replicates run past the largest seed"), "{e}");
    }

    #[test]
    fn a_sweep_grown_to_more_replicates_keeps_every_record() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-grow-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let one = Grid::parse(&GRID.replace("[\"none\"]", "[\"none\", \"goal\"]"), "g.toml").unwrap();
        assert_eq!(sweep(&options(&one, &dir)).unwrap().ran, 2);
        let before = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        let three = Grid { replicates: 3, ..one.clone() };
        let s = sweep(&options(&three, &dir)).unwrap();
        assert_eq!((s.skipped, s.ran, s.grown_from, s.replicates), (2, 4, Some(1), 3));
        assert!(s.text().contains("(grown from 1 to 3 replicates)"), "{}", s.text());
        let after = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        assert!(after.starts_with(&before) && after.lines().count() == 6, "{after}");
        assert_eq!(Manifest::read(&dir).unwrap().grid, three, "sweep.json holds the grown grid");
        // Fewer replicates, or another grid as well, are refused untouched.
        let files = contents(&dir);
        let e = format!("{:#}", sweep(&options(&Grid { replicates: 2, ..one.clone() }, &dir)).unwrap_err());
        assert!(e.contains("with 3 replicates, and 2 given would leave out its replicates 3 to 3"), "{e}");
        assert!(e.contains("give --replicates 3 or more"), "{e}");
        let mut other = Grid { replicates: 4, ..one.clone() };
        other.studies[0].robots = vec![2];
        let e = format!("{:#}", sweep(&options(&other, &dir)).unwrap_err());
        assert!(e.contains("holds a sweep of another grid"), "{e}");
        let e = format!("{:#}", sweep(&SweepOptions { params: moved("0.05"), ..options(&three, &dir) }).unwrap_err());
        assert!(e.contains("another parameter set"), "{e}");
        let e = format!(
            "{:#}",
            sweep(&SweepOptions { params: moved("0.05"), ..options(&Grid { replicates: 4, ..one }, &dir) })
                .unwrap_err()
        );
        assert!(e.contains("another parameter set"), "{e}");
        assert_eq!(contents(&dir), files);
        // The same grid again has nothing to do.
        assert_eq!(sweep(&options(&three, &dir)).unwrap().skipped, 6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The builtin parameter set with schema.noise_gain_busy = `gain`.
    fn moved(gain: &str) -> Params {
        let set = [fleet_core::params::parse_override(&format!("schema.noise_gain_busy={gain}")).unwrap()];
        Params::builtin().with_overrides(&set.into_iter().collect()).unwrap()
    }

    const VARIANTS: &str = r#"
name = "variants"
seed = 4
runs = 2
[[study]]
name = "plain"
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
[[study]]
name = "gain-half"
set = { "schema.noise_gain_busy" = 0.05 }
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
[[study]]
name = "gain-half-again"
set = { schema.noise_gain_busy = 0.05 }
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
"#;

    #[test]
    fn a_key_is_a_thin_view_of_its_run_and_gives_it_back() {
        let params = Params::builtin();
        for preset in ["paper", "faults", "sensitivity"] {
            let grid = Grid::load(Some(preset), None).unwrap();
            for key in grid.expand(&params).unwrap().iter().step_by(97) {
                let config = key.config().unwrap();
                assert_eq!(&RunKey::of(&config), key, "{preset}");
                assert_eq!(config.faults.kills.len(), key.kills, "{preset}: {}", key.id());
            }
        }
    }

    #[test]
    fn a_study_that_changes_parameters_runs_with_them_and_apart() {
        let params = Params::builtin();
        let grid = Grid::parse(VARIANTS, "v.toml").unwrap();
        let runs = grid.expand(&params).unwrap();
        // The two studies with equal sets share their runs; the plain one does not.
        assert_eq!(runs.len(), 4);
        assert!(!runs[0].id().contains("set"), "{}", runs[0].id());
        assert!(runs[2].id().ends_with(r#","set":{"schema.noise_gain_busy":0.05}}"#), "{}", runs[2].id());
        assert_eq!(RunKey { set: Overrides::new(), ..runs[2].clone() }, runs[0]);
        assert_eq!(runs[2].config().unwrap().set, runs[2].set);
        // In-process, the run is the run of the changed parameter set.
        let r = run_in_process(&runs[2], &params).unwrap();
        let mut by_hand = runs[0].clone();
        by_hand.set = Overrides::new();
        let setup = Setup::new(by_hand.config().unwrap(), moved("0.05"), &[]).unwrap();
        let direct = Sim::new(setup).unwrap().run();
        assert_eq!((r.steps, &r.digest), (direct.steps, &direct.digest));
        // A sweep records both, and the report reads them apart.
        let dir = std::env::temp_dir().join(format!("fleet-sweep-variants-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(sweep(&options(&grid, &dir)).unwrap().ran, 4);
        let recorded = read_records(&dir).unwrap();
        assert_eq!(recorded.iter().filter(|r| r.key.set.is_empty()).count(), 2);
        assert!(recorded.contains(&r));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_set_that_cannot_apply_is_refused_before_anything_runs() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-bad-set-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (set, needles) in [
            (r#""schema.noise_gain_bussy" = 0.05"#, &["schema.noise_gain_bussy = 0.05", "no such parameter"][..]),
            (r#""schema.noise_persistence_busy" = 2.5"#, &["schema.noise_persistence_busy = 2.5", "integer"]),
            (r#""schema.noise_gain_busy" = -1.0"#, &["schema.noise_gain_busy = -1.0", "non-negative"]),
            (r#""device.perception" = "laser""#, &["device.perception", "laser"]),
        ] {
            let text = VARIANTS.replace(r#""schema.noise_gain_busy" = 0.05"#, set);
            let grid = Grid::parse(&text, "v.toml").unwrap();
            let e = format!("{:#}", sweep(&options(&grid, &dir)).unwrap_err());
            assert!(e.contains("study 'gain-half'"), "{e}");
            for n in needles {
                assert!(e.contains(n), "{e}");
            }
            assert!(!dir.exists(), "a refused sweep made its folder");
        }
        let grid =
            Grid::parse(&GRID.replace("runs = 1", "runs = 1\n[not_run]\n\"world.nothing\" = \"why\""), "g").unwrap();
        let e = format!("{:#}", grid.expand(&Params::builtin()).unwrap_err());
        assert!(e.contains("not_run names world.nothing, which is not a parameter"), "{e}");
    }

    #[test]
    fn the_replicated_paper_preset_is_the_paper_preset_eight_times() {
        let (paper, x8) = (Grid::load(Some("paper"), None).unwrap(), Grid::load(Some("paper-x8"), None).unwrap());
        assert_eq!((x8.name.as_str(), x8.replicates), ("paper-x8", 8));
        assert_eq!(
            Grid { name: paper.name.clone(), description: paper.description.clone(), replicates: 1, ..x8 },
            paper
        );
    }

    /// The readings of the specification that the sensitivity preset moves
    /// and that are parameters only once the branch adding them is merged:
    /// until then their studies are left out of the expansion checked here.
    const READINGS: [&str; 3] = ["task.graze_area_cells", "task.follower_state_bit", "schema.obstacle_sphere_from"];

    #[test]
    fn every_chosen_value_has_sensitivity_studies_or_a_reason_not_to_run() {
        let grid = Grid::load(Some("sensitivity"), None).unwrap();
        let moved: BTreeSet<&str> = grid.studies.iter().flat_map(|s| s.set.keys().map(String::as_str)).collect();
        for line in Params::builtin().lines().iter().filter(|l| l.source == fleet_core::params::Source::Chosen) {
            let name = line.name.as_str();
            assert!(
                moved.contains(name) || grid.not_run.contains_key(name),
                "the chosen value {name} has no study in grids/sensitivity.toml and no reason under [not_run]"
            );
        }
        for r in READINGS {
            assert!(moved.contains(r), "the reading {r} is not moved");
        }
    }

    /// A variant named `NAME-half` or `NAME-double` moves a number to half
    /// or double the parameter set's value (a whole number of steps rounds
    /// its half up), so that a changed baseline cannot leave it behind.
    fn check_half_or_double(study: &str, base: &toml::Value, value: &toml::Value) {
        let factor = if study.ends_with("-half") {
            0.5
        } else if study.ends_with("-double") {
            2.0
        } else {
            return;
        };
        let expected = match base {
            toml::Value::Integer(b) => toml::Value::Integer((*b as f64 * factor).round() as i64),
            toml::Value::Float(b) => toml::Value::Float(b * factor),
            other => panic!("{study} halves or doubles {other}, which is not a number"),
        };
        let as_float = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let (want, got) = (as_float(&expected).unwrap(), as_float(value).unwrap());
        assert!((want - got).abs() <= 1e-6 * want.abs(), "{study} sets {value}, not {expected} (base {base})");
    }

    #[test]
    fn the_sensitivity_preset_is_the_paper_protocol_with_one_value_moved_per_variant() {
        let (paper, grid) = (Grid::load(Some("paper"), None).unwrap(), Grid::load(Some("sensitivity"), None).unwrap());
        let params = Params::builtin();
        assert_eq!((grid.seed, grid.runs, grid.replicates), (paper.seed, paper.runs, 1));
        assert_eq!(grid.studies[..2], paper.studies[..], "the baseline is the paper's protocol");
        let variants = crate::report::sensitivity::variants(&grid);
        for (set, studies) in &variants[1..] {
            assert_eq!(set.len(), 1, "{} moves more than one value", studies[0].name);
            let (name, value) = set.iter().next().unwrap();
            assert_eq!(studies.len(), 2, "{name}: the paper study and its low-mass one");
            for (s, p) in studies.iter().zip(&paper.studies) {
                assert_eq!(Study { name: p.name.clone(), set: Overrides::new(), ..(*s).clone() }, *p, "{}", s.name);
                let short = name.split_once('.').unwrap().1;
                assert!(s.name.starts_with(&format!("{short}-")), "{} is not named after {name}", s.name);
            }
            if let Some(base) = params.value(name) {
                assert_ne!(&base, value, "{name} is moved to its own value");
                check_half_or_double(&studies[0].name, &base, value);
            } else {
                assert!(READINGS.contains(&name.as_str()), "{name} is not a parameter");
            }
        }
        // Every variant that this branch's parameter set has expands into
        // the paper's 12,600 runs of its own.
        let pending = |s: &Study| s.set.keys().any(|n| params.value(n).is_none());
        let here = Grid { studies: grid.studies.iter().filter(|s| !pending(s)).cloned().collect(), ..grid.clone() };
        let rows = crate::report::sensitivity::variants(&here).len();
        assert_eq!(here.expand(&params).unwrap().len(), rows * 12_600);
        assert!(rows >= 35, "{rows} rows");
    }

    #[test]
    fn a_sweep_folder_with_a_bad_name_in_its_manifest_is_refused() {
        let dir = std::env::temp_dir().join(format!("fleet-sweep-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut grid = Grid::parse(GRID, "g.toml").unwrap();
        grid.studies[0].name = "../../figures".into();
        let manifest = Manifest { fleet_version: "test".into(), grid, params: Params::builtin() };
        std::fs::write(dir.join(MANIFEST), serde_json::to_string(&manifest).unwrap()).unwrap();
        let e = format!("{:#}", Manifest::read(&dir).unwrap_err());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("sweep.json") && e.contains("study name '../../figures' leaves"), "{e}");
    }
}
