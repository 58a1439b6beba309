//! The control cascade of one sample: the outer loop (eq. 13-14), the attitude set-points of
//! eq. 15 (the mixing), the altitude loop (eq. 7) and the inner loop (eq. 8-10).

use super::setup::RunSetup;
use crate::model::controller::nlpid_scaled;
use crate::model::{idx, Actuation, Kinematics, N_STATES};
use crate::num::Real;
use crate::sim::physics::{OuterMixing, OuterThrust, RateSource};

/// Loop indices (eq. 19's order).
pub const LX: usize = 0;
pub const LY: usize = 1;
pub const LZ: usize = 2;
pub const LPHI: usize = 3;
pub const LTHETA: usize = 4;
pub const LPSI: usize = 5;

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
    /// The output loop l applies given its law's output `u` (a delay's held sample; `u`
    /// itself without one).
    #[inline(always)]
    fn output(&mut self, _l: usize, u: T) -> T {
        u
    }
}

impl<T, F: FnMut(usize, T, T) -> (T, T)> LawInputs<T> for F {
    #[inline(always)]
    fn inputs(&mut self, l: usize, e: T, measured_rate: T) -> (T, T) {
        self(l, e, measured_rate)
    }
}

/// The errors of the loops that follow a reference (x, y, altitude on the measured output
/// sgn * z, psi): (r - x) + carry, as [`control`] forms them.
#[inline(always)]
pub fn tracking_errors<T: Real>(
    su: &RunSetup<T>,
    reference: &[T; 4],
    x: &[T; N_STATES],
    carry: &[T; N_STATES],
) -> [T; 4] {
    let sgn = su.altitude_sign;
    [
        (reference[0] - x[idx::X]) + carry[idx::X],
        (reference[1] - x[idx::Y]) + carry[idx::Y],
        (reference[2] - sgn * x[idx::Z]) + sgn * carry[idx::Z],
        (reference[3] - x[idx::PSI]) + carry[idx::PSI],
    ]
}

/// Evaluates the cascade at time t, loop by loop in the order x, y, z, phi, theta, psi
/// (the attitude errors need phi_de, theta_de from the first three). For each loop,
/// `inputs(loop, e, measured_rate)` returns (e', integral of e) to feed the law.
/// `carry` is the Kahan carry of `x` (the true state is x - carry): errors are formed as
/// (r - x) + carry, so a settled axis keeps the low digits of its tiny late error in f32.
/// Each law's output passes `inputs.output` (a delay) and is multiplied by the instance's
/// `loop_gain` before it is used (U_x, U_y before the mixing, the altitude law before the
/// hover feed-forward).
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
    let tracking = tracking_errors(su, &rf.value, x, carry);
    let mut error = [T::zero(); 6];
    let mut control = [T::zero(); 6];
    // A macro, not a closure: closures are compiled apart from the instruction-set copies
    // that inline this function, and would not be vectorised.
    macro_rules! law {
        ($l:expr, $e:expr, $rate:expr $(,)?) => {{
            let e = $e;
            let (ed, ei) = inputs.inputs($l, e, $rate);
            let u = inputs.output($l, nlpid_scaled(&su.params[$l], e, ed, ei));
            (e, su.loop_gain[$l] * u)
        }};
    }
    // Outer loop (eq. 14.0, 14.1): virtual accelerations.
    (error[LX], control[LX]) = law!(LX, tracking[0], rf.rate[0] - vel[0]);
    (error[LY], control[LY]) = law!(LY, tracking[1], rf.rate[1] - vel[1]);
    // Altitude (eq. 7) on the measured output sgn * z.
    (error[LZ], control[LZ]) = law!(LZ, tracking[2], rf.rate[2] - sgn * vel[2]);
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
    (error[LPSI], control[LPSI]) = law!(LPSI, tracking[3], rf.rate[3] - eul[2]);
    ControlSample {
        error,
        control,
        attitude_setpoint: [phi_de, theta_de],
        reference: rf.value,
    }
}
