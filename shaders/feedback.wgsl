// MODEL.md §5: the simulated human trainer, with TRAINERS.md §A's unseen
// changes and late feedback and §E's hindsight, noise, inattention and
// fatigue; mirrors src/model/feedback.rs.

// θ_{t+1−k} from the trial's ring of past angles, where θ = θ_t.
fn trainer_before(p: TrialParams, trial: u32, t: u32, theta: f32) -> f32 {
    if (p.trainer.horizon == 1u) {
        return theta;
    }
    return floats[past_at(trial) + (t + 1u + HISTORY - p.trainer.horizon) % HISTORY];
}

// θ_{t+1} kept once step t is finite, by a trainer in hindsight only.
fn trainer_remember(p: TrialParams, trial: u32, t: u32, theta_next: f32) {
    if (p.trainer.horizon > 1u) {
        floats[past_at(trial) + (t + 1u) % HISTORY] = theta_next;
    }
}

// The feedback given about step t: none unless attentive and speaking, none
// if |Δ_t| < ε, else what the trainer believes correct, flipped unless the
// P(correct) draw succeeds.
fn trainer_feedback(p: TrialParams, t: u32, attentive: bool, before: f32, theta_next: f32, target_next: f32) -> f32 {
    if (!(attentive && trainer_speaks(p, t))) {
        return 0.0;
    }
    let after = abs(theta_next - target_next);
    let was = abs(before - target_next);
    if (abs(after - was) < p.trainer.threshold) {
        return 0.0;
    }
    let correct = trainer_believed(p, t, after, was);
    if (uniform01(draw(trial_key(p), t, PURPOSE_FEEDBACK_CORRECT, 0u).x) <= p.trainer.p_correct) {
        return correct;
    }
    return -correct;
}

// u ≤ P(feedback)·2^(−t/T), as ln u ≤ ln P − t·ln 2/T.
fn trainer_speaks(p: TrialParams, t: u32) -> bool {
    let u = uniform01(draw(trial_key(p), t, PURPOSE_FEEDBACK_GIVEN, 0u).x);
    return u <= p.trainer.p_feedback && (p.trainer.fade == 0.0 || ln_poly(u) <= p.trainer.ln_p - f32(t) * p.trainer.fade);
}

// +1 iff closer (τ = 0), else +1 with probability σ(Δ/τ): Δ ≥ τ·(ln u − ln(1 − u)).
fn trainer_believed(p: TrialParams, t: u32, after: f32, before: f32) -> f32 {
    var closer = after < before;
    if (p.trainer.noise != 0.0) {
        let u = uniform01(draw(trial_key(p), t, PURPOSE_FEEDBACK_NOISE, 0u).x);
        closer = u < 1.0 && before - after >= p.trainer.noise * (ln_poly(u) - ln_poly(1.0 - u));
    }
    return select(-1.0, 1.0, closer);
}

// Whether the trainer is attentive at step t + 1, from step t's.
fn trainer_attend(p: TrialParams, t: u32, attentive: bool) -> bool {
    if (p.trainer.leave == 0.0) {
        return true;
    }
    let v = uniform01(draw(trial_key(p), t, PURPOSE_ATTENTION, 0u).x);
    return select(v <= p.trainer.back, v > p.trainer.leave, attentive);
}

// d + k steps after step t + 1, k from the top 24 bits of a draw, in integers.
fn trainer_lateness(p: TrialParams, t: u32) -> u32 {
    if (p.trainer.jitter == 0u) {
        return p.trainer.delay;
    }
    let w = draw(trial_key(p), t, PURPOSE_FEEDBACK_DELAY, 0u).x >> 8u;
    return p.trainer.delay + ((w * (p.trainer.jitter + 1u)) >> 24u);
}

// h_{t+1}: what was given about step t, or what arrives from earlier steps.
fn trainer_receive(p: TrialParams, st: ptr<function, TrialState>, t: u32, given: f32) -> f32 {
    if (p.trainer.delay == 0u && p.trainer.jitter == 0u) {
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
    return p.trainer.smear * human + p.trainer.scale * h;
}
