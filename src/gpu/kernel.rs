//! The evaluation kernel: the module of `shaders/*.wgsl` (joined into [`EVALUATE_WGSL`]) and
//! its bind-group layout, compiled once per context inside an error scope (a WGSL error is an
//! `Err`, not a panic), and one pipeline per [`Variant`], built when a dispatch first needs it.

use super::context::GpuContext;
use super::error::{GpuError, WgpuError};
use super::layout::{EnvelopeState, InstanceEntry, Output, Params, ResponseState, State};
use crate::model::scenario::Scenario;
use std::num::NonZeroU64;

/// Declares the kernel's source files, in the order they are joined.
macro_rules! kernel_sources {
    ($($file:literal),* $(,)?) => {
        /// The shader source (compiled into the binary): the files of `shaders/` joined, each
        /// the twin of a Rust module (`shaders/evaluate.wgsl` lists them).
        pub const EVALUATE_WGSL: &str =
            concat!($(include_str!(concat!("../../shaders/", $file))),*);

        /// The files joined into [`EVALUATE_WGSL`], in order: (name under `shaders/`, text).
        #[cfg(feature = "testing")]
        pub const EVALUATE_WGSL_FILES: &[(&str, &str)] =
            &[$(($file, include_str!(concat!("../../shaders/", $file)))),*];
    };
}

kernel_sources!(
    "evaluate.wgsl",
    "layout.wgsl",
    "numerics.wgsl",
    "controller.wgsl",
    "plant.wgsl",
    "philox.wgsl",
    "disturbance.wgsl",
    "scenario.wgsl",
    "cascade.wgsl",
    "step.wgsl",
    "response.wgsl",
    "envelope.wgsl",
);

/// Loop iterations one dispatch runs per invocation for `samples` samples: the sample loop is
/// the shader's only loop (model, controllers, RK4 and costs are written out on vec3s), and
/// it runs one extra iteration to find it is done.
pub const fn loop_iterations_per_dispatch(samples: u32) -> u32 {
    samples.saturating_add(1)
}

/// Mesa's lavapipe stops any shader loop after this many iterations per invocation (all loops
/// counted together) and returns plausible but wrong numbers.
pub const LAVAPIPE_LOOP_LIMIT: u32 = 65_535;
/// The default samples per dispatch: a quarter of lavapipe's limit.
pub const DEFAULT_SAMPLES_PER_DISPATCH: u32 = 16_384;
/// The largest samples per dispatch accepted: under half of lavapipe's limit.
pub const MAX_SAMPLES_PER_DISPATCH: u32 = 32_000;

const _: () =
    assert!(loop_iterations_per_dispatch(MAX_SAMPLES_PER_DISPATCH) < LAVAPIPE_LOOP_LIMIT / 2);

/// The paths a pipeline is compiled with (the shader's `override` constants). Both sides of a
/// branch cost their arithmetic wherever lanes run under masks (llvmpipe always; a GPU in a
/// diverging warp), so each dispatch runs the variant with only the paths its instances take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant {
    /// The controller at every RK4 stage (`control_update = "every-stage"`), else zoh.
    pub every_stage: bool,
    /// Some instance has a gust, turbulence, sensor noise or rotor limits.
    pub disturbed: bool,
    /// Some instance updates its controller every `stride > 1` steps.
    pub periodic: bool,
    /// Some instance flies the circle or the helix.
    pub curved: bool,
    /// Some instance flies the square.
    pub square: bool,
    /// The step-response accumulators (off with `Physics::response_off`).
    pub response: bool,
    /// Some instance has a loop gain other than 1 or a delay (`Instance::perturbs_loops`).
    pub perturbed: bool,
    /// The error envelope (`RunCosts::envelope`).
    pub envelope: bool,
}

/// The nominal zoh variant: no optional path, the response measured.
impl Default for Variant {
    fn default() -> Self {
        Variant {
            every_stage: false,
            disturbed: false,
            periodic: false,
            curved: false,
            square: false,
            response: true,
            perturbed: false,
            envelope: false,
        }
    }
}

impl Variant {
    const COUNT: usize = 256;

