// MODEL.md §3: the tile coder; mirrors src/model/tiles.rs.

// Active feature k (of m) of state s: tiling i of resolution r, or the bias.
fn tile_feature(s: vec2<f32>, k: u32) -> u32 {
    let t = config.tilings;
    if (k + 1u == config.active_count) {
        return config.features - 1u;
    }
    let r = k / t;
    let i = k % t;
    let n = config.resolution[r >> 2u][r & 3u];
    let q0 = u32(floor((s.x * f32(n)) * f32(t)));
    let q1 = u32(floor((s.y * f32(n)) * f32(t)));
    let c0 = (q0 + i % t) / t;
    let c1 = (q1 + (3u * i) % t) / t;
    return config.base[r >> 2u][r & 3u] + i * (n + 1u) * (n + 1u) + c0 * (n + 1u) + c1;
}

// Writes the m active features of state s to active_set[offset .. offset + m].
fn tiles_active(s: vec2<f32>, offset: u32) {
    for (var k = 0u; k < config.active_count; k++) {
        active_set[offset + k] = tile_feature(s, k);
    }
}
