// MODEL.md §7: Philox4x32-10 on u32 only; mirrors src/model/rng.rs.
// PHILOX_* and PURPOSE_* are generated from src/model/rng.rs.

// The high and low words of the 64-bit product a·b, from 16-bit halves (WGSL has no u64).
fn mulhilo(a: u32, b: u32) -> vec2<u32> {
    let a_lo = a & 0xFFFFu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xFFFFu;
    let b_hi = b >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xFFFFu) + (lo_hi & 0xFFFFu);
    let hi = hi_hi + (hi_lo >> 16u) + (lo_hi >> 16u) + (cross >> 16u);
    return vec2<u32>(hi, a * b);
}

fn philox4x32_10(ctr: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = ctr;
    var k = key;
    for (var round = 0u; round < 10u; round++) {
        if (round > 0u) {
            k = vec2<u32>(k.x + PHILOX_W0, k.y + PHILOX_W1);
        }
        let p0 = mulhilo(PHILOX_M0, c.x);
        let p1 = mulhilo(PHILOX_M1, c.z);
        c = vec4<u32>(p1.x ^ c.y ^ k.x, p1.y, p0.x ^ c.w ^ k.y, p0.y);
    }
    return c;
}

fn draw(key: vec2<u32>, step: u32, purpose: u32, index: u32) -> vec4<u32> {
    return philox4x32_10(vec4<u32>(step, purpose, index, 0u), key);
}

fn uniform01(word: u32) -> f32 {
    return f32((word >> 8u) + 1u) * (1.0 / 16777216.0);
}

// ln x for a positive normal x: x = 2^e·m, m in [√½, √2), ln m = 2·atanh z.
// The same polynomial as the CPU's (rng.rs), rather than WGSL's log, whose
// error bound near 1 is absolute and loose.
fn ln_poly(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    var m = bitcast<f32>((bits & 0x007FFFFFu) | 0x3F800000u);
    let big = m > 1.4142135381698608;
    m = select(m, 0.5 * m, big);
    let e = f32(i32(bits >> 23u) - 127 + select(0, 1, big));
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let series = 1.0 + z2 * (0.3333333432674408 + z2 * (0.20000000298023224 + z2 * (0.1428571492433548 + z2 * 0.1111111119389534)));
    return e * 0.6931471824645996 + 2.0 * z * series;
}

// (sin πx, cos πx) for x in [−1, 1], as rng.rs computes them.
fn sin_cos_pi(x: f32) -> vec2<f32> {
    let q = i32(2.0 * x + 2.5) - 2;
    let y = x - 0.5 * f32(q);
    let y2 = y * y;
    let s = y * (3.1415927410125732 + y2 * (-5.167712688446045 + y2 * (2.550163984298706 + y2 * (-0.5992645025253296 + y2 * 0.08214588463306427))));
    let c = 1.0 + y2 * (-4.934802055358887 + y2 * (4.058712005615234 + y2 * (-1.3352627754211426 + y2 * (0.23533062636852264 + y2 * -0.025806890800595284))));
    let n = q & 3;
    let swap = (n & 1) == 1;
    var sin_out = select(s, c, swap);
    var cos_out = select(c, s, swap);
    sin_out = select(sin_out, -sin_out, (n & 2) == 2);
    cos_out = select(cos_out, -cos_out, n == 1 || n == 2);
    return vec2<f32>(sin_out, cos_out);
}

fn normal_pair(w0: u32, w1: u32) -> vec2<f32> {
    let r = sqrt(-2.0 * ln_poly(uniform01(w0)));
    let sc = sin_cos_pi(2.0 * uniform01(w1) - 1.0);
    return vec2<f32>(r * sc.y, r * sc.x);
}

fn normal4(w: vec4<u32>) -> vec4<f32> {
    return vec4<f32>(normal_pair(w.x, w.y), normal_pair(w.z, w.w));
}

// Non-finite by its bits: WGSL lets compilers assume floats are finite, so a
// comparison cannot be trusted to see a NaN or an infinity.
fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7F800000u) != 0x7F800000u;
}
