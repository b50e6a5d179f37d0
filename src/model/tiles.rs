//! MODEL.md §3: the tile coder, tiles3's displacement reduced modulo T (no hashing).

/// A tile layout: for each resolution n, T tilings of an (n+1)×(n+1) grid of
/// tiles over [0, 1]², then one bias feature, always active, at the last index.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub resolutions: Vec<u32>,
    pub tilings: u32,
    /// base(n, 0) of each resolution.
    pub bases: Vec<u32>,
    /// All features, the bias included.
    pub features: usize,
    /// m: active features per state, the bias included.
    pub active: usize,
    /// 3i mod T for each tiling i: tiles3's displacement in dimension 1.
    shift1: Vec<u32>,
    /// base(n, i) = base(n, 0) + i·(n + 1)² for each resolution and tiling, in order.
    tile_base: Vec<u32>,
}

impl Layout {
    pub fn new(resolutions: &[u32], tilings: u32) -> Layout {
        let mut bases = Vec::with_capacity(resolutions.len());
        let mut next = 0u64;
        for &n in resolutions {
            bases.push(next.min(u64::from(u32::MAX)) as u32);
            next += u64::from(tilings) * u64::from(n + 1) * u64::from(n + 1);
        }
        let tile_base = resolutions
            .iter()
            .zip(&bases)
            .flat_map(|(&n, &b)| {
                (0..tilings).map(move |i| b.wrapping_add(i.wrapping_mul((n + 1) * (n + 1))))
            })
            .collect();
        Layout {
            resolutions: resolutions.to_vec(),
            tilings,
            features: (next + 1) as usize,
            active: resolutions.len() * tilings as usize + 1,
            shift1: (0..tilings)
                .map(|i| (3 * u64::from(i) % u64::from(tilings)) as u32)
                .collect(),
            tile_base,
            bases,
        }
    }

