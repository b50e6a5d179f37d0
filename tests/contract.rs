//! The properties every backend must have, written once and run on each of
//! `cpu-ref`, `cpu` and `gpu` (where an adapter is found): batches of any
//! size give the same outcomes, a batch that mixes cells, rules and trainer
//! imperfections (§A and §E) gives each trial what it gets alone, a batch advanced in
//! stages with some of its trials stopped gives the rest what a whole run
//! gives, and a trial that diverges is marked and leaves the rest of its
//! batch untouched.
//! (A run stopped on one backend and resumed on another: tests/resume.rs.)

use hfsweep::backend::cpu::Cpu;
use hfsweep::backend::cpu_ref::CpuRef;
use hfsweep::backend::lazy::DEFAULT_CUTOFF;
use hfsweep::backend::Backend;
use hfsweep::sweep::Sweep;

mod common;

/// Every rule of the table, late and jittered trainers, trainers blind to
/// small changes, TAMER's window at its edges, trainers as people are
/// (TRAINERS.md §E: hindsighted, noisy, inattentive and tiring, and one
/// whose attention flickers every step), and a control: one cell of each,
/// short.
fn mixed() -> String {
    let rules = format!("feedback_model={:?}", hfsweep::model::rules::NAMES);
    format!(
        "name='contract'\nseed=5\nsteps=150\nbin_steps=50\n\
    [base]\np_feedback=0.5\np_correct=0.9\nsmear=0.5\n\
    [[group]]\nname='late'\nreplicates=2\n{rules}\n\
    feedback_delay=[0, 7]\ndelay_jitter=[0, 5]\nperception_threshold=[0.01]\n\
    [[group]]\nname='window'\nreplicates=2\nfeedback_model='tamer'\nfeedback_delay=7\n\
    tamer_window=[[0, 0], [0, 63]]\n\
    [[group]]\nname='traces'\nreplicates=2\nlambda_v=[0.3, 0.95]\nlambda_w=[0.1]\n\
    [[group]]\nname='people'\nreplicates=2\n{rules}\n\
    trainer_horizon=[5]\ntrainer_noise=[0.01]\nattention_on=[20.0]\nattention_off=[10.0]\n\
    feedback_half_life=[100.0]\nfeedback_delay=[3]\n\
    [[group]]\nname='flicker'\nreplicates=2\ntrainer_horizon=[63]\nattention_on=[1.0]\nattention_off=[1.0]\n\
    [[group]]\nname='control'\nreplicates=2\np_feedback=0.0\n"
    )
}

#[test]
fn the_mixed_sweep_holds_every_rule_of_the_table() {
    let s = sweep(&mixed());
    for &name in hfsweep::model::rules::NAMES {
        let trials = s
            .trials
            .iter()
            .filter(|t| s.model(t).agent.rule.name() == name)
            .count();
        assert!(
            trials >= 4,
            "the contract sweep runs {trials} trials of the rule `{name}`"
        );
    }
}

/// Trials that diverge beside trials that do not.
const DIVERGING: &str = "name='div'\nseed=3\nsteps=400\nbin_steps=50\n\
    [[group]]\nname='wild'\nreplicates=4\nalpha_sigma=[5000.0]\nalpha_mu=[5000.0]\n\
    [[group]]\nname='tame'\nreplicates=2\np_feedback=[0.2]\n";

fn sweep(text: &str) -> Sweep {
    Sweep::parse(text, "contract.toml").unwrap()
}

fn batches_of_any_size_give_the_same_outcomes(backend: &dyn Backend) {
    let s = sweep(&mixed());
    let whole = backend.run(&s, &s.trials, &|_| ()).unwrap();
    for size in [7, 3] {
        let mut pieces = Vec::new();
        for chunk in s.trials.chunks(size) {
            pieces.extend(backend.run(&s, chunk, &|_| ()).unwrap());
        }
        assert_eq!(whole, pieces, "{}: batches of {size}", backend.name());
    }
}

fn a_mixed_batch_gives_each_trial_what_it_gets_alone(backend: &dyn Backend) {
    let s = sweep(&mixed());
    // One trial of each cell, side by side.
    let mixed: Vec<_> = s
        .cells
        .iter()
        .map(|c| *s.trials.iter().find(|t| t.cell == c.id).unwrap())
        .collect();
    let together = backend.run(&s, &mixed, &|_| ()).unwrap();
    for (t, o) in mixed.iter().zip(&together) {
        let alone = backend.run(&s, std::slice::from_ref(t), &|_| ()).unwrap();
        assert_eq!(&alone[0], o, "{}: trial {}", backend.name(), t.trial_id);
    }
}

