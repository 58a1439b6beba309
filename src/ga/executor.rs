//! The driver, in the style of argmin: a [`Problem`] (scores), a [`Solver`] (breeds), an
//! [`Executor`] (the loop, stop criteria, observers) and a serialisable [`State`].

use super::bounds::Bounds;
use super::fitness::{statistics, Fitness};
use super::GaRng;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// What is optimised: bounds and a (batch) score, lower is better.
pub trait Problem {
    fn bounds(&self) -> &Bounds;
    /// One score per individual, in order.
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>>;
    /// Simulations per individual (for evaluations per second).
    fn runs_per_individual(&self) -> usize {
        1
    }
}

/// Breeds generations. Every draw comes from `state.rng`.
pub trait Solver {
    /// The initial population.
    fn initial(&mut self, bounds: &Bounds, rng: &mut impl Rng) -> Vec<Vec<f64>>;
    /// The next generation and, for individuals whose score is already known (elites,
    /// unchanged copies), that score.
    fn next_generation(
        &mut self,
        state: &mut State,
        bounds: &Bounds,
    ) -> (Vec<Vec<f64>>, Vec<Option<Fitness>>);
}

/// One row of the history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    /// 0 is the initial population.
    pub generation: u64,
    /// Best score of this generation.
    pub best: f64,
    /// Mean and standard deviation over the individuals that did not diverge.
    pub mean: f64,
    pub std: f64,
    pub diverged: u64,
    /// Simulations run for this generation (elites and unchanged copies are not rerun).
    pub evaluations: u64,
    pub evals_per_s: f64,
    /// Wall time since the run started (summed over resumed sessions), s.
    pub elapsed_s: f64,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminationReason {
    /// `generations` generations were bred.
    MaxGenerations,
    /// The next generation would have run past the wall-clock budget.
    TimeBudget,
    /// The best did not improve for `stall_generations` generations.
    Stalled,
    /// The best reached the target score.
    TargetReached,
    /// Stopped from outside (Ctrl-C) after a complete generation.
    Interrupted,
}

impl std::fmt::Display for TerminationReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TerminationReason::MaxGenerations => "reached the generation limit",
            TerminationReason::TimeBudget => "reached the wall-clock budget",
            TerminationReason::Stalled => "stalled (no improvement)",
            TerminationReason::TargetReached => "reached the target OPI",
            TerminationReason::Interrupted => "interrupted",
        })
    }
}

/// Stop criteria, checked before every generation.
#[derive(Debug, Clone, Default)]
pub struct Termination {
    /// Generations to breed after the initial population.
    pub max_generations: u64,
    /// Wall-clock budget, s (whole run, resumed sessions included).
    pub time_budget_s: Option<f64>,
    /// Stop after this many generations without improvement (0: never).
    pub stall_generations: u64,
    /// An improvement must lower the best by more than this fraction of it.
    pub stall_tolerance: f64,
    /// Stop once the best (not diverged) score is at or below this.
    pub target: Option<f64>,
    /// Set from outside (Ctrl-C) to stop after the current generation.
    pub stop: Option<Arc<AtomicBool>>,
}

impl Termination {
    pub fn check(&self, s: &State) -> Option<TerminationReason> {
        if self.stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst)) {
            return Some(TerminationReason::Interrupted);
        }
        if let Some(t) = self.target {
            if !s.best_fitness.diverged && s.best_fitness.value <= t {
                return Some(TerminationReason::TargetReached);
            }
        }
        if s.generation >= self.max_generations {
            return Some(TerminationReason::MaxGenerations);
        }
        if self.stall_generations > 0 && s.stall >= self.stall_generations {
            return Some(TerminationReason::Stalled);
        }
        if let Some(b) = self.time_budget_s {
            if s.elapsed_s + s.last_generation_s > b {
                return Some(TerminationReason::TimeBudget);
            }
        }
        None
    }
}

/// Everything a run needs to go on: population, scores, best, counters, history and the
/// generator.
#[derive(Debug, Clone)]
pub struct State {
    pub generation: u64,
    pub population: Vec<Vec<f64>>,
    pub fitness: Vec<Fitness>,
    /// Best ever seen.
    pub best: Vec<f64>,
    pub best_fitness: Fitness,
    /// Generations since the best last improved (by more than the tolerance).
    pub stall: u64,
    pub elapsed_s: f64,
    pub last_generation_s: f64,
    /// Simulations run so far.
    pub evaluations: u64,
    pub history: Vec<GenerationStats>,
    pub rng: GaRng,
}

