//! `quadtune-gpu report`: the step test and the three trajectory cases for one or more
//! controllers, written as figures (PNG + SVG), `report.md`, `report.json` and `report.html`
//! (the same data as report.json, with the thinned traces: [`quadtune::report::html`]).
//!
//! The numbers of each run are [`quadtune::report::summary::summary_json`] of
//! [`quadtune::analysis::analyse`] with every step recorded: exactly what `simulate --json
//! --backend reference` prints for the same gains, configuration and scenario (the report
//! always uses the CPU f64 reference, so its costs and its trace-based figures come from the
//! same run).

use super::common::ConfigArgs;
use super::simulate::resolve;
use anyhow::Context;
use clap::Args;
use quadtune::analysis::analyse;
use quadtune::analysis::margins::{simulated_margins, MarginOptions, MarginTable};
use quadtune::analysis::{hurwitz, linear};
use quadtune::config::load_gains;
use quadtune::config::Config;
use quadtune::instances::stats::{summarise, REPORT_ALPHA};
use quadtune::instances::Instance;
use quadtune::model::controller::Gains;
use quadtune::model::paper;
use quadtune::model::scenario::{Scenario, ALL_SCENARIOS};
use quadtune::report::health::{health_section, set_section, HealthRow, SetRow};
use quadtune::report::history::History;
use quadtune::report::html::{self, FrontMember};
use quadtune::report::markdown::{markdown, MarkdownInput};
use quadtune::report::robust::{bands, run_set};
use quadtune::report::summary;
use quadtune::report::{
    plot, CaseRun, ControllerReport, FigureRef, PLOT_SAMPLE_S, STEADY_WINDOW_S,
};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Gains file to report (TOML, as for `simulate --gains`), shown beside the paper's NLPID;
    /// repeat it to compare several controllers side by side. Without --gains and --run: the
    /// paper's LPID and NLPID gains side by side.
    #[arg(long, conflicts_with = "run")]
    pub gains: Vec<PathBuf>,
    /// A tuning run directory: reports its best-gains.toml (beside the paper's NLPID), draws
    /// the convergence curve from its history.csv and, for NSGA-II, its front from pareto.csv.
    /// Its config.toml, when present and no --config is given, is the configuration used.
    /// Repeat it to compare runs (the first run's configuration is used).
    #[arg(long)]
    pub run: Vec<PathBuf>,
    /// With --gains or --run: leave out the paper's NLPID baseline.
    #[arg(long)]
    pub no_baseline: bool,
    /// Output directory (created if missing; existing report files are overwritten).
    #[arg(long)]
    pub out: PathBuf,
}

fn paper_controllers() -> Vec<ControllerSpec> {
    vec![
        ControllerSpec {
            label: "LPID (paper)".into(),
            key: "paper-lpid".into(),
            paper_kind: Some("lpid".into()),
            gains: paper::lpid_gains(),
        },
        ControllerSpec {
            label: "NLPID (paper)".into(),
            key: "paper-nlpid".into(),
            paper_kind: Some("nlpid".into()),
            gains: paper::nlpid_gains(),
        },
    ]
}

struct ControllerSpec {
    label: String,
    key: String,
    paper_kind: Option<String>,
    gains: Gains,
}

fn file_label(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// What the page shows of one tuning run besides its best gains.
struct RunExtras {
    label: String,
    history: Option<History>,
    /// summary.json, when it reads.
    summary: Option<serde_json::Value>,
    front: Vec<FrontMember>,
}

/// The NSGA-II front of a run directory (pareto.csv and pareto/member-NNN.toml); empty when
/// the run has none.
fn load_front(dir: &Path, notes: &mut Vec<String>) -> Vec<FrontMember> {
    let p = dir.join("pareto.csv");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| cells.get(i).and_then(|c| c.parse::<f64>().ok());
        let (Some(member), Some(j1), Some(j2), Some(opi)) = (
            cells.first().and_then(|c| c.parse::<usize>().ok()),
            num(1),
            num(2),
            num(3),
        ) else {
            notes.push(format!(
                "{} line {}: not a front member",
                p.display(),
                k + 1
            ));
            continue;
        };
        let gp = dir.join("pareto").join(format!("member-{member:03}.toml"));
        let gains = match load_gains(&gp) {
            Ok(g) => Some(g),
            Err(e) => {
                notes.push(format!("{}: {e:#}", gp.display()));
                None
            }
        };
        out.push(FrontMember {
            member,
            j1,
            j2,
            opi,
            gains,
        });
    }
    out
}

