// MODEL.md §4.3–6: the TD error and the per-feature updates of the traces
// and weights, which the rules' own updates use too; mirrors src/model/learn.rs. Both kernels call these: the dense
// one for every feature, the lazy one for the features of s_t.

// §4.3: δ = r + γ·vᵀx(s_{t+1}) − vᵀx(s_t), with r = r_{t+1} + what the feedback adds.
fn td_error(mdp_reward: f32, shaping: f32, gamma: f32, v_next: f32, v_now: f32) -> f32 {
    return mdp_reward + shaping + gamma * v_next - v_now;
}

// What §4.4–6 apply to every feature at one step (learn::Update).
struct Update {
    delta: f32,
    step_v: f32,
    step_mu: f32,
    step_sigma: f32,
    deviation: f32,
    spread: f32,
    step_rule: f32,
}

// `step_rule` is the rule's step at this step (`rule_step`).
fn learn_update(p: TrialParams, step_rule: f32, delta: f32, action: f32, mu: f32, sigma: f32) -> Update {
    let deviation = action - mu;
    return Update(
        delta,
        p.agent.alpha_v * delta,
        p.agent.alpha_mu * delta,
        p.agent.alpha_sigma * delta,
        deviation,
        deviation * deviation - sigma * sigma,
        step_rule,
    );
}

// §4.4: e_v ← min(1, λ_v·γ·e_v + x).
fn critic_trace(critic_decay: f32, e_v: f32, x: f32) -> f32 {
    return min(critic_decay * e_v + x, 1.0);
}

// §4.5–6: e ← λ_w·e + g·x (a rule's traces decay by their own λ).
fn actor_trace(lambda_w: f32, e: f32, gradient: f32, x: f32) -> f32 {
    return lambda_w * e + gradient * x;
}

// §4.4–6: w ← w + α·δ·e, step = α·δ (or a rule's step).
fn weight(w: f32, step: f32, e: f32) -> f32 {
    return w + step * e;
}
