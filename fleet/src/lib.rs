//! The fleet CLI as a library: the in-process runner ([`sim`]), the command
//! line ([`cli`]) and the benchmarks ([`bench`]).
//!
//! ```
//! use fleet::sim::{Setup, Sim};
//! use fleet_core::config::{CommLevel, RunConfig, Task};
//! use fleet_core::params::Params;
//!
//! let config = RunConfig::new(Task::Forage, CommLevel::Goal, 3, 2, 7, 0);
//! let result = Sim::new(Setup::new(config, Params::builtin(), &[]).unwrap()).unwrap().run();
//! assert!(result.steps > 0);
//! ```

pub mod bench;
pub mod cli;
pub mod conclusions;
pub mod figures;
pub mod floor;
pub mod launch;
pub mod published;
pub mod record;
pub mod report;
pub mod sensitivity;
pub mod sim;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod trap;
pub mod uds;
