// The lazy step kernel: one workgroup per trial, MODEL.md §4 as
// src/backend/lazy.rs applies it. A feature keeps its weights and actor traces
// as of the step τ it was last active; while idle its weights grow by
// α·e(τ)·A(τ, t), where the ring holds A_c, A_λ and the rule's A_h for the
// last K values of τ, and it is brought up to date when next touched; its
// rule's slot (rules.wgsl) is kept beside it, as of τ. A step touches only
// active features' records, not every feature's six vectors: s_t's are read
// and written by the catch-up and the update and read by the policy,
// s_{t+1}'s read for V(s_{t+1}), and those of the step leaving the ring read
// and written by the settle. The step's sums and s_{t+1}'s tile
// coding are spread over the workgroup; the rest of the step's scalar work
// (the draws, the transition, δ) is the first invocation's.

// Record and Slot are lazy::Record and lazy::Slot, generated from them.

@group(0) @binding(0) var<uniform> config: Config;
@group(0) @binding(1) var<storage, read> params: array<TrialParams>;
@group(0) @binding(2) var<storage, read_write> state: array<TrialState>;
// Per trial, one record per feature.
@group(0) @binding(3) var<storage, read_write> records: array<Record>;
// Per trial, the active features of s_t, then those of s_{t+1}.
@group(0) @binding(4) var<storage, read_write> active_set: array<u32>;
// Per trial, its floats (layout.wgsl): its rule's own state, its trainer's
// past angles and its bins.
@group(0) @binding(5) var<storage, read_write> floats: array<f32>;
// Per trial and ring slot τ & (slots − 1): s_τ and the sums since τ.
@group(0) @binding(6) var<storage, read_write> ring: array<Slot>;
// Per trial, (c^j, λ_w^j, λ_r^j, 0) for j in 0..=K, λ_r its rule's decay.
@group(0) @binding(7) var<storage, read> powers: array<vec4<f32>>;
// The batch's dispatch record, bound whole: [0] trials found behind where
// the last dispatch should have left them (cut short), [1] workgroups done.
@group(0) @binding(8) var<storage, read_write> progress: array<atomic<u32>, 2>;

var<workgroup> wg_stop: u32;
var<workgroup> wg_update: Update;
var<workgroup> wg_bad: atomic<u32>;

fn record_index(trial: u32, i: u32) -> u32 {
    return trial * config.features + i;
}

fn ring_index(trial: u32, tau: u32) -> u32 {
    return trial * config.slots + (tau & (config.slots - 1u));
}

fn slot_sums(slot: Slot) -> vec3<f32> {
    return vec3<f32>(slot.sums[0], slot.sums[1], slot.sums[2]);
}

// (A_c, A_λ, A_h) since a record's τ, up to the last step.
fn sums(trial: u32, since: u32) -> vec3<f32> {
    if (since == 0u) {
        return vec3<f32>(0.0);
    }
    return slot_sums(ring[ring_index(trial, since - 1u)]);
}

// (w_μ, w_σ, v) with the sums a = (A_c, A_λ, A_h) and the rule's slot
// folded in (lazy::Record::weights).
fn weights(p: TrialParams, r: Record, a: vec3<f32>, slot: vec2<f32>) -> vec3<f32> {
    var w = vec3<f32>(
        r.w_mu + p.alpha_mu * r.e_mu * a.y,
        r.w_sigma + p.alpha_sigma * r.e_sigma * a.y,
        r.v + p.alpha_v * a.x,
    );
    rule_fold(p, slot, a.z, &w);
    return w;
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
    let slot = rule_slot(p, trial, i);
    let w = weights(p, r, sums(trial, r.since), slot);
    let decay = powers[trial * (config.follow + 1u) + t - r.since];
    set_rule_slot(p, trial, i, rule_idle(p, slot, decay.z));
    store(index, Record(w.x, w.y, w.z, r.e_mu * decay.y, r.e_sigma * decay.y, 0u));
}

// A step's sums are gathered by the whole workgroup, a chunk of TERMS terms
// at a time, and added by invocation 0 in index order: each sum is the
// serial one, bit for bit (a subgroup or tree sum would change its order).
const TERMS: u32 = 256u;
var<workgroup> wg_terms: array<vec4<f32>, TERMS>;