/// A [`State`] as plain data (the generator as seed, stream and word position).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub generation: u64,
    pub stall: u64,
    pub elapsed_s: f64,
    pub last_generation_s: f64,
    pub evaluations: u64,
    pub rng_seed: String,
    pub rng_stream: String,
    pub rng_word_pos: String,
    pub best: Vec<f64>,
    pub best_fitness: Fitness,
    pub population: Vec<Vec<f64>>,
    pub fitness: Vec<Fitness>,
    pub history: Vec<GenerationStats>,
}

impl State {
    pub fn snapshot(&self) -> Snapshot {
        let seed = self.rng.get_seed();
        Snapshot {
            generation: self.generation,
            stall: self.stall,
            elapsed_s: self.elapsed_s,
            last_generation_s: self.last_generation_s,
            evaluations: self.evaluations,
            rng_seed: seed.iter().map(|b| format!("{b:02x}")).collect(),
            rng_stream: self.rng.get_stream().to_string(),
            rng_word_pos: self.rng.get_word_pos().to_string(),
            best: self.best.clone(),
            best_fitness: self.best_fitness,
            population: self.population.clone(),
            fitness: self.fitness.clone(),
            history: self.history.clone(),
        }
    }

    pub fn from_snapshot(s: Snapshot) -> Result<State, String> {
        use rand::SeedableRng;
        let hex = s.rng_seed.as_bytes();
        if hex.len() != 64 {
            return Err("checkpoint: rng_seed must be 64 hex digits".into());
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            let t = std::str::from_utf8(&hex[2 * i..2 * i + 2]).map_err(|e| e.to_string())?;
            *b = u8::from_str_radix(t, 16).map_err(|e| format!("checkpoint: rng_seed: {e}"))?;
        }
        let mut rng = GaRng::from_seed(seed);
        rng.set_stream(
            s.rng_stream
                .parse()
                .map_err(|e| format!("checkpoint: rng_stream: {e}"))?,
        );
        rng.set_word_pos(
            s.rng_word_pos
                .parse()
                .map_err(|e| format!("checkpoint: rng_word_pos: {e}"))?,
        );
        if s.population.len() != s.fitness.len() || s.population.is_empty() {
            return Err(format!(
                "checkpoint: {} individuals but {} scores",
                s.population.len(),
                s.fitness.len()
            ));
        }
        Ok(State {
            generation: s.generation,
            population: s.population,
            fitness: s.fitness,
            best: s.best,
            best_fitness: s.best_fitness,
            stall: s.stall,
            elapsed_s: s.elapsed_s,
            last_generation_s: s.last_generation_s,
            evaluations: s.evaluations,
            history: s.history,
            rng,
        })
    }
}

/// What an observer is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The run starts (fresh: before generation 0 is scored; resumed: from a checkpoint).
    Started { resumed: bool },
    /// A generation (0 = the initial population) was scored; its stats are the last history row.
    Generation,
    /// The run stopped.
    Finished(TerminationReason),
}

/// Watches a run (progress, files, checkpoints). An error stops the run.
pub trait Observer {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()>;
}

/// Runs a solver on a problem until a stop criterion holds.
pub struct Executor<'a, P, S> {
    problem: P,
    solver: S,
    seed: u64,
    state: Option<State>,
    termination: Termination,
    observers: Vec<Box<dyn Observer + 'a>>,
}

impl<'a, P: Problem, S: Solver> Executor<'a, P, S> {
    /// A fresh run from a seed.
    pub fn new(problem: P, solver: S, seed: u64) -> Self {
        Executor {
            problem,
            solver,
            seed,
            state: None,
            termination: Termination::default(),
            observers: Vec::new(),
        }
    }

    /// Goes on from a saved state.
    pub fn resume(problem: P, solver: S, state: State) -> Self {
        Executor {
            problem,
            solver,
            seed: 0,
            state: Some(state),
            termination: Termination::default(),
            observers: Vec::new(),
        }
    }

    pub fn termination(mut self, t: Termination) -> Self {
        self.termination = t;
        self
    }

    pub fn add_observer(mut self, o: impl Observer + 'a) -> Self {
        self.observers.push(Box::new(o));
        self
    }

