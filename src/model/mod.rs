//! MODEL.md in code, shared by every backend, one module per section.

pub mod agent;
pub mod emg;
pub mod feedback;
pub mod params;
pub mod rng;
pub mod task;
pub mod tiles;

use agent::Agent;
use emg::{Calibration, Emg};
use feedback::Trainer;
use params::Params;
use task::Task;
use tiles::Layout;

/// Everything constant about one trial: its parameters in the form each
/// section reads them, its Philox key and its calibration.
#[derive(Clone, Debug)]
pub struct Model {
    pub task: Task,
    pub emg: Emg,
    pub calibration: Calibration,
    pub layout: Layout,
    pub agent: Agent,
    pub trainer: Trainer,
    pub key: [u32; 2],
}

impl Model {
    /// Builds a trial's model; this records its calibration run (§2).
    pub fn new(p: &Params, seed: u64) -> Model {
        let task = Task::new(p);
        let emg = Emg::new(p);
        let key = rng::key_of(seed);
        let calibration = Calibration::record(&task, &emg, key, p.calibration_steps);
        let layout = Layout::new(&p.tile_resolutions, p.tilings);
        let agent = Agent::new(p, layout.active);
        Model {
            task,
            emg,
            calibration,
            layout,
            agent,
            trainer: Trainer::new(p),
            key,
        }
    }
}
