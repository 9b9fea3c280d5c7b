//! The trajectory digest: one 64-bit hash over every robot's position and
//! state at every step, so that two runs can be compared exactly.
//!
//! It folds the raw `f32` bits, so it tells apart runs that differ in the
//! last bit of one coordinate at one step. It is not cryptographic.

use fleet_core::seed::mix64;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Digest::new()
    }
}

impl Digest {
    pub const fn new() -> Digest {
        Digest(0x6a09_e667_f3bc_c908)
    }

    #[inline]
    pub fn word(&mut self, w: u64) {
        self.0 = mix64(self.0 ^ w).rotate_left(17) ^ w;
    }

    pub fn value(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_content_matter() {
        let fold = |ws: &[u64]| {
            let mut d = Digest::new();
            ws.iter().for_each(|&w| d.word(w));
            d.value()
        };
        assert_eq!(fold(&[1, 2]), fold(&[1, 2]));
        assert_ne!(fold(&[1, 2]), fold(&[2, 1]));
        assert_ne!(fold(&[1, 2]), fold(&[1, 3]));
        assert_ne!(fold(&[0]), fold(&[0, 0]));
    }
}
