// layout.wgsl: the structs the host shares with the kernel; their #[repr(C)] twins are in
// src/gpu/layout.rs (same sizes and offsets, checked by tests/it/gpu_layout.rs, which
// reflects the joined shader with naga), as are OUT_MAGIC and the F_* flag bits.

// Written into Output::magic: an output without it was never written by the kernel.
const OUT_MAGIC: u32 = 0x51D0C0DEu;

// Bits of InstanceEntry::flags: which disturbance paths an instance runs.
const F_GUST: u32 = 1u;
const F_TURBULENCE: u32 = 2u;
const F_NOISE: u32 = 4u;
const F_ROTORS: u32 = 8u;
const F_MOTOR_LAG: u32 = 16u;

// EnvelopeState's bounds before a window's first sample: high = -UNSET, low = +UNSET (the
// host reads them as -inf, +inf).
const ENVELOPE_UNSET: f32 = 3.40282347e38;

// The codes of Params' reading fields (src/sim/physics.rs `Reading`).
const FEEDFORWARD_OFF: u32 = 0u;
const FEEDFORWARD_ON: u32 = 1u;              // f_t = m g + PID
const MIXING_EXACT_INVERSE: u32 = 0u;
const MIXING_PAPER_EQ15: u32 = 1u;           // eq. 15 as printed
const OUTER_THRUST_LIVE: u32 = 0u;           // the live (floored) f_t
const OUTER_THRUST_HOVER: u32 = 1u;
const DERIVATIVE_MEASURED_RATE: u32 = 0u;
const DERIVATIVE_ERROR_DIFFERENCE: u32 = 1u;
const RATES_KINEMATIC: u32 = 0u;             // kinematic output rates
const RATES_BODY_STATES: u32 = 1u;           // the body-frame states u..r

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
    feedforward: u32,    // FEEDFORWARD_*
    mixing: u32,         // MIXING_*
    outer_thrust: u32,   // OUTER_THRUST_*
    derivative: u32,     // DERIVATIVE_*
    n_genomes: u32,      // genomes in this chunk (gid.x)
    n_instances: u32,    // scenario instances (gid.y)
    samples_per_dispatch: u32,
    one: f32,            // 1.0, opaque to the compiler: keeps Kahan compensation alive
    rates: u32,          // RATES_*
    rise_low: f32,       // src/sim/response.rs ResponseLevels: the rise levels and the band
    rise_high: f32,
    settling_band: f32,
    ring_len: u32,       // slots of each pair's delay ring (the longest delay + 1; 0: none)
    _pad1: u32,
    _pad2: u32,
}

// One scenario instance: its plant (src/sim/setup.rs RunSetup::for_lanes, in f32), reference,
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
    loop_gain_a: vec4<f32>, // xyz: Instance::loop_gain of x, y, z (1: nominal)
    loop_gain_b: vec4<f32>, // xyz: of phi, theta, psi
    // The step response's measure of x, y, altitude, psi (src/gpu/layout.rs ResponseMeasure):
    // progress f = origin - e * scale, with (1 / e_0, 1) on a stepped axis, (-1, 0) elsewhere.
    response_scale: vec4<f32>,
    response_origin: vec4<f32>,
    inv_mass: f32,
    gust_amplitude: f32,
    gust_start: f32,
    gust_length: f32,
    ctrl_half_dt: f32,      // h / 2 and 1 / h of the controller period h = stride dt
    ctrl_inv_dt: f32,
    rotor_b: f32,           // src/model/mod.rs RotorStage with this instance's arm length
    rotor_bl: f32,
    rotor_d: f32,
    rotor_inv_b: f32,
    rotor_inv_bl: f32,
    rotor_inv_d: f32,
    rotor_max_sq: f32,
    motor_decay: f32,       // src/model/mod.rs MotorLag: exp(-dt / tau) and (1 - decay) tau / dt
    motor_mean: f32,
    code: u32,              // SCENARIO_* (scenario.wgsl)
    steps: u32,             // N: samples k = 0..=N, N plant steps
    stride: u32,            // the controller updates every stride samples
    osc_from: u32,          // the first sample of the oscillation window
    flags: u32,             // F_GUST | F_TURBULENCE | F_NOISE | F_ROTORS | F_MOTOR_LAG
    key0: u32,              // Philox key of the instance seed
    key1: u32,
    delay_loop: u32,        // the delayed loop, 0 = x .. 5 = psi
    delay_periods: u32,     // its delay in controller updates (0: none)
    env_from: u32,          // src/sim/envelope.rs EnvelopeWindows: the tail's first sample
    env_len: u32,           // and the samples per window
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

// src/sim/response.rs ResponseAcc of one run: vec4s hold the axes x, y, altitude, psi;
// max_u_a / max_u_b the loops x, y, z / phi, theta, psi. Kept between dispatches and read
// back; written only by pipelines with RESPONSE.
struct ResponseState {
    rise: vec4<f32>,       // RESPONSE_UNSET, the lower crossing time, then the rise time
    settle: vec4<f32>,     // the time of the sample after the last one outside the band
    peak: vec4<f32>,       // the largest progress f and the time of its first sample
    peak_t: vec4<f32>,
    low: vec4<f32>,        // the smallest f
    sq: vec4<f32>,         // Kahan sum of e^2 and its carry
    sq_c: vec4<f32>,
    end: vec4<f32>,        // e at the last sample
    max_u_a: vec4<f32>,    // xyz: the largest |U| of x, y, z and of phi, theta, psi
    max_u_b: vec4<f32>,
    saturated: u32,        // samples with some rotor outside its limits
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// src/sim/envelope.rs EnvelopeAcc of one run: per window, the largest and the smallest
// error of the loops x, y, z (_a) and phi, theta, psi (_b). Kept between dispatches and read
// back; written only by pipelines with ENVELOPE.
const ENVELOPE_WINDOWS: u32 = 4u;
struct EnvelopeState {
    high_a: array<vec4<f32>, ENVELOPE_WINDOWS>,
    high_b: array<vec4<f32>, ENVELOPE_WINDOWS>,
    low_a: array<vec4<f32>, ENVELOPE_WINDOWS>,
    low_b: array<vec4<f32>, ENVELOPE_WINDOWS>,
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
