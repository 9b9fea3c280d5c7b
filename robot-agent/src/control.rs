//! What a robot's controller is to its runner, and what both built-in
//! controllers (the paper's [`Controller`](crate::controller::Controller)
//! and the behaviour files' [`Fsa`](crate::fsa::Fsa)) emit the same way:
//! the [`Output`] of a tick with its [`Command`], the velocity cap, the
//! radio message of each communication level, and the robot's own values
//! ([`Device`]) with the repulsions they shape.

use crate::schemas::{avoid_perceived_obstacles, avoid_static_obstacle};
use fleet_core::config::CommLevel;
use fleet_core::params::{Params, SphereFrom};
use fleet_core::profile::{DeviceProfile, PerceptionKind};
use fleet_core::wire::{Command, Perception, RadioMsg, RobotState};
use glam::Vec2;

/// This step's output: the command for the arena, and the radio message
/// (none at communication level `none`, and none from a robot with no goal
/// at level `goal`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    pub command: Command,
    pub message: Option<RadioMsg>,
}

/// What every robot controller is to the node loop and the in-process
/// runner: one perceive-decide-act cycle per step. The built-in
/// [`Controller`](crate::controller::Controller) is one; a Rust agent of
/// one's own implements it and runs in the node loop of [`crate::node`].
pub trait Control {
    /// This step's command and radio message, from the robot's perception
    /// slice `p` and the messages it heard (`inbox`, those of the step
    /// before, already filtered by [`crate::radio`]).
    fn tick(&mut self, p: &Perception, inbox: &[RadioMsg]) -> Output;
}

/// A wander-state safety net: passes of the transition rules per tick, so
/// that chains like graze -> wander -> acquire -> graze settle in one step.
pub(crate) const MAX_TRANSITIONS: usize = 4;

impl Output {
    /// Robot `robot`'s answer to slice `p`: heading at `velocity`, reporting
    /// `state` and `target` (an attractor's id, or `NONE`), with `message`
    /// on the radio. The timestamps after the slice's own are the node's.
    pub(crate) fn new(
        p: &Perception,
        robot: u32,
        velocity: Vec2,
        state: RobotState,
        target: i32,
        message: Option<RadioMsg>,
    ) -> Output {
        let command = Command {
            t_published: p.t_published,
            t_received: 0,
            t_computed: 0,
            t_sent: 0,
            step: p.step,
            robot,
            velocity: velocity.into(),
            state: state as u8,
            radio: message.is_some() as u8,
            _pad: [0; 2],
            target,
        };
        Output { command, message }
    }
}

/// The summed schema vector `sum` capped at length 1, times the maximum
/// velocity.
pub(crate) fn capped(mut sum: Vec2, max_velocity: f32) -> Vec2 {
    if sum.length_squared() > 1.0 {
        sum = sum.normalize();
    }
    sum * max_velocity
}

/// Robot `robot`'s radio message at level `comm` from where slice `p` puts
/// it: nothing at `none`; its state bit (`busy`) at `state`; at `goal` the
/// goal it has (`goal`), or nothing without one.
pub(crate) fn broadcast(
    comm: CommLevel,
    p: &Perception,
    robot: u32,
    busy: impl FnOnce() -> u8,
    goal: impl FnOnce() -> Option<Vec2>,
) -> Option<RadioMsg> {
    let base = RadioMsg { step: p.step, sender: robot, position: p.position, ..RadioMsg::default() };
    match comm {
        CommLevel::None => None,
        CommLevel::State => Some(RadioMsg { busy: busy(), ..base }),
        CommLevel::Goal => Some(RadioMsg { busy: 1, has_goal: 1, goal: goal()?.into(), ..base }),
    }
}

/// The robot's own values, from its device profile and the parameter set.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Device {
    pub max_velocity: f32,
    pub clearance: f32,
    pub attractor_range: f32,
    pub sphere_from: SphereFrom,
    pub obstacle_margin: f32,
    /// The magnitude inside an obstacle (`schema.inside_magnitude`).
    pub inside: f32,
    pub graze_half_swath: f32,
    /// Side of an ungrazed area, in cells (`task.graze_area_cells`).
    pub graze_area: usize,
    /// Where a heard goal counts as reached (`task.goal_arrival_distance`).
    pub arrival: f32,
    /// Does it perceive obstacles by sonar returns?
    pub sonar: bool,
}

impl Device {
    pub(crate) fn new(profile: &DeviceProfile, params: &Params) -> Device {
        let t = &params.task;
        Device {
            max_velocity: profile.max_velocity,
            clearance: profile.clearance,
            attractor_range: profile.attractor_range,
            sphere_from: params.obstacle_sphere_from(),
            obstacle_margin: params.schema.obstacle_min_margin.value,
            inside: params.schema.inside_magnitude.value,
            graze_half_swath: t.graze_swath.value / 2.0,
            graze_area: t.graze_area_cells.value as usize,
            arrival: t.goal_arrival_distance.value,
            sonar: profile.perception == PerceptionKind::Sonar24,
        }
    }

    /// avoid-static-obstacle over the obstacles slice `p` shows a robot at
    /// `pos`, with sphere of influence `sphere` and gain `gain`.
    pub(crate) fn obstacle_repulsion(&self, p: &Perception, pos: Vec2, sphere: f32, gain: f32) -> Vec2 {
        let sphere = (sphere, self.obstacle_margin, self.sphere_from);
        avoid_perceived_obstacles(p, pos, self.sonar, self.clearance, sphere, gain, self.inside)
    }

    /// avoid-static-obstacle of another robot, seen at `other`, as a point.
    pub(crate) fn robot_repulsion(&self, pos: Vec2, other: [f32; 2], sphere: f32, gain: f32) -> Vec2 {
        avoid_static_obstacle(pos, other.into(), 0.0, sphere, gain, self.inside, 0.0)
    }
}
