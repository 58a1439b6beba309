//! Why the GPU path failed: no context, a kernel that does not compile, a lost or failing
//! device, a readback that did not complete, or outputs the kernel did not finish.
//!
//! Where a wgpu error lies underneath, it is the variant's [`source`](std::error::Error::source)
//! and the variant's own message does not repeat it: print the chain (`anyhow`'s `{:#}`, or
//! [`WithSources`]) to see both.

use super::context::ContextError;
use super::kernel::Variant;
use crate::model::scenario::Scenario;

/// A failure of the GPU evaluator or its context.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    /// No adapter, or no device on it.
    #[error(transparent)]
    Context(#[from] ContextError),
    /// The WGSL module or its layout failed validation (`variant: None`), or the pipeline of a
    /// variant did not build.
    #[error(
        "the evaluation shader (shaders/*.wgsl) does not compile{}",
        variant.map(|v| format!(" for {v:?}")).unwrap_or_default()
    )]
    ShaderCompile {
        variant: Option<Variant>,
        #[source]
        source: WgpuError,
    },
    /// The device was lost (its callback's reason and message).
    #[error("device lost on {adapter}: {message}")]
    DeviceLost { adapter: String, message: String },
    /// The device reported errors that no error scope captured.
    #[error("device error on {adapter}: {}", errors.join("; "))]
    Uncaptured {
        adapter: String,
        errors: Vec<String>,
    },
    /// The evaluation's commands (buffer writes, dispatches, copies) failed validation.
    #[error("the device rejected the evaluation's commands")]
    Dispatch {
        #[source]
        source: WgpuError,
    },
    /// Waiting for the submitted work failed.
    #[error("waiting for the device")]
    Poll {
        #[source]
        source: wgpu::PollError,
    },
    /// Mapping the staging buffer for reading failed.
    #[error("reading results back: mapping the staging buffer failed")]
    Map {
        #[source]
        source: wgpu::BufferAsyncError,
    },
    /// The map callback was dropped without reporting.
    #[error("reading results back: the map callback never ran")]
    MapCallbackLost,
    /// The mapped staging buffer could not be viewed.
    #[error("reading results back: the mapped range cannot be read")]
    MappedRange {
        #[source]
        source: wgpu::MapRangeError,
    },
    /// An output still holds the poison written before the run: the kernel never wrote it.
    #[error(
        "output of genome {genome} on instance {instance} ({}) was not written by the shader \
         (still poisoned)",
        scenario.name()
    )]
    Unwritten {
        genome: usize,
        instance: usize,
        scenario: Scenario,
    },
    /// Fewer dispatches reached an output than were submitted.
    #[error(
        "genome {genome} on instance {instance} ({}): {ran} of {expected} dispatches ran",
        scenario.name()
    )]
    MissingDispatches {
        genome: usize,
        instance: usize,
        scenario: Scenario,
        ran: u32,
        expected: u32,
    },
    /// An output's sample count is not the run's: the shader loop was cut short.
    #[error(
        "step mismatch: genome {genome} on instance {instance} ({}) took {samples} samples, \
         expected {} ({steps} steps{}); the shader loop was cut short (lavapipe stops loops \
         after {} iterations; samples_per_dispatch = {samples_per_dispatch})",
        scenario.name(),
        steps + 1,
        if *diverged { ", diverged" } else { "" },
        super::kernel::LAVAPIPE_LOOP_LIMIT
    )]
    StepMismatch {
        genome: usize,
        instance: usize,
        scenario: Scenario,
        samples: u32,
        steps: u32,
        diverged: bool,
        samples_per_dispatch: u32,
    },
}

/// A wgpu error as a [`GpuError`]'s source. wgpu's validation and internal errors already
/// spell out their whole source tree in their message, so this one ends the chain there
/// (printing the chain would list that tree twice); out-of-memory errors, whose message is
/// bare, keep their source.
#[derive(Debug)]
pub struct WgpuError(pub wgpu::Error);

impl std::fmt::Display for WgpuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for WgpuError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.0 {
            wgpu::Error::OutOfMemory { .. } => std::error::Error::source(&self.0),
            _ => None,
        }
    }
}

/// Displays an error followed by each of its sources, joined with ": ".
pub struct WithSources<'a>(pub &'a (dyn std::error::Error + 'static));

impl std::fmt::Display for WithSources<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)?;
        let mut next = self.0.source();
        while let Some(e) = next {
            write!(f, ": {e}")?;
            next = e.source();
        }
        Ok(())
    }
}
