//! The tuning problem: genes <-> gains ([`GenomeMap`]), the scored [`QuadProblem`], and the
//! optimisers and stop criteria built from `[tune]`.

use crate::config::requirements::{Measured, Requirements, Soft, Verdict};
use crate::config::tune_section::{
    CmaesCovariance, CmaesStepSize, CrossoverKind, GeneSpec, MutationKind, Objective,
    OptimizerKind, TargetController, TuneConfig,
};
use crate::config::Config;
use crate::evaluator::{Evaluator, Genome};
use crate::instances::Instance;
use crate::model::controller::{Gains, LpidLoop, PerLoop, LOOPS};
use crate::model::Vehicle;
use crate::optim::any::ConfiguredGa;
use crate::optim::cmaes::{Cmaes, Start};
use crate::optim::nsga2::Nsga2;
use crate::optim::{
    AnyCrossover, AnyMutation, AnyOptimizer, AnyState, BlxAlpha, Bounds, Elitism, Fitness,
    GaussianMutation, GeneticAlgorithm, PolynomialMutation, Problem, Sbx, Termination, Tournament,
};
use crate::sim::physics::Physics;
use crate::sim::RunCosts;
use anyhow::Context;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Genome index of LPID's kp, ki, kd inside a loop's 12 NLPID parameters (k11, k31, k21).
const LPID_SLOTS: [usize; 3] = [0, 4, 2];

/// Maps the tuned genes onto full controllers.
#[derive(Debug, Clone)]
pub struct GenomeMap {
    /// The genome of the held gains, with the tuned loops' fixed parameters set (LPID: k_i2 =
    /// 0, mu = 0, alpha = 1).
    base: Genome,
    genes: Vec<GeneSpec>,
    controller: TargetController,
    tuned: Vec<usize>,
    held: Gains,
}

impl GenomeMap {
    pub fn new(cfg: &Config) -> Self {
        let t = &cfg.tune;
        let mut base = cfg.gains.genome();
        let tuned = t.tuned_loops();
        if t.controller == TargetController::Lpid {
            let lp = LpidLoop {
                kp: 0.0,
                ki: 0.0,
                kd: 0.0,
            }
            .as_nlpid()
            .to_array();
            for &l in &tuned {
                base[l * 12..(l + 1) * 12].copy_from_slice(&lp);
            }
        }
        GenomeMap {
            base,
            genes: t.genes(),
            controller: t.controller,
            tuned,
            held: cfg.gains,
        }
    }

    pub fn len(&self) -> usize {
        self.genes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.genes.is_empty()
    }
    pub fn specs(&self) -> &[GeneSpec] {
        &self.genes
    }
    pub fn names(&self) -> Vec<String> {
        self.genes.iter().map(|g| g.name.clone()).collect()
    }
    pub fn bounds(&self) -> Bounds {
        Bounds::new(
            self.genes.iter().map(|g| g.lo).collect(),
            self.genes.iter().map(|g| g.hi).collect(),
        )
        .expect("validated bounds")
    }

    fn slot(&self, g: &GeneSpec) -> usize {
        g.loop_index * 12
            + match self.controller {
                TargetController::Nlpid => g.param_index,
                TargetController::Lpid => LPID_SLOTS[g.param_index],
            }
    }

    /// The full 72-gene genome of an individual.
    pub fn genome(&self, genes: &[f64]) -> Genome {
        let mut out = self.base;
        for (g, &v) in self.genes.iter().zip(genes) {
            out[self.slot(g)] = v;
        }
        out
    }

    /// The genes of a controller (the inverse of [`genome`](Self::genome) on the tuned loops).
    pub fn genes_of(&self, gains: &Gains) -> Vec<f64> {
        let g = gains.genome();
        self.genes.iter().map(|s| g[self.slot(s)]).collect()
    }

