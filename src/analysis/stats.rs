//! The statistics `summarize` reports: Welch's two-sample t-test and the
//! paired t-test, their rank counterparts (Mann–Whitney's U and Wilcoxon's
//! signed-rank test), Holm's correction for testing many cells against one
//! control, medians, bootstrap intervals, and the probability of
//! improvement.

use rand::{RngCore, SeedableRng};
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// Welch's t-test of `a` against `b`: (t, degrees of freedom, two-sided p).
/// `None` when either sample has fewer than two values or no spread.
pub fn welch(a: &[f64], b: &[f64]) -> Option<(f64, f64, f64)> {
    let ((Some(ma), Some(sa)), (Some(mb), Some(sb))) = (mean_sem(a), mean_sem(b)) else {
        return None;
    };
    let (va, vb) = (sa * sa, sb * sb);
    if va + vb == 0.0 {
        return None;
    }
    let t = (ma - mb) / (va + vb).sqrt();
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    Some((t, df, student_two_sided(t, df)))
}

/// The paired t-test of differences `d` against 0: (t, degrees of
/// freedom, two-sided p). `None` with fewer than two or no spread.
pub fn paired_t(d: &[f64]) -> Option<(f64, f64, f64)> {
    let (Some(m), Some(s)) = mean_sem(d) else {
        return None;
    };
    if s == 0.0 || !s.is_finite() {
        return None;
    }
    let (t, df) = (m / s, d.len() as f64 - 1.0);
    Some((t, df, student_two_sided(t, df)))
}

/// Mann–Whitney's U test of `a` against `b` (Wilcoxon's rank-sum test),
/// by the normal approximation with the tie correction and a continuity
/// correction of ½ (scipy's `mannwhitneyu(method="asymptotic")`):
/// (U of `a`, two-sided p). +∞ ranks above every finite value (a diverged
/// trial under `--failures worst`). `None` where a sample is empty or every
/// value ties.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let all: Vec<f64> = a.iter().chain(b).copied().collect();
    let (ranks, ties) = ranks(&all);
    let r1: f64 = ranks[..a.len()].iter().sum();
    let u1 = r1 - n1 * (n1 + 1.0) / 2.0;
    let n = n1 + n2;
    let var = n1 * n2 / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)));
    if var <= 0.0 {
        return None;
    }
    let u = u1.max(n1 * n2 - u1);
    // U ≥ n₁n₂/2, so z ≥ −½/σ: a z below 0 (U at its mean) is p = 1.
    let z = (u - n1 * n2 / 2.0 - 0.5).max(0.0) / var.sqrt();
    Some((u1, normal_two_sided(z)))
}

/// Wilcoxon's signed-rank test of differences `d` against 0, zero
/// differences dropped, by the normal approximation with the tie and
/// continuity corrections (scipy's `wilcoxon(zero_method="wilcox",
/// correction=True, method="approx")`): (T, the smaller signed rank sum,
/// two-sided p). `None` where no difference is left or all tie.
pub fn wilcoxon(d: &[f64]) -> Option<(f64, f64)> {
    let d: Vec<f64> = d.iter().copied().filter(|&x| x != 0.0).collect();
    if d.is_empty() {
        return None;
    }
    let n = d.len() as f64;
    let magnitudes: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    let (ranks, ties) = ranks(&magnitudes);
    let plus: f64 = d
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x > 0.0)
        .map(|(_, r)| r)
        .sum();
    let t = plus.min(n * (n + 1.0) / 2.0 - plus);
    let mean = n * (n + 1.0) / 4.0;
    let var = n * (n + 1.0) * (2.0 * n + 1.0) / 24.0 - ties / 48.0;
    if var <= 0.0 {
        return None;
    }
    let z = (t - mean + 0.5 * f64::from(t < mean)) / var.sqrt();
    Some((t, normal_two_sided(z)))
}

/// The ranks of `xs` from 1, ties at their average rank, and the ties'
/// Σ(t³ − t) over each group of t equal values.
fn ranks(xs: &[f64]) -> (Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&i, &j| xs[i].total_cmp(&xs[j]));
    let mut ranks = vec![0.0; xs.len()];
    let mut ties = 0.0;
    let mut start = 0;
    while start < order.len() {
        let end = start
            + order[start..]
                .iter()
                .take_while(|&&k| xs[k] == xs[order[start]])
                .count();
        let rank = (start + end + 1) as f64 / 2.0;
        for &k in &order[start..end] {
            ranks[k] = rank;
        }
        let t = (end - start) as f64;
        ties += t * t * t - t;
        start = end;
    }
    (ranks, ties)
}

