// The step entry point: one workgroup per trial, MODEL.md §4 as in
// src/backend/dense.rs. Invocation 0 runs the step's scalar part (policy,
// task, trainer, EMG, tiles, δ); then every invocation updates its share of
// the dense vectors (with COACH's traces), TAMER's credit is shared out, and
// the dense x is moved to s_{t+1}.

@group(0) @binding(0) var<storage, read> config: Config;
@group(0) @binding(1) var<storage, read> params: array<TrialParams>;
@group(0) @binding(2) var<storage, read_write> state: array<TrialState>;
// Per trial, ten vectors of `features`: w_μ, w_σ, v, e_μ, e_σ, e_v, x, and
// COACH's z_μ, z_σ and TAMER's u (zero for the other models).
@group(0) @binding(3) var<storage, read_write> vecs: array<f32>;
// Per trial, the active features of s_t, then those of s_{t+1}.
@group(0) @binding(4) var<storage, read_write> active_set: array<u32>;
// Per trial and bin: one sum per curve column, then the steps (BIN_FIELDS).
@group(0) @binding(5) var<storage, read_write> bins: array<f32>;
// Per trial, TAMER's window (window.wgsl).
@group(0) @binding(6) var<storage, read_write> window: array<Seen>;
// The batch's dispatch record, bound whole: [0] trials found behind where
// the last dispatch should have left them (cut short), [1] workgroups done.
@group(0) @binding(7) var<storage, read_write> progress: array<atomic<u32>, 2>;

var<workgroup> wg_stop: u32;
var<workgroup> wg_update: Update;
var<workgroup> wg_bad: atomic<u32>;

const W_MU: u32 = 0u;
const W_SIGMA: u32 = 1u;
const V: u32 = 2u;
const E_MU: u32 = 3u;
const E_SIGMA: u32 = 4u;
const E_V: u32 = 5u;
const X: u32 = 6u;
const Z_MU: u32 = 7u;
const Z_SIGMA: u32 = 8u;
const U: u32 = 9u;
const VECTORS: u32 = 10u;

fn vec_base(trial: u32, which: u32) -> u32 {
    return (trial * VECTORS + which) * config.features;
}

fn tamer_u(trial: u32, i: u32) -> f32 {
    return vecs[vec_base(trial, U) + i];
}

fn tamer_set_u(trial: u32, i: u32, u: f32) {
    vecs[vec_base(trial, U) + i] = u;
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
    // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
    var u_x = 0.0;
    if (p.feedback_model == MODEL_TAMER) {
        u_x = dot_active(vec_base(trial, U), cur);
    }
    let tr = transition(p, t, &st, mu, sigma, u_x);
    tiles_active(tr.s, next);

    // §4.3: the TD error.
    let v_next = dot_active(vec_base(trial, V), next);
    let v_now = dot_active(vec_base(trial, V), cur);
    let delta = td_error(tr.mdp_reward, tr.shaping, p.gamma, v_next, v_now);
    if (!is_finite(delta)) {
        state[trial].stopped = 1u;
        return 1u;
    }
    wg_update = learn_update(p, delta, tr.action, mu, sigma, tr.feedback);
    if (p.feedback_model == MODEL_TAMER) {
        tamer_act(trial, t, tr.applied);
    }
    wg_feedback = tr.feedback;
    wg_s_next = tr.s;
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
        // §4.4–6 on every feature, as written.
        let u = workgroupUniformLoad(&wg_update);
        let critic_decay = params[trial].critic_decay;
        let lambda_w = params[trial].lambda_w;
        let coach = params[trial].feedback_model == MODEL_COACH;
        let coach_lambda = params[trial].coach_lambda;
        for (var i = lid; i < n; i += WORKGROUP) {
            let xi = vecs[x + i];
            let e_v = critic_trace(critic_decay, vecs[vec_base(trial, E_V) + i], xi);
            vecs[vec_base(trial, E_V) + i] = e_v;
            let v = weight(vecs[vec_base(trial, V) + i], u.step_v, e_v);
            vecs[vec_base(trial, V) + i] = v;
            let e_mu = actor_trace(lambda_w, vecs[vec_base(trial, E_MU) + i], u.deviation, xi);
            vecs[vec_base(trial, E_MU) + i] = e_mu;
            var w_mu = weight(vecs[vec_base(trial, W_MU) + i], u.step_mu, e_mu);
            vecs[vec_base(trial, W_MU) + i] = w_mu;
            let e_sigma = actor_trace(lambda_w, vecs[vec_base(trial, E_SIGMA) + i], u.spread, xi);
            vecs[vec_base(trial, E_SIGMA) + i] = e_sigma;
            var w_sigma = weight(vecs[vec_base(trial, W_SIGMA) + i], u.step_sigma, e_sigma);
            vecs[vec_base(trial, W_SIGMA) + i] = w_sigma;
            // TRAINERS.md §B: COACH's traces and its step along them.
            if (coach) {
                let z_mu = actor_trace(coach_lambda, vecs[vec_base(trial, Z_MU) + i], u.deviation, xi);
                vecs[vec_base(trial, Z_MU) + i] = z_mu;
                w_mu = weight(w_mu, u.step_coach, z_mu);
                vecs[vec_base(trial, W_MU) + i] = w_mu;
                let z_sigma = actor_trace(coach_lambda, vecs[vec_base(trial, Z_SIGMA) + i], u.spread, xi);
                vecs[vec_base(trial, Z_SIGMA) + i] = z_sigma;
                w_sigma = weight(w_sigma, u.step_coach, z_sigma);
                vecs[vec_base(trial, W_SIGMA) + i] = w_sigma;
            }
            if (!(is_finite(v) && is_finite(w_mu) && is_finite(w_sigma))) {
                atomicOr(&wg_bad, 1u);
            }
        }
        storageBarrier();
        // TAMER's model of the human, credited with what arrived.
        let feedback = workgroupUniformLoad(&wg_feedback);
        let tamer = params[trial].feedback_model == MODEL_TAMER;
        if (tamer && feedback != 0.0) {
            tamer_credit(params[trial], trial, t, feedback, lid);
        }
        if (lid == 0u && tamer) {
            tamer_observe(trial, t, wg_s_next);
        }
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
