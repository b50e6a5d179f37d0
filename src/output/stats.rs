//! The tests `summarize` reports: Welch's two-sample t-test and Holm's
//! correction for testing many cells against one control.

use statrs::distribution::{ContinuousCDF, StudentsT};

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

/// Mean and standard error of the mean (sample standard deviation / √n).
pub fn mean_sem(xs: &[f64]) -> (Option<f64>, Option<f64>) {
    if xs.is_empty() {
        return (None, None);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (Some(mean), None);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (Some(mean), Some((var / n).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn holm_steps_down() {
        let adjusted = holm(&[0.01, 0.04, 0.03, 0.005]);
        assert_eq!(adjusted, vec![0.03, 0.06, 0.06, 0.02]);
    }
}
