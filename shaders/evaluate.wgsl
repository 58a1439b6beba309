// evaluate.wgsl: one invocation per (individual, scenario instance) pair runs the closed loop of
// src/sim/mod.rs in f32: the eq. 3 quadrotor, the six NLPID loops of the cascade (x, y, z, then
// the eq. 15 mixing into phi_de / theta_de, then phi, theta, psi), RK4, and the trapezoid
// ITAE / USQR integrals with Kahan compensation. Every line mirrors the CPU reference; the
// host-side twins of the structs below are in src/gpu/layout.rs (same sizes and offsets,
// checked by a test that reflects this file with naga).
//
// A run is split over several dispatches: each dispatch advances every instance by at most
// `samples_per_dispatch` samples, and the whole per-instance state lives in `states` between
// dispatches. The sample loop is the ONLY loop in this shader (everything else is written out
// on vec3s), so one dispatch executes at most samples_per_dispatch + 1 loop iterations per
// invocation: lavapipe silently stops any shader after 65,535 loop iterations.
//
// The grid is instance-major: gid.y is the instance, gid.x the genome, so that every
// workgroup flies one instance (its branches on the instance's flags are uniform).
//
// Vectors: the six loops are split as "a" = (x, y, z) and "b" = (phi, theta, psi); the plant
// state as pos (x, y, z), eul (phi, theta, psi), vel (u, v, w), rate (p, q, r).

const PI: f32 = 3.14159265358979323846;
const TWO_PI: f32 = 6.28318530717958647692;
const EXP_ARG_MAX: f32 = 80.0;
const CIRCLE_RATE: f32 = 0.314159265358979323846;
const CIRCLE_START: f32 = 5.0;
const OUT_MAGIC: u32 = 0x51D0C0DEu;
const GENOME_LEN: u32 = 72u;

// The paths a pipeline is built with (gpu/kernel.rs `Variant`). llvmpipe, and GPUs within a
// diverging warp, run both sides of a branch under lane masks: a path that no instance of the
// dispatch takes still costs its arithmetic unless it is compiled out (on lavapipe the
// every-stage, disturbance, noise and control-period code made a nominal zoh step 4.6x slower).
override EVERY_STAGE: bool = false; // the controller at every RK4 stage, else zoh
override DISTURBED: bool = false;   // some instance has a gust, turbulence, noise, rotor limits or a motor lag
override PERIODIC: bool = false;    // some instance updates its controller every stride > 1 steps
override CURVED: bool = false;      // some instance flies the circle or the helix
override SQUARE: bool = false;      // some instance flies the square

const F_GUST: u32 = 1u;
const F_TURBULENCE: u32 = 2u;
const F_NOISE: u32 = 4u;
const F_ROTORS: u32 = 8u;
const F_MOTOR_LAG: u32 = 16u;
const TURBULENCE_BLOCK: u32 = 3u;

// What every instance shares (the controller's nominal m, the reading, dt, the bounds).
struct Params {
    gravity: f32,
    dt: f32,
    half_dt: f32,
    sixth_dt: f32,
    inv_dt: f32,
    mass: f32,
    hover_thrust: f32,
    min_thrust: f32,
    altitude_sign: f32,
    max_position: f32,
    max_velocity: f32,
    max_tilt: f32,
    max_rate: f32,
    feedforward: u32,    // 1: f_t = m g + PID
    mixing: u32,         // 0: exact inverse, 1: eq. 15 as printed
    outer_thrust: u32,   // 0: live (floored), 1: hover
    derivative: u32,     // 0: measured rate, 1: error difference
    n_genomes: u32,      // genomes in this chunk (gid.x)
    n_instances: u32,    // scenario instances (gid.y)
    samples_per_dispatch: u32,
    one: f32,            // 1.0, opaque to the compiler: keeps Kahan compensation alive
    rates: u32,          // 0: kinematic output rates, 1: body-frame states u..r
    _pad0: u32,
    _pad1: u32,
}