/// Labels that tell the paths apart: file names, or with their folder where two file names
/// are the same (`run-a/best-gains.toml`), or the whole paths where that is not enough.
fn labels(paths: &[PathBuf]) -> Vec<String> {
    let with_parent = |p: &PathBuf| -> String {
        match p.parent().and_then(|d| d.file_name()) {
            Some(d) => format!("{}/{}", d.to_string_lossy(), file_label(p)),
            None => p.display().to_string(),
        }
    };
    let unique = |v: &[String]| v.iter().all(|n| v.iter().filter(|m| *m == n).count() == 1);
    let names: Vec<String> = paths.iter().map(|p| file_label(p)).collect();
    if unique(&names) {
        return names;
    }
    let names: Vec<String> = paths.iter().map(with_parent).collect();
    if unique(&names) {
        return names;
    }
    paths.iter().map(|p| p.display().to_string()).collect()
}

/// A key per controller: `base` alone, or `base-1`, `base-2`, ... for several.
fn key(base: &str, i: usize, n: usize) -> String {
    if n == 1 {
        base.into()
    } else {
        format!("{base}-{}", i + 1)
    }
}

pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    use quadtune::config::vehicles::{scaled_gains, similarity_factors};
    let mut notes: Vec<String> = Vec::new();
    let mut extras: Vec<RunExtras> = Vec::new();
    let mut config_args = args.config.clone();
    let (mut specs, source) = if !args.run.is_empty() {
        let mut specs = Vec::new();
        let names = labels(&args.run);
        for (i, dir) in args.run.iter().enumerate() {
            let gp = dir.join("best-gains.toml");
            let gains = load_gains(&gp)
                .with_context(|| format!("--run {}: the run's best gains", dir.display()))?;
            let hp = dir.join("history.csv");
            let mut history = None;
            match History::load(&hp) {
                Ok(h) => {
                    if h.skipped > 0 {
                        notes.push(format!(
                            "{}: {} unreadable lines skipped",
                            hp.display(),
                            h.skipped
                        ));
                    }
                    if !h.has_curve() {
                        notes.push(format!(
                            "{}: no best/mean OPI values, so no convergence curve",
                            hp.display()
                        ));
                    }
                    history = Some(h);
                }
                Err(e) => notes.push(format!(
                    "no convergence curve: cannot read {}: {e}",
                    hp.display()
                )),
            }
            let cp = dir.join("config.toml");
            if i == 0 && config_args.config.is_none() && cp.exists() {
                match Config::load(&cp) {
                    Ok(_) => config_args.config = Some(cp.clone()),
                    Err(e) => notes.push(format!(
                        "the run's {} does not load ({e}); the default configuration is used",
                        cp.display()
                    )),
                }
            }
            let summary = std::fs::read_to_string(dir.join("summary.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
            let label = format!("tuned {} ({})", gains.kind().to_uppercase(), names[i]);
            extras.push(RunExtras {
                label: label.clone(),
                history,
                summary,
                front: load_front(dir, &mut notes),
            });
            specs.push(ControllerSpec {
                label,
                key: key("tuned", i, args.run.len()),
                paper_kind: None,
                gains,
            });
        }
        let dirs: Vec<String> = args
            .run
            .iter()
            .map(|d| format!("`{}`", d.display()))
            .collect();
        let what = if dirs.len() == 1 {
            "the tuning run"
        } else {
            "the tuning runs"
        };
        (
            specs,
            format!("{what} {} (best-gains.toml)", dirs.join(", ")),
        )
    } else if !args.gains.is_empty() {
        let mut specs = Vec::new();
        let names = labels(&args.gains);
        for (i, p) in args.gains.iter().enumerate() {
            let gains = load_gains(p)?;
            specs.push(ControllerSpec {
                label: format!("{} ({})", gains.kind().to_uppercase(), names[i]),
                key: key("gains", i, args.gains.len()),
                paper_kind: None,
                gains,
            });
        }
        let files: Vec<String> = args
            .gains
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect();
        let what = if files.len() == 1 {
            "the file"
        } else {
            "the files"
        };
        (specs, format!("{what} {}", files.join(", ")))
    } else {
        (
            paper_controllers(),
            "the paper's LPID (Table 4) and NLPID (Table 5)".into(),
        )
    };
    // The first run's history is the one report.md and the PNG figures draw.
    let history: Option<History> = extras.first().and_then(|e| e.history.clone());
    if extras.len() > 1 {
        notes.push(
            "report.md and convergence.png show the first run's convergence; report.html shows every run's"
                .into(),
        );
    }
    let from_run = !args.run.is_empty();
    let mut cfg = resolve(&config_args, None, None)?;
    if (from_run || !args.gains.is_empty()) && !args.no_baseline {
        // On another vehicle, the paper's gains scaled to it (what its preset holds).
        let f = similarity_factors(&cfg.vehicle);
        let mut baseline = paper_controllers().remove(1);
        if f != [1.0; 6] {
            baseline.label = "NLPID (paper, scaled to the vehicle)".into();
            baseline.paper_kind = None;
            baseline.gains = scaled_gains(&baseline.gains, f);
        }
        specs.push(baseline);
    }
    // The requirements are judged on the case they were tuned against: the run's own.
    let judged = cfg.clone();
    if from_run && args.config.config.is_none() {
        // The run's config.toml carries the tuner's short case (e.g. 15 s at dt = 2 ms); the
        // report runs the paper's cases: each scenario's own t_f at dt = 1 ms, unless
        // --horizon / --dt say otherwise.
        if args.config.horizon.is_none() {
            cfg.sim.horizon = None;
        }
        if args.config.dt.is_none() {
            cfg.sim.dt = quadtune::sim::physics::SimSettings::default().dt;
        }
        cfg.validate()?;
    }
    let physics = cfg.physics();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let mut ctrls = Vec::new();
    let mut ctrl_json = Vec::new();
    let mut health: Vec<HealthRow> = Vec::new();
    let mut margin_tables: Vec<(String, MarginTable)> = Vec::new();
    let margin_options = MarginOptions::default();
    let mut lanes = quadtune::make_evaluator(quadtune::Backend::Cpu, 0)?;
    let mut classical_rows = Vec::new();
    let mut classical_figures = Vec::new();
    for s in specs {
        let hz = hurwitz::check(&s.gains, &cfg.vehicle);
        let margins = simulated_margins(&physics, &s.gains, lanes.as_mut(), &margin_options)?;
        let op =
            linear::OperatingPoint::of_instance(&Instance::nominal(Scenario::Step), cfg.sim.dt);
        let classical = linear::classical_margins_at(&physics, &s.gains, &op)
            .with_context(|| format!("the classical margins of {}", s.label))?;
        if classical.defined {
            let model = linear::LinearModel::new(&physics, &s.gains, &op)?;
            classical_figures.extend(plot::write_loop_figures(
                &s.label, &s.key, &model, &args.out,
            )?);
        }
        let mut cases = serde_json::Map::new();
        let mut runs = Vec::new();
        for sc in ALL_SCENARIOS {
            let a = analyse(
                &physics,
                &s.gains,
                sc,
                quadtune::analysis::trace_stride(&physics, sc),
            );
            // The loop-health figures, as simulate prints them (rotor limits: one more f64
            // run, to see the commanded actuation).
            let saturation = summary::rotor_saturation(&physics, &s.gains, sc);
            // Provenance, as `simulate --json --backend reference` states it.
            let sim =
                summary::summary_json(&a, &physics, summary::REFERENCE_COSTS, saturation.as_ref());
            health.push(HealthRow {
                label: s.label.clone(),
                scenario: sc.name().into(),
                oscillation: a.costs.oscillation,
                saturation,
            });
            let run = CaseRun::from_full(a, &physics);
            cases.insert(
                sc.name().into(),
                json!({ "simulate": sim, "steady_state": run.steady }),
            );
            runs.push(run);
        }
        ctrl_json.push(json!({
            "label": s.label,
            "key": s.key,
            "paper_kind": s.paper_kind,
            "gains": s.gains,
            "hurwitz_passes": hz.passes(),
            "hurwitz_min_ratio": hz.min_ratio(),
            "hurwitz": hz,
            "classical_margins": classical,
            "cases": cases,
            "paper": s.paper_kind.as_deref().map(paper_json),
            "margins": margins,
        }));
        classical_rows.push((s.label.clone(), classical));
        margin_tables.push((s.label.clone(), margins));
        ctrls.push(ControllerReport {
            label: s.label,
            key: s.key,
            paper_kind: s.paper_kind,
            gains: s.gains,
            hurwitz: hz,
            runs,
        });
    }

    // The specification, judged per controller on the tuning case; the first controller's
    // verdict is the report's.
    let req = &judged.requirements;
    let verdicts: Vec<quadtune::config::requirements::Verdict> = if req.any() {
        ctrls
            .iter()
            .map(|c| quadtune::tuning::judge(&judged, &c.gains))
            .collect()
    } else {
        Vec::new()
    };
    let case = judged_case(&judged);
    for (j, v) in ctrl_json.iter_mut().zip(&verdicts) {
        j["requirements"] = req.report_json(v);
        j["requirements"]["case"] = case.clone();
    }
    let envelopes = envelopes(&cfg);
    let mut figures = plot::write_all(&ctrls, &physics, history.as_ref(), &envelopes, &args.out)?;
    let (set_rows, set_what, set_pages) = scenario_set(&cfg, &ctrls, &args.out, &mut figures)?;
    let command = std::env::args()
        .enumerate()
        .map(|(i, a)| if i == 0 { "quadtune-gpu".into() } else { a })
        .collect::<Vec<_>>()
        .join(" ");
    let md = markdown(&MarkdownInput {
        controllers: &ctrls,
        physics: &physics,
        figures: &figures,
        history: history.as_ref(),
        source: source.clone(),
        command: command.clone(),
        notes: &notes,
    });
    // The loop-health and set sections go before the closing footer.
    let mut extra = health_section(&health, &physics);
    extra += &quadtune::report::classical::classical_section(&classical_rows, &classical_figures);
    figures.extend(classical_figures);
    extra += &margin_section(&margin_tables);
    if !set_rows.is_empty() {
        extra += &set_section(&set_rows, &set_what, &figures, &physics);
    }
    if !verdicts.is_empty() {
        extra += &requirements_section(&judged, &ctrls, &verdicts);
    }
    let md = match md.rfind("\n---\n") {
        Some(i) => format!("{}\n{extra}{}", &md[..i], &md[i..]),
        None => md + &extra,
    };
    let md_path = args.out.join("report.md");
    std::fs::write(&md_path, md).with_context(|| format!("cannot write {}", md_path.display()))?;

    let report = json!({
        "command": command,
        "source": source,
        "config": {
            "dt": cfg.sim.dt,
            "reading": cfg.reading,
            "vehicle": cfg.vehicle,
            "horizon_s": ALL_SCENARIOS.iter().map(|s| (s.name().to_string(), json!(cfg.sim.horizon_for(*s)))).collect::<serde_json::Map<_, _>>(),
        },
        "steady_state_window": {
            "length_s": STEADY_WINDOW_S,
            "definition": "[max(0, T - 20 s), T], both ends included: the last full period of the circle/helix reference; e = reference - output at every integration step in it; RMS, peak |e| and mean e in % of 1 m (1 rad for psi); axes x, y, z (altitude h = -z), psi",
        },
        "controllers": ctrl_json,
        "figures": figures.iter().map(|f| json!({
            "stem": f.stem,
            "caption": f.caption,
            "width": f.size[0],
            "height": f.size[1],
            "png": format!("{}.png", f.stem),
            "svg": format!("{}.svg", f.stem),
        })).collect::<Vec<_>>(),
        "history": history.as_ref().map(|h| json!({
            "generations": h.rows.len(),
            "final_best": h.final_best(),
            "skipped_lines": h.skipped,
            "missing_columns": h.missing_columns,
        })),
        "notes": notes,
        "loop_health": health.iter().map(|h| json!({
            "controller": h.label,
            "scenario": h.scenario,
            "oscillation": h.oscillation,
            "unsettled": cfg.oscillation.unsettled(&h.oscillation).into_iter().map(|l| quadtune::sim::cost::AXES[l]).collect::<Vec<_>>(),
            "rotor_saturation": h.saturation,
        })).collect::<Vec<_>>(),
        "oscillation": cfg.oscillation,
        "rotors": cfg.rotors,
        "scenario_set": (!set_rows.is_empty()).then(|| json!({
            "set": set_what,
            "controllers": set_rows.iter().map(|r| json!({
                "controller": r.label,
                "aggregate": r.summary,
                "instances": r.instances,
                "diverged": r.diverged,
                "unsettled": r.unsettled,
                "max_oscillation": r.max_oscillation,
                "worst_rotor_saturation": r.worst_saturation,
                "figures": r.figures,
            })).collect::<Vec<_>>(),
        })),
    });
    let mut report = report;
    if let Some(v) = verdicts.first() {
        report["requirements"] = req.report_json(v);
        report["requirements"]["case"] = case.clone();
    }
    let json_path = args.out.join("report.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("cannot write {}", json_path.display()))?;

    let page = json!({
        "report": report,
        "about": about(&cfg, &extras),
        "gains_toml": ctrls.iter().map(|c| toml::to_string(&c.gains).map_err(anyhow::Error::from)).collect::<anyhow::Result<Vec<_>>>()?,
        "colors": ctrls.iter().enumerate().map(|(i, c)| html::color(c, i)).collect::<Vec<_>>(),
        "rotor_max_speed": cfg.rotors.max_speed,
        "traces": html::traces_json(&ctrls, &physics),
        "convergence": extras.iter().filter_map(|e| e.history.as_ref().filter(|h| h.has_curve()).map(|h| json!({
            "run": e.label,
            "generation": h.rows.iter().map(|r| r.generation).collect::<Vec<_>>(),
            "best": h.rows.iter().map(|r| r.best).collect::<Vec<_>>(),
            "mean": h.rows.iter().map(|r| r.mean).collect::<Vec<_>>(),
        }))).collect::<Vec<_>>(),
        "fronts": extras.iter().filter(|e| !e.front.is_empty()).map(|e| html::front_json(&physics, &e.label, &e.front)).collect::<Vec<_>>(),
        "sets": set_pages,
    });
    let html_path = args.out.join("report.html");
    std::fs::write(&html_path, html::render("quadtune-gpu report", &page))
        .with_context(|| format!("cannot write {}", html_path.display()))?;
    for n in &notes {
        eprintln!("note: {n}");
    }
    println!(
        "wrote {} figures (PNG + SVG), report.md, report.json and report.html to {}",
        figures.len(),
        args.out.display()
    );
    Ok(())
}

/// The step figures' requirement envelopes (x, y, z, psi; none for phi and theta).
fn envelopes(cfg: &Config) -> [Option<plot::StepEnvelope>; 6] {
    let req = &cfg.requirements;
    let axes = [req.x, req.y, req.z, None, None, req.psi];
    axes.map(|a| {
        a.and_then(|b| {
            let env = plot::StepEnvelope {
                overshoot: b.overshoot_pct.map(|v| v / 100.0),
                undershoot: b.undershoot_pct.map(|v| v / 100.0),
                settling_s: b.settling_s,
                rise_s: b.rise_s,
                rise_high: req.rise_levels[1],
                band: req.settling_band,
            };
            (env.overshoot.is_some()
                || env.undershoot.is_some()
                || env.settling_s.is_some()
                || env.rise_s.is_some())
            .then_some(env)
        })
    })
}

/// The scenarios the requirements are judged on, each once, and the instance count.
fn judged_scenarios(cfg: &Config) -> (Vec<Scenario>, usize) {
    let instances = cfg.instances();
    let mut scenarios: Vec<Scenario> = Vec::new();
    for i in &instances {
        if !scenarios.contains(&i.scenario) {
            scenarios.push(i.scenario);
        }
    }
    (scenarios, instances.len())
}

/// The case the requirements are judged on (the tuning case: the run's horizon, dt and
/// scenarios or set), as report.json's `requirements.case`.
fn judged_case(cfg: &Config) -> serde_json::Value {
    let (scenarios, instances) = judged_scenarios(cfg);
    json!({
        "scenarios": scenarios.iter().map(|s| s.name()).collect::<Vec<_>>(),
        "instances": instances,
        "horizon_s": scenarios
            .iter()
            .map(|s| (s.name().to_string(), json!(cfg.sim.horizon_for(*s))))
            .collect::<serde_json::Map<_, _>>(),
        "dt_s": cfg.sim.dt,
    })
}

/// The judged case in words: "the step, T = 15 s, dt = 0.002 s".
fn judged_case_text(cfg: &Config) -> String {
    let (scenarios, instances) = judged_scenarios(cfg);
    let per: Vec<String> = scenarios
        .iter()
        .map(|s| format!("{}, T = {} s", s.name(), cfg.sim.horizon_for(*s)))
        .collect();
    let what = if cfg.scenarios.is_some() {
        format!("the scenario set's {instances} instances: ")
    } else {
        "the ".to_string()
    };
    format!("{what}{}, dt = {} s", per.join("; "), cfg.sim.dt)
}

/// The report.md section of the requirements: one table per controller.
fn requirements_section(
    cfg: &Config,
    ctrls: &[ControllerReport],
    verdicts: &[quadtune::config::requirements::Verdict],
) -> String {
    let mut s = format!(
        "## Requirements\n\nThe `[requirements]` of the configuration, judged on the tuning case \
         ({}; the f64 reference; on a scenario set, per instance), which may be shorter than \
         the report's cases. The step figures shade the region outside the bounds.\n\n",
        judged_case_text(cfg)
    );
    for (c, v) in ctrls.iter().zip(verdicts) {
        s += &format!("### {}\n\n", c.label);
        s += &cfg.requirements.markdown_table(v);
        s += "\n";
    }
    s
}

/// The report's margins section: one table per controller.
fn margin_section(tables: &[(String, MarginTable)]) -> String {
    let mut s = String::from("\n## Stability margins by simulation\n\n");
    let Some((_, first)) = tables.first() else {
        return String::new();
    };
    s += &format!(
        "Per loop, the largest and smallest multiplier on the loop's control output, and the \
         longest extra delay on it (whole controller periods of {} ms), for which the step \
         case still settles ({} runs per controller; `quadtune-gpu check --margins` prints \
         the same). \u{2265} and \u{2264}: the end of the searched range. Criterion: {}.\n",
        first.control_period_ms, first.simulations, first.criterion
    );
    for (label, t) in tables {
        s += &format!("\n**{label}**");
        if !t.nominal_settles {
            s += ": the nominal loop does not settle, so it has no margins.\n";
            continue;
        }
        s += "\n\n| loop | gain up | dB | gain down | dB | delay margin, ms |\n";
        s += "|---|---:|---:|---:|---:|---:|\n";
        let mark = |limit: bool, up: bool| match (limit, up) {
            (false, _) => "",
            (true, true) => "\u{2265} ",
            (true, false) => "\u{2264} ",
        };
        for m in &t.loops {
            s += &format!(
                "| {} | {}{:.3} | {}{:.2} | {}{:.3} | {}{:.2} | {}{:.1} |\n",
                m.name,
                mark(m.gain_up_at_limit, true),
                m.gain_up,
                mark(m.gain_up_at_limit, true),
                m.gain_up_db,
                mark(m.gain_down_at_limit, false),
                m.gain_down,
                mark(m.gain_down_at_limit, false),
                m.gain_down_db,
                mark(m.delay_at_limit, true),
                m.delay_ms,
            );
        }
    }
    s
}

fn paper_json(kind: &str) -> serde_json::Value {
    let Some(p) = paper::published(kind) else {
        return serde_json::Value::Null;
    };
    let axes = |v: [f64; 4]| json!({ "x": v[0], "y": v[1], "z": v[2], "psi": v[3] });
    json!({
        "table11": { "itae": axes(p.itae), "usqr": axes(p.usqr), "opi": p.opi },
        "table6": { "rise_s": axes(p.rise_s), "settle_s": axes(p.settle_s), "overshoot_pct": axes(p.overshoot_pct) },
        "table7": { "phi": [p.phi_peaks.0, p.phi_peaks.1], "theta": [p.theta_peaks.0, p.theta_peaks.1] },
        "circle_steady_state_pct": paper::circle_steady_state_pct(kind).map(|v| json!({ "x": v[0], "y": v[1], "z": v[2] })),
    })
}

/// With a `[scenarios]` set: every controller over every instance (f64 reference), the band
/// figures (one per controller and scenario of the set) and the rows of the report's set
/// section; nothing without a set.
fn scenario_set(
    cfg: &Config,
    ctrls: &[ControllerReport],
    out: &Path,
    figures: &mut Vec<FigureRef>,
) -> anyhow::Result<(Vec<SetRow>, String, Vec<serde_json::Value>)> {
    let Some(set) = &cfg.scenarios else {
        return Ok((Vec::new(), String::new(), Vec::new()));
    };
    let what = match &set.sample {
        Some(s) => format!("{} instances sampled with seed {}", s.count, s.seed),
        None => format!("{} listed instances", set.instances.len()),
    };
    let physics = cfg.physics();
    let instances = cfg.instances();
    let stride = ((PLOT_SAMPLE_S / physics.sim.dt).round() as usize).max(1);
    let mut rows = Vec::new();
    let mut pages = Vec::new();
    for (i, c) in ctrls.iter().enumerate() {
        let runs = run_set(&physics, &c.gains, &instances, stride);
        let opi: Vec<f64> = runs.iter().map(|r| r.costs.opi).collect();
        let mut stems = Vec::new();
        let set_bands = bands(&physics, &c.gains, &runs, stride);
        pages.push(html::set_json(&c.label, &c.key, &runs, &set_bands));
        for b in set_bands {
            let f = plot::band_figure(&b, &c.label, plot::controller_color(c, i));
            let stem = format!("band_{}_{}", c.key, b.scenario.name());
            f.save(out, &stem)?;
            figures.push(FigureRef {
                stem: stem.clone(),
                caption: f.title.clone(),
                size: [f.size.0, f.size.1],
            });
            stems.push(stem);
        }
        rows.push(SetRow {
            label: c.label.clone(),
            summary: summarise(&opi, REPORT_ALPHA),
            instances: runs.len(),
            diverged: runs.iter().filter(|r| r.costs.diverged).count(),
            unsettled: runs
                .iter()
                .filter(|r| !cfg.oscillation.unsettled(&r.costs.oscillation).is_empty())
                .count(),
            max_oscillation: std::array::from_fn(|l| {
                runs.iter()
                    .map(|r| r.costs.oscillation[l])
                    .fold(0.0, f64::max)
            }),
            worst_saturation: runs
                .iter()
                .filter_map(|r| r.saturation.map(|s| s.worst()))
                .reduce(f64::max),
            figures: stems,
        });
    }
    Ok((rows, what, pages))
}

/// The commit of the checkout the binary was built from (`QUADTUNE_COMMIT` at build time, or
/// that checkout's `git rev-parse HEAD` now); None where neither is known.
fn source_commit() -> Option<String> {
    if let Some(c) = option_env!("QUADTUNE_COMMIT") {
        return Some(c.to_string());
    }
    let out = std::process::Command::new("git")
        .args([
            "-C",
            env!("CARGO_MANIFEST_DIR"),
            "rev-parse",
            "--short=12",
            "HEAD",
        ])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    let c = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (out.status.success() && !c.is_empty()).then_some(c)
}

/// The page's "about this report": the machine, the backends, the commit and the settings.
fn about(cfg: &Config, extras: &[RunExtras]) -> serde_json::Value {
    json!({
        "machine": super::bench::cpu_model(),
        "logical_cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "report_backend": summary::REFERENCE_COSTS,
        "commit": source_commit(),
        "version": env!("CARGO_PKG_VERSION"),
        "tune": cfg.tune,
        "runs": extras.iter().map(|e| json!({
            "run": e.label,
            "evaluator": e.summary.as_ref().and_then(|s| s.get("evaluator")).cloned(),
            "summary": e.summary,
        })).collect::<Vec<_>>(),
    })
}