// On invocation 0, the sum in index order of the m terms of s_t's policy,
// or (`next`) of s_{t+1} = `s`'s V; every invocation computes its share.
fn gathered(p: TrialParams, trial: u32, lid: u32, next: bool, s: vec2<f32>) -> vec4<f32> {
    let m = config.active_count;
    let reads = rule_reads(p.rule);
    var sum = vec4<f32>(0.0);
    for (var base = 0u; base < m; base += TERMS) {
        let n = min(TERMS, m - base);
        for (var k = lid; k < n; k += WORKGROUP) {
            if (next) {
                wg_terms[k] = next_term(p, trial, base + k, s);
            } else {
                wg_terms[k] = policy_term(p, trial, base + k, reads);
            }
        }
        workgroupBarrier();
        if (lid == 0u) {
            for (var j = 0u; j < n; j++) {
                sum += wg_terms[j];
            }
        }
        workgroupBarrier();
    }
    return sum;
}

// §4.1's terms of s_t's feature k: (w_μ, w_σ, v, what the rule reads).
fn policy_term(p: TrialParams, trial: u32, k: u32, reads: bool) -> vec4<f32> {
    let i = active_set[trial * 2u * config.active_count + k];
    let r = records[record_index(trial, i)];
    var read = 0.0;
    if (reads) {
        read = rule_read(p, trial, i);
    }
    return vec4<f32>(r.w_mu, r.w_sigma, r.v, read);
}

// §3: s_{t+1}'s feature k, into the active set, and §4.3's term of
// V(s_{t+1}), with the weights before this step's update.
fn next_term(p: TrialParams, trial: u32, k: u32, s: vec2<f32>) -> vec4<f32> {
    let m = config.active_count;
    let i = tile_feature(s, k);
    active_set[trial * 2u * m + m + k] = i;
    let r = records[record_index(trial, i)];
    return vec4<f32>(r.v + p.alpha_v * sums(trial, r.since).x, 0.0, 0.0, 0.0);
}

// What invocation 0 carries from a step's first serial stage to its second.
var<private> carried_state: TrialState;
var<private> carried: Transition;

// §4.2, §1, §5, §2: from the policy's sums `policy` (μ, w_σ·x, V(s_t), the
// rule's read), act, move, feedback, and s_{t+1} into `wg_s_next`. Returns
// 1 when the trial has stopped.
fn lazy_act(p: TrialParams, trial: u32, t: u32, policy: vec4<f32>) -> u32 {
    var st = state[trial];
    if (st.stopped != 0u) {
        return 1u;
    }
    let sigma = agent_sigma(p, policy.y);
    if (!(is_finite(policy.x) && is_finite(policy.y) && is_finite(sigma))) {
        state[trial].stopped = 1u;
        return 1u;
    }
    carried = transition(p, trial, t, &st, policy.x, sigma, policy.w);
    carried_state = st;
    wg_s_next = carried.s;
    return 0u;
}

// §4.3: δ from V(s_{t+1}) (`v_next`), the update for the whole workgroup,
// and the step's record. Returns 1 when the trial has stopped.
fn lazy_learn(p: TrialParams, trial: u32, t: u32, policy: vec4<f32>, v_next: f32) -> u32 {
    let tr = carried;
    let sigma = agent_sigma(p, policy.y);
    let delta = td_error(tr.mdp_reward, tr.shaping, p.gamma, v_next, policy.z);
    if (!is_finite(delta)) {
        state[trial].stopped = 1u;
        return 1u;
    }
    wg_update = learn_update(p, rule_step(p, tr.feedback), delta, tr.action, policy.x, sigma);
    rule_act(p, trial, t, tr.applied);
    wg_feedback = tr.feedback;
    var st = carried_state;
    record_step(p, trial, t, &st, tr, sigma);
    state[trial] = st;
    return 0u;
}

// The step's phases, as lazy::Lazy::step_as names them; `step_lazy` puts
// the barriers between them. Each invocation takes its share of the work.

// s_t's features, up to date (the catch-up of `Lazy::policy`).
fn catch_up_active(p: TrialParams, trial: u32, t: u32, lid: u32) {
    let cur = trial * 2u * config.active_count;
    for (var k = lid; k < config.active_count; k += WORKGROUP) {
        catch_up(p, trial, active_set[cur + k], t);
    }
}

// §4.4–6 where x = 1, whose critic trace is min(c·e_v + 1, 1) = 1, and the
// rule's slot.
fn update_active(p: TrialParams, trial: u32, t: u32, u: Update, lid: u32) {
    let cur = trial * 2u * config.active_count;
    for (var k = lid; k < config.active_count; k += WORKGROUP) {
        let i = active_set[cur + k];
        let index = record_index(trial, i);
        var r = records[index];
        r.v = weight(r.v, u.step_v, 1.0);
        r.e_mu = actor_trace(p.lambda_w, r.e_mu, u.deviation, 1.0);
        var w: vec2<f32>;
        w.x = weight(r.w_mu, u.step_mu, r.e_mu);
        r.e_sigma = actor_trace(p.lambda_w, r.e_sigma, u.spread, 1.0);
        w.y = weight(r.w_sigma, u.step_sigma, r.e_sigma);
        var slot = rule_slot(p, trial, i);
        rule_learn(p, &slot, &w, u, 1.0);
        set_rule_slot(p, trial, i, slot);
        r.w_mu = w.x;
        r.w_sigma = w.y;
        r.since = t + 1u;
        store(index, r);
    }
}

