//! Motion with collision: how a commanded move meets obstacles and walls.
//!
//! The rule of model.md section 1: a move that would cross into an obstacle
//! (grown by the robot's clearance) stops at its surface and keeps the part
//! of the motion along the surface, so the robot slides around it; a move
//! that would leave the arena is clamped to the wall. Nothing ever passes
//! through an obstacle. This module owns only geometry; which bodies move,
//! and how fast, is the world's business.

use glam::Vec2;

pub use fleet_core::num::CONTACT_GAP;

/// Most surface contacts resolved in one move; a 2 ft move meets at most two
/// or three obstacles, the rest of the motion is dropped.
const MAX_CONTACTS: usize = 4;

/// Side of a broad-phase cell, in feet.
const BROAD_CELL: f32 = 4.0;
/// The broad phase lists, per cell, every obstacle within this distance of
/// the cell: enough for a move of up to 2 ft by a robot with up to 2 ft of
/// clearance; longer reaches fall back to a full scan.
const BROAD_MARGIN: f32 = 4.0;

/// Obstacles as structure-of-arrays, with a uniform-grid broad phase so that
/// a move only tests the few obstacles near it.
#[derive(Clone, Debug, Default)]
pub struct Obstacles {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub r: Vec<f32>,
    /// Every index, for queries the broad phase does not cover.
    all: Vec<u16>,
    origin: Vec2,
    cols: usize,
    rows: usize,
    /// CSR lists: cell `k` holds `items[start[k]..start[k + 1]]`.
    start: Vec<u32>,
    items: Vec<u16>,
}

impl Obstacles {
    pub fn new(circles: impl IntoIterator<Item = (Vec2, f32)>) -> Obstacles {
        let mut o = Obstacles::default();
        for (c, r) in circles {
            o.x.push(c.x);
            o.y.push(c.y);
            o.r.push(r);
        }
        o.all = (0..o.len() as u16).collect();
        if o.is_empty() {
            return o;
        }
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for k in 0..o.len() {
            let ext = Vec2::splat(o.r[k] + BROAD_MARGIN);
            lo = lo.min(o.centre(k) - ext);
            hi = hi.max(o.centre(k) + ext);
        }
        o.origin = lo;
        o.cols = ((hi.x - lo.x) / BROAD_CELL).ceil() as usize + 1;
        o.rows = ((hi.y - lo.y) / BROAD_CELL).ceil() as usize + 1;
        let mut lists: Vec<Vec<u16>> = vec![Vec::new(); o.cols * o.rows];
        for (row, cells) in lists.chunks_mut(o.cols).enumerate() {
            for (col, list) in cells.iter_mut().enumerate() {
                let cell_lo = lo + Vec2::new(col as f32, row as f32) * BROAD_CELL;
                let cell_hi = cell_lo + Vec2::splat(BROAD_CELL);
                for k in 0..o.len() {
                    let c = o.centre(k);
                    let nearest = c.clamp(cell_lo, cell_hi);
                    let reach = o.r[k] + BROAD_MARGIN;
                    if nearest.distance_squared(c) <= reach * reach {
                        list.push(k as u16);
                    }
                }
            }
        }
        o.start.push(0);
        for list in &lists {
            o.items.extend_from_slice(list);
            o.start.push(o.items.len() as u32);
        }
        o
    }

    pub fn len(&self) -> usize {
        self.r.len()
    }

    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }

    pub fn centre(&self, k: usize) -> Vec2 {
        Vec2::new(self.x[k], self.y[k])
    }

    /// Indices of every obstacle whose surface may lie within `reach` of `p`
    /// (a superset; all of them when `reach` exceeds the broad phase).
    #[inline]
    pub fn near(&self, p: Vec2, reach: f32) -> &[u16] {
        if reach > BROAD_MARGIN {
            return &self.all;
        }
        let cell = (p - self.origin) / BROAD_CELL;
        if !(cell.x >= 0.0 && cell.y >= 0.0) {
            return &[];
        }
        let (col, row) = (cell.x as usize, cell.y as usize);
        if col >= self.cols || row >= self.rows {
            return &[];
        }
        let k = row * self.cols + col;
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// Is `p` strictly inside obstacle `k` grown by `grow`?
    #[inline]
    pub fn inside(&self, k: usize, p: Vec2, grow: f32) -> bool {
        let r = self.r[k] + grow;
        (p - self.centre(k)).length_squared() < r * r
    }

    /// Is `p` strictly inside any obstacle grown by `grow`?
    pub fn inside_any(&self, p: Vec2, grow: f32) -> bool {
        self.near(p, grow).iter().any(|&k| self.inside(k as usize, p, grow))
    }
}

