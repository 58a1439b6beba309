//! The requirements objective from the command line: a specification met and one that no
//! candidate meets (the closest named with its unmet requirements), history.csv's feasibility
//! columns, `check --requirements` and report.json's table.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
        .args(args)
        .output()
        .expect("runs the binary")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-req-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 2 s step at 2 ms, the requirements objective, CMA-ES on the lanes.
const CASE: &[&str] = &[
    "--horizon",
    "2",
    "--dt",
    "0.002",
    "--backend",
    "cpu",
    "--optimizer",
    "cmaes",
    "--time-budget",
    "0",
    "--set",
    "tune.objective=\"requirements\"",
];

fn summary(d: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_loose_specification_is_met_and_checked() {
    let d = tmp("met");
    let mut args = vec!["tune"];
    args.extend_from_slice(CASE);
    args.extend_from_slice(&[
        "--set",
        "requirements.x.max_error=1.5",
        "--set",
        "requirements.z.overshoot_pct=50",
        "--max-evaluations",
        "64",
        "--out",
        s(&d),
    ]);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("feasible "), "{err}");
    assert!(err.contains("the best meets every requirement"), "{err}");
    let j = summary(&d);
    assert_eq!(j["objective"], "requirements");
    assert_eq!(j["requirements"]["feasible"], true);
    assert_eq!(j["requirements"]["best_violation"], 0.0);
    assert_eq!(j["requirements"]["unmet"].as_array().unwrap().len(), 0);
    let hist = std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert!(
        hist.lines()
            .next()
            .unwrap()
            .ends_with(",evaluations,feasible,best_violation"),
        "{hist}"
    );

    // check --requirements on the best gains: pass (exit 0), and fail (exit 1, naming the
    // requirement) under a bound no controller meets.
    let best = d.join("best-gains.toml");
    let base = [
        "check",
        "--requirements",
        "--horizon",
        "2",
        "--dt",
        "0.002",
        "--gains",
        s(&best),
        "--set",
        "requirements.x.max_error=1.5",
    ];
    let o = run(&base);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(String::from_utf8_lossy(&o.stdout).contains("PASS"));
    let mut strict = base.to_vec();
    strict.extend_from_slice(&["--set", "requirements.x.settling_s=0.01"]);
    let o = run(&strict);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("FAIL in x.settling_s"), "{out}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.settling_s"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_impossible_specification_ends_with_the_closest_candidate() {
    let d = tmp("unmet");
    let mut args = vec!["tune"];
    args.extend_from_slice(CASE);
    args.extend_from_slice(&[
        "--set",
        "requirements.x.settling_s=0.05",
        "--set",
        "requirements.y.max_error=1.5",
        "--max-evaluations",
        "48",
        "--out",
        s(&d),
    ]);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("feasible none, best violation"), "{err}");
    assert!(
        err.contains("no candidate meets [requirements]") && err.contains("misses x.settling_s"),
        "{err}"
    );
    let j = summary(&d);
    let r = &j["requirements"];
    assert_eq!(r["feasible"], false);
    assert!(r["best_violation"].as_f64().unwrap() > 0.0);
    assert_eq!(r["unmet"], serde_json::json!(["x.settling_s"]));
    assert_eq!(r["first_feasible_evaluations"], serde_json::Value::Null);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn report_json_holds_the_requirements_table() {
    let d = tmp("report");
    let o = run(&[
        "report",
        "--horizon",
        "3",
        "--set",
        "requirements.x={overshoot_pct=5.0, settling_s=2.0}",
        "--set",
        "requirements.rotors.saturated_fraction=0.5",
        "--out",
        s(&d),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap();
    let r = &j["requirements"];
    assert_eq!(r["settling_band"], 0.02);
    assert_eq!(r["rise_levels"], serde_json::json!([0.1, 0.9]));
    assert_eq!(r["scope"], "every-instance");
    assert_eq!(r["bounds"]["x"]["overshoot_pct"], 5.0);
    assert_eq!(r["bounds"]["rotors"]["saturated_fraction"], 0.5);
    let results = r["results"].as_array().unwrap();
    assert_eq!(results.len(), 3);
    for x in results {
        for k in ["axis", "key", "value", "bound", "pass", "instance"] {
            assert!(x.get(k).is_some(), "{k} in {x}");
        }
        assert_eq!(x["instance"], serde_json::Value::Null);
    }
    let all_pass = results.iter().all(|x| x["pass"] == true);
    assert_eq!(r["feasible"], all_pass);
    assert_eq!(r["violation"].as_f64().unwrap() == 0.0, all_pass);
    // Each controller carries its own table; the report's is the first controller's.
    assert_eq!(j["controllers"][0]["requirements"], *r);
    let md = std::fs::read_to_string(d.join("report.md")).unwrap();
    assert!(md.contains("## Requirements") && md.contains("`x.overshoot_pct`"));
    // Without bounds there is no requirements key.
    let e = tmp("report-none");
    let o = run(&["report", "--horizon", "3", "--out", s(&e)]);
    assert!(o.status.success());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(e.join("report.json")).unwrap()).unwrap();
    assert!(j.get("requirements").is_none());
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&e);
}

#[test]
fn bad_bounds_are_named_on_the_command_line() {
    for (set, want) in [
        (
            "requirements.x.overshoot_pct=-5",
            "requirements.x.overshoot_pct = -5",
        ),
        ("requirements.phi.overshoot_pct=5", "unknown field `phi`"),
        ("requirements.x.overshoot=5", "unknown field `overshoot`"),
        (
            "requirements.settling_band=1.5",
            "requirements.settling_band = 1.5",
        ),
        (
            "requirements.rise_levels=[0.9, 0.1]",
            "requirements.rise_levels",
        ),
        (
            "requirements.margins.delay_ms=0",
            "requirements.margins.delay_ms = 0",
        ),
        (
            "tune.objective=\"requirements\"",
            "[requirements] has no bound",
        ),
    ] {
        let o = run(&["tune", "--set", set, "--dump-config"]);
        assert!(!o.status.success(), "{set}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "{set}: {e}");
    }
}

/// `report --run DIR` judges the requirements on the run's own tuning case (its horizon and
/// dt, as tuned), not on the report's paper cases, and says which case in both files.
#[test]
fn report_from_a_run_judges_on_the_tuning_case() {
    use quadtune::config::{load_gains, Config};
    let dir = tmp("run-case");
    std::fs::create_dir_all(&dir).unwrap();
    let nlpid = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-nlpid.toml"),
    )
    .unwrap();
    // best-gains.toml as the tuner writes it: the gains section's keys.
    let gains = nlpid.split("[gains]").nth(1).unwrap();
    std::fs::write(dir.join("best-gains.toml"), gains).unwrap();
    assert!(nlpid.contains("[sim]\ndt = 0.001") && !nlpid.contains("[requirements]"));
    let tuned = nlpid.replace("[sim]\ndt = 0.001", "[sim]\ndt = 0.002\nhorizon = 3.0")
        + "\n[requirements]\nx = { final_error = 0.5, max_error = 2.0 }\n";
    std::fs::write(dir.join("config.toml"), &tuned).unwrap();
    let out = tmp("run-case-out");
    let o = run(&["report", "--run", s(&dir), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    // The report's own cases stay the paper's.
    assert_eq!(
        j["controllers"][0]["cases"]["step"]["simulate"]["horizon"],
        50.0
    );
    let r = &j["requirements"];
    assert_eq!(
        r["case"],
        serde_json::json!({
            "scenarios": ["step"],
            "instances": 1,
            "horizon_s": { "step": 3.0 },
            "dt_s": 0.002,
        })
    );
    // The values are the run's case's, which the 50 s case does not give.
    let cfg = Config::load(&dir.join("config.toml")).unwrap();
    let g = load_gains(&dir.join("best-gains.toml")).unwrap();
    let want = quadtune::tuning::judge(&cfg, &g);
    let paper_case = cfg
        .with_overrides(&["sim.dt=0.001".into(), "sim.horizon=50.0".into()])
        .unwrap();
    let other = quadtune::tuning::judge(&paper_case, &g);
    let results = r["results"].as_array().unwrap();
    assert_eq!(results.len(), want.results.len());
    for ((x, w), o) in results.iter().zip(&want.results).zip(&other.results) {
        assert_eq!(x["key"], w.key);
        assert_eq!(x["value"].as_f64(), w.value, "{x}");
        if w.key == "final_error" {
            assert_ne!(w.value, o.value, "the cases differ at the end");
        }
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let want = "judged on the tuning case (the step, T = 3 s, dt = 0.002 s;";
    assert!(md.contains(want), "{want:?} missing");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&out);
}