    /// The paths a dispatch of these instance rows takes (the response measured; the
    /// envelope with loop gains or delays, the margin search's batches).
    pub fn for_instances(every_stage: bool, entries: &[InstanceEntry]) -> Variant {
        let flies = |s: Scenario| entries.iter().any(|e| e.code == s.code());
        let perturbed = entries.iter().any(|e| {
            e.delay_periods > 0 || e.loop_gain_a[..3] != [1.0; 3] || e.loop_gain_b[..3] != [1.0; 3]
        });
        Variant {
            every_stage,
            disturbed: entries.iter().any(|e| e.flags != 0),
            periodic: entries.iter().any(|e| e.stride > 1),
            curved: flies(Scenario::Circle) || flies(Scenario::Helix),
            square: flies(Scenario::Square),
            response: true,
            perturbed,
            envelope: perturbed,
        }
    }

    /// Every path compiled in (tests compare sets that would get different variants).
    pub fn all_paths(every_stage: bool) -> Variant {
        Variant {
            every_stage,
            disturbed: true,
            periodic: true,
            curved: true,
            square: true,
            response: true,
            perturbed: true,
            envelope: true,
        }
    }

    fn index(self) -> usize {
        self.every_stage as usize
            | (self.disturbed as usize) << 1
            | (self.periodic as usize) << 2
            | (self.curved as usize) << 3
            | (self.square as usize) << 4
            | (self.response as usize) << 5
            | (self.perturbed as usize) << 6
            | (self.envelope as usize) << 7
    }

    /// The values of the shader's `override` constants for this variant (0 or 1).
    pub fn constants(self) -> [(&'static str, f64); 8] {
        let f = |b: bool| if b { 1.0 } else { 0.0 };
        [
            ("EVERY_STAGE", f(self.every_stage)),
            ("DISTURBED", f(self.disturbed)),
            ("PERIODIC", f(self.periodic)),
            ("CURVED", f(self.curved)),
            ("SQUARE", f(self.square)),
            ("RESPONSE", f(self.response)),
            ("PERTURBED", f(self.perturbed)),
            ("ENVELOPE", f(self.envelope)),
        ]
    }
}

/// The compiled kernel.
#[derive(Debug)]
pub struct EvaluateKernel {
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pub layout: wgpu::BindGroupLayout,
    pipelines: [Option<wgpu::ComputePipeline>; Variant::COUNT],
}

fn storage(binding: u32, read_only: bool, min: u64) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: NonZeroU64::new(min),
        },
        count: None,
    }
}

impl EvaluateKernel {
    /// Compiles `EVALUATE_WGSL`.
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        Self::from_source(ctx, EVALUATE_WGSL)
    }

    /// Compiles a kernel from source (tests feed broken WGSL here).
    pub fn from_source(ctx: &GpuContext, source: &str) -> Result<Self, GpuError> {
        let device = &ctx.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shaders/*.wgsl"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("evaluate"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: NonZeroU64::new(size_of::<Params>() as u64),
                    },
                    count: None,
                },
                storage(1, true, 16),
                storage(2, true, size_of::<InstanceEntry>() as u64),
                storage(3, false, size_of::<State>() as u64),
                storage(4, false, size_of::<Output>() as u64),
                storage(5, false, size_of::<ResponseState>() as u64),
                storage(6, false, 4),
                storage(7, false, size_of::<EnvelopeState>() as u64),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("evaluate"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::ShaderCompile {
                variant: None,
                source: WgpuError(e),
            });
        }
        let mut kernel = EvaluateKernel {
            module,
            pipeline_layout,
            layout,
            pipelines: std::array::from_fn(|_| None),
        };
        // The nominal zoh pipeline now, so that a shader the driver rejects fails here.
        kernel.pipeline(ctx, Variant::default())?;
        ctx.check_health()?;
        Ok(kernel)
    }

    /// The pipeline of `variant`, compiled on first use.
    pub fn pipeline(
        &mut self,
        ctx: &GpuContext,
        variant: Variant,
    ) -> Result<&wgpu::ComputePipeline, GpuError> {
        let slot = &mut self.pipelines[variant.index()];
        if slot.is_none() {
            let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let pipeline = ctx
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("evaluate"),
                    layout: Some(&self.pipeline_layout),
                    module: &self.module,
                    entry_point: Some("main"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &variant.constants(),
                        ..Default::default()
                    },
                    cache: None,
                });
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(GpuError::ShaderCompile {
                    variant: Some(variant),
                    source: WgpuError(e),
                });
            }
            *slot = Some(pipeline);
        }
        Ok(slot.as_ref().expect("compiled above"))
    }
}
