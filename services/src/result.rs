//! The result of a run: what `fleet sim` and `fleet run` print, and what the
//! arena process hands the launcher. Both transports fill it the same way
//! (`fleet_arena::report::run_result`), so their outputs compare key by key.

use serde::{Deserialize, Serialize};

/// The `event` of a [`FaultRecord`] for a robot back in the run; the others
/// are the names of `wire::FailReason`.
pub const REJOINED: &str = "rejoined";

/// One fault as it happened, in a result.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub robot: usize,
    /// The step from which it holds.
    pub step: u32,
    /// `killed`, `died`, `hung`, `never_started` or `rejoined`.
    pub event: String,
}

/// The result of one run, as `fleet sim --json` prints it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub task: String,
    pub comm: String,
    pub robots: usize,
    pub work: u32,
    pub seed: u64,
    pub run: u32,
    pub steps: u32,
    pub completed: bool,
    pub timed_out: bool,
    /// The trajectory digest as 16 hex digits.
    pub digest: String,
    /// A hash of the world (obstacles, attractors) as 16 hex digits: runs on
    /// the same world share it, whatever their robots or communication.
    pub world: String,
    pub profiles: Vec<String>,
    pub obstacle_coverage_pct: f32,
    pub obstacles: usize,
    pub mass: String,
    pub drop_rate: f32,
    pub comm_range: f32,
    pub comm_delay: u32,
    pub max_steps: u32,
    /// Forage, Consume: attractors in the world.
    pub attractors: usize,
    /// Forage: delivered; Consume: consumed.
    pub attractors_removed: u32,
    /// Graze: coverage reached and asked for (fractions of grazable cells).
    pub graze_coverage: f32,
    pub graze_target: f32,
    /// Kills, deaths and rejoins, in step order.
    pub faults: Vec<FaultRecord>,
}

impl RunResult {
    /// The human summary `fleet sim` prints.
    pub fn summary(&self) -> String {
        let outcome = if self.completed {
            format!("completed in {} steps", self.steps)
        } else if self.timed_out {
            format!("timed out after {} steps", self.steps)
        } else {
            format!("stopped after {} steps", self.steps)
        };
        let achieved = match self.task.as_str() {
            "graze" => format!(
                "{:.1} % of the grazable cells grazed (target {:.1} %)",
                self.graze_coverage * 100.0,
                self.graze_target * 100.0
            ),
            "forage" => format!("{}/{} attractors delivered", self.attractors_removed, self.attractors),
            _ => format!("{}/{} attractors consumed", self.attractors_removed, self.attractors),
        };
        let mut profiles = self.profiles.clone();
        profiles.dedup();
        let faults: String = self
            .faults
            .iter()
            .map(|f| format!("\nrobot {} {} at step {}", f.robot, f.event.replace('_', " "), f.step))
            .collect();
        format!(
            "{} with comm {}: {} robots ({}), work {}, seed {}, run {}, {} obstacles ({:.1} %)\n{}: {}{}\ndigest {}",
            self.task,
            self.comm,
            self.robots,
            profiles.join(","),
            self.work,
            self.seed,
            self.run,
            self.obstacles,
            self.obstacle_coverage_pct,
            outcome,
            achieved,
            faults,
            self.digest
        )
    }
}
