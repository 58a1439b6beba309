//! `quadtune-gpu simulate`: one controller, one scenario, its figures beside the paper's.

use super::common::{self, ConfigArgs};
use anyhow::Context;
use clap::Args;
use quadtune::analysis::{analyse, Analysis};
use quadtune::config::{Config, SIMULATE_DEFAULT};
use quadtune::instances::stats::{summarise, Summary, REPORT_ALPHA};
use quadtune::model::paper;
use quadtune::model::scenario::Scenario;
use quadtune::model::STATE_NAMES;
use quadtune::report::robust::{run_set, InstanceRun, Saturation};
use quadtune::report::summary::{self, per_axis, unsettled_axes};
use quadtune::sim::cost::AXES;
use quadtune::tuning::spec::check_adapters_backend;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Gains file (TOML with `controller = "nlpid" | "lpid"` and one table per loop), e.g. a
    /// tuning run's best-gains.toml. Replaces the config's [gains].
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Scenario to run (sim.scenario).
    #[arg(long, value_parser = common::choice::<Scenario>())]
    pub scenario: Option<Scenario>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the time series (t, 12 states, references, 6 controls) to this CSV file: every
    /// sample up to 200,000 steps, evenly thinned beyond (the trace kept in memory is bounded).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Evaluator for the costs (ITAE, USQR, OPI): reference (f64, the default: one run takes
    /// milliseconds), cpu (f32 SIMD lanes), gpu (any adapter, lavapipe included) or auto (a
    /// hardware GPU, else the f32 lanes). Trace-based figures (rise, settling, overshoot,
    /// peaks, --csv) always come from the CPU f64 trace.
    #[arg(long, value_parser = common::choice::<quadtune::evaluator::Backend>(), default_value_t = quadtune::evaluator::Backend::Reference)]
    pub backend: quadtune::evaluator::Backend,
    /// GPU adapters for --backend gpu or auto: all, a count N, or indices / names, e.g. 0,1
    /// (gpu.adapters).
    #[arg(long, value_parser = common::adapters, value_name = "all|N|NAME,...")]
    pub adapters: Option<quadtune::gpu::AdapterSelection>,
}

/// The resolved configuration of a `simulate`-like command.
pub fn resolve(
    config: &ConfigArgs,
    gains: Option<&Path>,
    scenario: Option<Scenario>,
) -> anyhow::Result<Config> {
    Ok(config.spec(gains, scenario).resolve(SIMULATE_DEFAULT)?)
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let mut cfg = resolve(&args.config, args.gains.as_deref(), args.scenario)?;
    if let Some(a) = &args.adapters {
        check_adapters_backend(a, args.backend)?;
        cfg.gpu.adapters = a.clone();
    }
    if cfg.scenarios.is_some() {
        if args.scenario.is_some() {
            anyhow::bail!(
                "--scenario does not apply to a [scenarios] set: its instances name their own \
                 scenarios (drop --scenario, or use a config without [scenarios])"
            );
        }
        if args.csv.is_some() {
            anyhow::bail!(
                "--csv writes one run's trace: not available with a [scenarios] set (use a \
                 config without [scenarios])"
            );
        }
        return run_scenario_set(&cfg, args.backend, args.json);
    }
    let physics = cfg.physics();
    let mut a = analyse(
        &physics,
        &cfg.gains,
        cfg.sim.scenario,
        quadtune::analysis::trace_stride(&physics, cfg.sim.scenario),
    );
    if let Some(p) = &args.csv {
        write_csv(p, &a).with_context(|| format!("cannot write {}", p.display()))?;
    }
    let (evaluator, fallback) = summary::apply_backend_costs(
        &mut a,
        &physics,
        &cfg.gains,
        args.backend,
        &cfg.gpu.adapters,
    )?;
    common::say_fallback(fallback.as_ref());
    let saturation = summary::rotor_saturation(&physics, &cfg.gains, a.scenario);
    if args.json {
        let j = summary::summary_json(&a, &physics, &evaluator, saturation.as_ref());
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", table(&a, &cfg));
        print!("{}", oscillation_lines(&cfg, &a.costs.oscillation));
        if let Some(sat) = &saturation {
            print!("{}", saturation_lines(sat, cfg.rotors.max_speed));
        }
        println!(
            "costs (ITAE, USQR, OPI) from {evaluator}; rise, settling, overshoot and peaks \
             from the CPU f64 trace"
        );
    }
    Ok(())
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.prec$}"))
}

