//! TRAINERS.md §B `reward` (MODEL.md §5, the paper): the feedback smeared
//! into the reward, H_{t+1} = smear·H_t + β·h_{t+1}. It keeps no state of
//! its own. Mirrored by shaders/rules/reward.wgsl.

use super::Rule;
use crate::model::feedback::Trainer;
use crate::model::params::Params;

#[derive(Clone, Debug)]
pub struct Reward;

/// No constants.
impl super::Constants for Reward {}

impl Rule for Reward {
    const NAME: &'static str = "reward";

    fn new(_p: &Params, _m: f32) -> Reward {
        Reward
    }

    #[inline(always)]
    fn shaping(&self, trainer: &Trainer, human: f32, feedback: f32, _: f32, _: f32) -> [f32; 2] {
        let h = trainer.smear(human, feedback);
        [h, h]
    }
}
