//! A detailed single run: the trace, the costs, and the metrics of Tables 6 and 7.

pub mod hurwitz;

use crate::model::controller::Gains;
use crate::model::scenario::Scenario;
use crate::model::{idx, N_STATES};
use crate::sim::cost::{step_metrics, StepMetrics};
use crate::sim::physics::Physics;
use crate::sim::{run_with, RunCosts};
use serde::Serialize;

/// One recorded sample.
#[derive(Debug, Clone, Serialize)]
pub struct TracePoint {
    pub t: f64,
    pub state: [f64; N_STATES],
    /// x, y, altitude, psi references, then phi_de, theta_de.
    pub reference: [f64; 6],
    pub control: [f64; 6],
    pub error: [f64; 6],
}

/// Per-axis figures of a run.
#[derive(Debug, Clone, Serialize)]
pub struct AxisReport {
    pub itae: f64,
    pub usqr: f64,
    /// opi_i of eq. 19.
    pub opi: f64,
    pub rise_s: Option<f64>,
    pub settle_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    /// Smallest and largest value of the tracked output over the run.
    pub min: f64,
    pub max: f64,
}

/// The analysed result of one run.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub controller: String,
    pub scenario: Scenario,
    pub costs: RunCosts,
    pub axes: [AxisReport; 6],
    pub trace: Vec<TracePoint>,
}

/// The tracked output of each axis at a trace point (altitude as the altitude loop sees it).
pub fn tracked_outputs(p: &TracePoint, altitude_sign: f64) -> [f64; 6] {
    let s = &p.state;
    [
        s[idx::X],
        s[idx::Y],
        altitude_sign * s[idx::Z],
        s[idx::PHI],
        s[idx::THETA],
        s[idx::PSI],
    ]
}

/// Most samples a trace keeps (about 50 MB); longer runs are recorded every k-th sample.
pub const MAX_TRACE_POINTS: usize = 200_000;

/// The recording stride that keeps a run's trace within [`MAX_TRACE_POINTS`]: 1 (every
/// sample) up to 200,000 steps, so the paper's cases at dt = 1 ms are recorded in full.
pub fn trace_stride(physics: &Physics, scenario: Scenario) -> usize {
    (physics.sim.steps_for(scenario) as usize + 1).div_ceil(MAX_TRACE_POINTS)
}

/// Simulates `gains` on `scenario` in f64, recording every `record_every`-th sample.
pub fn analyse(
    physics: &Physics,
    gains: &Gains,
    scenario: Scenario,
    record_every: usize,
) -> Analysis {
    let mut trace = Vec::new();
    let mut k = 0usize;
    let every = record_every.max(1);
    let total = physics.sim.steps_for(scenario) as usize;
    let costs = run_with::<f64>(physics, &gains.genome(), scenario, &mut |t, x, cs| {
        if k.is_multiple_of(every) || k == total {
            trace.push(TracePoint {
                t,
                state: *x,
                reference: [
                    cs.reference[0],
                    cs.reference[1],
                    cs.reference[2],
                    cs.reference[3],
                    cs.attitude_setpoint[0],
                    cs.attitude_setpoint[1],
                ],
                control: cs.control,
                error: cs.error,
            });
        }
        k += 1;
    });
    let sign = physics.reading.altitude.factor();
    let axis_opi = physics.cost.axis_opi(&costs.itae, &costs.usqr);
    let t: Vec<f64> = trace.iter().map(|p| p.t).collect();
    let axes = std::array::from_fn(|a| {
        let y: Vec<f64> = trace.iter().map(|p| tracked_outputs(p, sign)[a]).collect();
        let (min, max) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        // Step metrics only where the axis is given a unit step (x, y, z, psi of the step case).
        let m: Option<StepMetrics> =
            (scenario == Scenario::Step && [0, 1, 2, 5].contains(&a) && !y.is_empty())
                .then(|| step_metrics(&t, &y, 1.0));
        AxisReport {
            itae: costs.itae[a],
            usqr: costs.usqr[a],
            opi: axis_opi[a],
            rise_s: m.and_then(|m| m.rise_s),
            settle_s: m.and_then(|m| m.settle_s),
            overshoot_pct: m.map(|m| m.overshoot_pct),
            min,
            max,
        }
    });
    Analysis {
        controller: gains.kind().into(),
        scenario,
        costs,
        axes,
        trace,
    }
}
