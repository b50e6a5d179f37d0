//! What fails besides a trial that diverges (docs/MODEL-CHOICES.md,
//! "Failures that do not diverge"): one that ends worse than an arm held
//! still at the task's centre, and one whose policy has collapsed, a state
//! it does not leave, judged at whatever step it is read.

use super::params::Params;
use super::record::{final_from, Bin, TrialOutcome};
use super::task::Task;

/// How much better than an arm pinned at a joint limit a collapsed trial
/// may track: a tenth, which a still arm reaches only within about 0.08 rad
/// of a limit at the default task.
const NEAR_PINNED: f64 = 0.1;

/// The still arm's final error: an arm held at the centre c through the
/// last half of `steps`, with the trial's task (2A/π where the half is
/// whole half-periods: 0.382 rad at the defaults).
pub fn still_arm(p: &Params, steps: u32) -> f64 {
    let task = Task::new(p);
    task.still_error(task.center, final_from(steps), steps)
}

/// Whether the policy had collapsed by step `upto`: through the trailing
/// bins (of those ended by `upto`) that span a period of the target or
/// more, σ stayed below the largest step (`action_clip`), so that the arm
/// follows the policy's mean, and the arm tracked little better than one
/// pinned at a joint limit: it sat at or near the limit while the target
/// swung. The policy's mean then lies beyond the clip, every action is
/// clipped, and the updates barely reach it: of the trials seen, few left
/// the state, and none for long (docs/MODEL-CHOICES.md).
pub fn collapsed(bins: &[Bin], p: &Params, upto: u32) -> bool {
    let task = Task::new(p);
    let starts = std::iter::once(0).chain(bins.iter().map(|b| b.step_end));
    let mut spans: Vec<(u32, &Bin)> = starts
        .zip(bins)
        .filter(|(_, b)| b.step_end <= upto)
        .collect();
    let Some(end) = spans.last().map(|(_, b)| b.step_end) else {
        return false;
    };
    let mut error_steps = 0.0;
    while let Some((from, bin)) = spans.pop() {
        if bin.sigma > task.action_clip {
            return false;
        }
        error_steps += f64::from(bin.tracking_error) * f64::from(bin.step_end - from);
        if f64::from(end - from) >= f64::from(task.period) {
            let error = error_steps / f64::from(end - from);
            let pinned = task
                .still_error(task.theta_lo, from, end)
                .min(task.still_error(task.theta_hi, from, end));
            return error >= (1.0 - NEAR_PINNED) * pinned;
        }
    }
    false
}

/// What fails a trial, in words, with `above` the final error (or the
/// threshold's name) a whole trial must not exceed.
pub fn rule(above: &str) -> String {
    format!("a final error above {above}, or an arm collapsed at a joint limit")
}

/// A trial as the trials table's `collapsed`, `fail_above` and `failed`
/// judge it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judgement {
    pub collapsed: bool,
    /// The final error above which it fails: the sweep's `fail_above`, or
    /// the still arm's; none where it did not run all its steps (a tuning
    /// trial stopped at a rung is judged by collapse alone: early learning
    /// is often worse than doing nothing).
    pub fail_above: Option<f64>,
    /// Collapsed, or above `fail_above`; never where it diverged.
    pub failed: bool,
}

/// Judges outcome `o` of a trial with parameters `p` in a sweep of `steps`
/// that fails a whole trial above `fail_above` (`Sweep::fail_above`).
pub fn judge(o: &TrialOutcome, p: &Params, steps: u32, fail_above: f64) -> Judgement {
    if o.diverged {
        return Judgement {
            collapsed: false,
            fail_above: None,
            failed: false,
        };
    }
    let collapsed = collapsed(&o.bins, p, o.steps_run);
    let fail_above = (o.steps_run == steps).then_some(fail_above);
    let above = matches!((o.final_error, fail_above), (Some(e), Some(x)) if e > x);
    Judgement {
        collapsed,
        fail_above,
        failed: collapsed || above,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::record::Recorder;
    use crate::model::record::StepReport;

    /// The outcome of `steps` steps of an arm that follows `theta(t)` with
    /// policy σ `sigma`, recorded as a backend records it.
    fn arm(p: &Params, steps: u32, sigma: f32, theta: impl Fn(u32) -> f32) -> TrialOutcome {
        let task = Task::new(p);
        let mut r = Recorder::new(steps, 100, false);
        for t in 0..steps {
            let report = StepReport {
                tracking_error: (theta(t + 1) - task.target(t + 1)).abs(),
                sigma,
                ..StepReport::default()
            };
            r.step(t, &report);
        }
        r.finish(false)
    }

    #[test]
    fn the_still_arm_scores_two_amplitudes_over_pi() {
        let p = Params::default();
        let x = still_arm(&p, 10_000);
        assert!((x - 2.0 * 0.6 / std::f64::consts::PI).abs() < 1e-4, "{x}");
        assert!((x - 0.382).abs() < 5e-4);
    }

    #[test]
    fn an_arm_pinned_at_a_limit_with_a_small_sigma_has_collapsed_at_any_step() {
        let p = Params::default();
        let hi = Task::new(&p).theta_hi;
        let o = arm(&p, 2_000, 0.05, |_| hi);
        for upto in [200, 250, 300, 1_000, 2_000] {
            assert!(collapsed(&o.bins, &p, upto), "at {upto}");
        }
        // Less than a period of bins says nothing.
        assert!(!collapsed(&o.bins, &p, 100));
        let j = judge(&o, &p, 2_000, still_arm(&p, 2_000));
        assert!(j.collapsed && j.failed);
        assert_eq!(j.fail_above, Some(still_arm(&p, 2_000)));
    }

    #[test]
    fn an_arm_that_explores_or_tracks_has_not_collapsed() {
        let p = Params::default();
        let task = Task::new(&p);
        // Pinned, but still exploring: σ above a step.
        let exploring = arm(&p, 1_000, 0.5, |_| task.theta_lo);
        assert!(!collapsed(&exploring.bins, &p, 1_000));
        // σ at its floor, tracking well, or near the centre.
        let tracking = arm(&p, 1_000, p.sigma_min, |t| task.target(t) + 0.05);
        assert!(!collapsed(&tracking.bins, &p, 1_000));
        let near = arm(&p, 1_000, p.sigma_min, |_| task.theta_hi - 0.1);
        assert!(!collapsed(&near.bins, &p, 1_000));
        let j = judge(&tracking, &p, 1_000, still_arm(&p, 1_000));
        assert!(!j.failed, "{j:?}");
        // Still at the centre: not collapsed, and exactly the still arm's
        // error, which does not fail; a threshold below it does.
        let still = arm(&p, 1_000, p.sigma_min, |_| task.center);
        assert!(!collapsed(&still.bins, &p, 1_000));
        assert!(!judge(&still, &p, 1_000, still_arm(&p, 1_000)).failed);
        assert!(judge(&still, &p, 1_000, 0.3).failed);
    }

    #[test]
    fn a_trial_stopped_early_is_judged_by_collapse_alone() {
        let p = Params::default();
        let task = Task::new(&p);
        let mut r = Recorder::new(2_000, 100, false);
        for t in 0..600 {
            let report = StepReport {
                tracking_error: (task.center - task.target(t + 1)).abs() + 0.2,
                sigma: 1.0,
                ..StepReport::default()
            };
            r.step(t, &report);
        }
        let mut o = r.stopped();
        o.final_error = Some(0.6);
        let j = judge(&o, &p, 2_000, still_arm(&p, 2_000));
        assert_eq!(j.fail_above, None);
        assert!(!j.failed);
    }
}
