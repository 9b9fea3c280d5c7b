//! The recording's 3D scene in Foxglove's `SceneUpdate` shape (a subset of
//! its fields): the entities, their poses and colours, and what a step
//! draws.
//!
//! [`Scene`] turns world states into the three scene topics (see
//! [`super::TOPICS`]) and keeps what the next step needs: each robot's last
//! position (trail segments start there) and the free attractors as last
//! drawn. It encodes messages; writing them is [`super::writer`]'s business.

use crate::json::{self, json_object};
use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::wire::{RobotState, WorldState};
#[cfg(test)]
use serde::Serialize;

/// Steps a trail segment stays in the scene (Foxglove removes it after its
/// lifetime): long enough to see where a robot came from, short enough to
/// keep the scene readable.
pub const TRAIL_STEPS: u64 = 100;

/// Scene coordinates and sizes are drawn to a hundredth of a foot (the
/// exact values are in `/world`): shorter to write, to compress and to read.
fn r2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

/// A point in time (Foxglove's `Time`), also used by the `/events` log lines.
#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
pub(super) struct Time {
    sec: u64,
    nsec: u32,
}
json_object!(Time { sec, nsec });

impl Time {
    pub(super) fn ns(ns: u64) -> Time {
        Time { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Vec3 {
    x: f32,
    y: f32,
    z: f32,
}
json_object!(Vec3 { x, y, z });

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Quat {
    x: f32,
    y: f32,
    z: f32,
    w: f32,
}
json_object!(Quat { x, y, z, w });

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Pose {
    position: Vec3,
    orientation: Quat,
}
json_object!(Pose { position, orientation });

fn at(x: f32, y: f32, z: f32) -> Pose {
    Pose { position: Vec3 { x, y, z }, orientation: Quat { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } }
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Color {
    r: f32,
    g: f32,
    b: f32,
    a: f32,
}
json_object!(Color { r, g, b, a });

const fn rgb(r: f32, g: f32, b: f32) -> Color {
    Color { r, g, b, a: 1.0 }
}

/// The colour of a robot in each state, in the scene and in plots.
pub fn state_rgb(state: RobotState) -> [f32; 3] {
    match state {
        RobotState::Wander => [0.55, 0.55, 0.55],
        RobotState::Acquire => [0.95, 0.55, 0.1],
        RobotState::Follow | RobotState::SeekGoal => [0.9, 0.8, 0.1],
        RobotState::Deliver => [0.2, 0.45, 0.95],
        RobotState::Consume => [0.8, 0.2, 0.75],
        RobotState::Graze => [0.2, 0.7, 0.3],
        RobotState::Failed => [0.9, 0.1, 0.1],
    }
}

fn color(state: RobotState) -> Color {
    let [r, g, b] = state_rgb(state);
    rgb(r, g, b)
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Sphere {
    pose: Pose,
    size: Vec3,
    color: Color,
}
json_object!(Sphere { pose, size, color });

#[cfg_attr(test, derive(Serialize))]
struct Cylinder {
    pose: Pose,
    size: Vec3,
    bottom_scale: f32,
    top_scale: f32,
    color: Color,
}
json_object!(Cylinder { pose, size, bottom_scale, top_scale, color });

#[cfg_attr(test, derive(Serialize))]
struct Line<'a> {
    /// 0 line strip, 1 line loop, 2 line list.
    #[cfg_attr(test, serde(rename = "type"))]
    kind: u8,
    pose: Pose,
    thickness: f32,
    scale_invariant: bool,
    points: &'a [Vec3],
    color: Color,
    colors: &'a [Color],
    indices: [u32; 0],
}
json_object!(Line<'a> { kind as "type", pose, thickness, scale_invariant, points, color, colors, indices });

#[cfg_attr(test, derive(Serialize))]
struct Entity<'a> {
    timestamp: Time,
    frame_id: &'static str,
    id: &'a str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: [u8; 0],
    cubes: [u8; 0],
    spheres: &'a [Sphere],
    cylinders: &'a [Cylinder],
    lines: &'a [Line<'a>],
    triangles: [u8; 0],
    texts: [u8; 0],
    models: [u8; 0],
}
json_object!(Entity<'a> { timestamp, frame_id, id, lifetime, frame_locked, metadata, arrows, cubes, spheres, cylinders, lines, triangles, texts, models });

impl<'a> Entity<'a> {
    fn new(id: &'a str, ts: u64) -> Entity<'a> {
        Entity {
            timestamp: Time::ns(ts),
            frame_id: "arena",
            id,
            lifetime: Time::ns(0),
            frame_locked: false,
            metadata: [],
            arrows: [],
            cubes: [],
            spheres: &[],
            cylinders: &[],
            lines: &[],
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[cfg_attr(test, derive(Serialize))]
struct SceneUpdate<'a> {
    deletions: [u8; 0],
    entities: &'a [Entity<'a>],
}
json_object!(SceneUpdate<'a> { deletions, entities });

/// Encode into `o` the scene's fixed part (`/scene/static`): obstacles,
/// home base and the arena's border, entities that never change.
pub(super) fn encode_static(o: &mut Vec<u8>, setup: &Setup, scenario: &Scenario) {
    let cylinders: Vec<Cylinder> = scenario
        .obstacles
        .iter()
        .map(|o| Cylinder {
            pose: at(o.centre.x, o.centre.y, 0.5),
            size: Vec3 { x: 2.0 * o.radius, y: 2.0 * o.radius, z: 1.0 },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: rgb(0.25, 0.25, 0.3),
        })
        .collect();
    let [hx, hy] = setup.params.world.home.value;
    let r = setup.params.world.home_radius.value;
    let size = setup.params.world.arena_size.value;
    let home = [Cylinder {
        pose: at(hx, hy, 0.01),
        size: Vec3 { x: 2.0 * r, y: 2.0 * r, z: 0.02 },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Color { r: 0.2, g: 0.8, b: 0.9, a: 0.5 },
    }];
    let border: Vec<Vec3> = [[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]]
        .iter()
        .map(|p| Vec3 { x: p[0], y: p[1], z: 0.0 })
        .collect();
    let lines = [Line {
        kind: 1,
        pose: at(0.0, 0.0, 0.0),
        thickness: 0.1,
        scale_invariant: false,
        points: &border,
        color: rgb(1.0, 1.0, 1.0),
        colors: &[],
        indices: [],
    }];
    let entities = [
        Entity { cylinders: &cylinders, ..Entity::new("obstacles", 0) },
        Entity { cylinders: &home, ..Entity::new("home", 0) },
        Entity { lines: &lines, ..Entity::new("arena", 0) },
    ];
    json::encode(o, &SceneUpdate { deletions: [], entities: &entities });
}

/// The scene's changing part, step by step, with buffers reused from step
/// to step so that drawing a step does not allocate once they have grown.
pub(super) struct Scene {
    /// Each robot's position in the last world state (trail segments start there).
    last_positions: Vec<Option<[f32; 2]>>,
    /// The free attractors as last drawn.
    last_free: Vec<Sphere>,
    /// The last scene drew carried attractors.
    carried_shown: bool,
    spheres: Vec<Sphere>,
    /// Attractors lying free, and being carried or consumed.
    free: Vec<Sphere>,
    carried: Vec<Sphere>,
    points: Vec<Vec3>,
    colors: Vec<Color>,
    /// The id of the step's trail entity.
    id: String,
}

impl Scene {
    /// A scene of `robots` robots, none drawn yet.
    pub(super) fn new(robots: usize) -> Scene {
        Scene {
            last_positions: vec![None; robots],
            last_free: Vec::new(),
            carried_shown: false,
            spheres: Vec::new(),
            free: Vec::new(),
            carried: Vec::new(),
            points: Vec::new(),
            colors: Vec::new(),
            id: String::new(),
        }
    }

    /// Sort the attractors of `s` into those lying free and those being
    /// carried or consumed, and encode into `o` the free ones
    /// (`/scene/attractors`, at `ts` ns) if they changed since last drawn
    /// (always in step 0): returns whether it did. Attractors lying free
    /// change seldom and have a topic of their own; those being carried or
    /// consumed move or shrink every step and are drawn with the robots
    /// ([`Scene::robots`], called after this for the same step).
    pub(super) fn attractors(&mut self, o: &mut Vec<u8>, s: &WorldState, ts: u64) -> bool {
        self.free.clear();
        self.carried.clear();
        for a in s.attractors[..s.n_attractors as usize].iter().filter(|a| a.active == 1) {
            let d = r2(0.4 + 0.15 * a.mass);
            let (list, c) = match a.carriers {
                0 => (&mut self.free, rgb(1.0, 0.85, 0.0)),
                _ => (&mut self.carried, rgb(1.0, 0.55, 0.0)),
            };
            list.push(Sphere {
                pose: at(r2(a.position[0]), r2(a.position[1]), 0.3),
                size: Vec3 { x: d, y: d, z: d },
                color: c,
            });
        }
        if s.step == 0 || self.last_free != self.free {
            std::mem::swap(&mut self.last_free, &mut self.free);
            let entities = [Entity { spheres: &self.last_free, ..Entity::new("attractors", ts) }];
            json::encode(o, &SceneUpdate { deletions: [], entities: &entities });
            return true;
        }
        false
    }

    /// Encode into `o` the step's `/scene` (at `ts` ns): the robots of `s`
    /// coloured by state, the attractors being carried or consumed (as
    /// sorted by [`Scene::attractors`] for this step), and the step's trail
    /// segments, which fade after `trail_ns`.
    pub(super) fn robots(&mut self, o: &mut Vec<u8>, s: &WorldState, ts: u64, trail_ns: u64) {
        self.spheres.clear();
        self.points.clear();
        self.colors.clear();
        for (i, r) in s.robots[..s.n_robots as usize].iter().enumerate() {
            let state = if r.failed == 1 {
                RobotState::Failed
            } else {
                RobotState::from_u8(r.state).unwrap_or(RobotState::Wander)
            };
            self.spheres.push(Sphere {
                pose: at(r2(r.position[0]), r2(r.position[1]), 0.5),
                size: Vec3 { x: 1.0, y: 1.0, z: 1.0 },
                color: color(state),
            });
            if let Some(p) = self.last_positions[i]
                && p != r.position
            {
                self.points.push(Vec3 { x: r2(p[0]), y: r2(p[1]), z: 0.05 });
                self.points.push(Vec3 { x: r2(r.position[0]), y: r2(r.position[1]), z: 0.05 });
                self.colors.push(color(state));
                self.colors.push(color(state));
            }
            self.last_positions[i] = Some(r.position);
        }
        self.id.clear();
        use std::fmt::Write as _;
        let _ = write!(self.id, "trail-{}", s.step);
        let trail = [Line {
            kind: 2,
            pose: at(0.0, 0.0, 0.0),
            thickness: 0.15,
            scale_invariant: false,
            points: &self.points,
            color: rgb(0.55, 0.55, 0.55),
            colors: &self.colors,
            indices: [],
        }];
        let robots = Entity { spheres: &self.spheres, ..Entity::new("robots", ts) };
        // Written while any is carried, and once more, empty, to clear the last.
        let carried = (!self.carried.is_empty() || self.carried_shown)
            .then(|| Entity { spheres: &self.carried, ..Entity::new("carried", ts) });
        self.carried_shown = !self.carried.is_empty();
        let trail = (!self.points.is_empty()).then(|| Entity {
            lines: &trail,
            lifetime: Time::ns(trail_ns),
            ..Entity::new(&self.id, ts)
        });
        // At most three, in an array: no allocation per step.
        let mut entities = [robots, Entity::new("", 0), Entity::new("", 0)];
        let mut k = 1;
        for e in [carried, trail].into_iter().flatten() {
            entities[k] = e;
            k += 1;
        }
        json::encode(o, &SceneUpdate { deletions: [], entities: &entities[..k] });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::same;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_scene_message_is_written_as_serde_json_writes_it(
            f in proptest::array::uniform8(-100.0f32..100.0),
            k in any::<u32>(),
            flag in any::<bool>(),
        ) {
            let ts = Time::ns(k as u64 * 100_000_000 + 7);
            let pose = at(f[0], r2(f[1]), 0.5);
            let sphere = Sphere { pose, size: Vec3 { x: f[2], y: 1.0, z: 1.0 }, color: color(RobotState::Deliver) };
            let cylinder =
                Cylinder { pose, size: Vec3 { x: f[3], y: f[3], z: 1.0 }, bottom_scale: 1.0, top_scale: 0.5, color: rgb(f[4], 0.25, 0.3) };
            let points = [Vec3 { x: f[5], y: f[6], z: 0.05 }, Vec3 { x: r2(f[7]), y: 0.0, z: -0.0 }];
            let colors = [color(RobotState::Wander), Color { r: 0.2, g: 0.8, b: 0.9, a: 0.5 }];
            let lines = [Line {
                kind: 2,
                pose,
                thickness: 0.15,
                scale_invariant: flag,
                points: &points,
                color: rgb(1.0, 1.0, 1.0),
                colors: &colors,
                indices: [],
            }];
            let spheres = [sphere, sphere];
            let cylinders = [cylinder];
            let entities = [
                Entity { spheres: &spheres, cylinders: &cylinders, ..Entity::new("robots", k as u64) },
                Entity { lines: &lines, lifetime: ts, frame_locked: flag, ..Entity::new("trail-3", 0) },
            ];
            same(&SceneUpdate { deletions: [], entities: &entities });
        }
    }
}
