//! The result of a run: what `fleet sim` and `fleet run` print, and what the
//! arena process hands the launcher. Both transports fill it the same way
//! (`fleet_arena::outcome::run_result`), so their outputs compare key by key.

use crate::text::count;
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
    /// The step at which every robot had failed, none to come back (no
    /// `--restart`): the run ended there. Absent otherwise, so that other
    /// runs' JSON is what it was before the key existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub all_failed_at: Option<u32>,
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
            format!("completed in {}", count(self.steps as u64, "step"))
        } else if let Some(step) = self.all_failed_at {
            format!("every robot has failed at step {step}")
        } else if self.timed_out {
            format!("timed out after {}", count(self.steps as u64, "step"))
        } else {
            format!("stopped after {}", count(self.steps as u64, "step"))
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
            "{} with comm {}: {} ({}), work {}, seed {}, run {}, {} ({:.1} %)\n{}: {}{}\ndigest {}",
            self.task,
            self.comm,
            count(self.robots as u64, "robot"),
            profiles.join(","),
            self.work,
            self.seed,
            self.run,
            count(self.obstacles as u64, "obstacle"),
            self.obstacle_coverage_pct,
            outcome,
            achieved,
            faults,
            self.digest
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result() -> RunResult {
        RunResult {
            task: "forage".into(),
            comm: "none".into(),
            robots: 2,
            work: 1,
            seed: 1,
            run: 0,
            steps: 8000,
            completed: false,
            timed_out: true,
            all_failed_at: None,
            digest: "0123456789abcdef".into(),
            world: "fedcba9876543210".into(),
            profiles: vec!["baseline".into(); 2],
            obstacle_coverage_pct: 15.0,
            obstacles: 30,
            mass: "baseline".into(),
            drop_rate: 0.0,
            comm_range: 100.0,
            comm_delay: 0,
            max_steps: 8000,
            attractors: 1,
            attractors_removed: 0,
            graze_coverage: 0.0,
            graze_target: 0.0,
            faults: vec![
                FaultRecord { robot: 0, step: 10, event: "killed".into() },
                FaultRecord { robot: 1, step: 20, event: "killed".into() },
            ],
        }
    }

    #[test]
    fn a_run_whose_robots_all_failed_says_so_and_others_keep_their_json() {
        let timed_out = result();
        assert!(timed_out.summary().contains("\ntimed out after 8000 steps: 0/1 attractors delivered"));
        let json = serde_json::to_string(&timed_out).unwrap();
        assert!(!json.contains("all_failed_at"), "{json}");
        assert_eq!(serde_json::from_str::<RunResult>(&json).unwrap(), timed_out);

        let lost = RunResult { steps: 20, timed_out: false, all_failed_at: Some(20), ..result() };
        let text = lost.summary();
        assert!(
            text.contains("\nevery robot has failed at step 20: 0/1 attractors delivered\nrobot 0 killed"),
            "{text}"
        );
        let json = serde_json::to_string(&lost).unwrap();
        assert!(json.contains(r#""timed_out":false,"all_failed_at":20,"digest""#), "{json}");
        assert_eq!(serde_json::from_str::<RunResult>(&json).unwrap(), lost);
    }
}
