// TRAINERS.md §B `tamer`: feedback credited to the recent steps it may be
// about; mirrors src/model/tamer.rs. The module that includes it gives the
// window and u: tamer_seen(trial, k), tamer_u(trial, i), tamer_set_u(trial, i, x).

// Slot k mod WINDOW: s_k and â_k.
struct Seen {
    s0: f32,
    s1: f32,
    applied: f32,
}

var<workgroup> wg_tamer_step: f32;

// Feedback h, received after step t, credited to k = t − hi, …, t − lo
// (k ≥ 0), in order. Every invocation of the trial's workgroup calls it
// with the same t and h: the first sums uᵀx(s_k) in index order, as the CPU
// does, and each then updates its share of the features.
fn tamer_credit(p: TrialParams, trial: u32, t: u32, h: f32, lid: u32) {
    if (t < p.tamer_lo) {
        return;
    }
    let first = select(0u, t - p.tamer_hi, t >= p.tamer_hi);
    for (var k = first; k <= t - p.tamer_lo; k++) {
        let seen = tamer_seen(trial, k);
        let s = vec2<f32>(seen.s0, seen.s1);
        if (lid == 0u) {
            var u_x = 0.0;
            for (var j = 0u; j < config.active_count; j++) {
                u_x += tamer_u(trial, tile_feature(s, j));
            }
            wg_tamer_step = tamer_step(p, h, tamer_estimate(u_x, seen.applied), seen.applied);
        }
        let step = workgroupUniformLoad(&wg_tamer_step);
        for (var j = lid; j < config.active_count; j += WORKGROUP) {
            let i = tile_feature(s, j);
            tamer_set_u(trial, i, weight(tamer_u(trial, i), step, 1.0));
        }
        storageBarrier();
    }
}
