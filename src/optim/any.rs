//! An optimiser chosen at run time (`tune.optimizer`), and its state as one serialisable
//! enum, so the executor, the run files and the checkpoint are the same for all of them.

use super::bounds::Bounds;
use super::cmaes::{Cmaes, CmaesState};
use super::fitness::Fitness;
use super::ga::operators::{AnyCrossover, AnyMutation, Tournament};
use super::ga::{GaState, GeneticAlgorithm};
use super::nsga2::{Nsga2, Nsga2State};
use super::{Ask, OptRng, Optimizer, PopulationView};
use crate::optim::StateMismatch;
use serde::{Deserialize, Serialize};

/// The GA with the operators the configuration can name.
pub type ConfiguredGa = GeneticAlgorithm<Tournament, AnyCrossover, AnyMutation>;

/// One of the optimisers.
#[derive(Debug, Clone)]
pub enum AnyOptimizer {
    Ga(ConfiguredGa),
    Cmaes(Cmaes),
    Nsga2(Nsga2),
}

/// The state of one of the optimisers (tagged with its name in a checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AnyState {
    Ga(GaState),
    /// Boxed: its matrices make it much larger than the others.
    Cmaes(Box<CmaesState>),
    Nsga2(Nsga2State),
}

impl PopulationView for AnyState {
    fn population(&self) -> (&[Vec<f64>], &[Fitness]) {
        match self {
            AnyState::Ga(s) => s.population(),
            AnyState::Cmaes(s) => s.population(),
            AnyState::Nsga2(s) => s.population(),
        }
    }
}

/// Dispatches a call to the optimiser whose state matches; a mismatch is a bug of the
/// caller (a checkpoint of another optimiser is refused by `check_state` first).
macro_rules! dispatch {
    ($self:ident, $state:ident, $o:ident, $s:ident => $e:expr) => {
        match ($self, $state) {
            (AnyOptimizer::Ga($o), AnyState::Ga($s)) => $e,
            (AnyOptimizer::Cmaes($o), AnyState::Cmaes($s)) => $e,
            (AnyOptimizer::Nsga2($o), AnyState::Nsga2($s)) => $e,
            _ => unreachable!("optimiser and state differ (check_state refuses that on resume)"),
        }
    };
}

impl Optimizer for AnyOptimizer {
    type State = AnyState;

    fn name(&self) -> &'static str {
        match self {
            AnyOptimizer::Ga(o) => o.name(),
            AnyOptimizer::Cmaes(o) => o.name(),
            AnyOptimizer::Nsga2(o) => o.name(),
        }
    }

    fn init(&self, bounds: &Bounds) -> anyhow::Result<AnyState> {
        Ok(match self {
            AnyOptimizer::Ga(o) => AnyState::Ga(o.init(bounds)?),
            AnyOptimizer::Cmaes(o) => AnyState::Cmaes(Box::new(o.init(bounds)?)),
            AnyOptimizer::Nsga2(o) => AnyState::Nsga2(o.init(bounds)?),
        })
    }

    fn ask(&self, state: &mut AnyState, bounds: &Bounds, rng: &mut OptRng) -> Ask {
        dispatch!(self, state, o, s => o.ask(s, bounds, rng))
    }

    fn tell(
        &self,
        state: &mut AnyState,
        genes: Vec<Vec<f64>>,
        fitness: Vec<Fitness>,
        bounds: &Bounds,
    ) -> anyhow::Result<()> {
        dispatch!(self, state, o, s => o.tell(s, genes, fitness, bounds))
    }

    fn next_batch_evaluations(&self, state: &AnyState) -> usize {
        dispatch!(self, state, o, s => o.next_batch_evaluations(s))
    }

    fn stop(&self, state: &AnyState) -> Option<String> {
        dispatch!(self, state, o, s => o.stop(s))
    }

    fn summary(&self, state: &AnyState) -> serde_json::Value {
        dispatch!(self, state, o, s => o.summary(s))
    }

    fn check_state(&self, state: &AnyState, bounds: &Bounds) -> Result<(), StateMismatch> {
        match (self, state) {
            (AnyOptimizer::Ga(o), AnyState::Ga(s)) => o.check_state(s, bounds),
            (AnyOptimizer::Cmaes(o), AnyState::Cmaes(s)) => o.check_state(s, bounds),
            (AnyOptimizer::Nsga2(o), AnyState::Nsga2(s)) => o.check_state(s, bounds),
            _ => Err(format!(
                "the checkpoint holds another optimiser's state than tune.optimizer = \"{}\"",
                self.name()
            )
            .into()),
        }
    }
}
