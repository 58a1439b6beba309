//! `quadtune-gpu [tune]`: the GA end to end. Also the default command: `quadtune-gpu
//! --population 4096` is `quadtune-gpu tune --population 4096`.

use super::common::{self, ConfigArgs};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use quadtune::config::tune_section::{
    CrossoverKind, MutationKind, OptimizerKind, TargetController, NO_GENERATION_LIMIT,
};
use quadtune::config::TUNE_DEFAULT;
use quadtune::evaluator::{choose_evaluator, Backend};
use quadtune::model::scenario::Scenario;
use quadtune::optim::{AnyState, Event, Observer};
use quadtune::tuning;
use quadtune::tuning::problem::{optimizer_population, State};
use quadtune::tuning::rundir::files;
use quadtune::tuning::spec::{ResolvedRun, RunSpec, TuneSettings};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Flags of `tune` (each overrides the `[tune]` field of the same name).
#[derive(Debug, Args, Clone, Default)]
pub struct TuneArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Optimiser (tune.optimizer): the paper's GA (default), CMA-ES with IPOP restarts, or
    /// NSGA-II on eq. 19's ITAE and USQR halves.
    #[arg(long, value_parser = common::choice::<OptimizerKind>())]
    pub optimizer: Option<OptimizerKind>,
    /// Simulations for the whole run, 0 for none (tune.max_evaluations): the run stops before
    /// a generation whose batch could pass it. Given without --generations it replaces the
    /// generation limit.
    #[arg(long, value_name = "N")]
    pub max_evaluations: Option<u64>,
    /// CMA-ES population of the first restart, 0 for 4 + floor(3 ln genes)
    /// (tune.cmaes_population).
    #[arg(long)]
    pub cmaes_population: Option<usize>,
    /// Individuals per generation of the chosen optimiser (tune.population for the GA,
    /// tune.nsga2_population for NSGA-II, tune.cmaes_population for CMA-ES's first restart).
    #[arg(long, short = 'p')]
    pub population: Option<usize>,
    /// Generations after the initial population (tune.generations).
    #[arg(long, short = 'g')]
    pub generations: Option<u64>,
    /// Seed of the run's random generator (tune.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Wall-clock budget of the whole run in seconds, 0 for none (tune.time_budget_s).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub time_budget: Option<f64>,
    /// Stop after this many generations without improvement, 0 for never.
    #[arg(long)]
    pub stall_generations: Option<u64>,
    /// Stop once the best OPI is at or below this (tune.target_opi).
    #[arg(long, allow_negative_numbers = true)]
    pub target_opi: Option<f64>,
    /// Best individuals kept unchanged each generation (tune.elitism).
    #[arg(long)]
    pub elitism: Option<usize>,
    /// Individuals per tournament (tune.tournament_size).
    #[arg(long)]
    pub tournament_size: Option<usize>,
    /// Crossover operator (tune.crossover).
    #[arg(long, value_parser = common::choice::<CrossoverKind>())]
    pub crossover: Option<CrossoverKind>,
    /// Probability of crossing a pair (tune.crossover_rate).
    #[arg(long, allow_negative_numbers = true)]
    pub crossover_rate: Option<f64>,
    /// Mutation operator (tune.mutation).
    #[arg(long, value_parser = common::choice::<MutationKind>())]
    pub mutation: Option<MutationKind>,
    /// Per-gene mutation probability (tune.mutation_rate).
    #[arg(long, allow_negative_numbers = true)]
    pub mutation_rate: Option<f64>,
    /// Controller to tune (tune.controller).
    #[arg(long, value_parser = common::choice::<TargetController>())]
    pub controller: Option<TargetController>,
    /// Loops to tune, e.g. x,y; the others keep the config's [gains] (tune.loops).
    #[arg(long, value_delimiter = ',')]
    pub loops: Option<Vec<String>>,
    /// Scenarios scored, e.g. step,circle (tune.scenarios).
    #[arg(long, value_parser = common::choice::<Scenario>(), value_delimiter = ',')]
    pub scenarios: Option<Vec<Scenario>>,
    /// Checkpoint every N generations, 0 for only at the end (tune.checkpoint_every).
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Evaluator (tune.backend).
    #[arg(long, value_parser = common::choice::<Backend>())]
    pub backend: Option<Backend>,
    /// CPU evaluator threads, 0 for every core (tune.cpu_threads).
    #[arg(long)]
    pub cpu_threads: Option<usize>,
    /// GPU adapters for --backend gpu or auto: all, a count N, or indices / names, e.g. 0,1;
    /// each batch is split among them by measured throughput (gpu.adapters).
    #[arg(long, value_parser = common::adapters, value_name = "all|N|NAME,...")]
    pub adapters: Option<quadtune::gpu::AdapterSelection>,
    /// Penalise individuals whose tuned loops fail Theorem 1 (tune.require_hurwitz).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    pub require_hurwitz: Option<bool>,
    /// Start from the config's [gains] as one individual (tune.include_config_gains, on by
    /// default; `--include-config-gains false` starts from random individuals only).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    pub include_config_gains: Option<bool>,
    /// Replace the config's [gains] by a gains file (e.g. RUN/best-gains.toml): they hold the
    /// untuned loops and (tune.include_config_gains) start the search.
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Run directory (default: runs/tune-YYYYMMDD-HHMMSS, UTC).
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue the run in DIR from its checkpoint (stop criteria may be changed).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "config"])]
    pub resume: Option<PathBuf>,
    /// Print the resolved configuration (TOML) and exit.
    #[arg(long)]
    pub dump_config: bool,
}

