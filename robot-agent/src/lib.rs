//! The reactive, schema-based controller of one robot.
//!
//! This crate owns the motor schemas ([`schemas`]), the task state machines
//! and communication levels ([`controller`]), the behaviour files'
//! interpreter ([`fsa`]), what every controller is and emits ([`control`]),
//! the choice between the two built-in ones ([`brain`]), the graze-window
//! queries ([`graze`]) and the communication model as a pure function
//! ([`radio`]). It owns no world and no transport: the robot-agent process
//! and the in-process runner both call [`control::Control::tick`] with a
//! perception slice and the messages heard.
//!
//! ```
//! use fleet_agent::controller::Controller;
//! use fleet_core::config::{CommLevel, Task};
//! use fleet_core::params::Params;
//! use fleet_core::profile::DeviceProfile;
//! use fleet_core::wire::{Perception, RobotState};
//!
//! let params = Params::builtin();
//! let profile = DeviceProfile::baseline(&params);
//! let mut c = Controller::new(0, Task::Forage, CommLevel::State, 1, 0, &profile, &params);
//! let mut slice = Box::new(Perception::EMPTY);
//! slice.step = 1;
//! slice.position = [33.0, 32.0];
//! let out = c.tick(&slice, &[]);
//! assert_eq!(out.command.state(), RobotState::Wander);
//! assert_eq!(out.message.unwrap().busy, 0);
//! ```

pub mod brain;
pub mod control;
pub mod controller;
pub mod depth;
pub mod fsa;
pub mod graze;
pub mod node;
pub mod radio;
pub mod schemas;
mod senses;
