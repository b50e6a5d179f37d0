// TRAINERS.md §B `tamer`: a learned model Ĥ(s, a) = (uᵀx(s))·â of the
// human's reward, added to the reward; each feedback credited to the recent
// steps it may be about. Mirrors src/model/rules/tamer.rs, slot for slot:
// the head is the window, per slot k mod WINDOW s_k and â_k; each feature's
// slot is its u.

// `Tamer` (the window [lo, hi], β and α_T·c) and `tamer_of(p)` are
// generated from the Rust struct (`constants!`).

fn tamer_estimate(u_x: f32, applied: f32) -> f32 {
    return u_x * applied;
}

// α_T·c·(β·h − Ĥ(s_k, a_k))·â_k.
fn tamer_step_of(tm: Tamer, h: f32, estimate: f32, applied: f32) -> f32 {
    return tm.rate * (tm.scale * h - estimate) * applied;
}

// Ĥ(s_t, a_t), `read` being uᵀx(s_t).
fn tamer_shaping(p: TrialParams, human: f32, feedback: f32, read: f32, applied: f32) -> vec2<f32> {
    return vec2<f32>(0.0, tamer_estimate(read, applied));
}

fn tamer_step(p: TrialParams, feedback: f32) -> f32 {
    return 0.0;
}

// â_t, before step t's feedback is credited (it may be about step t).
fn tamer_act(p: TrialParams, trial: u32, t: u32, applied: f32) {
    set_rule_value(trial, 3u * (t % WINDOW) + 2u, applied);
}

fn tamer_u(trial: u32, i: u32) -> f32 {
    return rule_value(trial, TAMER_HEAD + i);
}

// Feedback h, received after step t, credited to k = t − hi, …, t − lo
// (k ≥ 0), in order. Every invocation of the trial (lanes.wgsl) calls it
// with the same t and h: the first sums uᵀx(s_k) in index order, as the CPU
// does, and each then updates its share of the features.
fn tamer_credit(tm: Tamer, trial: u32, t: u32, h: f32, lid: u32) {
    if (t < tm.lo) {
        return;
    }
    let first = select(0u, t - tm.hi, t >= tm.hi);
    for (var k = first; k <= t - tm.lo; k++) {
        let at = 3u * (k % WINDOW);
        let s = vec2<f32>(rule_value(trial, at), rule_value(trial, at + 1u));
        var step = 0.0;
        if (lid == 0u) {
            var u_x = 0.0;
            var tiles = tiles_from(s, 0u);
            for (var j = 0u; j < config.active_count; j++) {
                u_x += tamer_u(trial, tiles_next(&tiles));
            }
            let applied = rule_value(trial, at + 2u);
            step = tamer_step_of(tm, h, tamer_estimate(u_x, applied), applied);
        }
        step = trial_share(step, lid);
        var tiles = tiles_from(s, 0u);
        for (var j = 0u; j < config.active_count; j++) {
            let i = tiles_next(&tiles);
            if (j % TRIAL_LANES != lid) {
                continue;
            }
            set_rule_value(trial, TAMER_HEAD + i, weight(tamer_u(trial, i), step, 1.0));
        }
        trial_sync();
    }
}

// The feedback credited, then s_{t+1} stored: its slot held step t + 1 −
// WINDOW, the oldest the window may credit, which the credit has read.
fn tamer_after(p: TrialParams, trial: u32, t: u32, feedback: f32, s_next: vec2<f32>, lid: u32) {
    if (feedback != 0.0) {
        tamer_credit(tamer_of(p), trial, t, feedback, lid);
    }
    if (lid == 0u) {
        let at = 3u * ((t + 1u) % WINDOW);
        set_rule_value(trial, at, s_next.x);
        set_rule_value(trial, at + 1u, s_next.y);
        set_rule_value(trial, at + 2u, 0.0);
    }
}
