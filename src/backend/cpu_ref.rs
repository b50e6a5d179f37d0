//! The CPU reference: the dense method (`dense.rs`, MODEL.md §4 literally),
//! one trial per core at a time. It is the oracle the other backends are
//! checked against.

use super::dense::State;
use super::trial::Threads;
use crate::model::rules::AnyRule;
use crate::model::Model;
use crate::sweep::Sweep;

/// The reference backend: trials in parallel across all cores, each dense.
pub struct CpuRef;

impl Threads for CpuRef {
    type State = State;
    const NAME: &'static str = "cpu-ref";

    fn bytes(&self, sweep: &Sweep) -> u64 {
        // Six weight and trace vectors and the dense x, in f32, and the
        // rule's own state.
        sweep
            .cells
            .iter()
            .map(|c| {
                let features = c.layout().features;
                let own = AnyRule::new(&c.params, 1.0).own_len(features);
                (7 * features + own) as u64 * 4
            })
            .max()
            .unwrap_or(0)
    }

    fn state(&self, model: &Model, _steps: u32) -> State {
        State::new(model)
    }
}
