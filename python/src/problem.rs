//! `Problem`: the tuner's scored problem over numpy arrays.

use crate::{anyhow_error, value_error, ConfigSource, TUNE_CONFIG};
use numpy::ndarray::{Array2, Array3, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadtune::config::Config;
use quadtune::evaluator::{
    auto_context, make_evaluator, Backend, Evaluator, GpuEvaluator, GpuOptions, LanesEvaluator,
};
use quadtune::optim::{Bounds, Problem as _};
use quadtune::tuning::problem::{GenomeMap, QuadProblem};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The backend names `backend=` takes.
pub(crate) const BACKENDS: [&str; 4] = ["auto", "gpu", "cpu", "reference"];

pub(crate) fn parse_backend(name: &str) -> PyResult<Backend> {
    Ok(match name {
        "auto" => Backend::Auto,
        "gpu" => Backend::Gpu,
        "cpu" => Backend::Cpu,
        "reference" => Backend::Reference,
        _ => {
            return Err(PyValueError::new_err(format!(
                "backend = {name:?}: expected one of {}",
                BACKENDS.join(", ")
            )))
        }
    })
}

/// The evaluator of a backend and why it was chosen (for `auto`, the words of
/// `quadtune-gpu info`: the hardware adapter, or the lanes and the reason there is none).
pub(crate) fn evaluator_for(
    backend: Backend,
    threads: usize,
) -> PyResult<(Box<dyn Evaluator + Send>, String)> {
    if backend != Backend::Auto {
        let ev = make_evaluator(backend, threads).map_err(value_error)?;
        let why = format!("backend ({}): {}", backend_name(backend), ev.name());
        return Ok((ev, why));
    }
    // As make_evaluator(Auto): bad GPU options are the caller's error; no usable hardware
    // adapter falls back to the CPU lanes.
    let options = GpuOptions::from_env().map_err(value_error)?;
    let gpu = auto_context().map_err(|e| e.to_string()).and_then(|ctx| {
        let summary = ctx.summary.to_string();
        GpuEvaluator::new(Arc::new(ctx), options)
            .map(|g| (g, summary))
            .map_err(|e| e.to_string())
    });
    match gpu {
        Ok((g, summary)) => Ok((
            Box::new(g),
            format!("backend (auto): gpu (f32) on {summary}"),
        )),
        Err(e) => {
            let cpu = LanesEvaluator::new(threads).map_err(value_error)?;
            let why = format!("backend (auto): {} -- {e}", cpu.name());
            Ok((Box::new(cpu), why))
        }
    }
}

pub(crate) fn backend_name(b: Backend) -> &'static str {
    match b {
        Backend::Auto => "auto",
        Backend::Gpu => "gpu",
        Backend::Cpu => "cpu",
        Backend::Reference => "reference",
    }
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
fn describe(path: Option<&PathBuf>, text: bool, set: &[String]) -> String {
    let mut s = match (path, text) {
        (Some(p), _) => p.display().to_string(),
        (None, true) => "a TOML text (quadtune.Problem)".to_string(),
        (None, false) => "built-in default (configs/default.toml)".to_string(),
    };
    if !set.is_empty() {
        s += &format!(" with {}", set.join(", "));
    }
    s
}

#[pymethods]
impl Problem {
    #[new]
    #[pyo3(signature = (path=None, text=None, set=None, backend=None))]
    fn new(
        path: Option<PathBuf>,
        text: Option<String>,
        set: Option<Vec<String>>,
        backend: Option<&str>,
    ) -> PyResult<Self> {
        let src = ConfigSource::new(path, text, set);
        let cfg = src.resolve(TUNE_CONFIG, &[])?;
        let source = describe(src.path.as_ref(), src.text.is_some(), &src.set);
        let backend = match backend {
            Some(b) => parse_backend(b)?,
            None => cfg.tune.backend,
        };
        let (ev, reason) = evaluator_for(backend, cfg.tune.cpu_threads)?;
        let evaluator = ev.name();
        let problem = QuadProblem::new(&cfg, ev);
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
        let g = crate::simulate::load_gains(&path)?;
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

    /// Scores an (N, n) batch; returns a dict of arrays (see `quadtune.Evaluation`).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let rows = check_genes(x.as_array(), &self.bounds, &self.names)?;
        drop(x);
        let detailed = py
            .detach(|| {
                let mut p = self
                    .inner
                    .lock()
                    .map_err(|_| anyhow::anyhow!("an earlier evaluation panicked"))?;
                p.evaluate_detailed(&rows)
            })
            .map_err(anyhow_error)?;
        let t = &self.cfg.tune;
        let (n, s, runs) = (rows.len(), self.set_len, self.runs);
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
        for (i, f) in detailed.fitness.iter().enumerate() {
            score[i] = f.value;
            diverged[i] = f.diverged;
            violation[i] = f.violation;
            if let Some(j) = f.objectives {
                obj[[i, 0]] = j[0];
                obj[[i, 1]] = j[1];
            }
        }
        // One buffer for the aggregates (no allocation per row).
        let mut buf: Vec<f64> = Vec::with_capacity(s);
        let mut agg = |v: &mut dyn Iterator<Item = f64>| {
            buf.clear();
            buf.extend(v);
            t.aggregate.of(&buf, t.cvar_alpha)
        };
        for (k, &i) in detailed.simulated.iter().enumerate() {
            let set = &detailed.costs[k * runs..k * runs + s];
            opi[i] = agg(&mut set.iter().map(|c| c.opi));
            for a in 0..6 {
                itae[[i, a]] = agg(&mut set.iter().map(|c| c.itae[a]));
                usqr[[i, a]] = agg(&mut set.iter().map(|c| c.usqr[a]));
            }
            for (r, c) in set.iter().enumerate() {
                inst_opi[[i, r]] = c.opi;
                inst_div[[i, r]] = c.diverged;
                for a in 0..6 {
                    inst_itae[[i, r, a]] = c.itae[a];
                    inst_usqr[[i, r, a]] = c.usqr[a];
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
        Ok(d)
    }
}

pub(crate) fn bounds_array(b: &Bounds) -> Array2<f64> {
    Array2::from_shape_fn(
        (b.len(), 2),
        |(i, k)| if k == 0 { b.lo(i) } else { b.hi(i) },
    )
}
