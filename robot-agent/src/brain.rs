//! The controller a run's robots use: the built-in one, or the behaviour
//! file of the run's configuration (`--behaviour`).

use crate::control::{Control, Output};
use crate::controller::Controller;
use crate::fsa::Fsa;
use fleet_core::config::Setup;
use fleet_core::seed::robot_noise;
use fleet_core::wire::{Perception, RadioMsg};

/// The built-in controller or the behaviour file's interpreter.
#[derive(Debug)]
pub enum Brain {
    Builtin(Controller),
    Behaviour(Fsa),
}

impl Brain {
    /// Robot `robot`'s controller in the run `setup` describes, in its
    /// `incarnation` (0 first, then 1, 2, ... for restarts: each draws a
    /// fresh noise stream).
    pub fn for_robot(setup: &Setup, robot: usize, incarnation: u32) -> Brain {
        let c = &setup.config;
        let noise = robot_noise(c.seed, c.run, robot as u32, incarnation);
        let (profile, params) = (&setup.profiles[robot], &setup.params);
        match &c.behaviour {
            None => Brain::Builtin(Controller::with_noise_seed(robot as u32, c.task, c.comm, noise, profile, params)),
            Some(b) => Brain::Behaviour(Fsa::new(robot as u32, b, c.comm, noise, profile, params)),
        }
    }
}

impl Control for Brain {
    #[inline]
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output {
        match self {
            Brain::Builtin(c) => c.tick(p, inbox),
            Brain::Behaviour(f) => f.tick(p, inbox),
        }
    }
}
