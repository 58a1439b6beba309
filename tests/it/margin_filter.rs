//! `tune`'s margin filter (`[requirements] margins`, `tune.margin_filter`): the search it
//! flies, its violation, the first candidate that meets the bounds, the fitness-best kept
//! when none does, its settings' errors; and population.csv's violation column under the
//! requirements objective.

use quadtune::analysis::margins::{
    simulated_margins, LoopMargin, MarginBounds, MarginOptions, MarginTable,
};
use quadtune::config::{load_gains, Config};
use quadtune::evaluator::{make_evaluator, Backend};
use quadtune::model::controller::LOOPS;
use quadtune::optim::Fitness;
use quadtune::tuning;
use quadtune::tuning::filter::{self, margin_violation};
use quadtune::tuning::problem::GenomeMap;
use quadtune::tuning::rundir::files;
use std::path::PathBuf;
use std::process::Command;

const DEFAULT: &str = include_str!("../../configs/default.toml");
const BIN: &str = env!("CARGO_BIN_EXE_quadtune-gpu");

/// The margins tests' case (dt = 2 ms, a 15 s step), a few GA individuals on the lanes.
fn cfg(sets: &[&str]) -> Config {
    let base = Config::from_toml_str(DEFAULT, "configs/default.toml").unwrap();
    let mut all: Vec<String> = SHORT.iter().map(|s| s.to_string()).collect();
    all.extend(sets.iter().map(|s| s.to_string()));
    base.with_overrides(&all).unwrap()
}

const SHORT: [&str; 6] = [
    "sim.dt=0.002",
    "sim.horizon=15.0",
    "tune.backend=\"cpu\"",
    "tune.time_budget_s=0.0",
    "tune.population=6",
    "tune.generations=1",
];

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-mfilter-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(files::SUMMARY)).unwrap()).unwrap()
}

/// The search ends at the bounds: multipliers 10^(+-gain_db / 20) (a hair beyond, so that a
/// margin at the end reads as meeting the bound), delays in whole controller periods at
/// least the bound; no delay search without a delay bound; no filter without a bound or at
/// K = 0.
#[test]
fn the_search_ends_at_the_bounds() {
    let s = filter::settings(&cfg(&[
        "requirements.margins.gain_db=6",
        "requirements.margins.delay_ms=5",
    ]))
    .unwrap()
    .unwrap();
    assert_eq!(s.candidates, 8, "the default tune.margin_filter");
    let hi = 10f64.powf(0.3);
    assert!((s.options.gain_range[1] / hi - 1.0).abs() < 1e-8, "{s:?}");
    assert!(s.options.gain_range[1] > hi);
    assert!((s.options.gain_range[0] * s.options.gain_range[1] - 1.0).abs() < 1e-12);
    // 5 ms at 2 ms periods: 3 periods.
    assert!((s.options.max_delay_ms - 6.0).abs() < 1e-9, "{s:?}");
    let s = filter::settings(&cfg(&["requirements.margins.delay_ms=4"]))
        .unwrap()
        .unwrap();
    assert!((s.options.max_delay_ms - 4.0).abs() < 1e-9, "{s:?}");
    assert_eq!(
        s.options.gain_range,
        MarginOptions::default().gain_range,
        "no gain bound: the default range"
    );
    let s = filter::settings(&cfg(&["requirements.margins.gain_db=3"]))
        .unwrap()
        .unwrap();
    assert_eq!(
        s.options.max_delay_ms, 0.0,
        "no delay bound: no delay search"
    );
    assert!(filter::settings(&cfg(&[])).unwrap().is_none());
    assert!(filter::settings(&cfg(&[
        "requirements.margins.gain_db=3",
        "tune.margin_filter=0"
    ]))
    .unwrap()
    .is_none());
}

fn margin(name: &'static str, up_db: f64, down_db: f64, delay_ms: f64) -> LoopMargin {
    LoopMargin {
        name,
        gain_up: 10f64.powf(up_db / 20.0),
        gain_down: 10f64.powf(down_db / 20.0),
        gain_up_db: up_db,
        gain_down_db: down_db,
        delay_ms,
        gain_up_at_limit: false,
        gain_down_at_limit: false,
        delay_at_limit: false,
    }
}

