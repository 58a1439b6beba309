//! A real-coded genetic algorithm on the host, in the style of argmin: a [`Problem`] scores
//! genes, a [`Solver`] ([`GeneticAlgorithm`]) breeds the next generation from small operator
//! traits ([`Selection`], [`Crossover`], [`Mutation`], [`Elitism`]), an [`Executor`] runs the
//! loop, checks the stop criteria ([`Termination`], [`TerminationReason`]) and tells its
//! [`Observer`]s. Every random draw comes from the one seeded ChaCha generator in [`State`],
//! so a seed (and a resumed [`Snapshot`]) reproduces a run bit for bit when the problem's
//! scores are deterministic.

pub mod bounds;
pub mod executor;
pub mod fitness;
pub mod operators;

pub use bounds::Bounds;
pub use executor::{
    Event, Executor, GenerationStats, Observer, Problem, Snapshot, Solver, State, Termination,
    TerminationReason,
};
pub use fitness::{statistics, Fitness, Statistics};
pub use operators::{
    AnyCrossover, AnyMutation, BlxAlpha, Crossover, Elitism, GaussianMutation, GeneticAlgorithm,
    Mutation, PolynomialMutation, Sbx, Selection, Tournament,
};

/// The generator every draw of a run comes from.
pub type GaRng = rand_chacha::ChaCha8Rng;

/// The run's generator for a seed.
pub fn rng_from_seed(seed: u64) -> GaRng {
    use rand::SeedableRng;
    GaRng::seed_from_u64(seed)
}
