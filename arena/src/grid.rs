//! The graze grid: which cells are grazable and which are grazed.
//!
//! One bit per cell, a row per `u128`, so that marking a swath and cutting a
//! robot's window out of the grid are a few word operations per row. A set
//! bit means grazable and not yet grazed.

use crate::geometry::Obstacles;
use fleet_core::num::{bit_span, ceil_i32, floor_i32};
use fleet_core::wire::{GRAZE_GRID_MAX, GRAZE_WINDOW, GRAZE_WINDOW_RADIUS};
use glam::Vec2;

#[derive(Clone, Debug)]
pub struct GrazeGrid {
    /// Cells per side.
    n: usize,
    cell: f32,
    ungrazed: [u128; GRAZE_GRID_MAX],
    grazable: u32,
    grazed: u32,
}

impl GrazeGrid {
    /// A grid over `[0, size]^2` with cells of side `cell`; a cell is grazable
    /// if its centre is not inside an obstacle.
    pub fn new(size: f32, cell: f32, obstacles: &Obstacles) -> GrazeGrid {
        let n = ((size / cell).round() as usize).min(GRAZE_GRID_MAX);
        let full_row = if n == 128 { u128::MAX } else { (1u128 << n) - 1 };
        let mut g = GrazeGrid { n, cell, ungrazed: [0; GRAZE_GRID_MAX], grazable: 0, grazed: 0 };
        g.ungrazed[..n].fill(full_row);
        // Clear the cells whose centre lies inside an obstacle, obstacle by
        // obstacle over its bounding box.
        for k in 0..obstacles.len() {
            let c = obstacles.centre(k);
            let r = obstacles.r[k];
            let (c0, r0) = g.cell_of(c - Vec2::splat(r));
            let (c1, r1) = g.cell_of(c + Vec2::splat(r));
            for row in r0.max(0)..=r1.min(n as i32 - 1) {
                for col in c0.max(0)..=c1.min(n as i32 - 1) {
                    if obstacles.inside(k, g.centre(col, row), 0.0) {
                        g.ungrazed[row as usize] &= !(1u128 << col);
                    }
                }
            }
        }
        g.grazable = g.ungrazed[..n].iter().map(|b| b.count_ones()).sum();
        g
    }

    pub fn side(&self) -> usize {
        self.n
    }

    pub fn cell(&self) -> f32 {
        self.cell
    }

    pub fn grazable(&self) -> u32 {
        self.grazable
    }

    pub fn grazed(&self) -> u32 {
        self.grazed
    }

    /// Grazed share of the grazable cells.
    pub fn coverage(&self) -> f32 {
        coverage(self.grazed, self.grazable)
    }

    /// Centre of cell `(col, row)`.
    #[inline]
    pub fn centre(&self, col: i32, row: i32) -> Vec2 {
        Vec2::new((col as f32 + 0.5) * self.cell, (row as f32 + 0.5) * self.cell)
    }

    /// The cell containing `p`.
    #[inline]
    pub fn cell_of(&self, p: Vec2) -> (i32, i32) {
        (floor_i32(p.x / self.cell), floor_i32(p.y / self.cell))
    }

    pub fn is_ungrazed(&self, col: i32, row: i32) -> bool {
        (0..self.n as i32).contains(&col)
            && (0..self.n as i32).contains(&row)
            && (self.ungrazed[row as usize] >> col) & 1 == 1
    }

    /// Graze every cell whose centre lies within `half_width` of the segment
    /// `a`-`b`; returns how many were newly grazed.
    pub fn mark_swath(&mut self, a: Vec2, b: Vec2, half_width: f32) -> u32 {
        let lo = a.min(b) - Vec2::splat(half_width);
        let hi = a.max(b) + Vec2::splat(half_width);
        let (c0, r0) = self.cell_of(lo);
        let (c1, r1) = self.cell_of(hi);
        let last = self.n as i32 - 1;
        let ab = b - a;
        let l2 = ab.length_squared();
        let inv_l2 = if l2 > 0.0 { 1.0 / l2 } else { 0.0 };
        let h2 = half_width * half_width;
        let within = |q: Vec2| {
            let t = ((q - a).dot(ab) * inv_l2).clamp(0.0, 1.0);
            (q - (a + ab * t)).length_squared() <= h2
        };
        let mut newly = 0;
        for row in r0.max(0)..=r1.min(last) {
            let mut bits = self.ungrazed[row as usize];
            let (first, last) = (c0.max(0), c1.min(last));
            if first > last || bits & bit_span(first as usize, last as usize + 1) == 0 {
                continue;
            }
            for col in first..=last {
                let mask = 1u128 << col;
                if bits & mask != 0 && within(self.centre(col, row)) {
                    bits &= !mask;
                    newly += 1;
                }
            }
            self.ungrazed[row as usize] = bits;
        }
        self.grazed += newly;
        newly
    }

