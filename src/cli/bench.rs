//! `quadtune-gpu bench`: evaluations per second (one individual over one scenario) and
//! instance-steps per second of every backend present, for a range of population sizes and
//! both controller-update modes, with the machine, the CPU features and the adapter used.
//!
//! The population is the paper's NLPID gains perturbed by +-20 % (deterministic): realistic,
//! converging individuals. Each timed evaluation is preceded by an untimed one-step warm-up
//! of the same size (buffers, pipelines); GPU times include uploading the genomes and reading
//! the costs back, as a tuning generation pays them. With `--repeat N` each cell is timed N
//! times, the configurations of one backend, mode and size in turn (on, off, on, off, ...), so
//! that drift of a shared machine hits each alike; a row gives the median.

use super::common::ConfigArgs;
use anyhow::Context;
use clap::Args;
use quadtune::evaluator::{
    Evaluator, Genome, GpuEvaluator, GpuOptions, Isa, LanesEvaluator, ReferenceEvaluator,
    SplitEvaluator,
};
use quadtune::gpu::{AdapterPolicy, AdapterSelection, GpuContext};
use quadtune::instances::Instance;
use quadtune::model::scenario::Scenario;
use quadtune::sim::physics::{ControlUpdate, Physics};
use serde::Serialize;
use std::time::Instant;

use quadtune::config::{SIMULATE_DEFAULT as DEFAULT_CONFIG, TUNE_DEFAULT as TUNE_CONFIG};

#[derive(Debug, Args, Clone)]
pub struct BenchArgs {
    /// Configuration (default: configs/paper-nlpid.toml, the paper's reading) and overrides;
    /// the horizon defaults to 10 s.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Population sizes.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "256,1024,4096,16384,65536"
    )]
    pub sizes: Vec<usize>,
    /// Backends: reference (f64), cpu (f32 lanes, the widest instruction set; interleaved
    /// under every-stage on AVX-512 and in both modes on AVX2), cpu-avx512x2, cpu-avx512,
    /// cpu-avx2x2, cpu-avx2, cpu-baseline (one lane copy each, in both modes), gpu (any
    /// adapter, lavapipe included).
    /// Default: reference, cpu and, when an adapter exists, gpu.
    #[arg(long, value_delimiter = ',')]
    pub backends: Vec<String>,
    /// Controller-update modes.
    #[arg(long, value_delimiter = ',', default_value = "zoh,every-stage")]
    pub modes: Vec<String>,
    /// The step-response accumulators: on, off, or both (`on,off`: a row for each, to show
    /// what they cost).
    #[arg(long, value_delimiter = ',', default_value = "on")]
    pub response: Vec<String>,
    /// Times each cell is timed (1 to 1000), in turn with the other `--response`
    /// configurations of its backend, mode and size; rows give the median, and with both
    /// `on` and `off` a block gives the median and range of the per-pair throughput ratios.
    #[arg(long, default_value_t = 1)]
    pub repeat: u32,
    /// Skip a size when the previous size's time, scaled, predicts more than this for one
    /// timed run, s.
    #[arg(long, default_value_t = 60.0)]
    pub budget_s: f64,
    /// CPU threads (0: every core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Populations at which to time the tuner's host side per generation (breeding, sorting,
    /// statistics, files: everything but the evaluator), for the GA and CMA-ES on the
    /// built-in tuning case; `--host-sizes` with no value skips it.
    #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "4096,65536")]
    pub host_sizes: Vec<usize>,
    /// GPU adapters to split each batch among (all, a count N, or indices / names, e.g.
    /// 0,1): adds a `gpu-xN` row beside the one-adapter `gpu` row, with the split of each
    /// batch and the speed-up against one adapter.
    #[arg(long, value_parser = super::common::adapters, value_name = "all|N|NAME,...")]
    pub adapters: Option<AdapterSelection>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// An evaluator under test: one, or a split over several adapters (whose split is reported).
enum BenchEv {
    One(Box<dyn Evaluator>),
    Split(SplitEvaluator),
}

impl BenchEv {
    fn get(&mut self) -> &mut dyn Evaluator {
        match self {
            BenchEv::One(e) => e.as_mut(),
            BenchEv::Split(s) => s,
        }
    }

