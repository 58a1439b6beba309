//! `quadtune-gpu info`: the adapters wgpu sees, the backend `auto` would choose, and the
//! limits that bound the GPU evaluator.

use super::common;
use clap::Args;
use quadtune::evaluator::{auto_context, Backend, Evaluator, LanesEvaluator, ReferenceEvaluator};
use quadtune::gpu::kernel::{
    loop_iterations_per_dispatch, DEFAULT_SAMPLES_PER_DISPATCH, LAVAPIPE_LOOP_LIMIT,
    MAX_SAMPLES_PER_DISPATCH,
};
use quadtune::gpu::layout::{Output, State, GENOME_FLOATS};
use quadtune::gpu::{list_adapters, AdapterPolicy, GpuContext};

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The backend whose choice to report (auto: what `--backend auto` picks).
    #[arg(long, value_parser = common::choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
}

pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    let adapters = list_adapters();
    println!("adapters ({}):", adapters.len());
    if adapters.is_empty() {
        println!("  none (install a Vulkan driver; mesa-vulkan-drivers gives lavapipe)");
    }
    for a in &adapters {
        println!("  {a}");
    }
    let cpu = LanesEvaluator::new(0)?;
    let context = match args.backend {
        Backend::Cpu => {
            println!("backend (cpu): {}", cpu.name());
            return Ok(());
        }
        Backend::Reference => {
            println!(
                "backend (reference): {}",
                ReferenceEvaluator::new(0)?.name()
            );
            return Ok(());
        }
        Backend::Auto => auto_context(),
        Backend::Gpu => GpuContext::new(AdapterPolicy::Any),
    };
    let ctx = match context {
        Ok(c) => c,
        Err(e) if args.backend == Backend::Auto => {
            println!("backend (auto): {} -- {e}", cpu.name());
            return Ok(());
        }
        Err(e) => anyhow::bail!("backend gpu: {e}"),
    };
    let l = &ctx.limits;
    println!(
        "backend ({}): gpu (f32) on {}",
        match args.backend {
            Backend::Auto => "auto",
            _ => "gpu",
        },
        ctx.summary
    );
    println!("limits:");
    println!(
        "  max_storage_buffer_binding_size {} B, max_buffer_size {} B",
        l.max_storage_buffer_binding_size, l.max_buffer_size
    );
    println!(
        "  max_compute_workgroups_per_dimension {}, max_compute_invocations_per_workgroup {}",
        l.max_compute_workgroups_per_dimension, l.max_compute_invocations_per_workgroup
    );
    let per_genome = |n: usize| {
        let b = l.max_storage_buffer_binding_size as u64;
        (b / (std::mem::size_of::<State>() * n) as u64)
            .min(b / (GENOME_FLOATS * 4) as u64)
            .min(b / (std::mem::size_of::<Output>() * n) as u64)
    };
    println!(
        "  per chunk: up to {} genomes x 4 scenarios ({} B of state per instance)",
        per_genome(4),
        std::mem::size_of::<State>()
    );
    println!(
        "dispatch split: {DEFAULT_SAMPLES_PER_DISPATCH} samples per dispatch by default \
         ({} loop iterations per invocation; at most {MAX_SAMPLES_PER_DISPATCH} accepted; \
         lavapipe stops loops after {LAVAPIPE_LOOP_LIMIT})",
        loop_iterations_per_dispatch(DEFAULT_SAMPLES_PER_DISPATCH)
    );
    Ok(())
}
