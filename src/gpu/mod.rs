//! wgpu plumbing for the GPU evaluator: the context (created once), the kernel
//! (`shaders/*.wgsl`, internal but for its dispatch limits) and the host twins of the shader's
//! structs. The evaluator itself is [`crate::evaluator::GpuEvaluator`].

pub mod context;
pub mod error;
// The kernel is the GPU evaluator's own; the integration tests (`testing`) reach into it.
#[cfg(feature = "testing")]
pub mod kernel;
#[cfg(not(feature = "testing"))]
pub(crate) mod kernel;
pub mod layout;
pub mod select;

pub use kernel::{
    loop_iterations_per_dispatch, DEFAULT_SAMPLES_PER_DISPATCH, LAVAPIPE_LOOP_LIMIT,
    MAX_SAMPLES_PER_DISPATCH,
};

pub use context::{list_adapters, AdapterPolicy, AdapterSummary, ContextError, GpuContext};
pub use error::GpuError;
pub use select::{open_adapters, AdapterSelection, ChosenAdapter};
