//! Tuning the quadrotor's controllers with the GA: genes <-> gains, the scored problem, and
//! the run directory (best gains, history, final population, resolved config, checkpoints).
//!
//! Run directory layout:
//! - `config.toml`: the resolved configuration (`--resume` starts from it);
//! - `best-gains.toml`: the best controller so far (`quadtune-gpu simulate --gains FILE`);
//!   at the end, the margin filter's choice when it runs;
//! - `history.csv`: generation, best, mean, std, diverged, evals_per_s, elapsed_s,
//!   evaluations (simulations so far);
//! - `population.csv`: the final population, best first (at the end, on Ctrl-C, and every
//!   `tune.population_file_every` generations if that is set), with each individual's
//!   `[requirements]` violation under `tune.objective = "requirements"`;
//! - `genes.csv`: the tuned genes and their bounds;
//! - `checkpoint.bin`: the whole run state (optimiser, generator, history) as postcard
//!   binary behind a magic header, every `tune.checkpoint_every` generations and at the end;
//! - `summary.json`: why the run stopped, the best OPI, evaluations, wall time split into
//!   evaluation and host seconds, the optimiser's own summary, and the margin filter's
//!   outcome ([`filter`]) when `[requirements] margins` asks for one.
//!
//! The problem and the optimisers built from `[tune]` are in [`problem`], the run directory's
//! files, checkpoints and resume check in [`rundir`], a run's settings as a command gives
//! them in [`spec`]; this module runs them.

pub mod filter;
pub mod problem;
pub mod rundir;
pub mod spec;

use crate::config::tune_section::Objective;
use crate::config::Config;
use crate::evaluator::{make_evaluator_with, Evaluator, Genome};
use crate::model::controller::Gains;
use crate::optim::{AnyState, Bounds, Executor, Fitness, Observer, Problem, TerminationReason};
use problem::{optimizer, oscillation_probes, termination, GenomeMap, QuadProblem, State};
use rundir::RunFiles;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The end of a tuning run.
#[derive(Debug)]
pub struct Outcome {
    pub reason: TerminationReason,
    pub state: State,
    /// The gains `best-gains.toml` holds: the fitness-best, or the margin filter's choice.
    pub best_gains: Gains,
    pub evaluator: String,
    /// The margin filter's outcome, when `[requirements] margins` and `tune.margin_filter`
    /// ask for one ([`filter`]).
    pub margin_filter: Option<filter::MarginFilter>,
}

/// Tunes: a fresh run (`resume = None`) or the continuation of a checkpointed one, writing the
/// run directory `dir`. `observers` see every event after the run files are written. An
/// `auto` backend on the CPU shows in [`Outcome::evaluator`]; a caller that tells its user
/// why builds the evaluator with [`crate::evaluator::choose_evaluator`] and calls [`run_with`].
pub fn run<'a>(
    cfg: &Config,
    dir: &Path,
    resume: Option<State>,
    stop: Option<Arc<AtomicBool>>,
    observers: Vec<Box<dyn Observer<AnyState> + 'a>>,
) -> anyhow::Result<Outcome> {
    cfg.validate()?;
    let evaluator = make_evaluator_with(cfg.tune.backend, cfg.tune.cpu_threads, &cfg.gpu.adapters)?;
    run_with(cfg, dir, resume, stop, observers, evaluator)
}

/// The verdict of `cfg`'s `[requirements]` on a controller, simulated with the f64 reference
/// on every instance of the scored set (the reports' and the run summary's table).
pub fn judge(cfg: &Config, gains: &Gains) -> crate::config::requirements::Verdict {
    use crate::config::requirements::Measured;
    let physics = cfg.physics();
    let genome = gains.genome();
    let runs: Vec<(crate::sim::response::Response, f64)> = cfg
        .instances()
        .iter()
        .map(|&inst| {
            let c = crate::sim::run::<f64>(&physics, &genome, inst);
            (
                c.response.expect("the f64 reference measures the response"),
                cfg.sim.horizon_for(inst.scenario),
            )
        })
        .collect();
    let measured: Vec<Measured> = runs
        .iter()
        .map(|(response, horizon)| Measured {
            response,
            horizon: *horizon,
        })
        .collect();
    cfg.requirements
        .assess(&measured, cfg.tune.aggregate, cfg.tune.cvar_alpha)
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
    let (field, _) = t.population_field();
    let individuals = problem::optimizer_population(t) as u64;
    // Every instance of the set, and the flyable objective's still-air probe if one is added.
    let mut instances = cfg.instances();
    let soft_flyable = cfg.requirements.soft == crate::config::requirements::Soft::Flyable;
    if t.objective == Objective::Flyable || (t.objective == Objective::Requirements && soft_flyable)
    {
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
    c.tune.set_optimizer_population(population);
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
    let name = problem.evaluator_name();
    run_problem(cfg, dir, resume, stop, observers, problem, name)
}

/// [`run`] with the scores of any [`Problem`] (a remote or caller-supplied evaluator): the
/// same optimiser, stop criteria, run directory and checkpoints. The problem scores the
/// genes of [`GenomeMap::new`]`(cfg)` inside its bounds; `evaluator` names it in the run
/// files.
pub fn run_problem<'a, P: Problem>(
    cfg: &Config,
    dir: &Path,
    resume: Option<State>,
    stop: Option<Arc<AtomicBool>>,
    observers: Vec<Box<dyn Observer<AnyState> + 'a>>,
    problem: P,
    evaluator: String,
) -> anyhow::Result<Outcome> {
    cfg.validate()?;
    let map = GenomeMap::new(cfg);
    anyhow::ensure!(
        problem.bounds() == &map.bounds(),
        "the problem's bounds differ from the {} genes of the configuration",
        map.len()
    );
    let opt = optimizer(cfg, &map);
    let mut files = RunFiles::new(dir, cfg, &map, evaluator.clone());
    let slot = rundir::FilterSlot::default();
    if let Some(f) = filter::settings(cfg)? {
        files = files.with_margin_filter(f, slot.clone());
    }
    let mut ex = match resume {
        Some(s) => Executor::resume(problem, opt, s),
        None => Executor::new(problem, opt, cfg.tune.seed),
    }
    .termination(termination(cfg, stop))
    .add_observer(files);
    for o in observers {
        ex = ex.add_observer(o);
    }
    let (state, reason) = ex.run()?;
    let margin_filter = slot.lock().unwrap_or_else(|p| p.into_inner()).take();
    let best_gains = match &margin_filter {
        Some(f) => map.gains(&f.chosen().genes),
        None => map.gains(&state.best),
    };
    Ok(Outcome {
        reason,
        best_gains,
        state,
        evaluator,
        margin_filter,
    })
}
