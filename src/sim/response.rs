//! Step-response characteristics, accumulated sample by sample with no trace kept: the one
//! definition that `simulate --json`, [`crate::sim::cost::step_metrics`], the f64 reference
//! the f32 lanes and the GPU kernel (shaders/response.wgsl, read back as
//! [`ResponseTotals`]) share ([`crate::sim::RunCosts::response`]); `Physics::response_off`
//! skips them on every evaluator.
//!
//! Each axis with a reference (x, y, altitude, psi) is measured against its commanded step,
//! as MATLAB's `stepinfo(y, t, yfinal)` and python-control's `step_info` do with yfinal the
//! reference's final value: with e the tracking error (reference minus output) and e_0 its
//! value at t = 0 (the step's span), the response's progress is f = 1 - e / e_0 (0 at the
//! start, 1 on the reference), so that a steady-state error counts against it.
//! - rise time: from the first time f reaches `rise_levels[0]` to the first time it reaches
//!   `rise_levels[1]` (10 % and 90 % by default), each crossing linearly interpolated between
//!   the samples; none if f never reaches the upper level;
//! - settling time: the time of the first sample after the last one with |f - 1| >
//!   `settling_band` (2 % by default), 0 if none is outside; none if the last sample is;
//! - overshoot: max(0, max f - 1), undershoot: max(0, -min f), both in % of the step;
//! - peak: max f (a fraction of the step) and the time of its first sample;
//! - the error at the end of the horizon (|e| at the last sample), the largest |e| and the RMS
//!   of e over the samples (the tracking measures of the trajectory scenarios);
//! - per loop, the largest |U| at the samples; the fraction of the samples at which some rotor
//!   of eq. 2 is commanded outside [0, omega_max^2] (`[rotors]` limits on; 0 when off).
//!
//! The step characteristics are only given for axes that the step scenario steps (e_0 != 0);
//! phi and theta follow the outer loops' set-points, which no scenario commands, so they are
//! not measured. The samples are the run's own (every dt, a diverged run's up to its
//! divergence), with the true errors under sensor noise, as ITAE sees them.

use crate::field::FieldError;
use crate::model::integrator::KahanSum;
use crate::num::{set_where, Mask, Real};
use serde::{Deserialize, Serialize};

/// The axes measured, and the loops (of [`crate::sim::cost::AXES`]) whose errors they use.
pub const RESPONSE_AXES: [&str; 4] = ["x", "y", "z", "psi"];
pub const RESPONSE_LOOPS: [usize; 4] = [0, 1, 2, 5];

/// How the characteristics are measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResponseDefinition {
    /// The fractions of the step between which the rise time runs.
    pub rise_levels: [f64; 2],
    /// The settling band, a fraction of the step.
    pub settling_band: f64,
}

impl Default for ResponseDefinition {
    fn default() -> Self {
        ResponseDefinition {
            rise_levels: [0.1, 0.9],
            settling_band: 0.02,
        }
    }
}

impl ResponseDefinition {
    /// `prefix` names the settings in the messages (e.g. "response").
    pub fn validate(&self, prefix: &str) -> Result<(), FieldError> {
        let [lo, hi] = self.rise_levels;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi && hi < 1.0) {
            return Err(FieldError(format!(
                "{prefix}.rise_levels = [{lo}, {hi}] is outside the allowed range: \
                 0 < low < high < 1"
            )));
        }
        let b = self.settling_band;
        if !(b.is_finite() && 0.0 < b && b < 1.0) {
            return Err(FieldError(format!(
                "{prefix}.settling_band = {b} is outside the allowed range (0, 1)"
            )));
        }
        Ok(())
    }
}

/// The step characteristics of one stepped axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepInfo {
    /// Rise time, s (None if the response never reaches the upper level).
    pub rise_s: Option<f64>,
    /// Settling time, s (None if the response is outside the band at the last sample).
    pub settling_s: Option<f64>,
    pub overshoot_pct: f64,
    pub undershoot_pct: f64,
    /// The largest progress f, a fraction of the step (1.05: 5 % overshoot).
    pub peak: f64,
    pub peak_s: f64,
}

/// The characteristics of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisResponse {
    /// None where the axis is not stepped (no step scenario, or a zero step).
    pub step: Option<StepInfo>,
    /// |e| at the last sample, in the axis' unit (m or rad).
    pub final_error: f64,
    /// The largest |e| over the samples.
    pub max_error: f64,
    /// The RMS of e over the samples.
    pub rms_error: f64,
}

/// The characteristics of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Response {
    /// x, y, z (altitude), psi.
    pub axes: [AxisResponse; 4],
    /// Per loop, the largest |U| at the samples.
    pub max_control: [f64; 6],
    /// The fraction of the samples with some rotor commanded outside its limits.
    pub saturated_fraction: f64,
}

