//! `Problem`: the tuner's scored problem over numpy arrays.

use crate::{anyhow_error, choice, config_spec, value_error, TUNE_DEFAULT};
use numpy::ndarray::{Array2, Array3, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadtune::config::requirements::AXIS_KEYS;
use quadtune::config::spec::{ConfigSpec, Source};
use quadtune::config::Config;
use quadtune::evaluator::{choose_evaluator, Backend, Evaluator};
use quadtune::optim::{Bounds, Problem as _};
use quadtune::tuning::problem::{GenomeMap, QuadProblem};
use std::path::PathBuf;
use std::sync::Mutex;

/// The evaluator of a backend on the configuration's adapters and why it was chosen (for
/// `auto`, the words of `quadtune-gpu info`: the hardware adapter, or the lanes and the
/// reason there is none).
pub(crate) fn evaluator_for(
    backend: Backend,
    cfg: &Config,
) -> PyResult<(Box<dyn Evaluator + Send>, String)> {
    let chosen =
        choose_evaluator(backend, cfg.tune.cpu_threads, &cfg.gpu.adapters).map_err(anyhow_error)?;
    let why = match &chosen.fallback {
        None => format!("backend ({}): {}", backend.name(), chosen.evaluator.name()),
        Some(f) => format!("backend ({}): {} -- {}", backend.name(), f.cpu, f.reason),
    };
    Ok((chosen.evaluator, why))
}

/// Checks a batch of genes against the bounds: the shape, finiteness and range of every
/// value, naming the row, the gene and its range. Returns the rows as vectors.
pub(crate) fn check_genes(
    x: ArrayView2<'_, f64>,
    bounds: &Bounds,
    names: &[String],
) -> PyResult<Vec<Vec<f64>>> {
    let n = bounds.len();
    if x.ncols() != n {
        return Err(PyValueError::new_err(format!(
            "x has {} columns: expected {n} (one per gene: {})",
            x.ncols(),
            abbreviate(names)
        )));
    }
    let mut rows = Vec::with_capacity(x.nrows());
    for (r, row) in x.outer_iter().enumerate() {
        for (g, &v) in row.iter().enumerate() {
            let (lo, hi) = (bounds.lo(g), bounds.hi(g));
            if !v.is_finite() || v < lo || v > hi {
                return Err(PyValueError::new_err(format!(
                    "x[{r}, {g}]: gene {} = {v:?} is {}; allowed range [{lo:?}, {hi:?}]",
                    names[g],
                    if v.is_finite() {
                        "outside its bounds"
                    } else {
                        "not a finite number"
                    }
                )));
            }
        }
        rows.push(row.to_vec());
    }
    Ok(rows)
}

fn abbreviate(names: &[String]) -> String {
    if names.len() <= 8 {
        names.join(", ")
    } else {
        format!(
            "{}, ..., {}",
            names[..4].join(", "),
            names[names.len() - 2..].join(", ")
        )
    }
}

/// What a problem needs to score genes: the configuration, the gene map and the scorer.
#[pyclass(module = "quadtune._quadtune", name = "Problem", frozen)]
pub struct Problem {
    pub(crate) cfg: Config,
    pub(crate) map: GenomeMap,
    pub(crate) bounds: Bounds,
    pub(crate) names: Vec<String>,
    /// One evaluation at a time: the evaluator's buffers are its own.
    inner: Mutex<QuadProblem>,
    evaluator: String,
    reason: String,
    set_len: usize,
    runs: usize,
    /// The configuration's source and overrides, named in exported code.
    source: String,
}

/// The configuration a problem was made from, in words.
fn describe(spec: &ConfigSpec) -> String {
    let mut s = match &spec.source {
        Source::File(p) => p.display().to_string(),
        Source::Text(_) => "a TOML text (quadtune.Problem)".to_string(),
        Source::Builtin => "built-in default (configs/default.toml)".to_string(),
    };
    if let Some(v) = &spec.vehicle {
        s += &format!(" with vehicle {v}");
    }
    if !spec.set.is_empty() {
        s += &format!(" with {}", spec.set.join(", "));
    }
    s
}

#[pymethods]
impl Problem {
    #[new]
    #[pyo3(signature = (path=None, text=None, set=None, backend=None, vehicle=None))]
    fn new(
        path: Option<PathBuf>,
        text: Option<String>,
        set: Option<Vec<String>>,
        backend: Option<&str>,
        vehicle: Option<String>,
    ) -> PyResult<Self> {
        let spec = config_spec(path, text, set, vehicle)?;
        let cfg = spec.resolve(TUNE_DEFAULT).map_err(anyhow_error)?;
        let source = describe(&spec);
        let backend = match backend {
            Some(b) => choice(b, "backend")?,
            None => cfg.tune.backend,
        };
        let (ev, reason) = evaluator_for(backend, &cfg)?;
        let evaluator = ev.name();
        // Evaluation carries the characteristics under every objective.
        let problem = QuadProblem::new(&cfg, ev).with_response();
        let map = problem.map().clone();
        Ok(Problem {
            bounds: map.bounds(),
            names: map.names(),
            set_len: problem.set_len(),
            runs: problem.runs_per_individual(),
            inner: Mutex::new(problem),
            map,
            cfg,
            evaluator,
            reason,
            source,
        })
    }

    /// The tuned genes' names (`loop.param`).
    #[getter]
    fn gene_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// The bounds as an (n, 2) array of [lo, hi] rows.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        bounds_array(&self.bounds).into_pyarray(py)
    }

    /// The configuration's gains as a gene vector.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.map.genes_of(&self.cfg.gains))
    }

    /// Scenario instances scored per individual.
    #[getter]
    fn n_instances(&self) -> usize {
        self.set_len
    }

    /// Simulations per individual (the instances, and the flyable objective's still-air
    /// probe where it is added).
    #[getter]
    fn runs_per_individual(&self) -> usize {
        self.runs
    }

    /// The evaluator's name (backend and device).
    #[getter]
    fn backend(&self) -> String {
        self.evaluator.clone()
    }

    /// Why that backend: as `quadtune-gpu info` prints it.
    #[getter]
    fn backend_reason(&self) -> String {
        self.reason.clone()
    }

    /// The resolved configuration as TOML (what `tune --dump-config` prints).
    #[getter]
    fn config_toml(&self) -> String {
        self.cfg.to_toml()
    }

    /// The genes of a gains file (e.g. a run's best-gains.toml) for this problem.
    fn genes_of_file(&self, path: PathBuf) -> PyResult<Vec<f64>> {
        let g = quadtune::config::load_gains(&path).map_err(anyhow_error)?;
        Ok(self.map.genes_of(&g))
    }

    /// The gains file (TOML, as a run's best-gains.toml holds them) of a gene vector.
    fn gains_toml(&self, x: PyReadonlyArray1<'_, f64>) -> PyResult<String> {
        let view = x.as_array();
        let row = view.view().insert_axis(numpy::ndarray::Axis(0));
        let rows = check_genes(row, &self.bounds, &self.names)?;
        toml::to_string(&self.map.gains(&rows[0])).map_err(value_error)
    }

    /// Writes the controller of a gene vector as source code (`lang`: "c") into `out`, at
    /// `precision` ("float" or "double"), under this problem's configuration; returns the
    /// paths written.
    fn export(
        &self,
        x: PyReadonlyArray1<'_, f64>,
        lang: &str,
        out: PathBuf,
        precision: &str,
    ) -> PyResult<Vec<String>> {
        use quadtune::choice::Choice;
        use quadtune::export::{self, ControllerSpec, Language, Precision, Provenance};
        let language =
            Language::from_name(lang).map_err(|e| value_error(format!("lang = {lang:?}: {e}")))?;
        let precision = Precision::from_name(precision)
            .map_err(|e| value_error(format!("precision = {precision:?}: {e}")))?;
        let view = x.as_array();
        let row = view.view().insert_axis(numpy::ndarray::Axis(0));
        let rows = check_genes(row, &self.bounds, &self.names)?;
        let gains = self.map.gains(&rows[0]);
        let provenance = Provenance {
            config: self.source.clone(),
            source: "a gene vector (quadtune.Problem.export)".into(),
        };
        let spec = ControllerSpec::new(
            &self.cfg.physics(),
            &gains,
            &self.cfg.instances(),
            precision,
            provenance,
        )
        .map_err(value_error)?;
        let written = export::write(&spec, language, &out).map_err(anyhow_error)?;
        Ok(written.iter().map(|p| p.display().to_string()).collect())
    }

    /// The gain and delay margins of one gene vector (see `quadtune.Problem.margins`).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (x, gain_range, max_delay_ms, rounds, candidates, decay, floor, backend))]
    fn margins<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'py, f64>,
        gain_range: (f64, f64),
        max_delay_ms: f64,
        rounds: i64,
        candidates: i64,
        decay: f64,
        floor: f64,
        backend: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        use quadtune::analysis::margins::{
            simulated_margins, MarginOptions, SettleCriterion, MAX_CANDIDATES, MAX_ROUNDS,
        };
        let count = |name: &str, v: i64, max: u32| {
            if (1..=max as i64).contains(&v) {
                Ok(v as u32)
            } else {
                Err(value_error(format!(
                    "{name} = {v} is outside the allowed range [1, {max}]"
                )))
            }
        };
        let backend = match backend {
            "cpu" => Backend::Cpu,
            "reference" => Backend::Reference,
            "gpu" => Backend::Gpu,
            b => {
                return Err(value_error(format!(
                    "backend = {b:?}: expected one of cpu, reference, gpu"
                )))
            }
        };
        let options = MarginOptions {
            gain_range: [gain_range.0, gain_range.1],
            max_delay_ms,
            rounds: count("rounds", rounds, MAX_ROUNDS)?,
            candidates: count("candidates", candidates, MAX_CANDIDATES)?,
            criterion: SettleCriterion { decay, floor },
            ..Default::default()
        };
        let view = x.as_array();
        let row = view.view().insert_axis(numpy::ndarray::Axis(0));
        let rows = check_genes(row, &self.bounds, &self.names)?;
        drop(x);
        let gains = self.map.gains(&rows[0]);
        let physics = self.cfg.physics();
        let threads = self.cfg.tune.cpu_threads;
        let adapters = self.cfg.gpu.adapters.clone();
        let t = py
            .detach(|| {
                let mut ev = quadtune::evaluator::make_evaluator_with(backend, threads, &adapters)?;
                simulated_margins(&physics, &gains, ev.as_mut(), &options)
                    .map_err(anyhow::Error::from)
            })
            .map_err(anyhow_error)?;
        let col = |f: &dyn Fn(&quadtune::analysis::margins::LoopMargin) -> f64| {
            t.loops.iter().map(f).collect::<Vec<f64>>()
        };
        let flag = |f: &dyn Fn(&quadtune::analysis::margins::LoopMargin) -> bool| {
            t.loops.iter().map(f).collect::<Vec<bool>>()
        };
        let d = PyDict::new(py);
        d.set_item("loops", t.loops.iter().map(|m| m.name).collect::<Vec<_>>())?;
        d.set_item("gain_up", PyArray1::from_vec(py, col(&|m| m.gain_up)))?;
        d.set_item("gain_down", PyArray1::from_vec(py, col(&|m| m.gain_down)))?;
        d.set_item("gain_up_db", PyArray1::from_vec(py, col(&|m| m.gain_up_db)))?;
        d.set_item(
            "gain_down_db",
            PyArray1::from_vec(py, col(&|m| m.gain_down_db)),
        )?;
        d.set_item("delay_ms", PyArray1::from_vec(py, col(&|m| m.delay_ms)))?;
        d.set_item(
            "gain_up_at_limit",
            PyArray1::from_vec(py, flag(&|m| m.gain_up_at_limit)),
        )?;
        d.set_item(
            "gain_down_at_limit",
            PyArray1::from_vec(py, flag(&|m| m.gain_down_at_limit)),
        )?;
        d.set_item(
            "delay_at_limit",
            PyArray1::from_vec(py, flag(&|m| m.delay_at_limit)),
        )?;
        d.set_item("nominal_settles", t.nominal_settles)?;
        d.set_item("criterion", &t.criterion)?;
        d.set_item("control_period_ms", t.control_period_ms)?;
        d.set_item("simulations", t.simulations)?;
        Ok(d)
    }

    /// Scores an (N, n) batch; returns a dict of arrays (see `quadtune.Evaluation`).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let rows = check_genes(x.as_array(), &self.bounds, &self.names)?;
        drop(x);
        let (detailed, set_costs) = py
            .detach(|| {
                let mut p = self
                    .inner
                    .lock()
                    .map_err(|_| anyhow::anyhow!("an earlier evaluation panicked"))?;
                let d = p.evaluate_detailed(&rows)?;
                let set = p.set_costs(&d);
                Ok::<_, anyhow::Error>((d, set))
            })
            .map_err(anyhow_error)?;
        let (n, s) = (rows.len(), self.set_len);
        let mut score = vec![f64::NAN; n];
        let mut diverged = vec![true; n];
        let mut obj = Array2::<f64>::from_elem((n, 2), f64::NAN);
        let mut violation = vec![0.0; n];
        let mut opi = vec![f64::NAN; n];
        let mut itae = Array2::<f64>::from_elem((n, 6), f64::NAN);
        let mut usqr = Array2::<f64>::from_elem((n, 6), f64::NAN);
        let mut inst_opi = Array2::<f64>::from_elem((n, s), f64::NAN);
        let mut inst_itae = Array3::<f64>::from_elem((n, s, 6), f64::NAN);
        let mut inst_usqr = Array3::<f64>::from_elem((n, s, 6), f64::NAN);
        let mut inst_div = Array2::<bool>::from_elem((n, s), true);
        let mut infeasibility = vec![0.0; n];
        let mut feasible = vec![false; n];
        // The step-response characteristics per instance (NaN where not measured, inf for a
        // time never reached), and their worst over the instances.
        let mut inst_char: Vec<Array3<f64>> = (0..CHARACTERISTICS.len())
            .map(|_| Array3::from_elem((n, s, 4), f64::NAN))
            .collect();
        let mut inst_max_u = Array3::<f64>::from_elem((n, s, 6), f64::NAN);
        let mut inst_sat = Array2::<f64>::from_elem((n, s), f64::NAN);
        for (i, f) in detailed.fitness.iter().enumerate() {
            score[i] = f.value;
            diverged[i] = f.diverged;
            violation[i] = f.violation;
            infeasibility[i] = f.infeasibility;
            feasible[i] = f.feasible();
            if let Some(j) = f.objectives {
                obj[[i, 0]] = j[0];
                obj[[i, 1]] = j[1];
            }
        }
        for (k, (&i, a)) in detailed.simulated.iter().zip(&set_costs).enumerate() {
            opi[i] = a.opi;
            for x in 0..6 {
                itae[[i, x]] = a.itae[x];
                usqr[[i, x]] = a.usqr[x];
            }
            for (r, c) in detailed.set_runs(k).iter().enumerate() {
                inst_opi[[i, r]] = c.opi;
                inst_div[[i, r]] = c.diverged;
                if let Some(resp) = &c.response {
                    for a in 0..4 {
                        for (k, v) in characteristics(&resp.axes[a]).iter().enumerate() {
                            inst_char[k][[i, r, a]] = *v;
                        }
                    }
                    for x in 0..6 {
                        inst_max_u[[i, r, x]] = resp.max_control[x];
                    }
                    inst_sat[[i, r]] = resp.saturated_fraction;
                }
                for x in 0..6 {
                    inst_itae[[i, r, x]] = c.itae[x];
                    inst_usqr[[i, r, x]] = c.usqr[x];
                }
            }
        }
        let d = PyDict::new(py);
        d.set_item("score", PyArray1::from_vec(py, score))?;
        d.set_item("opi", PyArray1::from_vec(py, opi))?;
        d.set_item("objectives", obj.into_pyarray(py))?;
        d.set_item("itae", itae.into_pyarray(py))?;
        d.set_item("usqr", usqr.into_pyarray(py))?;
        d.set_item("diverged", PyArray1::from_vec(py, diverged))?;
        d.set_item("violation", PyArray1::from_vec(py, violation))?;
        d.set_item("instance_opi", inst_opi.into_pyarray(py))?;
        d.set_item("instance_itae", inst_itae.into_pyarray(py))?;
        d.set_item("instance_usqr", inst_usqr.into_pyarray(py))?;
        d.set_item("instance_diverged", inst_div.into_pyarray(py))?;
        d.set_item("infeasibility", PyArray1::from_vec(py, infeasibility))?;
        d.set_item("feasible", PyArray1::from_vec(py, feasible))?;
        for (name, a) in CHARACTERISTICS.iter().zip(inst_char) {
            d.set_item(*name, worst_over_instances(&a).into_pyarray(py))?;
            d.set_item(format!("instance_{name}"), a.into_pyarray(py))?;
        }
        d.set_item(
            "max_control",
            worst_over_instances(&inst_max_u).into_pyarray(py),
        )?;
        d.set_item("instance_max_control", inst_max_u.into_pyarray(py))?;
        let sat = inst_sat.map_axis(numpy::ndarray::Axis(1), |row| worst(row.iter().copied()));
        d.set_item("saturated_fraction", sat.into_pyarray(py))?;
        d.set_item("instance_saturated_fraction", inst_sat.into_pyarray(py))?;
        Ok(d)
    }
}

