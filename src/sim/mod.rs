//! The closed loop: quadrotor (eq. 3) + inner loop (eq. 7-10) + outer loop (eq. 13-15),
//! integrated by RK4, with the ITAE/USQR integrals of Table 3 accumulated along the way.
//!
//! Quadrature matches the integrator. With the zero-order-hold controller (`zoh`) the samples
//! are taken once per step, before the plant moves, and every integral (the controllers'
//! error integrals and the cost integrals) is the composite trapezoid rule over the step
//! samples t_k = k dt, k = 0..=N. With the controller at every RK4 stage (`every-stage`) the
//! error integrals are extra ODE states and the cost integrals are integrated by the same RK4
//! stages (Simpson-like, fourth order), so the costs converge with the trajectory.
//!
//! The state of one run is a plain [`RunState`] that can be advanced in chunks: this is the
//! layout the GPU shader keeps between dispatches, and the CPU reference runs the same code.
//!
//! One source for every CPU path: `T` is `f64` (the reference), `f32` (the shader's twin) or
//! [`crate::num::Lanes`] (one genome per lane, all of one scenario, in lock-step). Branches
//! on values are masks; a lane that diverges is frozen (state, costs, step count) while the
//! others go on, and the run ends when every lane has diverged or finished.

pub mod cost;
pub mod physics;

use crate::instances::disturbance::{Disturbance, FilterState, StepDisturbance};
use crate::instances::Instance;
use crate::model::controller::{mu_scale, nlpid_scaled, LoopParams, GENOME_LEN, MU};
use crate::model::integrator::{
    compensated_add, rk4_increment_from, trapezoid_weight, KahanSum, Rhs,
};
use crate::model::scenario::{Reference, Scenario};
use crate::model::{self, idx, Actuation, Kinematics, MotorLag, Plant, RotorStage, N_STATES};
use crate::num::{each, set_where, Mask, Real};
use crate::sim::cost::divergence_penalty;
use crate::sim::physics::{
    ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, RateSource,
};
use serde::Serialize;

/// Loop indices (eq. 19's order).
pub const LX: usize = 0;
pub const LY: usize = 1;
pub const LZ: usize = 2;
pub const LPHI: usize = 3;
pub const LTHETA: usize = 4;
pub const LPSI: usize = 5;

/// Per-run constants in the working precision.
#[derive(Debug, Clone, Copy)]
pub struct RunSetup<T> {
    pub plant: Plant<T>,
    pub params: [LoopParams<T>; 6],
    pub scenario: Scenario,
    pub dt: T,
    pub steps: u32,
    pub mass: T,
    pub hover_thrust: T,
    pub min_thrust: T,
    /// -1 when the altitude loop tracks -z (height), +1 for the literal z-down reading.
    pub altitude_sign: T,
    pub feedforward: bool,
    pub mixing: OuterMixing,
    pub outer_thrust: OuterThrust,
    pub derivative: Derivative,
    pub rates: RateSource,
    pub update: ControlUpdate,
    pub max_position: T,
    pub max_velocity: T,
    pub max_tilt: T,
    pub max_rate: T,
    /// Step sizes (x, y, altitude, psi) of the step scenario.
    pub step_size: [T; 4],
    /// Added to the scenario's initial state.
    pub initial_offset: [f64; N_STATES],
    /// The instance's gust, turbulence and sensor noise.
    pub disturbance: Disturbance,
    /// sim.dt in f64 (disturbance times are computed in f64 on every CPU path).
    pub dt64: f64,
    /// The controller updates every `stride` steps (ZOH; 1: every step).
    pub stride: u32,
    /// The rotor-limit stage, when `[rotors]` is enabled.
    pub rotors: Option<RotorStage<T>>,
    /// The motor lag, when `rotors.time_constant` > 0.
    pub motor_lag: Option<MotorLag<T>>,
    /// The first sample of the oscillation window.
    pub osc_from: u32,
}

impl<T: Real> RunSetup<T> {
    pub fn new(
        physics: &Physics,
        genome: &[f64; GENOME_LEN],
        instance: impl Into<Instance>,
    ) -> Self {
        Self::for_lanes(physics, &[genome], &instance.into())
    }

