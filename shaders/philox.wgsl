// philox.wgsl: twin of src/num/philox.rs.

// src/num/philox.rs: Philox4x32-10 (Salmon et al., SC'11), the same 32-bit words. WGSL has no
// u64: the high half of the 32 x 32 -> 64 product is assembled from 16-bit halves.
const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W: vec2<u32> = vec2<u32>(0x9E3779B9u, 0xBB67AE85u);

fn mulhi32(a: u32, b: u32) -> u32 {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let mid = ((a0 * b0) >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return a1 * b1 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

fn philox_round(c: vec4<u32>, k: vec2<u32>) -> vec4<u32> {
    let hi0 = mulhi32(PHILOX_M0, c.x);
    let hi1 = mulhi32(PHILOX_M1, c.z);
    return vec4<u32>(hi1 ^ c.y ^ k.x, PHILOX_M1 * c.z, hi0 ^ c.w ^ k.y, PHILOX_M0 * c.x);
}

// Ten rounds written out (the sample loop must stay the shader's only loop).
fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = philox_round(counter, key);
    var k = key + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    c = philox_round(c, k);
    k = k + PHILOX_W;
    return philox_round(c, k);
}

// src/num/philox.rs open_unit: a uniform in (0, 1] from the top 24 bits (in f32 the largest word
// rounds to 1, whose log is 0: still finite).
fn open_unit(w: u32) -> f32 {
    return (f32(w >> 8u) + 0.5) * (1.0 / 16777216.0);
}

// src/num/philox.rs normals4: Box-Muller on the pairs (w0, w1), (w2, w3), in f32. The angle
// 2 pi u is taken as pi + 2 pi (u - 1/2) so that sin / cos see [-pi, pi].
fn box_muller(a: u32, b: u32) -> vec2<f32> {
    let r = sqrt(-2.0 * log(open_unit(a)));
    let ph = TWO_PI * (open_unit(b) - 0.5);
    return vec2<f32>(-r * cos(ph), -r * sin(ph));
}
fn normals4(counter: vec4<u32>, key: vec2<u32>) -> vec4<f32> {
    let w = philox4x32_10(counter, key);
    return vec4<f32>(box_muller(w.x, w.y), box_muller(w.z, w.w));
}