// One scenario instance: its plant (sim.rs RunSetup::for_lanes, in f32), reference,
// initial state, disturbances and controller period. `flags` says which disturbance paths
// run; with none set the arithmetic is the nominal run's.
struct InstanceEntry {
    gyro: vec4<f32>,        // xyz: (Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz of the flown vehicle
    inv_i: vec4<f32>,       // xyz: 1/Ix, 1/Iy, 1/Iz
    wind_force: vec4<f32>,  // xyz, body frame, N ([wind] plus the instance's)
    wind_torque: vec4<f32>, // xyz, body frame, N m
    init_pos: vec4<f32>,    // the initial state (eq. 3's z sign and the offset applied)
    init_eul: vec4<f32>,
    init_vel: vec4<f32>,
    init_rate: vec4<f32>,
    step_size: vec4<f32>,   // x, y, altitude, psi of the step scenario
    gust_dir: vec4<f32>,    // xyz, normalised
    dryden_lag: vec4<f32>,  // 1 - exp(-dt / tau) per axis (f64 on the host)
    dryden_drive: vec4<f32>,// sqrt(1 - exp(-dt / tau)^2)
    dryden_w1: vec4<f32>,   // force per unit y1, y2 (drag times the velocity weights)
    dryden_w2: vec4<f32>,
    noise_pos: vec4<f32>,   // sensor noise standard deviations, eq. 1's order
    noise_eul: vec4<f32>,
    noise_vel: vec4<f32>,
    noise_rate: vec4<f32>,
    inv_mass: f32,
    gust_amplitude: f32,
    gust_start: f32,
    gust_length: f32,
    ctrl_half_dt: f32,      // h / 2 and 1 / h of the controller period h = stride dt
    ctrl_inv_dt: f32,
    rotor_b: f32,           // model.rs RotorStage with this instance's arm length
    rotor_bl: f32,
    rotor_d: f32,
    rotor_inv_b: f32,
    rotor_inv_bl: f32,
    rotor_inv_d: f32,
    rotor_max_sq: f32,
    motor_decay: f32,       // model.rs MotorLag: exp(-dt / tau) and (1 - decay) tau / dt
    motor_mean: f32,
    code: u32,              // 0 step, 1 circle, 2 helix, 3 square
    steps: u32,             // N: samples k = 0..=N, N plant steps
    stride: u32,            // the controller updates every stride samples
    osc_from: u32,          // the first sample of the oscillation window
    flags: u32,             // F_GUST | F_TURBULENCE | F_NOISE | F_ROTORS | F_MOTOR_LAG
    key0: u32,              // Philox key of the instance seed
    key1: u32,
    _pad0: u32,
    _pad1: u32,
}

struct State {
    pos: vec4<f32>,
    eul: vec4<f32>,
    vel: vec4<f32>,
    rate: vec4<f32>,
    // Kahan carries of the plant state's RK4 update.
    pos_c: vec4<f32>,
    eul_c: vec4<f32>,
    vel_c: vec4<f32>,
    rate_c: vec4<f32>,
    // Error integrals (trapezoid under zoh, ODE states under every-stage) and their carries.
    ei_a: vec4<f32>,
    ei_b: vec4<f32>,
    ei_ca: vec4<f32>,
    ei_cb: vec4<f32>,
    // The previous sample's errors.
    ep_a: vec4<f32>,
    ep_b: vec4<f32>,
    // Cost integrals and their Kahan carries.
    itae_a: vec4<f32>,
    itae_b: vec4<f32>,
    itae_ca: vec4<f32>,
    itae_cb: vec4<f32>,
    usqr_a: vec4<f32>,
    usqr_b: vec4<f32>,
    usqr_ca: vec4<f32>,
    usqr_cb: vec4<f32>,
    // The controller's held outputs and attitude set-points (control period), the
    // previous sample's controls, the oscillation sums, the Dryden filter states.
    held_a: vec4<f32>,
    held_b: vec4<f32>,
    held_sp: vec4<f32>,
    up_a: vec4<f32>,
    up_b: vec4<f32>,
    osc_a: vec4<f32>,
    osc_b: vec4<f32>,
    dry_y1: vec4<f32>,
    dry_y2: vec4<f32>,
    motor: vec4<f32>,  // the rotors' squared speeds under a motor lag
    sample: u32,       // samples taken so far
    diverged: u32,
    initialized: u32,  // 0 after the host clears the buffer: the first dispatch initialises
    dispatches: u32,   // dispatches that touched this instance
}

