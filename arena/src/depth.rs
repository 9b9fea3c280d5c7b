//! The depth camera of a profile with `depth_camera = true`: a 64 x 64
//! depth image of the world from a robot's pose, rendered by the arena
//! each step and published beside the robot's slice
//! ([`fleet_core::wire::DepthImage`]).
//!
//! The world is 2.5-D: the floor is the plane at height 0, and each
//! obstacle (a circle of radius `r`) is an upright cylinder `2 r` tall, a
//! rock as high as it is wide. The camera sits [`CAMERA_HEIGHT`] above the
//! robot's position, looks along its heading, and sees [`FIELD_OF_VIEW`]
//! across and [`VERTICAL_FIELD_OF_VIEW`] up and down, out to [`RANGE`].
//! Each column is a ray across the floor at its angle; each pixel of the
//! column a ray at its elevation, which meets the first of: the side of a
//! cylinder the column's ray enters (where the pixel's ray is between the
//! floor and the cylinder's top there), the top of a cylinder (a ray going
//! down over it), the floor. The pixel holds the distance along the floor
//! to that point, or 0 when it lies beyond the range (or the ray goes up
//! into nothing). Other robots are not drawn: the image is of the
//! obstacles and the floor.
//!
//! Plain `f32` arithmetic in a fixed order: the same world and pose give
//! the same bits, in the arena and in the socket benchmark alike. Nothing
//! is allocated.

use crate::geometry::Obstacles;
use crate::world::World;
use fleet_core::channels::{self, ChannelError, Ipc, Publisher};
use fleet_core::config::Setup;
use fleet_core::wire::{DEPTH_HEIGHT, DEPTH_WIDTH, DepthImage, MAX_OBSTACLES};
use glam::Vec2;
use iceoryx2::prelude::Node;

/// The camera's height above the floor, in feet.
pub const CAMERA_HEIGHT: f32 = 2.0;
/// Horizontal field of view, in radians (90 degrees).
pub const FIELD_OF_VIEW: f32 = std::f32::consts::FRAC_PI_2;
/// Vertical field of view, in radians (60 degrees).
pub const VERTICAL_FIELD_OF_VIEW: f32 = std::f32::consts::FRAC_PI_3;
/// The farthest the camera sees, in feet along the floor.
pub const RANGE: f32 = 30.0;

/// The height of an obstacle of radius `r`.
pub fn obstacle_height(r: f32) -> f32 {
    2.0 * r
}

/// The angle of column `c` off the heading, counter-clockwise (column 0
/// at the left edge).
fn column_angle(c: usize) -> f32 {
    FIELD_OF_VIEW / 2.0 - (c as f32 + 0.5) * FIELD_OF_VIEW / DEPTH_WIDTH as f32
}

/// The tangent of row `r`'s elevation (row 0 at the top).
fn row_slope(r: usize) -> f32 {
    (VERTICAL_FIELD_OF_VIEW / 2.0 - (r as f32 + 0.5) * VERTICAL_FIELD_OF_VIEW / DEPTH_HEIGHT as f32).tan()
}

/// Where the ray `p + t d` (`d` a unit vector) enters and leaves the
/// circle `(c, r)`, if it meets it ahead.
fn crossing(p: Vec2, d: Vec2, c: Vec2, r: f32) -> Option<(f32, f32)> {
    let m = p - c;
    let b = m.dot(d);
    let disc = b * b - (m.length_squared() - r * r);
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (enter, exit) = (-b - s, -b + s);
    (exit >= 0.0).then_some((enter.max(0.0), exit))
}

/// A cylinder a column's ray crosses: in at `enter`, out at `exit` (feet
/// along the floor), `height` tall.
#[derive(Clone, Copy)]
struct Crossed {
    enter: f32,
    exit: f32,
    height: f32,
}

