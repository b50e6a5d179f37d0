// The step entry point: one workgroup per trial, MODEL.md §4 as in
// src/backend/cpu_ref.rs. Invocation 0 runs the step's scalar part (policy,
// task, trainer, EMG, tiles, δ); then every invocation updates its share of
// the dense vectors, and the dense x is moved to s_{t+1}.

override WORKGROUP: u32 = 64u;

@group(0) @binding(0) var<storage, read> config: Config;
@group(0) @binding(1) var<storage, read> params: array<TrialParams>;
@group(0) @binding(2) var<storage, read_write> state: array<TrialState>;
// Per trial, seven vectors of `features`: w_μ, w_σ, v, e_μ, e_σ, e_v, x.
@group(0) @binding(3) var<storage, read_write> vecs: array<f32>;
// Per trial, the active features of s_t, then those of s_{t+1}.
@group(0) @binding(4) var<storage, read_write> active_set: array<u32>;
// Per trial and bin: Σ error, Σ MDP reward, Σ H, feedbacks, Σ σ, steps.
@group(0) @binding(5) var<storage, read_write> bins: array<f32>;

var<workgroup> wg_stop: u32;
var<workgroup> wg_step: vec3<f32>;
var<workgroup> wg_deviation: vec2<f32>;
var<workgroup> wg_bad: atomic<u32>;

const W_MU: u32 = 0u;
const W_SIGMA: u32 = 1u;
const V: u32 = 2u;
const E_MU: u32 = 3u;
const E_SIGMA: u32 = 4u;
const E_V: u32 = 5u;
const X: u32 = 6u;

fn vec_base(trial: u32, which: u32) -> u32 {
    return (trial * 7u + which) * config.features;
}

// wᵀx over the active features at active_set[offset ..], in index order.
fn dot_active(base: u32, offset: u32) -> f32 {
    var s = 0.0;
    for (var k = 0u; k < config.active_count; k++) {
        s += vecs[base + active_set[offset + k]];
    }
    return s;
}

// The scalar part of step t (cpu_ref::State::step up to δ). Returns 1 when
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
    // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
    let tr = transition(p, t, st, mu, sigma);
    tiles_active(tr.s, next);

    // §4.3: the TD error of r = r_{t+1} + H_{t+1}.
    let r = tr.mdp_reward + tr.human;
    let delta = r + p.gamma * dot_active(vec_base(trial, V), next) - dot_active(vec_base(trial, V), cur);
    if (!is_finite(delta)) {
        state[trial].stopped = 1u;
        return 1u;
    }
    let deviation = tr.action - mu;
    wg_deviation = vec2<f32>(deviation, deviation * deviation - sigma * sigma);
    wg_step = vec3<f32>(p.alpha_v * delta, p.alpha_mu * delta, p.alpha_sigma * delta);
    record_step(trial, t, &st, tr, sigma);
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
    for (var t = config.t_begin; t < config.t_end; t++) {
        if (lid == 0u) {
            wg_stop = scalar_stage(trial, t);
        }
        if (workgroupUniformLoad(&wg_stop) != 0u) {
            break;
        }
        // §4.4–6 on every feature, as written.
        let step = wg_step;
        let dev = wg_deviation;
        let critic_decay = params[trial].critic_decay;
        let lambda_w = params[trial].lambda_w;
        for (var i = lid; i < n; i += WORKGROUP) {
            let xi = vecs[x + i];
            let e_v = min(critic_decay * vecs[vec_base(trial, E_V) + i] + xi, 1.0);
            vecs[vec_base(trial, E_V) + i] = e_v;
            let v = vecs[vec_base(trial, V) + i] + step.x * e_v;
            vecs[vec_base(trial, V) + i] = v;
            let e_mu = lambda_w * vecs[vec_base(trial, E_MU) + i] + dev.x * xi;
            vecs[vec_base(trial, E_MU) + i] = e_mu;
            let w_mu = vecs[vec_base(trial, W_MU) + i] + step.y * e_mu;
            vecs[vec_base(trial, W_MU) + i] = w_mu;
            let e_sigma = lambda_w * vecs[vec_base(trial, E_SIGMA) + i] + dev.y * xi;
            vecs[vec_base(trial, E_SIGMA) + i] = e_sigma;
            let w_sigma = vecs[vec_base(trial, W_SIGMA) + i] + step.z * e_sigma;
            vecs[vec_base(trial, W_SIGMA) + i] = w_sigma;
            if (!(is_finite(v) && is_finite(w_mu) && is_finite(w_sigma))) {
                atomicOr(&wg_bad, 1u);
            }
        }
        storageBarrier();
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
}
