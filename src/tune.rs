//! Tuning the quadrotor's controllers with the GA: genes <-> gains, the scored problem, and
//! the run directory (best gains, history, final population, resolved config, checkpoints).
//!
//! Run directory layout:
//! - `config.toml`: the resolved configuration (`--resume` starts from it);
//! - `best-gains.toml`: the best controller so far (`quadtune-gpu simulate --gains FILE`);
//! - `history.csv`: generation, best, mean, std, diverged, evals_per_s, elapsed_s,
//!   evaluations (simulations so far);
//! - `population.csv`: the final (or last checkpointed) population, best first;
//! - `genes.csv`: the tuned genes and their bounds;
//! - `checkpoint.toml`: the GA state (every `tune.checkpoint_every` generations and at the end);
//! - `summary.json`: why the run stopped, the best OPI, evaluations and wall time.

use crate::config::{Config, Physics};
use crate::controller::{Gains, LpidLoop, PerLoop, LOOPS};
use crate::evaluator::{make_evaluator, mean_opi, Evaluator, Genome};
use crate::model::Vehicle;
use crate::optim::any::ConfiguredGa;
use crate::optim::cmaes::Cmaes;
use crate::optim::{
    AnyCrossover, AnyMutation, AnyOptimizer, AnyState, BlxAlpha, Bounds, Elitism, Event, Executor,
    Fitness, GaussianMutation, GeneticAlgorithm, Observer, Optimizer, PolynomialMutation, Problem,
    Sbx, Snapshot, Termination, TerminationReason, Tournament,
};
use crate::scenario::Scenario;
use crate::tune_config::{CrossoverKind, GeneSpec, MutationKind, OptimizerKind, TargetController};
use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};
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
    scenarios: Vec<Scenario>,
    map: GenomeMap,
    bounds: Bounds,
    hurwitz: Option<Vehicle>,
    /// Score of a non-finite or Hurwitz-rejected individual (the penalty at t = 0).
    reject: f64,
}

impl QuadProblem {
    pub fn new(cfg: &Config, evaluator: Box<dyn Evaluator + Send>) -> Self {
        let map = GenomeMap::new(cfg);
        QuadProblem {
            evaluator,
            physics: cfg.physics(),
            scenarios: cfg.tune.scenarios.clone(),
            bounds: map.bounds(),
            map,
            hurwitz: cfg.tune.require_hurwitz.then_some(cfg.vehicle),
            reject: crate::cost::divergence_penalty(cfg.divergence.penalty, 0.0),
        }
    }
    pub fn map(&self) -> &GenomeMap {
        &self.map
    }
    pub fn evaluator_name(&self) -> String {
        self.evaluator.name()
    }