impl TuneArgs {
    /// The run these flags describe: each tune flag sets the `[tune]` field of its name.
    pub fn spec(&self) -> anyhow::Result<RunSpec> {
        let mut tune = TuneSettings {
            population: self.population,
            ..Default::default()
        };
        macro_rules! set {
            ($($f:ident),*) => {
                $( if let Some(v) = &self.$f { tune.set_value(stringify!($f), v)?; } )*
            };
        }
        set!(
            optimizer,
            max_evaluations,
            cmaes_population,
            generations,
            seed,
            time_budget,
            stall_generations,
            target_opi,
            elitism,
            tournament_size,
            crossover,
            crossover_rate,
            mutation,
            mutation_rate,
            controller,
            loops,
            scenarios,
            checkpoint_every,
            backend,
            cpu_threads,
            require_hurwitz,
            include_config_gains
        );
        Ok(RunSpec {
            config: self.config.spec(self.gains.as_deref(), None),
            tune,
            adapters: self.adapters.clone(),
            out: self.out.clone(),
            resume: self.resume.clone(),
        })
    }

    /// The resolved configuration and run directory.
    pub fn resolve(&self) -> anyhow::Result<(ResolvedRun, PathBuf)> {
        let run = self.spec()?.resolve(TUNE_DEFAULT)?;
        let dir = run.dir.clone().unwrap_or_else(default_run_dir);
        Ok((run, dir))
    }
}

/// `runs/tune-YYYYMMDD-HHMMSS` (UTC), with a suffix if it exists.
pub fn default_run_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let base = format!(
        "runs/tune-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    );
    let mut p = PathBuf::from(&base);
    let mut k = 2;
    while p.exists() {
        p = PathBuf::from(format!("{base}-{k}"));
        k += 1;
    }
    p
}

/// A progress bar per generation on a terminal; one log line per generation otherwise.
/// Counts generations, or evaluations when the evaluation budget is the only limit.
struct Progress {
    bar: Option<ProgressBar>,
    generations: u64,
    by_evaluations: bool,
    /// The requirements objective: show the feasible fraction and the best violation.
    constrained: bool,
}