    /// The setup with genome i in lane i; lanes beyond `genomes.len()` repeat the last one
    /// (padding whose results are discarded).
    pub fn for_lanes(
        physics: &Physics,
        genomes: &[&[f64; GENOME_LEN]],
        instance: &Instance,
    ) -> Self {
        let scenario = instance.scenario;
        assert!(!genomes.is_empty() && genomes.len() <= T::LANES);
        // The mu as [`LoopParams`] hold them, scaled in f64 before rounding.
        let scale = |p: usize| {
            if MU.contains(&p) {
                mu_scale::<T>()
            } else {
                1.0
            }
        };
        let gene = |l: usize, p: usize| {
            T::from_lanes(|i| genomes[i.min(genomes.len() - 1)][l * 12 + p] * scale(p))
        };
        let r = &physics.reading;
        let v = &physics.vehicle;
        let d = &physics.divergence;
        let flown = instance.vehicle(v);
        let steps = physics.sim.steps_for(scenario);
        let window = (physics.oscillation.window / physics.sim.dt).round() as u32;
        RunSetup {
            plant: Plant::new(&flown, &instance.wind(&physics.wind)),
            params: std::array::from_fn(|l| std::array::from_fn(|p| gene(l, p))),
            scenario,
            dt: T::c(physics.sim.dt),
            steps,
            mass: T::c(v.mass),
            hover_thrust: T::c(v.hover_thrust()),
            min_thrust: T::c(r.min_thrust_fraction * v.hover_thrust()),
            altitude_sign: T::c(r.altitude.factor()),
            feedforward: r.thrust_feedforward,
            mixing: r.outer_mixing,
            outer_thrust: r.outer_thrust,
            derivative: r.derivative,
            rates: r.rates,
            update: r.control_update,
            max_position: T::c(d.max_position),
            max_velocity: T::c(d.max_velocity),
            max_tilt: T::c(d.max_tilt),
            max_rate: T::c(d.max_rate),
            step_size: instance.step.map(T::c),
            initial_offset: instance.initial_offset,
            disturbance: Disturbance::new(instance, physics.sim.dt),
            dt64: physics.sim.dt,
            stride: instance.control_stride(physics.sim.dt),
            rotors: physics
                .rotors
                .enabled
                .then(|| RotorStage::new(&flown, flown.arm_length, &physics.rotors)),
            motor_lag: (physics.rotors.enabled && physics.rotors.time_constant > 0.0)
                .then(|| MotorLag::new(physics.rotors.time_constant, physics.sim.dt)),
            osc_from: steps.saturating_sub(window).max(1),
        }
    }

    /// The reference at time t (the step scenario with this instance's step sizes).
    #[inline(always)]
    pub fn reference(&self, t: T) -> Reference<T> {
        if self.scenario == Scenario::Step {
            Reference {
                value: self.step_size,
                rate: [T::zero(); 4],
            }
        } else {
            self.scenario.reference(t)
        }
    }

    /// The actuation the plant receives: the command, through the rotor limits if any.
    #[inline(always)]
    pub fn actuate(&self, command: &Actuation<T>) -> Actuation<T> {
        match &self.rotors {
            Some(r) => r.limit(command),
            None => *command,
        }
    }

    /// Per loop, the difference between the true and the measured error that sensor
    /// noise makes: e_true = e_measured + this (position, altitude and psi loops measure one
    /// state each; phi and theta compare with set-points formed from measured states).
    #[inline(always)]
    fn noise_in_errors(&self, noise: &[f64; N_STATES]) -> [T; 6] {
        [
            T::c(noise[idx::X]),
            T::c(noise[idx::Y]),
            self.altitude_sign * T::c(noise[idx::Z]),
            T::c(noise[idx::PHI]),
            T::c(noise[idx::THETA]),
            T::c(noise[idx::PSI]),
        ]
    }

    /// The initial plant state of a scenario (tracked outputs at their initial values, at rest).
    pub fn initial_state(&self) -> [T; N_STATES] {
        let p = self.scenario.initial_position();
        let mut s = [T::zero(); N_STATES];
        s[idx::X] = T::c(p[0]);
        s[idx::Y] = T::c(p[1]);
        s[idx::Z] = self.altitude_sign * T::c(p[2]);
        for (si, &o) in s.iter_mut().zip(&self.initial_offset) {
            if o != 0.0 {
                *si += T::c(o);
            }
        }
        s
    }
}

/// Everything that evolves during one run. The GPU keeps the same fields between dispatches
/// (all but the CPU's RK4 stage buffers).
#[derive(Debug, Clone, Copy)]
pub struct RunState<T: Real> {
    pub x: [T; N_STATES],
    /// Kahan carries of `x`: each RK4 increment is added with compensation, so f32 keeps the
    /// small late increments of a settled state.
    pub x_carry: [T; N_STATES],
    /// Trapezoid error integrals (ZOH) or the integral ODE states (every-stage).
    pub e_int: [T; 6],
    /// Kahan carries of `e_int` (in f32 an uncompensated integral of ~0.4 ignores errors
    /// below ~1.5e-5 at dt = 1 ms, which leaves a steady altitude error).
    pub e_int_carry: [T; 6],
    /// The previous sample's errors (for the trapezoid and the error difference).
    pub e_prev: [T; 6],
    pub itae: [KahanSum<T>; 6],
    pub usqr: [KahanSum<T>; 6],
    /// Samples taken so far (sample k is at t = k dt; the run is done after N + 1 samples).
    pub sample: u32,
    /// Lanes that left the divergence bounds (frozen since).
    pub diverged: T::Mask,
    /// The sample count at which each diverged lane stopped.
    pub diverged_at: [u32; MAX_LANES],
    /// The turbulence filter (shared by every lane: one instance per run).
    pub turbulence: FilterState,
    /// The controller's held outputs and attitude set-points (`control_period`).
    pub held_control: [T; 6],
    pub held_setpoint: [T; 2],
    /// The previous sample's controls and the oscillation sums (squared differences).
    pub u_prev: [T; 6],
    pub osc: [T; 6],
    /// The rotors' squared speeds under a motor lag (set to the first command at t = 0).
    pub motor: [T; 4],
    /// Every-stage RK4 buffers (k1, then the three of [`rk4_increment_from`]), kept from step
    /// to step so that no step zeroes kilobytes of them.
    stages: [[T; AUG]; 4],
    /// The every-stage step's start state (the plant, then the error integrals; the cost
    /// entries stay 0, unread), kept for the same reason.
    stage_start: [T; AUG],
}