    /// Whether the tuned loops of an individual pass Theorem 1.
    fn hurwitz_ok(&self, genes: &[f64]) -> bool {
        match &self.hurwitz {
            None => true,
            Some(v) => {
                let r = crate::hurwitz::check(&self.map.gains(genes), v);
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
        self.scenarios.len()
    }

    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        let mut out = vec![Fitness::new(self.reject, true); genes.len()];
        let todo: Vec<usize> = (0..genes.len())
            .filter(|&i| self.hurwitz_ok(&genes[i]))
            .collect();
        if todo.is_empty() {
            return Ok(out);
        }
        let genomes: Vec<Genome> = todo.iter().map(|&i| self.map.genome(&genes[i])).collect();
        let n = self.scenarios.len();
        let costs = self
            .evaluator
            .evaluate(&self.physics, &genomes, &self.scenarios)
            .map_err(|e| anyhow::anyhow!("evaluation failed: {e}"))?;
        anyhow::ensure!(
            costs.len() == genomes.len() * n,
            "the evaluator returned {} costs for {} runs",
            costs.len(),
            genomes.len() * n
        );
        let opi = mean_opi(&costs, n);
        for (k, &i) in todo.iter().enumerate() {
            let diverged = costs[k * n..(k + 1) * n].iter().any(|c| c.diverged);
            let v = opi[k];
            out[i] = if v.is_finite() {
                Fitness::new(v, diverged)
            } else {
                Fitness::new(self.reject, true)
            };
        }
        Ok(out)
    }
}

/// The state of a tuning run.
pub type State = crate::optim::State<AnyState>;

/// The optimiser the configuration names.
pub fn optimizer(cfg: &Config, map: &GenomeMap) -> AnyOptimizer {
    match cfg.tune.optimizer {
        OptimizerKind::Ga => AnyOptimizer::Ga(ga(cfg, map)),
        OptimizerKind::Cmaes => AnyOptimizer::Cmaes(cmaes(cfg)),
    }
}

/// The CMA-ES the configuration describes.
pub fn cmaes(cfg: &Config) -> Cmaes {
    let t = &cfg.tune;
    Cmaes {
        population: t.cmaes_population,
        sigma0: t.cmaes_sigma0,
        max_restarts: t.cmaes_restarts,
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

/// Names of the run directory's files.
pub mod files {
    pub const CONFIG: &str = "config.toml";
    pub const BEST_GAINS: &str = "best-gains.toml";
    pub const HISTORY: &str = "history.csv";
    pub const POPULATION: &str = "population.csv";
    pub const GENES: &str = "genes.csv";
    pub const CHECKPOINT: &str = "checkpoint.toml";
    pub const SUMMARY: &str = "summary.json";
}

/// Writes `text` to `path` through a temporary file and a rename (never half a file).
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(text.as_bytes())
            .with_context(|| format!("cannot write {}", tmp.display()))?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The history as CSV.
pub fn history_csv(state: &State) -> String {
    let mut s =
        String::from("generation,best,mean,std,diverged,evals_per_s,elapsed_s,evaluations\n");
    for h in &state.history {
        s += &format!(
            "{},{:?},{:?},{:?},{},{:.1},{:.3},{}\n",
            h.generation,
            h.best,
            h.mean,
            h.std,
            h.diverged,
            h.evals_per_s,
            h.elapsed_s,
            h.total_evaluations
        );
    }
    s
}

/// The population as CSV, best first: rank, opi, diverged, then one column per gene.
pub fn population_csv(state: &State, names: &[String]) -> String {
    let (population, fitness) = (state.population(), state.fitness());
    let mut idx: Vec<usize> = (0..population.len()).collect();
    idx.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
    let mut s = format!("rank,opi,diverged,{}\n", names.join(","));
    for (r, &i) in idx.iter().enumerate() {
        let genes: Vec<String> = population[i].iter().map(|g| format!("{g:?}")).collect();
        s += &format!(
            "{},{:?},{},{}\n",
            r,
            fitness[i].value,
            fitness[i].diverged,
            genes.join(",")
        );
    }
    s
}

/// The best gains as TOML, with a comment saying where they come from.
pub fn best_gains_toml(cfg: &Config, map: &GenomeMap, state: &State) -> String {
    let gains = map.gains(&state.best);
    let scen: Vec<&str> = cfg.tune.scenarios.iter().map(|s| s.name()).collect();
    let horizon = match cfg.sim.horizon {
        Some(h) => format!("{h} s"),
        None => "the paper's horizon".into(),
    };
    let mut s = format!(
        "# Best gains of a quadtune-gpu tuning run (seed {}): OPI {:?}{} at generation {},\n\
         # the mean over [{}] with dt = {} s and T = {}.\n\
         # Score them on the paper's 50 s step case: quadtune-gpu simulate --gains FILE\n",
        cfg.tune.seed,
        state.best_fitness.value,
        if state.best_fitness.diverged {
            " (diverged)"
        } else {
            ""
        },
        state
            .history
            .iter()
            .find(|h| h.best == state.best_fitness.value)
            .map_or(state.generation, |h| h.generation),
        scen.join(", "),
        cfg.sim.dt,
        horizon,
    );
    s += &toml::to_string(&gains).expect("gains serialise");
    s
}

/// The tuned genes and their bounds as CSV.
pub fn genes_csv(map: &GenomeMap) -> String {
    let mut s = String::from("gene,lo,hi\n");
    for g in map.specs() {
        s += &format!("{},{:?},{:?}\n", g.name, g.lo, g.hi);
    }
    s
}

/// Reads a run directory's checkpoint.
pub fn load_checkpoint(dir: &Path) -> anyhow::Result<State> {
    let p = dir.join(files::CHECKPOINT);
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    let snap: Snapshot<AnyState> =
        toml::from_str(&text).with_context(|| format!("invalid checkpoint {}", p.display()))?;
    State::from_snapshot(snap).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
}

/// The settings a resumed run may change: stop criteria, checkpoint interval and evaluator.
/// Anything else would make the continued run a different run.
pub fn check_resume_compatible(saved: &Config, new: &Config) -> anyhow::Result<()> {
    let mut a = saved.clone();
    let b = &new.tune;
    a.tune.generations = b.generations;
    a.tune.max_evaluations = b.max_evaluations;
    a.tune.time_budget_s = b.time_budget_s;
    a.tune.stall_generations = b.stall_generations;
    a.tune.target_opi = b.target_opi;
    a.tune.checkpoint_every = b.checkpoint_every;
    a.tune.backend = b.backend;
    a.tune.cpu_threads = b.cpu_threads;
    if &a != new {
        let ta = toml::Value::try_from(&a).expect("config serialises");
        let tb = toml::Value::try_from(new).expect("config serialises");
        let mut diff = Vec::new();
        diff_paths("", &ta, &tb, &mut diff);
        anyhow::bail!(
            "cannot resume with a different configuration ({}); a resumed run may change only \
             tune.generations, max_evaluations, time_budget_s, stall_generations, target_opi, checkpoint_every, \
             backend and cpu_threads",
            diff.join(", ")
        );
    }
    Ok(())
}

fn diff_paths(prefix: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
    match (a, b) {
        (toml::Value::Table(ta), toml::Value::Table(tb)) => {
            let mut keys: Vec<&String> = ta.keys().chain(tb.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (ta.get(k), tb.get(k)) {
                    (Some(x), Some(y)) => diff_paths(&p, x, y, out),
                    (x, y) => out.push(format!(
                        "{p}: {} vs {}",
                        x.map_or("absent".into(), |v| v.to_string()),
                        y.map_or("absent".into(), |v| v.to_string())
                    )),
                }
            }
        }
        _ if a != b => out.push(format!("{prefix}: {a} in the run vs {b} now")),
        _ => {}
    }
}

/// Writes the run directory as the run goes.
pub struct RunFiles {
    dir: PathBuf,
    cfg: Config,
    map: GenomeMap,
    evaluator: String,
    optimizer: AnyOptimizer,
    written_best: Option<Fitness>,
    started: std::time::Instant,
}

impl RunFiles {
    pub fn new(dir: &Path, cfg: &Config, map: &GenomeMap, evaluator: String) -> Self {
        RunFiles {
            dir: dir.to_path_buf(),
            cfg: cfg.clone(),
            map: map.clone(),
            evaluator,
            optimizer: optimizer(cfg, map),
            written_best: None,
            started: std::time::Instant::now(),
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn checkpoint(&self, state: &State) -> anyhow::Result<()> {
        let text = toml::to_string(&state.snapshot()).context("checkpoint serialises")?;
        write_atomic(&self.path(files::CHECKPOINT), &text)?;
        write_atomic(
            &self.path(files::POPULATION),
            &population_csv(state, &self.map.names()),
        )
    }

    fn best(&mut self, state: &State) -> anyhow::Result<()> {
        if self.written_best != Some(state.best_fitness) && !state.best.is_empty() {
            write_atomic(
                &self.path(files::BEST_GAINS),
                &best_gains_toml(&self.cfg, &self.map, state),
            )?;
            self.written_best = Some(state.best_fitness);
        }
        Ok(())
    }
}

impl Observer<AnyState> for RunFiles {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        match event {
            Event::Started { .. } => {
                std::fs::create_dir_all(&self.dir)
                    .with_context(|| format!("cannot create {}", self.dir.display()))?;
                write_atomic(&self.path(files::CONFIG), &self.cfg.to_toml())?;
                write_atomic(&self.path(files::GENES), &genes_csv(&self.map))?;
            }
            Event::Generation => {
                write_atomic(&self.path(files::HISTORY), &history_csv(state))?;
                self.best(state)?;
                let every = self.cfg.tune.checkpoint_every;
                if every > 0 && state.generation.is_multiple_of(every) {
                    self.checkpoint(state)?;
                }
            }
            Event::Finished(reason) => {
                write_atomic(&self.path(files::HISTORY), &history_csv(state))?;
                self.written_best = None;
                self.best(state)?;
                self.checkpoint(state)?;
                let summary = serde_json::json!({
                    "termination": reason,
                    "reason": reason.to_string(),
                    "optimizer": self.optimizer.name(),
                    "optimizer_stop": self.optimizer.stop(&state.opt),
                    "optimizer_state": self.optimizer.summary(&state.opt),
                    "max_evaluations": self.cfg.tune.max_evaluations,
                    "generation": state.generation,
                    "best_opi": state.best_fitness.value,
                    "best_diverged": state.best_fitness.diverged,
                    "evaluations": state.evaluations,
                    "elapsed_s": state.elapsed_s,
                    "session_wall_s": self.started.elapsed().as_secs_f64(),
                    "evaluator": self.evaluator,
                    "controller": self.cfg.tune.controller.name(),
                    "genes": self.map.len(),
                    "population": state.population().len(),
                    "seed": self.cfg.tune.seed,
                });
                write_atomic(
                    &self.path(files::SUMMARY),
                    &serde_json::to_string_pretty(&summary)?,
                )?;
            }
        }
        Ok(())
    }
}

/// The end of a tuning run.
#[derive(Debug)]
pub struct Outcome {
    pub reason: TerminationReason,
    pub state: State,
    pub best_gains: Gains,
    pub evaluator: String,
}

/// Tunes: a fresh run (`resume = None`) or the continuation of a checkpointed one, writing the
/// run directory `dir`. `observers` see every event after the run files are written.
pub fn run<'a>(
    cfg: &Config,
    dir: &Path,
    resume: Option<State>,
    stop: Option<Arc<AtomicBool>>,
    observers: Vec<Box<dyn Observer<AnyState> + 'a>>,
) -> anyhow::Result<Outcome> {
    cfg.validate()?;
    let evaluator = make_evaluator(cfg.tune.backend, cfg.tune.cpu_threads)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    run_with(cfg, dir, resume, stop, observers, evaluator)
}

/// [`run`] with a given evaluator.
pub fn run_with<'a>(
    cfg: &Config,
    dir: &Path,
    resume: Option<State>,
    stop: Option<Arc<AtomicBool>>,
    observers: Vec<Box<dyn Observer<AnyState> + 'a>>,
    evaluator: Box<dyn Evaluator + Send>,
) -> anyhow::Result<Outcome> {
    cfg.validate()?;
    let problem = QuadProblem::new(cfg, evaluator);
    let map = problem.map().clone();
    let name = problem.evaluator_name();
    let opt = optimizer(cfg, &map);
    let mut ex = match resume {
        Some(s) => Executor::resume(problem, opt, s),
        None => Executor::new(problem, opt, cfg.tune.seed),
    }
    .termination(termination(cfg, stop))
    .add_observer(RunFiles::new(dir, cfg, &map, name.clone()));
    for o in observers {
        ex = ex.add_observer(o);
    }
    let (state, reason) = ex.run()?;
    Ok(Outcome {
        reason,
        best_gains: map.gains(&state.best),
        state,
        evaluator: name,
    })
}
