// MODEL.md §1: the tracking task; mirrors src/model/task.rs.

fn task_target(p: TrialParams, t: u32) -> f32 {
    let cycles = f32(t) / p.period;
    let phase = cycles - floor(cycles + 0.5);
    return p.center + p.amplitude * sin(6.28318530717959 * phase);
}

fn task_step(p: TrialParams, theta: f32, action: f32) -> f32 {
    let displacement = clamp(action, -p.action_clip, p.action_clip);
    return clamp(theta + displacement, p.theta_lo, p.theta_hi);
}

fn task_reward(p: TrialParams, error: f32) -> f32 {
    if (error < p.error_threshold) {
        return 1.0;
    }
    return -error / (p.theta_hi - p.theta_lo);
}

fn task_normalize(p: TrialParams, theta: f32) -> f32 {
    return (theta - p.theta_lo) / (p.theta_hi - p.theta_lo);
}
