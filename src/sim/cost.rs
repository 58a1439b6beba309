//! The objective of eq. 19 and the time-domain metrics of Tables 6-7; a run's cost integrals
//! (ITAE, USQR and the oscillation sums), accumulated sample by sample, and their scores.

use super::physics::Physics;
use super::response::{response_of_series, Response, ResponseDefinition};
use super::setup::RunSetup;
use super::step::RunState;
use crate::field::FieldError;
use crate::model::integrator::trapezoid_weight;
use crate::model::scenario::Scenario;
use crate::num::{set_where, Mask, Real};
use serde::{Deserialize, Serialize};

/// The six axes costs are kept for, in loop order.
pub const AXES: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];

/// Weights and normalisers of one axis in eq. 19:
/// opi_i = w1 ITAE_i / N1 + w2 USQR_i / N2, OPI = sum_i w_hat_i opi_i.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisWeights {
    /// w_1i, the ITAE weight.
    pub itae_weight: f64,
    /// w_2i, the USQR weight.
    pub usqr_weight: f64,
    /// w_hat_i, the axis' weight in the OPI.
    pub axis_weight: f64,
    /// N_1i.
    pub itae_norm: f64,
    /// N_2i.
    pub usqr_norm: f64,
}

/// Eq. 19's weights for the six axes; the paper's by default (phi and theta carry weight 0:
/// "taking just x, y, z and psi in the optimization").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostWeights {
    pub x: AxisWeights,
    pub y: AxisWeights,
    pub z: AxisWeights,
    pub phi: AxisWeights,
    pub theta: AxisWeights,
    pub psi: AxisWeights,
}

impl Default for CostWeights {
    fn default() -> Self {
        let axis = |axis_weight: f64, usqr_norm: f64| AxisWeights {
            itae_weight: 0.6,
            usqr_weight: 0.4,
            axis_weight,
            itae_norm: 1.0,
            usqr_norm,
        };
        CostWeights {
            x: axis(0.25, 1.0),
            y: axis(0.25, 1.0),
            z: axis(0.25, 4500.0),
            phi: axis(0.0, 1.0),
            theta: axis(0.0, 1.0),
            psi: axis(0.25, 1.0),
        }
    }
}

impl CostWeights {
    pub fn as_array(&self) -> [AxisWeights; 6] {
        [self.x, self.y, self.z, self.phi, self.theta, self.psi]
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        for (name, a) in AXES.iter().zip(self.as_array()) {
            for (f, v, pos) in [
                ("itae_weight", a.itae_weight, false),
                ("usqr_weight", a.usqr_weight, false),
                ("axis_weight", a.axis_weight, false),
                ("itae_norm", a.itae_norm, true),
                ("usqr_norm", a.usqr_norm, true),
            ] {
                let ok = v.is_finite() && if pos { v > 0.0 } else { v >= 0.0 };
                if !ok {
                    let range = if pos { "(0, inf)" } else { "[0, inf)" };
                    return Err(FieldError(format!(
                        "cost.{name}.{f} = {v} is outside the allowed range {range}, finite"
                    )));
                }
            }
        }
        Ok(())
    }

    /// opi_i of each axis.
    pub fn axis_opi(&self, itae: &[f64; 6], usqr: &[f64; 6]) -> [f64; 6] {
        let w = self.as_array();
        std::array::from_fn(|i| {
            w[i].itae_weight * itae[i] / w[i].itae_norm
                + w[i].usqr_weight * usqr[i] / w[i].usqr_norm
        })
    }

    /// OPI of eq. 19.
    pub fn opi(&self, itae: &[f64; 6], usqr: &[f64; 6]) -> f64 {
        let w = self.as_array();
        self.axis_opi(itae, usqr)
            .iter()
            .zip(w)
            .map(|(o, a)| a.axis_weight * o)
            .sum()
    }
}

/// The oscillation measure shared by `simulate`, `report` and the tuner: for each loop, the
/// RMS rate of change of its control signal over the last `window` seconds of a run,
/// sqrt(mean(((U_k - U_{k-1}) / dt)^2)) over the samples in the window. A settled loop's
/// tends to 0; a loop chattering with amplitude A at frequency f has about 2 pi f A / sqrt(2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Oscillation {
    /// Length of the final part of the run measured, s.
    pub window: f64,
    /// Per loop (U_x, U_y in m/s^3, f_t in N/s, tau_x..z in N m/s): a loop whose measure is
    /// above its tolerance is flagged as not settling. The defaults sit far above the paper's
    /// gains (below 0.003 over 10-15 s of the step, 0 over 45-50 s) and far below the
    /// chatter of gains tuned on eq. 19 alone (tau_x or tau_y at 4 to 10 N m/s).
    pub tolerance: [f64; 6],
}

impl Default for Oscillation {
    fn default() -> Self {
        Oscillation {
            window: 5.0,
            tolerance: [0.2, 0.2, 0.2, 0.05, 0.05, 0.05],
        }
    }
}

impl Oscillation {
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.window.is_finite() && self.window > 0.0) {
            return Err(FieldError(format!(
                "oscillation.window = {} is outside the allowed range (0, inf) s",
                self.window
            )));
        }
        for (i, &t) in self.tolerance.iter().enumerate() {
            if !(t.is_finite() && t > 0.0) {
                return Err(FieldError(format!(
                    "oscillation.tolerance[{i}] = {t} is outside the allowed range (0, inf)"
                )));
            }
        }
        Ok(())
    }

    /// The flyable tuning's penalty: sum over the loops of how far each measure is above its
    /// tolerance, in tolerances (0 when every loop settles).
    pub fn excess(&self, measure: &[f64; 6]) -> f64 {
        (0..6)
            .map(|l| {
                let r = measure[l] / self.tolerance[l] - 1.0;
                // NaN (a diverged run) counts as far above: the run is penalised anyway.
                if r.is_nan() {
                    f64::INFINITY
                } else {
                    r.max(0.0)
                }
            })
            .sum()
    }

    /// The loops whose measure is above its tolerance.
    pub fn unsettled(&self, measure: &[f64; 6]) -> Vec<usize> {
        (0..6)
            .filter(|&l| measure[l].is_nan() || measure[l] > self.tolerance[l])
            .collect()
    }
}

