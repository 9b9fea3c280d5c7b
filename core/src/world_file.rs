//! World files: a hand-made scene in place of a generated world (`--world`,
//! docs/worlds.md describes the format).
//!
//! A world file gives the arena's size, the home base, the obstacles
//! (centre and radius), the attractors (position and mass), every robot's
//! start and optionally the graze target. This module reads and checks a
//! file; `fleet_arena` builds the world from it. Every mistake is refused
//! here, before anything runs, with the file, line and column and the bad
//! value, so a world built from a checked file cannot fail. It owns no
//! geometry beyond these checks: motion and perception are the arena's.
//!
//! ```
//! use fleet_core::{params::Params, task::Task, world_file::WorldFile};
//! let text = "arena_size = 64\nhome = [32, 32]\n\
//!     [[obstacles]]\ncentre = [40, 40]\nradius = 2\n\
//!     [[attractors]]\nposition = [10, 50]\nmass = 5\n\
//!     [[robots]]\nstart = [33, 32]\n";
//! let w = WorldFile::parse(text, "lab.toml").unwrap();
//! assert_eq!(w.starts.len(), 1);
//! let bad = WorldFile::parse(&text.replace("radius = 2", "radius = 30"), "lab.toml").unwrap();
//! let e = bad.check(&Params::builtin(), Task::Forage).unwrap_err();
//! assert!(e.to_string().starts_with("lab.toml:4:10: obstacle 0"), "{e}");
//! ```

use crate::file::{self, FileError};
use crate::params::Params;
use crate::task::Task;
use crate::wire::{GRAZE_GRID_MAX, MAX_ATTRACTORS, MAX_OBSTACLES, MAX_ROBOTS};
use serde::Deserialize;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

pub use crate::file::At;

// Forage and Consume take 1-7 attractors, which a slice always carries.
const _: () = assert!(MAX_ATTRACTORS >= 7);

/// A circular obstacle as written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObstacleDef {
    pub centre: [f32; 2],
    pub radius: f32,
    pub at: At,
}

/// An attractor as written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttractorDef {
    pub position: [f32; 2],
    pub mass: f32,
    pub at: At,
}

/// A robot's start as written: its position and, if given, its heading (a
/// unit vector; by default it heads away from home base).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartDef {
    pub position: [f32; 2],
    pub heading: Option<[f32; 2]>,
    pub at: At,
}

/// A read world file. [`WorldFile::check`] must accept it against the run's
/// parameter set and task before a world is built from it (the run's setup
/// does so).
#[derive(Clone, Debug, PartialEq)]
pub struct WorldFile {
    /// The path it was read from (names it in errors).
    pub origin: String,
    /// Side of the square arena `[0, size]^2`, ft (replaces `world.arena_size`).
    pub arena_size: f32,
    /// Home base (replaces `world.home`).
    pub home: [f32; 2],
    /// Home base radius, if the file gives one (replaces `world.home_radius`).
    pub home_radius: Option<f32>,
    pub obstacles: Vec<ObstacleDef>,
    pub attractors: Vec<AttractorDef>,
    /// One per robot: the file fixes the team size.
    pub starts: Vec<StartDef>,
    /// Graze: the share of grazable cells to graze, in `(0, 1]`; none: the
    /// work level's.
    pub graze_target: Option<f32>,
    /// Where each top-level key was written, for the checks against the
    /// parameter set.
    arena_at: At,
    home_at: At,
    attractors_at: At,
    /// The file's text, as it was read (the setup file carries it).
    pub text: String,
}

/// A world file refused: where, and what is wrong.
pub type WorldFileError = FileError;

