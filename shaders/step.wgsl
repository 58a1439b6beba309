// step.wgsl: twin of src/sim/step.rs's RunState::advance: RK4 under zoh or with the
// controller at every stage (src/model/integrator.rs), the cost integrals' increments and the
// divergence test.

fn axpy(x: Plant, h: f32, k: Plant) -> Plant {
    return Plant(x.pos + h * k.pos, x.eul + h * k.eul, x.vel + h * k.vel, x.rate + h * k.rate);
}

// RK4 combination k1 + 2 (k2 + k3) + k4 of one vector.
fn comb(k1: vec3<f32>, k2: vec3<f32>, k3: vec3<f32>, k4: vec3<f32>) -> vec3<f32> {
    return k1 + 2.0 * (k2 + k3) + k4;
}

// Plant state with carries.
var<private> x: Plant;
var<private> xc: Plant;

// x <- x + sixth_dt * comb, Kahan-compensated per component.
fn rk4_update(k1: Plant, k2: Plant, k3: Plant, k4: Plant) {
    let h = P.sixth_dt;
    let a = kahan3(x.pos, xc.pos, h * comb(k1.pos, k2.pos, k3.pos, k4.pos));
    let b = kahan3(x.eul, xc.eul, h * comb(k1.eul, k2.eul, k3.eul, k4.eul));
    let c = kahan3(x.vel, xc.vel, h * comb(k1.vel, k2.vel, k3.vel, k4.vel));
    let d = kahan3(x.rate, xc.rate, h * comb(k1.rate, k2.rate, k3.rate, k4.rate));
    x = Plant(a.s, b.s, c.s, d.s);
    xc = Plant(a.c, b.c, c.c, d.c);
}

// Zero-order hold: the sample's actuation held over the step; the first stage reuses the
// sample's kinematics.
fn zoh_step(k0: Kin, thrust: f32, torque: vec3<f32>) {
    let half = P.half_dt;
    let k1 = derivative_k(x, k0, thrust, torque);
    let k2 = derivative(axpy(x, half, k1), thrust, torque);
    let k3 = derivative(axpy(x, half, k2), thrust, torque);
    let k4 = derivative(axpy(x, P.dt, k3), thrust, torque);
    rk4_update(k1, k2, k3, k4);
}

// One stage of the augmented system (plant + six error integrals + the cost integrands
// t |e| and U^2), controller evaluated there.
struct Aug {
    d: Plant,
    ia: vec3<f32>,  // the measured errors (the integrals' slopes)
    ib: vec3<f32>,
    ea: vec3<f32>,  // the true errors (what the costs score)
    eb: vec3<f32>,
    ta: vec3<f32>, // t |e|, loops x y z
    tb: vec3<f32>, // t |e|, loops phi theta psi
    qa: vec3<f32>, // U^2
    qb: vec3<f32>,
}
fn aug_of(t: f32, s: Plant, k: Kin, cs: Sample) -> Aug {
    var ea = cs.err_a;
    var eb = cs.err_b;
    if (DISTURBED && noisy) {
        ea = ea + off_a;
        eb = eb + off_b;
    }
    var a: Act;
    if (DISTURBED && pl_lag) {
        a = lag_act;
    } else {
        a = actuate(cs.u_a.z, cs.u_b);
    }
    return Aug(
        derivative_k(s, k, a.thrust, a.torque),
        cs.err_a,
        cs.err_b,
        ea,
        eb,
        t * abs(ea),
        t * abs(eb),
        cs.u_a * cs.u_a,
        cs.u_b * cs.u_b,
    );
}
fn aug_derivative(t: f32, s: Plant, ia: vec3<f32>, ib: vec3<f32>) -> Aug {
    let k = kin_of(s.eul, s.vel, s.rate);
    if (DISTURBED && noisy) {
        let m = measured(s);
        let km = kin_of(m.eul, m.vel, m.rate);
        return aug_of(t, s, k, control(t, m, km, false, false, ia, ib));
    }
    return aug_of(t, s, k, control(t, s, k, false, false, ia, ib));
}

// The cost integrals' increments over the step (the zoh trapezoid terms or every_stage_step's
// RK4 stages), added with compensation once per step.
var<private> inc_ta: vec3<f32>;
var<private> inc_tb: vec3<f32>;
var<private> inc_qa: vec3<f32>;
var<private> inc_qb: vec3<f32>;

// src/sim/cost.rs itae_across_a_crossing: where e changes sign between the step's ends (a, b),
// t |e| integrated exactly for e linear in between (two triangles) instead of the RK4 increment.
fn itae_crossing(t: f32, dt: f32, a: vec3<f32>, b: vec3<f32>, rk4: vec3<f32>) -> vec3<f32> {
    let crossing = (a < vec3<f32>(0.0)) != (b < vec3<f32>(0.0));
    let aa = abs(a);
    let ab = abs(b);
    // The lanes without a crossing may divide by zero; they are not selected.
    let s0 = dt * aa / (aa + ab);
    let rest = dt - s0;
    let before = aa * (t * s0 * 0.5 + s0 * s0 * (1.0 / 6.0));
    let after = ab * ((t + s0) * rest * 0.5 + rest * rest * (1.0 / 3.0));
    return select(rk4, before + after, crossing);
}

// src/sim/stage.rs every_stage_step: the first stage is the sample already taken (k0, cs).
fn every_stage_step(t: f32, k0: Kin, cs: Sample) {
    let half = P.half_dt;
    let dt = P.dt;
    let k1 = aug_of(t, x, k0, cs);
    let k2 = aug_derivative(t + half, axpy(x, half, k1.d), ei_a + half * k1.ia, ei_b + half * k1.ib);
    let k3 = aug_derivative(t + half, axpy(x, half, k2.d), ei_a + half * k2.ia, ei_b + half * k2.ib);
    let k4 = aug_derivative(t + dt, axpy(x, dt, k3.d), ei_a + dt * k3.ia, ei_b + dt * k3.ib);
    rk4_update(k1.d, k2.d, k3.d, k4.d);
    let h = P.sixth_dt;
    let a = kahan3(ei_a, ei_ca, h * comb(k1.ia, k2.ia, k3.ia, k4.ia));
    let b = kahan3(ei_b, ei_cb, h * comb(k1.ib, k2.ib, k3.ib, k4.ib));
    ei_a = a.s;
    ei_ca = a.c;
    ei_b = b.s;
    ei_cb = b.c;
    inc_ta = itae_crossing(t, dt, k1.ea, k4.ea, h * comb(k1.ta, k2.ta, k3.ta, k4.ta));
    inc_tb = itae_crossing(t, dt, k1.eb, k4.eb, h * comb(k1.tb, k2.tb, k3.tb, k4.tb));
    inc_qa = h * comb(k1.qa, k2.qa, k3.qa, k4.qa);
    inc_qb = h * comb(k1.qb, k2.qb, k3.qb, k4.qb);
}

// src/sim/step.rs within_bounds: finite and within the divergence bounds (psi is not bounded).
fn within_bounds() -> bool {
    if (!(finite3(x.pos) && finite3(x.eul) && finite3(x.vel) && finite3(x.rate))) {
        return false;
    }
    let ap = abs(x.pos);
    let av = abs(x.vel);
    let ar = abs(x.rate);
    return all(ap <= vec3<f32>(P.max_position))
        && abs(x.eul.x) <= P.max_tilt
        && abs(x.eul.y) <= P.max_tilt
        && all(av <= vec3<f32>(P.max_velocity))
        && all(ar <= vec3<f32>(P.max_rate));
}
