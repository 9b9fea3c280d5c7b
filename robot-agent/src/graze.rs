//! What a grazing robot reads from the graze window of its perception slice:
//! the nearest ungrazed cell (or, with [`Patches`], the nearest square of
//! ungrazed cells), whether ungrazed ground lies ahead within the swath, and
//! whether any lies close around it. Queries work on whole rows of bits; a
//! cell outside the window (beyond the sensor range) reads as grazed, since
//! nothing beyond range is revealed.

use fleet_core::num::{bit_span, ceil_i32, floor_i32};
use fleet_core::wire::{GRAZE_WINDOW, Perception};
use glam::Vec2;

/// The window of one slice, in world coordinates.
pub struct GrazeView<'a> {
    p: &'a Perception,
    origin: [i32; 2],
    cell: f32,
}

#[inline]
fn row_bits(p: &Perception, r: usize) -> u128 {
    let [lo, hi] = p.graze[r];
    lo as u128 | (hi as u128) << 64
}

impl<'a> GrazeView<'a> {
    /// `None` when the slice carries no graze window.
    pub fn new(p: &'a Perception) -> Option<GrazeView<'a>> {
        (p.n_graze_rows as usize == GRAZE_WINDOW && p.graze_cell > 0.0).then_some(GrazeView {
            p,
            origin: p.graze_origin,
            cell: p.graze_cell,
        })
    }

    #[inline]
    fn row_centre_y(&self, r: usize) -> f32 {
        (self.origin[1] as f32 + r as f32 + 0.5) * self.cell
    }

    /// Window columns whose centre x lies in `[x0, x1]`, as a bit mask.
    #[inline]
    fn span_mask(&self, x0: f32, x1: f32) -> u128 {
        let first = (ceil_i32(x0 / self.cell - 0.5) - self.origin[0]).max(0);
        let last = (floor_i32(x1 / self.cell - 0.5) - self.origin[0]).min(GRAZE_WINDOW as i32 - 1);
        if first > last { 0 } else { bit_span(first as usize, last as usize + 1) }
    }

    /// Is the cell containing `q` ungrazed (and seen)?
    pub fn ungrazed_at(&self, q: Vec2) -> bool {
        let c = floor_i32(q.x / self.cell) - self.origin[0];
        let r = floor_i32(q.y / self.cell) - self.origin[1];
        c >= 0 && r >= 0 && self.p.graze_bit(c as usize, r as usize)
    }

    /// Window rows whose centre y lies in `[y0, y1]`.
    #[inline]
    fn rows_between(&self, y0: f32, y1: f32) -> std::ops::Range<usize> {
        let first = (ceil_i32(y0 / self.cell - 0.5) - self.origin[1]).max(0);
        let last = (floor_i32(y1 / self.cell - 0.5) - self.origin[1]).min(GRAZE_WINDOW as i32 - 1);
        if first > last { 0..0 } else { first as usize..last as usize + 1 }
    }

    /// Centre of the nearest ungrazed cell to `from`.
    pub fn nearest(&self, from: Vec2) -> Option<Vec2> {
        nearest_bit(|r| row_bits(self.p, r), self.origin, self.cell, 0.5, from)
    }

    /// Is any ungrazed cell centre within `radius` of `from`?
    pub fn any_within(&self, from: Vec2, radius: f32) -> bool {
        self.rows_between(from.y - radius, from.y + radius).any(|r| {
            let dy = self.row_centre_y(r) - from.y;
            let w2 = radius * radius - dy * dy;
            w2 >= 0.0 && {
                let w = w2.sqrt();
                row_bits(self.p, r) & self.span_mask(from.x - w, from.x + w) != 0
            }
        })
    }

    /// Is any ungrazed cell ahead of `from` along unit `heading`, within
    /// `half_swath` of the line and at most `range` along it?
    ///
    /// Row by row, the cells of the strip's cross-section. Before that
    /// exact test, a row's cells are masked to the columns of the strip's
    /// bounding box widened by a cell, one word operation, which finds most
    /// rows empty once the ground ahead is grazed. The cross-section lies
    /// within the box up to the rounding of a few operations (where one of
    /// the two constraints divides by a near-zero component, the other one,
    /// which bounds the section, does not), far less than the cell of
    /// margin, so the answer is the exact test's (a property test compares
    /// it with the test alone).
    pub fn any_ahead(&self, from: Vec2, heading: Vec2, half_swath: f32, range: f32) -> bool {
        let h = heading.normalize_or_zero();
        if h == Vec2::ZERO {
            return false;
        }
        let end = from + h * range;
        let across_x = half_swath * h.y.abs() + self.cell;
        let near = self.span_mask(from.x.min(end.x) - across_x, from.x.max(end.x) + across_x);
        self.ahead_rows(from, h, half_swath, range, near)
    }

    /// [`GrazeView::any_ahead`] for unit `h`, each row's cells first masked
    /// with `near`.
    #[inline]
    fn ahead_rows(&self, from: Vec2, h: Vec2, half_swath: f32, range: f32, near: u128) -> bool {
        let end = from + h * range;
        let reach = half_swath * h.x.abs() + 1e-3;
        self.rows_between(from.y.min(end.y) - reach, from.y.max(end.y) + reach).any(|r| {
            let bits = row_bits(self.p, r) & near;
            if bits == 0 {
                return false;
            }
            let dy = self.row_centre_y(r) - from.y;
            // For cells in this row, with u = x - from.x:
            // along = u hx + dy hy in (0, range]; across = -u hy + dy hx in [-w, w].
            let Some((a0, a1)) = solve(h.x, dy * h.y, f32::MIN_POSITIVE, range) else { return false };
            let Some((c0, c1)) = solve(-h.y, dy * h.x, -half_swath, half_swath) else { return false };
            let (u0, u1) = (a0.max(c0), a1.min(c1));
            u0 <= u1 && bits & self.span_mask(from.x + u0, from.x + u1) != 0
        })
    }
}

/// The `k x k` squares of cells of one window that are all ungrazed (and
/// seen): bit `c` of row `r` is the square whose lowest cell is window cell
/// `(c, r)`. Any square counts, not only blocks aligned to the grid. A
/// square is seen only where all its cells are, so its centre lies within
/// the sensor range too.
///
/// Built from whole rows: a row ANDed with itself shifted gives the runs of
/// `k` cells along it, and `k` consecutive rows of runs ANDed give the
/// squares; doubling the run each time takes `log2 k` passes.
pub struct Patches {
    k: usize,
    rows: [u128; GRAZE_WINDOW],
    origin: [i32; 2],
    cell: f32,
}

impl Patches {
    /// The squares of side `k` cells (`1..=GRAZE_WINDOW`) in `view`.
    pub fn new(view: &GrazeView, k: usize) -> Patches {
        let mut rows = [0u128; GRAZE_WINDOW];
        for (r, row) in rows.iter_mut().enumerate() {
            let mut run = row_bits(view.p, r);
            let mut len = 1;
            while len < k && run != 0 {
                let m = len.min(k - len);
                run &= run >> m;
                len += m;
            }
            *row = if len >= k { run } else { 0 };
        }
        let mut len = 1;
        while len < k {
            let m = len.min(k - len);
            // In place, lowest row first: row r + m is still the last pass's.
            for r in 0..GRAZE_WINDOW {
                rows[r] &= if r + m < GRAZE_WINDOW { rows[r + m] } else { 0 };
            }
            len += m;
        }
        Patches { k, rows, origin: view.origin, cell: view.cell }
    }

