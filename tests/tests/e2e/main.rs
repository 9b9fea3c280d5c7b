//! End-to-end tests of fleet: one test binary, one module per area.
//!
//! Tests that start processes go through [`harness`], which finds (or
//! builds) the `fleet` binary, runs it under a watchdog and kills it if the
//! watchdog fires.

mod agent_command;
mod alloc;
mod behaviour;
mod docs;
mod fleet_run;
mod harness;
mod isolation;
mod latency;
mod live;
mod payload;
mod progress;
mod python_agent;
mod radio;
mod recording;
mod replay;
mod sim_cli;
mod sim_core;
mod structure;
mod sweep;
mod trust;
mod viewer;
mod worlds;
