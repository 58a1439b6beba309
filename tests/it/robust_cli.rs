//! `simulate` and `report` over a `[scenarios]` set (configs/robust.toml, shortened), and the
//! oscillation / rotor-limit figures of a nominal run.

use std::path::PathBuf;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_quadtune-gpu");
const AXES: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];
/// A short version of the shipped set: 6 instances of 4 s.
const SHORT: [&str; 6] = [
    "--config",
    "configs/robust.toml",
    "--horizon",
    "4",
    "--set",
    "scenarios.sample.count=6",
];

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut a: Vec<&str> = vec!["simulate"];
    a.extend_from_slice(args);
    a.push("--json");
    serde_json::from_str(&ok(&a)).expect("simulate --json prints JSON")
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

#[test]
fn simulate_json_over_a_set_has_the_aggregate_and_each_instance() {
    let v = json(&SHORT);
    let list = v["scenarios"].as_array().expect("scenarios is a list");
    assert_eq!(list.len(), 6);
    let opi: Vec<f64> = list.iter().map(|s| num(&s["opi"])).collect();
    let agg = &v["aggregate"];
    let (mean, worst, cvar) = (num(&agg["mean"]), num(&agg["worst"]), num(&agg["cvar"]));
    assert_eq!(num(&agg["alpha"]), 0.2);
    assert!((mean - opi.iter().sum::<f64>() / 6.0).abs() < 1e-9 * mean);
    assert_eq!(worst, opi.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    assert!(cvar >= mean && cvar <= worst, "{agg}");
    assert_eq!(v["set"]["kind"], "sampled");
    assert_eq!(v["set"]["seed"], 1);
    for (i, s) in list.iter().enumerate() {
        assert_eq!(s["index"], i);
        assert_eq!(s["scenario"], "step");
        let m = num(&s["mass_factor"]);
        assert!((0.8..=1.2).contains(&m));
        assert!(num(&s["wind_force_magnitude"]) <= 1.0);
        assert!(s["turbulence"].is_object());
        assert_eq!(s["diverged"], false);
        for a in AXES {
            assert!(num(&s["itae"][a]) >= 0.0 && num(&s["usqr"][a]) >= 0.0);
            assert!(num(&s["oscillation"][a]) >= 0.0);
        }
        // [rotors] is on in robust.toml: fractions of samples at each bound, per rotor.
        let sat = &s["rotor_saturation"];
        for k in ["at_zero", "at_max"] {
            let f = sat[k].as_array().expect("four rotors");
            assert_eq!(f.len(), 4);
            assert!(f.iter().all(|x| (0.0..=1.0).contains(&num(x))));
        }
    }
    // Instances differ: the set is not one case repeated.
    assert!(opi.windows(2).any(|w| w[0] != w[1]));
    // The same command gives the same numbers (same seed, same noise).
    assert_eq!(json(&SHORT), v);
}

#[test]
fn simulate_text_over_a_set_is_a_table_and_flags_are_refused() {
    let s = ok(&[&["simulate"][..], &SHORT[..]].concat());
    assert!(s.contains("over 6 sampled instances (seed 1)"), "{s}");
    assert!(s.contains("OPI mean") && s.contains("CVaR_0.2"), "{s}");
    assert_eq!(s.lines().filter(|l| l.contains(" step ")).count(), 6, "{s}");
    for (flag, name) in [
        (["--scenario", "circle"], "--scenario"),
        (["--csv", "x.csv"], "--csv"),
    ] {
        let out = run(&[&["simulate"][..], &SHORT[..], &flag[..]].concat());
        assert!(!out.status.success());
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(name) && e.contains("[scenarios]"), "{e}");
    }
}

#[test]
fn nominal_simulate_shows_oscillation_and_rotor_limits() {
    let base = ["--config", "configs/default.toml", "--horizon", "6"];
    let v = json(&base);
    // No set: the nominal output, plus the oscillation measure; rotors off -> null.
    assert!(v.get("scenarios").is_none());
    assert!(v["rotor_saturation"].is_null());
    let osc = &v["oscillation"];
    assert_eq!(num(&osc["window_s"]), 5.0);
    for a in AXES {
        assert!(num(&osc["measure"][a]) >= 0.0);
    }
    // A tolerance below the measure flags the loop.
    let tight = json(
        &[
            &base[..],
            &[
                "--set",
                "oscillation.tolerance=[1e-12, 1e9, 1e9, 1e9, 1e9, 1e9]",
            ],
        ]
        .concat(),
    );
    assert_eq!(tight["oscillation"]["unsettled"], serde_json::json!(["x"]));
    let on = json(&[&base[..], &["--set", "rotors.enabled=true"]].concat());
    assert_eq!(
        on["rotor_saturation"]["at_max"].as_array().unwrap().len(),
        4
    );
    // Low limits (thrust-to-weight 1.05): the rotors sit at their maximum far longer.
    let low = json(
        &[
            &base[..],
            &[
                "--set",
                "rotors.enabled=true",
                "--set",
                "rotors.max_speed=180",
            ],
        ]
        .concat(),
    );
    let total = |v: &serde_json::Value| -> f64 {
        v["rotor_saturation"]["at_max"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .sum()
    };
    assert!(
        total(&low) > total(&on) + 0.5,
        "{} vs {}",
        total(&low),
        total(&on)
    );
    let text = ok(&[
        &["simulate"][..],
        &base[..],
        &["--set", "rotors.enabled=true"],
    ]
    .concat());
    assert!(text.contains("oscillation (RMS dU/dt"), "{text}");
    assert!(text.contains("rotor limits, % of samples"), "{text}");
}

#[test]
fn report_over_a_set_draws_the_bands_and_the_health_tables() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("robust-report");
    let _ = std::fs::remove_dir_all(&out);
    let o = out.to_str().unwrap();
    ok(&[&["report"][..], &SHORT[..], &["--out", o]].concat());
    for stem in ["band_paper-nlpid_step", "band_paper-lpid_step"] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{stem}.{ext}"));
            assert!(
                p.metadata().map(|m| m.len() > 1000).unwrap_or(false),
                "{p:?}"
            );
        }
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for s in [
        "## Loop health: oscillation and rotor limits",
        "## Scenario set",
        "6 instances sampled with seed 1",
        "band_paper-nlpid_step.png",
        "| rotor 1 |",
    ] {
        assert!(md.contains(s), "report.md lacks '{s}'");
    }
    assert!(md
        .trim_end()
        .lines()
        .last()
        .unwrap()
        .contains("Steady-state error axes"));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let set = &j["scenario_set"]["controllers"];
    assert_eq!(set.as_array().unwrap().len(), 2);
    // The report's set aggregate is what simulate prints for the same gains.
    let sim = json(&SHORT);
    let nlpid = set
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == "NLPID (paper)")
        .unwrap();
    assert_eq!(nlpid["aggregate"], sim["aggregate"]);
    assert_eq!(j["loop_health"].as_array().unwrap().len(), 8);
}
