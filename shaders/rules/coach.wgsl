// TRAINERS.md §B `coach`: the feedback as the actor's advantage, through
// each feature's traces z = (z_μ, z_σ). Mirrors src/model/rules/coach.rs.

// `Coach` (λ_c and α_c·β) and `coach_of(p)` are generated from the Rust
// struct (`constants!`).

fn coach_shaping(p: TrialParams, human: f32, feedback: f32, read: f32, applied: f32) -> vec2<f32> {
    return vec2<f32>(0.0);
}

fn coach_step(p: TrialParams, feedback: f32) -> f32 {
    return coach_of(p).step * feedback;
}

// z ← λ_c·z + g·x with the actor's gradients g, then w ← w + α_c·β·h·z.
fn coach_learn(p: TrialParams, z: ptr<function, vec2<f32>>, w: ptr<function, vec2<f32>>, u: Update, x: f32) {
    let lambda = coach_of(p).lambda;
    (*z).x = actor_trace(lambda, (*z).x, u.deviation, x);
    (*w).x = weight((*w).x, u.step_rule, (*z).x);
    (*z).y = actor_trace(lambda, (*z).y, u.spread, x);
    (*w).y = weight((*w).y, u.step_rule, (*z).y);
}

// w moves by α_c·β·z(τ)·A_h(τ, s).
fn coach_fold(p: TrialParams, z: vec2<f32>, a_h: f32, w: ptr<function, vec3<f32>>) {
    let step = coach_of(p).step;
    (*w).x += step * z.x * a_h;
    (*w).y += step * z.y * a_h;
}

fn coach_idle(p: TrialParams, z: vec2<f32>, pow: f32) -> vec2<f32> {
    return z * pow;
}

// Dropped with the actor's traces.
fn coach_settle(p: TrialParams, z: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(0.0);
}

