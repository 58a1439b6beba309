//! `quadtune-gpu simulate`: the JSON summary, the CSV trace, and the errors of bad flags,
//! configs and gains files.

use std::path::PathBuf;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_quadtune-gpu");
const AXES: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];
const AXIS_KEYS: [&str; 6] = [
    "itae",
    "usqr",
    "rise_s",
    "settling_s",
    "settle_s",
    "overshoot_pct",
];

fn simulate(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("simulate")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run quadtune-gpu")
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["--json"];
    a.extend_from_slice(args);
    let out = simulate(&a);
    assert!(
        out.status.success(),
        "simulate {a:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// Runs a command expected to fail; returns its stderr, which must name every one of `names`.
fn fails_naming(args: &[&str], names: &[&str]) -> String {
    let out = simulate(args);
    assert!(!out.status.success(), "simulate {args:?} should fail");
    assert!(out.stdout.is_empty() || !String::from_utf8_lossy(&out.stdout).contains("\"opi\""));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    for n in names {
        assert!(
            err.contains(n),
            "simulate {args:?}: stderr should name {n:?}: {err}"
        );
    }
    err
}

fn tmp(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("cli_simulate-{}-{name}", std::process::id()))
}

fn num(v: &serde_json::Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} should be a number, is {v}"))
}

#[test]
fn json_has_the_documented_keys() {
    for (cfg, kind) in [
        ("configs/paper-nlpid.toml", "nlpid"),
        ("configs/paper-lpid.toml", "lpid"),
    ] {
        let v = json(&["--config", cfg]);
        assert_eq!(v["controller"], kind);
        assert_eq!(v["diverged"], false, "{kind}");
        let opi = num(&v["opi"], "opi");
        assert!(opi.is_finite() && opi > 0.0);
        let axes = v["axes"].as_object().expect("axes is an object");
        for a in AXES {
            let ax = axes.get(a).unwrap_or_else(|| panic!("axes.{a} missing"));
            for k in AXIS_KEYS {
                assert!(ax.get(k).is_some(), "{kind}: axes.{a}.{k} missing");
            }
            assert!(num(&ax["itae"], "itae") >= 0.0 && num(&ax["usqr"], "usqr") >= 0.0);
        }
        // The step metrics exist for the stepped axes (x, y, z, psi) of a stable run.
        for a in ["x", "y", "z", "psi"] {
            assert!(num(&axes[a]["rise_s"], "rise_s") > 0.0, "{kind} {a}");
            assert!(
                num(&axes[a]["settling_s"], "settling_s") > 0.0,
                "{kind} {a}"
            );
            assert_eq!(axes[a]["settle_s"], axes[a]["settling_s"], "{kind} {a}");
            assert!(
                num(&axes[a]["overshoot_pct"], "overshoot_pct") >= 0.0,
                "{kind} {a}"
            );
        }
        // OPI is eq. 19 of the axes' integrals with the paper's weights (N_2z = 4500).
        let opi_i = |a: &str, n2: f64| {
            0.6 * num(&axes[a]["itae"], "itae") + 0.4 * num(&axes[a]["usqr"], "usqr") / n2
        };
        let eq19 =
            0.25 * (opi_i("x", 1.0) + opi_i("y", 1.0) + opi_i("z", 4500.0) + opi_i("psi", 1.0));
        assert!(
            (opi - eq19).abs() < 1e-9 * opi,
            "{kind}: opi {opi} vs eq. 19 {eq19}"
        );
    }
}

#[test]
fn default_config_is_the_paper_nlpid() {
    let a = json(&["--horizon", "5"]);
    let b = json(&["--config", "configs/paper-nlpid.toml", "--horizon", "5"]);
    assert_eq!(a, b);
}

