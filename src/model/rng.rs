//! MODEL.md §7: the counter-based generator, Philox4x32-10 of Random123.
//!
//! Every draw is a pure function of (trial seed, step, purpose, index), so
//! any backend, batch size or shard reproduces the same numbers. The
//! integer part is bit-identical on every backend; the conversions to
//! floating point use only exactly rounded operations except `ln`, `sin`
//! and `cos` in [`normal_pair`]. On the CPU these are the polynomials below,
//! written so that the compiler vectorises them, so that both CPU backends
//! draw the same normals bit for bit; the GPU's builtins may differ from
//! them in the last bits.

use super::fused::{mad_as, on};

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
    /// How late a feedback arrives within the jitter (TRAINERS.md §A).
    FeedbackDelay = 7,
    /// Which feedback a noisy trainer believes correct (TRAINERS.md §E).
    FeedbackNoise = 8,
    /// Whether the trainer's attention changes after a step (TRAINERS.md §E).
    Attention = 9,
}

impl Purpose {
    /// Every purpose with its WGSL name.
    const ALL: [(&'static str, Purpose); 9] = [
        ("POLICY", Purpose::Policy),
        ("EMG", Purpose::Emg),
        ("FEEDBACK_GIVEN", Purpose::FeedbackGiven),
        ("FEEDBACK_CORRECT", Purpose::FeedbackCorrect),
        ("CALIBRATION", Purpose::Calibration),
        ("TRIAL_SEED", Purpose::TrialSeed),
        ("FEEDBACK_DELAY", Purpose::FeedbackDelay),
        ("FEEDBACK_NOISE", Purpose::FeedbackNoise),
        ("ATTENTION", Purpose::Attention),
    ];
}

/// The WGSL constants of shaders/rng.wgsl: Philox's multipliers and Weyl
/// increments, and each purpose's number as `PURPOSE_*`.
pub fn wgsl_constants() -> String {
    let philox = [("M0", M0), ("M1", M1), ("W0", W0), ("W1", W1)];
    let philox = philox
        .iter()
        .map(|(name, x)| format!("const PHILOX_{name}: u32 = {x:#010X}u;\n"));
    let purposes = Purpose::ALL
        .iter()
        .map(|(name, p)| format!("const PURPOSE_{name}: u32 = {}u;\n", *p as u32));
    philox.chain(purposes).collect()
}

#[inline]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = u64::from(a) * u64::from(b);
    ((p >> 32) as u32, p as u32)
}

/// Philox4x32 with 10 rounds, exactly as Random123's `philox4x32_R(10, ctr, key)`.
#[inline(always)]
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

/// ln x for a positive, normal x, within 2 ulp: x = 2^e·m with m in
/// [√½, √2), and ln m = 2·atanh z, z = (m − 1)/(m + 1), |z| ≤ 0.172, by its
/// series to z⁹ (the next term is below 1e-9 of the result). Branch-free,
/// so a loop of them vectorises.
#[inline]
pub fn ln(x: f32) -> f32 {
    if on() {
        ln_as::<true>(x)
    } else {
        ln_as::<false>(x)
    }
}

/// `ln`, its multiply-adds fused when `F` (`fused`).
#[inline(always)]
fn ln_as<const F: bool>(x: f32) -> f32 {
    let bits = x.to_bits();
    let m = f32::from_bits((bits & 0x007F_FFFF) | 0x3F80_0000);
    let big = m > std::f32::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let e = ((bits >> 23) as i32 - 127 + i32::from(big)) as f32;
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let mad = mad_as::<F>;
    let series = mad(
        z2,
        mad(
            z2,
            mad(z2, mad(z2, 1.0 / 9.0, 1.0 / 7.0), 1.0 / 5.0),
            1.0 / 3.0,
        ),
        1.0,
    );
    mad(e, std::f32::consts::LN_2, 2.0 * z * series)
}

