//! A trial that diverges is marked, keeps its curve up to its last step, and
//! leaves the rest of its batch untouched, on every backend.

use hfsweep::backend::cpu::Cpu;
use hfsweep::backend::cpu_ref::CpuRef;
use hfsweep::backend::lazy::DEFAULT_CUTOFF;
use hfsweep::backend::Backend;
use hfsweep::sweep::Sweep;

mod common;

const SWEEP: &str = "name='div'\nseed=3\nsteps=400\nbin_steps=50\n\
    [[group]]\nname='wild'\nreplicates=4\nalpha_sigma=[5000.0]\nalpha_mu=[5000.0]\n\
    [[group]]\nname='tame'\nreplicates=2\np_feedback=[0.2]\n";

fn check(backend: &dyn Backend) {
    let s = Sweep::parse(SWEEP, "div.toml").unwrap();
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

#[test]
fn diverged_trials_are_marked_and_isolated_on_every_backend() {
    check(&CpuRef);
    check(&Cpu {
        cutoff: DEFAULT_CUTOFF,
    });
    if let Some(g) = common::gpu(None) {
        check(&g);
    }
}
