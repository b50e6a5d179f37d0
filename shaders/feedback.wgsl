// MODEL.md §5: the simulated human trainer; mirrors src/model/feedback.rs.

fn trainer_feedback(p: TrialParams, t: u32, theta: f32, theta_next: f32, target_next: f32) -> f32 {
    let key = trial_key(p);
    if (uniform01(draw(key, t, PURPOSE_FEEDBACK_GIVEN, 0u).x) > p.p_feedback) {
        return 0.0;
    }
    var correct = -1.0;
    if (abs(theta_next - target_next) < abs(theta - target_next)) {
        correct = 1.0;
    }
    if (uniform01(draw(key, t, PURPOSE_FEEDBACK_CORRECT, 0u).x) <= p.p_correct) {
        return correct;
    }
    return -correct;
}

fn trainer_smear(p: TrialParams, human: f32, h: f32) -> f32 {
    return p.smear * human + p.feedback_scale * h;
}
