// The lazy step kernel: one workgroup per trial, MODEL.md §4 as
// src/backend/lazy.rs applies it. A feature keeps its weights and actor traces
// as of the step τ it was last active; while idle its weights grow by
// α·e(τ)·A(τ, t), where the ring holds A_c and A_λ for the last K values of
// τ, and it is brought up to date when next touched. About 4·m records are
// touched per step instead of every feature's six vectors.

override WORKGROUP: u32 = 64u;

// One feature, byte for byte as lazy::Record.
struct Record {
    w_mu: f32,
    w_sigma: f32,
    v: f32,
    e_mu: f32,
    e_sigma: f32,
    // τ + 1, or 0 for no live trace (zeroed memory is the state before step 0).
    since: u32,
}

@group(0) @binding(0) var<storage, read> config: Config;
@group(0) @binding(1) var<storage, read> params: array<TrialParams>;
@group(0) @binding(2) var<storage, read_write> state: array<TrialState>;
// Per trial, one record per feature.
@group(0) @binding(3) var<storage, read_write> records: array<Record>;
// Per trial, the active features of s_t, then those of s_{t+1}.
@group(0) @binding(4) var<storage, read_write> active_set: array<u32>;
// Per trial and bin: one sum per curve column, then the steps (BIN_FIELDS).
@group(0) @binding(5) var<storage, read_write> bins: array<f32>;
// Per trial and ring slot τ & (slots − 1): s_τ, A_c(τ, t), A_λ(τ, t).
@group(0) @binding(6) var<storage, read_write> ring: array<vec4<f32>>;
// Per trial, (c^j, λ_w^j) for j in 0..=K.
@group(0) @binding(7) var<storage, read> powers: array<vec2<f32>>;

var<workgroup> wg_stop: u32;
var<workgroup> wg_update: Update;
var<workgroup> wg_s_next: vec2<f32>;
var<workgroup> wg_bad: atomic<u32>;

fn record_index(trial: u32, i: u32) -> u32 {
    return trial * config.features + i;
}

fn ring_index(trial: u32, tau: u32) -> u32 {
    return trial * config.slots + (tau & (config.slots - 1u));
}

// (A_c, A_λ) since a record's τ, up to the last step.
fn sums(trial: u32, since: u32) -> vec2<f32> {
    if (since == 0u) {
        return vec2<f32>(0.0);
    }
    return ring[ring_index(trial, since - 1u)].zw;
}

// (w_μ, w_σ, v) with the sums a = (A_c, A_λ) folded in (lazy::Record::weights).
fn weights(p: TrialParams, r: Record, a: vec2<f32>) -> vec3<f32> {
    return vec3<f32>(
        r.w_mu + p.alpha_mu * r.e_mu * a.y,
        r.w_sigma + p.alpha_sigma * r.e_sigma * a.y,
        r.v + p.alpha_v * a.x,
    );
}

fn store(index: u32, r: Record) {
    records[index] = r;
    if (!(is_finite(r.w_mu) && is_finite(r.w_sigma) && is_finite(r.v))) {
        atomicOr(&wg_bad, 1u);
    }
}

// Feature i brought to step t − 1 with no live trace left (lazy::Record::catch_up).
fn catch_up(p: TrialParams, trial: u32, i: u32, t: u32) {
    let index = record_index(trial, i);
    let r = records[index];
    if (r.since == 0u) {
        return;
    }
    let w = weights(p, r, sums(trial, r.since));
    let decay = powers[trial * (config.follow + 1u) + t - r.since].y;
    store(index, Record(w.x, w.y, w.z, r.e_mu * decay, r.e_sigma * decay, 0u));
}

