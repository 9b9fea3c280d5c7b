//! fleet as a library: one run in-process ([`sim`]), a fleet of processes
//! ([`launch`], with programs of one's own as agents: [`agent_command`]), a grid of runs ([`sweep`]) and its report ([`report`]),
//! a recording's run again ([`replay`]), progress on stderr ([`progress`]),
//! the benchmarks ([`bench`]) and the command line ([`cli`], [`commands`]).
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

pub mod agent_command;
pub mod args;
pub mod bench;
pub mod cli;
pub mod commands;
pub mod launch;
pub mod output;
pub mod progress;
pub mod record;
pub mod replay;
pub mod report;
pub mod sim;
pub mod sweep;
pub mod trap;
