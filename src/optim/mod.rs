//! Optimisers behind one batch ask/tell interface (in the style of evosax and argmin).
//!
//! An [`Optimizer`] is a stateless strategy whose whole dynamic state is a serialisable
//! value ([`Optimizer::State`]): [`ask`](Optimizer::ask) proposes a batch of points inside
//! the [`Bounds`], the caller scores them on any backend, [`tell`](Optimizer::tell) hands the
//! scores back. The [`Executor`] runs that loop against a [`Problem`], checks the stop
//! criteria ([`Termination`], [`TerminationReason`]), keeps the history and tells its
//! [`Observer`]s. Every random draw comes from the one seeded ChaCha generator in [`State`],
//! so a seed (and a resumed [`Snapshot`]) reproduces a run bit for bit when the problem's
//! scores are deterministic.
//!
//! Layers: this module holds what every optimiser shares (trait, bounds, fitness, executor,
//! snapshot); [`ga`], [`cmaes`] and [`nsga2`] are the strategies; [`any`] picks one at run
//! time.

pub mod any;
pub mod bounds;
pub mod cmaes;

pub mod executor;
pub mod fitness;
pub mod ga;
pub mod nsga2;

pub use any::{AnyOptimizer, AnyState};
pub use bounds::{Bounds, BoundsError};
pub use executor::{
    Event, Executor, GenerationStats, Observer, Problem, Snapshot, SnapshotError, State,
    Termination, TerminationReason,
};
pub use fitness::{statistics, Fitness, Statistics};
pub use ga::operators::{
    AnyCrossover, AnyMutation, BlxAlpha, Crossover, Elitism, GaussianMutation, Mutation,
    PolynomialMutation, Sbx, Selection, Tournament,
};
pub use ga::{GaState, GeneticAlgorithm};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// The generator every draw of a run comes from.
pub type OptRng = rand_chacha::ChaCha8Rng;

/// The run's generator for a seed.
pub fn rng_from_seed(seed: u64) -> OptRng {
    use rand::SeedableRng;
    OptRng::seed_from_u64(seed)
}

/// A batch to score: the points and, where the optimiser already knows a point's score
/// (the GA's elites and unchanged copies), that score, which is not evaluated again.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ask {
    pub genes: Vec<Vec<f64>>,
    pub known: Vec<Option<Fitness>>,
}

impl Ask {
    /// A batch of which nothing is known yet.
    pub fn fresh(genes: Vec<Vec<f64>>) -> Self {
        let known = vec![None; genes.len()];
        Ask { genes, known }
    }
}

/// The population an optimiser's state holds (for `population.csv` and the tests).
pub trait PopulationView {
    /// The current population (GA: the last generation; CMA-ES: the last batch sampled;
    /// NSGA-II: the parents after environmental selection) and its scores.
    fn population(&self) -> (&[Vec<f64>], &[Fitness]);
}

/// A batch optimiser: a strategy (settings only) acting on an explicit, serialisable state.
pub trait Optimizer {
    /// Everything that changes during a run; a checkpoint stores it whole.
    type State: Clone + std::fmt::Debug + Serialize + DeserializeOwned + PopulationView;

    /// `ga`, `cmaes`, `nsga2`.
    fn name(&self) -> &'static str;

    /// The state before anything was asked (draws nothing: the first `ask` does).
    fn init(&self, bounds: &Bounds) -> anyhow::Result<Self::State>;

    /// The next batch; every point lies inside `bounds`.
    fn ask(&self, state: &mut Self::State, bounds: &Bounds, rng: &mut OptRng) -> Ask;

    /// The scores of the batch just asked, in order.
    fn tell(
        &self,
        state: &mut Self::State,
        genes: Vec<Vec<f64>>,
        fitness: Vec<Fitness>,
        bounds: &Bounds,
    ) -> anyhow::Result<()>;

    /// An upper bound on the points of the next batch that will need a score (for
    /// `tune.max_evaluations`: the executor stops before a batch that could pass it).
    fn next_batch_evaluations(&self, state: &Self::State) -> usize;

    /// The optimiser's own reason to stop (CMA-ES: its restarts are spent), if any.
    fn stop(&self, _state: &Self::State) -> Option<String> {
        None
    }

    /// What the optimiser wants in `summary.json` (step size, restarts and their stop
    /// reasons, ...).
    fn summary(&self, _state: &Self::State) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// Checks a state loaded from a checkpoint against these settings and bounds.
    fn check_state(&self, state: &Self::State, bounds: &Bounds) -> Result<(), StateMismatch>;
}

/// A saved state that does not fit the optimiser's settings or bounds (a checkpoint of
/// another run); the message says what differs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("checkpoint: {0}")]
pub struct StateMismatch(pub String);

impl From<String> for StateMismatch {
    fn from(message: String) -> Self {
        StateMismatch(message)
    }
}

impl From<&str> for StateMismatch {
    fn from(message: &str) -> Self {
        StateMismatch(message.to_string())
    }
}