    fn notify(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        for o in self.observers.iter_mut() {
            o.observe(state, event)?;
        }
        Ok(())
    }

    /// Scores the individuals whose score is not known.
    fn score(
        &mut self,
        genes: &[Vec<f64>],
        known: Vec<Option<Fitness>>,
    ) -> anyhow::Result<(Vec<Fitness>, u64)> {
        let todo: Vec<usize> = (0..genes.len()).filter(|&i| known[i].is_none()).collect();
        let mut out = known;
        if !todo.is_empty() {
            let batch: Vec<Vec<f64>> = todo.iter().map(|&i| genes[i].clone()).collect();
            let scores = self.problem.evaluate(&batch)?;
            anyhow::ensure!(
                scores.len() == batch.len(),
                "the problem returned {} scores for {} individuals",
                scores.len(),
                batch.len()
            );
            for (&i, f) in todo.iter().zip(scores) {
                out[i] = Some(Fitness::new(f.value, f.diverged));
            }
        }
        let runs = (todo.len() * self.problem.runs_per_individual()) as u64;
        Ok((out.into_iter().map(|f| f.unwrap()).collect(), runs))
    }

    /// Records a scored generation: history row, best, stall counter.
    fn record(&self, state: &mut State, runs: u64, secs: f64) {
        let st = statistics(&state.fitness);
        state.elapsed_s += secs;
        state.last_generation_s = secs;
        state.evaluations += runs;
        let cand = state.fitness[st.best_index];
        if state.best.is_empty() || cand.better_than(&state.best_fitness) {
            let old = state.best_fitness;
            let significant = state.best.is_empty()
                || old.diverged != cand.diverged
                || cand.value < old.value - self.termination.stall_tolerance * old.value.abs();
            state.best = state.population[st.best_index].clone();
            state.best_fitness = cand;
            if significant {
                state.stall = 0;
            } else {
                state.stall += 1;
            }
        } else if state.generation > 0 {
            state.stall += 1;
        }
        state.history.push(GenerationStats {
            generation: state.generation,
            best: st.best,
            mean: st.mean,
            std: st.std,
            diverged: st.diverged as u64,
            evaluations: runs,
            evals_per_s: if secs > 0.0 { runs as f64 / secs } else { 0.0 },
            elapsed_s: state.elapsed_s,
        });
    }

    /// Runs to the end; returns the final state and why it stopped.
    pub fn run(mut self) -> anyhow::Result<(State, TerminationReason)> {
        let bounds = self.problem.bounds().clone();
        let mut state = match self.state.take() {
            Some(s) => {
                self.notify(&s, Event::Started { resumed: true })?;
                s
            }
            None => {
                let t0 = Instant::now();
                let mut rng = super::rng_from_seed(self.seed);
                let genes = self.solver.initial(&bounds, &mut rng);
                anyhow::ensure!(!genes.is_empty(), "the initial population is empty");
                let mut s = State {
                    generation: 0,
                    fitness: Vec::new(),
                    population: Vec::new(),
                    best: Vec::new(),
                    best_fitness: Fitness::new(f64::INFINITY, true),
                    stall: 0,
                    elapsed_s: 0.0,
                    last_generation_s: 0.0,
                    evaluations: 0,
                    history: Vec::new(),
                    rng,
                };
                self.notify(&s, Event::Started { resumed: false })?;
                let known = vec![None; genes.len()];
                let (fit, runs) = self.score(&genes, known)?;
                s.population = genes;
                s.fitness = fit;
                self.record(&mut s, runs, t0.elapsed().as_secs_f64());
                self.notify(&s, Event::Generation)?;
                s
            }
        };
        loop {
            if let Some(reason) = self.termination.check(&state) {
                self.notify(&state, Event::Finished(reason))?;
                return Ok((state, reason));
            }
            let t0 = Instant::now();
            let (genes, known) = self.solver.next_generation(&mut state, &bounds);
            let (fit, runs) = self.score(&genes, known)?;
            state.population = genes;
            state.fitness = fit;
            state.generation += 1;
            self.record(&mut state, runs, t0.elapsed().as_secs_f64());
            self.notify(&state, Event::Generation)?;
        }
    }
}

impl<O: Observer + ?Sized> Observer for Box<O> {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        (**self).observe(state, event)
    }
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        (**self).observe(state, event)
    }
}
