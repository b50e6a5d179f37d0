// Entry points for tests only: each calls one stage of the model on inputs
// from the CPU, so that src/backend/gpu/probe.rs can set it beside its CPU
// mirror. One invocation per case; a case's first input word is the index
// of its trial's parameters. Floats travel as their bits.

@group(0) @binding(0) var<storage, read> config: Config;
@group(0) @binding(1) var<storage, read> params: array<TrialParams>;
@group(0) @binding(2) var<storage, read_write> active_set: array<u32>;
@group(0) @binding(3) var<storage, read> input: array<u32>;
@group(0) @binding(4) var<storage, read_write> output: array<u32>;
// Named by the shared stages (transition.wgsl); no probe uses it.
@group(0) @binding(5) var<storage, read_write> bins: array<f32>;

fn real(i: u32) -> f32 {
    return bitcast<f32>(input[i]);
}

fn put(i: u32, x: f32) {
    output[i] = bitcast<u32>(x);
}

// §7: in = key, counter (6 words); out = the block, its four uniforms and
// its four normals (12 words).
@compute @workgroup_size(64)
fn probe_rng(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 6u * i;
    let w = philox4x32_10(
        vec4<u32>(input[a + 2u], input[a + 3u], input[a + 4u], input[a + 5u]),
        vec2<u32>(input[a], input[a + 1u]),
    );
    let o = 12u * i;
    let z = normal4(w);
    for (var k = 0u; k < 4u; k++) {
        output[o + k] = w[k];
        put(o + 4u + k, uniform01(w[k]));
        put(o + 8u + k, z[k]);
    }
}

// §1: in = trial, t, θ, a, e; out = θ*(t), the next θ, r(e), θ normalised.
@compute @workgroup_size(64)
fn probe_task(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 5u * i;
    let p = params[input[a]];
    let o = 4u * i;
    put(o, task_target(p, input[a + 1u]));
    put(o + 1u, task_step(p, real(a + 2u), real(a + 3u)));
    put(o + 2u, task_reward(p, real(a + 4u)));
    put(o + 3u, task_normalize(p, real(a + 2u)));
}

// §2: in = trial, t, m (8); out = u(t), m after step t's samples (8), y.
@compute @workgroup_size(64)
fn probe_emg(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 10u * i;
    let p = params[input[a]];
    let t = input[a + 1u];
    var smoothed: array<f32, 8>;
    for (var c = 0u; c < 8u; c++) {
        smoothed[c] = real(a + 2u + c);
    }
    let u = emg_posture(p, t);
    emg_advance(p, &smoothed, u, t, PURPOSE_EMG);
    let o = 10u * i;
    put(o, u);
    for (var c = 0u; c < 8u; c++) {
        put(o + 1u + c, smoothed[c]);
    }
    put(o + 9u, emg_observe(p, smoothed));
}

// §3: in = trial, s (2); the active features go to active_set[m·i ..].
@compute @workgroup_size(64)
fn probe_tiles(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 3u * i;
    tiles_active(vec2<f32>(real(a + 1u), real(a + 2u)), config.active_count * i);
}

// §5 and TRAINERS.md §A: in = trial, t, θ, θ', θ*', H, a pattern of 64
// bits; out = h, H', the lateness at t, and Σ_k (k + 1)·h received at step
// t + k for k < 128, a ring starting empty and given ±1 where the pattern
// says (bit k mod 64, its sign by bit k + 1).
@compute @workgroup_size(64)
fn probe_feedback(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 8u * i;
    let p = params[input[a]];
    let t = input[a + 1u];
    let h = trainer_feedback(p, t, real(a + 2u), real(a + 3u), real(a + 4u));
    let o = 4u * i;
    put(o, h);
    put(o + 1u, trainer_smear(p, real(a + 5u), h));
    output[o + 2u] = trainer_lateness(p, t);
    var st: TrialState;
    var sum = 0.0;
    for (var k = 0u; k < 128u; k++) {
        let word = input[a + 6u + (k / 32u) % 2u];
        let next = input[a + 6u + ((k + 1u) / 32u) % 2u];
        var given = 0.0;
        if (((word >> (k % 32u)) & 1u) != 0u) {
            given = select(-1.0, 1.0, ((next >> ((k + 1u) % 32u)) & 1u) != 0u);
        }
        sum += f32(k + 1u) * trainer_receive(p, &st, t + k, given);
    }
    put(o + 3u, sum);
}