impl Progress {
    fn new(generations: u64, max_evaluations: u64, constrained: bool) -> Self {
        let by_evaluations = generations >= NO_GENERATION_LIMIT && max_evaluations > 0;
        let (len, unit) = if by_evaluations {
            (max_evaluations, "evals")
        } else {
            (generations, "gen")
        };
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(&format!(
                    "{unit} {{pos}}/{{len}} [{{bar:25.cyan/blue}}] {{elapsed_precise}} (eta {{eta}}) {{msg}}"
                ))
                .expect("template")
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            bar,
            generations,
            by_evaluations,
            constrained,
        }
    }

    fn position(&self, state: &State) -> u64 {
        if self.by_evaluations {
            state.evaluations
        } else {
            state.generation
        }
    }
}

impl Observer<AnyState> for Progress {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        match event {
            Event::Started { resumed } => {
                if let Some(b) = &self.bar {
                    b.set_position(self.position(state));
                }
                if resumed {
                    let msg = format!(
                        "resuming at generation {} (best OPI {:.6})",
                        state.generation, state.best_fitness.value
                    );
                    match &self.bar {
                        Some(b) => b.println(msg),
                        None => eprintln!("{msg}"),
                    }
                }
            }
            Event::Generation => {
                let h = state.history.last().expect("a generation was recorded");
                let feasibility = if !self.constrained {
                    String::new()
                } else if state.best_fitness.feasible() {
                    format!("feasible {:.0}% ", 100.0 * h.feasible)
                } else {
                    format!(
                        "feasible none, best violation {:.4} ",
                        state.best_fitness.infeasibility
                    )
                };
                let msg = format!(
                    "{feasibility}best {:.6} (ever {:.6}) mean {:.6} diverged {} evals {} {:.0} evals/s",
                    h.best,
                    state.best_fitness.value,
                    h.mean,
                    h.diverged,
                    h.total_evaluations,
                    h.evals_per_s
                );
                match &self.bar {
                    Some(b) => {
                        b.set_message(msg);
                        b.set_position(self.position(state));
                    }
                    None => eprintln!(
                        "gen {}/{} {} std {:.3e} elapsed {:.1} s",
                        h.generation,
                        if self.generations >= NO_GENERATION_LIMIT {
                            "-".to_string()
                        } else {
                            self.generations.to_string()
                        },
                        msg,
                        h.std,
                        h.elapsed_s
                    ),
                }
            }
            Event::Finished(_) => {
                if let Some(b) = &self.bar {
                    b.abandon();
                }
            }
        }
        Ok(())
    }
}