struct Output {
    itae_a: vec4<f32>,
    itae_b: vec4<f32>,
    itae_ca: vec4<f32>,
    itae_cb: vec4<f32>,
    usqr_a: vec4<f32>,
    usqr_b: vec4<f32>,
    usqr_ca: vec4<f32>,
    usqr_cb: vec4<f32>,
    osc_a: vec4<f32>,  // sums of squared control differences in the window
    osc_b: vec4<f32>,
    sample: u32,
    diverged: u32,
    magic: u32,
    dispatches: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> genomes: array<vec4<f32>>; // GENOME_LEN / 4 per genome
@group(0) @binding(2) var<storage, read> instances: array<InstanceEntry>;
@group(0) @binding(3) var<storage, read_write> states: array<State>;
@group(0) @binding(4) var<storage, read_write> outputs: array<Output>;

// This invocation's genome and instance, copied once: llvmpipe turns every storage read
// inside the loop into a bounds-checked per-lane gather (1.7x and 1.2x of its zoh time).
var<private> gk: array<vec4<f32>, 18>;
var<private> inst: InstanceEntry;
// The flown plant's constants, and the body force of the current step (wind + gust +
// turbulence).
var<private> pl_gyro: vec3<f32>;
var<private> pl_inv_i: vec3<f32>;
var<private> pl_wind: vec3<f32>;
var<private> pl_torque: vec3<f32>;
var<private> pl_inv_mass: f32;
var<private> pl_force: vec3<f32>;
var<private> pl_rotors: bool;
var<private> pl_lag: bool;

// ---------------------------------------------------------------- numerics ------------

// Finite test that no compiler can fold away (WGSL has no isnan / isinf).
fn finite1(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}
fn finite3(v: vec3<f32>) -> bool {
    return finite1(v.x) && finite1(v.y) && finite1(v.z);
}

// real.rs wrap_angle: into [-pi, pi) before sin / cos.
fn wrap_angle(a: f32) -> f32 {
    if (a >= -PI && a < PI) {
        return a;
    }
    return a - TWO_PI * floor((a + PI) / TWO_PI);
}

// Kahan: returns the new (sum, carry) for each component. Shader compilers treat float
// arithmetic as reassociable (Mesa's NIR folds ((s + y) - s) - y to 0, which silently turns
// compensated sums into plain ones), so the new sum goes through a multiplication by P.one:
// exact in IEEE arithmetic, but a value the compiler cannot see through.
struct K3 {
    s: vec3<f32>,
    c: vec3<f32>,
}
fn kahan3(sum: vec3<f32>, carry: vec3<f32>, v: vec3<f32>) -> K3 {
    let y = v - carry;
    let t = (sum + y) * P.one;
    return K3(t, (t - sum) - y);
}

// ---------------------------------------------------------------- controller ----------

// controller.rs nonlinear_gain: k1 + k2 / (1 + exp(min(mu beta^2, EXP_ARG_MAX))).
// k2 == 0 (every LPID gain) skips the exp: the same value, exactly.
fn nonlinear_gain(k1: f32, k2: f32, mu: f32, beta: f32) -> f32 {
    if (k2 == 0.0) {
        return k1;
    }
    let arg = min(mu * beta * beta, EXP_ARG_MAX);
    return k1 + k2 / (1.0 + exp(arg));
}

// controller.rs signed_power: pow of |beta| only, sign restored; alpha == 1 exact.
fn signed_power(beta: f32, alpha: f32) -> f32 {
    let a = abs(beta);
    var mag = 0.0;
    if (a != 0.0) {
        if (alpha == 1.0) {
            mag = a;
        } else {
            mag = pow(a, alpha);
        }
    }
    return select(mag, -mag, beta < 0.0);
}

fn nlpid_term(k1: f32, k2: f32, mu: f32, alpha: f32, beta: f32) -> f32 {
    return nonlinear_gain(k1, k2, mu, beta) * signed_power(beta, alpha);
}

// Eq. 6 for loop l, parameters in genome order (k11 k12 k21 k22 | k31 k32 mu1 mu2 |
// mu3 a1 a2 a3: three vec4s per loop).
fn nlpid(l: u32, e: f32, ed: f32, ei: f32) -> f32 {
    let g0 = gk[3u * l];
    let g1 = gk[3u * l + 1u];
    let g2 = gk[3u * l + 2u];
    return nlpid_term(g0.x, g0.y, g1.z, g2.y, e)
        + nlpid_term(g0.z, g0.w, g1.w, g2.z, ed)
        + nlpid_term(g1.x, g1.y, g2.x, g2.w, ei);
}

fn nlpid3(l0: u32, e: vec3<f32>, ed: vec3<f32>, ei: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        nlpid(l0, e.x, ed.x, ei.x),
        nlpid(l0 + 1u, e.y, ed.y, ei.y),
        nlpid(l0 + 2u, e.z, ed.z, ei.z),
    );
}

