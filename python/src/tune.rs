//! `tune`: the executor's whole run, as `quadtune-gpu tune` does it, evaluated in-process or
//! by a Python callable.

use crate::optimizer::fitness_rows;
use crate::{anyhow_error, value_error, ConfigSource, TUNE_CONFIG};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use quadtune::config::tune_section::{Objective, OptimizerKind, NO_GENERATION_LIMIT};
use quadtune::config::Config;
use quadtune::evaluator::make_evaluator;
use quadtune::optim::{AnyState, Bounds, Event, Fitness, Observer, Problem};
use quadtune::tuning;
use quadtune::tuning::problem::{oscillation_probes, GenomeMap, State};
use quadtune::tuning::rundir::files;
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
            fitness_rows(
                &values,
                diverged.as_ref(),
                objectives.as_ref(),
                violation.as_ref(),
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

/// The run's configuration as `tune`'s flags make it: the tune settings (`tune.KEY=VALUE`)
/// with `population` on the chosen optimiser's key, `generations` lifted when only
/// `max_evaluations` limits the run, and a gains file for the config's [gains].
fn apply(
    base: Config,
    tune_sets: &[String],
    population: Option<usize>,
    generations_given: bool,
    gains: Option<&PathBuf>,
) -> PyResult<Config> {
    // The optimiser first, so that `population` lands on its key.
    let (opt_sets, rest): (Vec<String>, Vec<String>) = tune_sets
        .iter()
        .cloned()
        .partition(|s| s.split('=').next().map(str::trim) == Some("tune.optimizer"));
    let mut cfg = base.with_overrides(&opt_sets).map_err(value_error)?;
    let mut sets = rest;
    if let Some(p) = population {
        let key = cfg.tune.population_field().0;
        if let Some(other) = sets
            .iter()
            .find(|s| s.split('=').next().map(str::trim) == Some(key))
        {
            if cfg.tune.optimizer == OptimizerKind::Cmaes {
                return Err(PyValueError::new_err(format!(
                    "population = {p} and {other} both set {key}; give one"
                )));
            }
        }
        sets.push(format!("{key}={p}"));
    }
    cfg = cfg.with_overrides(&sets).map_err(value_error)?;
    if cfg.tune.max_evaluations > 0
        && !generations_given
        && sets.iter().any(|s| s.starts_with("tune.max_evaluations"))
    {
        cfg.tune.generations = NO_GENERATION_LIMIT;
    }
    if let Some(p) = gains {
        cfg.gains = crate::simulate::load_gains(p)?;
    }
    cfg.validate().map_err(value_error)?;
    Ok(cfg)
}

/// `tune(...)` of the package; returns a dict (see `quadtune.TuneResult`).
#[pyfunction]
#[pyo3(signature = (path=None, text=None, set=None, extra=None, tune_sets=None, population=None, generations_given=false, gains=None, out=None, resume=None, evaluate=None, evaluator_name=None, progress=None, dump_config=false))]
#[allow(clippy::too_many_arguments)]
pub fn tune<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    text: Option<String>,
    set: Option<Vec<String>>,
    extra: Option<Vec<String>>,
    tune_sets: Option<Vec<String>>,
    population: Option<usize>,
    generations_given: bool,
    gains: Option<PathBuf>,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    evaluate: Option<Py<PyAny>>,
    evaluator_name: Option<String>,
    progress: Option<Py<PyAny>>,
    dump_config: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let tune_sets = tune_sets.unwrap_or_default();
    let extra = extra.unwrap_or_default();
    // The configuration from `src`, with the flags of `tune` applied.
    let resolve = |src: ConfigSource| {
        let base = src.resolve(TUNE_CONFIG, &extra)?;
        apply(
            base,
            &tune_sets,
            population,
            generations_given,
            gains.as_ref(),
        )
    };
    let (cfg, dir, state) = match resume {
        Some(dir) => {
            if path.is_some() || text.is_some() || out.is_some() {
                return Err(PyValueError::new_err(
                    "resume continues the run in its directory with its config.toml: give \
                     neither config nor out",
                ));
            }
            let p = dir.join(files::CONFIG);
            let saved = Config::load(&p).map_err(|e| {
                PyValueError::new_err(format!("resume = {}: no run there ({e})", dir.display()))
            })?;
            let cfg = resolve(ConfigSource::new(Some(p), None, set))?;
            tuning::rundir::check_resume_compatible(&saved, &cfg).map_err(anyhow_error)?;
            let state = if dump_config {
                None
            } else {
                Some(tuning::rundir::load_checkpoint(&dir).map_err(anyhow_error)?)
            };
            (cfg, dir, state)
        }
        None => {
            let cfg = resolve(ConfigSource::new(path, text, set))?;
            let dir = match out {
                Some(d) => d,
                None if dump_config => PathBuf::new(),
                None => return Err(PyValueError::new_err("out: the run directory is needed")),
            };
            (cfg, dir, None)
        }
    };
    let d = PyDict::new(py);
    d.set_item("config_toml", cfg.to_toml())?;
    if dump_config {
        return Ok(d);
    }
    if state.is_none() && dir.join(files::CHECKPOINT).exists() {
        return Err(PyValueError::new_err(format!(
            "{} already holds a run: continue it with resume={0:?} or pick another out",
            dir.display()
        )));
    }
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
            let evaluator =
                make_evaluator(cfg.tune.backend, cfg.tune.cpu_threads).map_err(value_error)?;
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
            if cfg.tune.objective == Objective::Flyable {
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
    Ok(d)
}
