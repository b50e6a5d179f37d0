// Entry points for tests only: each calls one stage of the model on inputs
// from the CPU, so that src/backend/gpu/probe.rs can set it beside its CPU
// mirror. One invocation per case; a case's first input word is the index
// of its trial's parameters. Floats travel as their bits.

// The bindings: `bindings::PROBE` (src/backend/gpu/bindings.rs), generated ahead of this file.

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
    var smoothed: array<f32, CHANNELS>;
    for (var c = 0u; c < CHANNELS; c++) {
        smoothed[c] = real(a + 2u + c);
    }
    let u = emg_posture(p, t);
    emg_advance(p, &smoothed, u, t, PURPOSE_EMG);
    let o = 10u * i;
    put(o, u);
    for (var c = 0u; c < CHANNELS; c++) {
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

// §5 and TRAINERS.md §A, §E: in = trial, t, θ, θ', θ*', H, a pattern of 64
// bits; out = h, H', the lateness at t, Σ_k (k + 1)·h received at step
// t + k for k < 128 (a ring starting empty and given ±1 where the pattern
// says: bit k mod 64, its sign by bit k + 1), h when inattentive, and the
// attention after step t from attentive and from inattentive.
@compute @workgroup_size(64)
fn probe_feedback(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 8u * i;
    let p = params[input[a]];
    let t = input[a + 1u];
    let h = trainer_feedback(p, t, true, real(a + 2u), real(a + 3u), real(a + 4u));
    let o = 7u * i;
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
    put(o + 4u, trainer_feedback(p, t, false, real(a + 2u), real(a + 3u), real(a + 4u)));
    output[o + 5u] = select(0u, 1u, trainer_attend(p, t, true));
    output[o + 6u] = select(0u, 1u, trainer_attend(p, t, false));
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

// §4.3–6: in = trial, r_mdp, H, V(s'), V(s), a, μ, σ, x, e_v, e, w (12
// words); out = δ, then e_v, v, e_μ, w_μ, e_σ, w_σ of one feature after the
// step, each trace from e and each weight from w (7 words).
@compute @workgroup_size(64)
fn probe_learn(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 12u * i;
    let p = params[input[a]];
    let delta = td_error(real(a + 1u), real(a + 2u), p.agent.gamma, real(a + 3u), real(a + 4u));
    let u = learn_update(p, 0.0, delta, real(a + 5u), real(a + 6u), real(a + 7u));
    let x = real(a + 8u);
    let e_v = critic_trace(p.agent.critic_decay, real(a + 9u), x);
    let e_mu = actor_trace(p.agent.lambda_w, real(a + 10u), u.deviation, x);
    let e_sigma = actor_trace(p.agent.lambda_w, real(a + 10u), u.spread, x);
    let o = 7u * i;
    put(o, delta);
    put(o + 1u, e_v);
    put(o + 2u, weight(real(a + 11u), u.step_v, e_v));
    put(o + 3u, e_mu);
    put(o + 4u, weight(real(a + 11u), u.step_mu, e_mu));
    put(o + 5u, e_sigma);
    put(o + 6u, weight(real(a + 11u), u.step_sigma, e_sigma));
}

// TRAINERS.md §B, each trial's rule through the table's dispatch: in =
// trial, then H, h, read, â, δ, a, μ, σ, x, slot (2), w (2), A_h, pow (15
// words); out = shaping (2), step, the slot and w after `learn` (4), w after
// `fold` (3, from (w, 0) and the slot), `idle` and `settle` of the slot (4):
// 14 words.
@compute @workgroup_size(64)
fn probe_rule(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= config.trials) {
        return;
    }
    let a = 16u * i;
    let p = params[input[a]];
    let feedback = real(a + 2u);
    let shaping = rule_shaping(p, real(a + 1u), feedback, real(a + 3u), real(a + 4u));
    let step = rule_step(p, feedback);
    let u = learn_update(p, step, real(a + 5u), real(a + 6u), real(a + 7u), real(a + 8u));
    let given = vec2<f32>(real(a + 10u), real(a + 11u));
    var slot = given;
    var w = vec2<f32>(real(a + 12u), real(a + 13u));
    rule_learn(p, &slot, &w, u, real(a + 9u));
    var folded = vec3<f32>(real(a + 12u), real(a + 13u), 0.0);
    rule_fold(p, given, real(a + 14u), &folded);
    let idle = rule_idle(p, given, real(a + 15u));
    let settled = rule_settle(p, given);
    let o = 14u * i;
    let out = array<f32, 14>(
        shaping.x, shaping.y, step, slot.x, slot.y, w.x, w.y,
        folded.x, folded.y, folded.z, idle.x, idle.y, settled.x, settled.y,
    );
    for (var k = 0u; k < 14u; k++) {
        put(o + k, out[k]);
    }
}

// TRAINERS.md §B, a rule's `act` and `after` on a trial's own state: in =
// trial, t, h, â, s_{t+1} (6 words); `floats` holds each case's own
// state, `config.rule_stride` floats of `floats`, and the probe reads it back. One
// workgroup per case, as the dense kernel steps a trial (lanes.wgsl).
@compute @workgroup_size(WORKGROUP)
fn probe_after(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let c = wid.x;
    let a = 6u * c;
    let p = params[input[a]];
    let t = input[a + 1u];
    if (lid == 0u) {
        rule_act(p, c, t, real(a + 3u));
    }
    storageBarrier();
    rule_after(p, c, t, real(a + 2u), vec2<f32>(real(a + 4u), real(a + 5u)), lid);
}
