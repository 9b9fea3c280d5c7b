//! A grid and its plan: the built-in grids, a grid's studies and the
//! factor each varies, the checks of a grid file, and its expansion into
//! every run of the sweep, once and in a fixed order.

use super::run::RunKey;
use anyhow::{Context, Result, bail, ensure};
use fleet_core::behaviour::Behaviour;
use fleet_core::config::{CommLevel, Degradation, MassVariant, RunConfig, Task};
use fleet_core::params::{Overrides, Params};
use fleet_core::world_file::WorldFile;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The built-in grids, by name.
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../../grids/paper.toml")),
    ("paper-x8", include_str!("../../../grids/paper-x8.toml")),
    ("faults", include_str!("../../../grids/faults.toml")),
    ("sensitivity", include_str!("../../../grids/sensitivity.toml")),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::sweep;
    use crate::sweep::tests::{GRID, VARIANTS, options};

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
}