/// P(|Z| ≥ |z|) for a standard normal Z.
fn normal_two_sided(z: f64) -> f64 {
    let normal = Normal::new(0.0, 1.0).expect("the standard normal");
    (2.0 * normal.sf(z.abs())).clamp(0.0, 1.0)
}

/// The `q`-quantile of sorted values, interpolated linearly between the two
/// nearest (numpy's default); `None` for none.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let at = q * last as f64;
    let (i, f) = (at.floor() as usize, at.fract());
    let next = sorted[(i + 1).min(last)];
    // (Equal neighbours, +∞ included, are their value.)
    Some(match f == 0.0 || next == sorted[i] {
        true => sorted[i],
        false => sorted[i] + (next - sorted[i]) * f,
    })
}

/// The median of `xs` (+∞ counts as the largest value).
pub fn median(xs: &[f64]) -> Option<f64> {
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile(&sorted, 0.5)
}

/// The interquartile mean: the mean of the middle half of `xs` once
/// sorted, ⌊n/4⌋ values cut from each end (scipy's `trim_mean(xs, 0.25)`,
/// rliable's IQM). NaN where nothing is left.
pub fn iqm(xs: &[f64]) -> f64 {
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    let middle = &sorted[cut..sorted.len() - cut];
    middle.iter().sum::<f64>() / middle.len() as f64
}

/// Bootstrap resamples of an interval.
pub const RESAMPLES: usize = 2000;

/// A 95 % percentile bootstrap interval of the mean of `xs` (independent
/// values), from `RESAMPLES` resamples drawn with a generator seeded by
/// `seed`, so an interval is the same on every run. `None` with fewer than
/// two values, or an infinite one (a mean over a diverged trial counted as
/// the worst has none).
pub fn bootstrap_mean(xs: &[f64], seed: u64) -> Option<(f64, f64)> {
    if xs.len() < 2 || xs.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = xs.len() as u64;
    // An index from each half of a word, by multiply-shift (Lemire): its
    // bias, below n/2³², is nothing beside the bootstrap's own noise.
    let index = |half: u64| (((half & 0xffff_ffff) * n) >> 32) as usize;
    let mut means: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            let mut sum = 0.0;
            for _ in 0..xs.len() / 2 {
                let w = rng.next_u64();
                sum += xs[index(w)] + xs[index(w >> 32)];
            }
            if xs.len() % 2 == 1 {
                sum += xs[index(rng.next_u64())];
            }
            sum / xs.len() as f64
        })
        .collect();
    Some((
        selected_quantile(&mut means, 0.025),
        selected_quantile(&mut means, 0.975),
    ))
}

/// A 95 % percentile bootstrap interval of `statistic` over `samples`, each
/// resampled on its own (two samples compared, or one), `RESAMPLES` times
/// from a generator seeded by `seed`. `None` where a sample has fewer than
/// two values or an infinite one, or the statistic is not finite.
pub fn bootstrap(
    samples: &[&[f64]],
    seed: u64,
    statistic: impl Fn(&[Vec<f64>]) -> f64,
) -> Option<(f64, f64)> {
    if samples
        .iter()
        .any(|s| s.len() < 2 || s.iter().any(|x| !x.is_finite()))
    {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut draws: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            let drawn: Vec<Vec<f64>> = samples.iter().map(|s| resample(s, &mut rng)).collect();
            statistic(&drawn)
        })
        .collect();
    if draws.iter().any(|d| !d.is_finite()) {
        return None;
    }
    Some((
        selected_quantile(&mut draws, 0.025),
        selected_quantile(&mut draws, 0.975),
    ))
}

/// `xs` resampled with replacement, an index a draw by multiply-shift.
pub fn resample(xs: &[f64], rng: &mut impl RngCore) -> Vec<f64> {
    let n = xs.len() as u64;
    (0..xs.len())
        .map(|_| xs[((rng.next_u32() as u64 * n) >> 32) as usize])
        .collect()
}

