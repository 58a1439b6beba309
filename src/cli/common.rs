//! Flags shared by the commands that load a configuration.

use anyhow::Context;
use clap::Args;
use quadtune::choice::Choice;
use quadtune::config::Config;
use std::path::PathBuf;

/// Configuration source and overrides.
#[derive(Debug, Args, Clone, Default)]
pub struct ConfigArgs {
    /// TOML configuration file (default: the command's built-in one: configs/default.toml for
    /// tune, configs/paper-nlpid.toml for simulate and report).
    #[arg(long, short = 'c')]
    pub config: Option<PathBuf>,
    /// Override any config field: --set reading.thrust_feedforward=true (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Integration step, s (sim.dt).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Simulated time, s (sim.horizon).
    #[arg(long, allow_negative_numbers = true)]
    pub horizon: Option<f64>,
}

impl ConfigArgs {
    /// Loads the file (or the built-in default), then applies the flags and `--set`s in order.
    pub fn resolve(&self, builtin: &str) -> anyhow::Result<Config> {
        let base = match &self.config {
            Some(p) => Config::load(p)?,
            None => {
                Config::from_toml_str(builtin, "(built-in default)").context("built-in config")?
            }
        };
        let mut sets = Vec::new();
        if let Some(dt) = self.dt {
            sets.push(format!("sim.dt={dt:?}"));
        }
        if let Some(h) = self.horizon {
            sets.push(format!("sim.horizon={h:?}"));
        }
        sets.extend(self.set.iter().cloned());
        Ok(base.with_overrides(&sets)?)
    }
}

/// The clap parser of a [`Choice`]: its names as the possible values (listed in `--help` and
/// in the error for a wrong one).
pub fn choice<T: Choice + Clone>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(T::ALL.iter().map(|c| c.name()))
        .map(|name| T::from_name(&name).expect("clap admits only the listed names"))
}

/// The clap parser of `--adapters` (`gpu.adapters`' syntax; the error names the allowed
/// values).
pub fn adapters(s: &str) -> Result<quadtune::gpu::AdapterSelection, String> {
    s.parse().map_err(|e: quadtune::field::FieldError| e.0)
}

/// Refuses `--adapters` with a backend that does not read it.
pub fn check_adapters_backend(
    adapters: Option<&quadtune::gpu::AdapterSelection>,
    backend: quadtune::evaluator::Backend,
) -> anyhow::Result<()> {
    use quadtune::evaluator::Backend;
    if let (Some(a), Backend::Cpu | Backend::Reference) = (adapters, backend) {
        anyhow::bail!(
            "--adapters {a} applies to --backend gpu or auto, not {}",
            backend.name()
        );
    }
    Ok(())
}
