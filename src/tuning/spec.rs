//! A tuning run as a command describes it: the configuration, the `[tune]` settings given
//! on top (the command line's flags, the Python package's keywords), the GPU adapters and
//! the run directory. [`RunSpec::resolve`] applies every rule they share and validates
//! once, so `quadtune-gpu tune` and `quadtune.tune` resolve the same settings alike.

use super::problem::State;
use super::rundir::{self, files};
use crate::config::spec::{ConfigSpec, Source};
use crate::config::tune_section::NO_GENERATION_LIMIT;
use crate::config::Config;
use crate::evaluator::Backend;
use crate::gpu::AdapterSelection;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// `[tune]` settings given over a configuration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TuneSettings {
    /// `[tune]` fields by name (without `tune.`), applied in order after the
    /// configuration's own overrides.
    pub fields: Vec<(String, toml::Value)>,
    /// Individuals per generation of the chosen optimiser: `tune.population` (GA),
    /// `tune.nsga2_population` or `tune.cmaes_population` (`--population`).
    pub population: Option<usize>,
}

/// Keywords that name a `[tune]` field by another name (the command line's flag).
const ALIASES: [(&str, &str); 1] = [("time_budget", "time_budget_s")];

impl TuneSettings {
    /// Adds a `[tune]` field (or the flag name of one, such as `time_budget`).
    pub fn set(&mut self, name: &str, value: toml::Value) {
        let name = ALIASES
            .iter()
            .find(|(flag, _)| *flag == name)
            .map_or(name, |(_, field)| field);
        self.fields.push((name.to_string(), value));
    }

    /// Adds a `[tune]` field from any value TOML writes (a flag's typed value).
    pub fn set_value<T: serde::Serialize>(&mut self, name: &str, value: &T) -> anyhow::Result<()> {
        let v = toml::Value::try_from(value)
            .with_context(|| format!("tune.{name}: not a value the configuration holds"))?;
        self.set(name, v);
        Ok(())
    }

    fn given(&self, name: &str) -> bool {
        self.fields.iter().any(|(k, _)| k == name)
    }

    /// `cfg` with the settings applied, not validated. `population` lands on the chosen
    /// optimiser's key, and may not contradict a setting of that key; an evaluation budget
    /// given without `generations` lifts the generation limit.
    pub fn apply(&self, cfg: &Config) -> anyhow::Result<Config> {
        let values: Vec<(String, toml::Value)> = self
            .fields
            .iter()
            .map(|(k, v)| (format!("tune.{k}"), v.clone()))
            .collect();
        let mut cfg = if values.is_empty() {
            cfg.clone()
        } else {
            cfg.overridden(&values)?
        };
        let t = &mut cfg.tune;
        if let Some(p) = self.population {
            let (key, configured) = t.population_field();
            let field = key.trim_start_matches("tune.");
            anyhow::ensure!(
                !self.given(field) || configured == p,
                "population {p} and {field} {configured} both set {key}; give one"
            );
            t.set_optimizer_population(p);
        }
        if self.given("max_evaluations") && t.max_evaluations > 0 && !self.given("generations") {
            t.generations = NO_GENERATION_LIMIT;
        }
        Ok(cfg)
    }
}

/// Refuses GPU adapters chosen for a backend that does not read them.
pub fn check_adapters_backend(adapters: &AdapterSelection, backend: Backend) -> anyhow::Result<()> {
    if let Backend::Cpu | Backend::Reference = backend {
        anyhow::bail!(
            "adapters {adapters} applies to backend gpu or auto, not {}",
            backend.name()
        );
    }
    Ok(())
}

/// A tuning run's settings, before they are resolved.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSpec {
    /// The configuration (for a resumed run, its overrides over the run's config.toml).
    pub config: ConfigSpec,
    pub tune: TuneSettings,
    /// `gpu.adapters` (`--adapters`): only for the gpu and auto backends.
    pub adapters: Option<AdapterSelection>,
    /// The run directory of a fresh run.
    pub out: Option<PathBuf>,
    /// The run directory to continue from its checkpoint.
    pub resume: Option<PathBuf>,
}

/// A resolved run: its configuration and directory.
#[derive(Debug, Clone)]
pub struct ResolvedRun {
    pub config: Config,
    /// The run directory (none when a fresh run was given no `out`).
    pub dir: Option<PathBuf>,
    /// Whether the run continues from the checkpoint in `dir`.
    pub resumed: bool,
}

