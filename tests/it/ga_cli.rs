//! The `tune` command line: default command, flags, run directory, resume, Ctrl-C.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs the binary")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A tiny, fast tuning: 1 s horizon at 2 ms on the CPU.
const TINY: &[&str] = &[
    "--horizon",
    "1",
    "--dt",
    "0.002",
    "--backend",
    "cpu",
    "-p",
    "8",
];

#[test]
fn the_default_command_is_tune() {
    let a = run(&["--population", "4096", "--dump-config"]);
    let b = run(&["tune", "--population", "4096", "--dump-config"]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert_eq!(a.stdout, b.stdout);
    let text = String::from_utf8(a.stdout).unwrap();
    assert!(text.contains("population = 4096"));
    // The dumped config is a valid config that round-trips.
    let cfg = quadtune::config::Config::from_toml_str(&text, "dump").unwrap();
    assert_eq!(cfg.tune.population, 4096);
    assert_eq!(cfg.to_toml(), text);
    // Flags override the file and --set.
    let c = run(&[
        "--set",
        "tune.seed=5",
        "--seed",
        "7",
        "--loops",
        "x,y",
        "--controller",
        "lpid",
        "--time-budget",
        "0",
        "--dump-config",
    ]);
    let cfg = quadtune::config::Config::from_toml_str(&String::from_utf8(c.stdout).unwrap(), "d")
        .unwrap();
    assert_eq!(cfg.tune.seed, 7);
    assert_eq!(cfg.tune.loops, ["x", "y"]);
    assert_eq!(cfg.tune.time_budget_s, 0.0);
    assert_eq!(cfg.tune.genes().len(), 6);
}

#[test]
fn population_sets_the_chosen_optimizers_own() {
    let dump = |args: &[&str]| {
        let o = run(&[args, &["--dump-config"]].concat());
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        quadtune::config::Config::from_toml_str(&String::from_utf8(o.stdout).unwrap(), "d")
            .unwrap()
            .tune
    };
    let d = dump(&[]);
    assert_eq!(
        (d.population, d.nsga2_population, d.cmaes_population),
        (256, 64, 0)
    );
    let n = dump(&["--optimizer", "nsga2", "--population", "24"]);
    assert_eq!(
        (n.population, n.nsga2_population, n.cmaes_population),
        (256, 24, 0)
    );
    let c = dump(&["--optimizer", "cmaes", "--population", "4096"]);
    assert_eq!(
        (c.population, c.nsga2_population, c.cmaes_population),
        (256, 64, 4096)
    );
    let g = dump(&["--population", "512"]);
    assert_eq!(
        (g.population, g.nsga2_population, g.cmaes_population),
        (512, 64, 0)
    );
    // The same value twice is accepted; two different ones are refused.
    let c = dump(&[
        "--optimizer",
        "cmaes",
        "--population",
        "40",
        "--cmaes-population",
        "40",
    ]);
    assert_eq!(c.cmaes_population, 40);
    let o = run(&[
        "--optimizer",
        "cmaes",
        "--population",
        "40",
        "--cmaes-population",
        "50",
        "--dump-config",
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("population 40 and cmaes_population 50") && e.contains("give one"),
        "{e}"
    );
}

#[test]
fn bad_flags_name_the_field() {
    for (args, want) in [
        (&["--population", "1"][..], "tune.population = 1"),
        (
            &["--optimizer", "nsga2", "--population", "1"][..],
            "tune.nsga2_population = 1",
        ),
        (&["--population", "0"][..], "tune.population = 0"),
        (&["--loops", "x,w"][..], "unknown loop 'w'"),
        (
            &["--mutation-rate", "-0.5"][..],
            "tune.mutation_rate = -0.5",
        ),
        (&["--set", "tune.bounds.k11=[3.0,1.0]"][..], "lo > hi"),
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "{args:?}: '{e}' lacks '{want}'");
    }
}

#[test]
fn run_directory_loads_back_and_resumes() {
    let d = tmp("run");
    let mut args = TINY.to_vec();
    args.extend(["-g", "2", "--out", s(&d)]);
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), s(&d));
    let err = String::from_utf8_lossy(&o.stderr);
    // Not a terminal: one line per generation.
    assert!(
        err.contains("gen 0/2 best") && err.contains("gen 2/2 best"),
        "{err}"
    );
    let hist = std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert_eq!(
        hist.lines().next().unwrap(),
        "generation,best,mean,std,diverged,evals_per_s,elapsed_s,evaluations"
    );
    assert_eq!(hist.lines().count(), 4);

    // simulate --gains takes the best gains.
    let best = d.join("best-gains.toml");
    let o = run(&["simulate", "--gains", s(&best), "--horizon", "1", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["controller"], "nlpid");

    // A second fresh run into the same directory is refused.
    let o = run(&args);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("already holds a run: continue it with resume"),
        "{e}"
    );

    // Resume with more generations; other settings may not change.
    let o = run(&["--resume", s(&d), "-g", "4"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hist = std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert_eq!(hist.lines().count(), 6);
    let o = run(&["--resume", s(&d), "-g", "5", "--population", "9"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("tune.population"));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn ctrl_c_stops_after_the_generation_and_saves() {
    let d = tmp("ctrlc");
    let mut args = TINY.to_vec();
    // The time budget ends the run should the signal be lost (the test then fails).
    args.extend([
        "-g",
        "1000000",
        "--time-budget",
        "120",
        "--checkpoint-every",
        "0",
        "--out",
        s(&d),
    ]);
    let mut child = bin()
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    for l in lines.by_ref() {
        if l.unwrap().starts_with("gen 2/") {
            break;
        }
    }
    let k = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let status = child.wait().unwrap();
    assert!(status.success(), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains("interrupted")), "{rest:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["termination"], "interrupted");
    // The checkpoint holds the last generation of the history.
    let g = summary["generation"].as_u64().unwrap();
    let hist = std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert_eq!(hist.lines().count() as u64, g + 2);
    let st = quadtune::tuning::rundir::load_checkpoint(&d).unwrap();
    assert_eq!(st.generation, g);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn tunes_on_the_gpu_backend_when_an_adapter_exists() {
    let d = tmp("gpu");
    let o = run(&[
        "-p",
        "8",
        "-g",
        "1",
        "--horizon",
        "1",
        "--dt",
        "0.002",
        "--backend",
        "gpu",
        "--out",
        s(&d),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && err.contains("adapter") && std::env::var_os("CI").is_none() {
        eprintln!("skipped: no GPU adapter ({err})");
        return;
    }
    assert!(o.status.success(), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert!(
        summary["evaluator"].as_str().unwrap().starts_with("gpu"),
        "{summary}"
    );
    let o = run(&[
        "simulate",
        "--gains",
        s(&d.join("best-gains.toml")),
        "--horizon",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn cmaes_with_an_evaluation_budget_runs_end_to_end() {
    let d = tmp("cmaes");
    // TINY without its `-p 8`, which would set CMA-ES's population too.
    let mut args = TINY[..TINY.len() - 2].to_vec();
    args.extend([
        "--optimizer",
        "cmaes",
        "--max-evaluations",
        "40",
        "--time-budget",
        "0",
        "--out",
        s(&d),
    ]);
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("CMA-ES population 16"), "{err}");
    assert!(err.contains("reached the evaluation budget"), "{err}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(j["optimizer"], "cmaes");
    // 17 (16 samples and the config's gains, include_config_gains) + 16; a third batch
    // would pass 40.
    assert_eq!(j["evaluations"], 33);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_population_too_large_for_memory_is_refused_up_front() {
    let d = tmp("huge");
    let o = run(&[
        "--population",
        "100000000",
        "--backend",
        "cpu",
        "--out",
        s(&d),
    ]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !err.contains("tuning NLPID")
            && err.contains("tune.population = 100000000 does not fit in memory")
            && err.contains("bytes per individual")
            && err.contains("GB is available"),
        "{err}"
    );
    assert!(!d.join("checkpoint.bin").exists());
}