    /// The controller of an individual: LPID tables when the target is LPID and every loop is
    /// LPID (all tuned, or the held ones LPID), NLPID tables otherwise.
    pub fn gains(&self, genes: &[f64]) -> Gains {
        let genome = self.genome(genes);
        if self.controller == TargetController::Lpid {
            let held = match self.held {
                Gains::Lpid(h) => Some(h.as_array()),
                Gains::Nlpid(_) if self.tuned.len() == LOOPS.len() => None,
                Gains::Nlpid(_) => return Gains::from_genome(&genome),
            };
            let loops: [LpidLoop; 6] = std::array::from_fn(|l| match held {
                Some(h) if !self.tuned.contains(&l) => h[l],
                _ => LpidLoop {
                    kp: genome[l * 12],
                    ki: genome[l * 12 + 4],
                    kd: genome[l * 12 + 2],
                },
            });
            return Gains::Lpid(PerLoop::from_array(loops));
        }
        Gains::from_genome(&genome)
    }
}

/// The quadrotor tuning problem: fitness = mean OPI (eq. 19) over the scenarios; a run that
/// diverges on any scenario is diverged.
pub struct QuadProblem {
    evaluator: Box<dyn Evaluator + Send>,
    physics: Physics,
    /// The scenario set, then (flyable objective, every instance disturbed) the still-air
    /// probe of [`oscillation_probes`].
    runs: Vec<Instance>,
    /// How many of `runs` are the set (scored by eq. 19 and aggregated).
    set_len: usize,
    /// Indices into `runs` whose oscillation measure gives the flyable penalty.
    probes: Vec<usize>,
    tune: TuneConfig,
    map: GenomeMap,
    bounds: Bounds,
    hurwitz: Option<Vehicle>,
    /// Score of a non-finite or Hurwitz-rejected individual (the penalty at t = 0).
    reject: f64,
    /// The specification (objective "requirements" only) and each set run's horizon, s.
    requirements: Option<(Requirements, Vec<f64>)>,
}

impl QuadProblem {
    pub fn new(cfg: &Config, evaluator: Box<dyn Evaluator + Send>) -> Self {
        let map = GenomeMap::new(cfg);
        let mut runs = cfg.instances();
        let set_len = runs.len();
        let horizons: Vec<f64> = runs
            .iter()
            .map(|i| cfg.sim.horizon_for(i.scenario))
            .collect();
        let probes = match (cfg.tune.objective, cfg.requirements.soft) {
            (Objective::Paper, _) | (Objective::Requirements, Soft::Opi) => Vec::new(),
            (Objective::Flyable, _) | (Objective::Requirements, Soft::Flyable) => {
                oscillation_probes(&mut runs)
            }
        };
        let requirements =
            (cfg.tune.objective == Objective::Requirements).then_some((cfg.requirements, horizons));
        // Only the requirements objective reads the step-response characteristics; the
        // others run without their accumulators (on lavapipe under zoh they cost a third of
        // the throughput: docs/performance.md).
        let mut physics = cfg.physics();
        physics.response_off = requirements.is_none();
        QuadProblem {
            evaluator,
            physics,
            runs,
            set_len,
            probes,
            tune: cfg.tune.clone(),
            bounds: map.bounds(),
            map,
            hurwitz: cfg.tune.require_hurwitz.then_some(cfg.vehicle),
            reject: crate::sim::cost::divergence_penalty(cfg.divergence.penalty, 0.0),
            requirements,
        }
    }

    /// Measure the step-response characteristics whatever the objective (for callers that
    /// report them, as Python's `Problem.evaluate` does).
    pub fn with_response(mut self) -> Self {
        self.physics.response_off = false;
        self
    }

    /// Whether the evaluations measure the step-response characteristics.
    pub fn measures_response(&self) -> bool {
        !self.physics.response_off
    }

    /// The specification a requirements objective scores against (None under the others).
    pub fn requirements(&self) -> Option<&Requirements> {
        self.requirements.as_ref().map(|r| &r.0)
    }