/// The characteristics of `Evaluation`, per axis x, y, z, psi: the requirement keys of an
/// axis but the per-loop `max_control` (AXIS_KEYS ends with it).
const CHARACTERISTICS: &[&str] = AXIS_KEYS.split_last().expect("keys").1;

/// One axis' characteristics in [`CHARACTERISTICS`] order: NaN for a step figure of an axis
/// not stepped, inf for a time never reached.
fn characteristics(a: &quadtune::sim::response::AxisResponse) -> [f64; 7] {
    let step = |f: fn(&quadtune::sim::response::StepInfo) -> Option<f64>| {
        a.step.map_or(f64::NAN, |s| f(&s).unwrap_or(f64::INFINITY))
    };
    [
        step(|s| Some(s.overshoot_pct)),
        step(|s| Some(s.undershoot_pct)),
        step(|s| s.settling_s),
        step(|s| s.rise_s),
        a.final_error,
        a.max_error,
        a.rms_error,
    ]
}

/// The largest value that is not NaN (NaN when all are).
fn worst(values: impl Iterator<Item = f64>) -> f64 {
    values
        .filter(|v| !v.is_nan())
        .fold(f64::NAN, |a, b| if a.is_nan() || b > a { b } else { a })
}

/// (N, S, K) -> (N, K): the worst over the instances.
fn worst_over_instances(a: &Array3<f64>) -> Array2<f64> {
    let (n, s, k) = a.dim();
    Array2::from_shape_fn((n, k), |(i, j)| worst((0..s).map(|r| a[[i, r, j]])))
}

pub(crate) fn bounds_array(b: &Bounds) -> Array2<f64> {
    Array2::from_shape_fn(
        (b.len(), 2),
        |(i, k)| if k == 0 { b.lo(i) } else { b.hi(i) },
    )
}
