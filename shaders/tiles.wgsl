// MODEL.md §3: the tile coder; mirrors src/model/tiles.rs.

// A walk over the m active features of a state s in index order, as
// Layout::active_features computes them: the divisions are done once per
// resolution, with q = T·⌊q/T⌋ + r, ⌊(q + d)/T⌋ = ⌊q/T⌋ + [r + d ≥ T] for d < T.
struct Tiles {
    s: vec2<f32>,
    // The resolution r, its tiling i and (3·i) mod T.
    r: u32,
    i: u32,
    shift1: u32,
    // n + 1, r's base plus (⌊q_0/T⌋, ⌊q_1/T⌋)'s tile, and q_0, q_1 mod T.
    side: u32,
    origin: u32,
    rem0: u32,
    rem1: u32,
}

// The walk at tiling 0 of resolution r (at the bias once r is past the last).
fn tiles_from(s: vec2<f32>, r: u32) -> Tiles {
    let t = config.tilings;
    var w = Tiles(s, r, 0u, 0u, 0u, 0u, 0u, 0u);
    if (r < config.resolutions) {
        let n = config.resolution[r >> 2u][r & 3u];
        let q0 = u32(floor((s.x * f32(n)) * f32(t)));
        let q1 = u32(floor((s.y * f32(n)) * f32(t)));
        w.side = n + 1u;
        w.origin = config.base[r >> 2u][r & 3u] + (q0 / t) * w.side + q1 / t;
        w.rem0 = q0 % t;
        w.rem1 = q1 % t;
    }
    return w;
}

// The walk's next feature: tiling i of resolution r, then the bias.
fn tiles_next(w: ptr<function, Tiles>) -> u32 {
    let t = config.tilings;
    if ((*w).r == config.resolutions) {
        return config.features - 1u;
    }
    let step0 = select(0u, (*w).side, (*w).rem0 + (*w).i >= t);
    let step1 = select(0u, 1u, (*w).rem1 + (*w).shift1 >= t);
    let feature = (*w).origin + (*w).i * (*w).side * (*w).side + step0 + step1;
    (*w).i += 1u;
    (*w).shift1 += 3u;
    while ((*w).shift1 >= t) {
        (*w).shift1 -= t;
    }
    if ((*w).i == t) {
        *w = tiles_from((*w).s, (*w).r + 1u);
    }
    return feature;
}

// Writes the m active features of state s to active_set[offset .. offset + m].
fn tiles_active(s: vec2<f32>, offset: u32) {
    var w = tiles_from(s, 0u);
    for (var k = 0u; k < config.active_count; k++) {
        active_set[offset + k] = tiles_next(&w);
    }
}