    /// The verdict of the specification on one individual's set runs (None when the
    /// objective is not "requirements"); an error when the evaluator gave no step response.
    pub fn verdict(&self, set: &[RunCosts]) -> anyhow::Result<Option<Verdict>> {
        let Some((req, horizons)) = &self.requirements else {
            return Ok(None);
        };
        let mut measured = Vec::with_capacity(set.len());
        for (c, &horizon) in set.iter().zip(horizons) {
            let Some(response) = c.response.as_ref() else {
                anyhow::bail!(
                    "tune.objective = \"requirements\" needs the step-response characteristics, \
                     and the {} evaluator does not compute them (use --backend cpu or reference)",
                    self.evaluator.name()
                );
            };
            measured.push(Measured { response, horizon });
        }
        Ok(Some(req.assess(
            &measured,
            self.tune.aggregate,
            self.tune.cvar_alpha,
        )))
    }
    pub fn map(&self) -> &GenomeMap {
        &self.map
    }
    pub fn evaluator_name(&self) -> String {
        self.evaluator.name()
    }

    /// The flyable objective's penalty: the mean over the probe runs of `oscillation_weight`
    /// times how far each loop's oscillation is above its tolerance (a diverged probe adds
    /// its divergence penalty). 0 under the paper objective.
    fn penalty(&self, runs: &[RunCosts]) -> f64 {
        if self.probes.is_empty() {
            return 0.0;
        }
        let w = self.tune.oscillation_weight;
        let each = self.probes.iter().map(|&i| {
            let c = &runs[i];
            if c.diverged {
                c.opi
            } else {
                w * self.physics.oscillation.excess(&c.oscillation)
            }
        });
        each.sum::<f64>() / self.probes.len() as f64
    }

    /// Whether the tuned loops of an individual pass Theorem 1.
    fn hurwitz_ok(&self, genes: &[f64]) -> bool {
        match &self.hurwitz {
            None => true,
            Some(v) => {
                let r = crate::analysis::hurwitz::check(&self.map.gains(genes), v);
                self.map.tuned.iter().all(|&l| r.loops[l].passes)
            }
        }
    }
}

impl Problem for QuadProblem {
    fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    fn runs_per_individual(&self) -> usize {
        self.runs.len()
    }

    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        Ok(self.evaluate_detailed(genes)?.fitness)
    }
}

/// The scores of a batch with the runs behind them (see [`QuadProblem::evaluate_detailed`]).
#[derive(Debug, Clone, Default)]
pub struct Detailed {
    /// One score per individual, as [`Problem::evaluate`] returns them.
    pub fitness: Vec<Fitness>,
    /// The individuals that were simulated (the others failed Theorem 1 under
    /// `tune.require_hurwitz` and hold the rejection score), in order.
    pub simulated: Vec<usize>,
    /// The runs of every simulated individual, individual-major:
    /// `costs[k * runs_per_individual + r]` is run `r` of individual `simulated[k]`. The
    /// first [`QuadProblem::set_len`] runs of each are the scored set, the rest the flyable
    /// objective's still-air probe.
    pub costs: Vec<RunCosts>,
    /// Runs per simulated individual (the set, then the probes).
    pub runs_per_individual: usize,
    /// How many of those are the scored set.
    pub set_len: usize,
}

impl Detailed {
    /// The scored set's runs of the `k`-th simulated individual (`simulated[k]`), the probes
    /// left out.
    pub fn set_runs(&self, k: usize) -> &[RunCosts] {
        let n = self.runs_per_individual;
        &self.costs[k * n..k * n + self.set_len]
    }
}

impl QuadProblem {
    /// How many of an individual's runs are the scored set (the rest are probes).
    pub fn set_len(&self) -> usize {
        self.set_len
    }

    /// The score of a non-finite or Hurwitz-rejected individual.
    pub fn reject_score(&self) -> f64 {
        self.reject
    }

    /// The `[tune]` settings the problem scores with.
    pub fn tune(&self) -> &TuneConfig {
        &self.tune
    }

