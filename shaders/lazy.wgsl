// The lazy step kernel: one invocation per trial, WORKGROUP trials a
// workgroup, MODEL.md §4 as src/backend/lazy.rs applies it, in its order and
// with its sums. A feature keeps its weights and actor traces as of the step
// τ it was last active; while idle its weights grow by α·e(τ)·A(τ, t), where
// the ring holds A_c, A_λ and the rule's A_h for the last K values of τ, and
// it is brought up to date when next touched; its rule's slot (rules.wgsl)
// is kept beside it, as of τ. A step touches only active features' records,
// not every feature's six vectors: s_t's are read, caught up and summed in
// one pass and caught up again, updated and stored in another (so each is
// written once), s_{t+1}'s read for V(s_{t+1}), and those of the step
// leaving the ring that the step after it did not have read (and written
// where still idle) by the settle. Each pass walks its state's tiles, and
// holds the ring's sums it read. A trial's scalars stay in the invocation
// for the whole dispatch; no step needs a barrier, so every invocation
// works on its own trial throughout, and invocations diverge only where
// their trials do. The layout is a GPU's: a record is one 32-byte sector,
// a slot's sums 16 bytes (docs/PERFORMANCE.md, the cost model).

// Record is lazy::Record, generated from it.

// The bindings: `bindings::LAZY` (src/backend/gpu/bindings.rs), generated ahead of this file.

// One invocation a trial (lanes.wgsl has the workgroup's version).
const TRIAL_LANES: u32 = 1u;

fn trial_share(x: f32, lid: u32) -> f32 {
    return x;
}

fn trial_sync() {}

// Whether a weight this dispatch stored was not finite.
var<private> weights_bad: bool;

fn record_index(trial: u32, i: u32) -> u32 {
    return trial * config.features + i;
}

fn ring_at(trial: u32) -> u32 {
    return trial * (config.slots + config.slots / 2u);
}

// Slot τ's sums.
fn ring_index(trial: u32, tau: u32) -> u32 {
    return ring_at(trial) + (tau & (config.slots - 1u));
}

// Slot τ's s_τ: the entry holding it, and which half.
fn ring_s_index(trial: u32, tau: u32) -> u32 {
    return ring_at(trial) + config.slots + ((tau & (config.slots - 1u)) >> 1u);
}

fn ring_s(trial: u32, tau: u32) -> vec2<f32> {
    let e = ring[ring_s_index(trial, tau)];
    return select(e.xy, e.zw, (tau & 1u) == 1u);
}

fn set_ring_s(trial: u32, tau: u32, s: vec2<f32>) {
    let j = ring_s_index(trial, tau);
    if ((tau & 1u) == 0u) {
        ring[j].x = s.x;
        ring[j].y = s.y;
    } else {
        ring[j].z = s.x;
        ring[j].w = s.y;
    }
}

// (A_c, A_λ, A_h) since a record's τ = since − 1 (since > 0), up to the
// last step.
fn sums(trial: u32, since: u32) -> vec3<f32> {
    return ring[ring_index(trial, since - 1u)].xyz;
}

// The ring's sums that a pass over s's features of step t reads, the slot
// read last held in the invocation, since the features idle since one step
// come in runs in tile order. None is read for a feature with no live trace
// (since = 0) or active at t − 1 (since = t): slot t − 1's sums are empty
// until step t's update_idle, after the passes.
struct Held {
    since: u32,
    sums: vec3<f32>,
}

// `sums(trial, since)` for a pass of step t, read from the ring only when
// not held.
fn held_sums(trial: u32, t: u32, held: ptr<function, Held>, since: u32) -> vec3<f32> {
    if (since == 0u || since == t) {
        return vec3<f32>(0.0);
    }
    if (since != (*held).since) {
        (*held).since = since;
        (*held).sums = sums(trial, since);
    }
    return (*held).sums;
}

// (w_μ, w_σ, v) with the sums a = (A_c, A_λ, A_h) and the rule's slot
// folded in (lazy::Record::weights).
fn weights(p: TrialParams, r: Record, a: vec3<f32>, slot: vec2<f32>) -> vec3<f32> {
    var w = vec3<f32>(
        r.w_mu + p.agent.alpha_mu * r.e_mu * a.y,
        r.w_sigma + p.agent.alpha_sigma * r.e_sigma * a.y,
        r.v + p.agent.alpha_v * a.x,
    );
    rule_fold(p, slot, a.z, &w);
    return w;
}

fn store(index: u32, r: Record) {
    records[index] = r;
    if (!(is_finite(r.w_mu) && is_finite(r.w_sigma) && is_finite(r.v))) {
        weights_bad = true;
    }
}

