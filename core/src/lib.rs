//! The contract every fleet process agrees on.
//!
//! This crate owns what crosses a process boundary or must be identical on
//! both sides of one: the fixed-size `#[repr(C)]` payloads of the hot path
//! ([`wire`]), the model parameter set with the source and reason of every
//! value ([`params`]), the device profiles ([`profile`]) and the validated
//! configuration of a run ([`config`]). It owns no behaviour: the world lives
//! in `fleet-arena`, the controller in `fleet-agent`.
//!
//! ```
//! use fleet_core::{params::Params, profile::DeviceProfile};
//! let params = Params::builtin();
//! let drv1 = DeviceProfile::load("drv1", &params).unwrap();
//! assert_eq!(drv1.attractor_range, 10.0);
//! assert_eq!(params.world.max_steps.value, 8000);
//! ```

pub mod alloc;
pub mod behaviour;
pub mod channels;
pub mod config;
pub mod fault;
pub mod file;
pub mod identity;
pub mod ipc;
pub mod isolation;
pub mod latency;
pub mod mapping;
pub mod num;
pub mod params;
pub mod process;
pub mod profile;
pub mod result;
pub mod seed;
pub mod task;
pub mod text;
pub mod wake;
pub mod wire;
pub mod world_file;
