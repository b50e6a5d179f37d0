//! The fast CPU backend: the lazy method (`lazy.rs`), one trial per core at
//! a time, in a build for AVX2 where the CPU has it.

use super::lazy::{follow_of, ring_len, Lazy};
#[cfg(feature = "fused")]
use super::trial::Stepper;
use super::trial::Threads;
use crate::model::rules::AnyRule;
use crate::model::Model;
use crate::sweep::Sweep;

/// The fast CPU backend: lazy updates, trials in parallel across all cores.
pub struct Cpu {
    pub cutoff: f64,
}

impl Threads for Cpu {
    type State = Lazy;
    const NAME: &'static str = "cpu";

    fn cutoff(&self) -> Option<f64> {
        Some(self.cutoff)
    }

    fn bytes(&self, sweep: &Sweep) -> u64 {
        sweep
            .cells
            .iter()
            .map(|c| {
                let k = follow_of(&c.params, self.cutoff, sweep.steps);
                Lazy::bytes(&c.layout(), ring_len(k), &AnyRule::new(&c.params, 1.0))
            })
            .max()
            .unwrap_or(0)
    }

    fn state(&self, model: &Model, steps: u32) -> Lazy {
        Lazy::new(model, self.cutoff, steps)
    }
}

/// A trial of the fast CPU backend stepped with its multiply-adds fused, as
/// a GPU driver may fuse them (`model::fused`; `hfsweep check --fused`).
#[cfg(feature = "fused")]
pub struct Fused<S>(pub S);

#[cfg(feature = "fused")]
impl<S: std::borrow::BorrowMut<Lazy>> Stepper for Fused<S> {
    fn step(&mut self, model: &Model, t: u32) -> Option<super::StepReport> {
        crate::model::fused::within(|| Stepper::step(self.0.borrow_mut(), model, t))
    }

    fn weights_finite(&mut self, model: &Model) -> bool {
        crate::model::fused::within(|| Stepper::weights_finite(self.0.borrow_mut(), model))
    }

    fn take_learned(&mut self, from: &Self, model: &Model, t: u32) {
        Stepper::take_learned(self.0.borrow_mut(), from.0.borrow(), model, t)
    }

    fn retune(&mut self, old: &Model, new: &Model) {
        crate::model::fused::within(|| Stepper::retune(self.0.borrow_mut(), old, new))
    }
}

/// The fast CPU backend with every trial `Fused`.
#[cfg(feature = "fused")]
pub struct FusedCpu(pub Cpu);

#[cfg(feature = "fused")]
impl Threads for FusedCpu {
    type State = Fused<Lazy>;
    const NAME: &'static str = "cpu (multiply-adds fused)";

    fn cutoff(&self) -> Option<f64> {
        self.0.cutoff()
    }

    fn bytes(&self, sweep: &Sweep) -> u64 {
        self.0.bytes(sweep)
    }

    fn state(&self, model: &Model, steps: u32) -> Fused<Lazy> {
        Fused(self.0.state(model, steps))
    }
}
