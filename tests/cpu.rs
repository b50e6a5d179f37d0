//! The fast CPU backend (lazy updates) against the dense reference.

use hfsweep::backend::cpu::Cpu;
use hfsweep::backend::dense::{dot, State};
use hfsweep::backend::lazy::{follow_len, follow_of, Lazy, DEFAULT_CUTOFF};
use hfsweep::backend::trial::Stepper;
use hfsweep::backend::Backend;
use hfsweep::check::{self, Subject};
use hfsweep::sweep::Sweep;
use std::path::Path;

fn paper() -> Sweep {
    Sweep::load(Path::new("sweeps/paper.toml")).unwrap()
}

/// Scaled difference, as the GPU check measures it.
fn scaled(a: f32, b: f32) -> f32 {
    (a - b).abs() / (1.0 + b.abs())
}

/// Steps dense and lazy copies of trials side by side for `steps` steps, or
/// until their active tiles first differ, and returns the largest scaled
/// differences in θ and σ, μ, and the weights, and whether the tiles stayed equal.
fn lockstep(sweep: &Sweep, picks: &[usize], steps: u32, cutoff: f64) -> ([f32; 3], bool) {
    let mut worst = [0.0f32; 3];
    let mut same_tiles = true;
    for &i in picks {
        let model = sweep.model(&sweep.trials[i]);
        let mut dense = State::new(&model);
        let mut lazy = Lazy::new(&model, cutoff, sweep.steps);
        for t in 0..steps {
            let a = dense.step(&model, t).expect("dense diverged");
            let b = lazy.step(&model, t).expect("lazy diverged");
            worst[0] = worst[0].max(scaled(lazy.theta, dense.theta));
            worst[0] = worst[0].max(scaled(b.sigma, a.sigma));
            if lazy.active() != &dense.active[..] {
                same_tiles = false;
                break;
            }
        }
        let w = lazy.weights(&model);
        worst[1] = worst[1].max(scaled(
            dot(&w[0], lazy.active()),
            dot(&dense.w_mu, &dense.active),
        ));
        for (l, d) in w.iter().zip([&dense.w_mu, &dense.w_sigma, &dense.v]) {
            for (&l, &d) in l.iter().zip(d.iter()) {
                worst[2] = worst[2].max(scaled(l, d));
            }
        }
    }
    (worst, same_tiles)
}

#[test]
fn lazy_updates_follow_the_dense_reference() {
    let s = paper();
    let picks: Vec<usize> = (0..s.trials.len()).step_by(41).collect();
    let (worst, same_tiles) = lockstep(&s, &picks, 1000, DEFAULT_CUTOFF);
    assert!(same_tiles, "the tiles differed");
    eprintln!(
        "lazy vs dense over 1000 steps: θ/σ {:.2e}, μ {:.2e}, weights {:.2e}",
        worst[0], worst[1], worst[2]
    );
    assert!(worst.iter().all(|&w| w <= check::LOCKSTEP_TOL), "{worst:?}");
}

#[test]
fn a_looser_cutoff_drifts_further_and_a_tighter_one_does_not() {
    let s = paper();
    let picks = [3, 100];
    let (tight, same_tiles) = lockstep(&s, &picks, 600, 1e-12);
    assert!(same_tiles, "the tiles differed");
    let (loose, _) = lockstep(&s, &picks, 600, 1e-2);
    eprintln!(
        "weights: cutoff 1e-12 {:.2e}, 1e-2 {:.2e}",
        tight[2], loose[2]
    );
    assert!(tight[2] <= 1e-5, "{tight:?}");
    assert!(
        loose[2] > tight[2],
        "the cutoff changes nothing: {loose:?} vs {tight:?}"
    );
}

#[test]
fn features_are_followed_until_the_slowest_trace_is_below_the_cutoff() {
    // c = 0.63, λ_w = 0.3: 0.63^35 < 1e-7 < 0.63^34.
    assert_eq!(follow_len(0.63, 1e-7, 10_000), 35);
    assert!(0.63f64.powi(35) < 1e-7 && 0.63f64.powi(34) > 1e-7);
    // Traces that never decay are followed for the whole run: exact.
    assert_eq!(follow_len(1.0, 1e-7, 1000), 1001);
    assert_eq!(follow_len(0.999_999, 1e-7, 100), 101);
    // No traces at all.
    assert_eq!(follow_len(0.0, 1e-7, 1000), 1);
    // The slowest decay decides: λ_v·γ = 0.63 for `reward`, COACH's λ_c = 0.9 for `coach`.
    let p = |model: &str| {
        let text = format!(
            "name='k'\nseed=1\nsteps=10000\n[base]\nfeedback_model='{model}'\n[[group]]\nreplicates=1\n"
        );
        let s = Sweep::parse(&text, "k").unwrap();
        follow_of(&s.cells[0].params, 1e-7, 10_000)
    };
    assert_eq!(p("reward"), 35);
    assert_eq!(p("tamer"), 35);
    // 0.9^153 < 1e-7 < 0.9^152.
    assert_eq!(p("coach"), 153);
}

#[test]
fn traces_that_never_decay_are_followed_exactly() {
    let text = "name='slow'\nseed=5\nsteps=300\nbin_steps=100\n[[group]]\nreplicates=2\nlambda_v=1.0\ngamma=1.0\nlambda_w=1.0\np_feedback=[0.5]\n";
    let s = Sweep::parse(text, "slow.toml").unwrap();
    let (worst, same_tiles) = lockstep(&s, &[0, 1], 300, DEFAULT_CUTOFF);
    assert!(same_tiles, "the tiles differed");
    assert!(worst.iter().all(|&w| w <= check::LOCKSTEP_TOL), "{worst:?}");
}

#[test]
fn the_check_passes_on_the_smoke_sweep() {
    let s = Sweep::load(Path::new("sweeps/smoke.toml")).unwrap();
    let report = check::check(
        &Subject::Cpu {
            cutoff: DEFAULT_CUTOFF,
            fused: false,
        },
        &s,
        8,
        400,
    )
    .unwrap();
    assert!(report.passed, "{}", report.text);
    assert!(report.text.contains("statistical"), "{}", report.text);
}

#[test]
fn memory_per_trial_is_the_records_and_the_rules_own() {
    let cpu = Cpu {
        cutoff: DEFAULT_CUTOFF,
    };
    // 18 176 features × 32-byte records = 581 632 bytes: within 575 KiB for
    // a reward-only sweep, which carries no rule state.
    let bytes = cpu.bytes_per_trial(&paper());
    assert!((581_632..=575 * 1024).contains(&bytes), "{bytes}");
    // COACH adds two floats a feature (and a longer ring, K = 153), TAMER
    // one and its window of 64 × 3 floats.
    for (model, least, most) in [("coach", 727_040, 745_000), ("tamer", 654_336, 665_000)] {
        let text = format!(
            "name='m'\nseed=1\nsteps=10000\n[base]\nfeedback_model='{model}'\n[[group]]\nreplicates=1\n"
        );
        let bytes = cpu.bytes_per_trial(&Sweep::parse(&text, "m").unwrap());
        assert!((least..most).contains(&bytes), "{model}: {bytes}");
    }
}