/// P(x < y) for one draw of each, ties counted ½: Mann–Whitney's
/// U/(n_x·n_y), the probability of improvement where lower is better.
pub fn below(x: &[f64], y: &[f64]) -> f64 {
    let mut count = 0.0;
    for a in x {
        for b in y {
            count += match a.total_cmp(b) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            };
        }
    }
    count / (x.len() * y.len()) as f64
}

/// [`quantile`] of values not yet sorted, by selecting the two nearest
/// rather than sorting them all.
fn selected_quantile(xs: &mut [f64], q: f64) -> f64 {
    let at = q * (xs.len() - 1) as f64;
    let (i, f) = (at.floor() as usize, at.fract());
    let (_, &mut lower, above) = xs.select_nth_unstable_by(i, f64::total_cmp);
    match above.iter().copied().min_by(f64::total_cmp) {
        Some(next) if f > 0.0 && next != lower => lower + (next - lower) * f,
        _ => lower,
    }
}

/// P(|T| ≥ |t|) for Student's t with `df` > 0 degrees of freedom.
pub fn student_two_sided(t: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |d| (2.0 * d.sf(t.abs())).clamp(0.0, 1.0))
}

/// Holm's step-down adjustment of p-values, in their given order.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// Mean and standard error of the mean (sample standard deviation / √n);
/// with an infinite value (a diverged trial counted as the worst), the
/// mean is +∞ and there is no standard error.
pub fn mean_sem(xs: &[f64]) -> (Option<f64>, Option<f64>) {
    if xs.is_empty() {
        return (None, None);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 || !mean.is_finite() {
        return (Some(mean), None);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (Some(mean), Some((var / n).sqrt()))
}

/// The two-sample Kolmogorov–Smirnov statistic and its asymptotic p-value.
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() || b.is_empty() {
        return (0.0, 1.0);
    }
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    let ne = (a.len() * b.len()) as f64 / (a.len() + b.len()) as f64;
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    // Q_KS(λ) = 2 Σ (−1)^{k−1} exp(−2k²λ²).
    let p: f64 = if lambda < 1e-3 {
        1.0
    } else {
        (1..=100)
            .map(|k| {
                let k = k as f64;
                2.0 * (-1f64).powf(k - 1.0) * (-2.0 * k * k * lambda * lambda).exp()
            })
            .sum()
    };
    (d, p.clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ks_distinguishes() {
        let a: Vec<f64> = (0..200).map(|i| i as f64 / 200.0).collect();
        let shifted: Vec<f64> = a.iter().map(|x| x + 0.5).collect();
        assert!(super::ks_two_sample(&a, &a).1 > 0.99);
        assert!(super::ks_two_sample(&a, &shifted).1 < 1e-6);
    }

    use super::*;

    #[test]
    fn the_interquartile_mean_is_scipys_trim_mean_of_a_quarter() {
        // scipy.stats.trim_mean(range(1, 10) + [100], 0.25) = 5.5.
        let xs = [100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        assert_eq!(iqm(&xs), 5.5);
        assert_eq!(iqm(&[2.0, 1.0, 3.0]), 2.0);
    }

    #[test]
    fn student_t_matches_tables() {
        // Two-sided p-values from standard tables.
        for (t, df, p) in [
            (2.228, 10.0, 0.05),
            (2.0, 10.0, 0.07339),
            (1.0, 5.0, 0.36322),
            (12.706, 1.0, 0.05),
            (1.96, 1e6, 0.04999),
        ] {
            let got = student_two_sided(t, df);
            assert!((got - p).abs() < 2e-4, "t = {t}, df = {df}: {got} vs {p}");
        }
        // Far tails stay positive (Holm multiplies them).
        let tiny = student_two_sided(12.0, 58.0);
        assert!(tiny > 0.0 && tiny < 1e-15, "{tiny}");
    }

    #[test]
    fn welch_on_a_worked_example() {
        // Means 20.0 and 22.0, variances 2.5 and 2.5, n = 5 each: t = −2, df = 8.
        let a = [18.0, 19.0, 20.0, 21.0, 22.0];
        let b = [20.0, 21.0, 22.0, 23.0, 24.0];
        let (t, df, p) = welch(&a, &b).unwrap();
        assert!((t + 2.0).abs() < 1e-12 && (df - 8.0).abs() < 1e-12);
        assert!((p - 0.08052).abs() < 2e-4, "{p}");
        assert_eq!(welch(&a, &[1.0]), None);
    }

    #[test]
    fn rank_tests_match_scipy() {
        // scipy 1.17: mannwhitneyu(a, b, method="asymptotic").
        let a = [0.21, 0.19, 0.25, 0.30, 0.18, 0.22, 0.27];
        let b = [0.17, 0.16, 0.20, 0.19, 0.15, 0.21, 0.18, 0.16];
        let (u, p) = mann_whitney(&a, &b).unwrap();
        assert!(
            u == 49.5 && (p - 0.014727801096476945).abs() < 1e-9,
            "{u} {p}"
        );
        let (u, p) =
            mann_whitney(&[1., 2., 2., 3., 3., 3., 4.], &[2., 3., 4., 4., 5., 5.]).unwrap();
        assert!(
            u == 8.5 && (p - 0.07826242947714618).abs() < 1e-9,
            "{u} {p}"
        );
        // A diverged trial ranks above every finite one.
        let (u, _) = mann_whitney(&[f64::INFINITY], &[1.0, 2.0]).unwrap();
        assert_eq!(u, 2.0);
        assert_eq!(mann_whitney(&[1.0], &[1.0, 1.0]), None);
        // U at its mean: scipy's p is 1.
        assert_eq!(mann_whitney(&[1.0, 4.0], &[2.0, 3.0]).unwrap().1, 1.0);
        // wilcoxon(x, y, zero_method="wilcox", correction=True, method="approx").
        let x = [0.21, 0.19, 0.25, 0.30, 0.18, 0.22, 0.27, 0.20];
        let y = [0.17, 0.16, 0.20, 0.19, 0.15, 0.21, 0.18, 0.16];
        let d: Vec<f64> = x.iter().zip(&y).map(|(x, y)| x - y).collect();
        let (t, p) = wilcoxon(&d).unwrap();
        assert!(
            t == 0.0 && (p - 0.014147403886021512).abs() < 1e-9,
            "{t} {p}"
        );
        let (t, p) = wilcoxon(&[1., 2., -2., 3., 0., 3., -1., 4., 4., 5.]).unwrap();
        assert!(
            t == 5.0 && (p - 0.04327042717606974).abs() < 1e-9,
            "{t} {p}"
        );
        // ttest_rel(x, y).
        let (t, df, p) = paired_t(&d).unwrap();
        assert!((t - 4.236592728681618).abs() < 1e-9 && df == 7.0, "{t}");
        assert!((p - 0.003856528923011782).abs() < 1e-6, "{p}");
    }

    #[test]
    fn medians_and_bootstrap_intervals() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[1.0, f64::INFINITY, 2.0]), Some(2.0));
        let inf = f64::INFINITY;
        assert_eq!(median(&[1.0, inf, inf, inf]), Some(inf), "not NaN");
        assert_eq!(bootstrap_mean(&[1.0, inf, 2.0], 7), None);
        let xs: Vec<f64> = (0..40).map(|i| f64::from(i % 10)).collect();
        let (lo, hi) = bootstrap_mean(&xs, 7).unwrap();
        // About the mean (4.5) ± 1.96 · SEM (0.46).
        assert!(
            (3.4..3.8).contains(&lo) && (5.2..5.6).contains(&hi),
            "{lo} {hi}"
        );
        assert_eq!(bootstrap_mean(&xs, 7), Some((lo, hi)), "seeded");
        assert_eq!(bootstrap_mean(&xs[..1], 7), None);
        // Selecting the quantile's neighbours is sorting's answer.
        let mut v: Vec<f64> = (0..2000).map(|i| f64::from((i * 7919) % 2000)).collect();
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        for q in [0.025, 0.5, 0.975] {
            assert_eq!(selected_quantile(&mut v, q), quantile(&sorted, q).unwrap());
        }
    }

    #[test]
    fn holm_steps_down() {
        let adjusted = holm(&[0.01, 0.04, 0.03, 0.005]);
        assert_eq!(adjusted, vec![0.03, 0.06, 0.06, 0.02]);
    }
}
