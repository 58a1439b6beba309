//! Throughput of the evaluators: evaluations/s and instance-steps/s for populations of 256,
//! 1024, 4096 and 16384 on the step scenario, T = 10 s, dt = 1 ms, on each backend present
//! (CPU 1 thread, CPU all threads, the GPU adapter by name). Not a timed test:
//!
//!     cargo bench --bench throughput
//!
//! Environment (all optional):
//! - `QT_BENCH_SIZES=256,1024`     population sizes (default 256,1024,4096,16384)
//! - `QT_BENCH_BACKENDS=cpu1,cpu,gpu` which backends (default all; gpu = any adapter,
//!   lavapipe included; `QUADTUNE_ADAPTER` picks one by name)
//! - `QT_BENCH_HORIZON=10`, `QT_BENCH_DT=0.001`  the run
//! - `QT_BENCH_BUDGET_S=120`  skip a size when the previous size's time, scaled, predicts
//!   more than this many seconds (keeps a full run bounded on slow machines: lavapipe, 2 cores)
//!
//! Prints a Markdown table. The GPU figure includes uploading genomes and reading costs back
//! (what a GA generation pays); buffers are built by an untimed warm-up of the same size.

use quadtune::config::Config;
use quadtune::evaluator::{CpuEvaluator, Evaluator, Genome, GpuEvaluator, GpuOptions};
use quadtune::gpu::{AdapterPolicy, GpuContext};
use quadtune::scenario::Scenario;
use std::time::Instant;

fn env<T: std::str::FromStr>(k: &str, d: T) -> T {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

fn main() {
    let sizes: Vec<usize> = std::env::var("QT_BENCH_SIZES")
        .unwrap_or_else(|_| "256,1024,4096,16384".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let backends: Vec<String> = std::env::var("QT_BENCH_BACKENDS")
        .unwrap_or_else(|_| "cpu1,cpu,gpu".into())
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let horizon: f64 = env("QT_BENCH_HORIZON", 10.0);
    let dt: f64 = env("QT_BENCH_DT", 1e-3);
    let budget: f64 = env("QT_BENCH_BUDGET_S", 120.0);

    let cfg = Config::from_toml_str(
        include_str!("../configs/paper-nlpid.toml"),
        "configs/paper-nlpid.toml",
    )
    .expect("config");
    let mut physics = cfg.physics();
    physics.sim.horizon = Some(horizon);
    physics.sim.dt = dt;
    let steps = physics.sim.steps_for(Scenario::Step) as f64;
    let paper = cfg.gains.genome();
    // Perturbed paper gains: realistic, converging individuals.
    let population = |n: usize| -> Vec<Genome> {
        (0..n)
            .map(|k| {
                let mut g = paper;
                for (i, v) in g.iter_mut().enumerate() {
                    if i % 12 < 9 {
                        let u = ((k * 72 + i) as f64 * 0.618_033_988_75).fract();
                        *v *= 0.8 + 0.4 * u;
                    }
                }
                g
            })
            .collect()
    };

    let mut evaluators: Vec<(String, Box<dyn Evaluator>)> = Vec::new();
    for b in &backends {
        match b.as_str() {
            "cpu1" => evaluators.push((
                "CPU, 1 thread".into(),
                Box::new(CpuEvaluator::new(1).unwrap()),
            )),
            "cpu" => {
                let e = CpuEvaluator::new(0).unwrap();
                evaluators.push((format!("CPU, {} threads", e.threads()), Box::new(e)));
            }
            "gpu" => match GpuContext::new(AdapterPolicy::Any) {
                Ok(ctx) => {
                    let name = format!("GPU, {}", ctx.summary.name);
                    let e = GpuEvaluator::new(std::sync::Arc::new(ctx), GpuOptions::default())
                        .expect("GPU evaluator");
                    evaluators.push((name, Box::new(e)));
                }
                Err(e) => eprintln!("gpu: skipped ({e})"),
            },
            other => eprintln!("unknown backend {other:?} (cpu1, cpu, gpu)"),
        }
    }

    println!(
        "step scenario, T = {horizon} s, dt = {dt} s ({steps} steps per run); {} logical CPUs",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!();
    println!("| backend | population | time s | evaluations/s | instance-steps/s |");
    println!("|---|---:|---:|---:|---:|");
    for (name, ev) in evaluators.iter_mut() {
        let mut last: Option<(usize, f64)> = None;
        for &n in &sizes {
            if let Some((m, t)) = last {
                let predicted = t * n as f64 / m as f64;
                if predicted > budget {
                    println!("| {name} | {n} | skipped (predicted {predicted:.0} s > QT_BENCH_BUDGET_S = {budget}) | | |");
                    continue;
                }
            }
            let pop = population(n);
            // Untimed warm-up of the same size (buffers, pipelines), on a 1-step horizon.
            let mut warm = physics;
            warm.sim.horizon = Some(dt);
            ev.evaluate(&warm, &pop, &[Scenario::Step])
                .expect("warm-up");
            let t0 = Instant::now();
            let r = ev
                .evaluate(&physics, &pop, &[Scenario::Step])
                .expect("evaluate");
            let t = t0.elapsed().as_secs_f64();
            assert_eq!(r.len(), n);
            let diverged = r.iter().filter(|c| c.diverged).count();
            println!(
                "| {name} | {n} | {t:.2} | {:.1} | {:.3e} |{}",
                n as f64 / t,
                n as f64 * steps / t,
                if diverged > 0 {
                    format!(" ({diverged} diverged)")
                } else {
                    String::new()
                }
            );
            last = Some((n, t));
        }
    }
}