    /// Genomes per part in the last batch (a split only).
    fn split(&self) -> Option<Vec<usize>> {
        match self {
            BenchEv::One(_) => None,
            BenchEv::Split(s) => Some(s.last_split().iter().map(|p| p.genomes).collect()),
        }
    }
}

/// A split row's time against the one-adapter row of the same mode and population.
#[derive(Debug, Serialize)]
struct SplitRow {
    mode: String,
    response: String,
    population: usize,
    one_adapter_s: f64,
    split_s: f64,
    speedup: f64,
    /// Genomes per part in the timed batch.
    split: Vec<usize>,
}

#[derive(Debug, Serialize)]
struct HostRow {
    optimizer: &'static str,
    population: usize,
    host_ms_per_generation: f64,
    /// The host's share of a generation when the `cpu` backend scores it (the built-in tuning
    /// case's steps per run, at the `cpu` zoh rate measured above for this population).
    share_of_generation_cpu: Option<f64>,
}

/// Host time per generation of the GA and CMA-ES (3 generations, scored by a free problem),
/// and the tuning case's steps per run.
fn host_rows(sizes: &[usize], rows: &[Row]) -> anyhow::Result<(u32, Vec<HostRow>)> {
    let base = quadtune::config::Config::from_toml_str(TUNE_CONFIG, "configs/default.toml")?;
    let steps = base.physics().sim.steps_for(Scenario::Step);
    let tune_steps = steps as f64;
    let mut out = Vec::new();
    for opt in ["ga", "cmaes"] {
        let cfg = base.with_overrides(&[format!("tune.optimizer=\"{opt}\"")])?;
        for &p in sizes.iter().filter(|&&p| p > 0) {
            let host = quadtune::tuning::host_time_per_generation(&cfg, p, 3)?.as_secs_f64();
            // The cpu row of the same population, zoh (the tuning case's mode).
            let rate = rows
                .iter()
                .find(|r| {
                    r.backend == "cpu" && r.mode == "zoh" && r.response == "on" && r.population == p
                })
                .and_then(|r| r.instance_steps_per_s);
            let share = rate.map(|steps_per_s| {
                let eval = p as f64 * tune_steps / steps_per_s;
                host / (host + eval)
            });
            out.push(HostRow {
                optimizer: opt,
                population: p,
                host_ms_per_generation: host * 1e3,
                share_of_generation_cpu: share,
            });
        }
    }
    Ok((steps, out))
}

#[derive(Debug, Serialize)]
struct Machine {
    cpu: String,
    logical_cpus: usize,
    /// The SIMD features the CPU reports that the lane evaluator can use.
    cpu_features: Vec<&'static str>,
    /// The instruction set the `cpu` backend runs under `zoh`, and under `every-stage`.
    lanes_isa: &'static str,
    lanes: usize,
    every_stage_isa: &'static str,
    every_stage_lanes: usize,
    adapter: Option<String>,
    /// The parts of the `gpu-xN` row (`--adapters`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    split_parts: Vec<String>,
}

#[derive(Debug, Serialize)]
struct Row {
    backend: String,
    mode: String,
    /// "on" or "off": the step-response accumulators.
    response: String,
    population: usize,
    /// The median of the timed runs.
    seconds: Option<f64>,
    evaluations_per_s: Option<f64>,
    instance_steps_per_s: Option<f64>,
    /// Every timed run's seconds, in the order run (`--repeat`).
    times_s: Vec<f64>,
    diverged: usize,
    /// Genomes per part in the timed batch (a split over several adapters).
    #[serde(skip_serializing_if = "Option::is_none")]
    split: Option<Vec<usize>>,
    /// Why a cell was not run.
    skipped: Option<String>,
}

pub(super) fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn cpu_features() -> Vec<&'static str> {
    let mut f = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! probe {
            ($($name:tt),*) => {$(
                if std::arch::is_x86_feature_detected!($name) {
                    f.push($name);
                }
            )*};
        }
        probe!("sse4.1", "avx", "avx2", "fma", "avx512f", "avx512vl", "avx512dq");
    }
    f
}