/// Most lanes a [`RunState`] carries.
pub const MAX_LANES: usize = 32;

/// What the controllers produce at one sample.
#[derive(Debug, Clone, Copy)]
pub struct ControlSample<T> {
    /// e of the six loops (x, y, altitude, phi, theta, psi).
    pub error: [T; 6],
    /// U of the six loops: U_x, U_y (virtual accelerations), f_t (total thrust), tau_x..z.
    pub control: [T; 6],
    /// phi_de, theta_de produced by the outer loop.
    pub attitude_setpoint: [T; 2],
    /// The reference values (x, y, altitude, psi).
    pub reference: [T; 4],
}

impl<T: Real> ControlSample<T> {
    pub fn actuation(&self) -> Actuation<T> {
        Actuation {
            thrust: self.control[LZ],
            torque: [self.control[3], self.control[4], self.control[5]],
        }
    }
}

/// What each loop's law is fed besides its error: `inputs(loop, e, measured_rate)` returns
/// (e', integral of e). A trait (with a blanket impl for closures) so that the simulator's own
/// inputs are inlined methods.
pub trait LawInputs<T> {
    fn inputs(&mut self, l: usize, e: T, measured_rate: T) -> (T, T);
}

impl<T, F: FnMut(usize, T, T) -> (T, T)> LawInputs<T> for F {
    #[inline(always)]
    fn inputs(&mut self, l: usize, e: T, measured_rate: T) -> (T, T) {
        self(l, e, measured_rate)
    }
}

/// Every-stage inputs: e' is the measured rate, the integrals are ODE states.
struct StageInputs<T>([T; 6]);

impl<T: Real> LawInputs<T> for StageInputs<T> {
    #[inline(always)]
    fn inputs(&mut self, l: usize, _: T, measured_rate: T) -> (T, T) {
        (measured_rate, self.0[l])
    }
}

/// ZOH inputs: each loop's integral trapezoid-updated with its new error (compensated),
/// e' the measured rate or the error difference.
struct ZohInputs<'a, T> {
    e_int: &'a mut [T; 6],
    e_int_carry: &'a mut [T; 6],
    e_prev: &'a mut [T; 6],
    first: bool,
    difference: bool,
    half_dt: T,
    inv_dt: T,
}

impl<T: Real> LawInputs<T> for ZohInputs<'_, T> {
    #[inline(always)]
    fn inputs(&mut self, l: usize, e: T, rate: T) -> (T, T) {
        let mut ed = rate;
        if !self.first {
            let inc = self.half_dt * (self.e_prev[l] + e);
            compensated_add(&mut self.e_int[l], &mut self.e_int_carry[l], inc);
        }
        if self.difference {
            ed = if self.first {
                T::zero()
            } else {
                (e - self.e_prev[l]) * self.inv_dt
            };
        }
        self.e_prev[l] = e;
        (ed, self.e_int[l])
    }
}

/// Evaluates the cascade at time t, loop by loop in the order x, y, z, phi, theta, psi
/// (the attitude errors need phi_de, theta_de from the first three). For each loop,
/// `inputs(loop, e, measured_rate)` returns (e', integral of e) to feed the law.
/// `carry` is the Kahan carry of `x` (the true state is x - carry): errors are formed as
/// (r - x) + carry, so a settled axis keeps the low digits of its tiny late error in f32.
#[inline(always)]
pub fn control<T: Real>(
    su: &RunSetup<T>,
    t: T,
    x: &[T; N_STATES],
    carry: &[T; N_STATES],
    inputs: &mut impl LawInputs<T>,
) -> ControlSample<T> {
    control_with(su, t, x, &Kinematics::of(x), carry, inputs)
}

