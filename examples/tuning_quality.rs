//! Tuning quality per evaluation: for each optimiser and seed, one run on
//! the default case (`configs/default.toml`, CPU lane evaluator) to the largest budget; the
//! best OPI reached by each budget is read from the run's history (best so far over the
//! generations whose running total of simulations is within the budget), so budgets share
//! one run; the best by wall time likewise. Prints two Markdown tables: per budget the median
//! and range over the seeds and the time taken, then one row per optimiser with the best at
//! each budget and at each wall time.
//!
//! `cargo run --release --example tuning_quality`. Environment:
//! - `QT_TQ_SEEDS`: `N` (seeds 1..=N, default 5), `A-B` or `A,B,C`.
//! - `QT_TQ_BUDGETS`: evaluations, default `2000,10000,50000`.
//! - `QT_TQ_OPTIMIZERS`: default `ga,cmaes,nsga2`; also `cmaes-4096` (CMA-ES, first
//!   population 4096, IPOP restarts) and `ga-4096` (GA, population 4096), the GPU user's
//!   comparison; a `-known` suffix (`cmaes-known`, `ga-4096-known`) starts from the
//!   config's gains (`tune.include_config_gains`) instead of a blank start.
//!   `NAME@B1,B2` is not supported: budgets are shared.
//! - `QT_TQ_TIMES`: wall times in seconds at which the best so far is also read, default
//!   `2,5,10` (the second table's columns), from a second run per seed with
//!   `tune.time_budget_s` = the longest and no evaluation budget; `*`: some run had already
//!   stopped by then (its optimiser's own stop). Empty (`QT_TQ_TIMES=`): no timed runs.
//! - `QT_TQ_THREADS`: evaluator threads (0 = every core, the default).
//! - `QT_TQ_BACKEND`: `cpu` (the lane evaluator, the default), `gpu` (any adapter, lavapipe
//!   included) or `reference`.
//! - `QT_TQ_OBJECTIVE`: `paper` (eq. 19 alone, the default: the optimisers are compared on
//!   the OPI, as the pycma peer is) or `flyable` (the tuner's default objective).
//! - `QT_TQ_JSON`: also write every run's readings to this file.
//! - `QT_TQ_SET`: configuration overrides for every run, `;`-separated `key=value` as the
//!   CLI's `--set` (`QT_TQ_SET='tune.cmaes_step_size="per-block"'`); the benchmark's own
//!   settings (optimiser, objective, seed, budgets, start) are applied after them.
//!
//! NSGA-II's figure is its best OPI so far, which is the lowest-OPI member of a front it
//! evaluated (the OPI = J1 + J2 minimiser of a population is non-dominated); the run's
//! final population is checked against it and a difference is reported.

use quadtune::config::tune_section::{Objective, OptimizerKind, NO_GENERATION_LIMIT};
use quadtune::config::Config;
use quadtune::evaluator::{make_evaluator, Backend};
use quadtune::optim::{GenerationStats, TerminationReason};
use std::time::Instant;

/// One optimiser setting of the benchmark.
#[derive(Debug, Clone)]
struct Setting {
    name: String,
    kind: OptimizerKind,
    /// GA / NSGA-II population or CMA-ES's first population (None: the config's default).
    population: Option<usize>,
    /// Start from the config's gains (`tune.include_config_gains`) instead of a blank start.
    known: bool,
}

/// `NAME[-POPULATION][-known]`: `cmaes`, `ga-4096`, `cmaes-known`, `cmaes-32-known`.
fn parse_setting(s: &str) -> anyhow::Result<Setting> {
    let mut parts = s.split('-');
    let base = parts.next().unwrap_or_default();
    let kind = match base {
        "ga" => OptimizerKind::Ga,
        "cmaes" => OptimizerKind::Cmaes,
        "nsga2" => OptimizerKind::Nsga2,
        _ => anyhow::bail!(
            "QT_TQ_OPTIMIZERS: unknown optimiser {s:?} (allowed: ga, cmaes, nsga2, optionally \
             with -POPULATION and -known, e.g. cmaes-4096, cmaes-known)"
        ),
    };
    let (mut population, mut known) = (None, false);
    for p in parts {
        if p == "known" && !known {
            known = true;
        } else if population.is_none() && !known {
            let v = p.parse::<usize>().map_err(|_| {
                anyhow::anyhow!(
                    "QT_TQ_OPTIMIZERS: {p:?} in {s:?} is neither a population (a positive \
                     integer) nor \"known\""
                )
            })?;
            anyhow::ensure!(
                v >= 1,
                "QT_TQ_OPTIMIZERS: population in {s:?} must be at least 1"
            );
            population = Some(v);
        } else {
            anyhow::bail!(
                "QT_TQ_OPTIMIZERS: {s:?} is not NAME[-POPULATION][-known] (e.g. cmaes-32-known)"
            );
        }
    }
    Ok(Setting {
        name: s.to_string(),
        kind,
        population,
        known,
    })
}

