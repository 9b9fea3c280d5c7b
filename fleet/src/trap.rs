//! The trap test that chooses the busy noise gain
//! (`schema.noise_gain_busy`, docs/model.md "The busy noise gain").
//!
//! The paper gives the low-gain noise of acquire, deliver and graze one job,
//! "to deal with local minima", so the gain is the smallest multiple of
//! [`GAIN_STEP`] with which robots leave the classic local minimum of summed
//! fields, never a value read off the result tables.
//!
//! The scenes: a concave pocket of two touching obstacles lies across the
//! straight line from the robots to their goal, where the obstacles'
//! repulsion cancels the goal's pull. Two teams face it:
//!
//! - [`Team::Lone`]: one robot acquiring an attractor behind the pocket; its
//!   goal is reached when it attaches;
//! - [`Team::Carriers`]: three robots carrying one attractor home (Forage
//!   deliver), whose noise averages out in the body's mean velocity; reached
//!   when the attractor is delivered.
//!
//! Each once with the pocket centred on the line (symmetric) and once offset
//! by 1 ft across it. The criterion ([`passes`]): in at least [`PASS`] of
//! [`SEEDS`] noise seeds, every scene's goal is reached within [`WITHIN`]
//! steps. `cargo run --release --example trap_scan` prints the successes
//! over obstacle radii and gains.

use crate::sim::{Setup, Sim};
use anyhow::Result;
use fleet_arena::scenario::{AttractorSpec, Obstacle, Scenario, ScenarioSpec};
use fleet_core::config::{CommLevel, MassVariant, RunConfig, Task};
use fleet_core::params::Params;
use glam::Vec2;

/// Noise seeds per scene: scenario indexes `0..SEEDS` of base seed 1, which
/// give every robot its own noise stream.
pub const SEEDS: u32 = 100;
/// Seeds of [`SEEDS`] in which every scene must reach its goal.
pub const PASS: u32 = 95;
/// Steps within which the goal must be reached.
pub const WITHIN: u32 = 300;
/// The gain is a multiple of this.
pub const GAIN_STEP: f32 = 0.05;

/// The obstacles' radius: the smallest radius of the paper's 1-4 ft, in
/// 0.25 ft steps, at which all four scenes hold their team without noise
/// (below it the offset pocket lets robots slide off it; above it the
/// symmetric scenes let a robot slip exactly through the touching point
/// along the line). A property of the scene, not of any gain.
pub const RADIUS: f32 = 2.0;
/// The line the teams start on and head along, through home base (32, 32).
const LINE_Y: f32 = 32.0;
/// Where the pocket's touching point lies (when not offset).
const POCKET_X: f32 = 22.0;
/// Where the teams start: 10 ft before the pocket.
const START_X: f32 = 12.0;
/// The lone robot's attractor: behind the pocket, within the 20 ft attractor
/// range of its start, so that it acquires it from the first step.
const TARGET_X: f32 = 28.0;
/// The lone robot's attractor mass: the baseline range's mean (it is not
/// carried in the scene).
const TARGET_MASS: f32 = 5.0;
/// The carried attractor's mass: the lightest of the low-mass variant's
/// range, so that three carriers move at 0.6 of full speed and the trip
/// home is short against [`WITHIN`].
const CARRIED_MASS: f32 = 1.0;

/// Who faces the pocket.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Team {
    /// One robot acquiring an attractor behind the pocket.
    Lone,
    /// Three robots carrying one attractor home.
    Carriers,
}

/// One trap scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    pub team: Team,
    /// The pocket's offset across the line, ft.
    pub offset: f32,
}

/// The four scenes of the criterion.
pub const SCENES: [Scene; 4] = [
    Scene { team: Team::Lone, offset: 0.0 },
    Scene { team: Team::Lone, offset: 1.0 },
    Scene { team: Team::Carriers, offset: 0.0 },
    Scene { team: Team::Carriers, offset: 1.0 },
];

impl Scene {
    /// The scene's world (the pocket of two obstacles of `radius`, none if
    /// `radius` is `None`, and the attractor) and its team's starts.
    pub fn world(self, radius: Option<f32>) -> (Scenario, Vec<Vec2>) {
        let touching = Vec2::new(POCKET_X, LINE_Y + self.offset);
        let obstacles = radius.map_or_else(Vec::new, |r| {
            [r, -r].iter().map(|&dy| Obstacle { centre: touching + Vec2::new(0.0, dy), radius: r }).collect()
        });
        let (attractor, robots) = match self.team {
            Team::Lone => (AttractorSpec { position: Vec2::new(TARGET_X, LINE_Y), mass: TARGET_MASS }, 1),
            Team::Carriers => (AttractorSpec { position: Vec2::new(START_X, LINE_Y), mass: CARRIED_MASS }, 3),
        };
        let spec =
            ScenarioSpec { seed: 1, run: 0, task: Task::Forage, work: 1, coverage: 0.0, mass: MassVariant::Baseline };
        let scenario = Scenario { spec, obstacles, attractors: vec![attractor], coverage: 0.0, graze_target: 0.0 };
        (scenario, vec![Vec2::new(START_X, LINE_Y); robots])
    }

    /// Does the team reach its goal within [`WITHIN`] steps with the noise
    /// of scenario index `run`?
    pub fn reaches(self, radius: Option<f32>, run: u32, params: &Params) -> Result<bool> {
        let (scenario, starts) = self.world(radius);
        let config = RunConfig::new(params, Task::Forage, CommLevel::None, starts.len(), 1, 1, run);
        let mut sim = Sim::with_scene(Setup::new(config, params.clone(), &[])?, scenario, &starts)?;
        for _ in 0..WITHIN {
            sim.step();
            let reached = match self.team {
                Team::Lone => sim.world().robots()[0].attached == 0,
                Team::Carriers => sim.world().completed(),
            };
            if reached {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Seeds of [`SEEDS`] in which the team reaches its goal.
    pub fn successes(self, radius: Option<f32>, params: &Params) -> Result<u32> {
        let mut n = 0;
        for run in 0..SEEDS {
            n += u32::from(self.reaches(radius, run, params)?);
        }
        Ok(n)
    }
}

/// `params` with the busy noise gain set to `gain`.
pub fn with_busy_gain(params: &Params, gain: f32) -> Params {
    let mut p = params.clone();
    p.schema.noise_gain_busy.value = gain;
    p
}

/// Successes of every scene of [`SCENES`] (pocket radius `radius`), in order.
pub fn successes(radius: f32, params: &Params) -> Result<Vec<u32>> {
    SCENES.iter().map(|s| s.successes(Some(radius), params)).collect()
}

/// Does `params`'s busy gain meet the criterion on the [`RADIUS`] pocket?
pub fn passes(params: &Params) -> Result<bool> {
    Ok(successes(RADIUS, params)?.iter().all(|&n| n >= PASS))
}

/// The `k`-th multiple of [`GAIN_STEP`], rounded to 0.01 so that 0.15 is
/// 0.15 and not its `f32` neighbour.
pub fn multiple(k: u32) -> f32 {
    (k as f32 * GAIN_STEP * 100.0).round() / 100.0
}

/// The smallest multiple of [`GAIN_STEP`] up to `max` whose gain passes,
/// everything else as in `params`; `None` if none does.
pub fn smallest_passing_gain(params: &Params, max: f32) -> Result<Option<f32>> {
    for k in 1.. {
        let gain = multiple(k);
        if gain > max + 1e-6 {
            break;
        }
        if passes(&with_busy_gain(params, gain))? {
            return Ok(Some(gain));
        }
    }
    Ok(None)
}
