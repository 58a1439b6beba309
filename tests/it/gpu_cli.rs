//! The command line's GPU path: `simulate --backend gpu` gives the CPU's numbers for the
//! paper's gains, `auto` says once why it fell back (the library returns the reason, the
//! command prints it), `info` lists the adapters, `bench --response on,off` gives both rows
//! and, with `--repeat`, the on/off ratios of runs timed in turn.
//! Skips without an adapter (fails with `CI` set).

use crate::support::test_context;
use quadtune::gpu::list_adapters;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
}

fn simulate_json(backend: &str, extra: &[&str]) -> serde_json::Value {
    let out = bin()
        .args(["simulate", "--json", "--backend", backend])
        .args(extra)
        .output()
        .expect("run simulate");
    assert!(
        out.status.success(),
        "simulate --backend {backend}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

#[test]
fn simulate_gpu_matches_cpu_on_paper_gains() {
    if test_context("simulate_gpu_matches_cpu_on_paper_gains").is_none() {
        return;
    }
    for config in ["configs/paper-nlpid.toml", "configs/paper-lpid.toml"] {
        let g = simulate_json("gpu", &["--config", config]);
        let c = simulate_json("reference", &["--config", config]);
        let (go, co) = (g["opi"].as_f64().unwrap(), c["opi"].as_f64().unwrap());
        assert!(g["costs_from"].as_str().unwrap().starts_with("gpu"));
        assert!(c["costs_from"].as_str().unwrap().starts_with("reference"));
        let rel = (go - co).abs() / co;
        eprintln!("{config}: OPI gpu {go} cpu {co} (rel {rel:.1e})");
        assert!(rel < 1e-5, "{config}: OPI gpu {go} cpu {co}");
        // Printed at 6 digits, the table's costs are the same.
        for axis in ["x", "y", "z", "psi"] {
            for k in ["itae", "usqr"] {
                let (a, b) = (
                    g["axes"][axis][k].as_f64().unwrap(),
                    c["axes"][axis][k].as_f64().unwrap(),
                );
                assert!(
                    (a - b).abs() <= 1e-4 * b.abs(),
                    "{config} {axis}.{k}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn auto_falls_back_once_with_a_reason() {
    let adapters = list_adapters();
    let out = bin()
        .args(["simulate", "--backend", "auto", "--horizon", "1"])
        .output()
        .expect("run simulate");
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let notes = stderr
        .lines()
        .filter(|l| l.contains("--backend auto"))
        .count();
    if adapters.iter().all(|a| a.software) {
        assert_eq!(notes, 1, "one fallback note expected:\n{stderr}");
        // Without a hardware GPU `auto` runs the lanes, software adapters or not.
        let want = "is using the CPU evaluator";
        assert!(stderr.contains(want), "{want:?} expected:\n{stderr}");
    } else {
        assert_eq!(notes, 0, "a hardware adapter exists, yet:\n{stderr}");
    }
}

#[test]
fn auto_returns_why_it_runs_on_the_cpu() {
    use quadtune::evaluator::{choose_evaluator, Backend};
    let all = quadtune::gpu::AdapterSelection::default();
    let chosen = choose_evaluator(Backend::Auto, 1, &all).expect("auto");
    let name = chosen.evaluator.name();
    match chosen.fallback {
        Some(f) => {
            assert!(list_adapters().iter().all(|a| a.software), "fell back: {f}");
            assert_eq!(f.cpu, name);
            assert!(!f.reason.is_empty());
            let note = f.to_string();
            assert!(note.contains("is using the CPU evaluator") && note.contains(&f.reason));
        }
        None => assert!(list_adapters().iter().any(|a| !a.software), "{name}"),
    }
    for b in [Backend::Cpu, Backend::Reference] {
        assert!(choose_evaluator(b, 1, &all).unwrap().fallback.is_none());
    }
}

#[test]
fn info_lists_adapters() {
    let out = bin().arg("info").output().expect("run info");
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("adapters ("), "{stdout}");
    assert!(stdout.contains("backend (auto)"), "{stdout}");
    for a in list_adapters() {
        assert!(stdout.contains(&a.name), "{} missing:\n{stdout}", a.name);
    }
}

/// `bench --response on,off` gives a row with the step-response accumulators and one
/// without for every backend and mode; another value is an error naming the flag.
#[test]
fn bench_times_the_response_on_and_off() {
    let out = bin()
        .args(["bench", "--response", "maybe", "--host-sizes"])
        .output()
        .expect("run bench");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("--response \"maybe\"") && err.contains("on and off"),
        "{err}"
    );
    let backends = if test_context("bench_times_the_response_on_and_off").is_some() {
        "reference,gpu"
    } else {
        "reference"
    };
    let out = bin()
        .args(["bench", "--json", "--backends", backends, "--sizes", "2"])
        .args([
            "--modes",
            "zoh",
            "--response",
            "on,off",
            "--horizon",
            "0.05",
        ])
        .arg("--host-sizes")
        .output()
        .expect("run bench");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let rows = j["rows"].as_array().expect("rows");
    for backend in backends.split(',') {
        let of: Vec<&str> = rows
            .iter()
            .filter(|r| r["backend"] == backend)
            .map(|r| r["response"].as_str().expect("response"))
            .collect();
        assert_eq!(of, ["on", "off"], "{backend}");
    }
    assert!(rows.iter().all(|r| r["seconds"].as_f64().is_some()));
}

/// `bench --repeat N` times every cell N times, the row's seconds their median, and gives
/// per backend, mode and size the median and range of the on/off throughput ratios; N
/// outside [1, 1000] is an error naming the flag.
#[test]
fn bench_repeats_in_turn_and_gives_the_on_off_ratios() {
    for bad in ["0", "1001"] {
        let out = bin()
            .args(["bench", "--repeat", bad, "--host-sizes"])
            .output()
            .expect("run bench");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            err.contains(&format!("--repeat = {bad} is outside [1, 1000]")),
            "{err}"
        );
    }
    let backends = if test_context("bench_repeats_in_turn_and_gives_the_on_off_ratios").is_some() {
        "reference,cpu,gpu"
    } else {
        "reference,cpu"
    };
    let args = [
        "bench",
        "--backends",
        backends,
        "--sizes",
        "2,3",
        "--modes",
        "zoh",
        "--response",
        "on,off",
        "--repeat",
        "3",
        "--horizon",
        "0.02",
        "--host-sizes",
    ];
    let out = bin().args(args).arg("--json").output().expect("run bench");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(j["settings"]["repeat"], 3);
    let rows = j["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), backends.split(',').count() * 2 * 2);
    let times = |r: &serde_json::Value| -> Vec<f64> {
        r["times_s"]
            .as_array()
            .expect("times_s")
            .iter()
            .map(|t| t.as_f64().expect("a time"))
            .collect()
    };
    for r in rows {
        let mut t = times(r);
        assert_eq!(t.len(), 3, "{r}");
        t.sort_by(f64::total_cmp);
        assert_eq!(r["seconds"].as_f64(), Some(t[1]), "the median: {r}");
        let n = r["population"].as_f64().unwrap();
        let rate = r["evaluations_per_s"].as_f64().expect("evaluations_per_s");
        assert!((rate - n / t[1]).abs() <= 1e-12 * rate, "{r}");
    }
    let ratios = j["response_ratio"].as_array().expect("response_ratio");
    assert_eq!(ratios.len(), backends.split(',').count() * 2);
    for q in ratios {
        let of = |resp: &str| {
            rows.iter()
                .find(|r| {
                    r["response"] == resp
                        && r["backend"] == q["backend"]
                        && r["mode"] == q["mode"]
                        && r["population"] == q["population"]
                })
                .map(times)
                .expect("the row")
        };
        let (on, off) = (of("on"), of("off"));
        let mut per: Vec<f64> = on.iter().zip(&off).map(|(a, b)| b / a).collect();
        per.sort_by(f64::total_cmp);
        assert_eq!(q["pairs"], 3);
        // JSON's decimal times come back within an ulp.
        for (k, want) in [("min", per[0]), ("median", per[1]), ("max", per[2])] {
            let got = q[k].as_f64().expect(k);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "{k}: {got} vs {want}: {q}"
            );
        }
    }
    // The table has the block, one line per backend, mode and size.
    let out = bin().args(args).output().expect("run bench");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let block = text
        .split("response on/off")
        .nth(1)
        .unwrap_or_else(|| panic!("no response on/off block:\n{text}"));
    for backend in backends.split(',') {
        for n in ["2", "3"] {
            let line = format!("| {backend} | zoh | {n} |");
            assert!(block.contains(&line), "{line} missing:\n{text}");
        }
    }
    assert!(text.contains("each cell timed 3 times in turn"), "{text}");
    // An even count's median is the mean of the middle two.
    let out = bin()
        .args(["bench", "--json", "--backends", "reference", "--sizes", "2"])
        .args(["--modes", "zoh", "--repeat", "2", "--horizon", "0.02"])
        .arg("--host-sizes")
        .output()
        .expect("run bench");
    assert!(out.status.success());
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let r = &j["rows"][0];
    let t = times(r);
    assert_eq!(t.len(), 2);
    let got = r["seconds"].as_f64().expect("seconds");
    let want = 0.5 * (t[0] + t[1]);
    assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
    assert_eq!(
        j["response_ratio"],
        serde_json::json!([]),
        "one configuration"
    );
}