/// The human-readable table: ours beside the paper's (step scenario, paper's gains).
pub fn table(a: &Analysis, cfg: &Config) -> String {
    let mut s = String::new();
    let pubd = if a.scenario == Scenario::Step {
        paper::published(&a.controller)
    } else {
        None
    };
    s += &format!(
        "{} on {} (dt = {} s, T = {} s){}\n",
        a.controller.to_uppercase(),
        a.scenario.name(),
        cfg.sim.dt,
        cfg.sim.horizon_for(a.scenario),
        if a.costs.diverged {
            format!("  DIVERGED after {} steps", a.costs.steps)
        } else {
            String::new()
        }
    );
    s += &format!(
        "{:<6} {:>12} {:>12} {:>12} {:>12} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "axis",
        "ITAE",
        "paper",
        "USQR",
        "paper",
        "t_r s",
        "paper",
        "t_s s",
        "paper",
        "Mp %",
        "paper"
    );
    for (i, name) in AXES.iter().enumerate() {
        let ax = &a.axes[i];
        let col = paper::TABLE_AXES.iter().position(|&k| k == i);
        let p = |f: fn(&paper::Published) -> [f64; 4]| pubd.as_ref().zip(col).map(|(p, c)| f(p)[c]);
        s += &format!(
            "{:<6} {:>12.6} {:>12} {:>12.6} {:>12} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
            name,
            ax.itae,
            fmt_opt(p(|p| p.itae), 6),
            ax.usqr,
            fmt_opt(p(|p| p.usqr), 6),
            fmt_opt(ax.rise_s, 3),
            fmt_opt(p(|p| p.rise_s), 3),
            fmt_opt(ax.settle_s, 3),
            fmt_opt(p(|p| p.settle_s), 3),
            fmt_opt(ax.overshoot_pct, 3),
            fmt_opt(p(|p| p.overshoot_pct), 3),
        );
    }
    s += &format!(
        "OPI {:.4}   paper {}\n",
        a.costs.opi,
        fmt_opt(pubd.map(|p| p.opi), 4)
    );
    let (phi, th) = (&a.axes[3], &a.axes[4]);
    s += &format!(
        "phi peaks  min {:>10.4e} max {:>10.4e}   paper (Table 7 row 1) {}\n",
        phi.min,
        phi.max,
        pubd.map_or("-".into(), |p| format!(
            "min {:.4e} max {:.4e}",
            p.phi_peaks.0, p.phi_peaks.1
        ))
    );
    s += &format!(
        "theta peaks min {:>10.4e} max {:>10.4e}   paper (Table 7 row 2) {}\n",
        th.min,
        th.max,
        pubd.map_or("-".into(), |p| format!(
            "min {:.4e} max {:.4e}",
            p.theta_peaks.0, p.theta_peaks.1
        ))
    );
    s
}

/// Writes t, the 12 states (eq. 3's frame, z down), the references (x, y, altitude, psi,
/// phi_de, theta_de), the 6 controls and the tracked altitude.
pub fn write_csv(path: &Path, a: &Analysis) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut header = vec!["t".to_string()];
    header.extend(STATE_NAMES.iter().map(|s| s.to_string()));
    header.extend(
        [
            "x_ref",
            "y_ref",
            "alt_ref",
            "psi_ref",
            "phi_ref",
            "theta_ref",
        ]
        .map(String::from),
    );
    header.extend(["u_x", "u_y", "u_z", "u_phi", "u_theta", "u_psi"].map(String::from));
    writeln!(w, "{}", header.join(","))?;
    for p in &a.trace {
        let mut row = vec![format!("{}", p.t)];
        row.extend(p.state.iter().map(|v| format!("{v}")));
        row.extend(p.reference.iter().map(|v| format!("{v}")));
        row.extend(p.control.iter().map(|v| format!("{v}")));
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()
}

