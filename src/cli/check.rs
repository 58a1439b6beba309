//! `quadtune-gpu check`: Theorem 1 (Routh-Hurwitz over the gain sectors) for any gains, and
//! with `--margins` the gain and delay margins by simulation
//! ([`quadtune::analysis::margins`]).
//!
//! Exit status: 0 when every loop of every controller checked passes (and, with bounds, every
//! margin meets them), 1 when some loop fails or a margin is below its bound (the verdict is
//! still printed in full), 2 on an error (unreadable gains or config, a bad option). With
//! `--requirements`, the configuration's `[requirements]` instead: 1 when one fails.

use super::common::ConfigArgs;
use super::simulate::resolve;
use clap::Args;
use quadtune::analysis::hurwitz::{check, HurwitzReport};
use quadtune::analysis::linear::{self, ClassicalMargins};
use quadtune::analysis::margins::{
    margin_text, simulated_margins, MarginBounds, MarginOptions, MarginTable,
};
use quadtune::config::load_gains;
use quadtune::evaluator::{make_evaluator_with, Backend};
use quadtune::model::controller::Gains;
use quadtune::model::paper;
use quadtune::report::classical::classical_text;
use quadtune::report::markdown::g;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The configuration (its [vehicle] gives m, Ix, Iy, Iz); --set etc. apply.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Gains file to check (TOML, as for `simulate --gains`); without it the paper's LPID and
    /// NLPID gains are checked.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Print one JSON object (an array of per-controller reports) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also give each loop's classical margins, linearised about hover (LPID gains; NLPID
    /// gains: not defined). Informational: the exit status stays Theorem 1's.
    #[arg(long)]
    pub classical_margins: bool,
    /// Check the configuration's [requirements] instead of Theorem 1: simulate the gains
    /// (--gains, else the configuration's [gains]) with the f64 reference on the scored
    /// scenarios and print each requirement's value, bound and verdict.
    #[arg(long)]
    pub requirements: bool,
    /// Also find each loop's gain and delay margins by simulation (the configuration's step
    /// case, sim.dt and sim.horizon).
    #[arg(long)]
    pub margins: bool,
    /// With --margins: exit 1 when a gain margin, up or down, is below this many dB (default:
    /// `[requirements] margins.gain_db`).
    #[arg(long, allow_negative_numbers = true, requires = "margins")]
    pub min_gain_db: Option<f64>,
    /// With --margins: exit 1 when a delay margin is below this many ms (default:
    /// `[requirements] margins.delay_ms`).
    #[arg(long, allow_negative_numbers = true, requires = "margins")]
    pub min_delay_ms: Option<f64>,
    /// With --margins: the multipliers searched, LOW,HIGH (LOW < 1 < HIGH).
    #[arg(
        long,
        value_name = "LOW,HIGH",
        value_parser = pair,
        allow_negative_numbers = true,
        requires = "margins"
    )]
    pub gain_range: Option<[f64; 2]>,
    /// With --margins: the longest delay searched, ms.
    #[arg(long, allow_negative_numbers = true, requires = "margins")]
    pub max_delay_ms: Option<f64>,
    /// With --margins: the backend that flies the candidates (cpu: the f32 lanes; reference:
    /// f64; gpu: the WGSL kernel on the `[gpu] adapters` choice).
    #[arg(
        long,
        value_parser = ["cpu", "reference", "gpu"],
        default_value = "cpu",
        requires = "margins"
    )]
    pub backend: String,
}

/// `check --requirements`: exit 1 when a requirement fails, naming it.
fn requirements(args: &CheckArgs, cfg: &quadtune::config::Config) -> anyhow::Result<()> {
    let req = &cfg.requirements;
    anyhow::ensure!(
        req.any(),
        "check --requirements: [requirements] has no bound (e.g. --set \
         requirements.x.overshoot_pct=5)"
    );
    let (label, gains) = match &args.gains {
        Some(p) => (p.display().to_string(), load_gains(p)?),
        None => ("the configuration's [gains]".to_string(), cfg.gains),
    };
    let verdict = quadtune::tuning::judge(cfg, &gains);
    let mut out = std::io::stdout().lock();
    if args.json {
        let mut v = req.report_json(&verdict);
        v["label"] = label.into();
        v["unmet"] = verdict.unmet().into();
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        write!(out, "{}", req.text_table(&label, &verdict))?;
    }
    out.flush()?;
    if !verdict.feasible {
        eprintln!("requirements not met: {}", verdict.unmet().join(", "));
        std::process::exit(1);
    }
    Ok(())
}

/// `LOW,HIGH` as two numbers.
fn pair(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<&str> = s.split(',').collect();
    let num = |t: &str| t.trim().parse::<f64>().map_err(|e| format!("{t:?}: {e}"));
    match v.as_slice() {
        [a, b] => Ok([num(a)?, num(b)?]),
        _ => Err(format!("{s:?}: expected LOW,HIGH (two numbers)")),
    }
}

/// The margin search, and the bounds of the flags over `[requirements] margins`.
fn margin_settings(
    args: &CheckArgs,
    cfg: &quadtune::config::Config,
) -> (MarginOptions, MarginBounds) {
    let mut o = MarginOptions::default();
    if let Some(r) = args.gain_range {
        o.gain_range = r;
    }
    if let Some(d) = args.max_delay_ms {
        o.max_delay_ms = d;
    }
    let from_config = cfg.requirements.margins.unwrap_or_default();
    let b = MarginBounds {
        gain_db: args.min_gain_db.or(from_config.gain_db),
        delay_ms: args.min_delay_ms.or(from_config.delay_ms),
    };
    (o, b)
}