/// [`control`] given the state's [`Kinematics`] (shared with the plant derivative).
#[inline(always)]
pub fn control_with<T: Real>(
    su: &RunSetup<T>,
    t: T,
    x: &[T; N_STATES],
    kin: &Kinematics<T>,
    carry: &[T; N_STATES],
    inputs: &mut impl LawInputs<T>,
) -> ControlSample<T> {
    let trig = &kin.trig;
    let (vel, eul) = match su.rates {
        RateSource::Kinematic => (kin.position_rates, kin.euler_rates),
        RateSource::BodyStates => (
            [x[idx::U], x[idx::V], x[idx::W]],
            [x[idx::P], x[idx::Q], x[idx::R]],
        ),
    };
    let rf = su.reference(t);
    let sgn = su.altitude_sign;
    let mut error = [T::zero(); 6];
    let mut control = [T::zero(); 6];
    // A macro, not a closure: closures are compiled apart from the instruction-set copies
    // that inline this function, and would not be vectorised.
    macro_rules! law {
        ($l:expr, $e:expr, $rate:expr $(,)?) => {{
            let e = $e;
            let (ed, ei) = inputs.inputs($l, e, $rate);
            (e, nlpid_scaled(&su.params[$l], e, ed, ei))
        }};
    }
    // Outer loop (eq. 14.0, 14.1): virtual accelerations.
    (error[LX], control[LX]) = law!(
        LX,
        (rf.value[0] - x[idx::X]) + carry[idx::X],
        rf.rate[0] - vel[0],
    );
    (error[LY], control[LY]) = law!(
        LY,
        (rf.value[1] - x[idx::Y]) + carry[idx::Y],
        rf.rate[1] - vel[1],
    );
    // Altitude (eq. 7) on the measured output sgn * z.
    (error[LZ], control[LZ]) = law!(
        LZ,
        (rf.value[2] - sgn * x[idx::Z]) + sgn * carry[idx::Z],
        rf.rate[2] - sgn * vel[2],
    );
    if su.feedforward {
        control[LZ] += su.hover_thrust;
    }
    // Eq. 15: attitude set-points from U_x, U_y.
    let thrust = match su.outer_thrust {
        OuterThrust::Live => control[LZ].max(su.min_thrust),
        OuterThrust::Hover => su.hover_thrust,
    };
    let g = su.mass / thrust;
    let (s, c) = (trig.spsi, trig.cpsi);
    let (ux, uy) = (control[LX], control[LY]);
    let (phi_de, theta_de) = match su.mixing {
        OuterMixing::ExactInverse => (g * (-s * ux + c * uy), g * (-c * ux - s * uy)),
        OuterMixing::PaperEq15 => (g * (-s * ux + c * uy), g * (-s * ux - c * uy)),
    };
    // Inner loop (eq. 8-10). The set-points' own rates are not differentiated.
    (error[LPHI], control[LPHI]) = law!(LPHI, (phi_de - x[idx::PHI]) + carry[idx::PHI], -eul[0]);
    (error[LTHETA], control[LTHETA]) = law!(
        LTHETA,
        (theta_de - x[idx::THETA]) + carry[idx::THETA],
        -eul[1],
    );
    (error[LPSI], control[LPSI]) = law!(
        LPSI,
        (rf.value[3] - x[idx::PSI]) + carry[idx::PSI],
        rf.rate[3] - eul[2],
    );
    ControlSample {
        error,
        control,
        attitude_setpoint: [phi_de, theta_de],
        reference: rf.value,
    }
}

impl<T: Real> RunState<T> {
    pub fn new(su: &RunSetup<T>) -> Self {
        RunState {
            x: su.initial_state(),
            x_carry: [T::zero(); N_STATES],
            e_int: [T::zero(); 6],
            e_int_carry: [T::zero(); 6],
            e_prev: [T::zero(); 6],
            itae: [KahanSum::zero(); 6],
            usqr: [KahanSum::zero(); 6],
            sample: 0,
            diverged: T::Mask::splat(false),
            diverged_at: [0; MAX_LANES],
            turbulence: FilterState::default(),
            held_control: [T::zero(); 6],
            held_setpoint: [T::zero(); 2],
            u_prev: [T::zero(); 6],
            osc: [T::zero(); 6],
            motor: [T::zero(); 4],
            stages: [[T::zero(); AUG]; 4],
            stage_start: [T::zero(); AUG],
        }
    }

    /// Whether the run has nothing left to do (every lane diverged, or all samples taken).
    pub fn finished(&self, su: &RunSetup<T>) -> bool {
        self.diverged.all() || self.sample > su.steps
    }

    /// Plant steps taken so far by lane i.
    pub fn steps_taken_lane(&self, su: &RunSetup<T>, lane: usize) -> u32 {
        self.samples_taken_lane(lane).min(su.steps)
    }

    /// Samples taken so far by lane i (a diverged lane stopped at its divergence).
    pub fn samples_taken_lane(&self, lane: usize) -> u32 {
        if self.diverged.lane(lane) {
            self.diverged_at[lane]
        } else {
            self.sample
        }
    }

