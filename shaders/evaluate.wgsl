// evaluate.wgsl: the entry point and bindings of the evaluation kernel; twin of
// src/sim/step.rs RunState::new / RunState::advance (the sample loop) on the host side of
// src/evaluator/gpu.rs (the dispatches) and src/gpu/kernel.rs (`Variant`, the overrides).
//
// src/gpu/kernel.rs joins this file and its siblings into one source (`EVALUATE_WGSL`), each
// the twin of a Rust module: layout.wgsl (src/gpu/layout.rs), numerics.wgsl (src/num/mod.rs,
// src/model/integrator.rs), controller.wgsl (src/model/controller.rs), plant.wgsl
// (src/model/mod.rs), philox.wgsl (src/num/philox.rs), disturbance.wgsl
// (src/instances/disturbance.rs), scenario.wgsl (src/model/scenario.rs), cascade.wgsl
// (src/sim/cascade.rs), step.wgsl (src/sim/step.rs, src/sim/stage.rs, src/sim/cost.rs),
// response.wgsl (src/sim/response.rs) and envelope.wgsl (src/sim/envelope.rs).
//
// One invocation per (individual, scenario instance) pair runs the closed loop of
// src/sim/ in f32: the eq. 3 quadrotor, the six NLPID loops of the cascade (x, y, z, then
// the eq. 15 mixing into phi_de / theta_de, then phi, theta, psi), RK4, and the trapezoid
// ITAE / USQR integrals with Kahan compensation. Every line mirrors the CPU reference.
//
// A run is split over several dispatches: each dispatch advances every instance by at most
// `samples_per_dispatch` samples, and the whole per-instance state lives in `states` between
// dispatches. The sample loop is the ONLY loop in the kernel (everything else is written out
// on vec3s), so one dispatch executes at most samples_per_dispatch + 1 loop iterations per
// invocation: lavapipe silently stops any shader after 65,535 loop iterations.
//
// The grid is instance-major: gid.y is the instance, gid.x the genome, so that every
// workgroup flies one instance (its branches on the instance's flags are uniform).
//
// Vectors: the six loops are split as "a" = (x, y, z) and "b" = (phi, theta, psi); the plant
// state as pos (x, y, z), eul (phi, theta, psi), vel (u, v, w), rate (p, q, r).

// The paths a pipeline is built with (src/gpu/kernel.rs `Variant`). llvmpipe, and GPUs within a
// diverging warp, run both sides of a branch under lane masks: a path that no instance of the
// dispatch takes still costs its arithmetic unless it is compiled out (on lavapipe the
// every-stage, disturbance, noise and control-period code made a nominal zoh step 4.6x slower).
override EVERY_STAGE: bool = false; // the controller at every RK4 stage, else zoh
override DISTURBED: bool = false;   // some instance has a gust, turbulence, noise, rotor limits or a motor lag
override PERIODIC: bool = false;    // some instance updates its controller every stride > 1 steps
override CURVED: bool = false;      // some instance flies the circle or the helix
override SQUARE: bool = false;      // some instance flies the square
override RESPONSE: bool = true;     // the step-response accumulators (response.wgsl)
override PERTURBED: bool = false;   // some instance has a loop gain other than 1 or a delay
override ENVELOPE: bool = false;    // the error envelope (envelope.wgsl)

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> genomes: array<vec4<f32>>; // GENOME_LEN / 4 per genome
@group(0) @binding(2) var<storage, read> instances: array<InstanceEntry>;
@group(0) @binding(3) var<storage, read_write> states: array<State>;
@group(0) @binding(4) var<storage, read_write> outputs: array<Output>;
@group(0) @binding(5) var<storage, read_write> responses: array<ResponseState>;
// P.ring_len held law outputs per pair (one float when no instance delays: never read).
@group(0) @binding(6) var<storage, read_write> rings: array<f32>;
@group(0) @binding(7) var<storage, read_write> envelopes: array<EnvelopeState>;

