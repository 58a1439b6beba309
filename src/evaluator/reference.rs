//! The CPU reference evaluator: f64, one rayon task per (genome, scenario).

use super::{check_inputs, EvalError, Evaluator, Genome};
use crate::instances::Instance;
use crate::sim::physics::Physics;
use crate::sim::{run, RunCosts};
use rayon::prelude::*;

/// Most CPU threads an evaluator accepts (a rayon pool of millions never starts).
pub const MAX_CPU_THREADS: usize = 1024;

/// A rayon pool of `threads` threads (0: every core).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, EvalError> {
    if threads > MAX_CPU_THREADS {
        return Err(EvalError::Threads {
            requested: threads,
            max: MAX_CPU_THREADS,
        });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|source| EvalError::ThreadPool { threads, source })
}

/// Evaluates on the CPU in f64 (the reference), on a pool of `threads` threads.
pub struct ReferenceEvaluator {
    pool: rayon::ThreadPool,
}

impl ReferenceEvaluator {
    /// `threads = 0` uses every core.
    pub fn new(threads: usize) -> Result<Self, EvalError> {
        Ok(ReferenceEvaluator {
            pool: thread_pool(threads)?,
        })
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

impl Evaluator for ReferenceEvaluator {
    fn name(&self) -> String {
        format!("cpu (f64, {} threads)", self.threads())
    }

    fn evaluate(
        &mut self,
        physics: &Physics,
        genomes: &[Genome],
        instances: &[Instance],
    ) -> Result<Vec<RunCosts>, EvalError> {
        check_inputs(physics, genomes, instances)?;
        let n = instances.len();
        Ok(self.pool.install(|| {
            (0..genomes.len() * n)
                .into_par_iter()
                .map(|i| run::<f64>(physics, &genomes[i / n], instances[i % n]))
                .collect()
        }))
    }
}