// §4: in = trial, t, μ, w_σᵀx; out = σ, a.
@compute @workgroup_size(64)
fn probe_agent(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 4u * i;
    let p = params[input[a]];
    let sigma = agent_sigma(p, real(a + 3u));
    put(2u * i, sigma);
    put(2u * i + 1u, agent_action(p, real(a + 2u), sigma, input[a + 1u]));
}

// §4.3–6 and TRAINERS.md §B: in = trial, r_mdp, H, V(s'), V(s), a, μ, σ, x,
// e_v, e, w, h, â (14 words); out = δ, then e_v, v, e_μ, w_μ, e_σ, w_σ of
// one feature after the step, each trace from e and each weight from w, then
// COACH's z_μ, w_μ, z_σ, w_σ from the same e and w, and TAMER's Ĥ (with
// uᵀx = V(s')) and step (13 words).
@compute @workgroup_size(64)
fn probe_learn(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 14u * i;
    let p = params[input[a]];
    let h = real(a + 12u);
    let delta = td_error(real(a + 1u), real(a + 2u), p.gamma, real(a + 3u), real(a + 4u));
    let u = learn_update(p, delta, real(a + 5u), real(a + 6u), real(a + 7u), h);
    let x = real(a + 8u);
    let e_v = critic_trace(p.critic_decay, real(a + 9u), x);
    let e_mu = actor_trace(p.lambda_w, real(a + 10u), u.deviation, x);
    let e_sigma = actor_trace(p.lambda_w, real(a + 10u), u.spread, x);
    let z_mu = actor_trace(p.coach_lambda, real(a + 10u), u.deviation, x);
    let z_sigma = actor_trace(p.coach_lambda, real(a + 10u), u.spread, x);
    let estimate = tamer_estimate(real(a + 3u), real(a + 13u));
    let o = 13u * i;
    put(o, delta);
    put(o + 1u, e_v);
    put(o + 2u, weight(real(a + 11u), u.step_v, e_v));
    put(o + 3u, e_mu);
    put(o + 4u, weight(real(a + 11u), u.step_mu, e_mu));
    put(o + 5u, e_sigma);
    put(o + 6u, weight(real(a + 11u), u.step_sigma, e_sigma));
    put(o + 7u, z_mu);
    put(o + 8u, weight(real(a + 11u), u.step_coach, z_mu));
    put(o + 9u, z_sigma);
    put(o + 10u, weight(real(a + 11u), u.step_coach, z_sigma));
    put(o + 11u, estimate);
    put(o + 12u, tamer_step(p, h, estimate, real(a + 13u)));
}

// TRAINERS.md §B `tamer`: in = trial, t, h, the window (WINDOW slots of s_0,
// s_1, â), u (one word per feature); out = u after h is credited.
fn probe_tamer_base(c: u32) -> u32 {
    return c * (3u + 3u * WINDOW + config.features);
}

fn tamer_seen(c: u32, k: u32) -> Seen {
    let a = probe_tamer_base(c) + 3u + 3u * (k % WINDOW);
    return Seen(real(a), real(a + 1u), real(a + 2u));
}

fn tamer_u(c: u32, i: u32) -> f32 {
    return bitcast<f32>(output[c * config.features + i]);
}

fn tamer_set_u(c: u32, i: u32, u: f32) {
    output[c * config.features + i] = bitcast<u32>(u);
}

// One workgroup per case, as the kernels credit.
@compute @workgroup_size(64)
fn probe_tamer(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let i = wid.x;
    let a = probe_tamer_base(i);
    let u = a + 3u + 3u * WINDOW;
    for (var f = lid; f < config.features; f += 64u) {
        output[i * config.features + f] = input[u + f];
    }
    storageBarrier();
    tamer_credit(params[input[a]], i, input[a + 1u], real(a + 2u), lid);
}
