// plant.wgsl: twin of src/model/mod.rs, eq. 3's quadrotor (Trig, Kinematics, derivative),
// the rotor stage of eq. 2 and the motor lag.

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

// src/model/mod.rs Kinematics: what the controller and the plant derivative share at one state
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

// src/model/mod.rs RotorStage::limit: the actuation the rotors deliver. Eq. 2 inverted to squared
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
// src/model/mod.rs RotorStage::outside: some squared speed outside [0, omega_max^2].
fn rotors_outside(o: vec4<f32>) -> bool {
    return any(o < vec4<f32>(0.0)) || any(vec4<f32>(inst.rotor_max_sq) < o);
}
fn actuate(thrust: f32, torque: vec3<f32>) -> Act {
    if (!DISTURBED || !pl_rotors) {
        return Act(thrust, torque);
    }
    let o = squared_speeds(thrust, torque);
    if (!rotors_outside(o)) {
        return Act(thrust, torque);
    }
    return from_squared(min(max(o, vec4<f32>(0.0)), vec4<f32>(inst.rotor_max_sq)));
}

// src/sim/step.rs held_actuation (src/model/mod.rs MotorLag::step): under a motor lag the
// rotors' squared speeds move toward the clamped command held over the step, and they deliver
// their exact mean over it. They start at the first command.
var<private> motor: vec4<f32>;
var<private> lag_act: Act;  // every-stage: the lagged actuation held over the step's stages
fn lagged_actuation(thrust: f32, torque: vec3<f32>, first: bool) -> Act {
    let mx = vec4<f32>(inst.rotor_max_sq);
    let o = squared_speeds(thrust, torque);
    let aim = min(max(o, vec4<f32>(0.0)), mx);
    if (first) {
        motor = aim;
    }
    let gap = motor - aim;
    motor = aim + gap * inst.motor_decay;
    return from_squared(aim + gap * inst.motor_mean);
}