/// `v` scaled down to length `max` if it is longer; zero for non-finite input.
/// A vector whose squared length is past `f32::MAX` (a component past about
/// 1.8e19) is scaled down first, so that it is capped too, not zeroed.
#[inline]
pub fn clamp_length(v: Vec2, max: f32) -> Vec2 {
    if !v.is_finite() {
        return Vec2::ZERO;
    }
    let l2 = v.length_squared();
    if l2 <= max * max {
        v
    } else if l2.is_finite() {
        v * (max / l2.sqrt())
    } else {
        let u = v / v.abs().max_element();
        u * (max / u.length())
    }
}

/// Move a point from `p` by `v`, sliding along obstacle surfaces (grown by
/// `clearance`) and clamped to the arena `[0, size]^2`.
///
/// Invariant: if `p` lies outside every obstacle (not grown), so does the
/// result. A point that starts inside a grown obstacle (possible only within
/// the clearance) may move outward or along it, never further in.
pub fn slide(p0: Vec2, v: Vec2, obstacles: &Obstacles, clearance: f32, size: f32) -> Vec2 {
    let mut p = p0;
    let mut v = v;
    let hi = Vec2::splat(size);
    let mut contacts = 0;
    for _ in 0..MAX_CONTACTS {
        v = (p + v).clamp(Vec2::ZERO, hi) - p;
        let a = v.length_squared();
        if a == 0.0 {
            break;
        }
        let reach = a.sqrt();
        // Earliest entry into a grown circle along p + t v, t in [0, 1].
        let mut t_hit = f32::INFINITY;
        let mut hit = usize::MAX;
        for &k in obstacles.near(p, reach + clearance) {
            let k = k as usize;
            let m = Vec2::new(p.x - obstacles.x[k], p.y - obstacles.y[k]);
            let rg = obstacles.r[k] + clearance;
            let mm = m.length_squared();
            let lim = rg + reach;
            if mm > lim * lim {
                continue;
            }
            let b = m.dot(v);
            if b >= 0.0 {
                continue; // moving away from (or along) this circle
            }
            let c = mm - rg * rg;
            let t = if c <= 0.0 {
                0.0 // on or inside the grown surface, moving inward
            } else {
                let disc = b * b - a * c;
                if disc < 0.0 {
                    continue;
                }
                (-b - disc.sqrt()) / a
            };
            if t <= 1.0 && t < t_hit {
                t_hit = t;
                hit = k;
            }
        }
        if hit == usize::MAX {
            p += v;
            break;
        }
        contacts += 1;
        let centre = obstacles.centre(hit);
        let rg = obstacles.r[hit] + clearance;
        let contact = p + v * t_hit;
        let normal = (contact - centre).normalize_or_zero();
        if normal == Vec2::ZERO {
            break; // exactly at a centre: nowhere sensible to slide
        }
        if (p - centre).length_squared() >= rg * rg {
            // Arrived from outside: rest just outside the surface.
            p = centre + normal * (rg + CONTACT_GAP);
        }
        let rest = v * (1.0 - t_hit);
        let inward = rest.dot(normal);
        v = if inward < 0.0 { rest - normal * inward } else { rest };
    }
    p = p.clamp(Vec2::ZERO, hi);
    if contacts > 0 && obstacles.inside_any(p, 0.0) && !obstacles.inside_any(p0, 0.0) {
        // Rounding in a corner between two touching obstacles: refuse the
        // move rather than break the invariant.
        return p0;
    }
    p
}