/// The OPI a diverged run is given: finite, above any converging run, worse the earlier it
/// diverged (`fraction_done` in [0, 1]).
pub fn divergence_penalty(penalty: f64, fraction_done: f64) -> f64 {
    penalty * (2.0 - fraction_done.clamp(0.0, 1.0))
}

/// Rise time (10-90 %), 2 % settling time and overshoot of a step response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// 10 %-to-90 % rise time, s (None if the response never reaches 90 %).
    pub rise_s: Option<f64>,
    /// Time after which the output stays within 2 % of the step size, s (None if never).
    pub settle_s: Option<f64>,
    /// Peak beyond the final value as a percentage of the step size (0 if none).
    pub overshoot_pct: f64,
}

/// Step metrics of samples `y` at times `t` for a step from `y[0]` to `target`, by the
/// default [`ResponseDefinition`] (10-90 % rise, 2 % band): the accumulator of
/// [`crate::sim::response`] fed the series.
pub fn step_metrics(t: &[f64], y: &[f64], target: f64) -> StepMetrics {
    let step =
        response_of_series(&ResponseDefinition::default(), t, y, target).and_then(|r| r.step);
    StepMetrics {
        rise_s: step.and_then(|s| s.rise_s),
        settle_s: step.and_then(|s| s.settling_s),
        overshoot_pct: step.map_or(0.0, |s| s.overshoot_pct),
    }
}

/// The oscillation measure of each loop from its sum of squared control differences:
/// sqrt(sum / n) / dt over the n samples from `osc_from` to the `samples` taken (every
/// backend scores its sums with this).
pub(crate) fn oscillation_measure(
    sums: [f64; 6],
    samples: u32,
    osc_from: u32,
    dt: f64,
) -> [f64; 6] {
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
    /// The step-response characteristics ([`crate::sim::response`]), from every evaluator
    /// (the GPU's from shaders/response.wgsl); None with `Physics::response_off`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub response: Option<Response>,
    /// The error envelope ([`crate::sim::envelope`]) from the f64 reference and the f32
    /// lanes; from the GPU kernel for batches with loop gains or delays
    /// ([`crate::instances::Instance::perturbs_loops`]), None for others.
    #[serde(skip)]
    pub envelope: Option<super::envelope::Envelope>,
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
            response: None,
            envelope: None,
        }
    }
}

impl<T: Real> RunState<T> {
    /// Adds sample k's terms of the ZOH cost integrals (the composite trapezoid rule over the
    /// samples: the end samples weigh one half): t |e| to ITAE and U^2 to USQR, per loop.
    #[inline(always)]
    pub(super) fn accumulate_trapezoid(
        &mut self,
        su: &RunSetup<T>,
        k: u32,
        t: T,
        error: &[T; 6],
        control: &[T; 6],
        active: T::Mask,
    ) {
        let w = trapezoid_weight(k, su.steps, su.dt);
        for (l, e) in error.iter().enumerate() {
            self.itae[l].add_where(active, w * t * e.abs());
            self.usqr[l].add_where(active, w * control[l] * control[l]);
        }
    }

    /// Adds loop l's cost increments over an every-stage step [t, t + dt]: the RK4 increments
    /// (`itae`, `usqr`), the ITAE one replaced where the error, going from `a` to `b`, changes
    /// sign inside the step (see [`itae_across_a_crossing`]).
    #[inline(always)]
    pub(super) fn accumulate_stage(
        &mut self,
        su: &RunSetup<T>,
        l: usize,
        t: T,
        (a, b): (T, T),
        (itae, usqr): (T, T),
        active: T::Mask,
    ) {
        self.itae[l].add_where(active, itae_across_a_crossing(t, su.dt, a, b, itae));
        self.usqr[l].add_where(active, usqr);
    }

    /// Adds sample k's squared control differences to the oscillation sums inside the window.
    #[inline(always)]
    pub(super) fn accumulate_oscillation(
        &mut self,
        su: &RunSetup<T>,
        k: u32,
        u: &[T; 6],
        active: T::Mask,
    ) {
        if k >= su.osc_from {
            for (l, &ul) in u.iter().enumerate() {
                let d = ul - self.u_prev[l];
                let sum = self.osc[l] + d * d;
                set_where(active, &mut self.osc[l], sum);
            }
        }
        self.u_prev = *u;
    }

    /// The scored result of lane i's run so far.
    pub(crate) fn lane_costs(&self, physics: &Physics, su: &RunSetup<T>, lane: usize) -> RunCosts {
        let response = su.response.is_some().then(|| {
            self.response.lane_response(
                lane,
                self.samples_taken_lane(lane),
                su.scenario == Scenario::Step,
            )
        });
        let costs = RunCosts::score(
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
        );
        RunCosts {
            response,
            envelope: Some(self.envelope.lane(lane)),
            ..costs
        }
    }

    /// The scored result of the run so far (lane 0).
    pub fn costs(&self, physics: &Physics, su: &RunSetup<T>) -> RunCosts {
        self.lane_costs(physics, su, 0)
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