    /// Plant steps taken so far (lane 0).
    pub fn steps_taken(&self, su: &RunSetup<T>) -> u32 {
        self.steps_taken_lane(su, 0)
    }

    /// Takes up to `max_samples` samples (each followed by one plant step, except the last
    /// sample of the run), calling `observe` with each sample. Returns the samples taken.
    #[inline(always)]
    pub fn advance(
        &mut self,
        su: &RunSetup<T>,
        max_samples: u32,
        observe: &mut impl FnMut(T, &[T; N_STATES], &ControlSample<T>),
    ) -> u32 {
        assert!(T::LANES <= MAX_LANES);
        let mut taken = 0;
        while taken < max_samples && !self.finished(su) {
            let k = self.sample;
            let t = T::c(k as f64) * su.dt;
            let last = k == su.steps;
            let active = !self.diverged;
            // One evaluation of the trigonometry per state: the controller and the plant's
            // first RK4 stage share it.
            let kin = Kinematics::of(&self.x);
            let x_old = self.x;
            let carry_old = self.x_carry;
            // The instance's disturbance this step (None in still air without noise: the
            // nominal instance runs exactly the undisturbed arithmetic).
            let dist = self.disturbance_at(su, k);
            let plant = match &dist {
                Some(d) if su.disturbance.varying_force() => su.plant.with_extra_force(d.force),
                _ => su.plant,
            };
            let noise = dist
                .filter(|_| su.disturbance.noise.is_some())
                .map(|d| d.noise);
            // What the controllers measure: the state plus the sensor noise.
            // `match`, not `Option::map`: a closure may be compiled out of the SIMD copies.
            let (xm, kin_m, offsets) = match &noise {
                Some(n) => {
                    let xm: [T; N_STATES] = each!(N_STATES, |i| self.x[i] + T::c(n[i]));
                    (xm, Kinematics::of(&xm), Some(su.noise_in_errors(n)))
                }
                None => (self.x, kin, None),
            };
            let sample = match su.update {
                ControlUpdate::Zoh => {
                    let updates = su.stride == 1 || k.is_multiple_of(su.stride);
                    let (sample, cost_error) = if updates {
                        let sample = self.zoh_sample(su, t, k == 0, &xm, &kin_m);
                        if su.stride > 1 {
                            self.held_control = sample.control;
                            self.held_setpoint = sample.attitude_setpoint;
                        }
                        let e = true_errors(&sample.error, &offsets);
                        (sample, e)
                    } else {
                        // Between updates the costs see the held outputs and the true errors.
                        let sample = held_sample(su, t, &self.x, &self.x_carry, self);
                        (sample, sample.error)
                    };
                    // Cost integrals (trapezoid: end samples weigh one half).
                    let w = trapezoid_weight(k, su.steps, su.dt);
                    for (l, e) in cost_error.iter().enumerate() {
                        self.itae[l].add_where(active, w * t * e.abs());
                        self.usqr[l].add_where(active, w * sample.control[l] * sample.control[l]);
                    }
                    observe(t, &self.x, &sample);
                    if !last {
                        let a = match self.held_actuation(su, &sample.actuation(), k == 0) {
                            Some(a) => a,
                            None => su.actuate(&sample.actuation()),
                        };
                        let dx = rk4_increment_from(
                            &model::derivative_with(&plant, &self.x, &kin, &a),
                            &mut HeldActuation(&plant, a),
                            t,
                            &self.x,
                            su.dt,
                            &mut [[T::zero(); N_STATES]; 3],
                        );
                        for (i, d) in dx.into_iter().enumerate() {
                            compensated_add(&mut self.x[i], &mut self.x_carry[i], d);
                        }
                    }
                    sample
                }
                ControlUpdate::EveryStage => {
                    let mut inputs = StageInputs(self.e_int);
                    let sample = control_with(su, t, &xm, &kin_m, &self.x_carry, &mut inputs);
                    observe(t, &self.x, &sample);
                    if !last {
                        let step = StepInputs {
                            plant,
                            noise,
                            offsets,
                            motor: self.held_actuation(su, &sample.actuation(), k == 0),
                        };
                        self.every_stage_step(su, &step, t, &kin, &sample, active);
                    }
                    sample
                }
            };
            self.accumulate_oscillation(su, k, &sample.control, active);
            self.sample += 1;
            taken += 1;
            if last {
                break;
            }
            // Frozen lanes keep the state they diverged with (nothing to do while all run).
            if !active.all() {
                for i in 0..N_STATES {
                    self.x[i] = T::select(active, self.x[i], x_old[i]);
                    self.x_carry[i] = T::select(active, self.x_carry[i], carry_old[i]);
                }
            }
            let newly = !self.within_bounds(su) & active;
            if newly.any() {
                self.diverged = self.diverged | newly;
                for lane in 0..T::LANES {
                    if newly.lane(lane) {
                        self.diverged_at[lane] = self.sample;
                    }
                }
            }
        }
        taken
    }

