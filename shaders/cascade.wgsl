// cascade.wgsl: twin of src/sim/cascade.rs control and of src/sim/step.rs zoh_sample and
// held_sample: the six NLPID loops of the cascade at one sample, each law's output through
// the instance's delay and loop gain (ZohInputs::output, `loop_gain`).

// Working copies of the integrator memory (private: the cascade updates them under zoh).
var<private> ei_a: vec3<f32>;
var<private> ei_b: vec3<f32>;
var<private> ei_ca: vec3<f32>;
var<private> ei_cb: vec3<f32>;
var<private> ep_a: vec3<f32>;
var<private> ep_b: vec3<f32>;

struct Sample {
    err_a: vec3<f32>,
    err_b: vec3<f32>,
    u_a: vec3<f32>, // U_x, U_y, f_t
    u_b: vec3<f32>, // tau_x, tau_y, tau_z
    sp: vec2<f32>,  // phi_de, theta_de
}

// What the law is fed: (e', integral of e) for three loops.
struct Inputs {
    ed: vec3<f32>,
    ei: vec3<f32>,
}

// src/sim/step.rs zoh_sample's closure for loops in half `h` (0: a, 1: b): trapezoid-updates
// the integral (Kahan-compensated) with the new error, forms e', remembers e.
fn zoh_inputs(h: u32, e: vec3<f32>, rate: vec3<f32>, first: bool) -> Inputs {
    var prev = ep_a;
    var sum = ei_a;
    var carry = ei_ca;
    if (h == 1u) {
        prev = ep_b;
        sum = ei_b;
        carry = ei_cb;
    }
    var ed = rate;
    // The controller's own period h = stride dt (h = dt without a control period).
    if (!first) {
        let k = kahan3(sum, carry, inst.ctrl_half_dt * (prev + e));
        sum = k.s;
        carry = k.c;
    }
    if (P.derivative == DERIVATIVE_ERROR_DIFFERENCE) {
        if (first) {
            ed = vec3<f32>(0.0);
        } else {
            ed = (e - prev) * inst.ctrl_inv_dt;
        }
    }
    if (h == 1u) {
        ep_b = e;
        ei_b = sum;
        ei_cb = carry;
    } else {
        ep_a = e;
        ei_a = sum;
        ei_ca = carry;
    }
    return Inputs(ed, sum);
}

// This pair's delay ring (`rings[ring_base ..][.. P.ring_len]`) and the zoh sample's
// controller update count (src/sim/step.rs delay_head).
var<private> ring_base: u32;
var<private> ring_head: u32;

// What loops l0 .. l0 + 2 apply given their laws' outputs u: the delayed loop (zoh samples
// only) stores u and applies the output of `delay_periods` updates before (0 until then: the
// host clears the ring), then every loop multiplies by its gain.
fn loop_output(l0: u32, u: vec3<f32>, zoh: bool) -> vec3<f32> {
    var v = u;
    let d = inst.delay_loop;
    if (zoh && inst.delay_periods > 0u && d >= l0 && d < l0 + 3u) {
        let r = P.ring_len;
        let c = d - l0;
        rings[ring_base + ring_head % r] = v[c];
        v[c] = rings[ring_base + (ring_head + r - inst.delay_periods) % r];
    }
    if (l0 == 0u) {
        return inst.loop_gain_a.xyz * v;
    }
    return inst.loop_gain_b.xyz * v;
}

// The outer loop's errors: x, y and the altitude (the output sgn * z) of `pos` against the
// references `rf`. They are taken against the compensated state (x - carry): r - x_hi is
// exact near the set-point, and the carry restores the low bits f32 dropped, so late tiny
// errors keep their digits.
fn outer_errors(rf: vec4<f32>, pos: vec3<f32>) -> vec3<f32> {
    let sgn = P.altitude_sign;
    return vec3<f32>(
        (rf.x - pos.x) + xc.pos.x,
        (rf.y - pos.y) + xc.pos.y,
        (rf.z - sgn * pos.z) + sgn * xc.pos.z,
    );
}

// src/sim/cascade.rs control(): `zoh` = the zoh sample (updates the private integrator memory),
// else every-stage (e' = measured rate, integrals given in ia, ib).
fn control(t: f32, s: Plant, k: Kin, zoh: bool, first: bool, ia: vec3<f32>, ib: vec3<f32>) -> Sample {
    let trig = k.trig;
    var vel = s.vel;
    var eul = s.rate;
    if (P.rates == RATES_KINEMATIC) {
        vel = k.vel;
        eul = k.eul;
    }
    let rf = reference(t);
    let sgn = P.altitude_sign;
    // Outer loop (eq. 14) and altitude (eq. 7) on the measured output sgn * z.
    let e_a = outer_errors(rf.value, s.pos);
    let r_a = vec3<f32>(rf.rate.x - vel.x, rf.rate.y - vel.y, rf.rate.z - sgn * vel.z);
    var in_a = Inputs(r_a, ia);
    if (zoh) {
        in_a = zoh_inputs(0u, e_a, r_a, first);
    }
    var u_a = nlpid3(0u, e_a, in_a.ed, in_a.ei);
    if (PERTURBED) {
        u_a = loop_output(0u, u_a, zoh);
    }
    if (P.feedforward == FEEDFORWARD_ON) {
        u_a.z += P.hover_thrust;
    }
    // Eq. 15: attitude set-points from U_x, U_y (division by a floored thrust).
    var thrust = P.hover_thrust;
    if (P.outer_thrust == OUTER_THRUST_LIVE) {
        thrust = max(u_a.z, P.min_thrust);
    }
    let g = P.mass / thrust;
    let sp = trig.spsi;
    let cp = trig.cpsi;
    let ux = u_a.x;
    let uy = u_a.y;
    let phi_de = g * (-sp * ux + cp * uy);
    var theta_de = g * (-cp * ux - sp * uy);
    if (P.mixing == MIXING_PAPER_EQ15) {
        theta_de = g * (-sp * ux - cp * uy);
    }
    // Inner loop (eq. 8-10); the set-points' own rates are not differentiated.
    let e_b = (vec3<f32>(phi_de, theta_de, rf.value.w) - s.eul) + xc.eul;
    let r_b = vec3<f32>(-eul.x, -eul.y, rf.rate.w - eul.z);
    var in_b = Inputs(r_b, ib);
    if (zoh) {
        in_b = zoh_inputs(1u, e_b, r_b, first);
    }
    var u_b = nlpid3(3u, e_b, in_b.ed, in_b.ei);
    if (PERTURBED) {
        u_b = loop_output(3u, u_b, zoh);
    }
    return Sample(e_a, e_b, u_a, u_b, vec2<f32>(phi_de, theta_de));
}

// The controller's held outputs and attitude set-points between updates.
var<private> held_a: vec3<f32>;
var<private> held_b: vec3<f32>;
var<private> held_sp: vec2<f32>;

// src/sim/step.rs held_sample: the held outputs, and the true errors against the held set-points.
fn held_sample(t: f32) -> Sample {
    let rf = reference(t);
    let e_a = outer_errors(rf.value, x.pos);
    let e_b = (vec3<f32>(held_sp.x, held_sp.y, rf.value.w) - x.eul) + xc.eul;
    return Sample(e_a, e_b, held_a, held_b, held_sp);
}
