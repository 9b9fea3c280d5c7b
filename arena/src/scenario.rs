//! Scenario generation: the obstacles and attractors of one world
//! (model.md sections 1 and 7).
//!
//! A world depends only on the base seed, the run index, the work level, the
//! obstacle coverage and the mass variant: never on the robot count, the
//! communication level or the device profiles, so that every comparison of
//! the paper's tables is paired on the same worlds. Obstacles and attractors
//! come from two independent streams; attractor `k` is drawn `k`-th, so the
//! world of work level `j` holds the first `j` attractors of level 7, and the
//! low-mass variant has the same positions with masses drawn from the same
//! uniform numbers.

use fleet_core::config::{MassVariant, Task};
use fleet_core::params::Params;
use fleet_core::seed::{derive, stream};
use fleet_core::wire::{MAX_ATTRACTORS, MAX_OBSTACLES};
use fleet_core::world_file::{Scene, WorldFile};
use glam::Vec2;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::f32::consts::PI;

/// A circular obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub centre: Vec2,
    pub radius: f32,
}

/// An attractor as placed at the start of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttractorSpec {
    pub position: Vec2,
    pub mass: f32,
}

/// What a world is generated from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioSpec {
    pub seed: u64,
    pub run: u32,
    pub task: Task,
    /// Attractors (Forage, Consume) or graze level (Graze), 1-7.
    pub work: u32,
    /// Obstacle coverage as a fraction of the arena, `[0, 1)`.
    pub coverage: f32,
    pub mass: MassVariant,
}

/// One generated world.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub spec: ScenarioSpec,
    pub obstacles: Vec<Obstacle>,
    /// Empty for Graze.
    pub attractors: Vec<AttractorSpec>,
    /// Coverage reached: at least the one asked, by less than the last
    /// obstacle's share.
    pub coverage: f32,
    /// Graze: share of the grazable cells to graze (0 for the other tasks).
    pub graze_target: f32,
}

/// Why a world could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error(
        "obstacle coverage {pct} % cannot be reached: placement stopped at {reached:.1} % after {tries} consecutive rejected obstacles (non-overlapping radius {rmin}-{rmax} ft obstacles in a 64 ft arena reach about 50 %)",
        pct = .coverage * 100.0,
        reached = .reached * 100.0
    )]
    CoverageUnreachable { coverage: f32, reached: f32, tries: u32, rmin: f32, rmax: f32 },
    #[error("obstacle coverage {pct} % needs more than {max} obstacles, the most a perception slice can carry", pct = .coverage * 100.0, max = MAX_OBSTACLES)]
    TooManyObstacles { coverage: f32 },
    #[error("attractor {index} cannot be placed in free space after {tries} tries (obstacle coverage {pct:.1} %)", pct = .coverage * 100.0)]
    NoFreeSpace { index: u32, tries: u32, coverage: f32 },
    #[error("work level {0} asks for more than {MAX_ATTRACTORS} attractors")]
    TooManyAttractors(u32),
}

impl Scenario {
    /// A hash of the world's obstacles and attractors (positions, radii,
    /// masses, bit for bit): equal for equal worlds.
    pub fn digest(&self) -> u64 {
        let mut d = crate::digest::Digest::new();
        for o in &self.obstacles {
            d.word(((o.centre.x.to_bits() as u64) << 32) | o.centre.y.to_bits() as u64);
            d.word(o.radius.to_bits() as u64);
        }
        d.word(u64::MAX);
        for a in &self.attractors {
            d.word(((a.position.x.to_bits() as u64) << 32) | a.position.y.to_bits() as u64);
            d.word(a.mass.to_bits() as u64);
        }
        d.value()
    }

    /// Generate the world of `spec`. Fails, never hangs, when the obstacles
    /// or attractors cannot be placed.
    pub fn generate(spec: ScenarioSpec, params: &Params) -> Result<Scenario, ScenarioError> {
        let w = &params.world;
        let obstacles = place_obstacles(&spec, params)?;
        let coverage =
            obstacles.iter().map(|o| PI * o.radius * o.radius).sum::<f32>() / (w.arena_size.value * w.arena_size.value);
        let (attractors, graze_target) = match spec.task {
            Task::Graze => (Vec::new(), w.graze_coverage_per_level.value * spec.work as f32),
            Task::Forage | Task::Consume => (place_attractors(&spec, params, &obstacles, coverage)?, 0.0),
        };
        Ok(Scenario { spec, obstacles, attractors, coverage, graze_target })
    }
}

