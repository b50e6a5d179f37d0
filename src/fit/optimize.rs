//! The one-dimensional searches and the simplex a fit maximises with.

/// σ(z) = 1/(1 + e^(−z)): a chance from its logit.
pub fn logistic(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// The x in [lo, hi] at which `f` is largest, by golden-section search
/// (`f` unimodal there), after `iterations` narrowings.
pub fn golden(f: impl Fn(f64) -> f64, lo: f64, hi: f64, iterations: usize) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo, hi);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iterations {
        if fc >= fd {
            b = d;
            (d, fd) = (c, fc);
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            (c, fc) = (d, fd);
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    if fc >= fd {
        c
    } else {
        d
    }
}

/// The root in [lo, hi] of `f`, positive at lo and negative at hi.
pub fn bisect_decreasing(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let (mut a, mut b) = (lo, hi);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if f(m) > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// The point near `start` at which `f` is largest, by Nelder and Mead's
/// simplex with steps `step` along each axis, and its value.
pub fn nelder_mead(f: impl Fn(&[f64]) -> f64, start: &[f64], step: f64) -> (Vec<f64>, f64) {
    let n = start.len();
    if n == 0 {
        return (Vec::new(), f(start));
    }
    let mut simplex: Vec<(Vec<f64>, f64)> = (0..=n)
        .map(|i| {
            let mut x = start.to_vec();
            if i > 0 {
                x[i - 1] += step;
            }
            let v = f(&x);
            (x, v)
        })
        .collect();
    let value = |v: f64| if v.is_nan() { f64::NEG_INFINITY } else { v };
    for _ in 0..200 * n {
        simplex.sort_by(|a, b| value(b.1).total_cmp(&value(a.1)));
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if (best - worst).abs() < 1e-9 * (1.0 + best.abs()) {
            break;
        }
        let centre: Vec<f64> = (0..n)
            .map(|k| simplex[..n].iter().map(|p| p.0[k]).sum::<f64>() / n as f64)
            .collect();
        let toward = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|k| centre[k] + t * (simplex[n].0[k] - centre[k]))
                .collect()
        };
        let reflected = toward(-1.0);
        let fr = value(f(&reflected));
        if fr > value(simplex[0].1) {
            let expanded = toward(-2.0);
            let fe = value(f(&expanded));
            simplex[n] = if fe > fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr > value(simplex[n - 1].1) {
            simplex[n] = (reflected, fr);
        } else {
            let contracted = toward(0.5);
            let fc = value(f(&contracted));
            if fc > value(worst) {
                simplex[n] = (contracted, fc);
            } else {
                let first = simplex[0].0.clone();
                for p in simplex.iter_mut().skip(1) {
                    p.0 =
                        p.0.iter()
                            .zip(&first)
                            .map(|(x, b)| b + 0.5 * (x - b))
                            .collect();
                    p.1 = value(f(&p.0));
                }
            }
        }
    }
    simplex.sort_by(|a, b| value(b.1).total_cmp(&value(a.1)));
    simplex.swap_remove(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_searches_find_known_optima() {
        let x = golden(|x| -(x - 0.3).powi(2), 0.0, 1.0, 60);
        assert!((x - 0.3).abs() < 1e-6, "{x}");
        let r = bisect_decreasing(|x| 2.0 - x * x, 0.0, 2.0);
        assert!((r - 2f64.sqrt()).abs() < 1e-12);
        let (p, v) = nelder_mead(
            |x| -(x[0] - 1.0).powi(2) - 10.0 * (x[1] + 2.0).powi(2),
            &[0.0, 0.0],
            0.5,
        );
        assert!(
            (p[0] - 1.0).abs() < 1e-3 && (p[1] + 2.0).abs() < 1e-3,
            "{p:?}"
        );
        assert!(v > -1e-6);
    }
}