pub fn run(args: TuneArgs) -> anyhow::Result<()> {
    let (run, dir) = args.resolve()?;
    let cfg = run.config.clone();
    if args.dump_config {
        print!("{}", cfg.to_toml());
        return Ok(());
    }
    let state = run.start_state(&dir)?;
    // Before anything is allocated or printed.
    tuning::check_memory(&cfg, tuning::available_memory())?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond Ctrl-C: exiting without saving the last generation");
                std::process::exit(130);
            }
            eprintln!("\nCtrl-C: stopping after this generation (again to quit now)");
        }) {
            eprintln!("warning: cannot catch Ctrl-C: {e}");
        }
    }
    let chosen = choose_evaluator(cfg.tune.backend, cfg.tune.cpu_threads, &cfg.gpu.adapters)?;
    common::say_fallback(chosen.fallback.as_ref());
    let evaluator = chosen.evaluator;
    let t = &cfg.tune;
    let scen = [quadtune::tuning::problem::scored_on(&cfg)];
    eprintln!(
        "tuning {} loops [{}] ({} genes) on {} (dt {} s, T {}), {}, {} generations, {} \
         evaluations, budget {}, seed {}, {} -> {}",
        t.controller.name().to_uppercase(),
        t.loops.join(", "),
        t.genes().len(),
        scen.join(", "),
        cfg.sim.dt,
        cfg.sim
            .horizon
            .map_or("paper's".to_string(), |h| format!("{h} s")),
        match t.optimizer {
            OptimizerKind::Ga => format!("GA population {}", optimizer_population(t)),
            OptimizerKind::Nsga2 => format!("NSGA-II population {}", optimizer_population(t)),
            OptimizerKind::Cmaes => format!(
                "CMA-ES population {} (IPOP, {} restarts)",
                optimizer_population(t),
                t.cmaes_restarts
            ),
        },
        if t.generations >= NO_GENERATION_LIMIT {
            "no limit on".to_string()
        } else {
            t.generations.to_string()
        },
        if t.max_evaluations > 0 {
            format!("at most {}", t.max_evaluations)
        } else {
            "no limit on".to_string()
        },
        if t.time_budget_s > 0.0 {
            format!("{} s", t.time_budget_s)
        } else {
            "none".to_string()
        },
        t.seed,
        evaluator.name(),
        dir.display()
    );
    let wall = std::time::Instant::now();
    let progress = Progress::new(
        t.generations,
        t.max_evaluations,
        t.objective == quadtune::config::tune_section::Objective::Requirements,
    );
    let out = tuning::run_with(
        &cfg,
        &dir,
        state,
        Some(stop),
        vec![Box::new(progress)],
        evaluator,
    )?;
    let s = &out.state;
    eprintln!(
        "stopped at generation {}: {}; best {}{} after {} simulations, {:.1} s \
         (this invocation {:.1} s)",
        s.generation,
        out.reason,
        best_line(&cfg.tune, &s.best_fitness),
        if s.best_fitness.diverged {
            " (diverged)"
        } else {
            ""
        },
        s.evaluations,
        s.elapsed_s,
        wall.elapsed().as_secs_f64()
    );
    if let Some(f) = &out.margin_filter {
        eprintln!(
            "{} ({} of {} candidates checked, {} runs, {:.1} s)",
            f.message,
            f.checked.len(),
            f.candidates,
            f.simulations,
            f.wall_s
        );
    }
    if t.objective == quadtune::config::tune_section::Objective::Requirements {
        // The candidate best-gains.toml holds.
        let kept = out
            .margin_filter
            .as_ref()
            .map_or(s.best_fitness, |f| f.chosen().fitness);
        let verdict = quadtune::tuning::judge(&cfg, &out.best_gains);
        if kept.feasible() && verdict.feasible {
            eprintln!("the best meets every requirement of [requirements]");
        } else {
            eprintln!(
                "no candidate meets [requirements]: the closest (violation {:.4}) misses {}",
                kept.infeasibility.max(verdict.violation),
                verdict.unmet().join(", ")
            );
        }
    }
    let best = dir.join(files::BEST_GAINS);
    eprintln!(
        "score on the paper's 50 s step: quadtune-gpu simulate --gains {}",
        display(&best)
    );
    println!("{}", dir.display());
    Ok(())
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

/// "OPI x" (paper objective) or "score x (OPI y + oscillation penalty z)" (flyable).
fn best_line(
    t: &quadtune::config::tune_section::TuneConfig,
    f: &quadtune::optim::Fitness,
) -> String {
    use quadtune::config::tune_section::Objective;
    use quadtune::instances::aggregate::Aggregate;
    match (t.objective, t.aggregate, f.objectives) {
        (Objective::Paper, ..) => format!("OPI {:.6}", f.value),
        (Objective::Requirements, ..) if f.infeasibility > 0.0 => {
            format!(
                "score {:.6}, requirements violation {:.6}",
                f.value, f.infeasibility
            )
        }
        (Objective::Requirements, ..) => format!("score {:.6}, every requirement met", f.value),
        (Objective::Flyable, Aggregate::Mean, Some(j)) if !f.diverged => {
            let opi = j[0] + j[1];
            format!(
                "score {:.6} (OPI {opi:.6} + oscillation penalty {:.6})",
                f.value,
                (f.value - opi).max(0.0)
            )
        }
        _ => format!("score {:.6}", f.value),
    }
}
