//! The model parameter set: every value of the paper's Table 1 and every
//! value the paper leaves open, each with its unit, source and reason.
//!
//! The values live in `params/model.toml` (embedded at build time, so every
//! binary carries the same set); this module only gives them types and checks
//! them. Device-specific values (`[device]`) are defaults that a device
//! profile may override per robot (the `profile` module).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// The parameter file shipped with fleet.
pub const BUILTIN_TOML: &str = include_str!("../../params/model.toml");

/// Where a value comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Stated in Balch and Arkin (1994).
    Paper,
    /// Left open by the paper and fixed by fleet; `doc` says why.
    Chosen,
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Source::Paper => "paper",
            Source::Chosen => "chosen",
        })
    }
}

/// One documented value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry<T> {
    pub value: T,
    pub unit: String,
    pub source: Source,
    pub doc: String,
}

/// The world: arena, obstacles, attractors, graze grid, timeout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldParams {
    pub arena_size: Entry<f32>,
    pub home: Entry<[f32; 2]>,
    pub home_radius: Entry<f32>,
    pub start_radius: Entry<f32>,
    pub obstacle_radius_min: Entry<f32>,
    pub obstacle_radius_max: Entry<f32>,
    pub obstacle_coverage: Entry<f32>,
    pub obstacle_wall_clearance: Entry<f32>,
    pub obstacle_home_clearance: Entry<f32>,
    pub placement_tries: Entry<u32>,
    pub attractor_mass_baseline: Entry<[f32; 2]>,
    pub attractor_mass_low: Entry<[f32; 2]>,
    pub attractor_clearance: Entry<f32>,
    pub graze_cell: Entry<f32>,
    pub graze_coverage_per_level: Entry<f32>,
    pub max_steps: Entry<u32>,
    pub step_period: Entry<f32>,
}

/// Device defaults; a profile overrides any of them (see
/// `profile::DeviceProfile`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceParams {
    pub max_velocity: Entry<f32>,
    pub attractor_range: Entry<f32>,
    pub obstacle_range: Entry<f32>,
    pub robot_range: Entry<f32>,
    pub comm_range: Entry<f32>,
    pub clearance: Entry<f32>,
    pub body_radius: Entry<f32>,
    pub perception: Entry<String>,
    pub sonar_max_range: Entry<f32>,
}

/// Motor-schema gains and spheres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchemaParams {
    pub obstacle_gain: Entry<f32>,
    pub obstacle_sphere: Entry<f32>,
    /// `centre` or `surface`, see [`SphereFrom`].
    #[serde(default = "added::obstacle_sphere_from")]
    pub obstacle_sphere_from: Entry<String>,
    pub obstacle_min_margin: Entry<f32>,
    pub inside_magnitude: Entry<f32>,
    pub robot_sphere: Entry<f32>,
    pub robot_gain_wander: Entry<f32>,
    pub robot_gain_acquire: Entry<f32>,
    pub robot_gain_deliver: Entry<f32>,
    pub robot_gain_graze: Entry<f32>,
    pub goal_gain: Entry<f32>,
    pub probe_gain: Entry<f32>,
    pub noise_gain_wander: Entry<f32>,
    pub noise_persistence_wander: Entry<u32>,
    pub noise_gain_busy: Entry<f32>,
    pub noise_persistence_busy: Entry<u32>,
}

/// Task rules: attaching, carrying, consuming, grazing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskParams {
    pub attach_distance: Entry<f32>,
    pub carry_mass_factor: Entry<f32>,
    pub consume_rate: Entry<f32>,
    pub graze_swath: Entry<f32>,
    #[serde(default = "added::graze_area_cells")]
    pub graze_area_cells: Entry<u32>,
    pub graze_enter_distance: Entry<f32>,
    pub graze_exit_radius: Entry<f32>,
    pub goal_arrival_distance: Entry<f32>,
    #[serde(default = "added::follower_state_bit")]
    pub follower_state_bit: Entry<u32>,
}