// The step response and the error envelope of sample k at time t (its true errors and
// controls), taken before the plant steps: the sample's values are not carried across RK4.
fn measure_sample(k: u32, t: f32, e_a: vec3<f32>, e_b: vec3<f32>, u_a: vec3<f32>, u_b: vec3<f32>) {
    if (RESPONSE) {
        // What the actuation tests (eq. 2's rotor limits on the commanded controls).
        var saturated = false;
        if (DISTURBED && pl_rotors) {
            saturated = rotors_outside(squared_speeds(u_a.z, u_b));
        }
        response_add(t, vec4<f32>(e_a, e_b.z), u_a, u_b, saturated);
    }
    if (ENVELOPE) {
        envelope_add(k, e_a, e_b);
    }
}

// This invocation's genome and instance, copied once: llvmpipe turns every storage read
// inside the loop into a bounds-checked per-lane gather (1.7x and 1.2x of its zoh time).
var<private> gk: array<vec4<f32>, 18>;
var<private> inst: InstanceEntry;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let gi = gid.x;
    let j = gid.y;
    if (gi >= P.n_genomes || j >= P.n_instances) {
        return;
    }
    // Pairs are stored instance-major too.
    let i = j * P.n_genomes + gi;
    let gb = gi * (GENOME_LEN / 4u);
    gk = array<vec4<f32>, 18>(
        genomes[gb], genomes[gb + 1u], genomes[gb + 2u], genomes[gb + 3u], genomes[gb + 4u],
        genomes[gb + 5u], genomes[gb + 6u], genomes[gb + 7u], genomes[gb + 8u],
        genomes[gb + 9u], genomes[gb + 10u], genomes[gb + 11u], genomes[gb + 12u],
        genomes[gb + 13u], genomes[gb + 14u], genomes[gb + 15u], genomes[gb + 16u],
        genomes[gb + 17u],
    );
    inst = instances[j];
    let steps = inst.steps;
    let stride = inst.stride;
    pl_gyro = inst.gyro.xyz;
    pl_inv_i = inst.inv_i.xyz;
    pl_wind = inst.wind_force.xyz;
    pl_torque = inst.wind_torque.xyz;
    pl_inv_mass = inst.inv_mass;
    pl_force = pl_wind;
    pl_rotors = (inst.flags & F_ROTORS) != 0u;
    pl_lag = (inst.flags & F_MOTOR_LAG) != 0u;
    noisy = false;

    var st = states[i];
    let fresh = st.initialized == 0u;
    if (fresh) {
        // The host clears the buffer: every other field starts at zero.
        st.pos = vec4<f32>(inst.init_pos.xyz, 0.0);
        st.eul = vec4<f32>(inst.init_eul.xyz, 0.0);
        st.vel = vec4<f32>(inst.init_vel.xyz, 0.0);
        st.rate = vec4<f32>(inst.init_rate.xyz, 0.0);
        st.initialized = 1u;
    }
    x = Plant(st.pos.xyz, st.eul.xyz, st.vel.xyz, st.rate.xyz);
    xc = Plant(st.pos_c.xyz, st.eul_c.xyz, st.vel_c.xyz, st.rate_c.xyz);
    ei_a = st.ei_a.xyz;
    ei_b = st.ei_b.xyz;
    ei_ca = st.ei_ca.xyz;
    ei_cb = st.ei_cb.xyz;
    ep_a = st.ep_a.xyz;
    ep_b = st.ep_b.xyz;
    held_a = st.held_a.xyz;
    held_b = st.held_b.xyz;
    held_sp = st.held_sp.xy;
    dry_y1 = st.dry_y1.xyz;
    dry_y2 = st.dry_y2.xyz;
    motor = st.motor;
    var itae_a = st.itae_a.xyz;
    var itae_b = st.itae_b.xyz;
    var itae_ca = st.itae_ca.xyz;
    var itae_cb = st.itae_cb.xyz;
    var usqr_a = st.usqr_a.xyz;
    var usqr_b = st.usqr_b.xyz;
    var usqr_ca = st.usqr_ca.xyz;
    var usqr_cb = st.usqr_cb.xyz;
    var up_a = st.up_a.xyz;
    var up_b = st.up_b.xyz;
    var osc_a = st.osc_a.xyz;
    var osc_b = st.osc_b.xyz;
    var sample = st.sample;
    var diverged = st.diverged;
    if (RESPONSE) {
        if (fresh) {
            response_load(response_start());
        } else {
            response_load(responses[i]);
        }
    }
    if (ENVELOPE) {
        if (fresh) {
            env = envelope_start();
        } else {
            env = envelopes[i];
        }
    }
    if (PERTURBED) {
        ring_base = i * P.ring_len;
    }

    // The only loop of the shader: one iteration per sample.
    var taken = 0u;
    loop {
        if (taken >= P.samples_per_dispatch || diverged != 0u || sample > steps) {
            break;
        }
        let k = sample;
        let t = f32(k) * P.dt;
        let first = k == 0u;
        let last = k == steps;
        // One kinematics per state: the sample's controller and the first RK4 stage share it.
        let k0 = kin_of(x.eul, x.vel, x.rate);
        // This step's force and noise (nothing changes without flags: the nominal run).
        if (DISTURBED && inst.flags != 0u) {
            disturbance(k, t);
        }
        // What the controllers measure.
        var xm = x;
        var km = k0;
        if (DISTURBED && noisy) {
            xm = measured(x);
            km = kin_of(xm.eul, xm.vel, xm.rate);
        }
        // The step's cost increments: the trapezoid at the sample (zoh), or the RK4 stages of
        // every_stage_step, which writes inc_* (every-stage adds nothing at the last sample).
        var u_a: vec3<f32>;
        var u_b: vec3<f32>;
        if (!EVERY_STAGE) {
            var cs: Sample;
            var te_a: vec3<f32>;
            var te_b: vec3<f32>;
            if (!PERIODIC || stride == 1u || k % stride == 0u) {
                if (PERTURBED) {
                    // The controller updates taken before this one.
                    ring_head = k / stride;
                }
                cs = control(t, xm, km, true, first, vec3<f32>(0.0), vec3<f32>(0.0));
                if (stride > 1u) {
                    held_a = cs.u_a;
                    held_b = cs.u_b;
                    held_sp = cs.sp;
                }
                te_a = cs.err_a;
                te_b = cs.err_b;
                if (DISTURBED && noisy) {
                    te_a = te_a + off_a;
                    te_b = te_b + off_b;
                }
            } else {
                // Between updates the costs see the held outputs and the true errors.
                cs = held_sample(t);
                te_a = cs.err_a;
                te_b = cs.err_b;
            }
            // Trapezoid: end samples weigh one half.
            var w = P.dt;
            if (first || last) {
                w = P.half_dt;
            }
            let wt = w * t;
            inc_ta = wt * abs(te_a);
            inc_tb = wt * abs(te_b);
            inc_qa = w * cs.u_a * cs.u_a;
            inc_qb = w * cs.u_b * cs.u_b;
            measure_sample(k, t, te_a, te_b, cs.u_a, cs.u_b);
            if (!last) {
                var a: Act;
                if (DISTURBED && pl_lag) {
                    a = lagged_actuation(cs.u_a.z, cs.u_b, first);
                } else {
                    a = actuate(cs.u_a.z, cs.u_b);
                }
                zoh_step(k0, a.thrust, a.torque);
            }
            u_a = cs.u_a;
            u_b = cs.u_b;
        } else {
            let cs = control(t, xm, km, false, false, ei_a, ei_b);
            var te_a = cs.err_a;
            var te_b = cs.err_b;
            if (DISTURBED && noisy) {
                te_a = te_a + off_a;
                te_b = te_b + off_b;
            }
            measure_sample(k, t, te_a, te_b, cs.u_a, cs.u_b);
            if (!last) {
                if (DISTURBED && pl_lag) {
                    lag_act = lagged_actuation(cs.u_a.z, cs.u_b, first);
                }
                every_stage_step(t, k0, cs);
            }
            u_a = cs.u_a;
            u_b = cs.u_b;
        }
        if (!EVERY_STAGE || !last) {
            let ka = kahan3(itae_a, itae_ca, inc_ta);
            itae_a = ka.s;
            itae_ca = ka.c;
            let kb = kahan3(itae_b, itae_cb, inc_tb);
            itae_b = kb.s;
            itae_cb = kb.c;
            let qa = kahan3(usqr_a, usqr_ca, inc_qa);
            usqr_a = qa.s;
            usqr_ca = qa.c;
            let qb = kahan3(usqr_b, usqr_cb, inc_qb);
            usqr_b = qb.s;
            usqr_cb = qb.c;
        }
        // src/sim/cost.rs accumulate_oscillation: squared control differences inside the window.
        if (k >= inst.osc_from) {
            let da = u_a - up_a;
            let db = u_b - up_b;
            osc_a = osc_a + da * da;
            osc_b = osc_b + db * db;
        }
        up_a = u_a;
        up_b = u_b;
        sample = k + 1u;
        taken = taken + 1u;
        if (last) {
            break;
        }
        if (!within_bounds()) {
            diverged = 1u;
        }
    }

    st.pos = vec4<f32>(x.pos, 0.0);
    st.eul = vec4<f32>(x.eul, 0.0);
    st.vel = vec4<f32>(x.vel, 0.0);
    st.rate = vec4<f32>(x.rate, 0.0);
    st.pos_c = vec4<f32>(xc.pos, 0.0);
    st.eul_c = vec4<f32>(xc.eul, 0.0);
    st.vel_c = vec4<f32>(xc.vel, 0.0);
    st.rate_c = vec4<f32>(xc.rate, 0.0);
    st.ei_a = vec4<f32>(ei_a, 0.0);
    st.ei_b = vec4<f32>(ei_b, 0.0);
    st.ei_ca = vec4<f32>(ei_ca, 0.0);
    st.ei_cb = vec4<f32>(ei_cb, 0.0);
    st.ep_a = vec4<f32>(ep_a, 0.0);
    st.ep_b = vec4<f32>(ep_b, 0.0);
    st.itae_a = vec4<f32>(itae_a, 0.0);
    st.itae_b = vec4<f32>(itae_b, 0.0);
    st.itae_ca = vec4<f32>(itae_ca, 0.0);
    st.itae_cb = vec4<f32>(itae_cb, 0.0);
    st.usqr_a = vec4<f32>(usqr_a, 0.0);
    st.usqr_b = vec4<f32>(usqr_b, 0.0);
    st.usqr_ca = vec4<f32>(usqr_ca, 0.0);
    st.usqr_cb = vec4<f32>(usqr_cb, 0.0);
    st.held_a = vec4<f32>(held_a, 0.0);
    st.held_b = vec4<f32>(held_b, 0.0);
    st.held_sp = vec4<f32>(held_sp, 0.0, 0.0);
    st.up_a = vec4<f32>(up_a, 0.0);
    st.up_b = vec4<f32>(up_b, 0.0);
    st.osc_a = vec4<f32>(osc_a, 0.0);
    st.osc_b = vec4<f32>(osc_b, 0.0);
    st.dry_y1 = vec4<f32>(dry_y1, 0.0);
    st.dry_y2 = vec4<f32>(dry_y2, 0.0);
    st.motor = motor;
    st.sample = sample;
    st.diverged = diverged;
    st.dispatches = st.dispatches + 1u;
    states[i] = st;
    if (RESPONSE) {
        responses[i] = response_state();
    }
    if (ENVELOPE) {
        envelopes[i] = env;
    }

    var o: Output;
    o.itae_a = st.itae_a;
    o.itae_b = st.itae_b;
    o.itae_ca = st.itae_ca;
    o.itae_cb = st.itae_cb;
    o.usqr_a = st.usqr_a;
    o.usqr_b = st.usqr_b;
    o.usqr_ca = st.usqr_ca;
    o.usqr_cb = st.usqr_cb;
    o.osc_a = st.osc_a;
    o.osc_b = st.osc_b;
    o.sample = sample;
    o.diverged = diverged;
    o.magic = OUT_MAGIC;
    o.dispatches = st.dispatches;
    outputs[i] = o;
}
