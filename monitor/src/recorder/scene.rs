//! The recording's 3D scene as the Foxglove SDK's own `foxglove.SceneUpdate`
//! (`foxglove::schemas`, protobuf, the SDK's published schema): the
//! entities, their poses and colours, and what a step draws.
//!
//! [`Scene`] turns world states into the scene topics (see
//! [`super::TOPICS`], and the trail's levels, [`super::trail`]) and keeps
//! what the next step needs: the trails so far and the free attractors as
//! last drawn. It encodes messages; writing them is [`super::writer`]'s
//! business.

use super::trail::Trails;
use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::wire::{RobotState, WorldState};
use foxglove::schemas::{
    Color, CylinderPrimitive, Duration, FrameTransform, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SpherePrimitive, Timestamp, Vector3, line_primitive,
};
use prost::Message as _;

/// The frame every entity is drawn in: the arena's, x and y in feet from
/// its corner.
pub const FRAME: &str = "arena";

/// Scene coordinates and sizes are drawn to a hundredth of a foot (the
/// exact values are in `/world`): shorter to compress. (A 64th, with fewer
/// significant bits in each double, recorded the README's run 3 % larger.)
pub(super) fn grid(v: f32) -> f64 {
    f64::from((v * 100.0).round() / 100.0)
}

/// A point in time (Foxglove's `Time`), also used by the `/events` log lines.
pub(super) fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn duration(ns: u64) -> Duration {
    Duration::new((ns / 1_000_000_000) as i32, (ns % 1_000_000_000) as u32)
}

pub(super) fn at(x: f64, y: f64, z: f64) -> Option<Pose> {
    Some(Pose { position: Some(Vector3 { x, y, z }), orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }) })
}

fn size(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

const fn rgb(r: f64, g: f64, b: f64) -> Color {
    rgba(r, g, b, 1.0)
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
    rgb(f64::from(r), f64::from(g), f64::from(b))
}

/// An entity `id` of the arena's frame at `ts` ns, with nothing in it yet.
fn entity(id: &str, ts: u64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(ts)),
        frame_id: FRAME.into(),
        id: id.into(),
        lifetime: Some(duration(0)),
        ..SceneEntity::default()
    }
}

/// Encode into `o` the `foxglove.SceneUpdate` of `entities` (no deletions),
/// as the SDK's type encodes it, without gathering them into one.
fn update<'a>(o: &mut Vec<u8>, entities: impl IntoIterator<Item = &'a SceneEntity>) {
    o.clear();
    for e in entities {
        // field 2 of SceneUpdate: `repeated SceneEntity entities`
        prost::encoding::message::encode(2, e, o);
    }
}

/// Encode into `o` the scene's fixed part (`/scene/static`): obstacles,
/// home base and the arena's border, entities that never change.
pub(super) fn encode_static(o: &mut Vec<u8>, setup: &Setup, scenario: &Scenario) {
    let cylinders = scenario
        .obstacles
        .iter()
        .map(|o| CylinderPrimitive {
            pose: at(f64::from(o.centre.x), f64::from(o.centre.y), 0.5),
            size: size(2.0 * f64::from(o.radius), 2.0 * f64::from(o.radius), 1.0),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(rgb(0.25, 0.25, 0.3)),
        })
        .collect();
    let [hx, hy] = setup.params.world.home.value.map(f64::from);
    let r = f64::from(setup.params.world.home_radius.value);
    let side = f64::from(setup.params.world.arena_size.value);
    let home = CylinderPrimitive {
        pose: at(hx, hy, 0.01),
        size: size(2.0 * r, 2.0 * r, 0.02),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(rgba(0.2, 0.8, 0.9, 0.5)),
    };
    let border = LinePrimitive {
        r#type: line_primitive::Type::LineLoop as i32,
        pose: at(0.0, 0.0, 0.0),
        thickness: 0.1,
        points: [[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]]
            .iter()
            .map(|p| Point3 { x: p[0], y: p[1], z: 0.0 })
            .collect(),
        color: Some(rgb(1.0, 1.0, 1.0)),
        ..LinePrimitive::default()
    };
    let entities = [
        SceneEntity { cylinders, ..entity("obstacles", 0) },
        SceneEntity { cylinders: vec![home], ..entity("home", 0) },
        SceneEntity { lines: vec![border], ..entity("arena", 0) },
    ];
    update(o, &entities);
}

/// The frame under the arena's: `home`, at the home base's centre.
pub const HOME_FRAME: &str = "home";