fn a_diverging_trial_is_marked_and_stays_in_its_own(backend: &dyn Backend) {
    let s = sweep(DIVERGING);
    let together = backend.run(&s, &s.trials, &|_| ()).unwrap();
    let wild: Vec<_> = together.iter().filter(|o| o.diverged).collect();
    assert!(!wild.is_empty(), "{}: nothing diverged", backend.name());
    for o in &wild {
        assert_eq!(o.final_error, None);
        let last = o.bins.last().expect("a curve up to the divergence");
        assert_eq!(last.step_end, o.steps_run, "{}: {o:?}", backend.name());
        assert!(o.bins.iter().all(|b| b.tracking_error.is_finite()));
    }
    for (t, o) in s.trials.iter().zip(&together) {
        if s.groups[s.cells[t.cell as usize].group].name == "tame" {
            assert!(!o.diverged);
            let alone = backend.run(&s, std::slice::from_ref(t), &|_| ()).unwrap();
            assert_eq!(
                &alone[0],
                o,
                "{}: a diverging neighbour changed trial {}",
                backend.name(),
                t.trial_id
            );
        }
    }
}

fn stages_and_stops_give_what_a_whole_run_gives(backend: &dyn Backend) {
    let s = sweep(&mixed());
    let name = backend.name();
    let whole = backend.run(&s, &s.trials, &|_| ()).unwrap();
    let mut staged = backend.start(&s, &s.trials).unwrap();
    staged.advance(50, &|_| ()).unwrap();
    let first = staged.so_far().unwrap();
    for (f, w) in first.iter().zip(&whole) {
        assert_eq!(
            (f.steps_run, f.final_error, f.diverged),
            (50, None, false),
            "{name}"
        );
        assert_eq!(f.bins[..], w.bins[..1], "{name}: the first bin");
    }
    // Inside a bin, the curve so far ends with that bin's part.
    staged.advance(75, &|_| ()).unwrap();
    let inside = staged.so_far().unwrap();
    assert!(
        inside
            .iter()
            .all(|o| o.bins.len() == 2 && o.bins[1].step_end == 75),
        "{name}"
    );
    staged.advance(100, &|_| ()).unwrap();
    let second = staged.so_far().unwrap();
    // Every third trial stops at step 100; the rest run on to the end.
    let stopped: Vec<usize> = (0..s.trials.len()).step_by(3).collect();
    staged.stop(&stopped).unwrap();
    staged.advance(150, &|_| ()).unwrap();
    let end = staged.finish().unwrap();
    for (i, (e, w)) in end.iter().zip(&whole).enumerate() {
        if stopped.contains(&i) {
            assert_eq!(e, &second[i], "{name}: trial {i} stopped at 100");
            assert_eq!(e.bins[..], w.bins[..2], "{name}: trial {i}'s curve to 100");
        } else {
            assert_eq!(e, w, "{name}: trial {i} continued");
        }
    }
}

/// The contract's tests for one backend, in a module of its name; a
/// backend that cannot be had here (no GPU adapter) skips as `common::gpu` says.
macro_rules! contract {
    ($name:ident, $backend:expr) => {
        mod $name {
            use super::*;

            fn backend() -> Option<Box<dyn Backend>> {
                $backend
            }

            #[test]
            fn batches_of_any_size_give_the_same_outcomes() {
                if let Some(b) = backend() {
                    super::batches_of_any_size_give_the_same_outcomes(b.as_ref());
                }
            }

            #[test]
            fn a_mixed_batch_gives_each_trial_what_it_gets_alone() {
                if let Some(b) = backend() {
                    super::a_mixed_batch_gives_each_trial_what_it_gets_alone(b.as_ref());
                }
            }

            #[test]
            fn stages_and_stops_give_what_a_whole_run_gives() {
                if let Some(b) = backend() {
                    super::stages_and_stops_give_what_a_whole_run_gives(b.as_ref());
                }
            }

            #[test]
            fn a_diverging_trial_is_marked_and_stays_in_its_own() {
                if let Some(b) = backend() {
                    super::a_diverging_trial_is_marked_and_stays_in_its_own(b.as_ref());
                }
            }
        }
    };
}

contract!(cpu_ref, Some(Box::new(CpuRef)));
contract!(
    cpu,
    Some(Box::new(Cpu {
        cutoff: DEFAULT_CUTOFF
    }))
);
contract!(
    gpu,
    common::gpu(None).map(|g| Box::new(g) as Box<dyn Backend>)
);
