//! The four motor schemas of model.md section 3, as pure functions.
//!
//! Each returns a 2-D vector; the controller sums the active ones. Zero-length
//! directions give a zero vector, never NaN: a robot exactly at its goal, or
//! exactly on top of another robot, gets no push from that schema.

use fleet_core::num::CONTACT;
use fleet_core::params::SphereFrom;
use fleet_core::wire::Perception;
use glam::Vec2;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::f32::consts::TAU;

/// `v / |v|`, or zero for the zero vector.
#[inline]
pub fn unit(v: Vec2) -> Vec2 {
    v.normalize_or_zero()
}

/// move-to-goal: `gain * unit(goal - p)`; zero at the goal.
#[inline]
pub fn move_to_goal(p: Vec2, goal: Vec2, gain: f32) -> Vec2 {
    gain * unit(goal - p)
}

/// The sphere of influence actually used for an obstacle of (grown) radius
/// `radius`, from its centre: the nominal `sphere` measured from the centre
/// or from the surface, and never less than `radius + margin`, so that every
/// obstacle repels over at least `margin` beyond its surface.
#[inline]
pub fn effective_sphere(radius: f32, sphere: f32, margin: f32, from: SphereFrom) -> f32 {
    match from {
        SphereFrom::Centre => sphere.max(radius + margin),
        SphereFrom::Surface => radius + sphere.max(margin),
    }
}

/// avoid-static-obstacle, exactly the paper's appendix. With `d = |p - c|`:
/// zero for `d > sphere`; `gain * (sphere - d) / (sphere - radius)` for
/// `radius < d <= sphere`; `inside` for `d <= radius`; always along
/// `unit(p - c)`. A body within `contact` of the surface touches it and
/// counts as `d = radius` (obstacles pass
/// [`CONTACT`](fleet_core::num::CONTACT), the distance at which
/// the arena leaves a body it stopped; robots, which never collide, pass 0).
/// The caller passes `sphere > radius` (see [`effective_sphere`]).
#[inline]
pub fn avoid_static_obstacle(p: Vec2, c: Vec2, radius: f32, sphere: f32, gain: f32, inside: f32, contact: f32) -> Vec2 {
    let away = p - c;
    let d2 = away.length_squared();
    if d2 > sphere * sphere {
        return Vec2::ZERO;
    }
    let d = d2.sqrt();
    let magnitude = if d > radius + contact { gain * (sphere - d) / (sphere - radius) } else { inside };
    if d > 0.0 { away * (magnitude / d) } else { Vec2::ZERO }
}

/// avoid-static-obstacle summed over what a robot at `pos` perceives in
/// slice `p`: its obstacles, their radius grown by `clearance`, or with a
/// sonar (`sonar`) every return as a point obstacle of radius `clearance`.
/// `sphere` is the nominal sphere of influence, made effective by
/// [`effective_sphere`] with `margin` and `from`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn avoid_perceived_obstacles(
    p: &Perception,
    pos: Vec2,
    sonar: bool,
    clearance: f32,
    (sphere, margin, from): (f32, f32, SphereFrom),
    gain: f32,
    inside: f32,
) -> Vec2 {
    let mut sum = Vec2::ZERO;
    if sonar {
        let radius = clearance;
        let sphere = effective_sphere(radius, sphere, margin, from);
        for (k, &range) in p.sonar().iter().enumerate() {
            if range < p.sonar_max_range {
                let dir = Vec2::from_angle(TAU * k as f32 / p.n_sonar as f32);
                sum += avoid_static_obstacle(pos, pos + dir * range, radius, sphere, gain, inside, CONTACT);
            }
        }
    } else {
        for o in p.obstacles() {
            let radius = o.radius + clearance;
            let sphere = effective_sphere(radius, sphere, margin, from);
            sum += avoid_static_obstacle(pos, o.centre.into(), radius, sphere, gain, inside, CONTACT);
        }
    }
    sum
}

/// probe: `gain * heading` while there is ungrazed ground ahead, else zero.
#[inline]
pub fn probe(heading: Vec2, gain: f32, ungrazed_ahead: bool) -> Vec2 {
    if ungrazed_ahead { gain * unit(heading) } else { Vec2::ZERO }
}

/// noise: a random unit direction from the robot's own seeded generator,
/// held for `persistence` steps, times `gain`.
#[derive(Debug)]
pub struct Noise {
    rng: ChaCha8Rng,
    direction: Vec2,
    left: u32,
}

impl Noise {
    pub fn new(seed: u64) -> Noise {
        Noise { rng: ChaCha8Rng::seed_from_u64(seed), direction: Vec2::ZERO, left: 0 }
    }

