//! A real-coded generational GA (the paper's method, the tuner's default): elites, then
//! children of tournament-selected pairs, crossed with probability `crossover_rate` (copied
//! otherwise) and mutated, built from the small operator traits of [`operators`].

pub mod operators;

use self::operators::{Crossover, Elitism, Mutation, Selection};
use super::bounds::Bounds;
use super::fitness::Fitness;
use super::{Ask, OptRng, Optimizer, PopulationView};
use crate::optim::StateMismatch;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The GA's settings.
#[derive(Debug, Clone)]
pub struct GeneticAlgorithm<S, C, M> {
    pub population: usize,
    pub selection: S,
    pub crossover: C,
    pub crossover_rate: f64,
    pub mutation: M,
    pub elitism: Elitism,
    /// Individuals that replace the first random ones of the initial population (clamped to
    /// the bounds), e.g. known gains.
    pub seeds: Vec<Vec<f64>>,
}

/// The GA's state: the last scored generation (empty before the first `tell`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GaState {
    pub population: Vec<Vec<f64>>,
    pub fitness: Vec<Fitness>,
}

impl PopulationView for GaState {
    fn population(&self) -> (&[Vec<f64>], &[Fitness]) {
        (&self.population, &self.fitness)
    }
}

impl<S: Selection, C: Crossover, M: Mutation> GeneticAlgorithm<S, C, M> {
    /// The initial population: uniform draws, the first replaced by the seeds.
    pub fn initial(&self, bounds: &Bounds, rng: &mut impl Rng) -> Vec<Vec<f64>> {
        let mut pop: Vec<Vec<f64>> = (0..self.population).map(|_| bounds.sample(rng)).collect();
        for (p, s) in pop.iter_mut().zip(&self.seeds) {
            if s.len() == bounds.len() {
                p.copy_from_slice(s);
                bounds.clamp_all(p);
            }
        }
        pop
    }

    /// The next generation of a scored one and, for individuals whose score is already
    /// known (elites, unchanged copies), that score.
    pub fn next_generation(
        &self,
        population: &[Vec<f64>],
        fitness: &[Fitness],
        bounds: &Bounds,
        rng: &mut impl Rng,
    ) -> Ask {
        let mut genes = Vec::with_capacity(self.population);
        let mut known = Vec::with_capacity(self.population);
        for i in self.elitism.select(fitness) {
            genes.push(population[i].clone());
            known.push(Some(fitness[i]));
        }
        while genes.len() < self.population {
            let a = self.selection.select(fitness, rng);
            let b = self.selection.select(fitness, rng);
            let (p1, p2) = (&population[a], &population[b]);
            let (mut c1, mut c2) = if rng.random_bool(self.crossover_rate.clamp(0.0, 1.0)) {
                self.crossover.crossover(p1, p2, bounds, rng)
            } else {
                (p1.clone(), p2.clone())
            };
            self.mutation.mutate(&mut c1, bounds, rng);
            self.mutation.mutate(&mut c2, bounds, rng);
            // A child equal to a parent keeps the parent's (deterministic) score.
            let same = |c: &Vec<f64>| {
                if c == p1 {
                    Some(fitness[a])
                } else if c == p2 {
                    Some(fitness[b])
                } else {
                    None
                }
            };
            let (k1, k2) = (same(&c1), same(&c2));
            genes.push(c1);
            known.push(k1);
            if genes.len() < self.population {
                genes.push(c2);
                known.push(k2);
            }
        }
        Ask { genes, known }
    }
}

impl<S: Selection, C: Crossover, M: Mutation> Optimizer for GeneticAlgorithm<S, C, M> {
    type State = GaState;

    fn name(&self) -> &'static str {
        "ga"
    }

    fn init(&self, _bounds: &Bounds) -> anyhow::Result<GaState> {
        anyhow::ensure!(self.population >= 1, "the GA's population is empty");
        Ok(GaState::default())
    }

    fn ask(&self, state: &mut GaState, bounds: &Bounds, rng: &mut OptRng) -> Ask {
        if state.population.is_empty() {
            Ask::fresh(self.initial(bounds, rng))
        } else {
            self.next_generation(&state.population, &state.fitness, bounds, rng)
        }
    }

    fn tell(
        &self,
        state: &mut GaState,
        genes: Vec<Vec<f64>>,
        fitness: Vec<Fitness>,
        _bounds: &Bounds,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(
            genes.len() == fitness.len(),
            "told {} points with {} scores",
            genes.len(),
            fitness.len()
        );
        state.population = genes;
        state.fitness = fitness;
        Ok(())
    }

    fn next_batch_evaluations(&self, state: &GaState) -> usize {
        if state.population.is_empty() {
            self.population
        } else {
            self.population
                .saturating_sub(self.elitism.count.min(state.population.len()))
        }
    }

    fn check_state(&self, state: &GaState, bounds: &Bounds) -> Result<(), StateMismatch> {
        if state.population.len() != state.fitness.len() || state.population.is_empty() {
            return Err(format!(
                "{} individuals but {} scores",
                state.population.len(),
                state.fitness.len()
            )
            .into());
        }
        if state.population.len() != self.population
            || state.population.iter().any(|g| g.len() != bounds.len())
        {
            return Err(format!(
                "the GA population ({} x {}) does not match the configuration ({} x {})",
                state.population.len(),
                state.population.first().map_or(0, |g| g.len()),
                self.population,
                bounds.len()
            )
            .into());
        }
        Ok(())
    }
}