impl RunSpec {
    /// Sets one of `tune`'s keywords (the Python package's, named as the command line's
    /// flags): `vehicle` (a preset or vehicle file), `dt`, `horizon`, `gains` (a gains file), `population`, `adapters`, or a
    /// `[tune]` field. A value of the wrong kind is an error naming the keyword.
    pub fn set_keyword(&mut self, name: &str, value: toml::Value) -> anyhow::Result<()> {
        use toml::Value;
        let number = |v: &Value| match v {
            Value::Float(f) => Some(*f),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        let wrong = |want: &str| anyhow::anyhow!("{name} = {value}: expected {want}");
        match name {
            "dt" => self.config.dt = Some(number(&value).ok_or_else(|| wrong("a number"))?),
            "horizon" => {
                self.config.horizon = Some(number(&value).ok_or_else(|| wrong("a number"))?)
            }
            "vehicle" => match &value {
                Value::String(v) => self.config.vehicle = Some(v.clone()),
                _ => return Err(wrong("a preset name or the path of a vehicle file")),
            },
            "gains" => match &value {
                Value::String(p) => self.config.gains = Some(p.into()),
                _ => return Err(wrong("the path of a gains file")),
            },
            "population" => match &value {
                Value::Integer(i) if *i >= 0 => self.tune.population = Some(*i as usize),
                _ => return Err(wrong("an integer >= 0")),
            },
            "adapters" => {
                let text = match &value {
                    Value::String(s) => s.clone(),
                    Value::Integer(i) => i.to_string(),
                    _ => return Err(wrong("all, a count N, or indices / names, e.g. \"0,1\"")),
                };
                self.adapters = Some(text.parse().map_err(|e: crate::field::FieldError| {
                    anyhow::anyhow!("adapters = {value}: {}", e.0)
                })?);
            }
            _ => self.tune.set(name, value),
        }
        Ok(())
    }

    /// The run's configuration (`builtin` when the spec names none) and directory. A resumed
    /// run starts from its config.toml and may change only what a resume can
    /// ([`rundir::check_resume_compatible`]).
    pub fn resolve(&self, builtin: &str) -> anyhow::Result<ResolvedRun> {
        match &self.resume {
            Some(dir) => {
                anyhow::ensure!(
                    self.config.source == Source::Builtin && self.out.is_none(),
                    "resume continues the run in its directory with its config.toml: give \
                     neither config nor out"
                );
                let path = dir.join(files::CONFIG);
                let saved = Config::load(&path)
                    .with_context(|| format!("resume {}: no run there", dir.display()))?;
                let spec = ConfigSpec {
                    source: Source::File(path),
                    ..self.config.clone()
                };
                let config = self.apply(&spec, builtin)?;
                rundir::check_resume_compatible(&saved, &config)?;
                Ok(ResolvedRun {
                    config,
                    dir: Some(dir.clone()),
                    resumed: true,
                })
            }
            None => Ok(ResolvedRun {
                config: self.apply(&self.config, builtin)?,
                dir: self.out.clone(),
                resumed: false,
            }),
        }
    }

    fn apply(&self, spec: &ConfigSpec, builtin: &str) -> anyhow::Result<Config> {
        let mut cfg = self.tune.apply(&spec.apply(&spec.base(builtin)?)?)?;
        if let Some(a) = &self.adapters {
            check_adapters_backend(a, cfg.tune.backend)?;
            cfg.gpu.adapters = a.clone();
        }
        cfg.validate()?;
        super::filter::settings(&cfg)?;
        Ok(cfg)
    }
}

impl ResolvedRun {
    /// The state the run starts from in `dir` (its [`ResolvedRun::dir`], or the caller's
    /// default): a resumed run's checkpoint; none for a fresh run, whose directory must not
    /// hold a run already.
    pub fn start_state(&self, dir: &Path) -> anyhow::Result<Option<State>> {
        if self.resumed {
            return Ok(Some(rundir::load_checkpoint(dir)?));
        }
        anyhow::ensure!(
            !dir.join(files::CHECKPOINT).exists(),
            "{} already holds a run: continue it with resume {0}, or pick another out",
            dir.display()
        );
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TUNE_DEFAULT;

    fn spec(fields: &[(&str, toml::Value)], population: Option<usize>) -> RunSpec {
        let mut s = RunSpec::default();
        for (k, v) in fields {
            s.tune.set(k, v.clone());
        }
        s.tune.population = population;
        s
    }

    fn int(v: i64) -> toml::Value {
        toml::Value::Integer(v)
    }

    fn text(v: &str) -> toml::Value {
        toml::Value::String(v.into())
    }

    #[test]
    fn population_lands_on_the_chosen_optimisers_key() {
        for (kind, want) in [
            ("ga", [24, 0, 0]),
            ("nsga2", [0, 24, 0]),
            ("cmaes", [0, 0, 24]),
        ] {
            let cfg = spec(&[("optimizer", text(kind))], Some(24))
                .resolve(TUNE_DEFAULT)
                .unwrap()
                .config;
            let t = &cfg.tune;
            let d = Config::from_toml_str(TUNE_DEFAULT, "d").unwrap().tune;
            let got = [t.population, t.nsga2_population, t.cmaes_population];
            let base = [d.population, d.nsga2_population, d.cmaes_population];
            for i in 0..3 {
                assert_eq!(
                    got[i],
                    if want[i] > 0 { want[i] } else { base[i] },
                    "{kind}"
                );
            }
        }
    }

    #[test]
    fn population_and_its_key_must_agree() {
        for kind in ["ga", "nsga2", "cmaes"] {
            let key = match kind {
                "ga" => "population",
                "nsga2" => "nsga2_population",
                _ => "cmaes_population",
            };
            let fields = [("optimizer", text(kind)), (key, int(10))];
            let e = spec(&fields, Some(8)).resolve(TUNE_DEFAULT).unwrap_err();
            let msg = format!("{e:#}");
            assert!(
                msg.contains("population 8") && msg.contains(&format!("{key} 10")),
                "{msg}"
            );
            let same = spec(&fields, Some(10)).resolve(TUNE_DEFAULT).unwrap();
            assert_eq!(same.config.tune.population_field().1, 10);
        }
    }

    #[test]
    fn an_evaluation_budget_alone_lifts_the_generation_limit() {
        let lifted = spec(&[("max_evaluations", int(100))], None);
        let t = lifted.resolve(TUNE_DEFAULT).unwrap().config.tune;
        assert_eq!(t.generations, NO_GENERATION_LIMIT);
        let both = spec(
            &[("max_evaluations", int(100)), ("generations", int(4))],
            None,
        );
        assert_eq!(
            both.resolve(TUNE_DEFAULT).unwrap().config.tune.generations,
            4
        );
        let zero = spec(&[("max_evaluations", int(0))], None);
        let d = Config::from_toml_str(TUNE_DEFAULT, "d")
            .unwrap()
            .tune
            .generations;
        assert_eq!(
            zero.resolve(TUNE_DEFAULT).unwrap().config.tune.generations,
            d
        );
    }

    #[test]
    fn the_flag_name_of_a_field_is_that_field() {
        let s = spec(&[("time_budget", toml::Value::Float(12.5))], None);
        assert_eq!(
            s.resolve(TUNE_DEFAULT).unwrap().config.tune.time_budget_s,
            12.5
        );
    }

    #[test]
    fn settings_are_validated_once_all_are_in() {
        // A population under 2 set and then raised is not an error; one left there is.
        let mut s = spec(&[("population", int(1))], None);
        s.config.set = vec!["tune.population=1".into()];
        s.tune.set("population", int(6));
        assert_eq!(s.resolve(TUNE_DEFAULT).unwrap().config.tune.population, 6);
        let e = spec(&[("population", int(1))], None)
            .resolve(TUNE_DEFAULT)
            .unwrap_err();
        assert!(format!("{e:#}").contains("tune.population = 1"), "{e:#}");
    }

    #[test]
    fn adapters_need_a_gpu_backend() {
        let mut s = spec(&[("backend", text("cpu"))], None);
        s.adapters = Some(AdapterSelection::All);
        let e = s.resolve(TUNE_DEFAULT).unwrap_err();
        assert!(format!("{e:#}").contains("not cpu"), "{e:#}");
        let mut s = spec(&[("backend", text("gpu"))], None);
        s.adapters = Some(AdapterSelection::All);
        let cfg = s.resolve(TUNE_DEFAULT).unwrap().config;
        assert_eq!(cfg.gpu.adapters, AdapterSelection::All);
    }

    #[test]
    fn keywords_fill_the_fields_their_flags_do() {
        let mut by_keyword = RunSpec::default();
        for (k, v) in [
            ("dt", toml::Value::Float(0.002)),
            ("horizon", int(2)),
            ("population", int(12)),
            ("time_budget", toml::Value::Float(30.0)),
            ("backend", text("gpu")),
            ("adapters", text("all")),
        ] {
            by_keyword.set_keyword(k, v).unwrap();
        }
        let mut by_field = RunSpec {
            adapters: Some(AdapterSelection::All),
            ..Default::default()
        };
        by_field.config.dt = Some(0.002);
        by_field.config.horizon = Some(2.0);
        by_field.tune.population = Some(12);
        by_field.tune.set_value("time_budget_s", &30.0).unwrap();
        by_field.tune.set_value("backend", &Backend::Gpu).unwrap();
        assert_eq!(by_keyword, by_field);
        let e = RunSpec::default()
            .set_keyword("population", text("many"))
            .unwrap_err();
        assert!(e.to_string().contains("population = \"many\""), "{e}");
    }

    #[test]
    fn a_resume_names_neither_config_nor_out() {
        let s = RunSpec {
            resume: Some("runs/x".into()),
            out: Some("runs/y".into()),
            ..Default::default()
        };
        let e = s.resolve(TUNE_DEFAULT).unwrap_err();
        assert!(e.to_string().contains("give neither config nor out"), "{e}");
    }
}