/// The paper's gains, each k and mu scaled by a factor in [0.8, 1.2] (golden-ratio sequence).
fn population(paper: &Genome, n: usize) -> Vec<Genome> {
    (0..n)
        .map(|k| {
            let mut g = *paper;
            for (i, v) in g.iter_mut().enumerate() {
                if i % 12 < 9 {
                    let u = ((k * 72 + i) as f64 * 0.618_033_988_75).fract();
                    *v *= 0.8 + 0.4 * u;
                }
            }
            g
        })
        .collect()
}

/// `--response` values: whether the accumulators are off.
fn parse_response(v: &str) -> anyhow::Result<bool> {
    match v {
        "on" => Ok(false),
        "off" => Ok(true),
        _ => anyhow::bail!("--response {v:?}: the allowed values are on and off"),
    }
}

fn parse_mode(m: &str) -> anyhow::Result<ControlUpdate> {
    match m {
        "zoh" => Ok(ControlUpdate::Zoh),
        "every-stage" => Ok(ControlUpdate::EveryStage),
        _ => anyhow::bail!("--modes: '{m}' is not a mode (allowed: zoh, every-stage)"),
    }
}

/// The evaluators asked for, by name, with their display names.
/// With `adapters`, the one-adapter `gpu` is followed by `gpu-xN`, split over those adapters.
fn evaluators(
    names: &[String],
    threads: usize,
    adapters: Option<&AdapterSelection>,
    adapter: &mut Option<String>,
    split_parts: &mut Vec<String>,
) -> anyhow::Result<Vec<(String, BenchEv)>> {
    let default = vec!["reference".to_string(), "cpu".into(), "gpu?".into()];
    let names = if names.is_empty() { &default } else { names };
    let mut out: Vec<(String, BenchEv)> = Vec::new();
    for n in names {
        match n.as_str() {
            "reference" => out.push((
                "reference".into(),
                BenchEv::One(Box::new(ReferenceEvaluator::new(threads)?)),
            )),
            "cpu" => out.push((
                "cpu".into(),
                BenchEv::One(Box::new(LanesEvaluator::new(threads)?)),
            )),
            "cpu-avx512" => out.push((
                n.clone(),
                BenchEv::One(Box::new(LanesEvaluator::with_isa(threads, Isa::Avx512)?)),
            )),
            "cpu-avx512x2" => out.push((
                n.clone(),
                BenchEv::One(Box::new(LanesEvaluator::with_isa(threads, Isa::Avx512x2)?)),
            )),
            "cpu-avx2x2" => out.push((
                n.clone(),
                BenchEv::One(Box::new(LanesEvaluator::with_isa(threads, Isa::Avx2x2)?)),
            )),
            "cpu-avx2" => out.push((
                n.clone(),
                BenchEv::One(Box::new(LanesEvaluator::with_isa(threads, Isa::Avx2)?)),
            )),
            "cpu-baseline" => out.push((
                n.clone(),
                BenchEv::One(Box::new(LanesEvaluator::with_isa(threads, Isa::Baseline)?)),
            )),
            "gpu" | "gpu?" => match GpuContext::new(AdapterPolicy::Any) {
                Ok(ctx) => {
                    *adapter = Some(ctx.summary.to_string());
                    let e = GpuEvaluator::new(std::sync::Arc::new(ctx), GpuOptions::from_env()?)?;
                    out.push(("gpu".into(), BenchEv::One(Box::new(e))));
                    if let Some(sel) = adapters {
                        let split = SplitEvaluator::on_adapters(
                            sel,
                            AdapterPolicy::Any,
                            GpuOptions::from_env()?,
                        )
                        .with_context(|| format!("--adapters {sel}"))?;
                        *split_parts = split.labels();
                        out.push((format!("gpu-x{}", split.len()), BenchEv::Split(split)));
                    }
                }
                Err(e) if n == "gpu?" => eprintln!("bench: no GPU adapter ({e}); GPU rows skipped"),
                Err(e) => return Err(e).context("--backends gpu"),
            },
            other => anyhow::bail!(
                "--backends: '{other}' is not a backend (allowed: reference, cpu, \
                 cpu-avx512x2, cpu-avx512, cpu-avx2x2, cpu-avx2, cpu-baseline, gpu)"
            ),
        }
    }
    if let Some(sel) = adapters {
        anyhow::ensure!(
            !split_parts.is_empty(),
            "--adapters {sel}: needs gpu among --backends (and an adapter)"
        );
    }
    Ok(out)
}

