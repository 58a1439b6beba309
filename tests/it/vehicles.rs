//! Vehicle presets and files: how they are chosen and layered, their units and scaling, the
//! checks of a vehicle, and a brief tuning of each preset.

use quadtune::config::spec::{ConfigSpec, Source};
use quadtune::config::tune_section::default_bounds;
use quadtune::config::vehicles::{hover_speed, preset_names, similarity_factors, PRESETS};
use quadtune::config::{Config, TUNE_DEFAULT};
use quadtune::model::controller::{Gains, NLPID_PARAMS};
use quadtune::model::paper;
use quadtune::sim::cost::{CostWeights, Oscillation};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs the binary")
}

fn with_vehicle(vehicle: &str, set: &[&str]) -> Result<Config, quadtune::config::ConfigError> {
    ConfigSpec {
        vehicle: Some(vehicle.into()),
        set: set.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    }
    .resolve(TUNE_DEFAULT)
}

fn text(t: &str) -> Result<Config, quadtune::config::ConfigError> {
    ConfigSpec {
        source: Source::Text(t.into()),
        ..Default::default()
    }
    .resolve(TUNE_DEFAULT)
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn every_preset_resolves_and_the_paper_preset_is_the_default() {
    assert_eq!(preset_names(), ["paper", "crazyflie", "450"]);
    for name in preset_names() {
        with_vehicle(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let plain = ConfigSpec::default().resolve(TUNE_DEFAULT).unwrap();
    assert_eq!(with_vehicle("paper", &[]).unwrap(), plain);
}

#[test]
fn a_preset_in_the_file_lies_under_the_file_and_the_flag_over_it() {
    // [vehicle] preset: the file's own keys win.
    let cfg = text("[vehicle]\npreset = \"crazyflie\"\nmass = 0.03\n").unwrap();
    assert_eq!(cfg.vehicle.mass, 0.03);
    assert_eq!(cfg.vehicle.ix, 1.4e-5);
    assert!(cfg.rotors.enabled);
    // --vehicle: the preset wins over the file, --set over the preset.
    let spec = ConfigSpec {
        source: Source::Text("[vehicle]\nmass = 2.0\n[tune]\nseed = 7\n".into()),
        vehicle: Some("crazyflie".into()),
        ..Default::default()
    };
    let cfg = spec.resolve(TUNE_DEFAULT).unwrap();
    assert_eq!(cfg.vehicle.mass, 0.027);
    assert_eq!(cfg.tune.seed, 7, "keys the preset lacks stay the file's");
    let cfg = ConfigSpec {
        set: vec!["vehicle.mass=0.03".into()],
        ..spec
    }
    .resolve(TUNE_DEFAULT)
    .unwrap();
    assert_eq!(cfg.vehicle.mass, 0.03);
    // --set vehicle.preset is the flag's layering.
    let cfg = ConfigSpec {
        set: vec!["vehicle.preset=450".into(), "rotors.max_speed=1200".into()],
        ..Default::default()
    }
    .resolve(TUNE_DEFAULT)
    .unwrap();
    assert_eq!(cfg.vehicle.mass, 1.4);
    assert_eq!(cfg.rotors.max_speed, 1200.0);
}

#[test]
fn a_preset_replaces_the_gains_whole() {
    let lpid = "[gains]\ncontroller = \"lpid\"\nx = { kp = 0.3, ki = 0.0, kd = 0.6 }\n\
                y = { kp = 0.3, ki = 0.0, kd = 0.6 }\nz = { kp = 184.0, ki = 104.0, kd = 22.5 }\n\
                phi = { kp = 0.5, ki = 0.0, kd = 0.1 }\ntheta = { kp = 0.5, ki = 0.0, kd = 0.1 }\n\
                psi = { kp = 0.5, ki = 0.0, kd = 0.1 }\n";
    let cfg = ConfigSpec {
        source: Source::Text(lpid.into()),
        vehicle: Some("crazyflie".into()),
        ..Default::default()
    }
    .resolve(TUNE_DEFAULT)
    .unwrap();
    assert_eq!(cfg.gains.kind(), "nlpid");
    // Under the file, the file's gains stand.
    let cfg = text(&format!("[vehicle]\npreset = \"crazyflie\"\n{lpid}")).unwrap();
    assert_eq!(cfg.gains.kind(), "lpid");
}

#[test]
fn a_vehicle_file_is_read_relative_to_the_configuration() {
    let dir = std::env::temp_dir().join(format!("qt-vehicle-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(
        dir.join("sub/mine.toml"),
        "[vehicle]\nmass = 0.5\n[rotors]\nenabled = true\nmax_speed = 400.0\n",
    )
    .unwrap();
    let cfg_path = dir.join("sub/run.toml");
    std::fs::write(&cfg_path, "[vehicle]\npreset = \"mine.toml\"\n").unwrap();
    let cfg = Config::load(&cfg_path).unwrap();
    assert_eq!(cfg.vehicle.mass, 0.5);
    assert_eq!(cfg.rotors.max_speed, 400.0);
    // A vehicle file holds vehicle sections only.
    std::fs::write(dir.join("sub/bad.toml"), "[sim]\ndt = 0.01\n").unwrap();
    std::fs::write(&cfg_path, "[vehicle]\npreset = \"bad.toml\"\n").unwrap();
    let e = Config::load(&cfg_path).unwrap_err().to_string();
    assert!(e.contains("[sim] has no place in a vehicle file"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unknown_preset_names_the_known_ones() {
    for e in [
        with_vehicle("hexacopter", &[]).unwrap_err().to_string(),
        text("[vehicle]\npreset = \"hexacopter\"\n")
            .unwrap_err()
            .to_string(),
    ] {
        assert!(e.contains("vehicle.preset = \"hexacopter\""), "{e}");
        assert!(e.contains("(paper, crazyflie, 450)"), "{e}");
    }
    let e = text("[vehicle]\npreset = true\n").unwrap_err().to_string();
    assert!(
        e.contains("vehicle.preset = true: expected a preset name"),
        "{e}"
    );
    // A bare number names a preset as its digits.
    assert_eq!(text("[vehicle]\npreset = 450\n").unwrap().vehicle.mass, 1.4);
    let out = run(&["--vehicle", "hexacopter", "--dump-config"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("paper, crazyflie, 450"), "{err}");
}

#[test]
fn hover_beyond_the_rotor_limit_is_refused_at_the_limit() {
    let cfg = with_vehicle("crazyflie", &[]).unwrap();
    let v = cfg.vehicle;
    let hover = (v.mass * v.gravity / (4.0 * v.thrust_coeff)).sqrt();
    assert!(close(hover_speed(&v), hover, 1e-12));
    let at = |w: f64| with_vehicle("crazyflie", &[&format!("rotors.max_speed={w}")]);
    at(hover * 1.001).unwrap();
    let e = at(hover * 0.999).unwrap_err().to_string();
    assert!(
        e.starts_with("invalid config: rotors.max_speed =")
            && e.contains(&format!("outside the allowed range ({hover}, inf) rad/s"))
            && e.contains("cannot lift"),
        "{e}"
    );
    // The same by a heavier vehicle; and not while the stage is off.
    let e = with_vehicle("450", &["vehicle.mass=6"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rotors.max_speed") && e.contains("vehicle.mass = 6"),
        "{e}"
    );
    with_vehicle(
        "450",
        &[
            "vehicle.mass=6",
            "rotors.enabled=false",
            "rotors.time_constant=0",
        ],
    )
    .unwrap();
}

#[test]
fn non_positive_mass_inertia_or_arm_is_refused() {
    for key in ["mass", "ix", "iy", "iz", "arm_length", "thrust_coeff"] {
        for bad in ["0.0", "-1.0"] {
            let e = with_vehicle("450", &[&format!("vehicle.{key}={bad}")])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("vehicle.{key} = ")) && e.contains("(0, inf)"),
                "{key}={bad}: {e}"
            );
        }
    }
}

#[test]
fn preset_units_follow_their_sources() {
    // rpm to rad/s: omega = rpm 2 pi / 60, so a per-rpm^2 coefficient times (60 / (2 pi))^2.
    let per_rpm2 = (60.0 / (2.0 * std::f64::consts::PI)).powi(2);
    let cf = with_vehicle("crazyflie", &[]).unwrap();
    assert!(close(cf.vehicle.thrust_coeff, 3.16e-10 * per_rpm2, 1e-4));
    assert!(close(cf.vehicle.drag_coeff, 7.94e-12 * per_rpm2, 1e-4));
    // Full PWM through rpm = 0.2685 PWM + 4070.3.
    let full = (0.2685 * 65535.0 + 4070.3) / per_rpm2.sqrt();
    assert!(close(cf.rotors.max_speed, full, 1e-4));
    let tw = cf.rotors.thrust_to_weight(&cf.vehicle);
    assert!((2.2..2.3).contains(&tw), "{tw}");
    let q = with_vehicle("450", &[]).unwrap();
    assert!(close(q.rotors.max_speed, 1148.0 - 141.4, 1e-12));
    let tw = q.rotors.thrust_to_weight(&q.vehicle);
    assert!((3.2..3.3).contains(&tw), "{tw}");
}

#[test]
fn presets_carry_the_similarity_scaling_of_their_vehicle() {
    let base = Config::default();
    let osc = Oscillation::default();
    let cost = CostWeights::default().as_array();
    let paper_genome = paper::nlpid_gains().genome();
    for name in preset_names() {
        let cfg = with_vehicle(name, &[]).unwrap();
        let f = similarity_factors(&cfg.vehicle);
        assert_eq!(f[0], 1.0);
        assert_eq!(f[1], 1.0);
        let t = cfg.tune.bounds_scale;
        for l in 0..6 {
            assert!(close(t[l], f[l], 1e-5), "{name} bounds_scale[{l}]");
            assert!(close(
                cfg.oscillation.tolerance[l],
                osc.tolerance[l] * f[l],
                1e-5
            ));
            let c = cfg.cost.as_array()[l];
            assert!(close(c.usqr_norm, cost[l].usqr_norm * f[l] * f[l], 1e-5));
            assert_eq!(c.itae_norm, cost[l].itae_norm);
            assert_eq!(c.axis_weight, cost[l].axis_weight);
        }
        let Gains::Nlpid(_) = cfg.gains else {
            panic!("{name}: NLPID gains")
        };
        let genome = cfg.gains.genome();
        for (i, (&g, &p)) in genome.iter().zip(&paper_genome).enumerate() {
            let (l, param) = (i / 12, NLPID_PARAMS[i % 12]);
            let want = if param.starts_with('k') { p * f[l] } else { p };
            assert!(
                close(g, want, 1e-5),
                "{name} gene {i} ({param}): {g} vs {want}"
            );
        }
        // The built-in bounds of the gains scale; mu, alpha and explicit bounds do not.
        let genes = cfg.tune.genes();
        let z_k11 = genes.iter().find(|g| g.name == "z.k11").unwrap();
        let dz = default_bounds(cfg.tune.controller, "z", "k11");
        assert_eq!([z_k11.lo, z_k11.hi], [dz[0] * t[2], dz[1] * t[2]]);
        let phi_mu = genes.iter().find(|g| g.name == "phi.mu1").unwrap();
        let dm = default_bounds(cfg.tune.controller, "phi", "mu1");
        assert_eq!([phi_mu.lo, phi_mu.hi], dm);
        let given = with_vehicle(name, &["tune.bounds.z.k11=[0.0, 3.0]"]).unwrap();
        let g = given.tune.genes();
        let z = g.iter().find(|g| g.name == "z.k11").unwrap();
        assert_eq!([z.lo, z.hi], [0.0, 3.0]);
    }
    assert_eq!(base.tune.bounds_scale, [1.0; 6]);
}

#[test]
fn bounds_scale_is_checked() {
    let e = with_vehicle(
        "paper",
        &["tune.bounds_scale=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0]"],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("tune.bounds_scale[2] = 0 is outside the allowed range (0, inf)"),
        "{e}"
    );
}

#[test]
fn every_preset_file_is_the_built_in_one() {
    for (name, t) in PRESETS {
        let path = format!(
            "{}/configs/vehicles/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), t, "{path}");
    }
}

#[test]
fn info_prints_the_hover_speed_against_the_rotor_limit() {
    let out = run(&["info", "--backend", "cpu", "--vehicle", "crazyflie"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("1515.9 rad/s per rotor"), "{s}");
    assert!(s.contains("rotors.max_speed = 2268.9 rad/s"), "{s}");
    assert!(s.contains("thrust-to-weight 2.240"), "{s}");
}

#[test]
fn a_brief_tuning_of_each_preset_settles_every_loop() {
    for name in ["crazyflie", "450"] {
        let dir = std::env::temp_dir().join(format!("qt-vtune-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = run(&[
            "--vehicle",
            name,
            "--population",
            "64",
            "--generations",
            "10",
            "--time-budget",
            "0",
            "--backend",
            "cpu",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["best_diverged"], false, "{name}: {summary}");
        // The flyable score is the OPI alone when no loop is left oscillating.
        let (score, opi) = (
            summary["best_score"].as_f64().unwrap(),
            summary["best_opi"].as_f64().unwrap(),
        );
        assert!(close(score, opi, 1e-12), "{name}: {summary}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// On the command line a preset named by a number is the preset, bare or quoted, as
/// `--vehicle 450` is; a number's field still wants a number.
#[test]
fn a_numeric_preset_name_on_the_command_line_is_the_preset() {
    let info = |args: &[&str]| {
        let out = run(&[&["info", "--backend", "cpu"], args].concat());
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let want = info(&["--vehicle", "450"]);
    assert!(want.contains("557.4 rad/s per rotor"), "{want}");
    assert_eq!(info(&["--set", "vehicle.preset=450"]), want);
    assert_eq!(info(&["--set", "vehicle.preset=\"450\""]), want);
    let out = run(&["info", "--backend", "cpu", "--set", "vehicle.preset=4.5"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("vehicle.preset = 4.5") && err.contains("paper, crazyflie, 450"),
        "{err}"
    );
    let out = run(&["info", "--backend", "cpu", "--set", "vehicle.mass=\"1.4\""]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("vehicle.mass") && err.contains("expected f64"),
        "{err}"
    );
}