// r with weights w and actor traces e, and no live trace (since = 0), as
// the catch-up and the settle leave a record (lazy::Record::resting).
fn resting(r: Record, w: vec3<f32>, e: vec2<f32>) -> Record {
    var now = r;
    now.w_mu = w.x;
    now.w_sigma = w.y;
    now.v = w.z;
    now.e_mu = e.x;
    now.e_sigma = e.y;
    now.since = 0u;
    return now;
}

// A feature of s_t brought up to date, and its rule's slot.
struct Current {
    r: Record,
    slot: vec2<f32>,
}

// Feature i's record brought to step t − 1 with no live trace left
// (lazy::Record::catch_up). Not stored: the policy and the update each
// compute it, from the same record, ring and powers, and the update stores
// it updated, so a record of s_t is written once a step.
fn caught_up(p: TrialParams, trial: u32, i: u32, t: u32, held: ptr<function, Held>) -> Current {
    let r = records[record_index(trial, i)];
    let slot = rule_slot(p, trial, i);
    if (r.since == 0u) {
        return Current(r, slot);
    }
    let w = weights(p, r, held_sums(trial, t, held, r.since), slot);
    let decay = powers[p.powers + t - r.since];
    return Current(resting(r, w, vec2<f32>(r.e_mu, r.e_sigma) * decay.y), rule_idle(p, slot, decay.z));
}

// s_t's features, brought up to date, and §4.1's (μ, w_σ·x, V(s_t), what
// the rule reads of s_t) read off them in one pass, sums in index order
// (`Lazy::policy`).
fn policy(p: TrialParams, trial: u32, t: u32, s: vec2<f32>) -> vec4<f32> {
    let reads = rule_reads(p.rule);
    var mu = 0.0;
    var w_sigma_x = 0.0;
    var v_now = 0.0;
    var read = 0.0;
    var held = Held(0u, vec3<f32>(0.0));
    var tiles = tiles_from(s, 0u);
    for (var k = 0u; k < config.active_count; k++) {
        let c = caught_up(p, trial, tiles_next(&tiles), t, &held);
        mu += c.r.w_mu;
        w_sigma_x += c.r.w_sigma;
        v_now += c.r.v;
        if (reads) {
            read += c.slot.x;
        }
    }
    return vec4<f32>(mu, w_sigma_x, v_now, read);
}

// §3 and §4.3: s_{t+1}'s features, into the active set, and V(s_{t+1}) with
// the weights before this step's update.
fn next_value(p: TrialParams, trial: u32, t: u32, s: vec2<f32>) -> f32 {
    let m = config.active_count;
    let next = trial * m;
    var v_next = 0.0;
    var held = Held(0u, vec3<f32>(0.0));
    var tiles = tiles_from(s, 0u);
    for (var k = 0u; k < m; k++) {
        let i = tiles_next(&tiles);
        active_set[next + k] = i;
        let r = records[record_index(trial, i)];
        v_next += r.v + p.agent.alpha_v * held_sums(trial, t, &held, r.since).x;
    }
    return v_next;
}

// §4.4–6 where x = 1, whose critic trace is min(c·e_v + 1, 1) = 1, and the
// rule's slot.
fn update_active(p: TrialParams, trial: u32, t: u32, s: vec2<f32>, u: Update) {
    var held = Held(0u, vec3<f32>(0.0));
    var tiles = tiles_from(s, 0u);
    for (var k = 0u; k < config.active_count; k++) {
        let i = tiles_next(&tiles);
        let c = caught_up(p, trial, i, t, &held);
        var r = c.r;
        r.v = weight(r.v, u.step_v, 1.0);
        r.e_mu = actor_trace(p.agent.lambda_w, r.e_mu, u.deviation, 1.0);
        var w: vec2<f32>;
        w.x = weight(r.w_mu, u.step_mu, r.e_mu);
        r.e_sigma = actor_trace(p.agent.lambda_w, r.e_sigma, u.spread, 1.0);
        w.y = weight(r.w_sigma, u.step_sigma, r.e_sigma);
        var slot = c.slot;
        rule_learn(p, &slot, &w, u, 1.0);
        set_rule_slot(p, trial, i, slot);
        r.w_mu = w.x;
        r.w_sigma = w.y;
        r.since = t + 1u;
        store(record_index(trial, i), r);
    }
}