impl Scenario {
    /// The scene of a checked world file (see `WorldFile::check`), as a
    /// scenario of `spec` (whose task it takes: Graze has no attractors, and
    /// its target is the file's or the work level's).
    pub fn from_world_file(w: &WorldFile, spec: ScenarioSpec, params: &Params) -> Scenario {
        let obstacles: Vec<Obstacle> =
            w.obstacles.iter().map(|o| Obstacle { centre: Vec2::from(o.centre), radius: o.radius }).collect();
        let (attractors, graze_target) = match spec.task {
            Task::Graze => {
                (Vec::new(), w.graze_target.unwrap_or(params.world.graze_coverage_per_level.value * spec.work as f32))
            }
            Task::Forage | Task::Consume => (
                w.attractors.iter().map(|a| AttractorSpec { position: Vec2::from(a.position), mass: a.mass }).collect(),
                0.0,
            ),
        };
        Scenario { spec, obstacles, attractors, coverage: w.coverage_pct() / 100.0, graze_target }
    }

    /// This scene with the robots' starts (position, heading) as world-file
    /// text: the file gives the same world, bit for bit, and so the same run.
    pub fn world_file_text(&self, params: &Params, starts: &[(Vec2, Vec2)]) -> String {
        let s = &self.spec;
        let w = &params.world;
        WorldFile::text_of(&Scene {
            comment: format!(
                "The {} world of seed {}, run {}, work {}, {:.1} % obstacles, {} masses (fleet sim --dump-world).",
                s.task,
                s.seed,
                s.run,
                s.work,
                s.coverage * 100.0,
                s.mass
            ),
            arena_size: w.arena_size.value,
            home: w.home.value,
            home_radius: w.home_radius.value,
            obstacles: self.obstacles.iter().map(|o| (o.centre.into(), o.radius)).collect(),
            attractors: self.attractors.iter().map(|a| (a.position.into(), a.mass)).collect(),
            starts: starts.iter().map(|&(p, h)| (p.into(), h.into())).collect(),
            graze_target: (s.task == Task::Graze).then_some(self.graze_target),
        })
    }
}

fn place_obstacles(spec: &ScenarioSpec, params: &Params) -> Result<Vec<Obstacle>, ScenarioError> {
    let w = &params.world;
    let size = w.arena_size.value;
    let area = size * size;
    let home = Vec2::from(w.home.value);
    let (rmin, rmax) = (w.obstacle_radius_min.value, w.obstacle_radius_max.value);
    let wall = w.obstacle_wall_clearance.value;
    let home_keep = w.home_radius.value + w.obstacle_home_clearance.value;
    let tries = w.placement_tries.value;
    let mut rng = ChaCha8Rng::seed_from_u64(derive(&[spec.seed, spec.run as u64, stream::OBSTACLES]));
    let mut obstacles: Vec<Obstacle> = Vec::new();
    let mut covered = 0.0f32;
    let mut rejected = 0u32;
    while covered < spec.coverage * area {
        if rejected >= tries {
            return Err(ScenarioError::CoverageUnreachable {
                coverage: spec.coverage,
                reached: covered / area,
                tries,
                rmin,
                rmax,
            });
        }
        let radius = rmin + (rmax - rmin) * rng.random::<f32>();
        let lo = wall + radius;
        let hi = size - wall - radius;
        let centre = Vec2::new(lo + (hi - lo) * rng.random::<f32>(), lo + (hi - lo) * rng.random::<f32>());
        let clear_of_home = centre.distance(home) >= home_keep + radius;
        let clear_of_others = obstacles.iter().all(|o| o.centre.distance(centre) > o.radius + radius);
        if hi < lo || !clear_of_home || !clear_of_others {
            rejected += 1;
            continue;
        }
        if obstacles.len() == MAX_OBSTACLES {
            return Err(ScenarioError::TooManyObstacles { coverage: spec.coverage });
        }
        rejected = 0;
        covered += PI * radius * radius;
        obstacles.push(Obstacle { centre, radius });
    }
    Ok(obstacles)
}

