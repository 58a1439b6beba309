//! The tuned controller as source code for the vehicle: what is exported (the gains, the
//! reading, the rotor limits and the control period of one configuration) and the checks
//! that refuse what a fixed-step controller cannot express. The C99 text is in [`c`].
//!
//! ```
//! use quadtune::config::Config;
//! use quadtune::export::{generate, ControllerSpec, Language, Precision, Provenance};
//!
//! let cfg = Config::default();
//! let provenance = Provenance { config: "built-in default".into(), source: "[gains]".into() };
//! let spec = ControllerSpec::new(
//!     &cfg.physics(),
//!     &cfg.gains,
//!     &cfg.instances(),
//!     Precision::Float,
//!     provenance,
//! )?;
//! let files = generate(&spec, Language::C);
//! assert_eq!(files[0].0, "qt_controller.h");
//! assert!(files[1].1.contains("void qt_step(qt_state *s, const qt_measurement *m"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod c;

use crate::choice::choice;
use crate::field::FieldError;
use crate::instances::Instance;
use crate::model::controller::Gains;
use crate::sim::physics::{ControlUpdate, Physics};
use serde::{Deserialize, Serialize};

/// The number type of the generated code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    Float,
    Double,
}

choice!(Precision, "precision", { Float => "float", Double => "double" });

/// The language of the generated code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Language {
    C,
}

choice!(Language, "language", { C => "c" });

/// Where the gains come from, named in the generated file's header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Provenance {
    /// The configuration file (or "built-in default") and its overrides.
    pub config: String,
    /// The run or file the gains were taken from.
    pub source: String,
}

/// One controller to export: everything the generated code bakes in.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    pub physics: Physics,
    pub gains: Gains,
    /// The controller's period, s (sim.dt times the instances' control stride).
    pub period: f64,
    pub precision: Precision,
    pub provenance: Provenance,
}

impl ControllerSpec {
    /// The spec of a configuration's controller, run at the period its instances share.
    /// Refuses a reading that has no fixed-step form, and instances whose control periods
    /// differ (the error names the field).
    pub fn new(
        physics: &Physics,
        gains: &Gains,
        instances: &[Instance],
        precision: Precision,
        provenance: Provenance,
    ) -> Result<Self, FieldError> {
        physics.validate()?;
        gains.validate()?;
        if physics.reading.control_update != ControlUpdate::Zoh {
            return Err(FieldError(format!(
                "reading.control_update = \"{}\" cannot be exported: it evaluates the \
                 controller inside the integrator's RK4 stages, with its integrals as ODE \
                 states; the exported controller is a fixed-step one (allowed: \"zoh\")",
                physics.reading.control_update.name()
            )));
        }
        let dt = physics.sim.dt;
        let stride = control_stride(instances, dt)?;
        Ok(ControllerSpec {
            physics: *physics,
            gains: *gains,
            period: dt * stride as f64,
            precision,
            provenance,
        })
    }
}

/// The control stride every instance shares (1 without instances or `control_period`).
fn control_stride(instances: &[Instance], dt: f64) -> Result<u32, FieldError> {
    let Some(first) = instances.first() else {
        return Ok(1);
    };
    let stride = first.control_stride(dt);
    match instances
        .iter()
        .position(|i| i.control_stride(dt) != stride)
    {
        None => Ok(stride),
        Some(k) => Err(FieldError(format!(
            "scenarios.instances[{k}].control_period = {:?} differs from instance 0's {:?}: \
             one exported controller runs at one period (export from a configuration whose \
             instances share control_period)",
            instances[k].control_period, first.control_period
        ))),
    }
}

/// Generated files: (file name, text).
pub type Files = Vec<(String, String)>;

/// The controller's source files in `language`.
pub fn generate(spec: &ControllerSpec, language: Language) -> Files {
    match language {
        Language::C => c::generate(spec),
    }
}

/// Writes the generated files into `dir` (created when missing); returns their paths.
pub fn write(
    spec: &ControllerSpec,
    language: Language,
    dir: &std::path::Path,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    generate(spec, language)
        .into_iter()
        .map(|(name, text)| {
            let p = dir.join(name);
            std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?;
            Ok(p)
        })
        .collect()
}
