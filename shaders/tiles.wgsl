// MODEL.md §3: the tile coder; mirrors src/model/tiles.rs. Writes the m
// active features of state s to active_set[offset .. offset + m].

fn tiles_active(s: vec2<f32>, offset: u32) {
    let t = config.tilings;
    var k = 0u;
    for (var r = 0u; r < config.resolutions; r++) {
        let n = config.resolution[r];
        let q0 = u32(floor((s.x * f32(n)) * f32(t)));
        let q1 = u32(floor((s.y * f32(n)) * f32(t)));
        for (var i = 0u; i < t; i++) {
            let c0 = (q0 + i % t) / t;
            let c1 = (q1 + (3u * i) % t) / t;
            active_set[offset + k] = config.base[r] + i * (n + 1u) * (n + 1u) + c0 * (n + 1u) + c1;
            k++;
        }
    }
    active_set[offset + k] = config.features - 1u;
}
