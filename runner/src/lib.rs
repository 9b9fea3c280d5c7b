//! The fleet's runners, below the command line and the benchmarks: one
//! run in-process ([`sim`]), a fleet of processes launched and supervised
//! ([`launch`], with programs of one's own as agents: [`agent_command`]),
//! progress on stderr ([`progress`]) and printing with its exit statuses
//! ([`output`]). The `fleet` crate (the command line, sweeps, reports,
//! replay) and `fleet-bench` (`fleet bench`) both build on it; the
//! launcher starts the process roles of the running executable, which the
//! `fleet` binary dispatches.

pub mod agent_command;
pub mod launch;
pub mod output;
pub mod progress;
pub mod sim;