    /// Scores a batch as [`Problem::evaluate`] does and keeps the costs of every run.
    pub fn evaluate_detailed(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Detailed> {
        let mut out = vec![Fitness::new(self.reject, true); genes.len()];
        let todo: Vec<usize> = (0..genes.len())
            .filter(|&i| self.hurwitz_ok(&genes[i]))
            .collect();
        if todo.is_empty() {
            return Ok(Detailed {
                fitness: out,
                runs_per_individual: self.runs.len(),
                set_len: self.set_len,
                ..Detailed::default()
            });
        }
        let genomes: Vec<Genome> = todo.iter().map(|&i| self.map.genome(&genes[i])).collect();
        let n = self.runs.len();
        let costs = self
            .evaluator
            .evaluate(&self.physics, &genomes, &self.runs)
            .context("evaluation failed")?;
        anyhow::ensure!(
            costs.len() == genomes.len() * n,
            "the evaluator returned {} costs for {} runs",
            costs.len(),
            genomes.len() * n
        );
        let t = &self.tune;
        for (k, &i) in todo.iter().enumerate() {
            let all = &costs[k * n..(k + 1) * n];
            let diverged = all.iter().any(|c| c.diverged);
            let runs = &all[..self.set_len];
            let opi: Vec<f64> = runs.iter().map(|c| c.opi).collect();
            let penalty = self.penalty(all);
            let v = t.aggregate.of(&opi, t.cvar_alpha) + penalty;
            // J1 and J2, aggregated over the instances like the score; a diverged run has
            // the penalty in both.
            let halves: Vec<[f64; 2]> = runs
                .iter()
                .map(|c| {
                    if c.diverged {
                        [c.opi, c.opi]
                    } else {
                        objectives(&self.physics.cost, &c.itae, &c.usqr)
                    }
                })
                .collect();
            let j = [0, 1].map(|h| {
                let v: Vec<f64> = halves.iter().map(|o| o[h]).collect();
                t.aggregate.of(&v, t.cvar_alpha)
            });
            // The requirements' violation ranks first everywhere (Deb's feasibility rules);
            // NSGA-II adds the flyable penalty to it in its constrained domination.
            let hard = match self.verdict(runs)? {
                Some(verdict) => verdict.violation,
                None => 0.0,
            };
            out[i] = if v.is_finite() {
                // NSGA-II keeps the oscillation penalty out of J1 and J2 and ranks by it first:
                // a front of chattering controllers is no use to anyone.
                Fitness::with_objectives(v, diverged, j)
                    .with_violation(penalty + hard)
                    .with_infeasibility(hard)
            } else {
                Fitness::new(self.reject, true).with_infeasibility(f64::MAX)
            };
        }
        Ok(Detailed {
            fitness: out,
            simulated: todo,
            costs,
            runs_per_individual: n,
            set_len: self.set_len,
        })
    }
}

/// One simulated individual's costs aggregated over the scored set (`tune.aggregate`, as its
/// score aggregates the OPIs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetCosts {
    pub opi: f64,
    /// Per axis (x, y, z, phi, theta, psi).
    pub itae: [f64; 6],
    pub usqr: [f64; 6],
}

impl QuadProblem {
    /// [`SetCosts`] of every simulated individual of `d`, in `d.simulated`'s order.
    pub fn set_costs(&self, d: &Detailed) -> Vec<SetCosts> {
        let t = &self.tune;
        let mut buf: Vec<f64> = Vec::with_capacity(self.set_len);
        let mut agg = |v: &mut dyn Iterator<Item = f64>| {
            buf.clear();
            buf.extend(v);
            t.aggregate.of(&buf, t.cvar_alpha)
        };
        (0..d.simulated.len())
            .map(|k| {
                let set = d.set_runs(k);
                SetCosts {
                    opi: agg(&mut set.iter().map(|c| c.opi)),
                    itae: std::array::from_fn(|a| agg(&mut set.iter().map(|c| c.itae[a]))),
                    usqr: std::array::from_fn(|a| agg(&mut set.iter().map(|c| c.usqr[a]))),
                }
            })
            .collect()
    }
}

/// The state of a tuning run.
pub type State = crate::optim::State<AnyState>;

