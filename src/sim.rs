//! The closed loop: quadrotor (eq. 3) + inner loop (eq. 7-10) + outer loop (eq. 13-15),
//! integrated by RK4, with the ITAE/USQR integrals of Table 3 accumulated along the way.
//!
//! Quadrature: every integral (the controllers' error integrals and the cost integrals) is
//! the composite trapezoid rule over the step samples t_k = k dt, k = 0..=N. With the
//! zero-order-hold controller the samples are taken once per step, before the plant moves.
//!
//! The state of one run is a plain [`RunState`] that can be advanced in chunks: this is the
//! layout the GPU shader keeps between dispatches, and the CPU reference runs the same code.

use crate::config::{ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, RateSource};
use crate::controller::{nlpid, LoopParams, GENOME_LEN};
use crate::cost::divergence_penalty;
use crate::integrator::{compensated_add, rk4_increment, trapezoid_weight, KahanSum};
use crate::model::{self, idx, Actuation, Plant, Trig, N_STATES};
use crate::real::Real;
use crate::scenario::Scenario;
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
}

impl<T: Real> RunSetup<T> {
    pub fn new(physics: &Physics, genome: &[f64; GENOME_LEN], scenario: Scenario) -> Self {
        let r = &physics.reading;
        let v = &physics.vehicle;
        let d = &physics.divergence;
        RunSetup {
            plant: Plant::new(v, &physics.wind),
            params: std::array::from_fn(|l| std::array::from_fn(|p| T::c(genome[l * 12 + p]))),
            scenario,
            dt: T::c(physics.sim.dt),
            steps: physics.sim.steps_for(scenario),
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
        }
    }

    /// The initial plant state of a scenario (tracked outputs at their initial values, at rest).
    pub fn initial_state(&self) -> [T; N_STATES] {
        let p = self.scenario.initial_position();
        let mut s = [T::zero(); N_STATES];
        s[idx::X] = T::c(p[0]);
        s[idx::Y] = T::c(p[1]);
        s[idx::Z] = self.altitude_sign * T::c(p[2]);
        s
    }
}