fn place_attractors(
    spec: &ScenarioSpec,
    params: &Params,
    obstacles: &[Obstacle],
    coverage: f32,
) -> Result<Vec<AttractorSpec>, ScenarioError> {
    if spec.work as usize > MAX_ATTRACTORS {
        return Err(ScenarioError::TooManyAttractors(spec.work));
    }
    let w = &params.world;
    let size = w.arena_size.value;
    let home = Vec2::from(w.home.value);
    let keep = w.attractor_clearance.value;
    let [mlo, mhi] = match spec.mass {
        MassVariant::Baseline => w.attractor_mass_baseline.value,
        MassVariant::Low => w.attractor_mass_low.value,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(derive(&[spec.seed, spec.run as u64, stream::ATTRACTORS]));
    let mut out = Vec::with_capacity(spec.work as usize);
    for index in 0..spec.work {
        let mut placed = None;
        for _ in 0..w.placement_tries.value {
            let p = Vec2::new(
                keep + (size - 2.0 * keep) * rng.random::<f32>(),
                keep + (size - 2.0 * keep) * rng.random::<f32>(),
            );
            let free = obstacles.iter().all(|o| o.centre.distance(p) >= o.radius + keep);
            if free && p.distance(home) > w.home_radius.value {
                placed = Some(p);
                break;
            }
        }
        let Some(position) = placed else {
            return Err(ScenarioError::NoFreeSpace { index, tries: w.placement_tries.value, coverage });
        };
        // The mass's uniform draw is taken even though only the range differs
        // between variants, so both variants share positions.
        let u: f32 = rng.random();
        out.push(AttractorSpec { position, mass: mlo + (mhi - mlo) * u });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(seed: u64, run: u32, work: u32, coverage: f32) -> ScenarioSpec {
        ScenarioSpec { seed, run, task: Task::Forage, work, coverage, mass: MassVariant::Baseline }
    }

    #[test]
    fn invariants_hold_over_many_seeds() {
        let p = Params::builtin();
        let w = &p.world;
        let home = Vec2::from(w.home.value);
        let max_area = PI * w.obstacle_radius_max.value.powi(2) / 4096.0;
        for seed in 0..200u64 {
            for coverage in [0.05, 0.15, 0.25] {
                let s = Scenario::generate(spec(seed, (seed % 7) as u32, 7, coverage), &p).unwrap();
                assert!(
                    s.coverage >= coverage && s.coverage < coverage + max_area,
                    "seed {seed}: {} for {coverage}",
                    s.coverage
                );
                for (i, a) in s.obstacles.iter().enumerate() {
                    assert!((w.obstacle_radius_min.value..=w.obstacle_radius_max.value).contains(&a.radius));
                    for b in &s.obstacles[i + 1..] {
                        assert!(a.centre.distance(b.centre) > a.radius + b.radius, "seed {seed}: overlap");
                    }
                    for c in [a.centre.x, a.centre.y] {
                        assert!(
                            c - a.radius >= 2.0 - 1e-4 && c + a.radius <= 62.0 + 1e-4,
                            "seed {seed}: too near a wall"
                        );
                    }
                    assert!(
                        a.centre.distance(home) - a.radius >= w.home_radius.value + 3.0 - 1e-4,
                        "seed {seed}: home clearance"
                    );
                }
                assert_eq!(s.attractors.len(), 7);
                for t in &s.attractors {
                    assert!(t.position.distance(home) > w.home_radius.value);
                    assert!(t.position.min_element() >= 1.0 && t.position.max_element() <= 63.0);
                    assert!(s.obstacles.iter().all(|o| o.centre.distance(t.position) >= o.radius + 1.0 - 1e-4));
                    assert!((2.0..=8.0).contains(&t.mass));
                }
            }
        }
    }

    #[test]
    fn worlds_depend_on_seed_and_run_only_and_nest_by_work() {
        let p = Params::builtin();
        let a = Scenario::generate(spec(3, 4, 7, 0.15), &p).unwrap();
        assert_eq!(a, Scenario::generate(spec(3, 4, 7, 0.15), &p).unwrap());
        let other_run = Scenario::generate(spec(3, 5, 7, 0.15), &p).unwrap();
        assert_ne!(a.obstacles, other_run.obstacles);
        let other_seed = Scenario::generate(spec(4, 4, 7, 0.15), &p).unwrap();
        assert_ne!(a.obstacles, other_seed.obstacles);
        let three = Scenario::generate(spec(3, 4, 3, 0.15), &p).unwrap();
        assert_eq!(three.obstacles, a.obstacles);
        assert_eq!(three.attractors[..], a.attractors[..3]);
        let low = Scenario::generate(ScenarioSpec { mass: MassVariant::Low, ..spec(3, 4, 7, 0.15) }, &p).unwrap();
        for (l, b) in low.attractors.iter().zip(&a.attractors) {
            assert_eq!(l.position, b.position);
            assert!((l.mass - (1.0 + (b.mass - 2.0) / 2.0)).abs() < 1e-5);
        }
        let graze = Scenario::generate(ScenarioSpec { task: Task::Graze, ..spec(3, 4, 7, 0.15) }, &p).unwrap();
        assert_eq!(graze.obstacles, a.obstacles);
        assert!(graze.attractors.is_empty());
        assert!((graze.graze_target - 0.95).abs() < 1e-3);
    }

    #[test]
    fn impossible_coverage_is_an_error_naming_it() {
        let p = Params::builtin();
        let e = Scenario::generate(spec(1, 0, 3, 0.9), &p).unwrap_err();
        assert!(
            matches!(e, ScenarioError::CoverageUnreachable { .. } | ScenarioError::TooManyObstacles { .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("90 %"), "{e}");
    }

    #[test]
    fn zero_coverage_has_no_obstacles() {
        let p = Params::builtin();
        let s = Scenario::generate(spec(1, 0, 1, 0.0), &p).unwrap();
        assert!(s.obstacles.is_empty());
        assert_eq!(s.coverage, 0.0);
    }
}
