// response.wgsl: twin of src/sim/response.rs ResponseAcc (new, add): the step-response
// accumulators of one run, in `rs` during a dispatch and in `responses` between dispatches
// (src/gpu/layout.rs ResponseState). vec4 components are the axes x, y, altitude, psi.

// src/sim/response.rs UNSET: not yet reached (a crossing time, a peak).
const RESPONSE_UNSET: f32 = -1e30;

var<private> rs: ResponseState;

// ResponseAcc::new.
fn response_start() -> ResponseState {
    var r: ResponseState;
    r.rise_low = vec4<f32>(RESPONSE_UNSET);
    r.rise_high = vec4<f32>(RESPONSE_UNSET);
    r.peak = vec4<f32>(RESPONSE_UNSET);
    r.low = vec4<f32>(-RESPONSE_UNSET);
    return r;
}

// ResponseAcc::add: sample k at time t, its true errors e, controls and rotor saturation.
// One vec4 division a sample: 1 / e_0 at k = 0, else 1 / (f - p) for the crossings. A branch
// does not save the others on a SIMD-per-invocation device (lavapipe runs both sides masked),
// so the crossings multiply by that reciprocal.
fn response_add(k: u32, t: f32, e: vec4<f32>, u_a: vec3<f32>, u_b: vec3<f32>, saturated: bool) {
    let zero = vec4<f32>(0.0);
    let first = k == 0u;
    let p = rs.prev;
    let r = vec4<f32>(1.0) / select((vec4<f32>(1.0) - e * rs.inv) - p, e, first);
    if (first) {
        // The unstepped axes' 1 / 0 is not selected.
        rs.inv = select(r, zero, e == zero);
    }
    let f = vec4<f32>(1.0) - e * rs.inv;
    if (!first) {
        let tp = f32(k - 1u) * P.dt;
        let dt = t - tp;
        let lo = vec4<f32>(P.rise_low);
        let hi = vec4<f32>(P.rise_high);
        let unset = vec4<f32>(RESPONSE_UNSET * 0.5);
        // The axes without a crossing may have divided by zero; they are not selected.
        let cl = (p < lo) & (f >= lo) & (rs.rise_low < unset);
        rs.rise_low = select(rs.rise_low, tp + dt * (lo - p) * r, cl);
        let ch = (p < hi) & (f >= hi) & (rs.rise_high < unset);
        rs.rise_high = select(rs.rise_high, tp + dt * (hi - p) * r, ch);
    }
    rs.settle = select(rs.settle, vec4<f32>(t), rs.out != vec4<u32>(0u));
    rs.out = select(vec4<u32>(0u), vec4<u32>(1u), abs(e * rs.inv) > vec4<f32>(P.settling_band));
    let higher = f > rs.peak;
    rs.peak = select(rs.peak, f, higher);
    rs.peak_t = select(rs.peak_t, vec4<f32>(t), higher);
    rs.low = min(rs.low, f);
    rs.max_err = max(rs.max_err, abs(e));
    let q = kahan4(rs.sq, rs.sq_c, e * e);
    rs.sq = q.s;
    rs.sq_c = q.c;
    rs.end = e;
    rs.prev = f;
    rs.max_u_a = max(rs.max_u_a, vec4<f32>(abs(u_a), 0.0));
    rs.max_u_b = max(rs.max_u_b, vec4<f32>(abs(u_b), 0.0));
    if (saturated) {
        rs.saturated = rs.saturated + 1u;
    }
}
