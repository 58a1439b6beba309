//! `check --margins` end to end: the table, the bounds' exit status, the JSON, bad options.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_quadtune-gpu");

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(BIN)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const SHORT: [&str; 5] = ["check", "--margins", "--dt", "0.002", "--horizon=15"];

fn with(extra: &[&'static str]) -> Vec<&'static str> {
    let mut v = SHORT.to_vec();
    v.extend_from_slice(extra);
    v
}

/// Without bounds: both paper controllers' tables, exit 0; an impossible bound: exit 1 with
/// the margins below it named; --json carries the table.
#[test]
fn check_margins_prints_the_table_and_checks_the_bounds() {
    let (code, out, err) = run(&SHORT);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert_eq!(out.matches("margins by simulation").count(), 2, "{out}");
    for l in ["x ", "y ", "z ", "phi ", "theta ", "psi "] {
        assert_eq!(
            out.lines().filter(|s| s.starts_with(l)).count(),
            4,
            "{l}: a Hurwitz and a margin row per controller\n{out}"
        );
    }
    let (code, out, _) = run(&with(&["--min-gain-db", "30", "--min-delay-ms", "5"]));
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("below bound: x: gain margin up"), "{out}");
    assert!(
        !out.contains("delay margin"),
        "every delay margin is above 5 ms: {out}"
    );
    let (code, out, _) = run(&with(&["--json"]));
    assert_eq!(code, Some(0));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let loops = v[1]["margins"]["loops"].as_array().unwrap();
    assert_eq!(loops.len(), 6);
    assert_eq!(loops[3]["loop"], "phi");
    for k in [
        "gain_up",
        "gain_down",
        "gain_up_db",
        "gain_down_db",
        "delay_ms",
    ] {
        assert!(loops[0][k].is_f64(), "{k}: {}", loops[0]);
    }
    assert!(v[1]["margins"]["criterion"]
        .as_str()
        .unwrap()
        .contains("settles"));
}

/// Bad options: exit 2 with the option and its range named.
#[test]
fn check_margins_refuses_bad_options() {
    for (extra, want) in [
        (
            vec!["--gain-range", "1.5,10"],
            "margins.gain_range = [1.5, 10] must bracket 1",
        ),
        (
            vec!["--max-delay-ms", "-5"],
            "margins.max_delay_ms = -5 is outside the allowed range [0, 2046] ms",
        ),
        (
            vec!["--min-delay-ms", "-1"],
            "--min-delay-ms = -1 is outside the allowed range (0, inf)",
        ),
    ] {
        let (code, out, err) = run(&with(&extra));
        assert_eq!(code, Some(2), "{extra:?}: {out}\n{err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    let (code, _, err) = run(&["check", "--min-gain-db", "6"]);
    assert_eq!(code, Some(2), "a bound needs --margins: {err}");
}

/// `--backend gpu` flies the candidates on the WGSL kernel: the same table as the lanes' to
/// the search's resolution (0.5 dB, one 2 ms controller period).
#[test]
fn check_margins_on_the_gpu_backend() {
    if crate::support::test_context("check_margins_on_the_gpu_backend").is_none() {
        return;
    }
    let json = |backend: &'static str| {
        let (code, out, err) = run(&with(&["--json", "--backend", backend]));
        assert_eq!(code, Some(0), "{backend}: {out}\n{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v
    };
    let (gpu, cpu) = (json("gpu"), json("cpu"));
    for c in 0..2 {
        let (g, l) = (&gpu[c]["margins"]["loops"], &cpu[c]["margins"]["loops"]);
        for i in 0..6 {
            let d = |k: &str| (g[i][k].as_f64().unwrap() - l[i][k].as_f64().unwrap()).abs();
            assert!(
                d("gain_up_db") < 0.5 && d("gain_down_db") < 0.5,
                "{}\n{}",
                g[i],
                l[i]
            );
            assert!(d("delay_ms") <= 2.0 + 1e-9, "{}\n{}", g[i], l[i]);
        }
    }
}