// ---------------------------------------------------------------- model ---------------

struct Trig {
    sphi: f32,
    cphi: f32,
    sth: f32,
    cth: f32,
    spsi: f32,
    cpsi: f32,
}

fn trig_of(eul: vec3<f32>) -> Trig {
    let a = wrap_angle(eul.x);
    let b = wrap_angle(eul.y);
    let c = wrap_angle(eul.z);
    return Trig(sin(a), cos(a), sin(b), cos(b), sin(c), cos(c));
}

// Inertial velocity from the body velocity (rotation matrix of eq. 3, row by row).
fn position_rates(vel: vec3<f32>, t: Trig) -> vec3<f32> {
    let u = vel.x;
    let v = vel.y;
    let w = vel.z;
    let r00 = t.cpsi * t.cth;
    let r01 = t.cpsi * t.sphi * t.sth - t.cphi * t.spsi;
    let r02 = t.sphi * t.spsi + t.cphi * t.cpsi * t.sth;
    let r10 = t.cth * t.spsi;
    let r11 = t.cphi * t.cpsi + t.sphi * t.spsi * t.sth;
    let r12 = t.cphi * t.spsi * t.sth - t.cpsi * t.sphi;
    let r20 = -t.sth;
    let r21 = t.cth * t.sphi;
    let r22 = t.cphi * t.cth;
    return vec3<f32>(
        r00 * u + r01 * v + r02 * w,
        r10 * u + r11 * v + r12 * w,
        r20 * u + r21 * v + r22 * w,
    );
}

fn euler_rates(rate: vec3<f32>, t: Trig) -> vec3<f32> {
    let p = rate.x;
    let q = rate.y;
    let r = rate.z;
    let tth = t.sth / t.cth;
    return vec3<f32>(
        p + t.sphi * tth * q + t.cphi * tth * r,
        t.cphi * q - t.sphi * r,
        (t.sphi * q + t.cphi * r) / t.cth,
    );
}

// model.rs Kinematics: what the controller and the plant derivative share at one state
// (computed once per RK4 stage: the trigonometry is the model's costliest part).
struct Kin {
    trig: Trig,
    vel: vec3<f32>, // inertial velocity (x', y', z')
    eul: vec3<f32>, // Euler-angle rates
}

fn kin_of(eul: vec3<f32>, vel: vec3<f32>, rate: vec3<f32>) -> Kin {
    let trig = trig_of(eul);
    return Kin(trig, position_rates(vel, trig), euler_rates(rate, trig));
}

struct Plant {
    pos: vec3<f32>,
    eul: vec3<f32>,
    vel: vec3<f32>,
    rate: vec3<f32>,
}

// Eq. 3's right-hand side; thrust = f_t, torque = (tau_x, tau_y, tau_z).
fn derivative(s: Plant, thrust: f32, torque: vec3<f32>) -> Plant {
    return derivative_k(s, kin_of(s.eul, s.vel, s.rate), thrust, torque);
}

// Eq. 3's right-hand side given the state's kinematics.
fn derivative_k(s: Plant, k: Kin, thrust: f32, torque: vec3<f32>) -> Plant {
    let trig = k.trig;
    let pos = k.vel;
    let eul = k.eul;
    let u = s.vel.x;
    let v = s.vel.y;
    let w = s.vel.z;
    let p = s.rate.x;
    let q = s.rate.y;
    let r = s.rate.z;
    let g = P.gravity;
    let im = pl_inv_mass;
    let f = pl_force;
    let tw = pl_torque;
    let dvel = vec3<f32>(
        r * v - q * w - g * trig.sth + f.x * im,
        -r * u + p * w + g * trig.sphi * trig.cth + f.y * im,
        q * u - p * v + g * trig.cphi * trig.cth + (f.z - thrust) * im,
    );
    let drate = vec3<f32>(
        pl_gyro.x * r * q + (torque.x + tw.x) * pl_inv_i.x,
        pl_gyro.y * p * r + (torque.y + tw.y) * pl_inv_i.y,
        pl_gyro.z * p * q + (torque.z + tw.z) * pl_inv_i.z,
    );
    return Plant(pos, eul, dvel, drate);
}