#[test]
fn flags_reach_the_run() {
    let v = json(&["--dt", "0.002", "--horizon", "4"]);
    assert_eq!(num(&v["dt"], "dt"), 0.002);
    assert_eq!(num(&v["horizon"], "horizon"), 4.0);
    assert_eq!(num(&v["steps"], "steps"), 2000.0);
    for (s, t_f) in [
        ("circle", 50.0),
        ("helix", 100.0),
        ("square", 100.0),
        ("step", 50.0),
    ] {
        let v = json(&["--scenario", s, "--dt", "0.01"]);
        assert_eq!(v["scenario"], s);
        assert_eq!(num(&v["horizon"], "horizon"), t_f, "{s}: the paper's t_f");
        assert_eq!(v["diverged"], false, "{s}");
    }
    // --set reaches any field: a lighter vehicle changes USQR_z.
    let base = json(&["--horizon", "5"]);
    let light = json(&["--horizon", "5", "--set", "vehicle.mass=0.5"]);
    assert!(
        num(&light["axes"]["z"]["usqr"], "usqr") < 0.5 * num(&base["axes"]["z"]["usqr"], "usqr")
    );
}

#[test]
fn literal_z_down_reading_reports_divergence_with_a_finite_opi() {
    let v = json(&["--set", "reading.altitude=down-literal"]);
    assert_eq!(v["diverged"], true);
    let opi = num(&v["opi"], "opi"); // a non-finite OPI would serialise as null
    assert!(opi.is_finite() && opi >= 1e6, "{opi}");
    assert!(num(&v["steps"], "steps") < 50_000.0);
}