/// The definition in the working precision.
#[derive(Debug, Clone, Copy)]
pub struct ResponseLevels<T> {
    pub rise_low: T,
    pub rise_high: T,
    pub band: T,
}

impl<T: Real> ResponseLevels<T> {
    pub fn new(d: &ResponseDefinition) -> Self {
        ResponseLevels {
            rise_low: T::c(d.rise_levels[0]),
            rise_high: T::c(d.rise_levels[1]),
            band: T::c(d.settling_band),
        }
    }
}

/// Not yet reached (a crossing time, a peak): below any time or progress a run gives
/// (`RESPONSE_UNSET` in shaders/response.wgsl).
pub const UNSET: f64 = -1e30;

/// The running accumulators of [`Response`] (lane by lane).
#[derive(Debug, Clone, Copy)]
pub struct ResponseAcc<T: Real> {
    /// 1 / e_0 (0 where e_0 = 0).
    inv: [T; 4],
    /// The previous sample's progress f and time.
    prev: [T; 4],
    prev_t: T,
    /// Crossing times of the lower and upper rise levels (UNSET until crossed).
    rise_low: [T; 4],
    rise_high: [T; 4],
    /// The settling time so far, and whether the last sample was outside the band.
    settle: [T; 4],
    out: [T::Mask; 4],
    peak: [T; 4],
    peak_t: [T; 4],
    low: [T; 4],
    max_err: [T; 4],
    sq: [KahanSum<T>; 4],
    end: [T; 4],
    max_u: [T; 6],
    saturated: T,
}

impl<T: Real> Default for ResponseAcc<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> ResponseAcc<T> {
    pub fn new() -> Self {
        let z = T::zero();
        ResponseAcc {
            inv: [z; 4],
            prev: [z; 4],
            prev_t: z,
            rise_low: [T::c(UNSET); 4],
            rise_high: [T::c(UNSET); 4],
            settle: [z; 4],
            out: [T::Mask::splat(false); 4],
            peak: [T::c(UNSET); 4],
            peak_t: [z; 4],
            low: [T::c(-UNSET); 4],
            max_err: [z; 4],
            sq: [KahanSum::zero(); 4],
            end: [z; 4],
            max_u: [z; 6],
            saturated: z,
        }
    }

    /// Adds the sample at time t (the first sample of the run when `first`): the errors e of
    /// the four axes, the six controls, and whether some rotor is saturated; lanes outside
    /// `active` are left as they are.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add(
        &mut self,
        lv: &ResponseLevels<T>,
        first: bool,
        t: T,
        e: [T; 4],
        u: &[T; 6],
        saturated: T::Mask,
        active: T::Mask,
    ) {
        let (zero, one) = (T::zero(), T::one());
        // Every array is indexed by the axis.
        #[allow(clippy::needless_range_loop)]
        for a in 0..4 {
            if first {
                let stepped = !e[a].eq(zero);
                set_where(
                    active,
                    &mut self.inv[a],
                    T::select(stepped, one / e[a], zero),
                );
            }
            let f = one - e[a] * self.inv[a];
            if !first {
                let (p, dt) = (self.prev[a], t - self.prev_t);
                for (level, rise) in [
                    (lv.rise_low, &mut self.rise_low[a]),
                    (lv.rise_high, &mut self.rise_high[a]),
                ] {
                    let cross = p.lt(level) & f.ge(level) & (*rise).lt(T::c(UNSET * 0.5));
                    if (cross & active).any() {
                        // The lanes without a crossing may divide by zero; not selected.
                        let at = self.prev_t + dt * (level - p) / (f - p);
                        set_where(cross & active, rise, at);
                    }
                }
            }
            set_where(active & self.out[a], &mut self.settle[a], t);
            let out = (e[a] * self.inv[a]).abs().gt(lv.band);
            self.out[a] = (active & out) | (!active & self.out[a]);
            let higher = f.gt(self.peak[a]) & active;
            set_where(higher, &mut self.peak[a], f);
            set_where(higher, &mut self.peak_t[a], t);
            let low = self.low[a].min(f);
            set_where(active, &mut self.low[a], low);
            let max_err = self.max_err[a].max(e[a].abs());
            set_where(active, &mut self.max_err[a], max_err);
            self.sq[a].add_where(active, e[a] * e[a]);
            set_where(active, &mut self.end[a], e[a]);
            set_where(active, &mut self.prev[a], f);
        }
        for (m, &ul) in self.max_u.iter_mut().zip(u) {
            set_where(active, m, m.max(ul.abs()));
        }
        let s = self.saturated + T::select(saturated, one, zero);
        set_where(active, &mut self.saturated, s);
        // Every lane shares the time.
        self.prev_t = t;
    }

    /// Lane i's characteristics after `samples` samples; `stepped` says whether the run flies
    /// the step scenario (the others get tracking measures only).
    pub fn lane_response(&self, lane: usize, samples: u32, stepped: bool) -> Response {
        self.lane_totals(lane).response(samples, stepped)
    }

    /// Lane i's accumulators in f64.
    pub fn lane_totals(&self, lane: usize) -> ResponseTotals {
        let l = |v: &[T; 4]| v.map(|x| x.lane(lane));
        let reached = |v: f64| v > UNSET * 0.5;
        let (lo, hi) = (l(&self.rise_low), l(&self.rise_high));
        let settle = l(&self.settle);
        ResponseTotals {
            inv: l(&self.inv),
            rise: std::array::from_fn(|a| {
                (reached(lo[a]) && reached(hi[a])).then(|| hi[a] - lo[a])
            }),
            settling: std::array::from_fn(|a| (!self.out[a].lane(lane)).then_some(settle[a])),
            peak: l(&self.peak),
            peak_t: l(&self.peak_t),
            low: l(&self.low),
            max_err: l(&self.max_err),
            sq: self.sq.map(|k| k.lane_value(lane)),
            end: l(&self.end),
            max_u: self.max_u.map(|m| m.lane(lane)),
            saturated: self.saturated.lane(lane),
        }
    }
}

