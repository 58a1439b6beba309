//! Tuning the quadrotor's controllers with the GA: genes <-> gains, the scored problem, and
//! the run directory (best gains, history, final population, resolved config, checkpoints).
//!
//! Run directory layout:
//! - `config.toml`: the resolved configuration (`--resume` starts from it);
//! - `best-gains.toml`: the best controller so far (`quadtune-gpu simulate --gains FILE`);
//! - `history.csv`: generation, best, mean, std, diverged, evals_per_s, elapsed_s,
//!   evaluations (simulations so far);
//! - `population.csv`: the final population, best first (at the end, on Ctrl-C, and every
//!   `tune.population_file_every` generations if that is set);
//! - `genes.csv`: the tuned genes and their bounds;
//! - `checkpoint.bin`: the whole run state (optimiser, generator, history) as postcard
//!   binary behind a magic header, every `tune.checkpoint_every` generations and at the end;
//! - `summary.json`: why the run stopped, the best OPI, evaluations, wall time split into
//!   evaluation and host seconds, and the optimiser's own summary.

use crate::config::tune::{
    CrossoverKind, GeneSpec, MutationKind, Objective, OptimizerKind, TargetController, TuneConfig,
};
use crate::config::Config;
use crate::evaluator::{make_evaluator, Evaluator, Genome};
use crate::instances::Instance;
use crate::model::controller::{Gains, LpidLoop, PerLoop, LOOPS};
use crate::model::Vehicle;
use crate::optim::any::ConfiguredGa;
use crate::optim::cmaes::Cmaes;
use crate::optim::nsga2::Nsga2;
use crate::optim::{
    AnyCrossover, AnyMutation, AnyOptimizer, AnyState, BlxAlpha, Bounds, Elitism, Event, Executor,
    Fitness, GaussianMutation, GeneticAlgorithm, Observer, Optimizer, PolynomialMutation, Problem,
    Sbx, Snapshot, Termination, TerminationReason, Tournament,
};
use crate::sim::physics::Physics;
use crate::sim::RunCosts;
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
}