// model.rs RotorStage::limit: the actuation the rotors deliver. Eq. 2 inverted to squared
// rotor speeds; unchanged when all are within [0, omega_max^2], else eq. 2 of the clamped
// speeds. Without `[rotors]` the command itself.
struct Act {
    thrust: f32,
    torque: vec3<f32>,
}
fn squared_speeds(thrust: f32, torque: vec3<f32>) -> vec4<f32> {
    let e = &inst;
    let h = 0.5;
    let f = thrust * (*e).rotor_inv_b;
    let tx = torque.x * (*e).rotor_inv_bl;
    let ty = torque.y * (*e).rotor_inv_bl;
    let tz = torque.z * (*e).rotor_inv_d;
    let s13 = h * (f - tz);
    let s24 = h * (f + tz);
    return vec4<f32>(h * (s13 - tx), h * (s24 - ty), h * (s13 + tx), h * (s24 + ty));
}
fn from_squared(c: vec4<f32>) -> Act {
    let bl = inst.rotor_bl;
    return Act(
        inst.rotor_b * (c.x + c.y + c.z + c.w),
        vec3<f32>(bl * (c.z - c.x), bl * (c.w - c.y), inst.rotor_d * (c.y + c.w - c.x - c.z)),
    );
}
fn actuate(thrust: f32, torque: vec3<f32>) -> Act {
    if (!DISTURBED || !pl_rotors) {
        return Act(thrust, torque);
    }
    let o = squared_speeds(thrust, torque);
    let mx = vec4<f32>(inst.rotor_max_sq);
    if (!(any(o < vec4<f32>(0.0)) || any(mx < o))) {
        return Act(thrust, torque);
    }
    return from_squared(min(max(o, vec4<f32>(0.0)), mx));
}

// sim.rs held_actuation (model.rs MotorLag::step): under a motor lag the rotors' squared
// speeds move toward the clamped command held over the step, and they deliver their exact
// mean over it. They start at the first command.
var<private> motor: vec4<f32>;
var<private> lag_act: Act;  // every-stage: the lagged actuation held over the step's stages
fn lagged_actuation(thrust: f32, torque: vec3<f32>, first: bool) -> Act {
    let mx = vec4<f32>(inst.rotor_max_sq);
    let aim = min(max(squared_speeds(thrust, torque), vec4<f32>(0.0)), mx);
    if (first) {
        motor = aim;
    }
    let gap = motor - aim;
    motor = aim + gap * inst.motor_decay;
    return from_squared(aim + gap * inst.motor_mean);
}

// ---------------------------------------------------------------- random draws --------

// num/philox.rs: Philox4x32-10 (Salmon et al., SC'11), the same 32-bit words. WGSL has no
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

// philox.rs open_unit: a uniform in (0, 1] from the top 24 bits (in f32 the largest word
// rounds to 1, whose log is 0: still finite).
fn open_unit(w: u32) -> f32 {
    return (f32(w >> 8u) + 0.5) * (1.0 / 16777216.0);
}

// philox.rs normals4: Box-Muller on the pairs (w0, w1), (w2, w3), in f32. The angle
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

// ---------------------------------------------------------------- disturbances --------

// The Dryden filter states (y1, y2 per axis) and this step's sensor noise.
var<private> dry_y1: vec3<f32>;
var<private> dry_y2: vec3<f32>;
var<private> noisy: bool;
var<private> n_pos: vec3<f32>;
var<private> n_eul: vec3<f32>;
var<private> n_vel: vec3<f32>;
var<private> n_rate: vec3<f32>;
// Per loop, true error - measured error (sim.rs noise_in_errors).
var<private> off_a: vec3<f32>;
var<private> off_b: vec3<f32>;

