//! Ground truth of a fleet: the world of model.md, its generation and its step.
//!
//! This crate owns the scenario ([`scenario`]), the physics of motion
//! ([`geometry`]), the graze grid ([`grid`]), the world with its task rules
//! and perception slices ([`world`]) and the trajectory digest ([`digest`]);
//! and what both runners share of a run: its fault bookkeeping ([`faults`]),
//! the transport-free part of its step ([`step`]) and how it ends and is
//! reported ([`outcome`]). It owns no controller (that is `fleet-agent`) and no transport: the arena
//! process and the in-process runner both drive [`world::World`] directly.
//!
//! ```
//! use fleet_arena::scenario::{Scenario, ScenarioSpec};
//! use fleet_arena::world::World;
//! use fleet_core::config::{MassVariant, Task};
//! use fleet_core::params::Params;
//! use fleet_core::profile::DeviceProfile;
//! use fleet_core::wire::{Command, Perception};
//!
//! let params = Params::builtin();
//! let spec = ScenarioSpec { seed: 1, run: 0, task: Task::Forage, work: 3, coverage: 0.15, mass: MassVariant::Baseline };
//! let scenario = Scenario::generate(spec, &params).unwrap();
//! let mut world = World::new(&scenario, vec![DeviceProfile::baseline(&params); 2], &params).unwrap();
//! let mut slice = Box::new(Perception::EMPTY);
//! world.perceive(0, &mut slice);
//! assert_eq!(slice.step, 1);
//! world.step(&[Command::IDLE; 2]);
//! assert_eq!(world.step_count(), 1);
//! ```

pub mod depth;
pub mod digest;
pub mod faults;
pub mod geometry;
pub mod grid;
pub mod node;
pub mod outcome;
pub mod scenario;
pub mod step;
pub mod world;