/// The optimiser the configuration names.
pub fn optimizer(cfg: &Config, map: &GenomeMap) -> AnyOptimizer {
    match cfg.tune.optimizer {
        OptimizerKind::Ga => AnyOptimizer::Ga(ga(cfg, map)),
        OptimizerKind::Cmaes => AnyOptimizer::Cmaes(cmaes(cfg, map)),
        OptimizerKind::Nsga2 => AnyOptimizer::Nsga2(nsga2(cfg, map)),
    }
}

/// The NSGA-II the configuration describes: its own population, the GA's crossover and
/// mutation.
pub fn nsga2(cfg: &Config, map: &GenomeMap) -> Nsga2 {
    let g = ga(cfg, map);
    Nsga2 {
        population: cfg.tune.nsga2_population,
        crossover: g.crossover,
        crossover_rate: g.crossover_rate,
        mutation: g.mutation,
        seeds: g.seeds,
    }
}

/// Eq. 19's two halves for one run: J1 = sum_i w_hat_i w1_i ITAE_i / N1_i and
/// J2 = sum_i w_hat_i w2_i USQR_i / N2_i, so that OPI = J1 + J2 (the weights w1 = 0.6 and
/// w2 = 0.4 are inside J1 and J2).
pub fn objectives(w: &crate::sim::cost::CostWeights, itae: &[f64; 6], usqr: &[f64; 6]) -> [f64; 2] {
    let mut j = [0.0; 2];
    for (i, a) in w.as_array().iter().enumerate() {
        j[0] += a.axis_weight * a.itae_weight * itae[i] / a.itae_norm;
        j[1] += a.axis_weight * a.usqr_weight * usqr[i] / a.usqr_norm;
    }
    j
}

/// The chosen optimiser's individuals per generation (CMA-ES: its first restart's, with 0
/// resolved to 4 + floor(3 ln genes)).
pub fn optimizer_population(t: &TuneConfig) -> usize {
    match (t.optimizer, t.population_field().1) {
        (OptimizerKind::Cmaes, 0) => crate::optim::cmaes::default_population(t.genes().len()),
        (_, p) => p,
    }
}

/// The CMA-ES the configuration describes.
pub fn cmaes(cfg: &Config, map: &GenomeMap) -> Cmaes {
    let t = &cfg.tune;
    // A known start: the config's gains (clamped to the bounds) are the first mean.
    let start = t.include_config_gains.then(|| Start {
        mean: map.bounds().to_unit(&map.genes_of(&cfg.gains)),
        sigma: t.cmaes_gains_sigma0,
    });
    let blocks = match t.cmaes_covariance {
        CmaesCovariance::PerLoop => t.genes().iter().map(|g| g.loop_index).collect(),
        CmaesCovariance::Full => Vec::new(),
    };
    Cmaes {
        population: t.cmaes_population,
        sigma0: t.cmaes_sigma0,
        start,
        max_restarts: t.cmaes_restarts,
        active: t.cmaes_active,
        blocks,
        per_block_sigma: t.cmaes_step_size == CmaesStepSize::PerBlock,
        stall_restart: t.cmaes_stall_restart,
        ..Cmaes::default()
    }
}

/// The GA the configuration describes.
pub fn ga(cfg: &Config, map: &GenomeMap) -> ConfiguredGa {
    let t = &cfg.tune;
    GeneticAlgorithm {
        population: t.population,
        selection: Tournament {
            size: t.tournament_size,
        },
        crossover: match t.crossover {
            CrossoverKind::Sbx => AnyCrossover::Sbx(Sbx { eta: t.sbx_eta }),
            CrossoverKind::Blx => AnyCrossover::Blx(BlxAlpha { alpha: t.blx_alpha }),
        },
        crossover_rate: t.crossover_rate,
        mutation: match t.mutation {
            MutationKind::Polynomial => AnyMutation::Polynomial(PolynomialMutation {
                rate: t.mutation_rate,
                eta: t.mutation_eta,
            }),
            MutationKind::Gaussian => AnyMutation::Gaussian(GaussianMutation {
                rate: t.mutation_rate,
                sigma: t.mutation_sigma,
            }),
        },
        elitism: Elitism { count: t.elitism },
        seeds: if t.include_config_gains {
            vec![map.genes_of(&cfg.gains)]
        } else {
            Vec::new()
        },
    }
}