    /// A square's centre is its lowest cell's corner plus half its side.
    #[inline]
    fn half(&self) -> f32 {
        self.k as f32 / 2.0
    }

    /// Centre of the nearest square to `from`.
    pub fn nearest(&self, from: Vec2) -> Option<Vec2> {
        nearest_bit(|r| self.rows[r], self.origin, self.cell, self.half(), from)
    }

    /// Is the square centred at `centre` (a centre that [`Patches::nearest`]
    /// gave, in this window or an earlier one) all ungrazed and seen?
    pub fn whole_at(&self, centre: Vec2) -> bool {
        let lowest = |x: f32, origin: i32| floor_i32(x / self.cell - self.half() + 0.5) - origin;
        let (c, r) = (lowest(centre.x, self.origin[0]), lowest(centre.y, self.origin[1]));
        let inside = |i: i32| (0..GRAZE_WINDOW as i32).contains(&i);
        inside(c) && inside(r) && (self.rows[r as usize] >> c) & 1 == 1
    }
}

/// The point of the set bit of `rows` nearest to `from` (ties: the lower
/// row, then the lower column), where bit `c` of row `r` stands for the
/// point `(origin + (c, r) + (centre, centre)) * cell`: a cell's centre for
/// `centre = 0.5`. Per row, the nearest bit is the last one at or left of
/// `from`'s column or the first one right of it; rows farther away in y
/// than the best so far are skipped.
#[inline]
fn nearest_bit(rows: impl Fn(usize) -> u128, origin: [i32; 2], cell: f32, centre: f32, from: Vec2) -> Option<Vec2> {
    let col_f = from.x / cell - centre - origin[0] as f32;
    let k = floor_i32(col_f).clamp(-1, GRAZE_WINDOW as i32 - 1);
    let left_mask = if k < 0 {
        0
    } else if k >= 127 {
        u128::MAX
    } else {
        (1u128 << (k + 1)) - 1
    };
    let mut best: Option<(f32, Vec2)> = None;
    for r in 0..GRAZE_WINDOW {
        let bits = rows(r);
        if bits == 0 {
            continue;
        }
        let y = (origin[1] as f32 + r as f32 + centre) * cell;
        let dy = y - from.y;
        if best.is_some_and(|(d2, _)| dy * dy >= d2) {
            continue;
        }
        let left = bits & left_mask;
        let right = bits & !left_mask;
        let candidates = [
            (left != 0).then(|| 127 - left.leading_zeros() as i32),
            (right != 0).then(|| right.trailing_zeros() as i32),
        ];
        for c in candidates.into_iter().flatten() {
            let q = Vec2::new((origin[0] as f32 + c as f32 + centre) * cell, y);
            let d2 = q.distance_squared(from);
            if best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, q));
            }
        }
    }
    best.map(|(_, q)| q)
}

