//! `quadtune._quadtune`: the compiled half of the `quadtune` Python package. The Rust
//! library does the work; this crate turns numpy arrays and Python values into its types
//! and back, releases the GIL around every simulation, and turns every error into a
//! `ValueError` that names the field or gene at fault.

mod optimizer;
mod problem;
mod simulate;
mod tune;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use quadtune::config::Config;
use std::path::PathBuf;

/// The configuration `tune` and `Problem` use when none is given (as `quadtune-gpu tune`).
pub(crate) const TUNE_CONFIG: &str = include_str!("../../configs/default.toml");
/// The configuration `simulate` uses when none is given (as `quadtune-gpu simulate`).
pub(crate) const SIMULATE_CONFIG: &str = include_str!("../../configs/paper-nlpid.toml");

/// A `ValueError` carrying an error's whole chain of causes.
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` from an `anyhow` error, with its causes ("a: b: c").
pub(crate) fn anyhow_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

/// Where a configuration comes from: a file, a TOML text, or the built-in one.
#[derive(Debug, Clone, Default)]
pub(crate) struct ConfigSource {
    pub path: Option<PathBuf>,
    pub text: Option<String>,
    /// `key=value` overrides, applied in order after the file (as `--set`).
    pub set: Vec<String>,
}

impl ConfigSource {
    pub fn new(path: Option<PathBuf>, text: Option<String>, set: Option<Vec<String>>) -> Self {
        ConfigSource {
            path,
            text,
            set: set.unwrap_or_default(),
        }
    }

    /// The base configuration (file, text or `builtin`), before the overrides.
    pub fn base(&self, builtin: &str) -> PyResult<Config> {
        match (&self.path, &self.text) {
            (Some(_), Some(_)) => Err(PyValueError::new_err(
                "config: give a path or a TOML text, not both",
            )),
            (Some(p), None) => Config::load(p).map_err(value_error),
            (None, Some(t)) => Config::from_toml_str(t, "(TOML text)").map_err(value_error),
            (None, None) => {
                Config::from_toml_str(builtin, "(built-in default)").map_err(value_error)
            }
        }
    }

    /// The base configuration with `extra` overrides first (the CLI's --dt and --horizon),
    /// then `set`, validated.
    pub fn resolve(&self, builtin: &str, extra: &[String]) -> PyResult<Config> {
        let base = self.base(builtin)?;
        let mut sets = extra.to_vec();
        sets.extend(self.set.iter().cloned());
        base.with_overrides(&sets).map_err(value_error)
    }
}

#[pymodule]
fn _quadtune(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TUNE_CONFIG", TUNE_CONFIG)?;
    m.add("SIMULATE_CONFIG", SIMULATE_CONFIG)?;
    m.add_class::<problem::Problem>()?;
    m.add_class::<optimizer::Optimizer>()?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(tune::tune, m)?)?;
    Ok(())
}
