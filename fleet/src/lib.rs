//! fleet as a library: one run in-process ([`sim`]), a fleet of processes
//! ([`launch`], with programs of one's own as agents: [`agent_command`]), a grid of runs ([`sweep`]) and its report ([`report`]),
//! a recording's run again ([`replay`]), progress on stderr ([`progress`])
//! and the command line ([`cli`], [`commands`]). The runners ([`sim`],
//! [`launch`], [`agent_command`], [`progress`], [`output`]) are
//! `fleet-runner`'s, re-exported here; the benchmarks are `fleet-bench`'s.
//!
//! ```
//! use fleet::sim::{Setup, Sim};
//! use fleet_core::config::{CommLevel, RunConfig, Task};
//! use fleet_core::params::Params;
//!
//! let params = Params::builtin();
//! let config = RunConfig::new(&params, Task::Forage, CommLevel::Goal, 3, 2, 7, 0);
//! let result = Sim::new(Setup::new(config, params, &[]).unwrap()).unwrap().run();
//! assert!(result.steps > 0);
//! ```

pub mod args;
pub mod cli;
pub mod commands;
pub mod record;
pub mod replay;
pub mod report;
pub mod sweep;
pub mod trap;

pub use fleet_runner::{agent_command, launch, output, progress, sim};
