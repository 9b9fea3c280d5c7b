//! The graze grid: which cells are grazable and which are grazed.
//!
//! One bit per cell, a row per `u128`, so that marking a swath and cutting a
//! robot's window out of the grid are a few word operations per row. A set
//! bit means grazable and not yet grazed.

use crate::geometry::Obstacles;
use fleet_core::num::{LOW_BITS, bit_span, ceil_small, floor_i32, floor_small};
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
        // Only the ungrazed cells of the box are tested, one set bit at a
        // time, word by word.
        let span = bit_span(c0.clamp(0, 128) as usize, (c1.min(last) + 1).max(0) as usize);
        let mut newly = 0;
        for row in r0.max(0)..=r1.min(last) {
            let bits = self.ungrazed[row as usize];
            let mut words = [bits as u64, (bits >> 64) as u64];
            for (k, word) in words.iter_mut().enumerate() {
                let mut todo = *word & (span >> (64 * k)) as u64;
                while todo != 0 {
                    let col = todo.trailing_zeros();
                    todo &= todo - 1;
                    if within(self.centre(64 * k as i32 + col as i32, row)) {
                        *word &= !(1u64 << col);
                        newly += 1;
                    }
                }
            }
            self.ungrazed[row as usize] = words[0] as u128 | (words[1] as u128) << 64;
        }
        self.grazed += newly;
        newly
    }

    /// Cut the window of cells whose centre is within `range` of `p` into
    /// `out`; returns the grid cell of the window's first bit.
    ///
    /// Row `r` of the window holds the cells whose column lies in
    /// `[ceil(px - w), floor(px + w)]`, `w = sqrt(range^2 - dy^2)` in cell
    /// units, `dy` the row's distance from `p` (no cell where `dy > range`).
    /// Two passes, so that the per-row work is a few word operations: first
    /// every row's span, branch-free over fixed arrays (it vectorises), then
    /// each grid row shifted into the window's columns and masked. The float
    /// operations are those of the per-row scan this replaced, in the same
    /// order, so the window is the same bit for bit (a property test compares
    /// the two over random grazing).
    pub fn window(&self, p: Vec2, range: f32, out: &mut [[u64; 2]; GRAZE_WINDOW]) -> [i32; 2] {
        let (pc, pr) = self.cell_of(p);
        let ox = pc - GRAZE_WINDOW_RADIUS as i32;
        let oy = pr - GRAZE_WINDOW_RADIUS as i32;
        let (mut first, mut end) = ([0u32; GRAZE_WINDOW], [0u32; GRAZE_WINDOW]);
        spans(p, self.cell, range, [ox, oy], &mut first, &mut end);
        // Window rows that lie on the grid; the others stay empty.
        let start = (-oy).clamp(0, GRAZE_WINDOW as i32);
        let on = start as usize..(self.n as i32 - oy).clamp(start, GRAZE_WINDOW as i32) as usize;
        out[..on.start].fill([0; 2]);
        out[on.end..].fill([0; 2]);
        let rows = &self.ungrazed[(oy + on.start as i32) as usize..(oy + on.end as i32) as usize];
        let out = &mut out[on.clone()];
        let (first, end) = (&first[on.clone()], &end[on]);
        // The grid row shifted by ox into the window's columns, as (low,
        // high) words; one loop per kind of shift, so that the loop holds no
        // branch. `x << 1 << (63 - s)` is `x << (64 - s)`, 0 for s = 0. A
        // robot is on the grid, so ox is in -40..=88 and every shift below 64.
        match ox {
            0..64 => {
                let s = ox as u32;
                cut(rows, first, end, out, |lo, hi| ((lo >> s) | (hi << 1 << (63 - s)), hi >> s));
            }
            64.. => {
                let s = (ox - 64) as u32;
                cut(rows, first, end, out, |_, hi| (hi >> s, 0));
            }
            _ => {
                let s = (-ox) as u32;
                cut(rows, first, end, out, |lo, hi| (lo << s, (hi << s) | (lo >> 1 >> (63 - s))));
            }
        }
        [ox, oy]
    }
}