/// Entries that came after parameter sets were first written down (a sweep
/// folder's `sweep.json` keeps the set it ran with, a user keeps an edited
/// copy of the file). A set without one of them reads it as the shipped
/// entry: its baseline, which is what every run did before the entry
/// existed, so that such a folder still reads as the sweep it is.
mod added {
    use super::{BUILTIN_TOML, Entry};
    use serde::de::DeserializeOwned;

    fn shipped<T: DeserializeOwned>(section: &str, name: &str) -> Entry<T> {
        let file: toml::Table = toml::from_str(BUILTIN_TOML).expect("the embedded params/model.toml is TOML");
        file[section][name].clone().try_into().expect("the embedded entry has its type")
    }

    pub fn obstacle_sphere_from() -> Entry<String> {
        shipped("schema", "obstacle_sphere_from")
    }

    pub fn graze_area_cells() -> Entry<u32> {
        shipped("task", "graze_area_cells")
    }

    pub fn follower_state_bit() -> Entry<u32> {
        shipped("task", "follower_state_bit")
    }
}

/// Where the sphere of influence S of a static obstacle is measured from
/// (`schema.obstacle_sphere_from`). With R the obstacle's radius grown by
/// the robot's clearance and `margin` the least distance over which every
/// obstacle repels (`schema.obstacle_min_margin`), the sphere used is, from
/// the obstacle's centre:
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SphereFrom {
    /// `max(S, R + margin)`: the paper's appendix, S from the centre.
    Centre,
    /// `R + max(S, margin)`: S beyond the surface the robot keeps off.
    Surface,
}

impl SphereFrom {
    pub fn parse(s: &str) -> Option<SphereFrom> {
        match s {
            "centre" => Some(SphereFrom::Centre),
            "surface" => Some(SphereFrom::Surface),
            _ => None,
        }
    }
}

/// The whole parameter set. Load with [`Params::builtin`] or
/// [`Params::from_file`]; both validate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub world: WorldParams,
    pub device: DeviceParams,
    pub schema: SchemaParams,
    pub task: TaskParams,
}

/// Why a parameter set was refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("cannot read parameter file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("parameter file {path} is not a valid parameter set: {message}")]
    Parse { path: String, message: String },
    #[error("parameter {name} = {value} is invalid: {reason}")]
    Invalid { name: &'static str, value: String, reason: &'static str },
    #[error("cannot set parameter {name} = {value}: {reason}")]
    Override { name: String, value: String, reason: String },
}

/// How a robot perceives obstacles (model.md section 6; the value of `device.perception`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PerceptionKind {
    /// Centre and radius of every obstacle within range, robots as points.
    Ideal,
    /// A ring of [`crate::wire::SONAR_RAYS`] range sensors that return the
    /// nearest obstacle or robot surface along each ray.
    Sonar24,
}

impl PerceptionKind {
    pub fn parse(s: &str) -> Option<PerceptionKind> {
        match s {
            "ideal" => Some(PerceptionKind::Ideal),
            "sonar24" => Some(PerceptionKind::Sonar24),
            _ => None,
        }
    }
}

/// Values to change in a parameter set, by name (`SECTION.NAME`, as
/// `--print-params` lists them), each as its parameter file writes it.
/// A sorted map, so that equal changes compare and print the same.
pub type Overrides = BTreeMap<String, toml::Value>;

/// `NAME=VALUE` (the `--set` option): the value is read as TOML (`0.05`,
/// `3`, `"surface"`, `[30.0, 30.0]`), and a bare word that is not TOML
/// (`surface`) as a string.
pub fn parse_override(s: &str) -> Result<(String, toml::Value), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' is not NAME=VALUE (for example schema.noise_gain_busy=0.05)"))?;
    let (name, value) = (name.trim(), value.trim());
    if name.is_empty() || value.is_empty() {
        return Err(format!("'{s}' is not NAME=VALUE (for example schema.noise_gain_busy=0.05)"));
    }
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}")).ok().and_then(|mut t| t.remove("v"));
    Ok((name.to_string(), parsed.unwrap_or_else(|| toml::Value::String(value.to_string()))))
}