type Num = Spanned<toml::Value>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDoc {
    arena_size: Num,
    home: Num,
    home_radius: Option<Num>,
    graze_target: Option<Num>,
    #[serde(default)]
    obstacles: Vec<Spanned<ObstacleDoc>>,
    #[serde(default)]
    attractors: Option<Spanned<Vec<Spanned<AttractorDoc>>>>,
    robots: Spanned<Vec<Spanned<RobotDoc>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleDoc {
    centre: Num,
    radius: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AttractorDoc {
    position: Num,
    mass: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotDoc {
    start: Num,
    heading: Option<Num>,
}

/// Reads one file: turns byte spans into line and column.
struct Reader<'a> {
    text: &'a str,
    origin: &'a str,
    lines: file::Lines,
}

impl Reader<'_> {
    fn at(&self, span: Range<usize>) -> At {
        self.lines.at(self.text, span)
    }

    /// Refuse `entries` if there are more than `max`, naming the first too
    /// many: before any of them is read.
    fn at_most<T>(&self, entries: &[Spanned<T>], max: usize, what: &str) -> Result<(), WorldFileError> {
        match entries.get(max) {
            Some(extra) => Err(self.error(extra.span(), format!("more than {max} {what}"))),
            None => Ok(()),
        }
    }

    fn error(&self, span: Range<usize>, message: impl Into<String>) -> WorldFileError {
        FileError::at(self.origin, self.at(span), message)
    }

    /// A finite number.
    fn number(&self, v: &Num, what: &str) -> Result<f32, WorldFileError> {
        let x = match v.get_ref() {
            toml::Value::Float(x) => *x,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(self.error(v.span(), format!("{what} must be a number, not {other}"))),
        };
        let y = x as f32;
        if !y.is_finite() {
            return Err(self.error(v.span(), format!("{what} {x} is not a finite number")));
        }
        Ok(y)
    }

    /// A finite number above 0.
    fn positive(&self, v: &Num, what: &str) -> Result<f32, WorldFileError> {
        let x = self.number(v, what)?;
        if x <= 0.0 {
            return Err(self.error(v.span(), format!("{what} {x} must be positive")));
        }
        Ok(x)
    }

    /// A point `[x, y]` of finite numbers.
    fn point(&self, v: &Num, what: &str) -> Result<[f32; 2], WorldFileError> {
        let toml::Value::Array(items) = v.get_ref() else {
            return Err(self.error(v.span(), format!("{what} must be a point [x, y], not {}", v.get_ref())));
        };
        let xy: Vec<f64> = items
            .iter()
            .filter_map(|i| match i {
                toml::Value::Float(x) => Some(*x),
                toml::Value::Integer(n) => Some(*n as f64),
                _ => None,
            })
            .collect();
        if xy.len() != 2 || items.len() != 2 {
            return Err(
                self.error(v.span(), format!("{what} must be a point [x, y] of two numbers, not {}", v.get_ref()))
            );
        }
        let p = [xy[0] as f32, xy[1] as f32];
        if !p.iter().all(|c| c.is_finite()) {
            return Err(self.error(v.span(), format!("{what} [{}, {}] is not a finite point", xy[0], xy[1])));
        }
        Ok(p)
    }
}

impl WorldFile {
    /// Read a world file (not yet checked against a run: see [`WorldFile::check`]).
    pub fn from_file(path: &Path) -> Result<WorldFile, WorldFileError> {
        WorldFile::parse(&file::read(path, "world file")?, &path.display().to_string())
    }

    /// [`WorldFile::from_file`], read once per process and path: a sweep's
    /// runs name their world by its path.
    pub fn cached(path: &Path) -> Result<std::sync::Arc<WorldFile>, WorldFileError> {
        static READ: file::Cache<WorldFile> = file::Cache::new();
        READ.get(path, WorldFile::from_file)
    }

    /// Read world-file text; `origin` names it in errors. Refuses unknown
    /// keys, missing ones, values of the wrong kind, values that are not
    /// finite, lengths and masses that are not positive, and more robots,
    /// obstacles or attractors than a run takes (before reading any). Takes
    /// time linear in the text.
    pub fn parse(text: &str, origin: &str) -> Result<WorldFile, WorldFileError> {
        let r = Reader { text, origin, lines: file::Lines::new(text) };
        let doc: FileDoc = file::parse(text, origin)?;
        r.at_most(doc.robots.get_ref(), MAX_ROBOTS, "robots")?;
        r.at_most(&doc.obstacles, MAX_OBSTACLES, "obstacles")?;
        if let Some(a) = &doc.attractors {
            r.at_most(a.get_ref(), MAX_ATTRACTORS, "attractors")?;
        }
        let obstacles = doc
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| {
                Ok(ObstacleDef {
                    centre: r.point(&o.get_ref().centre, &format!("obstacle {k}'s centre"))?,
                    radius: r.positive(&o.get_ref().radius, &format!("obstacle {k}'s radius"))?,
                    at: r.at(o.get_ref().centre.span()),
                })
            })
            .collect::<Result<Vec<_>, WorldFileError>>()?;
        let attractors_at = doc.attractors.as_ref().map_or(At { line: 1, column: 1 }, |a| r.at(a.span()));
        let attractors = doc
            .attractors
            .iter()
            .flat_map(|a| a.get_ref().iter())
            .enumerate()
            .map(|(k, a)| {
                Ok(AttractorDef {
                    position: r.point(&a.get_ref().position, &format!("attractor {k}'s position"))?,
                    mass: r.positive(&a.get_ref().mass, &format!("attractor {k}'s mass"))?,
                    at: r.at(a.get_ref().position.span()),
                })
            })
            .collect::<Result<Vec<_>, WorldFileError>>()?;
        let starts = doc
            .robots
            .get_ref()
            .iter()
            .enumerate()
            .map(|(k, s)| r.start(k, s.get_ref()))
            .collect::<Result<Vec<_>, WorldFileError>>()?;
        if starts.is_empty() {
            return Err(r.error(doc.robots.span(), "a world needs at least one robot ([[robots]] with a start)"));
        }
        let graze_target = match &doc.graze_target {
            Some(v) => {
                let x = r.positive(v, "graze_target")?;
                if x > 1.0 {
                    return Err(
                        r.error(v.span(), format!("graze_target {x} is a share of the grazable cells, in (0, 1]"))
                    );
                }
                Some(x)
            }
            None => None,
        };
        Ok(WorldFile {
            origin: origin.to_string(),
            arena_size: r.positive(&doc.arena_size, "arena_size")?,
            home: r.point(&doc.home, "home")?,
            home_radius: doc.home_radius.as_ref().map(|v| r.positive(v, "home_radius")).transpose()?,
            obstacles,
            attractors,
            starts,
            graze_target,
            arena_at: r.at(doc.arena_size.span()),
            home_at: r.at(doc.home.span()),
            attractors_at,
            text: text.to_string(),
        })
    }

    fn error(&self, at: At, message: impl Into<String>) -> WorldFileError {
        FileError::at(&self.origin, at, message)
    }

    /// The home base radius the run uses: the file's, else the parameter set's.
    pub fn home_radius_in(&self, params: &Params) -> f32 {
        self.home_radius.unwrap_or(params.world.home_radius.value)
    }

    /// The parameter set with this world's arena size, home base and (if
    /// given) home radius in place of its own, so that every process of a
    /// run reads the world's values from the one parameter set.
    pub fn apply(&self, params: &mut Params) {
        params.world.arena_size.value = self.arena_size;
        params.world.home.value = self.home;
        if let Some(r) = self.home_radius {
            params.world.home_radius.value = r;
        }
    }

    /// Share of the arena the obstacles cover, in percent (overlaps counted twice).
    pub fn coverage_pct(&self) -> f32 {
        let area: f32 = self.obstacles.iter().map(|o| std::f32::consts::PI * o.radius * o.radius).sum();
        100.0 * area / (self.arena_size * self.arena_size)
    }

    /// Check the scene against the run's parameter set and task: the home
    /// base inside the arena; every obstacle inside the arena and clear of
    /// the home-base circle; every attractor inside the arena and outside
    /// every obstacle; every start inside the arena and outside every
    /// obstacle (grown by nothing: a profile's clearance only slows a robot
    /// that starts near one); the counts within what a slice carries;
    /// Forage and Consume with 1-7 attractors; the graze grid within its
    /// maximum. Obstacles may overlap one another (a concave pocket is a
    /// scene of its own).
    pub fn check(&self, params: &Params, task: Task) -> Result<(), WorldFileError> {
        let size = self.arena_size;
        let cells = size / params.world.graze_cell.value;
        if cells > GRAZE_GRID_MAX as f32 {
            return Err(self.error(
                self.arena_at,
                format!(
                    "arena_size {size} ft needs a graze grid of {cells} cells a side, more than the {GRAZE_GRID_MAX} a grid holds (cells of world.graze_cell {} ft)",
                    params.world.graze_cell.value
                ),
            ));
        }
        let inside = |p: [f32; 2]| p.iter().all(|c| (0.0..=size).contains(c));
        let dist = |a: [f32; 2], b: [f32; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let [hx, hy] = self.home;
        if !inside(self.home) {
            return Err(self.error(self.home_at, format!("home [{hx}, {hy}] lies outside the {size} ft arena")));
        }
        let home_r = self.home_radius_in(params);
        if self.obstacles.len() > MAX_OBSTACLES {
            return Err(self.error(self.obstacles[MAX_OBSTACLES].at, format!("more than {MAX_OBSTACLES} obstacles")));
        }
        for (k, o) in self.obstacles.iter().enumerate() {
            let [x, y] = o.centre;
            let r = o.radius;
            if x - r < 0.0 || y - r < 0.0 || x + r > size || y + r > size {
                return Err(self
                    .error(o.at, format!("obstacle {k} (centre [{x}, {y}], radius {r}) leaves the {size} ft arena")));
            }
            let d = dist(o.centre, self.home);
            if d < r + home_r {
                return Err(self.error(
                    o.at,
                    format!(
                        "obstacle {k} (centre [{x}, {y}], radius {r}) overlaps the home base (radius {home_r} at [{hx}, {hy}]): its edge is {:.2} ft from home",
                        d - r
                    ),
                ));
            }
        }
        let in_obstacle = |p: [f32; 2]| self.obstacles.iter().position(|o| dist(o.centre, p) < o.radius);
        for (k, a) in self.attractors.iter().enumerate() {
            let [x, y] = a.position;
            if !inside(a.position) {
                return Err(self.error(a.at, format!("attractor {k} at [{x}, {y}] lies outside the {size} ft arena")));
            }
            if let Some(o) = in_obstacle(a.position) {
                return Err(self.error(a.at, format!("attractor {k} at [{x}, {y}] lies inside obstacle {o}")));
            }
        }
        if task != Task::Graze && !(1..=7).contains(&self.attractors.len()) {
            return Err(self.error(
                self.attractors_at,
                format!("{task} needs 1-7 attractors (the work level), the world has {}", self.attractors.len()),
            ));
        }
        if self.starts.len() > MAX_ROBOTS {
            return Err(self.error(self.starts[MAX_ROBOTS].at, format!("more than {MAX_ROBOTS} robots")));
        }
        for (k, s) in self.starts.iter().enumerate() {
            let [x, y] = s.position;
            if !inside(s.position) {
                return Err(self.error(s.at, format!("robot {k} starts at [{x}, {y}], outside the {size} ft arena")));
            }
            if let Some(o) = in_obstacle(s.position) {
                return Err(self.error(s.at, format!("robot {k} starts at [{x}, {y}], inside obstacle {o}")));
            }
        }
        Ok(())
    }

    /// World-file text for a scene: what `fleet sim --dump-world` writes.
    /// Numbers are written as the shortest decimals that read back as the
    /// same `f32`, so the file gives the same world bit for bit.
    pub fn text_of(scene: &Scene) -> String {
        let pt = |[x, y]: [f32; 2]| format!("[{}, {}]", float(x), float(y));
        let mut t = String::new();
        t += &format!("# {}\n", scene.comment);
        t += &format!(
            "arena_size = {}\nhome = {}\nhome_radius = {}\n",
            float(scene.arena_size),
            pt(scene.home),
            float(scene.home_radius)
        );
        if let Some(g) = scene.graze_target {
            t += &format!("graze_target = {}\n", float(g));
        }
        for &(c, r) in &scene.obstacles {
            t += &format!("\n[[obstacles]]\ncentre = {}\nradius = {}\n", pt(c), float(r));
        }
        for &(p, m) in &scene.attractors {
            t += &format!("\n[[attractors]]\nposition = {}\nmass = {}\n", pt(p), float(m));
        }
        for &(p, h) in &scene.starts {
            t += &format!("\n[[robots]]\nstart = {}\nheading = {}\n", pt(p), pt(h));
        }
        t
    }
}

/// A number as TOML: always with a decimal point or exponent, the shortest
/// that reads back as the same `f32`.
fn float(x: f32) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E']) { s } else { format!("{s}.0") }
}