    /// The ZOH sample: trapezoid-updates each loop's integral with its new error, then
    /// evaluates the law.
    #[inline(always)]
    fn zoh_sample(
        &mut self,
        su: &RunSetup<T>,
        t: T,
        first: bool,
        x: &[T; N_STATES],
        kin: &Kinematics<T>,
    ) -> ControlSample<T> {
        // The controller's own period (a multiple of dt with `control_period`).
        let h = su.dt * T::c(su.stride as f64);
        let mut inputs = ZohInputs {
            e_int: &mut self.e_int,
            e_int_carry: &mut self.e_int_carry,
            e_prev: &mut self.e_prev,
            first,
            difference: su.derivative == Derivative::ErrorDifference,
            half_dt: T::c(0.5) * h,
            inv_dt: T::one() / h,
        };
        control_with(su, t, x, kin, &self.x_carry, &mut inputs)
    }

    /// Under a motor lag, the actuation the rotors deliver over this step (their mean
    /// squared speeds while lagging toward the clamped command); None without a lag.
    #[inline(always)]
    fn held_actuation(
        &mut self,
        su: &RunSetup<T>,
        command: &Actuation<T>,
        first: bool,
    ) -> Option<Actuation<T>> {
        let (rotors, lag) = (su.rotors.as_ref()?, su.motor_lag.as_ref()?);
        let target = rotors.clamped_squared(command);
        if first {
            self.motor = target;
        }
        Some(rotors.from_squared(&lag.step(&mut self.motor, &target)))
    }

    /// The disturbance of step k, when the instance has any (advances the turbulence).
    #[inline(always)]
    fn disturbance_at(&mut self, su: &RunSetup<T>, k: u32) -> Option<StepDisturbance> {
        let d = &su.disturbance;
        (d.varying_force() || d.noise.is_some())
            .then(|| d.step(&mut self.turbulence, k, k as f64 * su.dt64))
    }

    /// Adds sample k's squared control differences to the oscillation sums inside the window.
    #[inline(always)]
    fn accumulate_oscillation(&mut self, su: &RunSetup<T>, k: u32, u: &[T; 6], active: T::Mask) {
        if k >= su.osc_from {
            for (l, &ul) in u.iter().enumerate() {
                let d = ul - self.u_prev[l];
                let sum = self.osc[l] + d * d;
                set_where(active, &mut self.osc[l], sum);
            }
        }
        self.u_prev = *u;
    }

    /// One RK4 step of the plant augmented with the six error integrals, the controller
    /// evaluated at every stage; the first stage is the sample already taken (`kin`,
    /// `first`). Adds the plant's increment to the integrals' and the cost integrals'
    /// (the same four stages weighted 1, 2, 2, 1: fourth order like the trajectory).
    #[inline(always)]
    fn every_stage_step(
        &mut self,
        su: &RunSetup<T>,
        step: &StepInputs<T>,
        t: T,
        kin: &Kinematics<T>,
        first: &ControlSample<T>,
        active: T::Mask,
    ) {
        // The cost states are quadratures (`ClosedLoop::READS`): only their increments are
        // formed, so the start state holds just the plant and the error integrals.
        let aug = &mut self.stage_start;
        aug[..N_STATES].copy_from_slice(&self.x);
        aug[N_STATES..N_STATES + 6].copy_from_slice(&self.e_int);
        let [k1, bufs @ ..] = &mut self.stages;
        stage_slope(su, step, t, &self.x, kin, first, k1);
        let mut rhs = ClosedLoop {
            su,
            step,
            carry: self.x_carry,
            last_error: [T::zero(); 6],
        };
        let d = rk4_increment_from(k1, &mut rhs, t, aug, su.dt, bufs);
        for (i, &di) in d[..N_STATES].iter().enumerate() {
            compensated_add(&mut self.x[i], &mut self.x_carry[i], di);
        }
        for l in 0..6 {
            compensated_add(
                &mut self.e_int[l],
                &mut self.e_int_carry[l],
                d[N_STATES + l],
            );
            let itae = itae_across_a_crossing(
                t,
                su.dt,
                true_errors(&first.error, &step.offsets)[l],
                rhs.last_error[l],
                d[N_STATES + 6 + l],
            );
            self.itae[l].add_where(active, itae);
            self.usqr[l].add_where(active, d[N_STATES + 12 + l]);
        }
    }

    /// Lanes that are finite and within the divergence bounds.
    #[inline(always)]
    pub fn within_bounds(&self, su: &RunSetup<T>) -> T::Mask {
        let x = &self.x;
        let mut ok = T::Mask::splat(true);
        for v in x {
            ok = ok & v.finite();
        }
        for i in 0..3 {
            ok = ok & x[i].abs().le(su.max_position);
            ok = ok & x[idx::U + i].abs().le(su.max_velocity);
            ok = ok & x[idx::P + i].abs().le(su.max_rate);
        }
        ok & x[idx::PHI].abs().le(su.max_tilt) & x[idx::THETA].abs().le(su.max_tilt)
    }
}

