//! Whole runs compared per cell and over all trials, and a tuned sweep's
//! decisions on both backends.

use crate::analysis::stats::{ks_two_sample, mean_sem};
use crate::backend::cpu_ref::CpuRef;
use crate::backend::{run_in_batches, Backend, TrialOutcome};
use crate::sweep::{Sweep, Trial};
use std::fmt::Write;

pub fn statistical(
    backend: &dyn Backend,
    sweep: &Sweep,
    trials: &[Trial],
) -> anyhow::Result<(String, bool)> {
    let gpu_out = run_in_batches(backend, sweep, trials)?;
    let cpu_out = run_in_batches(&CpuRef, sweep, trials)?;
    let mut text = format!(
        "statistical ({} trials × {} steps on both; final error per cell):\n",
        trials.len(),
        sweep.steps
    );
    let _ = writeln!(
        text,
        "  {:>5}  {:>10}  {:>10}  {:>10}  {:>10}  {:>9}",
        "cell", "ref mean", "mean", "|Δ|", "3·SE", ""
    );
    let mut passed = true;
    let mut cells: Vec<u32> = trials.iter().map(|t| t.cell).collect();
    cells.sort_unstable();
    cells.dedup();
    let finals = |o: &[TrialOutcome], cell: u32| -> Vec<f64> {
        trials
            .iter()
            .zip(o)
            .filter(|(t, _)| t.cell == cell)
            .filter_map(|(_, o)| o.final_error)
            .collect()
    };
    // A cell of under two trials with a final error on either side (a
    // population's member, a random group's sample, one that diverged) has
    // no standard error of its own: such cells' trials are compared trial by
    // trial, their differences within three standard errors of zero.
    let (mut lone, mut pooled) = (Vec::new(), 0);
    for cell in cells {
        let (c, g) = (finals(&cpu_out, cell), finals(&gpu_out, cell));
        if c.len() < 2 || g.len() < 2 {
            let of_cell = (trials.iter().zip(cpu_out.iter().zip(&gpu_out)))
                .filter(|(t, _)| t.cell == cell)
                .filter_map(|(_, (c, g))| Some(g.final_error? - c.final_error?));
            lone.extend(of_cell);
            pooled += 1;
            continue;
        }
        passed &= compared(&mut text, &format!("{cell:>5}"), &c, &g);
    }
    if pooled > 0 {
        passed &= paired(&mut text, pooled, &lone);
    }
    let all = |o: &[TrialOutcome]| -> Vec<f64> { o.iter().filter_map(|o| o.final_error).collect() };
    let (d, p) = ks_two_sample(&all(&cpu_out), &all(&gpu_out));
    let ks_ok = p >= 0.01;
    passed &= ks_ok;
    let div = |o: &[TrialOutcome]| o.iter().filter(|o| o.diverged).count();
    let _ = writeln!(
        text,
        "  diverged: ref {}, {} {}",
        div(&cpu_out),
        backend.name(),
        div(&gpu_out)
    );
    let _ = writeln!(
        text,
        "  Kolmogorov–Smirnov over all trials: D = {d:.4}, p = {p:.3} {}",
        if ks_ok { "ok" } else { "FAIL" }
    );
    Ok((text, passed))
}

/// One row of the per-cell table: the reference's final errors `c` and the
/// backend's `g`, whose means must lie within three standard errors of
/// their difference; whether they do.
fn compared(text: &mut String, label: &str, c: &[f64], g: &[f64]) -> bool {
    let ((cm, cs), (gm, gs)) = (mean_sem(c), mean_sem(g));
    let (Some(cm), Some(gm)) = (cm, gm) else {
        return true;
    };
    let bound = 3.0 * (cs.unwrap_or(0.0).powi(2) + gs.unwrap_or(0.0).powi(2)).sqrt();
    let ok = (cm - gm).abs() <= bound.max(1e-9);
    let _ = writeln!(
        text,
        "  {label:>5}  {cm:>10.5}  {gm:>10.5}  {:>10.2e}  {bound:>10.2e}  {:>9}",
        (cm - gm).abs(),
        if ok { "ok" } else { "FAIL" }
    );
    ok
}