    /// Writes the m active features of state `s` (each coordinate in [0, 1]) into
    /// `out`, in increasing order. Tiling i is displaced as tiles3 does, by
    /// i·(2d + 1) in dimension d: c_0 = ⌊(q_0 + i mod T)/T⌋, c_1 = ⌊(q_1 + 3i mod T)/T⌋.
    /// The divisions are done once per resolution (the hot path of every CPU
    /// step): with q = T·⌊q/T⌋ + r, ⌊(q + d)/T⌋ = ⌊q/T⌋ + [r + d ≥ T] for d < T.
    #[inline(always)]
    pub fn active_features(&self, s: [f32; 2], out: &mut [u32]) {
        let t = self.tilings;
        let mut k = 0;
        for &n in &self.resolutions {
            // For s ≥ 0 the cast's truncation is the floor (and a NaN gives 0 both ways).
            // Held to n·T, which s ≤ 1 never exceeds, so that every feature is
            // below `features` whatever s is: the CPU's lazy updates index
            // their records with these unchecked.
            let top = n.saturating_mul(t);
            let q0 = (((s[0] * n as f32) * t as f32) as u32).min(top);
            let q1 = (((s[1] * n as f32) * t as f32) as u32).min(top);
            let (rem0, rem1) = (q0 % t, q1 % t);
            let side = n + 1;
            let origin = (q0 / t) * side + q1 / t;
            let out = &mut out[k..k + t as usize];
            let (base, shift1) = (&self.tile_base[k..k + out.len()], &self.shift1[..out.len()]);
            for i in 0..out.len() {
                // c_0 = ⌊q_0/T⌋ + [r_0 + i ≥ T], c_1 = ⌊q_1/T⌋ + [r_1 + d_1 ≥ T], as masks.
                let step0 = side & 0u32.wrapping_sub(u32::from(rem0 + i as u32 >= t));
                let step1 = u32::from(rem1 + shift1[i] >= t);
                out[i] = base[i] + origin + step0 + step1;
            }
            k += t as usize;
        }
        out[k] = (self.features - 1) as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_layout_sizes() {
        let l = Layout::new(&[5, 8, 12, 20], 25);
        assert_eq!(l.features, 18_176);
        assert_eq!(l.active, 101);
    }

    #[test]
    fn exactly_m_distinct_features_in_range_in_order() {
        let l = Layout::new(&[5, 8, 12, 20], 25);
        let mut out = vec![0u32; l.active];
        for &s0 in &[0.0f32, 0.013, 0.5, 0.77, 1.0] {
            for &s1 in &[0.0f32, 0.31, 0.999, 1.0] {
                l.active_features([s0, s1], &mut out);
                assert!(out.windows(2).all(|w| w[0] < w[1]), "{out:?}");
                assert!((*out.last().unwrap() as usize) < l.features);
                assert_eq!(*out.last().unwrap() as usize, l.features - 1);
            }
        }
    }

    #[test]
    fn every_input_gives_features_in_range() {
        let l = Layout::new(&[5, 8, 12, 20], 25);
        let mut out = vec![0u32; l.active];
        let odd = [
            -1.0,
            -0.0,
            1.0 + f32::EPSILON,
            1.5,
            1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for &a in &odd {
            for &b in odd.iter().chain(&[0.0, 0.5, 1.0]) {
                for s in [[a, b], [b, a]] {
                    l.active_features(s, &mut out);
                    assert!(
                        out.iter().all(|&i| (i as usize) < l.features),
                        "{s:?}: {out:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn tiles3_displacement() {
        // One resolution n = 1, T = 4: q_d = floor(s_d·4), tiling i shifts by i and 3i (mod 4).
        let l = Layout::new(&[1], 4);
        let mut out = vec![0u32; l.active];
        // s = (0.3, 0.6): q = (1, 2).
        l.active_features([0.3, 0.6], &mut out);
        let expect: Vec<u32> = (0..4)
            .map(|i| {
                let c0 = (1 + i % 4) / 4;
                let c1 = (2 + (3 * i) % 4) / 4;
                i * 4 + c0 * 2 + c1
            })
            .chain([16])
            .collect();
        // i=0: (0,0)→0; i=1: (0,(2+3)/4=1)→5; i=2: ((1+2)/4=0,(2+2)/4=1)→9; i=3: ((1+3)/4=1,(2+1)/4=0)→14.
        assert_eq!(expect, vec![0, 5, 9, 14, 16]);
        assert_eq!(out, expect);
    }

    #[test]
    fn the_displacements_equal_tiles3s_divisions() {
        for (resolutions, t) in [
            (vec![5, 8, 12, 20], 25),
            (vec![3], 1),
            (vec![7, 2], 2),
            (vec![4], 3),
        ] {
            let l = Layout::new(&resolutions, t);
            let mut out = vec![0u32; l.active];
            for a in 0..=40 {
                for b in 0..=40 {
                    let s = [a as f32 / 40.0, b as f32 / 40.0];
                    l.active_features(s, &mut out);
                    let mut k = 0;
                    for (r, &n) in resolutions.iter().enumerate() {
                        let q0 = ((s[0] * n as f32) * t as f32).floor() as u32;
                        let q1 = ((s[1] * n as f32) * t as f32).floor() as u32;
                        for i in 0..t {
                            let c0 = (q0 + i % t) / t;
                            let c1 = (q1 + (3 * i) % t) / t;
                            assert_eq!(
                                out[k],
                                l.bases[r] + i * (n + 1) * (n + 1) + c0 * (n + 1) + c1
                            );
                            k += 1;
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn corners_map_to_the_last_tile() {
        let l = Layout::new(&[5], 1);
        let mut out = vec![0u32; l.active];
        l.active_features([1.0, 1.0], &mut out);
        assert_eq!(out, vec![35, 36]);
        l.active_features([0.0, 0.0], &mut out);
        assert_eq!(out, vec![0, 36]);
    }
}