/// One run's accumulators of [`ResponseAcc`] at its end, in f64 (a lane's, or the GPU
/// kernel's `ResponseState` read back), per axis of [`RESPONSE_AXES`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseTotals {
    /// 1 / e_0 (0 where e_0 = 0).
    pub inv: [f64; 4],
    /// The rise time (None if the upper level is never reached).
    pub rise: [Option<f64>; 4],
    /// The settling time (None if the last sample is outside the band).
    pub settling: [Option<f64>; 4],
    pub peak: [f64; 4],
    pub peak_t: [f64; 4],
    pub low: [f64; 4],
    pub max_err: [f64; 4],
    /// The sum of e^2 over the samples.
    pub sq: [f64; 4],
    /// e at the last sample.
    pub end: [f64; 4],
    pub max_u: [f64; 6],
    /// Samples with some rotor outside its limits.
    pub saturated: f64,
}

impl ResponseTotals {
    /// The characteristics after `samples` samples; `stepped` says whether the run flies the
    /// step scenario (the others get tracking measures only).
    pub fn response(&self, samples: u32, stepped: bool) -> Response {
        let n = samples.max(1) as f64;
        let axes = std::array::from_fn(|a| {
            let step = (stepped && self.inv[a] != 0.0).then(|| {
                let peak = self.peak[a];
                StepInfo {
                    rise_s: self.rise[a],
                    settling_s: self.settling[a],
                    overshoot_pct: ((peak - 1.0) * 100.0).max(0.0),
                    undershoot_pct: (-self.low[a] * 100.0).max(0.0),
                    peak,
                    peak_s: self.peak_t[a],
                }
            });
            AxisResponse {
                step,
                final_error: self.end[a].abs(),
                max_error: self.max_err[a],
                rms_error: (self.sq[a].max(0.0) / n).sqrt(),
            }
        });
        Response {
            axes,
            max_control: self.max_u,
            saturated_fraction: self.saturated / n,
        }
    }
}

/// The characteristics of samples `y` at times `t` stepped toward `target` (the accumulator
/// fed offline: what a run computes as it goes); None for an empty series or series of
/// different lengths.
pub fn response_of_series(
    def: &ResponseDefinition,
    t: &[f64],
    y: &[f64],
    target: f64,
) -> Option<AxisResponse> {
    if t.len() != y.len() {
        return None;
    }
    let lv = ResponseLevels::<f64>::new(def);
    let mut acc = ResponseAcc::<f64>::new();
    for (k, (&tk, &yk)) in t.iter().zip(y).enumerate() {
        let e = target - yk;
        acc.add(&lv, k == 0, tk, [e; 4], &[0.0; 6], false, true);
    }
    (!t.is_empty()).then(|| acc.lane_response(0, t.len() as u32, true).axes[0])
}

impl<T: Real> crate::sim::RunState<T> {
    /// Adds sample k's true errors, controls and rotor saturation to the response (nothing
    /// with the accumulators off); `saturated` is the rotor test where the step's actuation
    /// made it, else it is made here.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn accumulate_response(
        &mut self,
        su: &crate::sim::RunSetup<T>,
        k: u32,
        t: T,
        error: &[T; 6],
        sample: &crate::sim::ControlSample<T>,
        saturated: Option<T::Mask>,
        active: T::Mask,
    ) {
        let Some(levels) = &su.response else {
            return;
        };
        let saturated = match (saturated, &su.rotors) {
            (Some(s), _) => s,
            (None, Some(r)) => r.outside(&r.squared_speeds(&sample.actuation())),
            (None, None) => T::Mask::splat(false),
        };
        let e = RESPONSE_LOOPS.map(|l| error[l]);
        self.response
            .add(levels, k == 0, t, e, &sample.control, saturated, active);
    }
}