/// The row of `cells` cells of under two trials: the backend's final error
/// less the reference's, trial by trial (`differences`), whose mean must lie
/// within three standard errors of zero (or 10⁻⁵ rad); whether it does (too few to judge:
/// yes, and the Kolmogorov–Smirnov test covers them).
fn paired(text: &mut String, cells: usize, differences: &[f64]) -> bool {
    let label = format!("{cells} cells of under two trials, trial by trial");
    let (Some(mean), Some(sem)) = mean_sem(differences) else {
        let _ = writeln!(
            text,
            "  {label}: {} trials, too few to judge",
            differences.len()
        );
        return true;
    };
    // (Or within 10⁻⁵ rad: trial by trial the backends differ by rounding,
    // whose mean need not be zero, and nothing below that is weighed.)
    let bound = (3.0 * sem).max(1e-5);
    let ok = mean.abs() <= bound;
    let _ = writeln!(
        text,
        "  {label}: mean difference {mean:.2e}, 3·SE {bound:.2e} over {} trials  {}",
        differences.len(),
        if ok { "ok" } else { "FAIL" }
    );
    ok
}

/// A tuned sweep's searches run on `backend` and on the reference, each as
/// `hfsweep run` runs them (into a scratch directory, removed after), and
/// their decisions compared rung by rung: which configurations each kept.
/// Reported, not judged: where two configurations' objectives lie closer
/// than the backends' tolerance, amplified by a chaotic landscape, the two
/// may keep different ones (docs/TUNING.md).
pub fn decisions(backend: &dyn Backend, sweep: &Sweep) -> anyhow::Result<String> {
    let tuned = sweep.only(|c| c.searched(&sweep.groups));
    let ours = ladder(backend, &tuned)?;
    let theirs: std::collections::HashMap<_, _> = ladder(&CpuRef, &tuned)?
        .into_iter()
        .map(|r| ((r.group.clone(), r.condition.clone(), r.steps), r))
        .collect();
    let kept = |r: &crate::output::manifest::Rung| {
        let mut k: Vec<u32> = r.ranked[..r.kept].iter().map(|x| x.0).collect();
        k.sort_unstable();
        k
    };
    let (mut alike, mut flipped, mut winners) = (0, 0, 0);
    let mut closest = f64::INFINITY;
    for r in &ours {
        let Some(t) = theirs.get(&(r.group.clone(), r.condition.clone(), r.steps)) else {
            // A rung the reference never reached: an earlier one differed.
            continue;
        };
        if kept(r) == kept(t) {
            alike += 1;
            continue;
        }
        flipped += 1;
        winners += usize::from(r.steps == sweep.steps);
        // How close the configurations on either side of the cut were (a
        // diverged one, ranked last, has no objective).
        if let (Some(a), Some(b)) = (
            r.ranked[r.kept - 1].1,
            r.ranked.get(r.kept).and_then(|x| x.1),
        ) {
            closest = closest.min((b - a).abs());
        }
    }
    let mut text = format!(
        "decisions (the tuned searches run on both, {} rungs compared):\n  decided alike: {alike}; differently: {flipped} ({} at the last rung)\n",
        alike + flipped,
        crate::output::plural(winners, "winner")
    );
    if flipped > 0 {
        let _ = writeln!(
            text,
            "  the closest objectives on either side of a differing cut: {closest:.2e} apart; the backends agree to a tolerance, which a chaotic landscape amplifies (docs/TUNING.md)"
        );
    }
    Ok(text)
}

/// The tuned sweep `sweep` run on `backend` into a scratch directory; its
/// ladder.
fn ladder(
    backend: &dyn Backend,
    sweep: &Sweep,
) -> anyhow::Result<Vec<crate::output::manifest::Rung>> {
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = std::env::temp_dir().join(format!("hfsweep-check-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let ran = (|| {
        let opts = crate::run::RunOptions {
            trace_cutoff: backend.trace_cutoff(),
            ..Default::default()
        };
        let claim = crate::run::claim(&out, sweep, &opts)?;
        let batch = opts.batch_size(backend, sweep);
        let stop = std::sync::atomic::AtomicBool::new(false);
        let progress = crate::progress::Progress::hidden();
        crate::run::run(sweep, backend, claim, batch, true, &progress, &stop)?;
        let manifest = crate::output::manifest::Manifest::load(&out, None)?;
        anyhow::Ok(manifest.map(|m| m.ladder).unwrap_or_default())
    })();
    let _ = std::fs::remove_dir_all(&out);
    ran
}