/// Everything that evolves during one run. The GPU keeps the same fields between dispatches.
#[derive(Debug, Clone, Copy)]
pub struct RunState<T> {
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
    pub diverged: bool,
}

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
    inputs: &mut impl FnMut(usize, T, T) -> (T, T),
) -> ControlSample<T> {
    let trig = Trig::of(x[idx::PHI], x[idx::THETA], x[idx::PSI]);
    let (vel, eul) = match su.rates {
        RateSource::Kinematic => (
            model::position_rates(x, &trig),
            model::euler_rates(x, &trig),
        ),
        RateSource::BodyStates => (
            [x[idx::U], x[idx::V], x[idx::W]],
            [x[idx::P], x[idx::Q], x[idx::R]],
        ),
    };
    let rf = su.scenario.reference(t);
    let sgn = su.altitude_sign;
    let mut error = [T::zero(); 6];
    let mut control = [T::zero(); 6];
    let mut law = |l: usize, e: T, measured_rate: T| -> (T, T) {
        let (ed, ei) = inputs(l, e, measured_rate);
        (e, nlpid(&su.params[l], e, ed, ei))
    };
    // Outer loop (eq. 14.0, 14.1): virtual accelerations.
    (error[LX], control[LX]) = law(
        LX,
        (rf.value[0] - x[idx::X]) + carry[idx::X],
        rf.rate[0] - vel[0],
    );
    (error[LY], control[LY]) = law(
        LY,
        (rf.value[1] - x[idx::Y]) + carry[idx::Y],
        rf.rate[1] - vel[1],
    );
    // Altitude (eq. 7) on the measured output sgn * z.
    (error[LZ], control[LZ]) = law(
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
    (error[LPHI], control[LPHI]) = law(LPHI, (phi_de - x[idx::PHI]) + carry[idx::PHI], -eul[0]);
    (error[LTHETA], control[LTHETA]) = law(
        LTHETA,
        (theta_de - x[idx::THETA]) + carry[idx::THETA],
        -eul[1],
    );
    (error[LPSI], control[LPSI]) = law(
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
            diverged: false,
        }
    }

    /// Whether the run has nothing left to do.
    pub fn finished(&self, su: &RunSetup<T>) -> bool {
        self.diverged || self.sample > su.steps
    }

    /// Plant steps taken so far.
    pub fn steps_taken(&self, su: &RunSetup<T>) -> u32 {
        self.sample.min(su.steps)
    }

    /// Takes up to `max_samples` samples (each followed by one plant step, except the last
    /// sample of the run), calling `observe` with each sample. Returns the samples taken.
    pub fn advance(
        &mut self,
        su: &RunSetup<T>,
        max_samples: u32,
        observe: &mut impl FnMut(T, &[T; N_STATES], &ControlSample<T>),
    ) -> u32 {
        let mut taken = 0;
        while taken < max_samples && !self.finished(su) {
            let k = self.sample;
            let t = T::c(k as f64) * su.dt;
            let first = k == 0;
            let sample = match su.update {
                ControlUpdate::Zoh => self.zoh_sample(su, t, first),
                ControlUpdate::EveryStage => {
                    control(su, t, &self.x, &self.x_carry, &mut |l, _, rate| {
                        (rate, self.e_int[l])
                    })
                }
            };
            // Cost integrals (trapezoid: end samples weigh one half).
            let last = k == su.steps;
            let w = trapezoid_weight(k, su.steps, su.dt);
            for l in 0..6 {
                self.itae[l].add(w * t * sample.error[l].abs());
                self.usqr[l].add(w * sample.control[l] * sample.control[l]);
            }
            observe(t, &self.x, &sample);
            self.sample += 1;
            taken += 1;
            if last {
                break;
            }
            let dx = match su.update {
                ControlUpdate::Zoh => {
                    let a = sample.actuation();
                    rk4_increment(
                        &mut |_, s| model::derivative(&su.plant, s, &a),
                        t,
                        &self.x,
                        su.dt,
                    )
                }
                ControlUpdate::EveryStage => self.every_stage_step(su, t),
            };
            for (i, d) in dx.into_iter().enumerate() {
                compensated_add(&mut self.x[i], &mut self.x_carry[i], d);
            }
            if !self.within_bounds(su) {
                self.diverged = true;
            }
        }
        taken
    }

    /// The ZOH sample: trapezoid-updates each loop's integral with its new error, then
    /// evaluates the law.
    fn zoh_sample(&mut self, su: &RunSetup<T>, t: T, first: bool) -> ControlSample<T> {
        let half_dt = T::c(0.5) * su.dt;
        let inv_dt = T::one() / su.dt;
        let difference = su.derivative == Derivative::ErrorDifference;
        let e_int = &mut self.e_int;
        let e_int_carry = &mut self.e_int_carry;
        let e_prev = &mut self.e_prev;
        control(su, t, &self.x, &self.x_carry, &mut |l, e, rate| {
            let mut ed = rate;
            if !first {
                compensated_add(
                    &mut e_int[l],
                    &mut e_int_carry[l],
                    half_dt * (e_prev[l] + e),
                );
            }
            if difference {
                ed = if first {
                    T::zero()
                } else {
                    (e - e_prev[l]) * inv_dt
                };
            }
            e_prev[l] = e;
            (ed, e_int[l])
        })
    }

    /// One RK4 step of the plant augmented with the six error integrals, the controller
    /// evaluated at every stage. Adds the integrals' increments; returns the plant's.
    fn every_stage_step(&mut self, su: &RunSetup<T>, t: T) -> [T; N_STATES] {
        let carry = self.x_carry;
        let mut aug = [T::zero(); N_STATES + 6];
        aug[..N_STATES].copy_from_slice(&self.x);
        aug[N_STATES..].copy_from_slice(&self.e_int);
        let d = rk4_increment(
            &mut |ts, s: &[T; N_STATES + 6]| {
                let xs: [T; N_STATES] = s[..N_STATES].try_into().unwrap();
                let ints: [T; 6] = s[N_STATES..].try_into().unwrap();
                let cs = control(su, ts, &xs, &carry, &mut |l, _, rate| (rate, ints[l]));
                let dx = model::derivative(&su.plant, &xs, &cs.actuation());
                let mut out = [T::zero(); N_STATES + 6];
                out[..N_STATES].copy_from_slice(&dx);
                out[N_STATES..].copy_from_slice(&cs.error);
                out
            },
            t,
            &aug,
            su.dt,
        );
        for l in 0..6 {
            compensated_add(
                &mut self.e_int[l],
                &mut self.e_int_carry[l],
                d[N_STATES + l],
            );
        }
        d[..N_STATES].try_into().unwrap()
    }

    /// Finite and within the divergence bounds.
    pub fn within_bounds(&self, su: &RunSetup<T>) -> bool {
        let x = &self.x;
        if x.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let within =
            |range: std::ops::Range<usize>, bound: T| x[range].iter().all(|v| v.abs() <= bound);
        within(0..3, su.max_position)
            && x[idx::PHI].abs() <= su.max_tilt
            && x[idx::THETA].abs() <= su.max_tilt
            && within(6..9, su.max_velocity)
            && within(9..12, su.max_rate)
    }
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
}

impl RunCosts {
    /// Scores accumulated integrals: OPI of eq. 19, or the penalty if the run diverged.
    pub fn score(
        physics: &Physics,
        itae: [f64; 6],
        usqr: [f64; 6],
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
        }
    }
}

/// Runs one (genome, scenario) to the end in precision T, calling `observe` at each sample.
pub fn run_with<T: Real>(
    physics: &Physics,
    genome: &[f64; GENOME_LEN],
    scenario: Scenario,
    observe: &mut impl FnMut(T, &[T; N_STATES], &ControlSample<T>),
) -> RunCosts {
    let su = RunSetup::<T>::new(physics, genome, scenario);
    let mut st = RunState::new(&su);
    st.advance(&su, u32::MAX, observe);
    st.costs(physics, &su)
}

/// Runs one (genome, scenario) to the end in precision T.
pub fn run<T: Real>(physics: &Physics, genome: &[f64; GENOME_LEN], scenario: Scenario) -> RunCosts {
    run_with::<T>(physics, genome, scenario, &mut |_, _, _| {})
}

impl<T: Real> RunState<T> {
    /// The scored result of the run so far.
    pub fn costs(&self, physics: &Physics, su: &RunSetup<T>) -> RunCosts {
        RunCosts::score(
            physics,
            self.itae.map(|k| k.value()),
            self.usqr.map(|k| k.value()),
            self.diverged,
            self.steps_taken(su),
            su.steps,
        )
    }
}