/// The every-stage augmented state: the plant, the six error integrals, then the six ITAE
/// and six USQR integrals (their increments over a step).
const AUG: usize = N_STATES + 18;

/// What an every-stage step holds over its four stages: the plant with the step's
/// disturbance force, the sensor noise and what it does to the errors.
struct StepInputs<T> {
    plant: Plant<T>,
    noise: Option<[f64; N_STATES]>,
    offsets: Option<[T; 6]>,
    /// Under a motor lag, the rotors' actuation held over the step's stages.
    motor: Option<Actuation<T>>,
}

/// The true errors from the measured ones (unchanged without noise).
#[inline(always)]
fn true_errors<T: Real>(measured: &[T; 6], offsets: &Option<[T; 6]>) -> [T; 6] {
    match offsets {
        Some(o) => each!(6, |l| measured[l] + o[l]),
        None => *measured,
    }
}

/// The sample between two controller updates: the held outputs, and the true errors
/// against the held attitude set-points.
#[inline(always)]
fn held_sample<T: Real>(
    su: &RunSetup<T>,
    t: T,
    x: &[T; N_STATES],
    carry: &[T; N_STATES],
    st: &RunState<T>,
) -> ControlSample<T> {
    let rf = su.reference(t);
    let sgn = su.altitude_sign;
    let [phi_de, theta_de] = st.held_setpoint;
    ControlSample {
        error: [
            (rf.value[0] - x[idx::X]) + carry[idx::X],
            (rf.value[1] - x[idx::Y]) + carry[idx::Y],
            (rf.value[2] - sgn * x[idx::Z]) + sgn * carry[idx::Z],
            (phi_de - x[idx::PHI]) + carry[idx::PHI],
            (theta_de - x[idx::THETA]) + carry[idx::THETA],
            (rf.value[3] - x[idx::PSI]) + carry[idx::PSI],
        ],
        control: st.held_control,
        attitude_setpoint: st.held_setpoint,
        reference: rf.value,
    }
}

/// The augmented slope, into `out`, at a stage whose controller output `cs` is known (`kin`:
/// the true state's kinematics, for the plant).
#[inline(always)]
fn stage_slope<T: Real>(
    su: &RunSetup<T>,
    step: &StepInputs<T>,
    ts: T,
    xs: &[T; N_STATES],
    kin: &Kinematics<T>,
    cs: &ControlSample<T>,
    out: &mut [T; AUG],
) {
    let a = match step.motor {
        Some(a) => a,
        None => su.actuate(&cs.actuation()),
    };
    let dx = model::derivative_with(&step.plant, xs, kin, &a);
    let e = true_errors(&cs.error, &step.offsets);
    out[..N_STATES].copy_from_slice(&dx);
    for l in 0..6 {
        out[N_STATES + l] = cs.error[l];
        out[N_STATES + 6 + l] = ts * e[l].abs();
        out[N_STATES + 12 + l] = cs.control[l] * cs.control[l];
    }
}

/// The plant under an actuation held over the step (ZOH).
struct HeldActuation<'a, T>(&'a Plant<T>, Actuation<T>);

impl<T: Real> Rhs<T, N_STATES> for HeldActuation<'_, T> {
    #[inline(always)]
    fn slope(&mut self, _: T, s: &[T; N_STATES], out: &mut [T; N_STATES]) {
        *out = model::derivative(self.0, s, &self.1);
    }
}

/// The ITAE increment over a step [t, t + dt] whose error goes from `a` to `b`: the RK4
/// (Simpson) increment `rk4`, unless e changes sign inside the step. There |e| has a kink that
/// Simpson's rule integrates to O(dt^2) only (the LPID's ITAE_x at 1 ms was 1.4e-5 off its
/// 0.1 ms value); instead, t |e| is integrated exactly for e linear between the ends (two
/// triangles meeting at the crossing), O(dt^3) for the one step.
#[inline(always)]
fn itae_across_a_crossing<T: Real>(t: T, dt: T, a: T, b: T, rk4: T) -> T {
    let crossing = a.lt(T::zero()) ^ b.lt(T::zero());
    if !crossing.any() {
        return rk4;
    }
    let (aa, ab) = (a.abs(), b.abs());
    // Crossing at t + s0; the other lanes may divide by zero, and are not selected.
    let s0 = dt * aa / (aa + ab);
    let rest = dt - s0;
    let half = T::c(0.5);
    let sixth = T::c(1.0 / 6.0);
    let third = T::c(1.0 / 3.0);
    let before = aa * (t * s0 * half + s0 * s0 * sixth);
    let after = ab * ((t + s0) * rest * half + rest * rest * third);
    T::select(crossing, before + after, rk4)
}