/// `N` (1..=N), `A-B` or `A,B,C`.
fn parse_seeds(s: &str) -> anyhow::Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("QT_TQ_SEEDS: {s:?} is not N, A-B or A,B,C (positive integers)");
    let seeds: Vec<u64> = if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        anyhow::ensure!(a <= b, bad());
        (a..=b).collect()
    } else if s.contains(',') {
        s.split(',')
            .map(|x| x.trim().parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?
    } else {
        let n: u64 = s.trim().parse().map_err(|_| bad())?;
        (1..=n).collect()
    };
    anyhow::ensure!(!seeds.is_empty(), bad());
    Ok(seeds)
}

/// Best score and elapsed time of the last generation within `budget` simulations, if any
/// generation fits (a 4096 population cannot be read at 2,000 evaluations).
fn reading(history: &[GenerationStats], budget: u64) -> Option<(f64, f64)> {
    let within: Vec<&GenerationStats> = history
        .iter()
        .filter(|h| h.total_evaluations <= budget)
        .collect();
    let last = within.last()?;
    let best = within.iter().map(|h| h.best).fold(f64::INFINITY, f64::min);
    Some((best, last.elapsed_s))
}

/// Best score of the generations finished within `seconds` of the run's elapsed time, and
/// whether the run was still going then (false: it had stopped earlier, by its optimiser's
/// own stop, so the reading is the run's final best). `to_time_budget`: the run stopped at
/// its time budget, so it was going until then.
fn reading_at_time(
    history: &[GenerationStats],
    seconds: f64,
    to_time_budget: bool,
) -> Option<(f64, bool)> {
    let best = history
        .iter()
        .filter(|h| h.elapsed_s <= seconds)
        .map(|h| h.best)
        .fold(f64::INFINITY, f64::min);
    let running = to_time_budget || history.last().is_some_and(|h| h.elapsed_s > seconds);
    best.is_finite().then_some((best, running))
}

/// One tuning run in `dir` on a fresh evaluator; the run files are removed afterwards.
fn tune_in(
    cfg: &Config,
    dir: &std::path::Path,
    backend: Backend,
    threads: usize,
) -> anyhow::Result<quadtune::tuning::Outcome> {
    let evaluator = make_evaluator(backend, threads)?;
    let out = quadtune::tuning::run_with(cfg, dir, None, None, Vec::new(), evaluator);
    let _ = std::fs::remove_dir_all(dir);
    out
}

/// (median, min, max) of the values, None when there are none.
fn spread(values: &[f64]) -> Option<(f64, f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    Some((median(&mut v), lo, hi))
}

