//! The configuration of one run, validated once so that the world's `step`
//! and the controller's `tick` cannot fail.

use crate::wire::{MAX_COMM_DELAY, MAX_ROBOTS};
use std::fmt;
use std::str::FromStr;

/// The three tasks of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Task {
    Forage,
    Consume,
    Graze,
}

/// The three communication levels of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum CommLevel {
    None,
    State,
    Goal,
}

/// Which attractor-mass range a world draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MassVariant {
    /// Uniform in `[2, 8]`.
    Baseline,
    /// Uniform in `[1, 4]` (the paper's low-mass Consume variant).
    Low,
}

macro_rules! named_enum {
    ($ty:ident, $what:literal, $($variant:ident => $name:literal),+) => {
        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];
            pub fn name(self) -> &'static str {
                match self { $($ty::$variant => $name),+ }
            }
        }
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
        impl FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                $ty::ALL.iter().copied().find(|v| v.name() == s).ok_or_else(|| {
                    let names: Vec<&str> = $ty::ALL.iter().map(|v| v.name()).collect();
                    format!("unknown {} '{}' (expected one of: {})", $what, s, names.join(", "))
                })
            }
        }
    };
}

named_enum!(Task, "task", Forage => "forage", Consume => "consume", Graze => "graze");
named_enum!(CommLevel, "communication level", None => "none", State => "state", Goal => "goal");
named_enum!(MassVariant, "mass variant", Baseline => "baseline", Low => "low");

/// Degradation of the radio (model.md section 5): defaults hear everything.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    #[error("{given} device profiles given for {robots} robots: give one for all, or one per robot")]
    ProfileCount { given: usize, robots: usize },
}

/// Everything that determines a run. The world depends only on `seed`,
/// `run`, `work`, `obstacle_coverage`, `mass` (and the parameter set); never
/// on `robots`, `comm` or the profiles.
#[derive(Clone, Debug, PartialEq)]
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
    pub max_steps: u32,
}

impl RunConfig {
    /// A run with the paper's baseline for everything not given.
    pub fn new(task: Task, comm: CommLevel, robots: usize, work: u32, seed: u64, run: u32) -> RunConfig {
        RunConfig {
            task,
            comm,
            robots,
            work,
            seed,
            run,
            obstacle_coverage_pct: 15.0,
            mass: MassVariant::Baseline,
            degradation: Degradation::default(),
            max_steps: 8000,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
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
        self.degradation.validate()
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
        let ok = RunConfig::new(Task::Forage, CommLevel::None, 3, 3, 1, 0);
        assert!(ok.validate().is_ok());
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
}