/// `HIGH_BITS[k]` has every bit from `k` up set, `k` in `0..=128`.
const HIGH_BITS: [u128; 129] = {
    let mut t = [0u128; 129];
    let mut k = 0;
    while k <= 128 {
        t[k] = !LOW_BITS[k];
        k += 1;
    }
    t
};

/// `out[r]` = `shifted(rows[r])` masked to the columns `first[r]..end[r]`
/// (each at most [`GRAZE_WINDOW`]).
#[inline]
fn cut(rows: &[u128], first: &[u32], end: &[u32], out: &mut [[u64; 2]], shifted: impl Fn(u64, u64) -> (u64, u64)) {
    for (((o, &row), &a), &b) in out.iter_mut().zip(rows).zip(first).zip(end) {
        let (lo, hi) = shifted(row as u64, (row >> 64) as u64);
        // bit_span(a, b), with indices the compiler sees are in bounds.
        let mask = LOW_BITS[(b & 127) as usize] & HIGH_BITS[(a & 127) as usize];
        *o = [lo & mask as u64, hi & (mask >> 64) as u64];
    }
}

/// Per window row, the columns `first..end` (clamped to the window) whose
/// cell centre is within `range` of `p`; `end <= first` for a row out of
/// range. `origin` is the grid cell of the window's first bit.
///
/// `max` then `min` rather than `clamp`: they compile to the vector
/// minimum and maximum (`clamp`'s compare-and-select costs 4 % more
/// instructions in the window), and a NaN, which no position is, would
/// still land in the roundings' range.
#[inline]
#[allow(clippy::manual_clamp)]
fn spans(
    p: Vec2,
    cell: f32,
    range: f32,
    origin: [i32; 2],
    first: &mut [u32; GRAZE_WINDOW],
    end: &mut [u32; GRAZE_WINDOW],
) {
    let [ox, oy] = origin;
    // In cell units, window columns relative to ox.
    let inv = 1.0 / cell;
    let (px, py) = (p.x * inv - 0.5 - ox as f32, p.y * inv - 0.5);
    let r2 = (range * inv) * (range * inv);
    const EDGE: f32 = GRAZE_WINDOW as f32 + 1.0;
    for r in 0..GRAZE_WINDOW {
        let dy = (oy + r as i32) as f32 - py;
        let w2 = r2 - dy * dy;
        // Out of range: w = -1 gives end < first, an empty span.
        let w = if w2 >= 0.0 { w2.sqrt() } else { -1.0 };
        // Clamped to just outside the window first, which changes no span
        // and keeps the roundings in their exact range.
        let (a, b) = ((px - w).max(-1.0).min(EDGE), (px + w).max(-1.0).min(EDGE));
        first[r] = ceil_small(a).clamp(0, GRAZE_WINDOW as i32) as u32;
        end[r] = (floor_small(b) + 1).clamp(0, GRAZE_WINDOW as i32) as u32;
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

    /// The window as the plain scan defines it, cell by cell: a grid cell
    /// is in row `r` when it is ungrazed, `range^2 - dy^2 >= 0` and its
    /// column lies in `[ceil(px - w), floor(px + w)]`, computed in the
    /// order [`GrazeGrid::window`] computes them (the library's rounding).
    fn window_scan(g: &GrazeGrid, p: Vec2, range: f32) -> ([[u64; 2]; GRAZE_WINDOW], [i32; 2]) {
        let (pc, pr) = g.cell_of(p);
        let (ox, oy) = (pc - GRAZE_WINDOW_RADIUS as i32, pr - GRAZE_WINDOW_RADIUS as i32);
        let inv = 1.0 / g.cell;
        let (px, py) = (p.x * inv - 0.5 - ox as f32, p.y * inv - 0.5);
        let r2 = (range * inv) * (range * inv);
        let mut out = [[0u64; 2]; GRAZE_WINDOW];
        for (r, row) in out.iter_mut().enumerate() {
            let dy = (oy + r as i32) as f32 - py;
            let w2 = r2 - dy * dy;
            if w2 < 0.0 {
                continue;
            }
            let w = w2.sqrt();
            for c in 0..GRAZE_WINDOW {
                let x = c as f32;
                if x >= (px - w).ceil() && x <= (px + w).floor() && g.is_ungrazed(ox + c as i32, oy + r as i32) {
                    row[c / 64] |= 1 << (c % 64);
                }
            }
        }
        (out, [ox, oy])
    }

    /// The swath as the plain scan marks it: every cell of the bounding box,
    /// in order, tested with the same distance.
    fn mark_swath_scan(g: &mut GrazeGrid, a: Vec2, b: Vec2, half_width: f32) -> u32 {
        let (c0, r0) = g.cell_of(a.min(b) - Vec2::splat(half_width));
        let (c1, r1) = g.cell_of(a.max(b) + Vec2::splat(half_width));
        let ab = b - a;
        let l2 = ab.length_squared();
        let inv_l2 = if l2 > 0.0 { 1.0 / l2 } else { 0.0 };
        let mut newly = 0;
        for row in r0..=r1 {
            for col in c0..=c1 {
                let q = g.centre(col, row);
                let t = ((q - a).dot(ab) * inv_l2).clamp(0.0, 1.0);
                if g.is_ungrazed(col, row) && (q - (a + ab * t)).length_squared() <= half_width * half_width {
                    g.ungrazed[row as usize] &= !(1u128 << col);
                    newly += 1;
                }
            }
        }
        g.grazed += newly;
        newly
    }

    /// A splitmix64 stream of floats in `[lo, hi)`.
    struct Draw(u64);
    impl Draw {
        fn f(&mut self, lo: f32, hi: f32) -> f32 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            lo + (hi - lo) * ((z >> 40) as f32 / (1u64 << 24) as f32)
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Random worlds and random grazing sequences: after every swath the
        /// grid is the plain scan's, and every window (random positions,
        /// edges and corners included, random ranges) is the plain scan's.
        #[test]
        fn swaths_and_windows_are_the_plain_scans(seed: u64, cell in proptest::sample::select(vec![0.5f32, 0.25, 1.0]),
                                                  n_obstacles in 0usize..12) {
            let mut d = Draw(seed);
            // The widest arena a grid of this cell covers (params.rs checks it).
            let size = (cell * GRAZE_GRID_MAX as f32).min(64.0);
            let obstacles = Obstacles::new((0..n_obstacles).map(|_| {
                (Vec2::new(d.f(0.0, size), d.f(0.0, size)), d.f(1.0, 4.0))
            }));
            let mut fast = GrazeGrid::new(size, cell, &obstacles);
            let mut plain = fast.clone();
            let anywhere = |d: &mut Draw| Vec2::new(d.f(-1.0, size + 1.0), d.f(-1.0, size + 1.0));
            let (mut w, mut at) = ([[0u64; 2]; GRAZE_WINDOW], anywhere(&mut d));
            for step in 0..120 {
                // A robot's move (at most a few feet, sometimes none), or a jump.
                let to = if step % 17 == 0 {
                    anywhere(&mut d)
                } else if step % 7 == 0 {
                    at
                } else {
                    (at + Vec2::new(d.f(-3.0, 3.0), d.f(-3.0, 3.0))).clamp(Vec2::splat(-1.0), Vec2::splat(size + 1.0))
                };
                let half = if step % 5 == 0 { d.f(0.1, 3.0) } else { 1.0 };
                let newly = fast.mark_swath(at, to, half);
                proptest::prop_assert_eq!(newly, mark_swath_scan(&mut plain, at, to, half));
                proptest::prop_assert_eq!(fast.ungrazed, plain.ungrazed);
                proptest::prop_assert_eq!(fast.grazed, plain.grazed);
                at = to;
                for k in 0..3 {
                    let p = if k == 0 { at } else { anywhere(&mut d) };
                    let range = if k == 2 { d.f(0.0, 30.0) } else { 20.0 };
                    let origin = fast.window(p, range, &mut w);
                    let (expect, expect_origin) = window_scan(&plain, p, range);
                    proptest::prop_assert_eq!(origin, expect_origin);
                    proptest::prop_assert_eq!(w, expect, "window at {} range {}", p, range);
                }
            }
        }
    }
}
