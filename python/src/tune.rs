//! `tune`: the executor's whole run, as `quadtune-gpu tune` does it, evaluated in-process or
//! by a Python callable.

use crate::optimizer::fitness_rows;
use crate::{anyhow_error, config_spec, toml_value, value_error, TUNE_DEFAULT};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use quadtune::config::tune_section::Objective;
use quadtune::evaluator::choose_evaluator;
use quadtune::optim::{AnyState, Bounds, Event, Fitness, Observer, Problem};
use quadtune::tuning;
use quadtune::tuning::problem::{oscillation_probes, GenomeMap, State};
use quadtune::tuning::spec::RunSpec;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The first Python exception raised inside a run (by the evaluate callable or the progress
/// callback): the run stops and `tune` raises it.
type Slot = Arc<Mutex<Option<PyErr>>>;

fn keep(slot: &Slot, e: PyErr) -> anyhow::Error {
    let msg = e.to_string();
    let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
    if s.is_none() {
        *s = Some(e);
    }
    anyhow::anyhow!("a Python callable raised: {msg}")
}

/// Scores through a Python callable that returns (values, diverged, objectives, violation).
struct CallableProblem {
    bounds: Bounds,
    runs: usize,
    f: Py<PyAny>,
    slot: Slot,
}

impl Problem for CallableProblem {
    fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    fn runs_per_individual(&self) -> usize {
        self.runs
    }

    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        let n = genes.len();
        let k = self.bounds.len();
        Python::attach(|py| -> PyResult<Vec<Fitness>> {
            let x = Array2::from_shape_fn((n, k), |(i, j)| genes[i][j]).into_pyarray(py);
            let r = self.f.call1(py, (x,))?;
            let t = r.bind(py).cast::<PyTuple>()?;
            let values: PyReadonlyArray1<f64> = t.get_item(0)?.extract()?;
            let diverged: Option<PyReadonlyArray1<bool>> = t.get_item(1)?.extract()?;
            let objectives: Option<PyReadonlyArray2<f64>> = t.get_item(2)?.extract()?;
            let violation: Option<PyReadonlyArray1<f64>> = t.get_item(3)?.extract()?;
            let infeasibility: Option<PyReadonlyArray1<f64>> = t.get_item(4)?.extract()?;
            fitness_rows(
                &values,
                diverged.as_ref(),
                objectives.as_ref(),
                violation.as_ref(),
                infeasibility.as_ref(),
                n,
            )
        })
        .map_err(|e| keep(&self.slot, e))
    }
}

/// Checks for Ctrl-C after every generation (a KeyboardInterrupt sets the stop flag: the
/// run ends after this generation and saves) and hands each history row to `progress`.
struct PyObserver {
    stop: Arc<AtomicBool>,
    interrupted: Arc<AtomicBool>,
    progress: Option<Py<PyAny>>,
    slot: Slot,
}

impl Observer<AnyState> for PyObserver {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        if event != Event::Generation {
            return Ok(());
        }
        Python::attach(|py| -> PyResult<()> {
            let mut r = py.check_signals();
            if r.is_ok() {
                if let Some(cb) = &self.progress {
                    r = progress_row(py, state).and_then(|d| cb.call1(py, (d,)).map(|_| ()));
                }
            }
            match r {
                // Ctrl-C: stop after this generation (the run files are already written).
                Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => {
                    self.stop.store(true, Ordering::SeqCst);
                    self.interrupted.store(true, Ordering::SeqCst);
                    Ok(())
                }
                r => r,
            }
        })
        .map_err(|e| keep(&self.slot, e))
    }
}

/// The last history row as a dict.
fn progress_row<'py>(py: Python<'py>, state: &State) -> PyResult<Bound<'py, PyDict>> {
    let h = state.history.last().expect("a generation was recorded");
    let d = PyDict::new(py);
    d.set_item("generation", h.generation)?;
    d.set_item("best", h.best)?;
    d.set_item("best_ever", state.best_fitness.value)?;
    d.set_item("mean", h.mean)?;
    d.set_item("std", h.std)?;
    d.set_item("diverged", h.diverged)?;
    d.set_item("evaluations", h.total_evaluations)?;
    d.set_item("evals_per_s", h.evals_per_s)?;
    d.set_item("elapsed_s", h.elapsed_s)?;
    Ok(d)
}

/// A tuning run's settings, the library's [`RunSpec`]: the configuration (a path, a TOML
/// text or the built-in one), `set` overrides, `tune`'s keywords as `flags`
/// ([`RunSpec::set_keyword`]: the command line's flags by name), and the run directory or
/// the one to resume. Every rule is applied when it is resolved, as `quadtune-gpu tune` does.
#[pyclass(name = "RunSpec", module = "quadtune._quadtune", frozen)]
pub struct PyRunSpec {
    spec: RunSpec,
}

#[pymethods]
impl PyRunSpec {
    #[new]
    #[pyo3(signature = (path=None, text=None, set=None, flags=None, out=None, resume=None))]
    fn new(
        path: Option<PathBuf>,
        text: Option<String>,
        set: Option<Vec<String>>,
        flags: Option<&Bound<'_, PyDict>>,
        out: Option<PathBuf>,
        resume: Option<PathBuf>,
    ) -> PyResult<Self> {
        let mut spec = RunSpec {
            config: config_spec(path, text, set, None)?,
            out,
            resume,
            ..Default::default()
        };
        for (k, v) in flags.iter().flat_map(|d| d.iter()) {
            let k: String = k.extract()?;
            let value = toml_value(&v, &k)?;
            spec.set_keyword(&k, value).map_err(anyhow_error)?;
        }
        Ok(PyRunSpec { spec })
    }