// ... and where x = 0, into the sums of the last K steps (A_h for a rule
// with traces, `h` its feedback).
fn update_idle(trial: u32, t: u32, delta: f32, h: f32, lid: u32) {
    let lo = select(0u, t - config.follow, t >= config.follow);
    let pow_base = trial * (config.follow + 1u);
    for (var tau = lo + lid; tau < t; tau += WORKGROUP) {
        let j = ring_index(trial, tau);
        let pw = powers[pow_base + t - tau];
        ring[j].sums[0] += delta * pw.x;
        ring[j].sums[1] += delta * pw.y;
        if (h != 0.0) {
            ring[j].sums[2] += h * pw.z;
        }
    }
}

// Step t − K leaves the ring: its features still idle since are settled.
fn settle(p: TrialParams, trial: u32, t: u32, lid: u32) {
    if (t < config.follow) {
        return;
    }
    let tau = t - config.follow;
    let slot = ring[ring_index(trial, tau)];
    for (var k = lid; k < config.active_count; k += WORKGROUP) {
        let i = tile_feature(slot.s, k);
        let index = record_index(trial, i);
        let r = records[index];
        if (r.since == tau + 1u) {
            let own = rule_slot(p, trial, i);
            let w = weights(p, r, slot_sums(slot), own);
            set_rule_slot(p, trial, i, rule_settle(p, own));
            store(index, Record(w.x, w.y, w.z, 0.0, 0.0, 0u));
        }
    }
}

// Slot t + 1 now holds s_{t+1} (its old step was settled), and s_t ← s_{t+1}.
fn next_step(trial: u32, t: u32, s_next: vec2<f32>, lid: u32) {
    let cur = trial * 2u * config.active_count;
    if (lid == 0u) {
        ring[ring_index(trial, t + 1u)] = Slot(s_next, array<f32, 3>(0.0, 0.0, 0.0), 0.0);
    }
    for (var k = lid; k < config.active_count; k += WORKGROUP) {
        active_set[cur + k] = active_set[cur + config.active_count + k];
    }
}

@compute @workgroup_size(WORKGROUP)
fn step_lazy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let trial = wid.x;
    let p = params[trial];
    let traces = rule_traces(p.rule);
    // A trial still running starts where the last dispatch ended; one
    // behind it was cut short, which the host reports. One that stopped
    // earlier does nothing more: no catch-up, so its records do not depend
    // on where dispatches split.
    if (lid == 0u) {
        let stopped = state[trial].stopped;
        if (stopped == 0u && state[trial].steps_run != config.t_begin) {
            atomicAdd(&progress[0], 1u);
        }
        wg_stop = stopped;
    }
    if (workgroupUniformLoad(&wg_stop) != 0u) {
        if (lid == 0u) {
            atomicAdd(&progress[1], 1u);
        }
        return;
    }
    for (var t = config.t_begin; t < config.t_end; t++) {
        if (trial == 0u && t == CUT_SHORT) {
            break;
        }
        catch_up_active(p, trial, t, lid);
        storageBarrier();
        // §4.1: the policy, V(s_t) and what the rule reads of s_t.
        let policy = gathered(p, trial, lid, false, vec2<f32>(0.0));
        if (lid == 0u) {
            wg_stop = lazy_act(p, trial, t, policy);
        }
        if (workgroupUniformLoad(&wg_stop) != 0u) {
            break;
        }
        // §3 and §4.3: s_{t+1}'s features and V(s_{t+1}).
        let s_next = workgroupUniformLoad(&wg_s_next);
        let v_next = gathered(p, trial, lid, true, s_next);
        if (lid == 0u) {
            wg_stop = lazy_learn(p, trial, t, policy, v_next.x);
        }
        if (workgroupUniformLoad(&wg_stop) != 0u) {
            break;
        }
        storageBarrier();
        let u = workgroupUniformLoad(&wg_update);
        let feedback = workgroupUniformLoad(&wg_feedback);
        update_active(p, trial, t, u, lid);
        update_idle(trial, t, u.delta, select(0.0, feedback, traces), lid);
        storageBarrier();
        settle(p, trial, t, lid);
        storageBarrier();
        // Whatever the rule does after the step.
        rule_after(p, trial, t, feedback, s_next, lid);
        next_step(trial, t, s_next, lid);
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