/// Most times a cell may be timed (`--repeat`).
const MAX_REPEAT: u32 = 1000;

/// The median of a non-empty sample (the mean of the middle two for an even count).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// Throughput with the accumulators on against off, of one backend, mode and population:
/// per pair of alternated runs, off time / on time.
#[derive(Debug, Serialize)]
struct ResponseRatio {
    backend: String,
    mode: String,
    population: usize,
    pairs: usize,
    median: f64,
    min: f64,
    max: f64,
}

/// The on/off ratios of every backend, mode and population timed both ways.
fn response_ratios(rows: &[Row]) -> Vec<ResponseRatio> {
    rows.iter()
        .filter(|r| r.response == "on")
        .filter_map(|on| {
            let off = rows.iter().find(|o| {
                o.response == "off"
                    && o.backend == on.backend
                    && o.mode == on.mode
                    && o.population == on.population
            })?;
            let ratios: Vec<f64> = on
                .times_s
                .iter()
                .zip(&off.times_s)
                .map(|(t_on, t_off)| t_off / t_on)
                .collect();
            (!ratios.is_empty()).then(|| ResponseRatio {
                backend: on.backend.clone(),
                mode: on.mode.clone(),
                population: on.population,
                pairs: ratios.len(),
                median: median(&ratios),
                min: ratios.iter().copied().fold(f64::INFINITY, f64::min),
                max: ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            })
        })
        .collect()
}

/// Each timed split row against the one-adapter `gpu` row of the same mode and population.
fn split_rows(rows: &[Row]) -> Vec<SplitRow> {
    rows.iter()
        .filter(|r| r.backend.starts_with("gpu-x"))
        .filter_map(|r| {
            let one = rows.iter().find(|o| {
                o.backend == "gpu"
                    && o.mode == r.mode
                    && o.response == r.response
                    && o.population == r.population
            })?;
            let (t1, ts) = (one.seconds?, r.seconds?);
            Some(SplitRow {
                mode: r.mode.clone(),
                response: r.response.clone(),
                population: r.population,
                one_adapter_s: t1,
                split_s: ts,
                speedup: t1 / ts,
                split: r.split.clone().unwrap_or_default(),
            })
        })
        .collect()
}

/// One timed evaluation after its untimed one-step warm-up (and, for a split, an untimed
/// full batch): seconds and diverged runs.
fn time_once(
    ev: &mut BenchEv,
    physics: &Physics,
    pop: &[Genome],
    instances: &[Instance],
) -> anyhow::Result<(f64, usize)> {
    let mut warm = *physics;
    warm.sim.horizon = Some(physics.sim.dt);
    ev.get()
        .evaluate(&warm, pop, instances)
        .context("warm-up")?;
    if matches!(ev, BenchEv::Split(_)) {
        // A full batch, so the timed one is split by the full run's rates (a one-step
        // warm-up measures only the fixed costs).
        ev.get()
            .evaluate(physics, pop, instances)
            .context("calibration")?;
    }
    let t0 = Instant::now();
    let r = ev.get().evaluate(physics, pop, instances)?;
    let t = t0.elapsed().as_secs_f64();
    Ok((t, r.iter().filter(|c| c.diverged).count()))
}

