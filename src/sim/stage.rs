//! The controller at every RK4 stage (`every-stage`): the plant augmented with the six error
//! integrals and the cost integrals, integrated by the same four stages.

use super::cascade::{control_with, ControlSample, LawInputs};
use super::setup::RunSetup;
use super::step::{true_errors, RunState};
use crate::model::integrator::{compensated_add, rk4_increment_from, Rhs};
use crate::model::{self, Actuation, Kinematics, Plant, N_STATES};
use crate::num::{each, Real};

/// Every-stage inputs: e' is the measured rate, the integrals are ODE states.
pub(super) struct StageInputs<T>(pub(super) [T; 6]);

impl<T: Real> LawInputs<T> for StageInputs<T> {
    #[inline(always)]
    fn inputs(&mut self, l: usize, _: T, measured_rate: T) -> (T, T) {
        (measured_rate, self.0[l])
    }
}

impl<T: Real> RunState<T> {
    /// One RK4 step of the plant augmented with the six error integrals, the controller
    /// evaluated at every stage; the first stage is the sample already taken (`kin`,
    /// `first`). Adds the plant's increment to the integrals' and the cost integrals'
    /// (the same four stages weighted 1, 2, 2, 1: fourth order like the trajectory).
    #[inline(always)]
    pub(super) fn every_stage_step(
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
            self.accumulate_stage(
                su,
                l,
                t,
                (
                    true_errors(&first.error, &step.offsets)[l],
                    rhs.last_error[l],
                ),
                (d[N_STATES + 6 + l], d[N_STATES + 12 + l]),
                active,
            );
        }
    }
}

/// The every-stage augmented state: the plant, the six error integrals, then the six ITAE
/// and six USQR integrals (their increments over a step).
pub(super) const AUG: usize = N_STATES + 18;

/// What an every-stage step holds over its four stages: the plant with the step's
/// disturbance force, the sensor noise and what it does to the errors.
pub(super) struct StepInputs<T> {
    pub(super) plant: Plant<T>,
    pub(super) noise: Option<[f64; N_STATES]>,
    pub(super) offsets: Option<[T; 6]>,
    /// Under a motor lag, the rotors' actuation held over the step's stages.
    pub(super) motor: Option<Actuation<T>>,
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
