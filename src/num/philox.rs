//! Philox4x32-10 (Salmon, Moraes, Dror & Shaw, SC'11): a counter-based generator, so a draw is a
//! pure function of (key, counter). The CPU paths and `shaders/philox.wgsl` compute the same
//! 32-bit words from (instance seed, step, block); the shader's copy splits the 32 x 32 -> 64
//! multiplications into 16-bit halves because WGSL has no u64.

/// The round multipliers (Salmon et al.'s PHILOX_M4x32_0 and _1).
pub const M0: u32 = 0xD251_1F53;
pub const M1: u32 = 0xCD9E_8D57;
/// The Weyl key increments (PHILOX_W32_0 and _1: the golden ratio and sqrt(3) - 1).
pub const W0: u32 = 0x9E37_79B9;
pub const W1: u32 = 0xBB67_AE85;

#[inline(always)]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = a as u64 * b as u64;
    ((p >> 32) as u32, p as u32)
}

/// The four words Philox4x32 with 10 rounds produces for a counter and a key.
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(W0), k[1].wrapping_add(W1)];
        }
        let (hi0, lo0) = mulhilo(M0, c[0]);
        let (hi1, lo1) = mulhilo(M1, c[2]);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// A uniform draw in (0, 1) from the top 24 bits of a word (never 0, so its log is finite).
#[inline]
pub fn open_unit(word: u32) -> f64 {
    ((word >> 8) as f64 + 0.5) * (1.0 / 16_777_216.0)
}

/// Four standard normal draws from one Philox block (Box-Muller on two pairs of words).
pub fn normals4(counter: [u32; 4], key: [u32; 2]) -> [f64; 4] {
    let w = philox4x32_10(counter, key);
    let pair = |a: u32, b: u32| {
        let r = (-2.0 * open_unit(a).ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * open_unit(b)).sin_cos();
        (r * c, r * s)
    };
    let (n0, n1) = pair(w[0], w[1]);
    let (n2, n3) = pair(w[2], w[3]);
    [n0, n1, n2, n3]
}

/// The key of a 64-bit seed.
pub fn key_of(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123's published known-answer vectors (its test suite's `kat_vectors` file).
    #[test]
    fn known_answers() {
        assert_eq!(
            philox4x32_10([0; 4], [0; 2]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn normals_have_unit_moments() {
        let n = 50_000u32;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for i in 0..n {
            for v in normals4([i, 7, 0, 0], key_of(42)) {
                s1 += v;
                s2 += v * v;
                s4 += v * v * v * v;
            }
        }
        let m = 4.0 * n as f64;
        // Sampling errors: sd(mean) = 1/sqrt(m), sd(var) = sqrt(2/m), sd(4th) = sqrt(96/m).
        assert!((s1 / m).abs() < 5.0 / m.sqrt(), "mean {}", s1 / m);
        assert!(
            (s2 / m - 1.0).abs() < 5.0 * (2.0 / m).sqrt(),
            "var {}",
            s2 / m
        );
        assert!(
            (s4 / m - 3.0).abs() < 5.0 * (96.0 / m).sqrt(),
            "kurt {}",
            s4 / m
        );
    }

    #[test]
    fn open_unit_stays_inside() {
        assert!(open_unit(0) > 0.0);
        assert!(open_unit(u32::MAX) < 1.0);
    }
}
