//! Seed derivation and the deterministic hashes every process shares.
//!
//! A run's randomness comes from one base seed. Each independent stream (the
//! obstacles of a world, its attractors, each robot's noise) gets its own
//! ChaCha8 generator, seeded by mixing the base seed with the stream's tags,
//! so that adding robots or changing the communication level never shifts
//! another stream. The radio's drop decisions are a pure hash, not a stream,
//! so that they do not depend on the order in which messages are read.

/// Tags that name the independent random streams of a run.
pub mod stream {
    pub const OBSTACLES: u64 = 0x6f62_7374; // "obst"
    pub const ATTRACTORS: u64 = 0x6174_7472; // "attr"
    pub const NOISE: u64 = 0x6e6f_6973; // "nois"
    pub const RADIO: u64 = 0x7261_6469; // "radi"
    pub const KILLS: u64 = 0x6b69_6c6c; // "kill"
}

/// The splitmix64 finaliser: a bijective, well-mixing map on u64.
#[inline]
pub const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Mix a sequence of words into one seed (order matters).
#[inline]
pub fn derive(words: &[u64]) -> u64 {
    let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
    for &w in words {
        h = mix64(h ^ w).wrapping_add(0x9e37_79b9_7f4a_7c15);
    }
    mix64(h)
}

/// The seed of one robot's noise generator: base seed, run index, robot id,
/// and incarnation (0 for the robot's first agent; a restarted agent draws a
/// fresh stream).
pub fn robot_noise(seed: u64, run: u32, robot: u32, incarnation: u32) -> u64 {
    if incarnation == 0 {
        derive(&[seed, run as u64, stream::NOISE, robot as u64])
    } else {
        derive(&[seed, run as u64, stream::NOISE, robot as u64, incarnation as u64])
    }
}

/// A uniform number in `[0, 1)` from (seed, step, sender, receiver): decides
/// whether the radio drops that message for that receiver.
#[inline]
pub fn drop_draw(seed: u64, step: u32, sender: u32, receiver: u32) -> f64 {
    let h = derive(&[seed, stream::RADIO, step as u64, ((sender as u64) << 32) | receiver as u64]);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_distinct_and_stable() {
        assert_ne!(robot_noise(1, 0, 0, 0), robot_noise(1, 0, 1, 0));
        assert_ne!(robot_noise(1, 0, 0, 0), robot_noise(1, 1, 0, 0));
        assert_ne!(robot_noise(1, 0, 0, 0), robot_noise(1, 0, 0, 1));
        assert_eq!(robot_noise(7, 3, 2, 0), robot_noise(7, 3, 2, 0));
        assert_ne!(derive(&[1, 2, 3]), derive(&[3, 2, 1]));
        // Pinned: a change of the derivation changes every world and run
        // ever recorded, so it must not go unnoticed.
        assert_eq!(derive(&[1, 2, 3]), PINNED);
    }

    const PINNED: u64 = 8_946_099_157_182_655_218;

    #[test]
    fn drop_draw_is_uniform_enough() {
        let n = 20_000;
        let below = (0..n).filter(|&i| drop_draw(5, i, 1, 2) < 0.25).count();
        let share = below as f64 / n as f64;
        assert!((share - 0.25).abs() < 0.02, "share {share}");
        assert!((0..1000).all(|i| (0.0..1.0).contains(&drop_draw(9, i, 3, 4))));
    }
}
