//! NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002) on two objectives: fast non-dominated
//! sorting, crowding distance, the crowded binary tournament, and the GA's SBX and
//! polynomial mutation for variation. Elitist (mu + lambda) survival: parents and children
//! sorted together, fronts taken whole, the last one cut by crowding distance.
//!
//! Objectives come from [`Fitness::objectives`]; a diverged individual is dominated by every
//! one that did not diverge, and diverged ones rank among themselves by their value.
//! Constraints are Deb's constrained domination on [`Fitness::violation`]: of two
//! individuals with different violations the smaller one dominates (so every feasible one
//! dominates every infeasible one), and only equal violations compare by the objectives.

use super::bounds::Bounds;
use super::fitness::Fitness;
use super::ga::operators::{AnyCrossover, AnyMutation, Crossover, Mutation};
use super::{Ask, OptRng, Optimizer, PopulationView};
use crate::optim::StateMismatch;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// The settings.
#[derive(Debug, Clone)]
pub struct Nsga2 {
    pub population: usize,
    pub crossover: AnyCrossover,
    pub crossover_rate: f64,
    pub mutation: AnyMutation,
    /// Individuals that replace the first random ones of the initial population.
    pub seeds: Vec<Vec<f64>>,
}

/// The parents after survival, with their front (0 = non-dominated) and crowding distance.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Nsga2State {
    pub population: Vec<Vec<f64>>,
    pub fitness: Vec<Fitness>,
    pub rank: Vec<usize>,
    pub crowding: Vec<f64>,
}

impl PopulationView for Nsga2State {
    fn population(&self) -> (&[Vec<f64>], &[Fitness]) {
        (&self.population, &self.fitness)
    }
}

impl Nsga2State {
    /// Indices of the first front (the non-dominated parents that did not diverge), by J1.
    pub fn front(&self) -> Vec<usize> {
        let mut f: Vec<usize> = (0..self.population.len())
            .filter(|&i| self.rank[i] == 0 && !self.fitness[i].diverged)
            .collect();
        f.sort_by(|&a, &b| {
            objectives(&self.fitness[a])[0].total_cmp(&objectives(&self.fitness[b])[0])
        });
        f
    }
}

/// Whether `a` dominates `b` (both minimised): Pareto dominance under Deb's constrained
/// domination.
pub fn dominates(a: &Fitness, b: &Fitness) -> bool {
    match (a.diverged, b.diverged) {
        (false, true) => true,
        (true, false) => false,
        (true, true) => a.value < b.value,
        (false, false) if a.violation != b.violation => a.violation < b.violation,
        (false, false) => {
            let (x, y) = (objectives(a), objectives(b));
            x[0] <= y[0] && x[1] <= y[1] && (x[0] < y[0] || x[1] < y[1])
        }
    }
}

/// The two objectives of a score (its value twice when it has none).
pub fn objectives(f: &Fitness) -> [f64; 2] {
    f.objectives.unwrap_or([f.value, f.value])
}

/// Fast non-dominated sorting: the front of each individual (0 = non-dominated).
pub fn non_dominated_sort(f: &[Fitness]) -> Vec<usize> {
    let n = f.len();
    let mut dominated_by = vec![0usize; n];
    let mut dominates_list: Vec<Vec<usize>> = vec![Vec::new(); n];
    for p in 0..n {
        for q in 0..n {
            if p == q {
                continue;
            }
            if dominates(&f[p], &f[q]) {
                dominates_list[p].push(q);
            } else if dominates(&f[q], &f[p]) {
                dominated_by[p] += 1;
            }
        }
    }
    let mut rank = vec![0; n];
    let mut current: Vec<usize> = (0..n).filter(|&p| dominated_by[p] == 0).collect();
    let mut r = 0;
    while !current.is_empty() {
        let mut next = Vec::new();
        for &p in &current {
            rank[p] = r;
            for &q in &dominates_list[p] {
                dominated_by[q] -= 1;
                if dominated_by[q] == 0 {
                    next.push(q);
                }
            }
        }
        current = next;
        r += 1;
    }
    rank
}

/// Crowding distance of each member of one front (`idx` into `f`); the extremes get inf.
pub fn crowding_distance(f: &[Fitness], idx: &[usize]) -> Vec<f64> {
    let m = idx.len();
    if m <= 2 {
        return vec![f64::INFINITY; m];
    }
    let mut d = vec![0.0; m];
    for k in 0..2 {
        let key = |a: usize| objectives(&f[idx[a]])[k];
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&a, &b| key(a).total_cmp(&key(b)));
        let span = key(order[m - 1]) - key(order[0]);
        d[order[0]] = f64::INFINITY;
        d[order[m - 1]] = f64::INFINITY;
        if span > 0.0 && span.is_finite() {
            for w in 1..m - 1 {
                d[order[w]] += (key(order[w + 1]) - key(order[w - 1])) / span;
            }
        }
    }
    d
}