/// A scene to write as a world file (see [`WorldFile::text_of`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The first line, a comment (where the scene came from).
    pub comment: String,
    pub arena_size: f32,
    pub home: [f32; 2],
    pub home_radius: f32,
    pub obstacles: Vec<([f32; 2], f32)>,
    pub attractors: Vec<([f32; 2], f32)>,
    /// Position and heading per robot.
    pub starts: Vec<([f32; 2], [f32; 2])>,
    pub graze_target: Option<f32>,
}

impl Reader<'_> {
    fn start(&self, k: usize, s: &RobotDoc) -> Result<StartDef, WorldFileError> {
        let heading = match &s.heading {
            Some(h) => {
                let v = self.point(h, &format!("robot {k}'s heading"))?;
                let len = (v[0] * v[0] + v[1] * v[1]).sqrt();
                if (len - 1.0).abs() > 1e-3 {
                    return Err(self.error(
                        h.span(),
                        format!("robot {k}'s heading [{}, {}] must be a unit vector (its length is {len})", v[0], v[1]),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        Ok(StartDef {
            position: self.point(&s.start, &format!("robot {k}'s start"))?,
            heading,
            at: self.at(s.start.span()),
        })
    }
}

/// The setup file carries a world file as its text and origin: every
/// process reads it again, so a fleet's processes build exactly the world
/// the launcher read.
pub mod as_text {
    use super::WorldFile;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::sync::Arc;

    #[derive(Serialize, Deserialize)]
    struct Carried {
        origin: String,
        text: String,
    }

    pub fn serialize<S: Serializer>(w: &Option<Arc<WorldFile>>, s: S) -> Result<S::Ok, S::Error> {
        w.as_ref().map(|w| Carried { origin: w.origin.clone(), text: w.text.clone() }).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Arc<WorldFile>>, D::Error> {
        let carried = Option::<Carried>::deserialize(d)?;
        carried
            .map(|c| WorldFile::parse(&c.text, &c.origin).map(Arc::new).map_err(serde::de::Error::custom))
            .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAB: &str = "\
arena_size = 64
home = [32, 32]

[[obstacles]]
centre = [40.0, 44.0]
radius = 3.0

[[attractors]]
position = [12.0, 50.0]
mass = 5.0

[[robots]]
start = [33.0, 32.0]

[[robots]]
start = [31.0, 32.0]
heading = [-1.0, 0.0]
";

    /// 16,000 entries of each kind (the file fuzzer's 4.5 s): each refused
    /// by its count, naming the first entry too many, in linear time; and
    /// 16,000 entries' lines and columns found in linear time.
    #[test]
    fn many_entries_are_refused_by_their_count_in_linear_time() {
        let head = "arena_size = 64\nhome = [32, 32]\n";
        let one = [
            ("robots", "[[robots]]\nstart = [33.0, 32.0]\n", MAX_ROBOTS),
            ("obstacles", "[[obstacles]]\ncentre = [4.0, 4.0]\nradius = 1.0\n", MAX_OBSTACLES),
            ("attractors", "[[attractors]]\nposition = [12.0, 50.0]\nmass = 5.0\n", MAX_ATTRACTORS),
        ];
        for (what, entry, max) in one {
            let mut text = head.to_string() + &entry.repeat(16_000);
            if what != "robots" {
                text += one[0].1;
            }
            let started = std::time::Instant::now();
            let e = WorldFile::parse(&text, "w.toml").unwrap_err();
            let took = started.elapsed();
            let line = 3 + max * entry.lines().count();
            assert_eq!(e.to_string(), format!("w.toml:{line}:1: more than {max} {what}"));
            // Quadratic, as before: seconds; linear: milliseconds.
            assert!(took < std::time::Duration::from_secs(1), "{what}: {took:?}");
        }
        let text = "ab\n".repeat(16_000) + "é";
        let lines = file::Lines::new(&text);
        for k in 0..16_000 {
            assert_eq!(lines.at(&text, 3 * k + 1..3 * k + 2), At { line: k + 1, column: 2 });
        }
        for at in [0, 1, 2, 3, 4, 47_999, 48_000, text.len(), text.len() + 5] {
            assert_eq!(lines.at(&text, at..at), At::of(&text, at..at), "byte {at}");
        }
    }

    #[test]
    fn a_file_too_large_is_refused_before_it_is_read() {
        let dir = std::env::temp_dir().join(format!("fleet-world-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.toml");
        let f = std::fs::File::create(&big).unwrap();
        f.set_len(file::MAX_FILE_BYTES + 1).unwrap();
        let e = WorldFile::from_file(&big).unwrap_err().to_string();
        assert!(
            e.contains(&format!("holds {} bytes, more than the {}", file::MAX_FILE_BYTES + 1, file::MAX_FILE_BYTES)),
            "{e}"
        );
        let e = WorldFile::from_file(&dir).unwrap_err().to_string();
        assert!(e.ends_with("the world file is not a regular file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn refused(text: &str, task: Task) -> String {
        let e = match WorldFile::parse(text, "w.toml") {
            Ok(w) => w.check(&Params::builtin(), task).unwrap_err(),
            Err(e) => e,
        };
        e.to_string()
    }

    #[test]
    fn a_good_file_reads_and_checks() {
        let w = WorldFile::parse(LAB, "w.toml").unwrap();
        w.check(&Params::builtin(), Task::Forage).unwrap();
        assert_eq!(w.obstacles[0].centre, [40.0, 44.0]);
        assert_eq!(w.attractors[0].mass, 5.0);
        assert_eq!(w.starts[1].heading, Some([-1.0, 0.0]));
        assert_eq!(w.starts[0].heading, None);
        assert_eq!(w.graze_target, None);
    }

    #[test]
    fn bad_files_are_refused_naming_line_column_and_value() {
        let cases: &[(&str, &str, &str)] = &[
            (
                "centre = [40.0, 44.0]",
                "centre = [62.0, 44.0]",
                "w.toml:5:10: obstacle 0 (centre [62, 44], radius 3) leaves the 64 ft arena",
            ),
            (
                "centre = [40.0, 44.0]",
                "centre = [34.0, 33.0]",
                "w.toml:5:10: obstacle 0 (centre [34, 33], radius 3) overlaps the home base",
            ),
            (
                "start = [33.0, 32.0]",
                "start = [41.0, 44.0]",
                "w.toml:13:9: robot 0 starts at [41, 44], inside obstacle 0",
            ),
            (
                "start = [33.0, 32.0]",
                "start = [65.0, 32.0]",
                "w.toml:13:9: robot 0 starts at [65, 32], outside the 64 ft arena",
            ),
            ("mass = 5.0", "mass = -1.0", "w.toml:10:8: attractor 0's mass -1 must be positive"),
            ("mass = 5.0", "mass = 0", "w.toml:10:8: attractor 0's mass 0 must be positive"),
            ("radius = 3.0", "radius = nan", "w.toml:6:10: obstacle 0's radius NaN is not a finite number"),
            (
                "position = [12.0, 50.0]",
                "position = [12.0, inf]",
                "w.toml:9:12: attractor 0's position [12, inf] is not a finite point",
            ),
            ("mass = 5.0", "mass = 5.0\ncolour = \"red\"", "w.toml:11:1: unknown field `colour`"),
            (
                "heading = [-1.0, 0.0]",
                "heading = [-2.0, 0.0]",
                "w.toml:17:11: robot 1's heading [-2, 0] must be a unit vector",
            ),
            ("home = [32, 32]", "home = [32]", "w.toml:2:8: home must be a point [x, y] of two numbers"),
            (
                "position = [12.0, 50.0]",
                "position = [41.0, 44.0]",
                "w.toml:9:12: attractor 0 at [41, 44] lies inside obstacle 0",
            ),
        ];
        for (from, to, want) in cases {
            let text = LAB.replacen(from, to, 1);
            assert_ne!(text, LAB, "{from}");
            let got = refused(&text, Task::Forage);
            assert!(got.starts_with(want), "{to}:\n got  {got}\n want {want}");
        }
        let e = refused(&LAB.replace("arena_size = 64\n", ""), Task::Forage);
        assert!(e.contains("missing field `arena_size`"), "{e}");
        let no_attractors = LAB.replace("[[attractors]]\nposition = [12.0, 50.0]\nmass = 5.0\n", "");
        assert!(refused(&no_attractors, Task::Consume).contains("consume needs 1-7 attractors"));
        WorldFile::parse(&no_attractors, "w.toml").unwrap().check(&Params::builtin(), Task::Graze).unwrap();
        let e = refused(&LAB.replace("arena_size = 64", "arena_size = 100"), Task::Graze);
        assert!(e.starts_with("w.toml:1:14: arena_size 100 ft needs a graze grid of 200 cells"), "{e}");
    }

    #[test]
    fn written_scenes_read_back_exactly() {
        let scene = Scene {
            comment: "test".into(),
            arena_size: 64.0,
            home: [32.0, 32.0],
            home_radius: 2.0,
            obstacles: vec![([10.123457, 0.1 + 40.0], 1.7320508)],
            attractors: vec![([50.0, 1.0e-3 + 7.0], std::f32::consts::PI)],
            starts: vec![([32.707108, 32.707108], [std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2])],
            graze_target: Some(0.4071),
        };
        let w = WorldFile::parse(&WorldFile::text_of(&scene), "dump.toml").unwrap();
        w.check(&Params::builtin(), Task::Forage).unwrap();
        assert_eq!((w.obstacles[0].centre, w.obstacles[0].radius), scene.obstacles[0]);
        assert_eq!((w.attractors[0].position, w.attractors[0].mass), scene.attractors[0]);
        assert_eq!((w.starts[0].position, w.starts[0].heading.unwrap()), scene.starts[0]);
        assert_eq!((w.home_radius, w.graze_target), (Some(2.0), Some(0.4071)));
    }
}
