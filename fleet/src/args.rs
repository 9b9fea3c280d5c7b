//! The arguments that describe one run, shared by every subcommand that
//! runs one (`fleet sim`, `fleet run`), and their one translation into a
//! [`RunConfig`].

use anyhow::Result;
use clap::Args;
use fleet_core::behaviour::Behaviour;
use fleet_core::config::{CommLevel, DEFAULT_RESTART_DELAY, Degradation, Kill, MassVariant, RunConfig, Setup, Task};
use fleet_core::params::Params;
use fleet_core::world_file::WorldFile;
use std::path::PathBuf;
use std::sync::Arc;

/// What defines one run; shared by every subcommand that runs one.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Task: forage, consume or graze [default: the behaviour's, or forage].
    #[arg(long)]
    pub task: Option<Task>,
    /// Run the robots on this behaviour file (a finite state acceptor as
    /// data, docs/behaviours.md) in place of the built-in controller; the
    /// paper's tasks are behaviours/forage.toml, consume.toml, graze.toml.
    #[arg(long, value_name = "FILE")]
    pub behaviour: Option<PathBuf>,
    /// Communication level: none, state or goal.
    #[arg(long, default_value = "none")]
    pub comm: CommLevel,
    /// Number of robots [default: 3, or the world file's].
    #[arg(long, allow_negative_numbers = true)]
    pub robots: Option<usize>,
    /// Run in this hand-made world (a TOML world file, docs/worlds.md: the
    /// arena, home base, obstacles, attractors, every robot's start) in
    /// place of the generated one; its starts fix the team size. The lab
    /// scenes are in worlds/.
    #[arg(long, value_name = "FILE")]
    pub world: Option<PathBuf>,
    /// Work level 1-7: attractors (forage, consume) or graze level (13.57 % each).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    pub work: u32,
    /// Base seed of the run.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Scenario index: another index gives another world.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub run: u32,
    /// Device profile: a built-in name (baseline, drv1, mrv2, depth64) or a TOML file;
    /// one for all robots or a comma-separated list with one per robot.
    #[arg(long, value_delimiter = ',', default_value = "baseline")]
    pub profile: Vec<String>,
    /// Obstacle coverage in percent [default: the parameter set's, 15].
    #[arg(long, value_name = "PCT", allow_negative_numbers = true)]
    pub obstacles: Option<f32>,
    /// Attractor masses: baseline [2, 8] or low [1, 4].
    #[arg(long, default_value = "baseline")]
    pub mass: MassVariant,
    /// Probability that a message is dropped for one receiver, 0-1.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub drop_rate: f32,
    /// Receivers ignore senders farther than this, in feet.
    #[arg(long, value_name = "FT", default_value_t = 100.0, allow_negative_numbers = true)]
    pub comm_range: f32,
    /// Messages are read this many steps late (0: the next step).
    #[arg(long, value_name = "K", default_value_t = 0, allow_negative_numbers = true)]
    pub comm_delay: u32,
    /// Timeout in steps [default: the parameter set's, 8000].
    #[arg(long, allow_negative_numbers = true)]
    pub max_steps: Option<u32>,
    /// A parameter file (a full, edited copy of params/model.toml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Change one value of the parameter set (after --params), NAME as
    /// --print-params lists it: `--set schema.noise_gain_busy=0.05`;
    /// repeatable. The value is checked as the parameter file's would be.
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = fleet_core::params::parse_override)]
    pub set: Vec<(String, toml::Value)>,
    /// Cut the radio from this step on (drop rate 1.0).
    #[arg(long, value_name = "STEP")]
    pub radio_off_at: Option<u32>,
    /// Drop-rate changes during the run, e.g. `100:0.5,300:0.9`.
    #[arg(long, value_name = "STEP:RATE", value_delimiter = ',', value_parser = parse_schedule_entry)]
    pub drop_schedule: Vec<(u32, f32)>,
    /// Kill robot ROBOT's agent at the start of step STEP (0: during
    /// start-up); repeatable. In `fleet run` a real SIGKILL.
    #[arg(long, value_name = "ROBOT@STEP")]
    pub kill: Vec<Kill>,
    /// Kill K robots chosen from the seed, at STEP or at seeded steps in
    /// 1..=500.
    #[arg(long, value_name = "K[@STEP]", value_parser = parse_kill_random)]
    pub kill_random: Option<(usize, Option<u32>)>,
    /// Start killed agents again; they rejoin in wander after the restart delay.
    #[arg(long)]
    pub restart: bool,
    /// Steps from a kill to the restarted agent's rejoining.
    #[arg(long, value_name = "STEPS", default_value_t = DEFAULT_RESTART_DELAY)]
    pub restart_delay: u32,
}