/// What the pixel of slope `k` (tangent of its elevation) sees in a column
/// whose crossings, nearest first, are `hits`.
fn pixel(hits: &[Crossed], k: f32) -> f32 {
    for h in hits {
        // The side: the ray's height where it enters.
        let z = CAMERA_HEIGHT + k * h.enter;
        if (0.0..=h.height).contains(&z) {
            return h.enter;
        }
        // The top: a ray going down reaches the top's height inside.
        if k < 0.0 && z > h.height {
            let top = (h.height - CAMERA_HEIGHT) / k;
            if top <= h.exit {
                return top;
            }
        }
        if z < 0.0 {
            break; // the floor comes first
        }
    }
    if k < 0.0 { -CAMERA_HEIGHT / k } else { f32::INFINITY }
}

/// Render the image seen from `position` looking along `heading` (a unit
/// vector) among `obstacles` into `out`.
pub fn render(obstacles: &Obstacles, position: Vec2, heading: Vec2, out: &mut [[f32; DEPTH_WIDTH]; DEPTH_HEIGHT]) {
    // The obstacles within range: at most every one of the world.
    let mut near = [0u16; MAX_OBSTACLES];
    let mut n = 0;
    for k in 0..obstacles.len().min(MAX_OBSTACLES) {
        let reach = RANGE + obstacles.r[k];
        if (obstacles.centre(k) - position).length_squared() <= reach * reach {
            near[n] = k as u16;
            n += 1;
        }
    }
    let mut hits = [Crossed { enter: 0.0, exit: 0.0, height: 0.0 }; MAX_OBSTACLES];
    let slopes: [f32; DEPTH_HEIGHT] = std::array::from_fn(row_slope);
    for c in 0..DEPTH_WIDTH {
        let d = Vec2::from_angle(column_angle(c)).rotate(heading);
        let mut m = 0;
        for &k in &near[..n] {
            let k = k as usize;
            if let Some((enter, exit)) = crossing(position, d, obstacles.centre(k), obstacles.r[k]) {
                let hit = Crossed { enter, exit, height: obstacle_height(obstacles.r[k]) };
                // Insertion, nearest first.
                let mut j = m;
                while j > 0 && hits[j - 1].enter > enter {
                    hits[j] = hits[j - 1];
                    j -= 1;
                }
                hits[j] = hit;
                m += 1;
            }
        }
        for (r, row) in out.iter_mut().enumerate() {
            let depth = pixel(&hits[..m], slopes[r]);
            row[c] = if depth <= RANGE { depth } else { 0.0 };
        }
    }
}

/// Robot `i`'s image for the next step of `world`, with its checksum.
pub fn image(world: &World, i: usize, out: &mut DepthImage) {
    let me = &world.robots()[i];
    out.step = world.step_count() + 1;
    out.robot = i as u32;
    render(world.obstacles(), me.position, me.heading, &mut out.depth);
    out.checksum = DepthImage::checksum_of(&out.depth);
}

/// The arena's depth publishers: one per robot whose profile has a depth
/// camera.
pub struct DepthOut {
    out: Vec<Option<Publisher<DepthImage>>>,
}

impl DepthOut {
    /// Open `fleet/ID/depth/I` for every robot of `setup` with a camera.
    pub fn open(node: &Node<Ipc>, fleet: &str, setup: &Setup) -> Result<DepthOut, ChannelError> {
        let out = setup
            .profiles
            .iter()
            .enumerate()
            .map(|(i, p)| p.depth_camera.then(|| channels::publisher(&channels::depth(node, fleet, i)?)).transpose())
            .collect::<Result<_, _>>()?;
        Ok(DepthOut { out })
    }