    /// This step's noise vector. A new direction is drawn when the held one
    /// has served `persistence` steps (the persistence of the step that drew
    /// it).
    #[inline]
    pub fn sample(&mut self, gain: f32, persistence: u32) -> Vec2 {
        if self.left == 0 {
            self.direction = Vec2::from_angle(TAU * self.rng.random::<f32>());
            self.left = persistence.max(1);
        }
        self.left -= 1;
        gain * self.direction
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).length() < 1e-5
    }

    #[test]
    fn move_to_goal_is_unit_times_gain_and_zero_at_goal() {
        let v = move_to_goal(Vec2::new(1.0, 1.0), Vec2::new(4.0, 5.0), 2.0);
        assert!(close(v, Vec2::new(1.2, 1.6)));
        assert_eq!(move_to_goal(Vec2::new(3.0, 3.0), Vec2::new(3.0, 3.0), 1.0), Vec2::ZERO);
    }

    #[test]
    fn avoid_is_zero_outside_the_sphere() {
        let v = avoid_static_obstacle(Vec2::new(10.0, 0.0), Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0);
        assert_eq!(v, Vec2::ZERO);
        // On the sphere itself the linear ramp reaches zero.
        let v = avoid_static_obstacle(Vec2::new(5.0, 0.0), Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0);
        assert!(v.length() < 1e-6);
    }

    #[test]
    fn avoid_ramps_linearly_between_surface_and_sphere() {
        // d = 3.5, R = 2, S = 5: G (S - d) / (S - R) = 0.5, pointing away.
        let v = avoid_static_obstacle(Vec2::new(0.0, 3.5), Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0);
        assert!(close(v, Vec2::new(0.0, 0.5)), "{v}");
        let v = avoid_static_obstacle(Vec2::new(2.0 + 1e-4, 0.0), Vec2::ZERO, 2.0, 5.0, 0.5, 1000.0, 0.0);
        assert!((v.length() - 0.5).abs() < 1e-3, "near the surface: the full gain");
    }

    #[test]
    fn avoid_inside_dominates_and_centre_is_zero() {
        let v = avoid_static_obstacle(Vec2::new(-1.0, 0.0), Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0);
        assert!(close(v, Vec2::new(-1000.0, 0.0)), "{v}");
        let v = avoid_static_obstacle(Vec2::new(2.0, 0.0), Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0);
        assert!(close(v, Vec2::new(1000.0, 0.0)), "on the surface counts as inside");
        assert_eq!(avoid_static_obstacle(Vec2::ZERO, Vec2::ZERO, 2.0, 5.0, 1.0, 1000.0, 0.0), Vec2::ZERO);
    }

    #[test]
    fn a_body_the_arena_stopped_at_the_surface_touches_it() {
        use fleet_core::num::{CONTACT, CONTACT_GAP};
        // Where a move stops: the surface plus the arena's guard, in f32.
        let at = Vec2::new(20.0, 30.0);
        let stopped = at + Vec2::new(-0.6, 0.8) * (2.0 + CONTACT_GAP);
        let v = avoid_static_obstacle(stopped, at, 2.0, 5.0, 1.0, 1000.0, CONTACT);
        assert!((v.length() - 1000.0).abs() < 1e-2, "in contact: the inside magnitude, {v}");
        let clear = at + Vec2::new(-0.6, 0.8) * (2.0 + 3.0 * CONTACT);
        let v = avoid_static_obstacle(clear, at, 2.0, 5.0, 1.0, 1000.0, CONTACT);
        assert!((v.length() - 1.0).abs() < 1e-3, "off the surface: the ramp, {v}");
    }

    #[test]
    fn robot_as_obstacle_has_radius_zero() {
        // Another robot 5 ft away, R = 0, S = 20, gain 0.5: 0.5 * 15 / 20.
        let v = avoid_static_obstacle(Vec2::ZERO, Vec2::new(5.0, 0.0), 0.0, 20.0, 0.5, 1000.0, 0.0);
        assert!(close(v, Vec2::new(-0.375, 0.0)), "{v}");
        assert_eq!(avoid_static_obstacle(Vec2::ONE, Vec2::ONE, 0.0, 20.0, 0.5, 1000.0, 0.0), Vec2::ZERO);
    }

    #[test]
    fn sphere_grows_for_large_obstacles() {
        let centre = SphereFrom::Centre;
        assert_eq!(effective_sphere(3.0, 5.0, 1.0, centre), 5.0);
        assert_eq!(effective_sphere(4.5, 5.0, 1.0, centre), 5.5);
        assert_eq!(effective_sphere(6.0, 5.0, 1.0, centre), 7.0);
    }

    #[test]
    fn sphere_from_the_surface_adds_the_radius() {
        let surface = SphereFrom::Surface;
        assert_eq!(effective_sphere(3.0, 5.0, 1.0, surface), 8.0);
        assert_eq!(effective_sphere(6.0, 5.0, 1.0, surface), 11.0);
        assert_eq!(effective_sphere(3.0, 0.5, 1.0, surface), 4.0, "the margin still holds");
        // A point obstacle (a sonar return without clearance): the same sphere.
        assert_eq!(effective_sphere(0.0, 5.0, 1.0, surface), effective_sphere(0.0, 5.0, 1.0, SphereFrom::Centre));
    }

    #[test]
    fn probe_follows_heading_only_with_work_ahead() {
        assert!(close(probe(Vec2::new(0.0, 2.0), 1.0, true), Vec2::Y));
        assert_eq!(probe(Vec2::Y, 1.0, false), Vec2::ZERO);
        assert_eq!(probe(Vec2::ZERO, 1.0, true), Vec2::ZERO);
    }

    #[test]
    fn noise_is_unit_held_for_persistence_and_seeded() {
        let mut n = Noise::new(42);
        let first = n.sample(1.0, 3);
        assert!((first.length() - 1.0).abs() < 1e-5);
        assert_eq!(n.sample(1.0, 3), first);
        assert_eq!(n.sample(1.0, 3), first);
        let fourth = n.sample(1.0, 3);
        assert_ne!(fourth, first, "a new direction after 3 steps");
        assert!(close(n.sample(0.1, 3), fourth * 0.1));
        let mut again = Noise::new(42);
        assert_eq!(again.sample(1.0, 3), first, "same seed, same directions");
        assert_ne!(Noise::new(43).sample(1.0, 3), first);
    }
}
