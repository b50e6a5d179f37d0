// The device's bandwidth for random 32-byte sectors, the lazy kernel's
// access pattern (a record is one sector): each invocation reads ROUNDS
// sectors at hashed places of its buffer and writes a quarter of them back,
// and keeps a sum of what it read so that no read can be dropped.


// SectorSweep and the bindings: `bindings::SECTORS`, generated ahead of this file.

// PCG's output hash (O'Neill 2014), as a place.
fn place(x: u32) -> u32 {
    let s = x * 747796405u + 2891336453u;
    let w = ((s >> ((s >> 28u) + 4u)) ^ s) * 277803737u;
    return (w >> 22u) ^ w;
}

@compute @workgroup_size(64)
fn sectors(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = id.x + id.y * groups.x * 64u;
    var sum = 0u;
    for (var r = 0u; r < sweep.rounds; r++) {
        let h = place(i ^ (r * 2654435769u) ^ sweep.salt);
        let at = 2u * (h % sweep.sectors);
        let a = data[at];
        let b = data[at + 1u];
        sum += a.x + b.w;
        if ((h >> 30u) == 0u) {
            data[at] = a + vec4<u32>(1u);
            data[at + 1u] = b + vec4<u32>(1u);
        }
    }
    sums[i % arrayLength(&sums)] = sum;
}
