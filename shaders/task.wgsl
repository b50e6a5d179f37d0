// MODEL.md §1: the tracking task; mirrors src/model/task.rs.

fn task_target(p: TrialParams, t: u32) -> f32 {
    let cycles = f32(t) / p.task.period;
    let phase = cycles - floor(cycles + 0.5);
    return p.task.center + p.task.amplitude * sin(6.28318530717959 * phase);
}

fn task_step(p: TrialParams, theta: f32, action: f32) -> f32 {
    let displacement = clamp(action, -p.task.action_clip, p.task.action_clip);
    return clamp(theta + displacement, p.task.theta_lo, p.task.theta_hi);
}

fn task_reward(p: TrialParams, error: f32) -> f32 {
    if (error < p.task.error_threshold) {
        return 1.0;
    }
    return -error / (p.task.theta_hi - p.task.theta_lo);
}

fn task_normalize(p: TrialParams, theta: f32) -> f32 {
    return (theta - p.task.theta_lo) / (p.task.theta_hi - p.task.theta_lo);
}