/// The violation: each margin's shortfall over its bound, 1 - margin / bound in [0, 1],
/// added over the loops; 0 exactly when `MarginBounds::check` finds nothing below.
#[test]
fn margin_violation_adds_the_shortfalls() {
    let mut loops: Vec<LoopMargin> = LOOPS.iter().map(|l| margin(l, 10.0, -10.0, 50.0)).collect();
    let table = |loops: &[LoopMargin]| MarginTable {
        loops: loops.to_vec(),
        nominal_settles: true,
        criterion: String::new(),
        control_period_ms: 2.0,
        simulations: 0,
        batches: 0,
    };
    let b = MarginBounds {
        gain_db: Some(6.0),
        delay_ms: Some(20.0),
    };
    assert_eq!(margin_violation(&b, &table(&loops)), 0.0);
    assert!(b.check(&table(&loops)).is_empty());
    loops[0] = margin("x", 3.0, -6.0, 50.0); // up: 1 - 3/6 = 0.5
    loops[4] = margin("theta", 10.0, -4.5, 5.0); // down: 0.25; delay: 0.75
    loops[5] = margin("psi", 0.0, 0.0, 0.0); // 1 + 1 + 1
    let v = margin_violation(&b, &table(&loops));
    assert!((v - 4.5).abs() < 1e-12, "{v}");
    assert_eq!(b.check(&table(&loops)).len(), 6);
    let gain_only = MarginBounds {
        gain_db: Some(6.0),
        delay_ms: None,
    };
    assert!((margin_violation(&gain_only, &table(&loops)) - 2.75).abs() < 1e-12);
}

/// The first candidate in fitness order that meets the bounds is chosen: a controller with
/// its x loop's gains tripled (gain margin up about 1.3 dB) ranked before the paper's (about
/// 10 dB and more in every loop) leaves the paper's chosen, and each candidate's margins are
/// `simulated_margins`' with the filter's search.
#[test]
fn the_first_candidate_that_meets_the_bounds_is_chosen() {
    let c = cfg(&["requirements.margins.gain_db=6"]);
    let s = filter::settings(&c).unwrap().unwrap();
    let map = GenomeMap::new(&c);
    let paper = map.genes_of(&c.gains);
    let mut loud = paper.clone();
    for (g, spec) in loud.iter_mut().zip(map.specs()) {
        if spec.name.starts_with("x.k") {
            *g *= 3.0;
        }
    }
    let cands = vec![
        (loud.clone(), Fitness::new(0.5, false)),
        (paper.clone(), Fitness::new(0.7, false)),
        (paper.clone(), Fitness::new(0.9, false)),
    ];
    let mut ev = make_evaluator(Backend::Cpu, 0).unwrap();
    let f = filter::choose(&s, &c.physics(), &map, &cands, ev.as_mut()).unwrap();
    assert_eq!(
        f.checked.len(),
        2,
        "it stops at the first that meets the bounds"
    );
    assert!(f.met);
    assert_eq!(f.chosen, 1);
    assert_eq!(f.closest, None);
    assert_eq!(f.chosen().genes, paper);
    assert_eq!(f.chosen().score, 0.7);
    assert!(!f.checked[0].meets);
    assert!(f.checked[0].violation > 0.0);
    assert!(
        f.checked[0]
            .below
            .iter()
            .any(|b| b.starts_with("x: gain margin up")),
        "{:?}",
        f.checked[0].below
    );
    assert_eq!(f.checked[1].violation, 0.0);
    assert!(
        f.message.contains("candidate 1 of the best 2"),
        "{}",
        f.message
    );
    let direct =
        simulated_margins(&c.physics(), &map.gains(&paper), ev.as_mut(), &s.options).unwrap();
    assert_eq!(f.checked[1].margins, direct);
    assert_eq!(
        f.simulations,
        f.checked[0].margins.simulations + direct.simulations
    );
    // The paper's margins meet the bound on the full default search too.
    let full = simulated_margins(
        &c.physics(),
        &map.gains(&paper),
        ev.as_mut(),
        &MarginOptions::default(),
    )
    .unwrap();
    assert!(s.bounds.check(&full).is_empty(), "{full:?}");
}

