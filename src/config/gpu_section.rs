//! GPU settings (the `[gpu]` section): which adapters the GPU evaluator runs on.

use crate::field::FieldError;
use crate::gpu::select::AdapterSelection;
use serde::{Deserialize, Serialize};

/// The `[gpu]` section of the configuration.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpuConfig {
    /// The adapters `--backend gpu` (and `auto`, hardware ones only) evaluates on: `"all"`,
    /// a count N (the N best; 1, the default, is one adapter), or a list of adapter indices
    /// (as `quadtune-gpu info` numbers them) and name parts, e.g. `"0,1"`. With more than one,
    /// each gets its own device and queue, and every batch is split among them by their
    /// measured throughput (`--adapters` on the command line).
    pub adapters: AdapterSelection,
}

impl GpuConfig {
    /// Whether every setting is the default (the section is then left out of dumps).
    pub fn is_default(&self) -> bool {
        *self == GpuConfig::default()
    }

    /// Checks every field; the error names the field and the allowed values.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.adapters.validate()
    }
}
