// The step entry point: one workgroup per trial, MODEL.md §4 as in
// src/backend/dense.rs. Invocation 0 runs the step's scalar part (policy,
// task, trainer, EMG, tiles, δ); then every invocation updates its share of
// the dense vectors and its rule's slots, the rule's `after` runs on the
// whole workgroup, and the dense x is moved to s_{t+1}.

// The bindings: `bindings::DENSE` (src/backend/gpu/bindings.rs), generated ahead of this file.

var<workgroup> wg_stop: u32;
var<workgroup> wg_update: Update;
var<workgroup> wg_bad: atomic<u32>;

fn vec_base(trial: u32, which: u32) -> u32 {
    return (trial * VECTORS + which) * config.features;
}

// wᵀx over the active features at active_set[offset ..], in index order.
fn dot_active(base: u32, offset: u32) -> f32 {
    var s = 0.0;
    for (var k = 0u; k < config.active_count; k++) {
        s += vecs[base + active_set[offset + k]];
    }
    return s;
}

// The scalar part of step t (dense::State::step up to δ). Returns 1 when
// the trial has stopped; state changes only when the step is finite.
fn scalar_stage(trial: u32, t: u32) -> u32 {
    let p = params[trial];
    var st = state[trial];
    if (st.stopped != 0u) {
        return 1u;
    }
    let cur = trial * 2u * config.active_count;
    let next = cur + config.active_count;

    // §4.1: the policy at s_t.
    let mu = dot_active(vec_base(trial, W_MU), cur);
    let w_sigma_x = dot_active(vec_base(trial, W_SIGMA), cur);
    let sigma = agent_sigma(p, w_sigma_x);
    if (!(is_finite(mu) && is_finite(w_sigma_x) && is_finite(sigma))) {
        state[trial].stopped = 1u;
        return 1u;
    }
    // What the rule reads of s_t; §4.2, §1, §5, §2, §3: act, move,
    // feedback, and s_{t+1}.
    var read = 0.0;
    if (rule_reads(p.rule)) {
        for (var k = 0u; k < config.active_count; k++) {
            read += rule_read(p, trial, active_set[cur + k]);
        }
    }
    let tr = transition(p, trial, t, &st, mu, sigma, read);
    tiles_active(tr.s, next);

    // §4.3: the TD error.
    let v_next = dot_active(vec_base(trial, V), next);
    let v_now = dot_active(vec_base(trial, V), cur);
    let delta = td_error(tr.mdp_reward, tr.shaping, p.agent.gamma, v_next, v_now);
    if (!is_finite(delta)) {
        state[trial].stopped = 1u;
        return 1u;
    }
    wg_update = learn_update(p, rule_step(p, tr.feedback), delta, tr.action, mu, sigma);
    rule_act(p, trial, t, tr.applied);
    wg_feedback = tr.feedback;
    wg_s_next = tr.s;
    record_step(p, trial, t, &st, tr, sigma);
    state[trial] = st;
    return 0u;
}

@compute @workgroup_size(WORKGROUP)
fn step_trials(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let trial = wid.x;
    let n = config.features;
    let m = config.active_count;
    let cur = trial * 2u * m;
    let next = cur + m;
    let x = vec_base(trial, X);
    // A trial still running starts where the last dispatch ended; one
    // behind it was cut short, which the host reports.
    if (lid == 0u && state[trial].stopped == 0u && state[trial].steps_run != config.t_begin) {
        atomicAdd(&progress[0], 1u);
    }
    for (var t = config.t_begin; t < config.t_end; t++) {
        if (trial == 0u && t == CUT_SHORT) {
            break;
        }
        if (lid == 0u) {
            wg_stop = scalar_stage(trial, t);
        }
        if (workgroupUniformLoad(&wg_stop) != 0u) {
            break;
        }
        // §4.4–6 on every feature, as written, and the rule's slot.
        let u = workgroupUniformLoad(&wg_update);
        let p = params[trial];
        let critic_decay = p.agent.critic_decay;
        let lambda_w = p.agent.lambda_w;
        for (var i = lid; i < n; i += WORKGROUP) {
            let xi = vecs[x + i];
            let e_v = critic_trace(critic_decay, vecs[vec_base(trial, E_V) + i], xi);
            vecs[vec_base(trial, E_V) + i] = e_v;
            let v = weight(vecs[vec_base(trial, V) + i], u.step_v, e_v);
            vecs[vec_base(trial, V) + i] = v;
            let e_mu = actor_trace(lambda_w, vecs[vec_base(trial, E_MU) + i], u.deviation, xi);
            vecs[vec_base(trial, E_MU) + i] = e_mu;
            var w: vec2<f32>;
            w.x = weight(vecs[vec_base(trial, W_MU) + i], u.step_mu, e_mu);
            let e_sigma = actor_trace(lambda_w, vecs[vec_base(trial, E_SIGMA) + i], u.spread, xi);
            vecs[vec_base(trial, E_SIGMA) + i] = e_sigma;
            w.y = weight(vecs[vec_base(trial, W_SIGMA) + i], u.step_sigma, e_sigma);
            var slot = rule_slot(p, trial, i);
            rule_learn(p, &slot, &w, u, xi);
            set_rule_slot(p, trial, i, slot);
            vecs[vec_base(trial, W_MU) + i] = w.x;
            vecs[vec_base(trial, W_SIGMA) + i] = w.y;
            if (!(is_finite(v) && is_finite(w.x) && is_finite(w.y))) {
                atomicOr(&wg_bad, 1u);
            }
        }
        storageBarrier();
        // ... and whatever the rule does after the step.
        let feedback = workgroupUniformLoad(&wg_feedback);
        rule_after(p, trial, t, feedback, workgroupUniformLoad(&wg_s_next), lid);
        // s_t ← s_{t+1}: clear x at the old features, then set it at the new.
        for (var k = lid; k < m; k += WORKGROUP) {
            vecs[x + active_set[cur + k]] = 0.0;
        }
        storageBarrier();
        for (var k = lid; k < m; k += WORKGROUP) {
            let i = active_set[next + k];
            vecs[x + i] = 1.0;
            active_set[cur + k] = i;
        }
        storageBarrier();
    }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_bad) != 0u) {
        state[trial].weights_bad = 1u;
    }
    if (lid == 0u) {
        atomicAdd(&progress[1], 1u);
    }
}
