// MODEL.md §5: the simulated human trainer, with TRAINERS.md §A's unseen
// changes and late feedback; mirrors src/model/feedback.rs.

fn trainer_feedback(p: TrialParams, t: u32, theta: f32, theta_next: f32, target_next: f32) -> f32 {
    let key = trial_key(p);
    if (uniform01(draw(key, t, PURPOSE_FEEDBACK_GIVEN, 0u).x) > p.p_feedback) {
        return 0.0;
    }
    let after = abs(theta_next - target_next);
    let before = abs(theta - target_next);
    if (abs(after - before) < p.perception_threshold) {
        return 0.0;
    }
    var correct = -1.0;
    if (after < before) {
        correct = 1.0;
    }
    if (uniform01(draw(key, t, PURPOSE_FEEDBACK_CORRECT, 0u).x) <= p.p_correct) {
        return correct;
    }
    return -correct;
}

// d + k steps after step t + 1, k from the top 24 bits of a draw, in integers.
fn trainer_lateness(p: TrialParams, t: u32) -> u32 {
    if (p.delay_jitter == 0u) {
        return p.feedback_delay;
    }
    let w = draw(trial_key(p), t, PURPOSE_FEEDBACK_DELAY, 0u).x >> 8u;
    return p.feedback_delay + ((w * (p.delay_jitter + 1u)) >> 24u);
}

// h_{t+1}: what was given about step t, or what arrives from earlier steps.
fn trainer_receive(p: TrialParams, st: ptr<function, TrialState>, t: u32, given: f32) -> f32 {
    if (p.feedback_delay == 0u && p.delay_jitter == 0u) {
        return given;
    }
    if (given != 0.0) {
        let at = (t + trainer_lateness(p, t)) % PENDING;
        (*st).pending[at] += given;
    }
    let slot = t % PENDING;
    let h = (*st).pending[slot];
    (*st).pending[slot] = 0.0;
    return h;
}

fn trainer_smear(p: TrialParams, human: f32, h: f32) -> f32 {
    return p.smear * human + p.feedback_scale * h;
}