/// (sin πx, cos πx) for x in [−1, 1], within 2 ulp: x = q/2 + y with
/// |y| ≤ ¼, Taylor polynomials of sin πy (to y⁹) and cos πy (to y¹⁰), then
/// the quadrant q. Branch-free, so a loop of them vectorises. Its
/// multiply-adds fused when `F` (`fused`); `normal_pair` chooses.
#[inline(always)]
fn sin_cos_pi_as<const F: bool>(x: f32) -> (f32, f32) {
    use std::f64::consts::PI;
    // q = round(2x), by truncating a positive number (no SSE4.1 needed).
    let q = (2.0 * x + 2.5) as i32 - 2;
    let y = x - 0.5 * q as f32;
    let y2 = y * y;
    const S: [f32; 5] = [
        PI as f32,
        (-PI * PI * PI / 6.0) as f32,
        (PI * PI * PI * PI * PI / 120.0) as f32,
        (-PI * PI * PI * PI * PI * PI * PI / 5040.0) as f32,
        (PI * PI * PI * PI * PI * PI * PI * PI * PI / 362_880.0) as f32,
    ];
    const C: [f32; 5] = [
        (-PI * PI / 2.0) as f32,
        (PI * PI * PI * PI / 24.0) as f32,
        (-PI * PI * PI * PI * PI * PI / 720.0) as f32,
        (PI * PI * PI * PI * PI * PI * PI * PI / 40_320.0) as f32,
        (-PI * PI * PI * PI * PI * PI * PI * PI * PI * PI / 3_628_800.0) as f32,
    ];
    let mad = mad_as::<F>;
    let sin = y * mad(y2, mad(y2, mad(y2, mad(y2, S[4], S[3]), S[2]), S[1]), S[0]);
    let cos = mad(
        y2,
        mad(y2, mad(y2, mad(y2, mad(y2, C[4], C[3]), C[2]), C[1]), C[0]),
        1.0,
    );
    // Quadrant n = q mod 4: (s, c), (c, −s), (−s, −c), (−c, s).
    let n = q & 3;
    let (s, c) = if n & 1 == 1 { (cos, sin) } else { (sin, cos) };
    let s = if n & 2 == 2 { -s } else { s };
    let c = if n == 1 || n == 2 { -c } else { c };
    (s, c)
}

/// Two independent N(0, 1) numbers from two words (Box–Muller) with the
/// angle π(2u − 1) in (−π, π]; 2u − 1 is exact in f32.
#[inline]
pub fn normal_pair(w0: u32, w1: u32) -> (f32, f32) {
    if on() {
        normal_pair_as::<true>(w0, w1)
    } else {
        normal_pair_as::<false>(w0, w1)
    }
}

#[inline(always)]
fn normal_pair_as<const F: bool>(w0: u32, w1: u32) -> (f32, f32) {
    let r = (-2.0 * ln_as::<F>(uniform(w0))).sqrt();
    let (sin, cos) = sin_cos_pi_as::<F>(2.0 * uniform(w1) - 1.0);
    (r * cos, r * sin)
}

/// Four N(0, 1) numbers from one Philox block.
#[inline]
pub fn normal4(w: [u32; 4]) -> [f32; 4] {
    let (a, b) = normal_pair(w[0], w[1]);
    let (c, d) = normal_pair(w[2], w[3]);
    [a, b, c, d]
}

/// Philox4x32-10 on `L` counters at once, lane by lane, so that the
/// compiler can vectorise the rounds; each lane equals [`philox4x32_10`].
#[inline(always)]
pub fn philox4x32_10_lanes<const L: usize>(ctr: [[u32; 4]; L], key: [u32; 2]) -> [[u32; 4]; L] {
    let mut c: [[u32; L]; 4] = std::array::from_fn(|w| std::array::from_fn(|l| ctr[l][w]));
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(W0), k[1].wrapping_add(W1)];
        }
        for l in 0..L {
            let p0 = u64::from(M0) * u64::from(c[0][l]);
            let p1 = u64::from(M1) * u64::from(c[2][l]);
            let next = [
                (p1 >> 32) as u32 ^ c[1][l] ^ k[0],
                p1 as u32,
                (p0 >> 32) as u32 ^ c[3][l] ^ k[1],
                p0 as u32,
            ];
            for w in 0..4 {
                c[w][l] = next[w];
            }
        }
    }
    std::array::from_fn(|l| std::array::from_fn(|w| c[w][l]))
}