/// One printable line of the parameter set.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamLine {
    pub name: String,
    pub value: String,
    pub unit: String,
    pub source: Source,
    pub doc: String,
}

impl Params {
    /// The shipped parameter set. It is checked by a unit test, so this
    /// cannot fail in a released binary.
    pub fn builtin() -> Params {
        Params::from_toml(BUILTIN_TOML, "<builtin params/model.toml>").expect("the embedded params/model.toml is valid")
    }

    /// Load and validate a parameter file (a full copy of `params/model.toml`).
    pub fn from_file(path: &Path) -> Result<Params, ParamsError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ParamsError::Io { path: path.display().to_string(), source })?;
        Params::from_toml(&text, &path.display().to_string())
    }

    /// The obstacle coverage in percent, rounded to 0.01 % (so that 0.15
    /// is 15, not its f32 neighbour): the default of every run.
    pub fn obstacle_coverage_pct(&self) -> f32 {
        (self.world.obstacle_coverage.value * 1e4).round() / 100.0
    }

    /// `schema.obstacle_sphere_from`, typed.
    ///
    /// # Panics
    /// On a set that [`Params::validate`] refuses (every loaded set is
    /// validated).
    pub fn obstacle_sphere_from(&self) -> SphereFrom {
        let text = &self.schema.obstacle_sphere_from.value;
        SphereFrom::parse(text).unwrap_or_else(|| panic!("schema.obstacle_sphere_from {text:?} was not validated"))
    }

    /// The set as a parameter file that [`Params::from_toml`] reads back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a parameter set serializes as TOML")
    }

    /// This set with the values of `set` changed, checked as a parameter
    /// file is: a name that is not a parameter, a value of another type
    /// (an integer is taken for a decimal number) or out of its range is
    /// refused, named with its value.
    pub fn with_overrides(&self, set: &Overrides) -> Result<Params, ParamsError> {
        if set.is_empty() {
            return Ok(self.clone());
        }
        let mut doc = toml::Value::try_from(self).expect("parameters serialize");
        let mut params = self.clone();
        for (name, value) in set {
            let refused =
                |reason: String| ParamsError::Override { name: name.clone(), value: value.to_string(), reason };
            let entry = name
                .split_once('.')
                .and_then(|(section, key)| doc.get_mut(section)?.get_mut(key)?.as_table_mut())
                .ok_or_else(|| refused("there is no such parameter (fleet sim --print-params lists them)".into()))?;
            let old = entry.get("value").expect("every entry has a value");
            let same_kind = old.type_str() == value.type_str() || old.is_float() && value.is_integer();
            if !same_kind {
                let (kind, old) = (article(old.type_str()), show(old));
                return Err(refused(format!("expected {kind} like {old}, not {}", value.type_str())));
            }
            entry.insert("value".into(), value.clone());
            params = doc.clone().try_into().map_err(|e: toml::de::Error| refused(e.message().to_string()))?;
        }
        params.validate()?;
        Ok(params)
    }

    /// The value of parameter `name` (`SECTION.NAME`), as its file writes it.
    pub fn value(&self, name: &str) -> Option<toml::Value> {
        let doc = toml::Value::try_from(self).expect("parameters serialize");
        let (section, key) = name.split_once('.')?;
        doc.get(section)?.get(key)?.get("value").cloned()
    }

    /// The value of a number of the `schema` and `task` sections (those a
    /// behaviour file may name for a gain, sphere, distance or count), as
    /// `f64`, without serializing the set: a behaviour reads its values
    /// once per robot and run.
    pub fn number(&self, name: &str) -> Option<f64> {
        let (s, t) = (&self.schema, &self.task);
        let f = |e: &Entry<f32>| Some(e.value as f64);
        let u = |e: &Entry<u32>| Some(e.value as f64);
        match name {
            "schema.obstacle_gain" => f(&s.obstacle_gain),
            "schema.obstacle_sphere" => f(&s.obstacle_sphere),
            "schema.obstacle_min_margin" => f(&s.obstacle_min_margin),
            "schema.inside_magnitude" => f(&s.inside_magnitude),
            "schema.robot_sphere" => f(&s.robot_sphere),
            "schema.robot_gain_wander" => f(&s.robot_gain_wander),
            "schema.robot_gain_acquire" => f(&s.robot_gain_acquire),
            "schema.robot_gain_deliver" => f(&s.robot_gain_deliver),
            "schema.robot_gain_graze" => f(&s.robot_gain_graze),
            "schema.goal_gain" => f(&s.goal_gain),
            "schema.probe_gain" => f(&s.probe_gain),
            "schema.noise_gain_wander" => f(&s.noise_gain_wander),
            "schema.noise_persistence_wander" => u(&s.noise_persistence_wander),
            "schema.noise_gain_busy" => f(&s.noise_gain_busy),
            "schema.noise_persistence_busy" => u(&s.noise_persistence_busy),
            "task.attach_distance" => f(&t.attach_distance),
            "task.carry_mass_factor" => f(&t.carry_mass_factor),
            "task.consume_rate" => f(&t.consume_rate),
            "task.graze_swath" => f(&t.graze_swath),
            "task.graze_area_cells" => u(&t.graze_area_cells),
            "task.graze_enter_distance" => f(&t.graze_enter_distance),
            "task.graze_exit_radius" => f(&t.graze_exit_radius),
            "task.goal_arrival_distance" => f(&t.goal_arrival_distance),
            "task.follower_state_bit" => u(&t.follower_state_bit),
            _ => None,
        }
    }

    /// Parse and validate parameter-file text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Params, ParamsError> {
        let params: Params = toml::from_str(text)
            .map_err(|e| ParamsError::Parse { path: origin.to_string(), message: e.message().to_string() })?;
        params.validate()?;
        Ok(params)
    }

    /// Check every value; the first that is out of range is named.
    pub fn validate(&self) -> Result<(), ParamsError> {
        self.world.validate()?;
        self.device.validate()?;
        self.schema.validate()?;
        self.task.validate()
    }

    /// Every entry in file order, for `--print-params`.
    pub fn lines(&self) -> Vec<ParamLine> {
        let value = toml::Value::try_from(self).expect("parameters serialize");
        let mut out = Vec::new();
        let Some(sections) = value.as_table() else { return out };
        for (section, entries) in sections {
            let Some(entries) = entries.as_table() else { continue };
            for (name, entry) in entries {
                let field = |k: &str| entry.get(k).cloned().unwrap_or(toml::Value::String(String::new()));
                let text = |k: &str| field(k).as_str().unwrap_or_default().to_string();
                out.push(ParamLine {
                    name: format!("{section}.{name}"),
                    value: show(&field("value")),
                    unit: text("unit"),
                    source: if text("source") == "paper" { Source::Paper } else { Source::Chosen },
                    doc: text("doc"),
                });
            }
        }
        out
    }
}