/// Distance along the ray `p + t d` (`d` a unit vector) to the first point of
/// the circle `(c, r)`, if it is hit at `t >= 0`. A ray starting inside the
/// circle hits at 0.
#[inline]
pub fn ray_circle(p: Vec2, d: Vec2, c: Vec2, r: f32) -> Option<f32> {
    let m = p - c;
    let cc = m.length_squared() - r * r;
    if cc <= 0.0 {
        return Some(0.0);
    }
    let b = m.dot(d);
    if b >= 0.0 {
        return None;
    }
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(c: Vec2, r: f32) -> Obstacles {
        Obstacles::new([(c, r)])
    }

    #[test]
    fn free_motion_is_unchanged() {
        let o = one(Vec2::new(50.0, 50.0), 2.0);
        let p = slide(Vec2::new(10.0, 10.0), Vec2::new(1.0, 1.5), &o, 0.0, 64.0);
        assert_eq!(p, Vec2::new(11.0, 11.5));
    }

    #[test]
    fn head_on_stops_at_the_surface() {
        let o = one(Vec2::new(10.0, 10.0), 2.0);
        let p = slide(Vec2::new(7.0, 10.0), Vec2::new(2.0, 0.0), &o, 0.0, 64.0);
        assert!((p.x - 8.0).abs() < 1e-3 && (p.y - 10.0).abs() < 1e-6, "{p}");
        assert!(!o.inside_any(p, 0.0));
    }

    #[test]
    fn oblique_hit_slides_along_the_surface() {
        let o = one(Vec2::new(10.0, 10.0), 2.0);
        let p0 = Vec2::new(7.5, 9.0);
        let p = slide(p0, Vec2::new(2.0, 0.5), &o, 0.0, 64.0);
        assert!(!o.inside_any(p, 0.0), "{p}");
        // Kept the tangential part: moved further than the straight-line contact.
        assert!(p.y < 9.0, "slid around the lower side: {p}");
        assert!((p - p0).length() > 0.5);
    }

    #[test]
    fn clearance_grows_the_obstacle() {
        let o = one(Vec2::new(10.0, 10.0), 2.0);
        let p = slide(Vec2::new(5.0, 10.0), Vec2::new(2.0, 0.0), &o, 2.0, 64.0);
        assert!((p.x - 6.0).abs() < 1e-3, "{p}");
    }

    #[test]
    fn inside_the_clearance_only_moves_outward() {
        let o = one(Vec2::new(10.0, 10.0), 2.0);
        let p0 = Vec2::new(7.0, 10.0); // 1 ft from the surface, clearance 2
        let inward = slide(p0, Vec2::new(1.0, 0.0), &o, 2.0, 64.0);
        assert!((inward - p0).length() < 1e-5, "{inward}");
        let outward = slide(p0, Vec2::new(-1.0, 0.0), &o, 2.0, 64.0);
        assert_eq!(outward, Vec2::new(6.0, 10.0));
    }

    #[test]
    fn walls_clamp_and_keep_the_parallel_part() {
        let o = Obstacles::default();
        let p = slide(Vec2::new(63.0, 10.0), Vec2::new(2.0, 1.0), &o, 0.0, 64.0);
        assert_eq!(p, Vec2::new(64.0, 11.0));
        let p = slide(Vec2::new(0.5, 0.5), Vec2::new(-2.0, -2.0), &o, 0.0, 64.0);
        assert_eq!(p, Vec2::ZERO);
    }

    #[test]
    fn non_finite_commands_become_zero() {
        assert_eq!(clamp_length(Vec2::new(f32::NAN, 1.0), 2.0), Vec2::ZERO);
        assert_eq!(clamp_length(Vec2::new(3.0, 4.0), 2.0), Vec2::new(1.2, 1.6));
        assert_eq!(clamp_length(Vec2::new(0.3, 0.4), 2.0), Vec2::new(0.3, 0.4));
        // Past ~1.8e19 the squared length overflows: still capped, not zeroed.
        assert_eq!(clamp_length(Vec2::new(1e30, 0.0), 2.0), Vec2::new(2.0, 0.0));
        assert_eq!(clamp_length(Vec2::new(0.0, -f32::MAX), 2.0), Vec2::new(0.0, -2.0));
        let v = clamp_length(Vec2::new(3e19, 4e19), 2.0);
        assert!((v - Vec2::new(1.2, 1.6)).length() < 1e-6, "{v}");
        let v = clamp_length(Vec2::splat(f32::MAX), 2.0);
        assert!((v.length() - 2.0).abs() < 1e-6 && v.x == v.y, "{v}");
    }

    #[test]
    fn broad_phase_finds_every_nearby_obstacle() {
        let circles: Vec<(Vec2, f32)> = (0..40)
            .map(|k| (Vec2::new((k * 7 % 60) as f32 + 2.0, (k * 13 % 60) as f32 + 2.0), 1.0 + (k % 4) as f32))
            .collect();
        let o = Obstacles::new(circles.clone());
        for i in 0..64 {
            for j in 0..64 {
                let p = Vec2::new(i as f32 + 0.3, j as f32 + 0.7);
                for reach in [0.0, 2.0, 4.0] {
                    let near = o.near(p, reach);
                    for (k, &(c, r)) in circles.iter().enumerate() {
                        if p.distance(c) <= r + reach {
                            assert!(near.contains(&(k as u16)), "obstacle {k} missed at {p} within {reach}");
                        }
                    }
                }
            }
        }
        assert_eq!(o.near(Vec2::new(200.0, 5.0), 1.0), &[] as &[u16]);
        assert_eq!(o.near(Vec2::ZERO, 10.0).len(), 40);
    }

    #[test]
    fn rays_hit_circles() {
        let c = Vec2::new(10.0, 0.0);
        assert_eq!(ray_circle(Vec2::ZERO, Vec2::X, c, 2.0), Some(8.0));
        assert_eq!(ray_circle(Vec2::ZERO, -Vec2::X, c, 2.0), None);
        assert_eq!(ray_circle(Vec2::ZERO, Vec2::Y, c, 2.0), None);
        assert_eq!(ray_circle(c, Vec2::Y, c, 2.0), Some(0.0));
    }
}