// ... and where x = 0, into the sums of the last K steps (A_h for a rule
// with traces, `h` its feedback).
fn update_idle(p: TrialParams, trial: u32, t: u32, delta: f32, h: f32) {
    let lo = select(0u, t - config.follow, t >= config.follow);
    for (var tau = lo; tau < t; tau++) {
        let j = ring_index(trial, tau);
        let pw = powers[p.powers + t - tau];
        ring[j].x += delta * pw.x;
        ring[j].y += delta * pw.y;
        if (h != 0.0) {
            ring[j].z += h * pw.z;
        }
    }
}

// Step t − K leaves the ring: its features still idle since are settled.
fn settle(p: TrialParams, trial: u32, t: u32) {
    if (t < config.follow) {
        return;
    }
    let tau = t - config.follow;
    let sums = ring[ring_index(trial, tau)].xyz;
    var tiles = tiles_from(ring_s(trial, tau), 0u);
    // Step τ + 1's features beside, tiling by tiling: one active then too
    // is not idle since τ, and its record need not be read.
    var after = tiles_from(ring_s(trial, tau + 1u), 0u);
    for (var k = 0u; k < config.active_count; k++) {
        let i = tiles_next(&tiles);
        if (tiles_next(&after) == i) {
            continue;
        }
        let index = record_index(trial, i);
        let r = records[index];
        if (r.since == tau + 1u) {
            let own = rule_slot(p, trial, i);
            let w = weights(p, r, sums, own);
            set_rule_slot(p, trial, i, rule_settle(p, own));
            store(index, resting(r, w, vec2<f32>(0.0)));
        }
    }
}

// Slot t + 1 now holds s_{t+1} (its old step was settled).
fn next_step(trial: u32, t: u32, s_next: vec2<f32>) {
    ring[ring_index(trial, t + 1u)] = vec4<f32>(0.0);
    set_ring_s(trial, t + 1u, s_next);
}

// Steps config.t_begin .. config.t_end of one trial, as lazy::Lazy::step_as
// orders them. Its scalars are loaded once and stored once; a step that is
// not finite stops the trial and leaves them as the last finite step did.
fn step_trial(trial: u32) {
    var st = state[trial];
    // A trial still running starts where the last dispatch ended; one
    // behind it was cut short, which the host reports. One that stopped
    // earlier does nothing more: no catch-up, so its records do not depend
    // on where dispatches split.
    if (st.stopped != 0u) {
        return;
    }
    if (st.steps_run != config.t_begin) {
        atomicAdd(&progress[0], 1u);
    }
    let p = params[trial];
    let traces = rule_traces(p.rule);
    // s_t, whose features the passes over them walk again.
    var s = ring_s(trial, config.t_begin);
    for (var t = config.t_begin; t < config.t_end; t++) {
        if (trial == 0u && t == CUT_SHORT) {
            break;
        }
        // §4.1: the policy, V(s_t) and what the rule reads of s_t.
        let policy = policy(p, trial, t, s);
        let sigma = agent_sigma(p, policy.y);
        if (!(is_finite(policy.x) && is_finite(policy.y) && is_finite(sigma))) {
            st.stopped = 1u;
            break;
        }
        // §4.2, §1, §5, §2: act, move, feedback, and s_{t+1}.
        var next = st;
        let tr = transition(p, trial, t, &next, policy.x, sigma, policy.w);
        // §3 and §4.3: s_{t+1}'s features, V(s_{t+1}) and δ.
        let delta = td_error(tr.mdp_reward, tr.shaping, p.agent.gamma, next_value(p, trial, t, tr.s), policy.z);
        if (!is_finite(delta)) {
            st.stopped = 1u;
            break;
        }
        let u = learn_update(p, rule_step(p, tr.feedback), delta, tr.action, policy.x, sigma);
        rule_act(p, trial, t, tr.applied);
        record_step(p, trial, t, &next, tr, sigma);
        st = next;
        update_active(p, trial, t, s, u);
        update_idle(p, trial, t, u.delta, select(0.0, tr.feedback, traces));
        settle(p, trial, t);
        // Whatever the rule does after the step.
        rule_after(p, trial, t, tr.feedback, tr.s, 0u);
        next_step(trial, t, tr.s);
        s = tr.s;
    }
    if (weights_bad) {
        st.weights_bad = 1u;
    }
    state[trial] = st;
}

@compute @workgroup_size(WORKGROUP)
fn step_lazy(@builtin(global_invocation_id) id: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    // The window's trials (its params are bound to exactly them).
    if (id.x < arrayLength(&params)) {
        step_trial(id.x);
    }
    workgroupBarrier();
    if (lid == 0u) {
        atomicAdd(&progress[1], 1u);
    }
}