/// `Ok` if `ok`, else the value named with the reason it is refused.
fn check(ok: bool, name: &'static str, value: impl fmt::Debug, reason: &'static str) -> Result<(), ParamsError> {
    if ok { Ok(()) } else { Err(ParamsError::Invalid { name, value: format!("{value:?}"), reason }) }
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

fn non_negative(v: f32) -> bool {
    v.is_finite() && v >= 0.0
}

impl WorldParams {
    fn validate(&self) -> Result<(), ParamsError> {
        let w = self;
        check(positive(w.arena_size.value), "world.arena_size", w.arena_size.value, "must be a positive length")?;
        let inside = |p: [f32; 2]| p.iter().all(|c| c.is_finite() && *c > 0.0 && *c < w.arena_size.value);
        check(inside(w.home.value), "world.home", w.home.value, "must lie inside the arena")?;
        check(positive(w.home_radius.value), "world.home_radius", w.home_radius.value, "must be a positive length")?;
        check(positive(w.start_radius.value), "world.start_radius", w.start_radius.value, "must be a positive length")?;
        check(
            positive(w.obstacle_radius_min.value),
            "world.obstacle_radius_min",
            w.obstacle_radius_min.value,
            "must be a positive length",
        )?;
        check(
            w.obstacle_radius_max.value.is_finite() && w.obstacle_radius_max.value >= w.obstacle_radius_min.value,
            "world.obstacle_radius_max",
            w.obstacle_radius_max.value,
            "must be at least obstacle_radius_min",
        )?;
        check(
            (0.0..1.0).contains(&w.obstacle_coverage.value),
            "world.obstacle_coverage",
            w.obstacle_coverage.value,
            "must be a fraction in [0, 1)",
        )?;
        check(
            non_negative(w.obstacle_wall_clearance.value),
            "world.obstacle_wall_clearance",
            w.obstacle_wall_clearance.value,
            "must be a non-negative length",
        )?;
        check(
            non_negative(w.obstacle_home_clearance.value),
            "world.obstacle_home_clearance",
            w.obstacle_home_clearance.value,
            "must be a non-negative length",
        )?;
        check(w.placement_tries.value > 0, "world.placement_tries", w.placement_tries.value, "must be positive")?;
        for (name, [lo, hi]) in [
            ("world.attractor_mass_baseline", w.attractor_mass_baseline.value),
            ("world.attractor_mass_low", w.attractor_mass_low.value),
        ] {
            check(
                positive(lo) && hi.is_finite() && hi >= lo,
                name,
                [lo, hi],
                "must be a range [lo, hi] with 0 < lo <= hi",
            )?;
        }
        check(
            non_negative(w.attractor_clearance.value),
            "world.attractor_clearance",
            w.attractor_clearance.value,
            "must be a non-negative length",
        )?;
        check(positive(w.graze_cell.value), "world.graze_cell", w.graze_cell.value, "must be a positive length")?;
        check(
            positive(w.graze_coverage_per_level.value) && w.graze_coverage_per_level.value * 7.0 <= 1.0,
            "world.graze_coverage_per_level",
            w.graze_coverage_per_level.value,
            "must be positive and at most 1/7, so that level 7 asks for at most all cells",
        )?;
        check(w.max_steps.value > 0, "world.max_steps", w.max_steps.value, "must be positive")?;
        check(positive(w.step_period.value), "world.step_period", w.step_period.value, "must be a positive duration")?;
        let cells = w.arena_size.value / w.graze_cell.value;
        check(
            cells <= crate::wire::GRAZE_GRID_MAX as f32,
            "world.graze_cell",
            w.graze_cell.value,
            "gives a graze grid wider than GRAZE_GRID_MAX cells",
        )?;
        Ok(())
    }
}

impl DeviceParams {
    fn validate(&self) -> Result<(), ParamsError> {
        let d = self;
        check(positive(d.max_velocity.value), "device.max_velocity", d.max_velocity.value, "must be a positive speed")?;
        check(non_negative(d.clearance.value), "device.clearance", d.clearance.value, "must be a non-negative length")?;
        check(
            non_negative(d.body_radius.value),
            "device.body_radius",
            d.body_radius.value,
            "must be a non-negative length",
        )?;
        check(
            PerceptionKind::parse(&d.perception.value).is_some(),
            "device.perception",
            &d.perception.value,
            "must be 'ideal' or 'sonar24'",
        )?;
        Ok(())
    }
}

impl SchemaParams {
    fn validate(&self) -> Result<(), ParamsError> {
        let s = self;
        check(
            positive(s.obstacle_sphere.value),
            "schema.obstacle_sphere",
            s.obstacle_sphere.value,
            "must be a positive length",
        )?;
        check(
            SphereFrom::parse(&s.obstacle_sphere_from.value).is_some(),
            "schema.obstacle_sphere_from",
            &s.obstacle_sphere_from.value,
            "must be 'centre' or 'surface'",
        )?;
        check(
            positive(s.obstacle_min_margin.value),
            "schema.obstacle_min_margin",
            s.obstacle_min_margin.value,
            "must be a positive length",
        )?;
        check(
            positive(s.robot_sphere.value),
            "schema.robot_sphere",
            s.robot_sphere.value,
            "must be a positive length",
        )?;
        check(
            s.noise_persistence_wander.value > 0,
            "schema.noise_persistence_wander",
            s.noise_persistence_wander.value,
            "must be at least one step",
        )?;
        check(
            s.noise_persistence_busy.value > 0,
            "schema.noise_persistence_busy",
            s.noise_persistence_busy.value,
            "must be at least one step",
        )?;
        for (name, v) in [
            ("schema.obstacle_gain", s.obstacle_gain.value),
            ("schema.inside_magnitude", s.inside_magnitude.value),
            ("schema.robot_gain_wander", s.robot_gain_wander.value),
            ("schema.robot_gain_acquire", s.robot_gain_acquire.value),
            ("schema.robot_gain_deliver", s.robot_gain_deliver.value),
            ("schema.robot_gain_graze", s.robot_gain_graze.value),
            ("schema.goal_gain", s.goal_gain.value),
            ("schema.probe_gain", s.probe_gain.value),
            ("schema.noise_gain_wander", s.noise_gain_wander.value),
            ("schema.noise_gain_busy", s.noise_gain_busy.value),
        ] {
            check(non_negative(v), name, v, "must be a non-negative gain")?;
        }
        Ok(())
    }
}

impl TaskParams {
    fn validate(&self) -> Result<(), ParamsError> {
        let t = self;
        for (name, v) in [
            ("task.attach_distance", t.attach_distance.value),
            ("task.carry_mass_factor", t.carry_mass_factor.value),
            ("task.consume_rate", t.consume_rate.value),
            ("task.graze_swath", t.graze_swath.value),
            ("task.graze_enter_distance", t.graze_enter_distance.value),
            ("task.graze_exit_radius", t.graze_exit_radius.value),
            ("task.goal_arrival_distance", t.goal_arrival_distance.value),
        ] {
            check(positive(v), name, v, "must be positive")?;
        }
        check(
            (1..=crate::wire::GRAZE_WINDOW as u32).contains(&t.graze_area_cells.value),
            "task.graze_area_cells",
            t.graze_area_cells.value,
            "must be at least 1 cell and no wider than the graze window (GRAZE_WINDOW cells)",
        )?;
        check(
            t.follower_state_bit.value <= 1,
            "task.follower_state_bit",
            t.follower_state_bit.value,
            "must be 0 or 1",
        )?;
        Ok(())
    }
}

/// A TOML type's name with its article: "a float", "an integer".
fn article(kind: &str) -> String {
    let an = kind.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {kind}", if an { "an" } else { "a" })
}

/// A parameter value as written in the file. Every float of the set is an
/// `f32`, shown by its shortest form (0.15, not the f64 0.15000000596...).
pub fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => {
            let s = format!("{}", *f as f32);
            if s.contains(['.', 'e', 'N', 'i']) { s } else { format!("{s}.0") }
        }
        toml::Value::Array(items) => format!("[{}]", items.iter().map(show).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_number_of_schema_and_task_is_named() {
        let p = Params::builtin();
        for line in p.lines().iter().filter(|l| l.name.starts_with("schema.") || l.name.starts_with("task.")) {
            let v = p.value(&line.name).unwrap();
            if let Some(x) = v.as_float().or(v.as_integer().map(|i| i as f64)) {
                assert_eq!(p.number(&line.name), Some(x as f32 as f64), "{}", line.name);
            } else {
                assert_eq!(p.number(&line.name), None, "{} is not a number", line.name);
            }
        }
    }

    use super::*;

    #[test]
    fn a_parameter_set_written_as_toml_reads_back_the_same() {
        let p = Params::builtin();
        assert_eq!(Params::from_toml(&p.to_toml(), "written").unwrap(), p);
    }

    #[test]
    fn builtin_parses_and_keeps_table_1() {
        let p = Params::builtin();
        assert_eq!(p.world.arena_size.value, 64.0);
        assert_eq!(p.device.max_velocity.value, 2.0);
        assert_eq!(p.schema.obstacle_sphere.value, 5.0);
        assert_eq!(p.schema.robot_gain_wander.value, 0.5);
        assert_eq!(p.task.consume_rate.value, 0.01);
        assert_eq!(p.world.max_steps.value, 8000);
    }

    #[test]
    fn every_entry_is_documented_with_a_source() {
        let lines = Params::builtin().lines();
        assert!(lines.len() > 40, "only {} entries", lines.len());
        for l in &lines {
            assert!(!l.doc.is_empty(), "{} has no doc", l.name);
            assert!(!l.unit.is_empty(), "{} has no unit", l.name);
        }
        assert_eq!(lines[0].name, "world.arena_size", "file order is kept");
        assert_eq!(lines[0].value, "64.0");
        let coverage = lines.iter().find(|l| l.name == "world.obstacle_coverage").unwrap();
        assert_eq!(coverage.value, "0.15", "floats print as written");
        let home = lines.iter().find(|l| l.name == "world.home").unwrap();
        assert_eq!(home.value, "[32.0, 32.0]");
        assert!(lines.iter().any(|l| l.source == Source::Chosen));
    }

    #[test]
    fn invalid_values_are_named() {
        let text = BUILTIN_TOML.replacen("value = 0.15", "value = 1.5", 1);
        let err = Params::from_toml(&text, "test").unwrap_err().to_string();
        assert!(err.contains("world.obstacle_coverage") && err.contains("1.5"), "{err}");
    }

    #[test]
    fn overrides_change_one_value_and_are_checked_like_the_file() {
        let p = Params::builtin();
        let set = |pairs: &[&str]| -> Overrides { pairs.iter().map(|s| parse_override(s).unwrap()).collect() };
        let moved =
            p.with_overrides(&set(&["schema.noise_gain_busy=0.05", "schema.noise_persistence_busy=3"])).unwrap();
        assert_eq!((moved.schema.noise_gain_busy.value, moved.schema.noise_persistence_busy.value), (0.05, 3));
        assert_eq!(moved.schema.noise_gain_busy.doc, p.schema.noise_gain_busy.doc);
        assert_eq!(Params { schema: p.schema.clone(), ..moved.clone() }, p, "nothing else moved");
        // An integer is a decimal number; a bare word is a string; arrays too.
        assert_eq!(p.with_overrides(&set(&["device.clearance=1"])).unwrap().device.clearance.value, 1.0);
        assert_eq!(p.with_overrides(&set(&["device.perception=sonar24"])).unwrap().device.perception.value, "sonar24");
        assert_eq!(p.with_overrides(&set(&["world.home=[30, 31.5]"])).unwrap().world.home.value, [30.0, 31.5]);
        assert_eq!(p.with_overrides(&Overrides::new()).unwrap(), p);
        assert_eq!(p.value("schema.noise_persistence_busy"), Some(toml::Value::Integer(5)));
        assert_eq!(p.value("schema.nothing"), None);
        let refused = |s: &str| p.with_overrides(&set(&[s])).unwrap_err().to_string();
        let e = refused("schema.noise_gain_bussy=0.05");
        assert!(e.contains("schema.noise_gain_bussy = 0.05") && e.contains("no such parameter"), "{e}");
        assert!(refused("noise_gain_busy=0.05").contains("no such parameter"));
        let e = refused("schema.noise_persistence_busy=2.5");
        assert!(e.contains("schema.noise_persistence_busy = 2.5") && e.contains("expected an integer"), "{e}");
        let e = refused("schema.noise_gain_busy=fast");
        assert!(e.contains("\"fast\"") && e.contains("expected a float"), "{e}");
        let e = refused("schema.noise_persistence_busy=-1");
        assert!(e.contains("schema.noise_persistence_busy = -1"), "{e}");
        let e = refused("schema.noise_gain_busy=-0.1");
        assert!(e.contains("schema.noise_gain_busy = -0.1") && e.contains("non-negative gain"), "{e}");
        let e = refused("device.perception=laser");
        assert!(e.contains("device.perception") && e.contains("laser"), "{e}");
        assert!(parse_override("schema.noise_gain_busy").unwrap_err().contains("NAME=VALUE"));
        assert!(parse_override("=3").is_err());
    }

    #[test]
    fn a_follower_bit_other_than_0_or_1_is_refused() {
        let text = BUILTIN_TOML.replace("[task.follower_state_bit]\nvalue = 0", "[task.follower_state_bit]\nvalue = 2");
        let err = Params::from_toml(&text, "test").unwrap_err();
        assert!(matches!(err, ParamsError::Invalid { name: "task.follower_state_bit", .. }), "{err}");
        assert!(err.to_string().contains("= 2"), "{err}");
        let text = BUILTIN_TOML.replace("[task.follower_state_bit]\nvalue = 0", "[task.follower_state_bit]\nvalue = 1");
        assert_eq!(Params::from_toml(&text, "test").unwrap().task.follower_state_bit.value, 1);
    }

    #[test]
    fn an_area_of_no_cells_or_wider_than_the_window_is_refused() {
        let at = |k: u32| {
            BUILTIN_TOML.replace("[task.graze_area_cells]\nvalue = 1", &format!("[task.graze_area_cells]\nvalue = {k}"))
        };
        for k in [0, crate::wire::GRAZE_WINDOW as u32 + 1] {
            let err = Params::from_toml(&at(k), "test").unwrap_err();
            assert!(matches!(err, ParamsError::Invalid { name: "task.graze_area_cells", .. }), "{err}");
            assert!(err.to_string().contains(&format!("= {k} ")), "{err}");
        }
        for k in [2, 4] {
            assert_eq!(Params::from_toml(&at(k), "test").unwrap().task.graze_area_cells.value, k);
        }
    }

    #[test]
    fn the_sphere_is_measured_from_the_centre_or_the_surface() {
        let p = Params::builtin();
        assert_eq!(p.obstacle_sphere_from(), SphereFrom::Centre);
        let at = |v: &str| BUILTIN_TOML.replace("value = \"centre\"", &format!("value = \"{v}\""));
        assert_eq!(Params::from_toml(&at("surface"), "test").unwrap().obstacle_sphere_from(), SphereFrom::Surface);
        let err = Params::from_toml(&at("edge"), "test").unwrap_err();
        assert!(matches!(err, ParamsError::Invalid { name: "schema.obstacle_sphere_from", .. }), "{err}");
        assert!(err.to_string().contains("\"edge\""), "{err}");
    }

    /// A set written before the later entries existed (the committed
    /// sweep folders' manifests) reads them at their baseline.
    #[test]
    fn a_set_without_the_later_entries_reads_them_as_shipped() {
        let mut old = BUILTIN_TOML.to_string();
        let later: &[&str] = &["[task.follower_state_bit]", "[schema.obstacle_sphere_from]", "[task.graze_area_cells]"];
        for name in later {
            let start = old.find(name).unwrap();
            let end = old[start + 1..].find("\n[").map_or(old.len(), |e| start + 1 + e + 1);
            old.replace_range(start..end, "");
            assert!(!old.contains(name));
        }
        assert_eq!(Params::from_toml(&old, "old").unwrap(), Params::builtin());
    }

    #[test]
    fn unknown_and_missing_keys_are_refused() {
        let text =
            format!("{BUILTIN_TOML}\n[task.extra]\nvalue = 1.0\nunit = \"x\"\nsource = \"chosen\"\ndoc = \"x\"\n");
        let err = Params::from_toml(&text, "test").unwrap_err().to_string();
        assert!(err.contains("extra"), "{err}");
        let text = BUILTIN_TOML.replace("[task.consume_rate]", "[task.consume_rate_renamed]");
        assert!(Params::from_toml(&text, "test").is_err());
    }
}
