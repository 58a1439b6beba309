//! The summary of one simulated run: the JSON object `simulate --json` prints, `report`
//! records for every case and the Python package's `simulate` returns.
//!
//! Its costs may come from a fast evaluator ([`apply_backend_costs`]); its trace figures
//! (rise, settling, overshoot, peaks) and the rotor limits always come from the f64 runs.

use super::robust::{run_instance, Saturation};
use crate::analysis::Analysis;
use crate::evaluator::{choose_evaluator, AutoFallback, Backend, EvalError};
use crate::gpu::AdapterSelection;
use crate::instances::Instance;
use crate::model::controller::Gains;
use crate::model::scenario::Scenario;
use crate::sim::cost::{Oscillation, AXES};
use crate::sim::physics::Physics;
use crate::sim::RunCosts;
use serde_json::{json, Map, Value};

/// `costs_from` of costs from the f64 reference, the code the trace runs.
pub const REFERENCE_COSTS: &str = "reference (cpu f64)";

/// `trace_metrics_from`: where the trace figures come from, whatever computed the costs.
pub const TRACE_METRICS_FROM: &str = "cpu f64 trace";

/// Replaces the analysis' costs (the run's, and ITAE, USQR and OPI per axis) with those
/// `backend` computes for the same run; returns the evaluator's name and, for `auto` on the
/// CPU, why. The reference runs the same f64 code as the trace, so [`Backend::Reference`]
/// keeps them as they are.
pub fn apply_backend_costs(
    a: &mut Analysis,
    physics: &Physics,
    gains: &Gains,
    backend: Backend,
    adapters: &AdapterSelection,
) -> Result<(String, Option<AutoFallback>), EvalError> {
    if backend == Backend::Reference {
        return Ok((REFERENCE_COSTS.into(), None));
    }
    let chosen = choose_evaluator(backend, 0, adapters)?;
    let mut ev = chosen.evaluator;
    let c = ev.evaluate(
        physics,
        &[gains.genome()],
        &Instance::nominal_set(&[a.scenario]),
    )?[0];
    let axis_opi = physics.cost.axis_opi(&c.itae, &c.usqr);
    for (i, ax) in a.axes.iter_mut().enumerate() {
        ax.itae = c.itae[i];
        ax.usqr = c.usqr[i];
        ax.opi = axis_opi[i];
    }
    // The response stays the f64 run's, as the other trace figures (the GPU has none).
    a.costs = RunCosts {
        response: a.costs.response,
        ..c
    };
    Ok((ev.name(), chosen.fallback))
}

/// The rotor limits' share of saturated samples on the nominal `scenario`, from one more f64
/// run (it needs the commanded actuation at every sample); `None` with the stage off.
pub fn rotor_saturation(
    physics: &Physics,
    gains: &Gains,
    scenario: Scenario,
) -> Option<Saturation> {
    physics
        .rotors
        .enabled
        .then(|| run_instance(physics, gains, 0, &Instance::nominal(scenario), 0).saturation)
        .flatten()
}

/// The run's own figures: controller, scenario, step, horizon, OPI, divergence, steps and
/// the per-axis metrics.
pub fn run_json(a: &Analysis, physics: &Physics) -> Value {
    let mut axes = Map::new();
    for (name, ax) in AXES.iter().zip(a.axes.iter()) {
        let mut v = serde_json::to_value(ax).expect("axis serialises");
        // `settling_s`, as the requirement bounds and Evaluation name it; `settle_s` stays
        // for readers of earlier output.
        v["settling_s"] = json!(ax.settle_s);
        axes.insert(name.to_string(), v);
    }
    json!({
        "controller": a.controller,
        "scenario": a.scenario.name(),
        "dt": physics.sim.dt,
        "horizon": physics.sim.horizon_for(a.scenario),
        "opi": a.costs.opi,
        "diverged": a.costs.diverged,
        "steps": a.costs.steps,
        "axes": axes,
        "saturated_fraction": a
            .costs
            .response
            .filter(|_| physics.rotors.enabled)
            .map(|r| r.saturated_fraction),
        "response_definition": physics.response,
    })
}

/// Six values, one per axis, as an object keyed by the axis names.
pub fn per_axis(v: &[f64; 6]) -> Value {
    Value::Object(
        AXES.iter()
            .zip(v)
            .map(|(n, x)| (n.to_string(), json!(x)))
            .collect(),
    )
}

/// The names of the loops whose oscillation measure is above its tolerance.
pub fn unsettled_axes(oscillation: &Oscillation, measure: &[f64; 6]) -> Vec<&'static str> {
    oscillation
        .unsettled(measure)
        .into_iter()
        .map(|l| AXES[l])
        .collect()
}

/// The oscillation measure per loop, its tolerance and the loops above it.
pub fn oscillation_json(oscillation: &Oscillation, measure: &[f64; 6]) -> Value {
    json!({
        "window_s": oscillation.window,
        "measure": per_axis(measure),
        "tolerance": per_axis(&oscillation.tolerance),
        "unsettled": unsettled_axes(oscillation, measure),
    })
}

/// The whole summary: [`run_json`], where its costs came from (`costs_from`, an evaluator's
/// name), the oscillation measure and the rotor saturation.
pub fn summary_json(
    a: &Analysis,
    physics: &Physics,
    costs_from: &str,
    saturation: Option<&Saturation>,
) -> Value {
    let mut j = run_json(a, physics);
    j["costs_from"] = json!(costs_from);
    j["trace_metrics_from"] = json!(TRACE_METRICS_FROM);
    j["oscillation"] = oscillation_json(&physics.oscillation, &a.costs.oscillation);
    j["rotor_saturation"] = json!(saturation);
    j
}