/// `median [min-max]` of the values, or `-` when there are none.
fn summary(values: &[f64]) -> String {
    spread(values).map_or("-".into(), |(m, lo, hi)| {
        format!("{m:.3} [{lo:.3}-{hi:.3}]")
    })
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

struct RunResult {
    seed: u64,
    /// Per budget: (best OPI, evaluator+host seconds to that point, evaluations used).
    readings: Vec<Option<(f64, f64, u64)>>,
    /// Per wall time: (best OPI, the run was still going then).
    timed: Vec<Option<(f64, bool)>>,
    wall_s: f64,
    evaluations: u64,
    reason: String,
    front_best: Option<f64>,
}

/// The default case with `QT_TQ_SET`'s `;`-separated `key=value` overrides (as `--set`).
fn base_config(overrides: &str) -> anyhow::Result<Config> {
    let overrides: Vec<String> = overrides
        .split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    Config::from_toml_str(
        include_str!("../configs/default.toml"),
        "configs/default.toml",
    )?
    .with_overrides(&overrides)
    .map_err(|e| anyhow::anyhow!("QT_TQ_SET: {e}"))
}

fn main() -> anyhow::Result<()> {
    let base = base_config(&std::env::var("QT_TQ_SET").unwrap_or_default())?;
    let seeds = parse_seeds(&std::env::var("QT_TQ_SEEDS").unwrap_or_else(|_| "5".into()))?;
    let mut budgets: Vec<u64> = std::env::var("QT_TQ_BUDGETS")
        .unwrap_or_else(|_| "2000,10000,50000".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<u64>()
                .ok()
                .filter(|&b| b > 0)
                .ok_or_else(|| anyhow::anyhow!("QT_TQ_BUDGETS: {s:?} must be a positive integer"))
        })
        .collect::<Result<_, _>>()?;
    budgets.sort_unstable();
    budgets.dedup();
    let times: Vec<f64> = std::env::var("QT_TQ_TIMES")
        .unwrap_or_else(|_| "2,5,10".into())
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|&t| t.is_finite() && t > 0.0)
                .ok_or_else(|| {
                    anyhow::anyhow!("QT_TQ_TIMES: {s:?} must be a positive number of seconds")
                })
        })
        .collect::<Result<_, _>>()?;
    let settings: Vec<Setting> = std::env::var("QT_TQ_OPTIMIZERS")
        .unwrap_or_else(|_| "ga,cmaes,nsga2".into())
        .split(',')
        .map(|s| parse_setting(s.trim()))
        .collect::<Result<_, _>>()?;
    let threads: usize = std::env::var("QT_TQ_THREADS").map_or(Ok(0), |s| {
        s.parse()
            .map_err(|_| anyhow::anyhow!("QT_TQ_THREADS: {s:?} must be a non-negative integer"))
    })?;
    let backend = match std::env::var("QT_TQ_BACKEND").as_deref() {
        Err(_) | Ok("cpu") => Backend::Cpu,
        Ok("gpu") => Backend::Gpu,
        Ok("reference") => Backend::Reference,
        Ok(b) => anyhow::bail!("QT_TQ_BACKEND: {b:?} must be cpu, gpu or reference"),
    };
    let objective = match std::env::var("QT_TQ_OBJECTIVE").as_deref() {
        Err(_) | Ok("paper") => Objective::Paper,
        Ok("flyable") => Objective::Flyable,
        Ok(o) => anyhow::bail!("QT_TQ_OBJECTIVE: {o:?} must be paper or flyable"),
    };
    let max_budget = *budgets.last().expect("at least one budget");

    let mut all: Vec<(Setting, Vec<RunResult>)> = Vec::new();
    for set in &settings {
        let mut runs = Vec::new();
        for &seed in &seeds {
            let mut cfg = base.clone();
            let t = &mut cfg.tune;
            t.optimizer = set.kind;
            t.objective = objective;
            t.seed = seed;
            t.max_evaluations = max_budget;
            t.generations = NO_GENERATION_LIMIT;
            t.time_budget_s = 0.0;
            t.checkpoint_every = 0;
            t.backend = backend;
            // A blank start, as the pycma peer, unless the setting names "known".
            t.include_config_gains = set.known;
            t.cpu_threads = threads;
            if let Some(p) = set.population {
                t.set_optimizer_population(p);
            }
            let dir = std::env::temp_dir().join(format!(
                "quadtune-tq-{}-{}-{seed}",
                std::process::id(),
                set.name
            ));
            let t0 = Instant::now();
            let out = tune_in(&cfg, &dir, backend, threads)?;
            let wall_s = t0.elapsed().as_secs_f64();
            let h = &out.state.history;
            let readings = budgets
                .iter()
                .map(|&b| {
                    reading(h, b).map(|(best, el)| {
                        let used = h
                            .iter()
                            .filter(|r| r.total_evaluations <= b)
                            .map(|r| r.total_evaluations)
                            .max()
                            .unwrap_or(0);
                        (best, el, used)
                    })
                })
                .collect();
            // The wall-time readings come from a run of their own with only a time budget
            // (as a user's `tune.time_budget_s`): the optimiser is not told an evaluation
            // budget there.
            let timed = match times.iter().copied().reduce(f64::max) {
                None => Vec::new(),
                Some(longest) => {
                    let mut tc = cfg.clone();
                    tc.tune.max_evaluations = 0;
                    tc.tune.time_budget_s = longest;
                    let out = tune_in(&tc, &dir.with_extension("timed"), backend, threads)?;
                    let full = out.reason == TerminationReason::TimeBudget;
                    times
                        .iter()
                        .map(|&t| reading_at_time(&out.state.history, t, full))
                        .collect()
                }
            };
            let front_best = (set.kind == OptimizerKind::Nsga2).then(|| {
                out.state
                    .fitness()
                    .iter()
                    .map(|f| f.value)
                    .fold(f64::INFINITY, f64::min)
            });
            let r = RunResult {
                seed,
                readings,
                timed,
                wall_s,
                evaluations: out.state.evaluations,
                reason: out.reason.to_string(),
                front_best,
            };
            // Every reading, so that a benchmark cut short still leaves its finished runs.
            let at: Vec<String> = budgets
                .iter()
                .zip(&r.readings)
                .map(|(b, x)| match x {
                    Some((v, t, _)) => format!("{b}: {v:.4} at {t:.1} s"),
                    None => format!("{b}: -"),
                })
                .chain(times.iter().zip(&r.timed).map(|(t, x)| match x {
                    Some((v, _)) => format!("{t} s: {v:.4}"),
                    None => format!("{t} s: -"),
                }))
                .collect();
            eprintln!(
                "{} seed {seed}: best {:.4} after {} evaluations, {:.1} s ({}){}; {}",
                set.name,
                out.state.best_fitness.value,
                r.evaluations,
                wall_s,
                r.reason,
                front_best.map_or(String::new(), |f| format!(", final front's best {f:.4}")),
                at.join(", ")
            );
            runs.push(r);
        }
        all.push((set.clone(), runs));
    }

    println!(
        "Default case (configs/default.toml, 72 genes, 15 s step at dt = 2 ms), CPU lane \
         evaluator, seeds {:?}; best OPI so far, median [min-max] over the seeds; time: \
         median seconds to reach the budget (from the run's history); wall: whole run.\n",
        seeds
    );
    println!("| optimiser | evaluations | seeds | median best OPI | range | median time (s) |");
    println!("|---|---:|---:|---:|---|---:|");
    for (set, runs) in &all {
        for (k, &b) in budgets.iter().enumerate() {
            let got: Vec<(f64, f64, u64)> = runs.iter().filter_map(|r| r.readings[k]).collect();
            if got.is_empty() {
                println!("| {} | {b} | 0 | - | - | - |", set.name);
                continue;
            }
            let opi: Vec<f64> = got.iter().map(|g| g.0).collect();
            let mut tm: Vec<f64> = got.iter().map(|g| g.1).collect();
            let (mid, lo, hi) = spread(&opi).expect("got is not empty");
            let used = got.iter().map(|g| g.2).min().unwrap_or(0);
            println!(
                "| {} | {b}{} | {} | {:.4} | {:.4}-{:.4} | {:.1} |",
                set.name,
                if used < b {
                    format!(" (used >= {used})")
                } else {
                    String::new()
                },
                got.len(),
                mid,
                lo,
                hi,
                median(&mut tm)
            );
        }
        let mut wall: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
        eprintln!(
            "{}: wall per run median {:.1} s (to {max_budget} evaluations)",
            set.name,
            median(&mut wall)
        );
    }

    // One row per optimiser: the best OPI by evaluations and by wall time, median
    // [min-max] over the seeds; "*": some run had ended (budget or own stop) before that time.
    println!("\nBest OPI, median [min-max] over the seeds, by evaluations and by wall time:\n");
    let mut head = String::from("| optimiser |");
    let mut rule = String::from("|---|");
    for b in &budgets {
        head += &format!(" {b} |");
        rule += "---:|";
    }
    for t in &times {
        head += &format!(" {t} s |");
        rule += "---:|";
    }
    println!("{head}\n{rule}");
    for (set, runs) in &all {
        let mut line = format!("| {} |", set.name);
        for k in 0..budgets.len() {
            let v: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.readings[k].map(|x| x.0))
                .collect();
            line += &format!(" {} |", summary(&v));
        }
        for k in 0..times.len() {
            let v: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.timed[k].map(|x| x.0))
                .collect();
            let ended = runs.iter().any(|r| r.timed[k].is_some_and(|x| !x.1));
            line += &format!(" {}{} |", summary(&v), if ended { " *" } else { "" });
        }
        println!("{line}");
    }

    if let Ok(path) = std::env::var("QT_TQ_JSON") {
        let budgets = &budgets;
        let times = &times;
        let j: Vec<serde_json::Value> = all
            .iter()
            .flat_map(|(set, runs)| {
                runs.iter().map(move |r| {
                    serde_json::json!({
                        "optimizer": set.name,
                        "seed": r.seed,
                        "wall_s": r.wall_s,
                        "evaluations": r.evaluations,
                        "reason": r.reason,
                        "final_front_best": r.front_best,
                        "readings": budgets.iter().zip(&r.readings).map(|(b, x)| {
                            serde_json::json!({
                                "budget": b,
                                "best_opi": x.map(|v| v.0),
                                "time_s": x.map(|v| v.1),
                                "evaluations_used": x.map(|v| v.2),
                            })
                        }).collect::<Vec<_>>(),
                        "timed": times.iter().zip(&r.timed).map(|(t, x)| {
                            serde_json::json!({
                                "seconds": t,
                                "best_opi": x.map(|v| v.0),
                                "running": x.map(|v| v.1),
                            })
                        }).collect::<Vec<_>>(),
                    })
                })
            })
            .collect();
        std::fs::write(&path, serde_json::to_string_pretty(&j)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(generation: u64, best: f64, total: u64) -> GenerationStats {
        GenerationStats {
            generation,
            best,
            mean: 0.0,
            std: 0.0,
            diverged: 0,
            evaluations: 0,
            evals_per_s: 0.0,
            elapsed_s: generation as f64,
            total_evaluations: total,
        }
    }

    #[test]
    fn reading_is_the_best_so_far_within_the_budget() {
        // The generation best can rise again (NSGA-II, CMA-ES restarts): best so far counts.
        let h = [row(0, 3.0, 100), row(1, 1.0, 200), row(2, 2.0, 300)];
        assert_eq!(reading(&h, 50), None);
        assert_eq!(reading(&h, 100), Some((3.0, 0.0)));
        assert_eq!(reading(&h, 299), Some((1.0, 1.0)));
        assert_eq!(reading(&h, 300), Some((1.0, 2.0)));
    }

    #[test]
    fn reading_at_time_is_the_best_within_the_seconds() {
        // elapsed_s = generation in `row`.
        let h = [row(1, 3.0, 100), row(2, 1.0, 200), row(4, 2.0, 300)];
        assert_eq!(reading_at_time(&h, 0.5, false), None);
        assert_eq!(reading_at_time(&h, 1.0, false), Some((3.0, true)));
        assert_eq!(reading_at_time(&h, 3.0, false), Some((1.0, true)));
        // After the last generation the run had stopped: its final best, flagged, unless it
        // stopped at its time budget.
        assert_eq!(reading_at_time(&h, 10.0, false), Some((1.0, false)));
        assert_eq!(reading_at_time(&h, 10.0, true), Some((1.0, true)));
        assert_eq!(summary(&[]), "-");
        assert_eq!(summary(&[0.3, 0.1, 0.2]), "0.200 [0.100-0.300]");
    }

    #[test]
    fn seeds_and_settings_parse_or_name_the_variable() {
        assert_eq!(parse_seeds("3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("4-6").unwrap(), vec![4, 5, 6]);
        assert_eq!(parse_seeds("2,9").unwrap(), vec![2, 9]);
        assert!(parse_seeds("x")
            .unwrap_err()
            .to_string()
            .contains("QT_TQ_SEEDS"));
        assert_eq!(parse_setting("cmaes-4096").unwrap().population, Some(4096));
        let k = parse_setting("cmaes-known").unwrap();
        assert!(k.known && k.population.is_none() && k.kind == OptimizerKind::Cmaes);
        let k = parse_setting("cmaes-32-known").unwrap();
        assert!(k.known && k.population == Some(32));
        assert!(!parse_setting("ga").unwrap().known);
        for bad in ["cmaes-0", "cmaes-known-32", "cmaes-x", "cmaes-known-known"] {
            assert!(
                parse_setting(bad)
                    .unwrap_err()
                    .to_string()
                    .contains("QT_TQ_OPTIMIZERS"),
                "{bad}"
            );
        }
        assert!(parse_setting("pso")
            .unwrap_err()
            .to_string()
            .contains("QT_TQ_OPTIMIZERS"));
        let mut v = [3.0, 1.0, 2.0, 4.0];
        assert_eq!(median(&mut v), 2.5);
    }

    #[test]
    fn overrides_apply_in_order_or_name_the_variable_and_field() {
        let c =
            base_config(" tune.cmaes_sigma0=0.3 ; tune.cmaes_step_size=\"per-block\";").unwrap();
        assert_eq!(c.tune.cmaes_sigma0, 0.3);
        assert_eq!(
            c.tune.cmaes_step_size,
            quadtune::config::tune_section::CmaesStepSize::PerBlock
        );
        assert_eq!(base_config("").unwrap().tune.cmaes_sigma0, 0.25);
        let e = base_config("tune.cmaes_sigma0=7").unwrap_err().to_string();
        assert!(e.contains("QT_TQ_SET") && e.contains("cmaes_sigma0"), "{e}");
    }
}