fn parse_schedule_entry(s: &str) -> Result<(u32, f32), String> {
    let (step, rate) = s.split_once(':').ok_or_else(|| format!("'{s}' is not STEP:RATE (for example 100:0.5)"))?;
    let step = step.parse().map_err(|_| format!("'{step}' in '{s}' is not a step number"))?;
    let rate: f32 = rate.parse().map_err(|_| format!("'{rate}' in '{s}' is not a drop rate"))?;
    if !(0.0..=1.0).contains(&rate) {
        return Err(format!("drop rate {rate} in '{s}' is outside 0..=1"));
    }
    Ok((step, rate))
}

fn parse_kill_random(s: &str) -> Result<(usize, Option<u32>), String> {
    let (k, at) = match s.split_once('@') {
        Some((k, at)) => (k, Some(at.parse().map_err(|_| format!("'{at}' in '{s}' is not a step number"))?)),
        None => (s, None),
    };
    let k = k.parse().map_err(|_| format!("'{k}' in '{s}' is not a number of robots"))?;
    Ok((k, at))
}

impl RunArgs {
    /// The run these arguments describe, with the parameter set `params`
    /// for every value they leave to it: the one way from the command line
    /// to a [`RunConfig`].
    pub fn config(&self, params: &Params) -> Result<RunConfig> {
        let behaviour = match &self.behaviour {
            Some(path) => Some(Arc::new(Behaviour::from_file(path)?)),
            None => None,
        };
        let task = self.task.or(behaviour.as_ref().map(|b| b.task)).unwrap_or(Task::Forage);
        let world = match &self.world {
            Some(path) => Some(Arc::new(WorldFile::from_file(path)?)),
            None => None,
        };
        // A world file fixes the team size; --robots, if given, must match
        // it (RunConfig::validate says so). Its attractors are the work
        // level of Forage and Consume.
        let robots = self.robots.or(world.as_ref().map(|w| w.starts.len())).unwrap_or(3);
        let work = match &world {
            Some(w) if task != Task::Graze => w.attractors.len() as u32,
            _ => self.work,
        };
        let mut config = RunConfig::new(params, task, self.comm, robots, work, self.seed, self.run);
        config.behaviour = behaviour;
        if let Some(pct) = self.obstacles {
            config.obstacle_coverage_pct = pct;
        }
        if let Some(w) = &world {
            config.obstacle_coverage_pct = w.coverage_pct();
        }
        config.world = world;
        if let Some(steps) = self.max_steps {
            config.max_steps = steps;
        }
        config.mass = self.mass;
        config.degradation = Degradation { drop_rate: self.drop_rate, range: self.comm_range, delay: self.comm_delay };
        config.radio_schedule = self.drop_schedule.iter().copied().chain(self.radio_off_at.map(|s| (s, 1.0))).collect();
        config.faults.kills = self.kill.clone();
        config.faults.restart = self.restart;
        config.faults.restart_delay = self.restart_delay;
        config.set = self.set.iter().cloned().collect();
        if let Some((k, at)) = self.kill_random {
            config.kill_random(k, at)?;
        }
        Ok(config)
    }

    /// The run, set up: its configuration on the parameter set of
    /// `--params` (or the built-in one), `--set` applied, its profiles
    /// resolved, everything checked.
    pub fn setup(&self) -> Result<Setup> {
        let base = self.base_params()?;
        Ok(Setup::new(self.config(&base)?, base, &self.profile)?)
    }

    /// The parameter set the run starts from: `--params`, or the built-in.
    pub fn base_params(&self) -> Result<Params> {
        Ok(match &self.params {
            Some(path) => Params::from_file(path)?,
            None => Params::builtin(),
        })
    }

    /// The run's own parameter set: the base with `--set` applied.
    pub fn params(&self) -> Result<Params> {
        Ok(self.base_params()?.with_overrides(&self.set.iter().cloned().collect())?)
    }
}
