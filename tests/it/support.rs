//! What several test modules share: the GPU context of the GPU-path tests, and one batch
//! flown over several dispatch splits.

use quadtune::evaluator::{Evaluator, Genome, GpuEvaluator, GpuOptions};
use quadtune::gpu::{AdapterPolicy, ContextError, GpuContext};
use quadtune::instances::Instance;
use quadtune::sim::physics::Physics;
use quadtune::sim::RunCosts;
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

/// The GPU's results of one batch of `samples` samples per run, flown with each of `splits`
/// samples per dispatch (the dispatch count checked), in that order.
pub fn split_runs(
    ctx: &Arc<GpuContext>,
    ph: &Physics,
    genomes: &[Genome],
    set: &[Instance],
    samples: u32,
    splits: &[u32],
) -> Vec<Vec<RunCosts>> {
    splits
        .iter()
        .map(|&spd| {
            let options = GpuOptions {
                samples_per_dispatch: spd,
                ..Default::default()
            };
            let mut g = GpuEvaluator::new(ctx.clone(), options).expect("GPU evaluator");
            let r = g.evaluate(ph, genomes, set).unwrap();
            assert_eq!(
                g.stats().dispatches_per_chunk,
                samples.div_ceil(spd),
                "{spd} samples per dispatch"
            );
            r
        })
        .collect()
}
