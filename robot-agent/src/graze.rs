//! What a grazing robot reads from the graze window of its perception slice:
//! the nearest ungrazed cell, whether ungrazed ground lies ahead within the
//! swath, and whether any lies close around it. Queries work on whole rows of
//! bits; a cell outside the window (beyond the sensor range) reads as grazed,
//! since nothing beyond range is revealed.

use fleet_services::num::{bit_span, ceil_i32, floor_i32};
use fleet_services::wire::{GRAZE_WINDOW, Perception};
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

    #[inline]
    fn col_centre_x(&self, c: i32) -> f32 {
        (self.origin[0] as f32 + c as f32 + 0.5) * self.cell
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
        let col_f = from.x / self.cell - 0.5 - self.origin[0] as f32;
        let k = floor_i32(col_f).clamp(-1, GRAZE_WINDOW as i32 - 1);
        let mut best: Option<(f32, Vec2)> = None;
        for r in 0..GRAZE_WINDOW {
            let bits = row_bits(self.p, r);
            if bits == 0 {
                continue;
            }
            let dy = self.row_centre_y(r) - from.y;
            if best.is_some_and(|(d2, _)| dy * dy >= d2) {
                continue;
            }
            // Nearest set bit at or left of column k, and right of it.
            let left_mask = if k < 0 {
                0
            } else if k >= 127 {
                u128::MAX
            } else {
                (1u128 << (k + 1)) - 1
            };
            let mut candidates = [None, None];
            let left = bits & left_mask;
            if left != 0 {
                candidates[0] = Some(127 - left.leading_zeros() as i32);
            }
            let right = bits & !left_mask;
            if right != 0 {
                candidates[1] = Some(right.trailing_zeros() as i32);
            }
            for c in candidates.into_iter().flatten() {
                let q = Vec2::new(self.col_centre_x(c), self.row_centre_y(r));
                let d2 = q.distance_squared(from);
                if best.is_none_or(|(b, _)| d2 < b) {
                    best = Some((d2, q));
                }
            }
        }
        best.map(|(_, q)| q)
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
    pub fn any_ahead(&self, from: Vec2, heading: Vec2, half_swath: f32, range: f32) -> bool {
        let h = heading.normalize_or_zero();
        if h == Vec2::ZERO {
            return false;
        }
        let end = from + h * range;
        let reach = half_swath * h.x.abs() + 1e-3;
        self.rows_between(from.y.min(end.y) - reach, from.y.max(end.y) + reach).any(|r| {
            let bits = row_bits(self.p, r);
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

    #[test]
    fn no_window_no_view() {
        let p = Perception::EMPTY;
        assert!(GrazeView::new(&p).is_none());
    }
}
