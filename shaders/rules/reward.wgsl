// TRAINERS.md §B `reward` (MODEL.md §5, the paper): the feedback smeared
// into the reward; no state of its own. Mirrors src/model/rules/reward.rs.

fn reward_shaping(p: TrialParams, human: f32, feedback: f32, read: f32, applied: f32) -> vec2<f32> {
    let h = trainer_smear(p, human, feedback);
    return vec2<f32>(h, h);
}