/// A tune whose best meets the bounds: the fitness-best is checked alone and kept, and
/// summary.json and best-gains.toml say so.
#[test]
fn a_tune_whose_best_meets_the_bounds_keeps_it() {
    let d = tmp("met");
    let c = cfg(&[
        "requirements.margins.gain_db=1",
        "requirements.margins.delay_ms=4",
        "tune.margin_filter=3",
    ]);
    let out = tuning::run(&c, &d, None, None, vec![]).unwrap();
    let f = out.margin_filter.as_ref().expect("the filter ran");
    assert!(f.met, "{}", f.message);
    assert_eq!((f.chosen, f.checked.len(), f.candidates), (0, 1, 3));
    assert_eq!(f.checked[0].genes, out.state.best);
    assert_eq!(f.checked[0].fitness, out.state.best_fitness);
    assert!(f.message.contains("the fitness-best"), "{}", f.message);
    let map = GenomeMap::new(&c);
    assert_eq!(out.best_gains, map.gains(&out.state.best));
    let saved = load_gains(&d.join(files::BEST_GAINS)).unwrap();
    assert_eq!(saved, out.best_gains);
    assert!(std::fs::read_to_string(d.join(files::BEST_GAINS))
        .unwrap()
        .starts_with("# margin filter: the fitness-best"));
    let j = summary(&d);
    let m = &j["margin_filter"];
    assert_eq!(m["candidates"], 3);
    assert_eq!(m["met"], true);
    assert_eq!(m["chosen"], 0);
    assert!(m["closest"].is_null());
    assert_eq!(m["checked"].as_array().unwrap().len(), 1);
    assert_eq!(m["checked"][0]["margins"]["loops"][0]["loop"], "x");
    assert!(m["wall_s"].as_f64().unwrap() > 0.0);
    assert_eq!(m["simulations"], m["checked"][0]["margins"]["simulations"]);
    assert_eq!(m["bounds"]["gain_db"], 1.0);
    let _ = std::fs::remove_dir_all(&d);
}

/// Bounds no candidate meets: every one of the K best distinct candidates is checked, the
/// fitness-best is kept in best-gains.toml, and the closest is named with its shortfall.
#[test]
fn bounds_nobody_meets_keep_the_fitness_best_and_name_the_closest() {
    let d = tmp("unmet");
    let c = cfg(&["requirements.margins.gain_db=50", "tune.margin_filter=3"]);
    let out = tuning::run(&c, &d, None, None, vec![]).unwrap();
    let f = out.margin_filter.as_ref().expect("the filter ran");
    assert!(!f.met);
    assert_eq!(f.checked.len(), 3);
    assert_eq!(f.chosen, 0);
    let closest = f.closest.expect("the closest is named");
    let least = f
        .checked
        .iter()
        .map(|c| c.violation)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(f.checked[closest].violation, least);
    assert!(f.checked.iter().all(|c| !c.meets && c.violation > 0.0));
    // Distinct, in fitness order.
    for w in f.checked.windows(2) {
        assert_ne!(w[0].genes, w[1].genes);
        assert!(w[0].fitness.total_cmp(&w[1].fitness).is_le());
    }
    assert!(
        f.message.contains("none of the best 3 meets")
            && f.message
                .contains(&format!("the closest is candidate {closest}"))
            && f.message.contains("keeps the fitness-best"),
        "{}",
        f.message
    );
    assert_eq!(f.checked[0].genes, out.state.best);
    let map = GenomeMap::new(&c);
    assert_eq!(
        load_gains(&d.join(files::BEST_GAINS)).unwrap(),
        map.gains(&out.state.best)
    );
    // Had a later candidate met the bounds, best-gains.toml would hold it, saying so.
    let mut later = f.clone();
    later.chosen = 1;
    later.met = true;
    let text = tuning::rundir::filtered_gains_toml(&c, &map, &out.state, &later);
    assert!(
        text.starts_with("# Gains of a quadtune-gpu tuning run (seed 1) chosen by its margin filter: candidate 1"),
        "{text}"
    );
    let p = d.join("later.toml");
    std::fs::write(&p, &text).unwrap();
    assert_eq!(load_gains(&p).unwrap(), map.gains(&f.checked[1].genes));
    let j = summary(&d);
    assert_eq!(j["margin_filter"]["met"], false);
    assert_eq!(j["margin_filter"]["closest"], closest);
    assert!(j["margin_filter"]["checked"][closest]["below"][0]
        .as_str()
        .unwrap()
        .contains("gain margin"));
    let _ = std::fs::remove_dir_all(&d);
}