    /// Cut the window of cells whose centre is within `range` of `p` into
    /// `out`; returns the grid cell of the window's first bit.
    pub fn window(&self, p: Vec2, range: f32, out: &mut [[u64; 2]; GRAZE_WINDOW]) -> [i32; 2] {
        let (pc, pr) = self.cell_of(p);
        let ox = pc - GRAZE_WINDOW_RADIUS as i32;
        let oy = pr - GRAZE_WINDOW_RADIUS as i32;
        // In cell units, window columns relative to ox.
        let inv = 1.0 / self.cell;
        let (px, py) = (p.x * inv - 0.5 - ox as f32, p.y * inv - 0.5);
        let r2 = (range * inv) * (range * inv);
        // First pass, branch-free so that it vectorises: each row's half
        // width in cells (negative where the row is out of range).
        let mut half = [0.0f32; GRAZE_WINDOW];
        for (r, h) in half.iter_mut().enumerate() {
            let dy = (oy + r as i32) as f32 - py;
            let w2 = r2 - dy * dy;
            *h = if w2 >= 0.0 { w2.sqrt() } else { -1.0 };
        }
        let rows = (oy.max(0) - oy) as usize..((self.n as i32).min(oy + GRAZE_WINDOW as i32) - oy).max(0) as usize;
        out.fill([0; 2]);
        for r in rows {
            let w = half[r];
            if w < 0.0 {
                continue;
            }
            let first = ceil_i32(px - w).clamp(0, GRAZE_WINDOW as i32) as usize;
            let end = (floor_i32(px + w) + 1).clamp(0, GRAZE_WINDOW as i32) as usize;
            let grid_row = self.ungrazed[(oy + r as i32) as usize];
            let shifted = if ox >= 0 { grid_row >> ox } else { grid_row << -ox };
            let bits = shifted & bit_span(first, end);
            out[r] = [bits as u64, (bits >> 64) as u64];
        }
        [ox, oy]
    }
}

/// Grazed share of `grazable` cells (1 when there are none).
pub fn coverage(grazed: u32, grazable: u32) -> f32 {
    if grazable == 0 { 1.0 } else { grazed as f32 / grazable as f32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacles_make_cells_ungrazable() {
        let free = GrazeGrid::new(64.0, 0.5, &Obstacles::default());
        assert_eq!(free.side(), 128);
        assert_eq!(free.grazable(), 128 * 128);
        let o = Obstacles::new([(Vec2::new(10.0, 10.0), 2.0)]);
        let g = GrazeGrid::new(64.0, 0.5, &o);
        let lost = 128 * 128 - g.grazable();
        // About pi * 2^2 / 0.25 = 50 cells.
        assert!((44..=56).contains(&lost), "{lost}");
        assert!(!g.is_ungrazed(20, 20));
    }

    #[test]
    fn swath_marks_cells_within_half_width() {
        let mut g = GrazeGrid::new(64.0, 0.5, &Obstacles::default());
        let newly = g.mark_swath(Vec2::new(10.0, 10.0), Vec2::new(12.0, 10.0), 1.0);
        // A 2 x 2 ft rectangle (16 cells) plus two half-discs (about 12 cells).
        assert!((24..=32).contains(&newly), "{newly}");
        assert_eq!(g.mark_swath(Vec2::new(10.0, 10.0), Vec2::new(12.0, 10.0), 1.0), 0);
        assert!(!g.is_ungrazed(22, 20));
        assert!(g.is_ungrazed(22, 24));
        assert_eq!(g.grazed(), newly);
    }

    #[test]
    fn window_holds_exactly_the_cells_in_range() {
        let mut g = GrazeGrid::new(64.0, 0.5, &Obstacles::default());
        g.mark_swath(Vec2::new(5.0, 5.0), Vec2::new(5.0, 5.0), 1.0);
        let p = Vec2::new(3.3, 4.1);
        let mut w = [[0u64; 2]; GRAZE_WINDOW];
        let [ox, oy] = g.window(p, 20.0, &mut w);
        for (r, row) in w.iter().enumerate() {
            for c in 0..GRAZE_WINDOW {
                let bit = (row[c / 64] >> (c % 64)) & 1 == 1;
                let (col, row) = (ox + c as i32, oy + r as i32);
                let expect = g.is_ungrazed(col, row) && g.centre(col, row).distance(p) <= 20.0;
                assert_eq!(bit, expect, "cell ({col}, {row})");
            }
        }
    }
}