/// Encode into `o` the recording's one frame transform (`/tf`, the SDK's
/// `foxglove.FrameTransform`): the home base's frame in the arena's. It
/// makes `arena` a known frame, the root of the tree, which an app's 3D
/// panel displays with no setting (it picks the root with most frames); the
/// scene draws in `arena` itself.
pub(super) fn encode_frame(o: &mut Vec<u8>, setup: &Setup) {
    let [hx, hy] = setup.params.world.home.value.map(f64::from);
    let tf = FrameTransform {
        timestamp: Some(timestamp(0)),
        parent_frame_id: FRAME.into(),
        child_frame_id: HOME_FRAME.into(),
        translation: Some(Vector3 { x: hx, y: hy, z: 0.0 }),
        rotation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
    };
    o.clear();
    tf.encode(o).expect("a Vec grows");
}

/// The scene's changing part, step by step, in entities kept from step to
/// step so that drawing a step does not allocate once they have grown.
pub(super) struct Scene {
    /// The free attractors as last drawn (`/scene/attractors`).
    attractors: SceneEntity,
    /// Attractors lying free in this step.
    free: Vec<SpherePrimitive>,
    /// The robots (`/scene`), coloured by state.
    robots: SceneEntity,
    /// Attractors being carried or consumed (`/scene`).
    carried: SceneEntity,
    /// The last scene drew carried attractors.
    carried_shown: bool,
    /// The trails, in levels: level 0 in `/scene`, the others on topics of their own.
    trails: Trails,
}

impl Scene {
    /// A scene of `robots` robots whose trails have `trail_topics` levels
    /// above 0 ([`super::trail::topics_for`]), none drawn yet.
    pub(super) fn new(robots: usize, trail_topics: usize) -> Scene {
        Scene {
            attractors: entity("attractors", 0),
            free: Vec::new(),
            robots: entity("robots", 0),
            carried: entity("carried", 0),
            carried_shown: false,
            trails: Trails::new(robots, trail_topics),
        }
    }

    /// The trail's levels above 0 that the last [`Scene::robots`] changed,
    /// lowest first: each is written at that step, [`Scene::trail`].
    pub(super) fn trail_changed(&self) -> &[usize] {
        self.trails.changed()
    }

    /// Encode into `o` trail level `level`'s message (at `ts` ns): the
    /// `foxglove.SceneUpdate` of its entity `trail-LEVEL`.
    pub(super) fn trail(&mut self, o: &mut Vec<u8>, level: usize, ts: u64) {
        update(o, [self.trails.entity(level, ts)]);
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
        self.carried.spheres.clear();
        for a in s.attractors[..s.n_attractors as usize].iter().filter(|a| a.active == 1) {
            let d = grid(0.4 + 0.15 * a.mass);
            let (x, y) = (grid(a.position[0]), grid(a.position[1]));
            match a.carriers {
                0 => self.free.push(SpherePrimitive {
                    pose: at(x, y, 0.3),
                    size: size(d, d, d),
                    color: Some(rgb(1.0, 0.85, 0.0)),
                }),
                // A disc under its carriers (a heavy one is wider than a
                // robot): the robots on it stay in view from above.
                _ => self.carried.spheres.push(SpherePrimitive {
                    pose: at(x, y, 0.15),
                    size: size(d, d, 0.3),
                    color: Some(rgb(1.0, 0.55, 0.0)),
                }),
            }
        }
        if s.step == 0 || self.attractors.spheres != self.free {
            std::mem::swap(&mut self.attractors.spheres, &mut self.free);
            self.attractors.timestamp = Some(timestamp(ts));
            update(o, [&self.attractors]);
            return true;
        }
        false
    }

    /// Encode into `o` the step's `/scene` (at `ts` ns): the robots of `s`
    /// coloured by state, the attractors being carried or consumed (as
    /// sorted by [`Scene::attractors`] for this step), and the trail's level
    /// 0 (this step's segments, or none once they moved up); the levels
    /// above that this step changed are [`Scene::trail_changed`].
    pub(super) fn robots(&mut self, o: &mut Vec<u8>, s: &WorldState, ts: u64) {
        self.robots.spheres.clear();
        for r in &s.robots[..s.n_robots as usize] {
            let state = if r.failed == 1 {
                RobotState::Failed
            } else {
                RobotState::from_u8(r.state).unwrap_or(RobotState::Wander)
            };
            self.robots.spheres.push(SpherePrimitive {
                pose: at(grid(r.position[0]), grid(r.position[1]), 0.5),
                size: size(1.0, 1.0, 1.0),
                color: Some(color(state)),
            });
        }
        self.trails.step(s);
        let stamp = Some(timestamp(ts));
        self.robots.timestamp = stamp;
        self.carried.timestamp = stamp;
        // Carried attractors: written while any is carried, and once more, empty, to clear the last.
        let carried = !self.carried.spheres.is_empty() || self.carried_shown;
        self.carried_shown = !self.carried.spheres.is_empty();
        o.clear();
        prost::encoding::message::encode(2, &self.robots, o);
        if carried {
            prost::encoding::message::encode(2, &self.carried, o);
        }
        prost::encoding::message::encode(2, self.trails.entity(0, ts), o);
    }
}

