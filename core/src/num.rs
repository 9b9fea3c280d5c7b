//! Small numeric helpers the arena and the controller share.
//!
//! `f32::floor` and `f32::ceil` are library calls on baseline x86-64 (no
//! SSE4.1); the graze grid rounds a few hundred coordinates per robot and
//! step, so these integer versions keep that off the profile. Exact for
//! `|x| < 2^31`, which every arena coordinate in cells is.

/// How far outside a surface the arena places a body that a move stopped
/// at it. A numerical guard, not a model value: it keeps `f32` rounding from
/// putting a body a hair inside the surface it slid along.
pub const CONTACT_GAP: f32 = 1e-4;

/// A body this close to a surface touches it: avoid-static-obstacle counts
/// it as at the surface, `d = R`, where the model's "d <= R" magnitude
/// applies (model section 3), so that the guard above never decides which
/// branch of the schema acts. Twice the gap, so that rounding in the
/// distance never takes a stopped body out of contact.
pub const CONTACT: f32 = 2.0 * CONTACT_GAP;

/// `x.floor() as i32`.
#[inline]
pub fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    t - (x < t as f32) as i32
}

/// `x.ceil() as i32`.
#[inline]
pub fn ceil_i32(x: f32) -> i32 {
    let t = x as i32;
    t + (x > t as f32) as i32
}

/// The integer nearest to `x` (ties to even), for `|x| <= 2^22`: added to
/// 1.5 * 2^23, `x` is rounded to a whole number in the float's low mantissa
/// bits. Unlike `as i32`, which saturates, a bit cast, so that loops over
/// arrays of these vectorise.
#[inline]
fn nearest_small(x: f32) -> i32 {
    (x + 12_582_912.0).to_bits() as i32 - 0x4B40_0000
}

/// `x.ceil() as i32` for `|x| <= 2^22`, branch-free (it vectorises).
#[inline]
pub fn ceil_small(x: f32) -> i32 {
    let n = nearest_small(x);
    n + (x > n as f32) as i32
}

/// `x.floor() as i32` for `|x| <= 2^22`, branch-free (it vectorises).
#[inline]
pub fn floor_small(x: f32) -> i32 {
    let n = nearest_small(x);
    n - (x < n as f32) as i32
}

/// `LOW_BITS[k]` has the low `k` bits set, `k` in `0..=128`.
pub const LOW_BITS: [u128; 129] = {
    let mut t = [0u128; 129];
    let mut k = 1;
    while k <= 128 {
        t[k] = if k == 128 { u128::MAX } else { (1u128 << k) - 1 };
        k += 1;
    }
    t
};

/// Bits `first..end` set (empty when `end <= first`); both in `0..=128`.
/// Branch-free: for `end <= first` the low `end` bits lie within the low
/// `first`, so the difference is empty.
#[inline]
pub fn bit_span(first: usize, end: usize) -> u128 {
    LOW_BITS[end] & !LOW_BITS[first]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_spans() {
        assert_eq!(bit_span(0, 0), 0);
        assert_eq!(bit_span(2, 5), 0b11100);
        assert_eq!(bit_span(5, 2), 0);
        assert_eq!(bit_span(0, 128), u128::MAX);
        assert_eq!(bit_span(127, 128), 1u128 << 127);
    }

    #[test]
    fn match_the_library() {
        for k in -2000..2000 {
            let x = k as f32 * 0.37;
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_i32(x), x.ceil() as i32, "{x}");
        }
        for x in [-1.0f32, 0.0, -0.0, 1.0, 2.5, -2.5, 1e-7, -1e-7] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_i32(x), x.ceil() as i32, "{x}");
        }
    }

    #[test]
    fn small_roundings_match_the_library() {
        let edge = (1 << 22) as f32;
        let mut xs = vec![0.0f32, -0.0, 0.5, -0.5, 1.5, -1.5, 1e-7, -1e-7, edge, -edge, edge - 0.5, 0.5 - edge];
        xs.extend((-3000..3000).map(|k| k as f32 * 0.37));
        // Every float near the integers and half-integers of a window's span.
        for k in -200..200 {
            let c = k as f32 * 0.5;
            let (mut lo, mut hi) = (c, c);
            for _ in 0..4 {
                (lo, hi) = (lo.next_down(), hi.next_up());
                xs.extend([lo, hi]);
            }
        }
        for x in xs {
            assert_eq!(floor_small(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_small(x), x.ceil() as i32, "{x}");
        }
    }
}
