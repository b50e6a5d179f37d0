// MODEL.md §4.1–2: the actor-critic's policy; mirrors src/model/agent.rs.
// The TD error and the weight and trace updates are in learn.wgsl.

fn agent_sigma(p: TrialParams, w_sigma_x: f32) -> f32 {
    return max(p.agent.sigma_min, exp(w_sigma_x));
}

fn agent_action(p: TrialParams, mu: f32, sigma: f32, t: u32) -> f32 {
    let w = draw(trial_key(p), t, PURPOSE_POLICY, 0u);
    return mu + sigma * normal_pair(w.x, w.y).x;
}

// â = clip(a, −clip, clip)/clip: the applied displacement, normalised.
fn agent_applied(p: TrialParams, action: f32) -> f32 {
    return clamp(action, -p.task.action_clip, p.task.action_clip) / p.task.action_clip;
}