fn cli(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(BIN)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The command line: the closing lines say what the filter did; bad settings are errors
/// naming the setting and its range, from the library's rule (the CLI and Python share it).
#[test]
fn tune_says_what_the_filter_did_and_refuses_bad_settings() {
    let d = tmp("cli");
    let ds = d.display().to_string();
    let mut args = vec!["tune", "--out", &ds];
    for s in SHORT {
        args.extend(["--set", s]);
    }
    args.extend([
        "--set",
        "requirements.margins.gain_db=1",
        "--set",
        "tune.margin_filter=2",
    ]);
    let (code, err) = cli(&args);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("margin filter: the fitness-best") && err.contains("candidates checked"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
    for (sets, want) in [
        (
            vec!["tune.margin_filter=65"],
            "tune.margin_filter = 65 is outside the allowed range [0, 64]",
        ),
        (
            vec!["tune.margin_filter=-1"],
            "tune.margin_filter",
        ),
        (
            vec!["requirements.margins.gain_db=60"],
            "requirements.margins.gain_db = 60 is outside the range tune's margin filter searches, (0, 60) dB",
        ),
        (
            vec!["requirements.margins.delay_ms=3000"],
            "requirements.margins.delay_ms = 3000 is outside the range tune's margin filter searches, (0, 2046] ms",
        ),
        (
            vec![
                "requirements.margins.delay_ms=20",
                "reading.control_update=\"every-stage\"",
            ],
            "requirements.margins.delay_ms = 20 needs reading.control_update = \"zoh\"",
        ),
    ] {
        let mut a = vec!["tune", "--dump-config"];
        for s in SHORT.iter().chain(&sets) {
            a.extend(["--set", s]);
        }
        let (code, err) = cli(&a);
        assert_eq!(code, Some(2), "{sets:?}: {err}");
        assert!(err.contains(want), "{sets:?}: {err}");
    }
    // The filter off: a bound the filter could not search is left to `check --margins`.
    let c = cfg(&["requirements.margins.gain_db=60", "tune.margin_filter=0"]);
    assert!(filter::settings(&c).unwrap().is_none());
}

/// population.csv under the requirements objective: a violation column after diverged, each
/// row's `[requirements]` violation, rows ordered by it before the score; the other
/// objectives keep the columns they had.
#[test]
fn population_csv_carries_the_violation_under_requirements() {
    let d = tmp("pop");
    let c = cfg(&[
        "tune.objective=\"requirements\"",
        "requirements.x.overshoot_pct=1",
        "requirements.x.settling_s=4",
        "tune.population=8",
    ]);
    let out = tuning::run(&c, &d, None, None, vec![]).unwrap();
    let text = std::fs::read_to_string(d.join(files::POPULATION)).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[..5],
        ["rank", "opi", "diverged", "violation", "x.k11"]
    );
    let map = GenomeMap::new(&c);
    assert_eq!(header.len(), 4 + map.len());
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 8);
    let key: Vec<(bool, f64, f64)> = rows
        .iter()
        .map(|r| (r[2] == "true", r[3].parse().unwrap(), r[1].parse().unwrap()))
        .collect();
    for w in key.windows(2) {
        assert!(w[0] <= w[1], "rows in fitness order: {w:?}");
    }
    // Each row's violation is its individual's.
    let fit = out.state.fitness();
    let pop = out.state.population();
    for r in &rows {
        let genes: Vec<f64> = r[4..].iter().map(|v| v.parse().unwrap()).collect();
        let i = pop.iter().position(|g| *g == genes).expect("a member");
        assert_eq!(r[3].parse::<f64>().unwrap(), fit[i].infeasibility);
        assert_eq!(r[1].parse::<f64>().unwrap(), fit[i].value);
    }
    assert!(
        key.iter().any(|k| k.1 > 0.0),
        "some row misses the specification"
    );
    let _ = std::fs::remove_dir_all(&d);
    // Other objectives: no violation column.
    let d = tmp("pop-flyable");
    tuning::run(&cfg(&[]), &d, None, None, vec![]).unwrap();
    let text = std::fs::read_to_string(d.join(files::POPULATION)).unwrap();
    assert!(text.starts_with("rank,opi,diverged,x.k11,"), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}