#[test]
fn table_prints_ours_beside_the_papers() {
    let out = simulate(&["--config", "configs/paper-lpid.toml"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("LPID on step"), "{s}");
    // Table 11's LPID OPI and ITAE_x.
    assert!(s.contains("3.6476") && s.contains("14.285931"), "{s}");
    for a in AXES {
        assert!(s.lines().any(|l| l.starts_with(a)), "row {a} missing: {s}");
    }
}

#[test]
fn a_reader_that_closes_the_pipe_ends_the_command_without_a_panic() {
    let mut child = Command::new(BIN)
        .args(["simulate", "--json", "--horizon", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run quadtune-gpu");
    // The read end closes before the run has printed anything.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait for quadtune-gpu");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        // Ended by SIGPIPE (13), as `head` leaves any filter.
        assert_eq!(out.status.signal(), Some(13), "{:?}: {err}", out.status);
    }
}

#[test]
fn csv_has_header_and_n_plus_one_rows() {
    let path = tmp("trace.csv");
    let out = simulate(&[
        "--dt",
        "0.01",
        "--horizon",
        "1",
        "--csv",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t");
    assert_eq!(&header[1..13], &quadtune::model::STATE_NAMES);
    assert_eq!(header.len(), 1 + 12 + 6 + 6, "{header:?}");
    assert!(
        header[13..19].iter().all(|h| h.ends_with("_ref")),
        "{header:?}"
    );
    assert!(
        header[19..25].iter().all(|h| h.starts_with("u_")),
        "{header:?}"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("numeric cell"))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 101, "N + 1 samples for N = 1 s / 0.01 s");
    assert!(rows.iter().all(|r| r.len() == header.len()));
    assert_eq!(rows[0][0], 0.0);
    assert!((rows[100][0] - 1.0).abs() < 1e-9);
    for w in rows.windows(2) {
        assert!(
            (w[1][0] - w[0][0] - 0.01).abs() < 1e-9,
            "uniform time column"
        );
    }
    // Starts at rest at the origin; the step references are 1; thrust is positive.
    assert!(rows[0][1..13].iter().all(|&v| v == 0.0));
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(rows[0][col("x_ref")], 1.0);
    assert_eq!(rows[0][col("psi_ref")], 1.0);
    assert!(rows.iter().all(|r| r[col("u_z")] > 0.0));
    // It climbs: eq. 3's z points down.
    assert!(rows[100][col("z")] < 0.0);
}

#[test]
fn unknown_set_key_is_named() {
    fails_naming(&["--set", "sim.dtt=0.01"], &["dtt"]);
    fails_naming(&["--set", "reading.frame=up"], &["frame"]);
    fails_naming(&["--set", "sim.dt"], &["sim.dt"]);
}

#[test]
fn bad_values_are_named() {
    fails_naming(&["--set", "vehicle.mass=nan"], &["vehicle.mass"]);
    fails_naming(&["--set", "vehicle.mass=-1"], &["vehicle.mass"]);
    fails_naming(&["--dt", "0"], &["sim.dt"]);
    fails_naming(&["--dt=-0.001"], &["sim.dt"]);
    fails_naming(&["--dt", "NaN"], &["sim.dt"]);
    fails_naming(&["--horizon", "0.0001"], &["sim.horizon"]);
    fails_naming(&["--set", "gains.z.k11=-1"], &["gains.z.k11"]);
    // clap rejects an unknown scenario and lists the choices.
    fails_naming(&["--scenario", "spiral"], &["spiral", "circle"]);
}

#[test]
fn bad_config_files_are_named() {
    let path = tmp("bad.toml");
    std::fs::write(&path, "[vehicle]\nmas = 1.0\n").unwrap();
    fails_naming(
        &["--config", path.to_str().unwrap()],
        &["mas", path.to_str().unwrap()],
    );
    std::fs::write(&path, "[sim]\ndt = 0.001\nhorizon = 0.0001\n").unwrap();
    fails_naming(&["--config", path.to_str().unwrap()], &["sim.horizon"]);
    std::fs::write(&path, "[vehicle]\nmass = nan\n").unwrap();
    fails_naming(&["--config", path.to_str().unwrap()], &["vehicle.mass"]);
    let _ = std::fs::remove_file(&path);
    fails_naming(
        &["--config", "/nonexistent/q.toml"],
        &["/nonexistent/q.toml"],
    );
}

#[test]
fn gains_files_load_and_bad_ones_are_named() {
    let path = tmp("gains.toml");
    let p = path.to_str().unwrap();
    let good = "controller = \"lpid\"\n\
        x = { kp = 0.28, ki = 2.73e-6, kd = 0.63 }\n\
        y = { kp = 0.36, ki = 1.56e-5, kd = 0.88 }\n\
        z = { kp = 184.02, ki = 103.73, kd = 22.5 }\n\
        phi = { kp = 0.88, ki = 0.9, kd = 0.3 }\n\
        theta = { kp = 0.62, ki = 0.81, kd = 0.05 }\n\
        psi = { kp = 0.99, ki = 0.49, kd = 0.56 }\n";
    std::fs::write(&path, good).unwrap();
    let v = json(&["--gains", p, "--horizon", "5"]);
    assert_eq!(v["controller"], "lpid");
    // The same as the LPID config's own gains.
    assert_eq!(
        v,
        json(&["--config", "configs/paper-lpid.toml", "--horizon", "5"])
    );
    std::fs::write(&path, good.replace("kp = 184.02", "kp = -184.02")).unwrap();
    fails_naming(&["--gains", p], &[p, "gains.z.kp"]);
    std::fs::write(&path, good.replace("kd = 0.05", "kd = 0.05, kf = 1")).unwrap();
    fails_naming(&["--gains", p], &[p, "kf"]);
    std::fs::write(
        &path,
        good.replace("psi = { kp = 0.99, ki = 0.49, kd = 0.56 }\n", ""),
    )
    .unwrap();
    fails_naming(&["--gains", p], &[p, "psi"]);
    std::fs::write(&path, good.replace("kp = 0.88", "kp = nan")).unwrap();
    fails_naming(&["--gains", p], &[p, "gains.phi.kp"]);
    std::fs::write(&path, "controller = \"lpid\"\nx = [1, 2\n").unwrap();
    fails_naming(&["--gains", p], &[p]);
    let _ = std::fs::remove_file(&path);
    fails_naming(
        &["--gains", "/nonexistent/g.toml"],
        &["/nonexistent/g.toml"],
    );
}