impl QuadProblem {
    pub fn new(cfg: &Config, evaluator: Box<dyn Evaluator + Send>) -> Self {
        let map = GenomeMap::new(cfg);
        let mut runs = cfg.instances();
        let set_len = runs.len();
        let probes = match cfg.tune.objective {
            Objective::Paper => Vec::new(),
            Objective::Flyable => oscillation_probes(&mut runs),
        };
        QuadProblem {
            evaluator,
            physics: cfg.physics(),
            runs,
            set_len,
            probes,
            tune: cfg.tune.clone(),
            bounds: map.bounds(),
            map,
            hurwitz: cfg.tune.require_hurwitz.then_some(cfg.vehicle),
            reject: crate::sim::cost::divergence_penalty(cfg.divergence.penalty, 0.0),
        }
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
        let mut out = vec![Fitness::new(self.reject, true); genes.len()];
        let todo: Vec<usize> = (0..genes.len())
            .filter(|&i| self.hurwitz_ok(&genes[i]))
            .collect();
        if todo.is_empty() {
            return Ok(out);
        }
        let genomes: Vec<Genome> = todo.iter().map(|&i| self.map.genome(&genes[i])).collect();
        let n = self.runs.len();
        let costs = self
            .evaluator
            .evaluate(&self.physics, &genomes, &self.runs)
            .map_err(|e| anyhow::anyhow!("evaluation failed: {e}"))?;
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
            let v = t.aggregate.of(&opi, t.cvar_alpha) + self.penalty(all);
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
            out[i] = if v.is_finite() {
                Fitness::with_objectives(v, diverged, j)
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
        OptimizerKind::Nsga2 => AnyOptimizer::Nsga2(nsga2(cfg, map)),
    }
}

/// The NSGA-II the configuration describes: the GA's population, crossover and mutation.
pub fn nsga2(cfg: &Config, map: &GenomeMap) -> Nsga2 {
    let g = ga(cfg, map);
    Nsga2 {
        population: g.population,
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
    pub const CHECKPOINT: &str = "checkpoint.bin";
    pub const SUMMARY: &str = "summary.json";
    /// NSGA-II runs: the front, its members' gains and its plot (`pareto.png`, `.svg`).
    pub const PARETO: &str = "pareto.csv";
    pub const PARETO_DIR: &str = "pareto";
}

/// Writes `text` to `path` through a temporary file and a rename (never half a file).
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    write_atomic_bytes(path, text.as_bytes())
}

/// [`write_atomic`] for bytes.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The first bytes of a checkpoint: the format and its version.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"QTCKPT02";

/// A run state as checkpoint bytes: the magic, then the [`Snapshot`] in postcard (f64s as
/// 8 little-endian bytes, integers as varints).
pub fn checkpoint_bytes(state: &State) -> anyhow::Result<Vec<u8>> {
    let mut out = CHECKPOINT_MAGIC.to_vec();
    postcard::to_io(&state.snapshot(), &mut out).context("checkpoint serialises")?;
    Ok(out)
}

/// The state of checkpoint bytes.
pub fn state_from_checkpoint_bytes(bytes: &[u8]) -> Result<State, String> {
    let body = bytes
        .strip_prefix(CHECKPOINT_MAGIC.as_slice())
        .ok_or("not a quadtune-gpu checkpoint of this version (bad magic)")?;
    let snap: Snapshot<AnyState> =
        postcard::from_bytes(body).map_err(|e| format!("corrupt checkpoint: {e}"))?;
    State::from_snapshot(snap)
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
    let scen = [scored_on(cfg)];
    let horizon = match cfg.sim.horizon {
        Some(h) => format!("{h} s"),
        None => "the paper's horizon".into(),
    };
    let mut s = format!(
        "# Best gains of a quadtune-gpu tuning run (seed {}): score {:?}{} at generation {},\n\
         # {} with dt = {} s and T = {}.\n\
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
    let bytes = std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
    state_from_checkpoint_bytes(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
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
    a.tune.population_file_every = b.population_file_every;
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
             population_file_every, backend and cpu_threads",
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
        write_atomic_bytes(&self.path(files::CHECKPOINT), &checkpoint_bytes(state)?)
    }

    fn population_file(&self, state: &State) -> anyhow::Result<()> {
        write_atomic(
            &self.path(files::POPULATION),
            &population_csv(state, &self.map.names()),
        )
    }

    /// `pareto.csv`, `pareto/member-NNN.toml` and the front's plot, with the paper's two
    /// controllers scored on the tuning case (CPU reference) for comparison.
    fn pareto(&self, st: &crate::optim::nsga2::Nsga2State) -> anyhow::Result<()> {
        use crate::optim::nsga2::objectives as objs;
        let front = st.front();
        let names = self.map.names();
        let mut csv = format!("member,j1,j2,opi,{}\n", names.join(","));
        let dir = self.path(files::PARETO_DIR);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let scen = [scored_on(&self.cfg)];
        for (k, &i) in front.iter().enumerate() {
            let f = &st.fitness[i];
            let j = objs(f);
            let genes: Vec<String> = st.population[i].iter().map(|g| format!("{g:?}")).collect();
            csv += &format!(
                "{k},{:?},{:?},{:?},{}\n",
                j[0],
                j[1],
                j[0] + j[1],
                genes.join(",")
            );
            let text = format!(
                "# NSGA-II front member {k} (seed {}): J1 {:?}, J2 {:?}, score {:?}: {}\n\
                 # quadtune-gpu simulate --gains FILE | report --gains FILE\n{}",
                self.cfg.tune.seed,
                j[0],
                j[1],
                f.value,
                scen.join(", "),
                toml::to_string(&self.map.gains(&st.population[i])).expect("gains serialise")
            );
            write_atomic(&dir.join(format!("member-{k:03}.toml")), &text)?;
        }
        write_atomic(&self.path(files::PARETO), &csv)?;
        // The paper's controllers on the same case, and the member with the lowest OPI.
        let physics = self.cfg.physics();
        let instances = self.cfg.instances();
        let t = &self.cfg.tune;
        let paper = |g: Gains| -> (f64, f64) {
            let halves: Vec<[f64; 2]> = instances
                .iter()
                .map(|&inst| {
                    let c = crate::sim::run::<f64>(&physics, &g.genome(), inst);
                    objectives(&physics.cost, &c.itae, &c.usqr)
                })
                .collect();
            let [j1, j2] = [0, 1].map(|h| {
                let v: Vec<f64> = halves.iter().map(|o| o[h]).collect();
                t.aggregate.of(&v, t.cvar_alpha)
            });
            (j1, j2)
        };
        let pts: Vec<(f64, f64)> = front
            .iter()
            .map(|&i| {
                let j = objs(&st.fitness[i]);
                (j[0], j[1])
            })
            .collect();
        let mut marks = vec![
            (
                "paper NLPID (Table 5)".to_string(),
                paper(crate::model::paper::nlpid_gains()),
                plotters::style::RGBColor(31, 90, 200),
            ),
            (
                "paper LPID (Table 4)".to_string(),
                paper(crate::model::paper::lpid_gains()),
                plotters::style::RGBColor(214, 39, 40),
            ),
        ];
        if let Some(&b) = front
            .iter()
            .min_by(|&&a, &&b| st.fitness[a].total_cmp(&st.fitness[b]))
        {
            let j = objs(&st.fitness[b]);
            marks.push((
                format!("lowest OPI member ({:.4})", st.fitness[b].value),
                (j[0], j[1]),
                plotters::style::RGBColor(44, 160, 44),
            ));
        }
        crate::report::plot::pareto_figure(&pts, &marks).save(&self.dir, "pareto")?;
        Ok(())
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
                let pop = self.cfg.tune.population_file_every;
                if pop > 0 && state.generation.is_multiple_of(pop) {
                    self.population_file(state)?;
                }
            }
            Event::Finished(reason) => {
                write_atomic(&self.path(files::HISTORY), &history_csv(state))?;
                self.written_best = None;
                self.best(state)?;
                self.checkpoint(state)?;
                self.population_file(state)?;
                if let AnyState::Nsga2(st) = &state.opt {
                    self.pareto(st)?;
                }
                let total = state.eval_s + state.host_s;
                let summary = serde_json::json!({
                    "termination": reason,
                    "reason": reason.to_string(),
                    "optimizer": self.optimizer.name(),
                    "optimizer_stop": self.optimizer.stop(&state.opt),
                    "optimizer_state": self.optimizer.summary(&state.opt),
                    "max_evaluations": self.cfg.tune.max_evaluations,
                    "generation": state.generation,
                    "objective": self.cfg.tune.objective.name(),
                    // The fitness minimised (the OPI under the paper objective).
                    "best_score": state.best_fitness.value,
                    // Eq. 19's OPI of the best individual (its two halves, each aggregated
                    // over the instances; the aggregated OPI itself under the mean).
                    "best_opi": state.best_fitness.objectives.map_or(state.best_fitness.value, |j| j[0] + j[1]),
                    "best_diverged": state.best_fitness.diverged,
                    "evaluations": state.evaluations,
                    "elapsed_s": state.elapsed_s,
                    "session_wall_s": self.started.elapsed().as_secs_f64(),
                    "evaluation_s": state.eval_s,
                    "host_s": state.host_s,
                    "host_fraction": if total > 0.0 { state.host_s / total } else { 0.0 },
                    "host_s_per_generation": state.host_s / (state.generation + 1) as f64,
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

/// Bytes one individual costs while a run holds it: the optimiser's copy, the asked batch,
/// the batch sent to the evaluator and its full genome, the scores, the checkpoint and
/// `population.csv` text (about 20 characters a gene), and one `RunCosts` per scenario.
pub fn bytes_per_individual(genes: usize, scenarios: usize) -> u64 {
    let vec = (std::mem::size_of::<Vec<f64>>() + 8 * genes) as u64;
    let genome = std::mem::size_of::<Genome>() as u64;
    let fitness = std::mem::size_of::<Fitness>() as u64;
    let costs = std::mem::size_of::<crate::sim::RunCosts>() as u64;
    4 * vec
        + genome
        + 3 * fitness
        + (9 * genes as u64 + 32)
        + (20 * genes as u64 + 40)
        + scenarios as u64 * costs
}

/// Memory this process may still use, bytes: MemAvailable of /proc/meminfo, lowered to the
/// cgroup's memory.max less its memory.current where one is set. None where neither exists.
pub fn available_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .map(|kb| kb * 1024)
    });
    let read = |p: &str| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    let cgroup = read("/sys/fs/cgroup/memory.max")
        .map(|max| max.saturating_sub(read("/sys/fs/cgroup/memory.current").unwrap_or(0)));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Refuses a population whose estimated footprint passes the memory available, naming the
/// field and showing the arithmetic.
pub fn check_memory(cfg: &Config, available: Option<u64>) -> anyhow::Result<()> {
    let Some(avail) = available else {
        return Ok(());
    };
    let t = &cfg.tune;
    let genes = t.genes().len();
    let (field, individuals) = match t.optimizer {
        OptimizerKind::Ga | OptimizerKind::Nsga2 => ("tune.population", t.population as u64),
        OptimizerKind::Cmaes => (
            "tune.cmaes_population",
            if t.cmaes_population == 0 {
                crate::optim::cmaes::default_population(genes) as u64
            } else {
                t.cmaes_population as u64
            },
        ),
    };
    // Every instance of the set, and the flyable objective's still-air probe if one is added.
    let mut instances = cfg.instances();
    if t.objective == Objective::Flyable {
        oscillation_probes(&mut instances);
    }
    let runs = instances.len();
    let per = bytes_per_individual(genes, runs);
    let need = per.saturating_mul(individuals);
    anyhow::ensure!(
        need <= avail,
        "{field} = {individuals} does not fit in memory: about {per} bytes per individual \
         ({genes} genes, {runs} runs) x {individuals} = {:.1} GB, but {:.1} GB is available \
         (MemAvailable / cgroup memory.max); the largest population that fits is about {}",
        need as f64 / 1e9,
        avail as f64 / 1e9,
        avail / per.max(1)
    );
    Ok(())
}

/// A problem scored at no cost (a cheap deterministic function of the genes), so that a
/// run's time is the host's: asking, telling, statistics, observers and files.
struct FreeProblem {
    bounds: Bounds,
}

impl Problem for FreeProblem {
    fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        Ok(genes
            .iter()
            .map(|g| {
                let v: f64 = g
                    .iter()
                    .enumerate()
                    .map(|(i, x)| {
                        ((x - self.bounds.lo(i)) / self.bounds.width(i).max(1e-300) - 0.3).powi(2)
                    })
                    .sum();
                Fitness::with_objectives(v, false, [v, 1.0 / (1.0 + v)])
            })
            .collect())
    }
}

/// The host's time per generation (everything but `Evaluator::evaluate`: breeding or
/// sampling, sorting, statistics, history, best gains, checkpoints and files as `cfg`
/// writes them) for the configured optimiser at `population` individuals, averaged over
/// `generations` generations after the initial one, with the run directory in a temporary
/// folder.
pub fn host_time_per_generation(
    cfg: &Config,
    population: usize,
    generations: u64,
) -> anyhow::Result<std::time::Duration> {
    let mut c = cfg.clone();
    match c.tune.optimizer {
        OptimizerKind::Cmaes => c.tune.cmaes_population = population,
        _ => c.tune.population = population,
    }
    c.tune.generations = generations;
    c.tune.time_budget_s = 0.0;
    c.tune.max_evaluations = 0;
    c.tune.stall_generations = 0;
    c.tune.target_opi = None;
    c.validate()?;
    check_memory(&c, available_memory())?;
    let map = GenomeMap::new(&c);
    static RUN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "quadtune-host-time-{}-{}",
        std::process::id(),
        RUN.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let problem = FreeProblem {
        bounds: map.bounds(),
    };
    let result = Executor::new(problem, optimizer(&c, &map), c.tune.seed)
        .termination(termination(&c, None))
        .add_observer(RunFiles::new(&dir, &c, &map, "none (host timing)".into()))
        .run();
    let _ = std::fs::remove_dir_all(&dir);
    let (state, _) = result?;
    Ok(std::time::Duration::from_secs_f64(
        state.host_s / (state.generation + 1) as f64,
    ))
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
    check_memory(cfg, available_memory())?;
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

/// What a run's score is taken over, in words: "the flyable score, the mean over [step]" or
/// "the paper score, the cvar over the 64 instances of [scenarios]".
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
