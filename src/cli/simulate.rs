//! `quadtune-gpu simulate`: one controller, one scenario, its figures beside the paper's.

use quadtune::instances::Instance;
use super::common::ConfigArgs;
use anyhow::Context;
use clap::Args;
use quadtune::analysis::{analyse, Analysis};
use quadtune::config::Config;
use quadtune::controller::Gains;
use quadtune::cost::AXES;
use quadtune::model::STATE_NAMES;
use quadtune::paper;
use quadtune::scenario::Scenario;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The configuration `simulate` uses when no --config is given.
pub const DEFAULT_CONFIG: &str = include_str!("../../configs/paper-nlpid.toml");

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Gains file (TOML with `controller = "nlpid" | "lpid"` and one table per loop), e.g. a
    /// tuning run's best-gains.toml. Replaces the config's [gains].
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Scenario to run (sim.scenario).
    #[arg(long, value_enum)]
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
    #[arg(long, value_enum, default_value_t = quadtune::evaluator::Backend::Reference)]
    pub backend: quadtune::evaluator::Backend,
}

/// Loads a gains file, naming the file and the field at fault.
pub fn load_gains(path: &Path) -> anyhow::Result<Gains> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read gains file {}", path.display()))?;
    let g: Gains =
        toml::from_str(&text).with_context(|| format!("invalid gains file {}", path.display()))?;
    g.validate()
        .map_err(|e| anyhow::anyhow!("invalid gains file {}: {e}", path.display()))?;
    Ok(g)
}

/// The resolved configuration of a `simulate`-like command.
pub fn resolve(
    config: &ConfigArgs,
    gains: Option<&Path>,
    scenario: Option<Scenario>,
) -> anyhow::Result<Config> {
    let mut cfg = config.resolve(DEFAULT_CONFIG)?;
    if let Some(p) = gains {
        cfg.gains = load_gains(p)?;
    }
    if let Some(s) = scenario {
        cfg.sim.scenario = s;
    }
    cfg.validate()?;
    Ok(cfg)
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let cfg = resolve(&args.config, args.gains.as_deref(), args.scenario)?;
    let mut a = analyse(
        &cfg.physics(),
        &cfg.gains,
        cfg.sim.scenario,
        quadtune::analysis::trace_stride(&cfg.physics(), cfg.sim.scenario),
    );
    if let Some(p) = &args.csv {
        write_csv(p, &a).with_context(|| format!("cannot write {}", p.display()))?;
    }
    let evaluator = backend_costs(&mut a, &cfg, args.backend)?;
    if args.json {
        let mut j = to_json(&a, &cfg);
        j["costs_from"] = serde_json::json!(evaluator);
        j["trace_metrics_from"] = serde_json::json!("cpu f64 trace");
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", table(&a, &cfg));
        println!(
            "costs (ITAE, USQR, OPI) from {evaluator}; rise, settling, overshoot and peaks \
             from the CPU f64 trace"
        );
    }
    Ok(())
}

/// Replaces the analysis' costs with the chosen evaluator's; returns the evaluator's name.
/// (The reference runs the same f64 code as the trace, so `reference` keeps them as they are.)
fn backend_costs(
    a: &mut Analysis,
    cfg: &Config,
    backend: quadtune::evaluator::Backend,
) -> anyhow::Result<String> {
    use quadtune::evaluator::{make_evaluator, Backend};
    if backend == Backend::Reference {
        return Ok("reference (cpu f64)".into());
    }
    let physics = cfg.physics();
    let mut ev = make_evaluator(backend, 0)?;
    let c = ev.evaluate(&physics, &[cfg.gains.genome()], &Instance::nominal_set(&[a.scenario]))?[0];
    let axis_opi = physics.cost.axis_opi(&c.itae, &c.usqr);
    for (i, ax) in a.axes.iter_mut().enumerate() {
        ax.itae = c.itae[i];
        ax.usqr = c.usqr[i];
        ax.opi = axis_opi[i];
    }
    a.costs = c;
    Ok(ev.name())
}

/// The JSON summary of a run.
pub fn to_json(a: &Analysis, cfg: &Config) -> serde_json::Value {
    let mut axes = serde_json::Map::new();
    for (name, ax) in AXES.iter().zip(a.axes.iter()) {
        axes.insert(
            name.to_string(),
            serde_json::to_value(ax).expect("axis serialises"),
        );
    }
    serde_json::json!({
        "controller": a.controller,
        "scenario": a.scenario.name(),
        "dt": cfg.sim.dt,
        "horizon": cfg.sim.horizon_for(a.scenario),
        "opi": a.costs.opi,
        "diverged": a.costs.diverged,
        "steps": a.costs.steps,
        "axes": axes,
    })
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