// instances/disturbance.rs Disturbance::step for step k at time t: the body force held over
// the step (pl_force) and the noise on the measured states; advances the turbulence.
fn disturbance(k: u32, t: f32) {
    let e = &inst;
    let flags = (*e).flags;
    pl_force = pl_wind;
    let key = vec2<u32>((*e).key0, (*e).key1);
    if ((flags & (F_GUST | F_TURBULENCE)) != 0u) {
        var force = vec3<f32>(0.0);
        if ((flags & F_GUST) != 0u) {
            let t0 = (*e).gust_start;
            let len = (*e).gust_length;
            if (t >= t0 && t <= t0 + len) {
                // a/2 (1 - cos(2 pi s)) = a sin^2(pi s): sin sees [0, pi] only.
                let s = sin(PI * ((t - t0) / len));
                force = ((*e).gust_amplitude * s * s) * (*e).gust_dir.xyz;
            }
        }
        if ((flags & F_TURBULENCE) != 0u) {
            force = force + (*e).dryden_w1.xyz * dry_y1 + (*e).dryden_w2.xyz * dry_y2;
            let n = normals4(vec4<u32>(k, TURBULENCE_BLOCK, 0u, 0u), key).xyz;
            // DrydenFilter::advance with a = 1 - lag: y2 <- a y2 + (1 - a) y1,
            // y1 <- a y1 + drive n, written on the small lag (a is close to 1 in f32).
            let lag = (*e).dryden_lag.xyz;
            let y1 = dry_y1;
            dry_y2 = dry_y2 + lag * (y1 - dry_y2);
            dry_y1 = (y1 - lag * y1) + (*e).dryden_drive.xyz * n;
        }
        pl_force = pl_wind + force;
    }
    noisy = (flags & F_NOISE) != 0u;
    if (DISTURBED && noisy) {
        let a = normals4(vec4<u32>(k, 0u, 0u, 0u), key);
        let b = normals4(vec4<u32>(k, 1u, 0u, 0u), key);
        let c = normals4(vec4<u32>(k, 2u, 0u, 0u), key);
        n_pos = (*e).noise_pos.xyz * a.xyz;
        n_eul = (*e).noise_eul.xyz * vec3<f32>(a.w, b.x, b.y);
        n_vel = (*e).noise_vel.xyz * vec3<f32>(b.z, b.w, c.x);
        n_rate = (*e).noise_rate.xyz * c.yzw;
        off_a = vec3<f32>(n_pos.x, n_pos.y, P.altitude_sign * n_pos.z);
        off_b = n_eul;
    }
}

// What the controllers measure at a state.
fn measured(s: Plant) -> Plant {
    return Plant(s.pos + n_pos, s.eul + n_eul, s.vel + n_vel, s.rate + n_rate);
}

// ---------------------------------------------------------------- references ----------

struct Reference {
    value: vec4<f32>, // x, y, altitude, psi
    rate: vec4<f32>,
}

fn step_at(t: f32, t0: f32) -> f32 {
    return select(0.0, 1.0, t >= t0);
}

fn reference(t: f32) -> Reference {
    if (inst.code == 0u) {
        return Reference(inst.step_size, vec4<f32>(0.0));
    }
    if (SQUARE && inst.code == 3u) {
        return Reference(
            vec4<f32>(step_at(t, 10.0) - step_at(t, 50.0), step_at(t, 30.0) - step_at(t, 70.0), 1.0, 1.0),
            vec4<f32>(0.0),
        );
    }
    if (!CURVED) {
        return Reference(inst.step_size, vec4<f32>(0.0)); // not reached: no curve in the set
    }
    // Circle (1) and helix (2).
    var x = 0.0;
    var y = 0.0;
    var dx = 0.0;
    var dy = 0.0;
    if (t >= CIRCLE_START) {
        let w = CIRCLE_RATE;
        // Wrapped: GPU sin / cos are only accurate on [-pi, pi].
        let ph = wrap_angle(w * t);
        let s = sin(ph);
        let c = cos(ph);
        x = c;
        y = s;
        dx = -w * s;
        dy = w * c;
    }
    var z = 1.0;
    var dz = 0.0;
    if (inst.code == 2u) {
        z = 0.2 * t;
        dz = 0.2;
    }
    return Reference(vec4<f32>(x, y, z, 1.0), vec4<f32>(dx, dy, dz, 0.0));
}

// ---------------------------------------------------------------- the cascade ---------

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