/// The N(0, 1) numbers of the `B` blocks from `index` on, in order: each
/// block's four, drawn together so that the generator's rounds and the
/// Box–Muller pairs run side by side.
#[inline(always)]
pub fn normals<const B: usize, const N: usize>(
    key: [u32; 2],
    step: u32,
    purpose: Purpose,
    index: u32,
) -> [f32; N] {
    const { assert!(N == 4 * B, "four normals per block") };
    let p = purpose as u32;
    let blocks =
        philox4x32_10_lanes::<B>(std::array::from_fn(|b| [step, p, index + b as u32, 0]), key);
    let w: [u32; N] = std::array::from_fn(|i| blocks[i / 4][i % 4]);
    if on() {
        box_muller::<N, true>(w)
    } else {
        box_muller::<N, false>(w)
    }
}

/// The N/2 pairs of `normal_pair` from N words, side by side.
#[inline(always)]
fn box_muller<const N: usize, const F: bool>(w: [u32; N]) -> [f32; N] {
    let mut out = [0.0f32; N];
    for k in 0..N / 2 {
        (out[2 * k], out[2 * k + 1]) = normal_pair_as::<F>(w[2 * k], w[2 * k + 1]);
    }
    out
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
    fn lanes_equal_the_scalar_generator() {
        let ctr = [
            [1, 2, 3, 4],
            [u32::MAX, 0, 7, 9],
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
        ];
        let key = [0xa4093822, 0x299f31d0];
        let lanes = philox4x32_10_lanes(ctr, key);
        for (c, l) in ctr.iter().zip(lanes) {
            assert_eq!(philox4x32_10(*c, key), l);
        }
        let many: [f32; 12] = normals::<3, 12>(key, 5, Purpose::Emg, 6);
        let one_by_one: Vec<f32> = (6..9)
            .flat_map(|i| normal4(draw(key, 5, Purpose::Emg, i)))
            .collect();
        assert_eq!(many.to_vec(), one_by_one);
    }

    /// ULPs between two finite floats of the same sign.
    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    #[test]
    fn ln_is_within_two_ulp() {
        // Every uniform the generator can give: (k + 1)·2⁻²⁴ for k < 2²⁴, sampled.
        for k in (0..1u32 << 24).step_by(97).chain([0, 1, (1 << 24) - 1]) {
            let u = uniform(k << 8);
            let exact = f64::from(u).ln() as f32;
            if exact == 0.0 {
                assert_eq!(ln(u), 0.0);
                continue;
            }
            assert!(ulps(ln(u), exact) <= 2, "ln({u}) = {} vs {exact}", ln(u));
        }
    }

    #[test]
    fn sin_cos_pi_is_within_two_ulp() {
        for k in 0..=1u32 << 20 {
            let x = -1.0 + k as f32 * (2.0 / (1 << 20) as f32);
            let (s, c) = sin_cos_pi_as::<false>(x);
            let angle = std::f64::consts::PI * f64::from(x);
            for (got, exact) in [(s, angle.sin()), (c, angle.cos())] {
                // Near a zero the bound is absolute: a few ulp of 1.
                let ok = if exact.abs() < 1e-3 {
                    (f64::from(got) - exact).abs() < 3e-7
                } else {
                    ulps(got, exact as f32) <= 2
                };
                assert!(ok, "x = {x}: {got} vs {exact}");
            }
        }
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