    /// The configuration the run has, as TOML (what `tune --dump-config` prints).
    fn config_toml(&self) -> PyResult<String> {
        let run = self.spec.resolve(TUNE_DEFAULT).map_err(anyhow_error)?;
        Ok(run.config.to_toml())
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.spec)
    }
}

/// `tune(spec, ...)` of the package; returns a dict (see `quadtune.TuneResult`). `note` is
/// called with the reason when the `auto` backend runs on the CPU.
#[pyfunction]
#[pyo3(signature = (spec, evaluate=None, evaluator_name=None, progress=None, note=None))]
pub fn tune<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyRunSpec>,
    evaluate: Option<Py<PyAny>>,
    evaluator_name: Option<String>,
    progress: Option<Py<PyAny>>,
    note: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let resolved = spec
        .get()
        .spec
        .resolve(TUNE_DEFAULT)
        .map_err(anyhow_error)?;
    let cfg = resolved.config.clone();
    let d = PyDict::new(py);
    d.set_item("config_toml", cfg.to_toml())?;
    let dir = resolved
        .dir
        .clone()
        .ok_or_else(|| PyValueError::new_err("out: the run directory is needed"))?;
    let state = resolved.start_state(&dir).map_err(anyhow_error)?;
    tuning::check_memory(&cfg, tuning::available_memory()).map_err(anyhow_error)?;
    let stop = Arc::new(AtomicBool::new(false));
    let interrupted = Arc::new(AtomicBool::new(false));
    let slot: Slot = Arc::new(Mutex::new(None));
    let observer = PyObserver {
        stop: stop.clone(),
        interrupted: interrupted.clone(),
        progress,
        slot: slot.clone(),
    };
    let result = match evaluate {
        None => {
            let chosen =
                choose_evaluator(cfg.tune.backend, cfg.tune.cpu_threads, &cfg.gpu.adapters)
                    .map_err(anyhow_error)?;
            if let (Some(f), Some(cb)) = (&chosen.fallback, &note) {
                cb.call1(py, (f.to_string(),))?;
            }
            let evaluator = chosen.evaluator;
            py.detach(|| {
                tuning::run_with(
                    &cfg,
                    &dir,
                    state,
                    Some(stop),
                    vec![Box::new(observer)],
                    evaluator,
                )
            })
        }
        Some(f) => {
            let map = GenomeMap::new(&cfg);
            let mut runs = cfg.instances();
            let soft_flyable =
                cfg.requirements.soft == quadtune::config::requirements::Soft::Flyable;
            if cfg.tune.objective == Objective::Flyable
                || (cfg.tune.objective == Objective::Requirements && soft_flyable)
            {
                oscillation_probes(&mut runs);
            }
            let problem = CallableProblem {
                bounds: map.bounds(),
                runs: runs.len(),
                f,
                slot: slot.clone(),
            };
            let name = evaluator_name.unwrap_or_else(|| "python callable".into());
            py.detach(|| {
                tuning::run_problem(
                    &cfg,
                    &dir,
                    state,
                    Some(stop),
                    vec![Box::new(observer)],
                    problem,
                    name,
                )
            })
        }
    };
    if let Some(e) = slot.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    let outcome = result.map_err(anyhow_error)?;
    let s = &outcome.state;
    let f = s.best_fitness;
    // As summary.json's best_opi: J1 + J2 where the score has them, else the score.
    let best_opi = f.objectives.map_or(f.value, |j| j[0] + j[1]);
    let reason = serde_json::to_value(outcome.reason)
        .map_err(value_error)?
        .as_str()
        .unwrap_or_default()
        .to_string();
    d.set_item("dir", dir.display().to_string())?;
    d.set_item("reason", reason)?;
    d.set_item("reason_text", outcome.reason.to_string())?;
    d.set_item("interrupted", interrupted.load(Ordering::SeqCst))?;
    d.set_item("generation", s.generation)?;
    d.set_item("evaluations", s.evaluations)?;
    d.set_item("elapsed_s", s.elapsed_s)?;
    d.set_item("best", s.best.clone())?;
    d.set_item("best_score", f.value)?;
    d.set_item("best_diverged", f.diverged)?;
    d.set_item("best_objectives", f.objectives.map(|j| (j[0], j[1])))?;
    d.set_item("best_opi", best_opi)?;
    d.set_item("evaluator", outcome.evaluator.clone())?;
    d.set_item("gene_names", GenomeMap::new(&cfg).names())?;
    d.set_item(
        "best_gains_toml",
        toml::to_string(&outcome.best_gains).map_err(value_error)?,
    )?;
    // summary.json's margin_filter, as JSON text.
    d.set_item(
        "margin_filter_json",
        outcome
            .margin_filter
            .as_ref()
            .map(serde_json::to_string)
            .transpose()
            .map_err(value_error)?,
    )?;
    Ok(d)
}