/// Front and crowding distance of every individual.
fn rank_and_crowd(fit: &[Fitness]) -> (Vec<usize>, Vec<f64>) {
    let rank = non_dominated_sort(fit);
    let mut crowd = vec![0.0; fit.len()];
    let fronts = rank.iter().copied().max().unwrap_or(0);
    for r in 0..=fronts {
        let idx: Vec<usize> = (0..fit.len()).filter(|&i| rank[i] == r).collect();
        for (k, c) in crowding_distance(fit, &idx).into_iter().enumerate() {
            crowd[idx[k]] = c;
        }
    }
    (rank, crowd)
}

/// Survival: the `n` best of a combined population by (front, crowding distance).
fn survive(genes: Vec<Vec<f64>>, fit: Vec<Fitness>, n: usize) -> Nsga2State {
    let (rank, crowd) = rank_and_crowd(&fit);
    let mut order: Vec<usize> = (0..fit.len()).collect();
    order.sort_by(|&a, &b| {
        rank[a]
            .cmp(&rank[b])
            .then(crowd[b].total_cmp(&crowd[a]))
            .then(a.cmp(&b))
    });
    order.truncate(n);
    let mut genes: Vec<Option<Vec<f64>>> = genes.into_iter().map(Some).collect();
    let population: Vec<Vec<f64>> = order
        .iter()
        .map(|&i| genes[i].take().unwrap_or_default())
        .collect();
    let fitness: Vec<Fitness> = order.iter().map(|&i| fit[i]).collect();
    // Rank and crowding within the survivors: the tournament's keys.
    let (rank, crowding) = rank_and_crowd(&fitness);
    Nsga2State {
        population,
        fitness,
        rank,
        crowding,
    }
}

impl Nsga2 {
    /// Crowded binary tournament: the lower front wins, then the larger crowding distance.
    fn tournament(&self, st: &Nsga2State, rng: &mut OptRng) -> usize {
        let n = st.population.len();
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        match st.rank[a]
            .cmp(&st.rank[b])
            .then(st.crowding[b].total_cmp(&st.crowding[a]))
        {
            Ordering::Greater => b,
            _ => a,
        }
    }
}

impl Optimizer for Nsga2 {
    type State = Nsga2State;

    fn name(&self) -> &'static str {
        "nsga2"
    }

    fn init(&self, _bounds: &Bounds) -> anyhow::Result<Nsga2State> {
        anyhow::ensure!(
            self.population >= 2,
            "NSGA-II needs a population of at least 2"
        );
        Ok(Nsga2State::default())
    }

    fn ask(&self, st: &mut Nsga2State, bounds: &Bounds, rng: &mut OptRng) -> Ask {
        if st.population.is_empty() {
            let mut pop: Vec<Vec<f64>> = (0..self.population).map(|_| bounds.sample(rng)).collect();
            for (p, s) in pop.iter_mut().zip(&self.seeds) {
                if s.len() == bounds.len() {
                    p.copy_from_slice(s);
                    bounds.clamp_all(p);
                }
            }
            return Ask::fresh(pop);
        }
        let mut kids = Vec::with_capacity(self.population);
        while kids.len() < self.population {
            let (a, b) = (self.tournament(st, rng), self.tournament(st, rng));
            let (p1, p2) = (&st.population[a], &st.population[b]);
            let (mut c1, mut c2) = if rng.random_bool(self.crossover_rate.clamp(0.0, 1.0)) {
                self.crossover.crossover(p1, p2, bounds, rng)
            } else {
                (p1.clone(), p2.clone())
            };
            self.mutation.mutate(&mut c1, bounds, rng);
            self.mutation.mutate(&mut c2, bounds, rng);
            kids.push(c1);
            if kids.len() < self.population {
                kids.push(c2);
            }
        }
        Ask::fresh(kids)
    }

    fn tell(
        &self,
        st: &mut Nsga2State,
        genes: Vec<Vec<f64>>,
        fitness: Vec<Fitness>,
        _bounds: &Bounds,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(
            fitness.iter().all(|f| f.diverged || f.objectives.is_some()),
            "NSGA-II needs two objectives per individual; the problem gave only a scalar"
        );
        let mut all_g = std::mem::take(&mut st.population);
        let mut all_f = std::mem::take(&mut st.fitness);
        all_g.extend(genes);
        all_f.extend(fitness);
        *st = survive(all_g, all_f, self.population);
        Ok(())
    }

    fn next_batch_evaluations(&self, _st: &Nsga2State) -> usize {
        self.population
    }

    fn summary(&self, st: &Nsga2State) -> serde_json::Value {
        serde_json::json!({ "front_size": st.front().len() })
    }

    fn check_state(&self, st: &Nsga2State, bounds: &Bounds) -> Result<(), StateMismatch> {
        let n = st.population.len();
        if n != self.population
            || st.fitness.len() != n
            || st.rank.len() != n
            || st.crowding.len() != n
            || st.population.iter().any(|g| g.len() != bounds.len())
        {
            return Err(format!(
                "the NSGA-II state ({n} individuals) does not match the configuration ({} x {})",
                self.population,
                bounds.len()
            )
            .into());
        }
        Ok(())
    }
}