/// The human-readable verdict of one controller.
pub fn table(label: &str, r: &HurwitzReport) -> String {
    let mut s = format!(
        "{label}: {}\n",
        if r.passes() {
            "PASS (Hurwitz over the whole sector in every loop)".to_string()
        } else {
            format!("FAIL in {}", r.failing_loops().join(", "))
        }
    );
    s += &format!(
        "{:<6} {:>10} {:>23} {:>23} {:>23} {:>11} {:>11} {:>11} {:>11} {:>9}  verdict\n",
        "loop",
        "h",
        "k1 sector",
        "k2 sector",
        "k3 sector",
        "min D1",
        "min D2",
        "min D3",
        "ratio",
        "|a-1|max"
    );
    for l in &r.loops {
        let sector = |k: [f64; 2]| format!("[{}, {}]", g(k[0]), g(k[1]));
        s += &format!(
            "{:<6} {:>10} {:>23} {:>23} {:>23} {:>11} {:>11} {:>11} {:>11} {:>9}  {}\n",
            l.name,
            g(l.h),
            sector(l.k1),
            sector(l.k2),
            sector(l.k3),
            g(l.delta1),
            g(l.delta2),
            g(l.delta3),
            g(l.ratio),
            g(l.alpha_max_dev),
            if l.passes {
                "pass".to_string()
            } else {
                format!("FAIL ({})", l.failing())
            }
        );
    }
    s += "ratio = h k11 k21 / (k31 + k32/2): the worst corner is Hurwitz iff ratio > 1 (with k21, k31 > 0).\n";
    s
}

pub fn run(args: CheckArgs) -> anyhow::Result<()> {
    let cfg = resolve(&args.config, None, None)?;
    if args.requirements {
        return requirements(&args, &cfg);
    }
    let sets: Vec<(String, Gains)> = match &args.gains {
        Some(p) => vec![(p.display().to_string(), load_gains(p)?)],
        None => vec![
            ("LPID (paper, Table 4)".into(), paper::lpid_gains()),
            ("NLPID (paper, Table 5)".into(), paper::nlpid_gains()),
        ],
    };
    let classical: Vec<Option<ClassicalMargins>> = sets
        .iter()
        .map(|(_, gs)| {
            args.classical_margins
                .then(|| linear::classical_margins(&cfg.physics(), gs))
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let margins: Vec<Option<MarginTable>> = if args.margins {
        let (options, bounds) = margin_settings(&args, &cfg);
        for (flag, v) in [
            ("--min-gain-db", bounds.gain_db),
            ("--min-delay-ms", bounds.delay_ms),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                anyhow::bail!("{flag} = {v} is outside the allowed range (0, inf), finite");
            }
        }
        let backend = match args.backend.as_str() {
            "reference" => Backend::Reference,
            "gpu" => Backend::Gpu,
            _ => Backend::Cpu,
        };
        let mut ev = make_evaluator_with(backend, 0, &cfg.gpu.adapters)?;
        let physics = cfg.physics();
        sets.iter()
            .map(|(_, gs)| simulated_margins(&physics, gs, ev.as_mut(), &options).map(Some))
            .collect::<Result<_, _>>()?
    } else {
        vec![None; sets.len()]
    };
    let (_, bounds) = margin_settings(&args, &cfg);
    let below: Vec<Vec<String>> = margins
        .iter()
        .map(|m| m.as_ref().map_or_else(Vec::new, |t| bounds.check(t)))
        .collect();
    let reports: Vec<(String, HurwitzReport)> = sets
        .into_iter()
        .map(|(l, gs)| (l, check(&gs, &cfg.vehicle)))
        .collect();
    let all_pass = reports.iter().all(|(_, r)| r.passes()) && below.iter().all(Vec::is_empty);
    let mut out = std::io::stdout().lock();
    if args.json {
        let v: Vec<serde_json::Value> = reports
            .iter()
            .zip(classical.iter().zip(margins.iter().zip(&below)))
            .map(|((l, r), (cm, (m, b)))| {
                let mut v = serde_json::json!({
                    "label": l,
                    "passes": r.passes(),
                    "min_ratio": r.min_ratio(),
                    "report": r,
                });
                if let Some(cm) = cm {
                    v["classical_margins"] = serde_json::json!(cm);
                }
                if let Some(t) = m {
                    v["margins"] = serde_json::to_value(t).expect("plain data");
                    v["margins_below_bounds"] = serde_json::json!(b);
                }
                v
            })
            .collect();
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        for (i, (l, r)) in reports.iter().enumerate() {
            if i > 0 {
                writeln!(out)?;
            }
            write!(out, "{}", table(l, r))?;
            if let Some(cm) = &classical[i] {
                write!(out, "{}", classical_text(cm))?;
            }
            if let Some(t) = &margins[i] {
                writeln!(out, "\n{l}: margins by simulation")?;
                write!(out, "{}", margin_text(t))?;
                for b in &below[i] {
                    writeln!(out, "below bound: {b}")?;
                }
            }
        }
    }
    out.flush()?;
    if !all_pass {
        std::process::exit(1);
    }
    Ok(())
}