/// The stop criteria of a configuration.
pub fn termination(cfg: &Config, stop: Option<Arc<AtomicBool>>) -> Termination {
    let t = &cfg.tune;
    Termination {
        max_generations: t.generations,
        time_budget_s: (t.time_budget_s > 0.0).then_some(t.time_budget_s),
        max_evaluations: (t.max_evaluations > 0).then_some(t.max_evaluations),
        stall_generations: t.stall_generations,
        stall_tolerance: t.stall_tolerance,
        target: t.target_opi,
        stop,
    }
}

/// What a run's score is taken over, in words: `the flyable score, the mean over [step]` or
/// `the paper score, the cvar over the 64 instances of [scenarios]`.
pub fn scored_on(cfg: &Config) -> String {
    let t = &cfg.tune;
    let over = if cfg.scenarios.is_some() {
        format!("the {} instances of [scenarios]", cfg.instances().len())
    } else {
        let names: Vec<&str> = t.scenarios.iter().map(|s| s.name()).collect();
        format!("[{}]", names.join(", "))
    };
    format!(
        "the {} score, the {} over {over}",
        t.objective.name(),
        t.aggregate.name()
    )
}

/// The runs whose oscillation measure the flyable penalty reads: the instances in still air
/// without sensor noise (there, a control that keeps moving is chatter). Under noise or
/// turbulence the measure reads the disturbance the controls pass on instead, so when every
/// instance has some, the nominal instance of the first one's reference (the configured
/// vehicle in still air) is appended to `runs` and scored for the penalty only: whatever the
/// set, the tuned controller must settle on the vehicle it was designed for.
pub fn oscillation_probes(runs: &mut Vec<Instance>) -> Vec<usize> {
    let still = |i: &Instance| !i.has_noise() && i.turbulence.is_none() && i.gust.is_none();
    let quiet: Vec<usize> = (0..runs.len()).filter(|&i| still(&runs[i])).collect();
    if !quiet.is_empty() {
        return quiet;
    }
    let probe = Instance {
        step: runs[0].step,
        ..Instance::nominal(runs[0].scenario)
    };
    runs.push(probe);
    vec![runs.len() - 1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluator::ReferenceEvaluator;

    /// The reference's costs without the step response, as an evaluator that measures none
    /// returns them.
    struct NoResponse(ReferenceEvaluator);

    impl Evaluator for NoResponse {
        fn name(&self) -> String {
            "test evaluator without a response".into()
        }
        fn evaluate(
            &mut self,
            physics: &Physics,
            genomes: &[Genome],
            instances: &[Instance],
        ) -> Result<Vec<RunCosts>, crate::evaluator::EvalError> {
            let mut c = self.0.evaluate(physics, genomes, instances)?;
            for r in &mut c {
                r.response = None;
            }
            Ok(c)
        }
    }

    fn spec_config() -> Config {
        Config::default()
            .with_overrides(&[
                "sim.horizon=1.0".into(),
                "tune.objective=\"requirements\"".into(),
                "requirements.x.max_error=0.9".into(),
                "requirements.z.overshoot_pct=40".into(),
            ])
            .unwrap()
    }

    #[test]
    fn requirements_rank_first_and_need_a_response() {
        let cfg = spec_config();
        let mut p = QuadProblem::new(&cfg, Box::new(ReferenceEvaluator::new(1).unwrap()));
        let x0 = p.map().genes_of(&cfg.gains);
        let x1: Vec<f64> = x0.iter().map(|v| v * 0.7).collect();
        let d = p.evaluate_detailed(&[x0.clone(), x1]).unwrap();
        for (k, f) in d.fitness.iter().enumerate() {
            let v = p.verdict(d.set_runs(k)).unwrap().unwrap();
            assert_eq!(f.infeasibility, v.violation);
            // The soft objective is the OPI: no oscillation penalty under soft = "opi".
            assert_eq!(f.value, d.set_runs(k)[0].opi);
            assert_eq!(f.violation, v.violation);
        }
        let mut blind = QuadProblem::new(
            &cfg,
            Box::new(NoResponse(ReferenceEvaluator::new(1).unwrap())),
        );
        let e = blind.evaluate_detailed(&[x0]).unwrap_err().to_string();
        assert!(
            e.contains("tune.objective = \"requirements\"")
                && e.contains("test evaluator without a response"),
            "{e}"
        );
    }

    #[test]
    fn only_the_requirements_objective_measures_the_response() {
        for objective in ["paper", "flyable"] {
            let cfg = Config::default()
                .with_overrides(&[
                    "sim.horizon=1.0".into(),
                    format!("tune.objective=\"{objective}\""),
                ])
                .unwrap();
            let ev = || Box::new(ReferenceEvaluator::new(1).unwrap());
            let mut lean = QuadProblem::new(&cfg, ev());
            let mut full = QuadProblem::new(&cfg, ev()).with_response();
            assert!(!lean.measures_response() && full.measures_response());
            let x0 = lean.map().genes_of(&cfg.gains);
            let x1: Vec<f64> = x0.iter().map(|v| v * 0.8).collect();
            let a = lean.evaluate_detailed(&[x0.clone(), x1.clone()]).unwrap();
            let b = full.evaluate_detailed(&[x0, x1]).unwrap();
            assert_eq!(a.fitness, b.fitness, "{objective}");
            assert!(a.costs.iter().all(|c| c.response.is_none()), "{objective}");
            assert!(b.costs.iter().all(|c| c.response.is_some()), "{objective}");
        }
        let p = QuadProblem::new(
            &spec_config(),
            Box::new(ReferenceEvaluator::new(1).unwrap()),
        );
        assert!(p.measures_response());
    }

    fn problem(aggregate: &str) -> (QuadProblem, Vec<Vec<f64>>) {
        let cfg = Config::default()
            .with_overrides(&[
                "sim.horizon=0.5".into(),
                "tune.scenarios=[\"step\", \"circle\"]".into(),
                "tune.objective=\"paper\"".into(),
                format!("tune.aggregate=\"{aggregate}\""),
            ])
            .unwrap();
        let p = QuadProblem::new(&cfg, Box::new(ReferenceEvaluator::new(1).unwrap()));
        let x0 = p.map().genes_of(&cfg.gains);
        let x1: Vec<f64> = x0.iter().map(|v| v * 0.9).collect();
        (p, vec![x0, x1])
    }

    #[test]
    fn set_costs_aggregate_each_cost_over_the_set_as_the_score() {
        for (name, of) in [
            (
                "mean",
                (|v: &[f64]| v.iter().sum::<f64>() / v.len() as f64) as fn(&[f64]) -> f64,
            ),
            ("worst", |v: &[f64]| {
                v.iter().copied().fold(f64::MIN, f64::max)
            }),
        ] {
            let (mut p, x) = problem(name);
            let d = p.evaluate_detailed(&x).unwrap();
            assert_eq!(d.simulated, vec![0, 1]);
            let agg = p.set_costs(&d);
            for (k, a) in agg.iter().enumerate() {
                let set = d.set_runs(k);
                assert_eq!(set.len(), 2);
                // The paper objective has no penalty: the score is the aggregate OPI.
                assert_eq!(a.opi, d.fitness[k].value, "{name}");
                let opi: Vec<f64> = set.iter().map(|c| c.opi).collect();
                assert!((a.opi - of(&opi)).abs() <= 1e-12 * a.opi.abs(), "{name}");
                for axis in 0..6 {
                    let itae: Vec<f64> = set.iter().map(|c| c.itae[axis]).collect();
                    let usqr: Vec<f64> = set.iter().map(|c| c.usqr[axis]).collect();
                    assert!((a.itae[axis] - of(&itae)).abs() <= 1e-12 * of(&itae).abs());
                    assert!((a.usqr[axis] - of(&usqr)).abs() <= 1e-12 * of(&usqr).abs());
                }
            }
            assert_ne!(agg[0], agg[1]);
        }
    }
}
