//! wgpu plumbing for the GPU evaluator: the context (created once), the kernel
//! (`shaders/*.wgsl`) and the host twins of the shader's structs.
//! The evaluator itself is [`crate::evaluator::GpuEvaluator`].

pub mod context;
pub mod error;
pub mod kernel;
pub mod layout;
pub mod select;

pub use context::{list_adapters, AdapterPolicy, AdapterSummary, ContextError, GpuContext};
pub use error::GpuError;
pub use select::{open_adapters, AdapterSelection, ChosenAdapter};

use std::sync::{Arc, OnceLock};

/// The shared context for the GPU-path tests: `Some` when an adapter (software included)
/// exists; otherwise `None` with a printed reason, or a panic when the `CI` environment
/// variable is set (CI must not skip the GPU path silently).
#[doc(hidden)]
pub fn test_context(test: &str) -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, ContextError>> = OnceLock::new();
    let r = CTX.get_or_init(|| GpuContext::new(AdapterPolicy::Any).map(Arc::new));
    match r {
        Ok(c) => Some(c.clone()),
        Err(e) => {
            if std::env::var_os("CI").is_some() {
                panic!("{test}: CI is set and no GPU adapter is usable: {e}");
            }
            eprintln!("SKIPPED {test}: no GPU adapter ({e}); set CI=1 to make this a failure");
            None
        }
    }
}