#[cfg(test)]
mod tests {
    use super::super::trail::CHUNK_STEPS;
    use super::*;
    use foxglove::schemas::SceneUpdate;
    use prost::Message;

    #[test]
    fn a_step_reads_back_as_the_sdks_scene_update() {
        let mut s = Box::new(WorldState::EMPTY);
        s.n_robots = 2;
        s.robots[0].position = [1.0, 2.0];
        s.robots[1].position = [30.5, 40.25];
        s.n_attractors = 1;
        s.attractors[0].active = 1;
        s.attractors[0].position = [10.0, 12.0];
        s.attractors[0].mass = 1.0;
        let mut scene = Scene::new(2, 4);
        let mut o = Vec::new();
        assert!(scene.attractors(&mut o, &s, 0));
        let free = SceneUpdate::decode(&o[..]).unwrap();
        assert_eq!(free.entities.len(), 1);
        assert_eq!(free.entities[0].spheres.len(), 1);
        scene.robots(&mut o, &s, 0);
        let first = SceneUpdate::decode(&o[..]).unwrap();
        assert_eq!(first.entities.iter().map(|e| e.id.as_str()).collect::<Vec<_>>(), ["robots", "trail-0"]);
        assert!(first.entities[1].lines.is_empty(), "nothing moved yet");
        // Robot 1 delivers, turning every step (each step a vertex of its path).
        let at = |k: u32| [30.5 + 0.5 * k as f32, 40.25 + 0.5 * (k % 2) as f32];
        s.robots[1].state = RobotState::Deliver as u8;
        s.step = 1;
        s.robots[1].position = at(1);
        assert!(!scene.attractors(&mut o, &s, 100), "the free attractors did not change");
        scene.robots(&mut o, &s, 100);
        let next = SceneUpdate::decode(&o[..]).unwrap();
        let ids: Vec<&str> = next.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["robots", "trail-0"]);
        let tip = &next.entities[1].lines;
        assert_eq!(tip.len(), 1, "one line list: the robot that moved");
        assert_eq!(tip[0].points.iter().map(|p| p.x).collect::<Vec<_>>(), [30.5, 31.0], "its segment, to the robot");
        assert!(scene.trail_changed().is_empty(), "no chunk is done yet");
        assert_eq!(next.entities[0].spheres[1].pose.unwrap().position.unwrap().y, 40.75);
        // The chunk of the first CHUNK_STEPS states is done: it moves up to level 1.
        for k in 2..CHUNK_STEPS {
            s.step = k;
            s.robots[1].position = at(k);
            scene.attractors(&mut o, &s, 100 * u64::from(k));
            scene.robots(&mut o, &s, 100 * u64::from(k));
        }
        assert_eq!(scene.trail_changed(), [1]);
        let open = SceneUpdate::decode(&o[..]).unwrap();
        let tip = &open.entities[1].lines;
        let last = f64::from(at(CHUNK_STEPS - 1)[0]);
        assert_eq!(tip[0].points.iter().map(|p| p.x).collect::<Vec<_>>(), [last - 0.5, last], "only the last segment");
        scene.trail(&mut o, 1, 100 * u64::from(CHUNK_STEPS - 1));
        let level = SceneUpdate::decode(&o[..]).unwrap();
        let trail = &level.entities[0];
        assert_eq!((trail.id.as_str(), trail.frame_id.as_str()), ("trail-1", FRAME));
        assert_eq!(trail.lines.len(), 1, "one line list: the robot that moved");
        let points = &trail.lines[0].points;
        assert_eq!(points.len(), 2 * (CHUNK_STEPS as usize - 2), "every segment but the last, two points each");
        assert_eq!((points[0].x, points[1].x, points[1].y), (30.5, 31.0, 40.75));
        assert_eq!(trail.lifetime, Some(duration(0)), "kept until replaced");
    }

    #[test]
    fn the_frame_transform_reads_back_as_the_sdks() {
        let setup = Setup::new(
            fleet_core::config::RunConfig::new(
                &fleet_core::params::Params::builtin(),
                fleet_core::config::Task::Forage,
                fleet_core::config::CommLevel::None,
                1,
                1,
                1,
                0,
            ),
            fleet_core::params::Params::builtin(),
            &[],
        )
        .unwrap();
        let mut o = Vec::new();
        encode_frame(&mut o, &setup);
        let tf = FrameTransform::decode(&o[..]).unwrap();
        assert_eq!((tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()), (FRAME, HOME_FRAME));
        let [hx, hy] = setup.params.world.home.value;
        assert_eq!(tf.translation.map(|t| (t.x, t.y)), Some((f64::from(hx), f64::from(hy))));
    }
}
