//! What several test modules share: the GPU context of the GPU-path tests.

use quadtune::gpu::{AdapterPolicy, ContextError, GpuContext};
use std::sync::{Arc, OnceLock};

/// The shared context for the GPU-path tests: `Some` when an adapter (software included)
/// exists; otherwise `None` with a printed reason, or a panic when the `CI` environment
/// variable is set (CI must not skip the GPU path silently).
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