/// The plant with the controller evaluated at every stage (errors against the step's
/// Kahan carry, e' the measured rate). Keeps the last stage's errors (the step's end).
struct ClosedLoop<'a, T> {
    su: &'a RunSetup<T>,
    step: &'a StepInputs<T>,
    carry: [T; N_STATES],
    last_error: [T; 6],
}

impl<T: Real> Rhs<T, AUG> for ClosedLoop<'_, T> {
    /// The plant and the error integrals; the cost integrals are quadratures.
    const READS: usize = N_STATES + 6;
    #[inline(always)]
    fn slope(&mut self, ts: T, s: &[T; AUG], out: &mut [T; AUG]) {
        let xs: &[T; N_STATES] = s[..N_STATES].try_into().unwrap();
        let ints: [T; 6] = s[N_STATES..N_STATES + 6].try_into().unwrap();
        let kin = Kinematics::of(xs);
        let mut inputs = StageInputs(ints);
        let cs = match &self.step.noise {
            None => control_with(self.su, ts, xs, &kin, &self.carry, &mut inputs),
            Some(n) => {
                let xm: [T; N_STATES] = each!(N_STATES, |i| xs[i] + T::c(n[i]));
                let km = Kinematics::of(&xm);
                control_with(self.su, ts, &xm, &km, &self.carry, &mut inputs)
            }
        };
        self.last_error = true_errors(&cs.error, &self.step.offsets);
        stage_slope(self.su, self.step, ts, xs, &kin, &cs, out);
    }
}

/// The oscillation measure of each loop from its sum of squared control differences:
/// sqrt(sum / n) / dt over the n samples from `osc_from` to the `samples` taken (every
/// backend scores its sums with this).
pub fn oscillation_measure(sums: [f64; 6], samples: u32, osc_from: u32, dt: f64) -> [f64; 6] {
    let window = samples.saturating_sub(osc_from).max(1) as f64;
    sums.map(|s| (s / window).sqrt() / dt)
}

/// The result of one run, in f64 whatever precision it ran in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunCosts {
    pub itae: [f64; 6],
    pub usqr: [f64; 6],
    /// Eq. 19's OPI, or the divergence penalty.
    pub opi: f64,
    pub diverged: bool,
    /// Plant steps actually taken.
    pub steps: u32,
    /// The oscillation measure of each loop's control (see [`crate::sim::cost::Oscillation`]).
    pub oscillation: [f64; 6],
}

impl RunCosts {
    /// Scores accumulated integrals: OPI of eq. 19, or the penalty if the run diverged.
    pub fn score(
        physics: &Physics,
        itae: [f64; 6],
        usqr: [f64; 6],
        oscillation: [f64; 6],
        diverged: bool,
        steps: u32,
        total: u32,
    ) -> Self {
        let finite = itae.iter().chain(usqr.iter()).all(|v| v.is_finite());
        let diverged = diverged || !finite;
        let opi = if diverged {
            divergence_penalty(
                physics.divergence.penalty,
                steps as f64 / total.max(1) as f64,
            )
        } else {
            physics.cost.opi(&itae, &usqr)
        };
        RunCosts {
            itae,
            usqr,
            opi,
            diverged,
            steps,
            oscillation,
        }
    }
}

/// Runs one (genome, instance) to the end in precision T, calling `observe` at each sample.
pub fn run_with<T: Real>(
    physics: &Physics,
    genome: &[f64; GENOME_LEN],
    instance: impl Into<Instance>,
    observe: &mut impl FnMut(T, &[T; N_STATES], &ControlSample<T>),
) -> RunCosts {
    let su = RunSetup::<T>::new(physics, genome, instance);
    let mut st = RunState::new(&su);
    st.advance(&su, u32::MAX, observe);
    st.costs(physics, &su)
}

/// Runs one (genome, instance) to the end in precision T.
pub fn run<T: Real>(
    physics: &Physics,
    genome: &[f64; GENOME_LEN],
    instance: impl Into<Instance>,
) -> RunCosts {
    run_with::<T>(physics, genome, instance, &mut |_, _, _| {})
}

impl<T: Real> RunState<T> {
    /// The scored result of lane i's run so far.
    pub fn lane_costs(&self, physics: &Physics, su: &RunSetup<T>, lane: usize) -> RunCosts {
        RunCosts::score(
            physics,
            self.itae.map(|k| k.lane_value(lane)),
            self.usqr.map(|k| k.lane_value(lane)),
            oscillation_measure(
                self.osc.map(|s| s.lane(lane)),
                self.samples_taken_lane(lane),
                su.osc_from,
                su.dt64,
            ),
            self.diverged.lane(lane),
            self.steps_taken_lane(su, lane),
            su.steps,
        )
    }

    /// The scored result of the run so far (lane 0).
    pub fn costs(&self, physics: &Physics, su: &RunSetup<T>) -> RunCosts {
        self.lane_costs(physics, su, 0)
    }
}
