//! `simulate`: one f64 reference run, its trace and its costs (what `quadtune-gpu simulate
//! --json` and `--csv` give).

use crate::problem::{check_genes, parse_backend};
use crate::{anyhow_error, value_error, ConfigSource, SIMULATE_CONFIG};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadtune::analysis::{analyse, trace_stride, Analysis};
use quadtune::config::Config;
use quadtune::evaluator::Backend;
use quadtune::gpu::AdapterSelection;
use quadtune::model::controller::Gains;
use quadtune::model::scenario::Scenario;
use quadtune::model::N_STATES;
use quadtune::report::summary;
use quadtune::tuning::problem::GenomeMap;
use std::path::{Path, PathBuf};

/// Loads a gains file, naming the file and the field at fault (as `simulate --gains`).
pub(crate) fn load_gains(path: &Path) -> PyResult<Gains> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        PyValueError::new_err(format!("cannot read gains file {}: {e}", path.display()))
    })?;
    let g: Gains = toml::from_str(&text).map_err(|e| {
        PyValueError::new_err(format!("invalid gains file {}: {e}", path.display()))
    })?;
    g.validate().map_err(|e| {
        PyValueError::new_err(format!("invalid gains file {}: {e}", path.display()))
    })?;
    Ok(g)
}

/// `simulate(...)` of the package; returns the JSON text of `simulate --json` and the trace.
#[pyfunction]
#[pyo3(signature = (path=None, text=None, set=None, gains_file=None, genes=None, scenario=None, dt=None, horizon=None, backend="reference"))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    text: Option<String>,
    set: Option<Vec<String>>,
    gains_file: Option<PathBuf>,
    genes: Option<PyReadonlyArray1<'py, f64>>,
    scenario: Option<String>,
    dt: Option<f64>,
    horizon: Option<f64>,
    backend: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let backend = parse_backend(backend)?;
    let mut extra = Vec::new();
    if let Some(dt) = dt {
        extra.push(format!("sim.dt={dt:?}"));
    }
    if let Some(h) = horizon {
        extra.push(format!("sim.horizon={h:?}"));
    }
    let src = ConfigSource::new(path, text, set);
    let mut cfg = src.resolve(SIMULATE_CONFIG, &extra)?;
    if let Some(p) = &gains_file {
        cfg.gains = load_gains(p)?;
    }
    if let Some(g) = genes {
        let map = GenomeMap::new(&cfg);
        let view = g.as_array();
        let row = view.view().insert_axis(numpy::ndarray::Axis(0));
        let names = map.names();
        let rows = check_genes(row, &map.bounds(), &names).map_err(|e| {
            PyValueError::new_err(format!("gains (a gene vector of the config's [tune]): {e}"))
        })?;
        cfg.gains = map.gains(&rows[0]);
    }
    if let Some(s) = scenario {
        cfg.sim.scenario = parse_scenario(&s)?;
    }
    cfg.validate().map_err(value_error)?;
    if cfg.scenarios.is_some() {
        return Err(PyValueError::new_err(
            "simulate runs one scenario: this configuration has a [scenarios] set (score the \
             set with Problem.evaluate, or use a config without [scenarios])",
        ));
    }
    let (json, a) = py.detach(|| run(&cfg, backend)).map_err(anyhow_error)?;
    let d = PyDict::new(py);
    d.set_item("json", json)?;
    let n = a.trace.len();
    let t: Vec<f64> = a.trace.iter().map(|p| p.t).collect();
    let state = Array2::from_shape_fn((n, N_STATES), |(i, k)| a.trace[i].state[k]);
    let reference = Array2::from_shape_fn((n, 6), |(i, k)| a.trace[i].reference[k]);
    let control = Array2::from_shape_fn((n, 6), |(i, k)| a.trace[i].control[k]);
    let error = Array2::from_shape_fn((n, 6), |(i, k)| a.trace[i].error[k]);
    d.set_item("time", PyArray1::from_vec(py, t))?;
    d.set_item("state", state.into_pyarray(py))?;
    d.set_item("reference", reference.into_pyarray(py))?;
    d.set_item("control", control.into_pyarray(py))?;
    d.set_item("error", error.into_pyarray(py))?;
    d.set_item("state_names", quadtune::model::STATE_NAMES.to_vec())?;
    d.set_item("config_toml", cfg.to_toml())?;
    Ok(d)
}

/// The run, its costs from `backend` and the JSON object of `simulate --json`.
fn run(cfg: &Config, backend: Backend) -> anyhow::Result<(String, Analysis)> {
    let physics = cfg.physics();
    let mut a = analyse(
        &physics,
        &cfg.gains,
        cfg.sim.scenario,
        trace_stride(&physics, cfg.sim.scenario),
    );
    let from = summary::apply_backend_costs(
        &mut a,
        &physics,
        &cfg.gains,
        backend,
        &AdapterSelection::default(),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let saturation = summary::rotor_saturation(&physics, &cfg.gains, a.scenario);
    let j = summary::summary_json(&a, &physics, &from, saturation.as_ref());
    Ok((serde_json::to_string(&j)?, a))
}

/// A scenario by name (`step`, `circle`, ...), as `--scenario` takes it.
pub(crate) fn parse_scenario(name: &str) -> PyResult<Scenario> {
    toml::Value::String(name.to_string())
        .try_into::<Scenario>()
        .map_err(|e| PyValueError::new_err(format!("scenario = {name:?}: {e}")))
}