    /// Render robot `i`'s image for the next step of `world` in place in a
    /// loaned sample and publish it (nothing without a camera).
    pub fn publish(&self, i: usize, world: &World) -> Result<(), ChannelError> {
        let Some(publisher) = &self.out[i] else { return Ok(()) };
        // SAFETY: DepthImage is plain numbers; all-zero bytes are a valid value.
        let mut sample = unsafe { channels::loan_zeroed(publisher) }?;
        image(world, i, sample.payload_mut());
        sample.send().map_err(channels::failed("publish a depth image"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rendered(circles: &[(Vec2, f32)], heading: Vec2) -> Box<DepthImage> {
        let o = Obstacles::new(circles.iter().copied());
        let mut img = Box::new(DepthImage::EMPTY);
        render(&o, Vec2::ZERO, heading, &mut img.depth);
        img
    }

    #[test]
    fn an_empty_world_is_floor_below_the_horizon_and_nothing_above() {
        let img = rendered(&[], Vec2::X);
        for r in 0..DEPTH_HEIGHT {
            let k = row_slope(r);
            let floor = -CAMERA_HEIGHT / k;
            let want = if k < 0.0 && floor <= RANGE { floor } else { 0.0 };
            assert!(img.depth[r].iter().all(|&v| v == want), "row {r}: {:?} vs {want}", img.depth[r][0]);
        }
        // The bottom row: 29.53 degrees down (30 less half a row), the floor
        // at 2 / tan(29.53 deg).
        let bottom = img.depth[DEPTH_HEIGHT - 1][0];
        assert!((bottom - 3.5305).abs() < 1e-3, "{bottom}");
        assert_eq!(img.depth[0][0], 0.0);
    }

    #[test]
    fn a_wall_ahead_is_seen_at_its_distance_in_the_middle_columns_only() {
        // A cylinder 8 ft tall (r = 4) whose near side is 10 ft ahead.
        let img = rendered(&[(Vec2::new(14.0, 0.0), 4.0)], Vec2::X);
        let empty = rendered(&[], Vec2::X);
        let mut seen = 0;
        for r in 0..DEPTH_HEIGHT {
            let z = CAMERA_HEIGHT + row_slope(r) * 10.0;
            let v = img.depth[r][DEPTH_WIDTH / 2];
            if (0.05..=7.95).contains(&z) {
                seen += 1;
                assert!((v - 10.0).abs() < 0.01, "row {r} (height {z}): {v}");
            }
            // 45 degrees off to the left it is out of sight.
            assert_eq!(img.depth[r][0], empty.depth[r][0], "row {r}");
        }
        assert!(seen > 40, "{seen} rows see the wall");
        // Turned round, the camera sees only the floor.
        let back = rendered(&[(Vec2::new(14.0, 0.0), 4.0)], -Vec2::X);
        assert_eq!(back.depth, empty.depth);
    }

    #[test]
    fn the_top_of_a_low_rock_and_a_taller_one_behind_it() {
        // A rock 1 ft tall (r = 0.5) whose near side is 3 ft ahead, and a
        // cylinder 10 ft tall whose near side is 20 ft ahead.
        let img = rendered(&[(Vec2::new(3.5, 0.0), 0.5), (Vec2::new(25.0, 0.0), 5.0)], Vec2::X);
        let mut seen = [0; 3];
        for r in 0..DEPTH_HEIGHT {
            let k = row_slope(r);
            let v = img.depth[r][DEPTH_WIDTH / 2];
            let (at_rock, top, at_wall) = (CAMERA_HEIGHT + k * 3.0, -1.0 / k, CAMERA_HEIGHT + k * 20.0);
            if (0.02..=0.98).contains(&at_rock) {
                seen[0] += 1;
                assert!((v - 3.0).abs() < 0.01, "row {r}: the rock's side, {v}");
            } else if k < 0.0 && (3.05..=3.95).contains(&top) {
                seen[1] += 1;
                assert!((v - top).abs() < 0.01, "row {r}: the rock's top, {v} vs {top}");
            } else if at_rock > 1.0 && (k >= 0.0 || top > 4.05) && (0.05..=9.95).contains(&at_wall) {
                seen[2] += 1;
                assert!((v - 20.0).abs() < 0.05, "row {r}: the tall one behind, {v}");
            }
        }
        assert!(seen.iter().all(|&n| n > 0), "the test saw each surface: {seen:?}");
    }

    #[test]
    fn the_same_pose_gives_the_same_bits() {
        let circles = [(Vec2::new(5.0, 3.0), 1.0), (Vec2::new(9.0, -2.0), 2.0), (Vec2::new(-4.0, 1.0), 1.5)];
        let h = Vec2::new(0.6, 0.8);
        let (a, b) = (rendered(&circles, h), rendered(&circles, h));
        assert_eq!(DepthImage::checksum_of(&a.depth), DepthImage::checksum_of(&b.depth));
        assert!(a.depth.as_flattened().iter().zip(b.depth.as_flattened()).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}