// sim.rs zoh_sample's closure for loops in half `h` (0: a, 1: b): trapezoid-updates the
// integral (Kahan-compensated) with the new error, forms e', remembers e.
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
    if (P.derivative == 1u) {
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

// sim.rs control(): mode 0 = zoh sample (updates the private integrator memory),
// mode 1 = every-stage (e' = measured rate, integrals given in ia, ib).
fn control(t: f32, s: Plant, k: Kin, zoh: bool, first: bool, ia: vec3<f32>, ib: vec3<f32>) -> Sample {
    let trig = k.trig;
    var vel = s.vel;
    var eul = s.rate;
    if (P.rates == 0u) {
        vel = k.vel;
        eul = k.eul;
    }
    let rf = reference(t);
    let sgn = P.altitude_sign;
    // Outer loop (eq. 14) and altitude (eq. 7) on the measured output sgn * z. Errors are
    // taken against the compensated state (x - carry): r - x_hi is exact near the set-point,
    // and the carry restores the low bits f32 dropped, so late tiny errors keep their digits.
    let e_a = vec3<f32>(
        (rf.value.x - s.pos.x) + xc.pos.x,
        (rf.value.y - s.pos.y) + xc.pos.y,
        (rf.value.z - sgn * s.pos.z) + sgn * xc.pos.z,
    );
    let r_a = vec3<f32>(rf.rate.x - vel.x, rf.rate.y - vel.y, rf.rate.z - sgn * vel.z);
    var in_a = Inputs(r_a, ia);
    if (zoh) {
        in_a = zoh_inputs(0u, e_a, r_a, first);
    }
    var u_a = nlpid3(0u, e_a, in_a.ed, in_a.ei);
    if (P.feedforward == 1u) {
        u_a.z += P.hover_thrust;
    }
    // Eq. 15: attitude set-points from U_x, U_y (division by a floored thrust).
    var thrust = P.hover_thrust;
    if (P.outer_thrust == 0u) {
        thrust = max(u_a.z, P.min_thrust);
    }
    let g = P.mass / thrust;
    let sp = trig.spsi;
    let cp = trig.cpsi;
    let ux = u_a.x;
    let uy = u_a.y;
    let phi_de = g * (-sp * ux + cp * uy);
    var theta_de = g * (-cp * ux - sp * uy);
    if (P.mixing == 1u) {
        theta_de = g * (-sp * ux - cp * uy);
    }
    // Inner loop (eq. 8-10); the set-points' own rates are not differentiated.
    let e_b = (vec3<f32>(phi_de, theta_de, rf.value.w) - s.eul) + xc.eul;
    let r_b = vec3<f32>(-eul.x, -eul.y, rf.rate.w - eul.z);
    var in_b = Inputs(r_b, ib);
    if (zoh) {
        in_b = zoh_inputs(1u, e_b, r_b, first);
    }
    let u_b = nlpid3(3u, e_b, in_b.ed, in_b.ei);
    return Sample(e_a, e_b, u_a, u_b, vec2<f32>(phi_de, theta_de));
}

// The controller's held outputs and attitude set-points between updates.
var<private> held_a: vec3<f32>;
var<private> held_b: vec3<f32>;
var<private> held_sp: vec2<f32>;

// sim.rs held_sample: the held outputs, and the true errors against the held set-points.
fn held_sample(t: f32) -> Sample {
    let rf = reference(t);
    let sgn = P.altitude_sign;
    let e_a = vec3<f32>(
        (rf.value.x - x.pos.x) + xc.pos.x,
        (rf.value.y - x.pos.y) + xc.pos.y,
        (rf.value.z - sgn * x.pos.z) + sgn * xc.pos.z,
    );
    let e_b = (vec3<f32>(held_sp.x, held_sp.y, rf.value.w) - x.eul) + xc.eul;
    return Sample(e_a, e_b, held_a, held_b, held_sp);
}

// ---------------------------------------------------------------- RK4 -----------------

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

// sim.rs itae_across_a_crossing: where e changes sign between the step's ends (a, b), t |e|
// integrated exactly for e linear in between (two triangles) instead of the RK4 increment.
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

// sim.rs every_stage_step: the first stage is the sample already taken (k0, cs).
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

// sim.rs within_bounds: finite and within the divergence bounds (psi is not bounded).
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

// ---------------------------------------------------------------- entry point ---------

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
    if (st.initialized == 0u) {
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
        // sim.rs accumulate_oscillation: squared control differences inside the window.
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