/// A row of the table.
fn print_row(row: &Row, steps: u32) {
    let (name, mode_name, resp, n) = (&row.backend, &row.mode, &row.response, row.population);
    match (&row.skipped, row.seconds) {
        (Some(why), _) => {
            println!("| {name} | {mode_name} | {resp} | {n} | skipped ({why}) | | |")
        }
        (None, Some(t)) => println!(
            "| {name} | {mode_name} | {resp} | {n} | {t:.2} | {:.0} | {:.3e} |{}{}",
            n as f64 / t,
            n as f64 * steps as f64 / t,
            if row.diverged > 0 {
                format!(" ({} diverged)", row.diverged)
            } else {
                String::new()
            },
            row.split.as_ref().map_or(String::new(), |s| format!(
                " (split {})",
                s.iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join("+")
            ))
        ),
        (None, None) => println!("| {name} | {mode_name} | {resp} | {n} | - | | |"),
    }
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let mut config = args.config.clone();
    if config.horizon.is_none() {
        config.horizon = Some(10.0);
    }
    let cfg = config.resolve(DEFAULT_CONFIG)?;
    if args.sizes.contains(&0) {
        anyhow::bail!("--sizes: every size must be at least 1");
    }
    if !(args.budget_s.is_finite() && args.budget_s > 0.0) {
        anyhow::bail!("--budget-s = {} is outside (0, inf)", args.budget_s);
    }
    if !(1..=MAX_REPEAT).contains(&args.repeat) {
        anyhow::bail!("--repeat = {} is outside [1, {MAX_REPEAT}]", args.repeat);
    }
    let modes = args
        .modes
        .iter()
        .map(|m| parse_mode(m))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let responses = args
        .response
        .iter()
        .map(|v| parse_response(v))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut adapter = None;
    let mut split_parts = Vec::new();
    let mut evs = evaluators(
        &args.backends,
        args.threads,
        args.adapters.as_ref(),
        &mut adapter,
        &mut split_parts,
    )?;
    let isa = Isa::detect();
    let machine = Machine {
        cpu: cpu_model(),
        logical_cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
        cpu_features: cpu_features(),
        lanes_isa: isa.for_update(ControlUpdate::Zoh).name(),
        lanes: isa.for_update(ControlUpdate::Zoh).lanes(),
        every_stage_isa: isa.for_update(ControlUpdate::EveryStage).name(),
        every_stage_lanes: isa.for_update(ControlUpdate::EveryStage).lanes(),
        adapter,
        split_parts,
    };
    let scenario = Scenario::Step;
    let paper = cfg.gains.genome();
    let base: Physics = cfg.physics();
    let steps = base.sim.steps_for(scenario);
    if !args.json {
        println!(
            "machine: {} ({} logical CPUs); CPU features: {}",
            machine.cpu,
            machine.logical_cpus,
            machine.cpu_features.join(" ")
        );
        println!(
            "cpu backend: {} x {} f32 lanes ({} x {} under every-stage); reference: f64 scalar",
            machine.lanes_isa, machine.lanes, machine.every_stage_isa, machine.every_stage_lanes
        );
        if let Some(a) = &machine.adapter {
            println!("adapter: {a}");
        }
        if !machine.split_parts.is_empty() {
            println!(
                "gpu-x{}: each batch split among {} (by the throughput each showed on the \
                 batch before: an untimed batch of the same size calibrates it)",
                machine.split_parts.len(),
                machine.split_parts.join("; ")
            );
        }
        println!(
            "settings: {} gains +-20 %, {} scenario, T = {} s, dt = {} s ({steps} steps per run), threads = {}{}",
            cfg.gains.kind(), scenario.name(), base.sim.horizon_for(scenario), base.sim.dt,
            if args.threads == 0 { "all".to_string() } else { args.threads.to_string() },
            if args.repeat > 1 {
                format!(", each cell timed {} times in turn (the median)", args.repeat)
            } else {
                String::new()
            }
        );
        println!();
        println!(
            "| backend | mode | response | population | time s | evaluations/s | \
             instance-steps/s |"
        );
        println!("|---|---|---|---:|---:|---:|---:|");
    }
    let mut rows = Vec::new();
    let configs: Vec<(bool, &String)> = responses.iter().copied().zip(&args.response).collect();
    let nominal = Instance::nominal_set(&[scenario]);
    for (name, ev) in evs.iter_mut() {
        for (&mode, mode_name) in modes.iter().zip(&args.modes) {
            // Each configuration's last timed size and median time, for the budget.
            let mut last: Vec<Option<(usize, f64)>> = vec![None; configs.len()];
            for &n in &args.sizes {
                let mut cells: Vec<Row> = configs
                    .iter()
                    .map(|(_, resp)| Row {
                        backend: name.clone(),
                        mode: mode_name.clone(),
                        response: (*resp).clone(),
                        population: n,
                        seconds: None,
                        evaluations_per_s: None,
                        instance_steps_per_s: None,
                        times_s: Vec::new(),
                        diverged: 0,
                        split: None,
                        skipped: None,
                    })
                    .collect();
                let predicted = last
                    .iter()
                    .flatten()
                    .map(|&(m, t)| t * n as f64 / m as f64)
                    .reduce(f64::max);
                if let Some(p) = predicted.filter(|&p| p > args.budget_s) {
                    for row in &mut cells {
                        row.skipped =
                            Some(format!("predicted {p:.0} s > --budget-s {}", args.budget_s));
                    }
                } else {
                    let pop = population(&paper, n);
                    // In turn (on, off, on, off, ...): drift on a shared machine hits each.
                    for _ in 0..args.repeat {
                        for (row, &(off, _)) in cells.iter_mut().zip(&configs) {
                            let mut physics = base;
                            physics.reading.control_update = mode;
                            physics.response_off = off;
                            let (t, diverged) = time_once(ev, &physics, &pop, &nominal)?;
                            row.times_s.push(t);
                            row.diverged = diverged;
                            row.split = ev.split();
                        }
                    }
                    for (row, last) in cells.iter_mut().zip(last.iter_mut()) {
                        let t = median(&row.times_s);
                        row.seconds = Some(t);
                        row.evaluations_per_s = Some(n as f64 / t);
                        row.instance_steps_per_s = Some(n as f64 * steps as f64 / t);
                        *last = Some((n, t));
                    }
                }
                for row in cells {
                    if !args.json {
                        print_row(&row, steps);
                    }
                    rows.push(row);
                }
            }
        }
    }
    let ratios = response_ratios(&rows);
    if !args.json && !ratios.is_empty() {
        println!();
        println!(
            "response on/off: throughput with the accumulators on over off (off time / on \
             time), per pair of runs timed in turn ({} pairs):",
            args.repeat
        );
        println!();
        println!("| backend | mode | population | median | min | max |");
        println!("|---|---|---:|---:|---:|---:|");
        for r in &ratios {
            println!(
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} |",
                r.backend, r.mode, r.population, r.median, r.min, r.max
            );
        }
    }
    let speedups = split_rows(&rows);
    if !args.json && !speedups.is_empty() {
        println!();
        println!("split over several adapters against one:");
        println!();
        println!("| mode | population | one adapter s | split s | speed-up | split |");
        println!("|---|---:|---:|---:|---:|---|");
        for r in &speedups {
            println!(
                "| {} | {} | {:.2} | {:.2} | {:.2}x | {} |",
                r.mode,
                r.population,
                r.one_adapter_s,
                r.split_s,
                r.speedup,
                r.split
                    .iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join("+")
            );
        }
    }
    let (tune_steps, host) = host_rows(&args.host_sizes, &rows)?;
    if !args.json && !host.is_empty() {
        println!();
        println!(
            "host side of a tuning generation (configs/default.toml: {tune_steps} steps per run):"
        );
        println!();
        println!(
            "| optimiser | population | host ms per generation | share of a generation on cpu |"
        );
        println!("|---|---:|---:|---:|");
        for h in &host {
            println!(
                "| {} | {} | {:.1} | {} |",
                h.optimizer,
                h.population,
                h.host_ms_per_generation,
                h.share_of_generation_cpu
                    .map_or("-".into(), |s| format!("{:.1} %", s * 100.0))
            );
        }
    }
    if args.json {
        let j = serde_json::json!({
            "host": host,
            "machine": machine,
            "settings": {
                "gains": cfg.gains.kind(),
                "scenario": scenario.name(),
                "horizon_s": base.sim.horizon_for(scenario),
                "dt_s": base.sim.dt,
                "steps": steps,
                "threads": args.threads,
                "repeat": args.repeat,
                "reading": base.reading,
            },
            "rows": rows,
            "response_ratio": ratios,
            "split_speedup": speedups,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    }
    Ok(())
}
