//! MODEL.md §7: the counter-based generator, Philox4x32-10 of Random123.
//!
//! Every draw is a pure function of (trial seed, step, purpose, index), so
//! any backend, batch size or shard reproduces the same numbers. The
//! integer part is bit-identical on every backend; the conversions to
//! floating point below use only exactly rounded operations except
//! `ln`, `sqrt`, `sin`, `cos` in [`normal_pair`], where the GPU may differ
//! in the last bits.

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// The purpose of a draw: the second word of the counter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Purpose {
    /// Policy noise a ~ N(μ, σ²) (§4).
    Policy = 1,
    /// The EMG's raw samples during learning (§2).
    Emg = 2,
    /// Whether the human gives feedback this step (§5).
    FeedbackGiven = 3,
    /// Whether that feedback is correct (§5).
    FeedbackCorrect = 4,
    /// The EMG's raw samples during the calibration run (§2).
    Calibration = 5,
    /// Deriving a trial's seed from the sweep seed (§7).
    TrialSeed = 6,
}

#[inline]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = u64::from(a) * u64::from(b);
    ((p >> 32) as u32, p as u32)
}

/// Philox4x32 with 10 rounds, exactly as Random123's `philox4x32_R(10, ctr, key)`.
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = ctr;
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

/// A trial's key: its 64-bit seed split low word first.
#[inline]
pub fn key_of(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Four random words for `(step, purpose, index)` of the trial keyed by `key`.
#[inline]
pub fn draw(key: [u32; 2], step: u32, purpose: Purpose, index: u32) -> [u32; 4] {
    philox4x32_10([step, purpose as u32, index, 0], key)
}

/// A uniform number in (0, 1]: the top 24 bits, plus one, times 2⁻²⁴.
/// Exact in f32, never 0, so `ln` is always finite.
#[inline]
pub fn uniform(word: u32) -> f32 {
    ((word >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// Two independent N(0, 1) numbers from two words (Box–Muller). The angle
/// π(2u − 1) lies in (−π, π], where WGSL bounds the error of sin and cos;
/// 2u − 1 is exact in f32.
#[inline]
pub fn normal_pair(w0: u32, w1: u32) -> (f32, f32) {
    let r = (-2.0 * uniform(w0).ln()).sqrt();
    let angle = std::f32::consts::PI * (2.0 * uniform(w1) - 1.0);
    (r * angle.cos(), r * angle.sin())
}

/// Four N(0, 1) numbers from one Philox block.
#[inline]
pub fn normal4(w: [u32; 4]) -> [f32; 4] {
    let (a, b) = normal_pair(w[0], w[1]);
    let (c, d) = normal_pair(w[2], w[3]);
    [a, b, c, d]
}

/// MODEL.md §7: a trial's seed depends only on the sweep seed and its trial id.
pub fn trial_seed(sweep_seed: u64, trial_id: u64) -> u64 {
    let w = philox4x32_10(
        [
            trial_id as u32,
            (trial_id >> 32) as u32,
            Purpose::TrialSeed as u32,
            0,
        ],
        key_of(sweep_seed),
    );
    u64::from(w[0]) | (u64::from(w[1]) << 32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123's `kat_vectors` for philox4x32_10.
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
    fn uniform_bounds() {
        assert_eq!(uniform(0), 1.0 / 16_777_216.0);
        assert_eq!(uniform(u32::MAX), 1.0);
    }

    #[test]
    fn normals_have_unit_moments() {
        let n = 50_000u32;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            for z in normal4(draw([7, 9], i, Purpose::Emg, 0)) {
                s += f64::from(z);
                s2 += f64::from(z) * f64::from(z);
            }
        }
        let count = f64::from(4 * n);
        let mean = s / count;
        let var = s2 / count - mean * mean;
        // Standard errors: 1/sqrt(200 000) ≈ 0.0022 for the mean, ≈ 0.0032 for the variance.
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
    }

    #[test]
    fn trial_seeds_differ_and_are_stable() {
        assert_eq!(trial_seed(2017, 5), trial_seed(2017, 5));
        assert_ne!(trial_seed(2017, 5), trial_seed(2017, 6));
        assert_ne!(trial_seed(2017, 5), trial_seed(2018, 5));
    }
}
