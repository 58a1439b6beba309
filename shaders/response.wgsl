// response.wgsl: the step-response accumulators of one run (src/sim/response.rs, the one
// definition), in `rs` during a dispatch and in `responses` between dispatches
// (src/gpu/layout.rs ResponseState, whose `totals` turns them into ResponseAcc's totals).
// vec4 components are the axes x, y, altitude, psi.
//
// The same quantities as ResponseAcc, carried in fewer values: on llvmpipe every value the
// sample loop carries costs a spill and a reload per sample, so the state is what cannot be
// derived at the end.
// - The progress f = origin - e * scale uses the instance's constants (InstanceEntry
//   response_scale / response_origin, the host's e_0), not a first-sample branch. Unstepped
//   axes get f = e, so that max |e| = max(peak - origin, origin - low) / |scale| on every axis.
// - One `rise` per axis: the lower level's crossing time, replaced by the rise time when the
//   upper level is crossed. The first crossing of a level is the first sample whose f reaches
//   it while the peak so far is below it (then the previous f is below it too).
// - `settle` is the next sample's time whenever a sample is outside the band: a value past
//   the last sample means it was outside.
// - `end` is e at the last sample, and the previous sample's e for the crossings.

// src/sim/response.rs UNSET: not yet reached (a crossing time, a peak).
const RESPONSE_UNSET: f32 = -1e30;

var<private> rs: ResponseState;
// The largest |U| as vec3s (the fourth components of ResponseState's vec4s would be carried
// for nothing).
var<private> rs_max_u_a: vec3<f32>;
var<private> rs_max_u_b: vec3<f32>;

// ResponseAcc::new.
fn response_start() -> ResponseState {
    var r: ResponseState;
    r.rise = vec4<f32>(RESPONSE_UNSET);
    r.peak = vec4<f32>(RESPONSE_UNSET);
    r.low = vec4<f32>(-RESPONSE_UNSET);
    return r;
}

// Before a dispatch's samples.
fn response_load(state: ResponseState) {
    rs = state;
    rs_max_u_a = state.max_u_a.xyz;
    rs_max_u_b = state.max_u_b.xyz;
}

// After them: the state to keep.
fn response_state() -> ResponseState {
    var r = rs;
    r.max_u_a = vec4<f32>(rs_max_u_a, 0.0);
    r.max_u_b = vec4<f32>(rs_max_u_b, 0.0);
    return r;
}

// ResponseAcc::add: the sample at time t, its true errors e, controls and rotor saturation.
// No branch: lavapipe runs both sides of one under lane masks.
fn response_add(t: f32, e: vec4<f32>, u_a: vec3<f32>, u_b: vec3<f32>, saturated: bool) {
    let s = inst.response_scale;
    let c = inst.response_origin;
    let f = c - e * s;
    let p = c - rs.end * s;
    // Crossings interpolate between the samples; the other lanes' 1 / 0 is not selected.
    let r = vec4<f32>(P.dt) / (f - p);
    let lo = vec4<f32>(P.rise_low);
    let hi = vec4<f32>(P.rise_high);
    let below = rs.peak;
    let rise = select(rs.rise, t - (f - lo) * r, (below < lo) & (f >= lo));
    rs.rise = select(rise, t - (f - hi) * r - rise, (below < hi) & (f >= hi));
    rs.settle = select(rs.settle, vec4<f32>(t + P.dt), abs(e * s) > vec4<f32>(P.settling_band));
    let higher = f > rs.peak;
    rs.peak = select(rs.peak, f, higher);
    rs.peak_t = select(rs.peak_t, vec4<f32>(t), higher);
    rs.low = select(rs.low, f, f < rs.low);
    let q = kahan4(rs.sq, rs.sq_c, e * e);
    rs.sq = q.s;
    rs.sq_c = q.c;
    rs.end = e;
    let ua = abs(u_a);
    rs_max_u_a = select(rs_max_u_a, ua, ua > rs_max_u_a);
    let ub = abs(u_b);
    rs_max_u_b = select(rs_max_u_b, ub, ub > rs_max_u_b);
    if (saturated) {
        rs.saturated = rs.saturated + 1u;
    }
}