// The scalar part of step t, after s_t's features were caught up: the policy,
// the transition, V(s_{t+1}) and δ. Returns 1 when the trial has stopped.
fn lazy_scalar_stage(trial: u32, t: u32) -> u32 {
    let p = params[trial];
    var st = state[trial];
    if (st.stopped != 0u) {
        return 1u;
    }
    let m = config.active_count;
    let cur = trial * 2u * m;
    let next = cur + m;
    // §4.1: the policy and V(s_t), three sums in index order.
    var mu = 0.0;
    var w_sigma_x = 0.0;
    var v_now = 0.0;
    for (var k = 0u; k < m; k++) {
        let r = records[record_index(trial, active_set[cur + k])];
        mu += r.w_mu;
        w_sigma_x += r.w_sigma;
        v_now += r.v;
    }
    let sigma = agent_sigma(p, w_sigma_x);
    if (!(is_finite(mu) && is_finite(w_sigma_x) && is_finite(sigma))) {
        state[trial].stopped = 1u;
        return 1u;
    }
    // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
    let tr = transition(p, t, &st, mu, sigma);
    tiles_active(tr.s, next);
    // §4.3: the TD error, V(s_{t+1}) with the weights before this step's update.
    var v_next = 0.0;
    for (var k = 0u; k < m; k++) {
        let r = records[record_index(trial, active_set[next + k])];
        v_next += r.v + p.alpha_v * sums(trial, r.since).x;
    }
    let delta = td_error(tr.mdp_reward, tr.human, p.gamma, v_next, v_now);
    if (!is_finite(delta)) {
        state[trial].stopped = 1u;
        return 1u;
    }
    wg_update = learn_update(p, delta, tr.action, mu, sigma);
    wg_s_next = tr.s;
    record_step(trial, t, &st, tr, sigma);
    state[trial] = st;
    return 0u;
}

@compute @workgroup_size(WORKGROUP)
fn step_lazy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let trial = wid.x;
    let m = config.active_count;
    let k_follow = config.follow;
    let cur = trial * 2u * m;
    let next = cur + m;
    let p = params[trial];
    let pow_base = trial * (k_follow + 1u);
    for (var t = config.t_begin; t < config.t_end; t++) {
        // s_t's features, up to date.
        for (var k = lid; k < m; k += WORKGROUP) {
            catch_up(p, trial, active_set[cur + k], t);
        }
        storageBarrier();
        if (lid == 0u) {
            wg_stop = lazy_scalar_stage(trial, t);
        }
        if (workgroupUniformLoad(&wg_stop) != 0u) {
            break;
        }
        storageBarrier();
        let u = workgroupUniformLoad(&wg_update);
        // §4.4–6 where x = 1, whose critic trace is min(c·e_v + 1, 1) = 1.
        for (var k = lid; k < m; k += WORKGROUP) {
            let index = record_index(trial, active_set[cur + k]);
            var r = records[index];
            r.v = weight(r.v, u.step_v, 1.0);
            r.e_mu = actor_trace(p.lambda_w, r.e_mu, u.deviation, 1.0);
            r.w_mu = weight(r.w_mu, u.step_mu, r.e_mu);
            r.e_sigma = actor_trace(p.lambda_w, r.e_sigma, u.spread, 1.0);
            r.w_sigma = weight(r.w_sigma, u.step_sigma, r.e_sigma);
            r.since = t + 1u;
            store(index, r);
        }
        // ... and where x = 0, into the sums of the last K steps.
        let lo = select(0u, t - k_follow, t >= k_follow);
        for (var tau = lo + lid; tau < t; tau += WORKGROUP) {
            let j = ring_index(trial, tau);
            let pw = powers[pow_base + t - tau];
            ring[j] = vec4<f32>(ring[j].xy, ring[j].z + u.delta * pw.x, ring[j].w + u.delta * pw.y);
        }
        storageBarrier();
        // Step t − K leaves the ring: its features still idle since are settled.
        if (t >= k_follow) {
            let tau = t - k_follow;
            let slot = ring[ring_index(trial, tau)];
            for (var k = lid; k < m; k += WORKGROUP) {
                let index = record_index(trial, tile_feature(slot.xy, k));
                let r = records[index];
                if (r.since == tau + 1u) {
                    let w = weights(p, r, slot.zw);
                    store(index, Record(w.x, w.y, w.z, 0.0, 0.0, 0u));
                }
            }
        }
        storageBarrier();
        // Slot t + 1 now holds s_{t+1} (its old step was settled), and s_t ← s_{t+1}.
        if (lid == 0u) {
            ring[ring_index(trial, t + 1u)] = vec4<f32>(wg_s_next, 0.0, 0.0);
        }
        for (var k = lid; k < m; k += WORKGROUP) {
            active_set[cur + k] = active_set[next + k];
        }
        storageBarrier();
    }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_bad) != 0u) {
        state[trial].weights_bad = 1u;
    }
}