/// Text lines: the oscillation measure per loop, "!" on a loop above its tolerance.
pub fn oscillation_lines(cfg: &Config, measure: &[f64; 6]) -> String {
    let bad = cfg.oscillation.unsettled(measure);
    let mut s = format!(
        "oscillation (RMS dU/dt over the last {} s; ! = above oscillation.tolerance):",
        cfg.oscillation.window
    );
    for (l, name) in AXES.iter().enumerate() {
        let flag = if bad.contains(&l) { "!" } else { "" };
        s += &format!("  {name} {:.3e}{flag}", measure[l]);
    }
    s + "\n"
}

/// Text lines: the share of samples each rotor's commanded speed sat at 0 and at max_speed.
pub fn saturation_lines(sat: &Saturation, max_speed: f64) -> String {
    let pct = |v: &[f64; 4]| {
        v.iter()
            .map(|f| format!("{:.1}", 100.0 * f))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    format!(
        "rotor limits, % of samples (rotors 1 / 2 / 3 / 4): at 0 rad/s {}   at {max_speed} rad/s {}\n",
        pct(&sat.at_zero),
        pct(&sat.at_max)
    )
}

/// `simulate` over a `[scenarios]` set: every instance in f64 (rotor saturation always from
/// there), the costs from the chosen backend, and mean / worst / CVaR of the OPIs.
fn run_scenario_set(
    cfg: &Config,
    backend: quadtune::evaluator::Backend,
    json: bool,
) -> anyhow::Result<()> {
    use quadtune::evaluator::{choose_evaluator, Backend};
    let physics = cfg.physics();
    let instances = cfg.instances();
    let mut runs = run_set(&physics, &cfg.gains, &instances, 0);
    let from = if backend == Backend::Reference {
        summary::REFERENCE_COSTS.to_string()
    } else {
        let chosen = choose_evaluator(backend, 0, &cfg.gpu.adapters)?;
        common::say_fallback(chosen.fallback.as_ref());
        let mut ev = chosen.evaluator;
        let costs = ev.evaluate(&physics, &[cfg.gains.genome()], &instances)?;
        for (r, c) in runs.iter_mut().zip(costs) {
            r.costs = c;
        }
        ev.name()
    };
    let opi: Vec<f64> = runs.iter().map(|r| r.costs.opi).collect();
    let summary = summarise(&opi, REPORT_ALPHA);
    if json {
        let j = set_json(cfg, &runs, &summary, &from);
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", set_table(cfg, &runs, &summary));
        println!("costs (OPI, oscillation) from {from}; rotor limits from the CPU f64 runs");
    }
    Ok(())
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The JSON of a set: the aggregate and, under `scenarios`, one entry per instance.
pub fn set_json(
    cfg: &Config,
    runs: &[InstanceRun],
    summary: &Summary,
    costs_from: &str,
) -> serde_json::Value {
    let set = cfg.scenarios.as_ref().expect("a scenario set");
    let source = match &set.sample {
        Some(s) => serde_json::json!({ "kind": "sampled", "count": s.count, "seed": s.seed }),
        None => serde_json::json!({ "kind": "explicit", "count": set.instances.len() }),
    };
    let scenarios: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| {
            let i = &r.instance;
            let unsettled = unsettled_axes(&cfg.oscillation, &r.costs.oscillation);
            serde_json::json!({
                "index": r.index,
                "scenario": i.scenario.name(),
                "horizon": cfg.sim.horizon_for(i.scenario),
                "seed": i.seed,
                "step": i.step,
                "mass_factor": i.mass_factor,
                "inertia_factor": i.inertia_factor,
                "arm_factor": i.arm_factor,
                "wind_force": i.wind_force,
                "wind_force_magnitude": norm(&i.wind_force),
                "wind_torque": i.wind_torque,
                "gust": i.gust,
                "turbulence": i.turbulence,
                "noise": i.noise,
                "control_period": i.control_period,
                "initial_offset": i.initial_offset,
                "opi": r.costs.opi,
                "itae": per_axis(&r.costs.itae),
                "usqr": per_axis(&r.costs.usqr),
                "oscillation": per_axis(&r.costs.oscillation),
                "unsettled": unsettled,
                "diverged": r.costs.diverged,
                "steps": r.costs.steps,
                "rotor_saturation": r.saturation,
            })
        })
        .collect();
    serde_json::json!({
        "controller": cfg.gains.kind(),
        "dt": cfg.sim.dt,
        "set": source,
        "aggregate": summary,
        "diverged": runs.iter().filter(|r| r.costs.diverged).count(),
        "unsettled_instances": runs
            .iter()
            .filter(|r| !cfg.oscillation.unsettled(&r.costs.oscillation).is_empty())
            .count(),
        "oscillation": {
            "window_s": cfg.oscillation.window,
            "tolerance": per_axis(&cfg.oscillation.tolerance),
        },
        "rotors": { "enabled": cfg.rotors.enabled, "max_speed": cfg.rotors.max_speed },
        "costs_from": costs_from,
        "scenarios": scenarios,
    })
}

/// The compact text table of a set.
pub fn set_table(cfg: &Config, runs: &[InstanceRun], summary: &Summary) -> String {
    let set = cfg.scenarios.as_ref().expect("a scenario set");
    let what = match &set.sample {
        Some(s) => format!("{} sampled instances (seed {})", s.count, s.seed),
        None => format!("{} listed instances", set.instances.len()),
    };
    let mut s = format!(
        "{} over {what} (dt = {} s)\n",
        cfg.gains.kind().to_uppercase(),
        cfg.sim.dt
    );
    s += &format!(
        "{:>4} {:<7} {:>5} {:>17} {:>6} {:>6} {:>12} {:>6} {:<18} {}\n",
        "#",
        "case",
        "mass",
        "inertia x/y/z",
        "|F| N",
        "gust N",
        "OPI",
        "rotor%",
        "unsettled",
        "diverged"
    );
    for r in runs {
        let i = &r.instance;
        let unsettled = unsettled_axes(&cfg.oscillation, &r.costs.oscillation);
        s += &format!(
            "{:>4} {:<7} {:>5.3} {:>17} {:>6.3} {:>6} {:>12.5} {:>6} {:<18} {}\n",
            r.index,
            i.scenario.name(),
            i.mass_factor,
            format!(
                "{:.2}/{:.2}/{:.2}",
                i.inertia_factor[0], i.inertia_factor[1], i.inertia_factor[2]
            ),
            norm(&i.wind_force),
            i.gust.map_or("-".into(), |g| format!("{:.2}", g.amplitude)),
            r.costs.opi,
            r.saturation
                .map_or("-".into(), |x| format!("{:.1}", 100.0 * x.worst())),
            if unsettled.is_empty() {
                "-".into()
            } else {
                unsettled.join(",")
            },
            if r.costs.diverged { "yes" } else { "no" },
        );
    }
    s += &format!(
        "OPI mean {:.5}   worst {:.5}   CVaR_{} {:.5}   diverged {} of {}\n",
        summary.mean,
        summary.worst,
        summary.alpha,
        summary.cvar,
        runs.iter().filter(|r| r.costs.diverged).count(),
        runs.len()
    );
    s += &format!(
        "rotor% = largest share of samples any rotor's commanded speed sat at 0 or at {} rad/s; \
         unsettled = loops whose oscillation measure (RMS dU/dt over the last {} s) is above \
         oscillation.tolerance\n",
        cfg.rotors.max_speed, cfg.oscillation.window
    );
    s
}