/// The `u` with `lo <= a u + b <= hi`, as an interval (possibly unbounded),
/// or `None` if there is none.
fn solve(a: f32, b: f32, lo: f32, hi: f32) -> Option<(f32, f32)> {
    if a.abs() < 1e-9 {
        return (lo <= b && b <= hi).then_some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let (x0, x1) = ((lo - b) / a, (hi - b) / a);
    Some((x0.min(x1), x0.max(x1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slice whose window origin is at cell (0, 0), cell 0.5 ft, with the
    /// given cells ungrazed.
    fn slice(cells: &[(usize, usize)]) -> Box<Perception> {
        let mut p = Box::new(Perception::EMPTY);
        p.n_graze_rows = GRAZE_WINDOW as u32;
        p.graze_cell = 0.5;
        for &(c, r) in cells {
            p.graze[r][c / 64] |= 1 << (c % 64);
        }
        p
    }

    #[test]
    fn nearest_finds_the_closest_cell_centre() {
        let p = slice(&[(10, 10), (30, 12), (70, 40)]);
        let v = GrazeView::new(&p).unwrap();
        assert_eq!(v.nearest(Vec2::new(14.0, 6.0)), Some(Vec2::new(15.25, 6.25)));
        assert_eq!(v.nearest(Vec2::new(1.0, 1.0)), Some(Vec2::new(5.25, 5.25)));
        assert_eq!(v.nearest(Vec2::new(40.0, 20.0)), Some(Vec2::new(35.25, 20.25)));
        let empty = slice(&[]);
        assert_eq!(GrazeView::new(&empty).unwrap().nearest(Vec2::ONE), None);
    }

    #[test]
    fn ahead_respects_direction_swath_and_range() {
        let p = slice(&[(40, 20)]); // centre (20.25, 10.25)
        let v = GrazeView::new(&p).unwrap();
        let from = Vec2::new(15.0, 10.0);
        assert!(v.any_ahead(from, Vec2::X, 1.0, 20.0));
        assert!(!v.any_ahead(from, -Vec2::X, 1.0, 20.0), "behind");
        assert!(!v.any_ahead(from, Vec2::X, 1.0, 5.0), "beyond range");
        assert!(!v.any_ahead(Vec2::new(15.0, 12.0), Vec2::X, 1.0, 20.0), "outside the swath");
        assert!(v.any_ahead(Vec2::new(20.25, 5.0), Vec2::Y, 1.0, 20.0), "vertical heading");
    }

    #[test]
    fn within_is_a_disc() {
        let p = slice(&[(40, 20)]);
        let v = GrazeView::new(&p).unwrap();
        assert!(v.any_within(Vec2::new(19.0, 10.25), 2.0));
        assert!(!v.any_within(Vec2::new(17.0, 10.25), 2.0));
        assert!(v.ungrazed_at(Vec2::new(20.3, 10.4)));
        assert!(!v.ungrazed_at(Vec2::new(20.6, 10.4)));
    }

    /// A window with about `density` of its cells ungrazed, from `seed`.
    fn random_slice(seed: u64, density: f64) -> Box<Perception> {
        let mut p = slice(&[]);
        let mut x = seed;
        for r in 0..GRAZE_WINDOW {
            for c in 0..GRAZE_WINDOW {
                // splitmix64
                x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = x;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^= z >> 31;
                if (z >> 11) as f64 / (1u64 << 53) as f64 <= density {
                    p.graze[r][c / 64] |= 1 << (c % 64);
                }
            }
        }
        p
    }

    /// Every `k x k` square of set bits, by brute force: (lowest cell, centre).
    fn squares(p: &Perception, k: usize) -> Vec<((usize, usize), Vec2)> {
        let mut out = Vec::new();
        for r in 0..=GRAZE_WINDOW - k {
            for c in 0..=GRAZE_WINDOW - k {
                if (0..k).all(|i| (0..k).all(|j| p.graze_bit(c + i, r + j))) {
                    let centre = Vec2::new(c as f32 + k as f32 / 2.0, r as f32 + k as f32 / 2.0) * 0.5;
                    out.push(((c, r), centre));
                }
            }
        }
        out
    }

    #[test]
    fn a_square_is_found_anywhere_not_only_on_blocks() {
        // Cells 3..5 x 7..9: the 2 x 2 squares with lowest cell (3, 7), (4, 7),
        // (3, 8), (4, 8), none aligned to even cells but (4, 8).
        let cells: Vec<_> = (3..6).flat_map(|c| (7..10).map(move |r| (c, r))).collect();
        let p = slice(&cells);
        let v = GrazeView::new(&p).unwrap();
        let two = Patches::new(&v, 2);
        assert_eq!(two.nearest(Vec2::new(1.0, 3.0)), Some(Vec2::new(2.0, 4.0)), "lowest cell (3, 7)");
        assert!(two.whole_at(Vec2::new(2.5, 4.5)) && two.whole_at(Vec2::new(2.0, 4.0)));
        assert!(!two.whole_at(Vec2::new(3.0, 4.0)), "lowest cell (5, 7) has grazed cells");
        let three = Patches::new(&v, 3);
        assert_eq!(three.nearest(Vec2::ZERO), Some(Vec2::new(2.25, 4.25)), "centred on cell (4, 8)");
        assert_eq!(Patches::new(&v, 4).nearest(Vec2::ZERO), None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        #[test]
        fn squares_are_exactly_the_all_ungrazed_ones(seed: u64, density in 0.3f64..1.0, k in 1usize..6,
                                                    fx in -2.0f32..44.0, fy in -2.0f32..44.0) {
            let p = random_slice(seed, density);
            let v = GrazeView::new(&p).unwrap();
            let patches = Patches::new(&v, k);
            let all = squares(&p, k);
            for r in 0..GRAZE_WINDOW {
                for c in 0..GRAZE_WINDOW {
                    let expect = all.iter().any(|(at, _)| *at == (c, r));
                    proptest::prop_assert_eq!((patches.rows[r] >> c) & 1 == 1, expect, "square at ({}, {})", c, r);
                }
            }
            let from = Vec2::new(fx, fy);
            let best = all.iter().map(|(_, q)| q.distance_squared(from)).min_by(f32::total_cmp);
            let found = patches.nearest(from);
            proptest::prop_assert_eq!(found.map(|q| q.distance_squared(from)), best);
            if let Some(q) = found {
                proptest::prop_assert!(patches.whole_at(q));
            }
            if k == 1 {
                proptest::prop_assert_eq!(found, v.nearest(from), "one cell is a square of one");
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        /// The strip test behind the bounding-box mask answers as the exact
        /// row test alone, over random windows (from nearly empty to full),
        /// positions, headings (the axes and headings a hair off them
        /// included), swaths and ranges.
        #[test]
        fn ahead_is_the_plain_row_test(seed: u64, density in 0.0f64..1.0, fx in -2.0f32..44.0, fy in -2.0f32..44.0,
                                       angle in 0.0f32..std::f32::consts::TAU, snap in 0usize..4,
                                       half_swath in 0.1f32..3.0, range in 0.5f32..25.0) {
            let p = random_slice(seed, density * density);
            let v = GrazeView::new(&p).unwrap();
            let from = Vec2::new(fx, fy);
            // Exactly on an axis, a hair off it, or anywhere.
            let quarter = (angle / std::f32::consts::FRAC_PI_2).round();
            let axis = quarter * std::f32::consts::FRAC_PI_2;
            let off = |by: f32| Vec2::from_angle(axis + by * (angle - axis).signum());
            let h = match snap {
                0 => [Vec2::X, Vec2::Y, -Vec2::X, -Vec2::Y][quarter as usize % 4],
                1 => off(1e-7),
                2 => off(1e-3),
                _ => Vec2::from_angle(angle),
            };
            let plain = v.ahead_rows(from, h.normalize_or_zero(), half_swath, range, u128::MAX);
            proptest::prop_assert_eq!(v.any_ahead(from, h, half_swath, range), plain);
        }
    }

    #[test]
    fn no_window_no_view() {
        let p = Perception::EMPTY;
        assert!(GrazeView::new(&p).is_none());
    }
}
