// TRAINERS.md §B `reward` (MODEL.md §5, the paper): the feedback smeared
// into the reward; no state of its own. Mirrors src/model/rules/reward.rs.

fn reward_shaping(p: TrialParams, human: f32, feedback: f32, read: f32, applied: f32) -> vec2<f32> {
    let h = trainer_smear(p, human, feedback);
    return vec2<f32>(h, h);
}

fn reward_step(p: TrialParams, feedback: f32) -> f32 {
    return 0.0;
}

fn reward_learn(p: TrialParams, slot: ptr<function, vec2<f32>>, w: ptr<function, vec2<f32>>, u: Update, x: f32) {}

fn reward_fold(p: TrialParams, slot: vec2<f32>, a_h: f32, w: ptr<function, vec3<f32>>) {}

fn reward_idle(p: TrialParams, slot: vec2<f32>, pow: f32) -> vec2<f32> {
    return slot;
}

fn reward_settle(p: TrialParams, slot: vec2<f32>) -> vec2<f32> {
    return slot;
}

fn reward_act(p: TrialParams, trial: u32, t: u32, applied: f32) {}

fn reward_after(p: TrialParams, trial: u32, t: u32, feedback: f32, s_next: vec2<f32>, lid: u32) {}
