//! Tuner settings (the `[tune]` section). Filled in by the GA module.

use serde::{Deserialize, Serialize};

/// The `[tune]` section of the configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TuneConfig {}

impl TuneConfig {
    pub fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}
