//! `[scenarios]`: explicit and sampled scenario sets, their validation, and the shipped
//! robust configs.

use quadtune::config::{Config, ConfigError};
use quadtune::instances::sample::SampleSpec;
use quadtune::instances::Instance;
use quadtune::model::scenario::Scenario;
use std::path::Path;

const SAMPLED: &str = r#"
[sim]
dt = 0.002
horizon = 15.0

[scenarios.sample]
count = 40
seed = 7
scenarios = ["step", "circle"]
mass_factor = [0.8, 1.2]
inertia_factor = [0.7, 1.3]
arm_factor = [0.9, 1.1]
wind_force = 1.0
wind_torque = 0.01
noise = { position = 0.01, angle = 0.002, velocity = 0.02, rate = 0.005 }
initial_offset = { position = [-0.1, 0.2], rate = [-0.05, 0.0] }
gust = { amplitude = [0.5, 1.5], start = [1.0, 5.0], length = [0.5, 2.0] }
control_period = 0.004

[scenarios.sample.turbulence]
sigma = [1.0, 1.0, 0.5]
length = [60.0, 60.0, 10.0]
airspeed = 5.0
drag = 0.25
"#;

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml_str(text, "(test)")
}

fn err_naming(text: &str, names: &[&str]) -> String {
    let e = parse(text)
        .expect_err("config should be rejected")
        .to_string();
    for n in names {
        assert!(e.contains(n), "error '{e}' should name '{n}'");
    }
    e
}

fn spec(cfg: &Config) -> &SampleSpec {
    cfg.scenarios.as_ref().unwrap().sample.as_ref().unwrap()
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn within(v: f64, r: [f64; 2]) -> bool {
    v >= r[0] && v <= r[1]
}

#[test]
fn same_seed_gives_the_same_set_and_another_seed_another() {
    let a = parse(SAMPLED).unwrap().instances();
    let b = parse(SAMPLED).unwrap().instances();
    assert_eq!(a.len(), 40);
    assert_eq!(a, b);
    let c = parse(&SAMPLED.replace("seed = 7", "seed = 8"))
        .unwrap()
        .instances();
    assert_eq!(c.len(), 40);
    for (x, y) in a.iter().zip(&c) {
        assert_ne!(x.mass_factor, y.mass_factor);
        assert_ne!(x.seed, y.seed);
        assert_ne!(x.wind_force, y.wind_force);
    }
    // Each instance has its own noise key.
    let mut seeds: Vec<u64> = a.iter().map(|i| i.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds.len(), a.len());
    // A larger count extends the set: instance i depends on (seed, i) only.
    let longer = parse(&SAMPLED.replace("count = 40", "count = 50"))
        .unwrap()
        .instances();
    assert_eq!(&longer[..40], &a[..]);
}

#[test]
fn every_sampled_value_lies_in_its_range() {
    let cfg = parse(SAMPLED).unwrap();
    let s = spec(&cfg).clone();
    let set = cfg.instances();
    let (mut lo_mass, mut hi_mass) = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, inst) in set.iter().enumerate() {
        assert_eq!(inst.scenario, [Scenario::Step, Scenario::Circle][i % 2]);
        assert!(within(inst.mass_factor, s.mass_factor), "{inst:?}");
        lo_mass = lo_mass.min(inst.mass_factor);
        hi_mass = hi_mass.max(inst.mass_factor);
        for f in inst.inertia_factor {
            assert!(within(f, s.inertia_factor));
        }
        assert!(within(inst.arm_factor, s.arm_factor));
        assert!(norm(&inst.wind_force) <= 1.0 + 1e-12);
        assert!(norm(&inst.wind_torque) <= 0.01 + 1e-12);
        let g = inst.gust.expect("every instance has a gust");
        assert!(within(g.amplitude, [0.5, 1.5]));
        assert!(within(g.start, [1.0, 5.0]));
        assert!(within(g.length, [0.5, 2.0]));
        assert!((norm(&g.direction) - 1.0).abs() < 1e-12);
        assert_eq!(inst.turbulence, s.turbulence);
        assert_eq!(
            inst.noise,
            [0.01, 0.01, 0.01, 0.002, 0.002, 0.002, 0.02, 0.02, 0.02, 0.005, 0.005, 0.005]
        );
        for k in 0..3 {
            assert!(within(inst.initial_offset[k], [-0.1, 0.2]));
            assert_eq!(inst.initial_offset[3 + k], 0.0);
            assert_eq!(inst.initial_offset[6 + k], 0.0);
            assert!(within(inst.initial_offset[9 + k], [-0.05, 0.0]));
        }
        assert_eq!(inst.control_period, Some(0.004));
        assert_eq!(inst.control_stride(0.002), 2);
    }
    // The draws spread over the range (40 uniform draws: the extremes are near the ends).
    assert!(lo_mass < 0.85 && hi_mass > 1.15, "{lo_mass} {hi_mass}");
    // Wind directions are not all alike: some force has each sign on each axis.
    for k in 0..3 {
        assert!(set.iter().any(|i| i.wind_force[k] > 0.0));
        assert!(set.iter().any(|i| i.wind_force[k] < 0.0));
    }
}

#[test]
fn bad_ranges_are_named() {
    let swap = SAMPLED.replace("mass_factor = [0.8, 1.2]", "mass_factor = [1.2, 0.8]");
    err_naming(
        &swap,
        &["scenarios.sample.mass_factor", "lo <= hi", "[0.1, 10]"],
    );
    let big = SAMPLED.replace(
        "inertia_factor = [0.7, 1.3]",
        "inertia_factor = [0.7, 11.0]",
    );
    err_naming(&big, &["scenarios.sample.inertia_factor", "[0.1, 10]"]);
    let small = SAMPLED.replace("arm_factor = [0.9, 1.1]", "arm_factor = [0.05, 1.1]");
    err_naming(&small, &["scenarios.sample.arm_factor", "[0.1, 10]"]);
    let neg = SAMPLED.replace("wind_force = 1.0", "wind_force = -1.0");
    err_naming(&neg, &["scenarios.sample.wind_force", "[0, inf)"]);
    let neg = SAMPLED.replace("angle = 0.002", "angle = -0.002");
    err_naming(&neg, &["scenarios.sample.noise.angle", "[0, inf)"]);
    let gust = SAMPLED.replace("length = [0.5, 2.0]", "length = [0.0, 2.0]");
    err_naming(&gust, &["scenarios.sample.gust.length", "(0, inf)"]);
    let gust = SAMPLED.replace("start = [1.0, 5.0]", "start = [5.0, 1.0]");
    err_naming(&gust, &["scenarios.sample.gust.start", "lo <= hi"]);
    let off = SAMPLED.replace("position = [-0.1, 0.2]", "position = [0.2, -0.1]");
    err_naming(
        &off,
        &["scenarios.sample.initial_offset.position", "lo <= hi"],
    );
    err_naming(
        &SAMPLED.replace("count = 40", "count = 0"),
        &["scenarios.sample.count", "[1, 65536]"],
    );
    // Instance-level checks name the instance.
    let period = SAMPLED.replace("control_period = 0.004", "control_period = 0.003");
    err_naming(
        &period,
        &["scenarios.sample (instance 0).control_period", "multiple"],
    );
    let turb = SAMPLED.replace("airspeed = 5.0", "airspeed = 0.0");
    err_naming(&turb, &["turbulence.airspeed", "(0, inf)"]);
    err_naming(
        &SAMPLED.replace("count = 40", "count = 40\nmass = 3"),
        &["unknown field", "mass"],
    );
}

#[test]
fn explicit_lists_load_and_bad_members_are_named() {
    let text = r#"
[sim]
dt = 0.001
[[scenarios.instances]]
scenario = "step"
step = [0.5, 0.0, 2.0, 0.0]
mass_factor = 1.1
wind_force = [0.3, 0.0, 0.0]
seed = 3
[[scenarios.instances]]
scenario = "helix"
"#;
    let cfg = parse(text).unwrap();
    let set = cfg.instances();
    assert_eq!(set.len(), 2);
    assert_eq!(set[0].step, [0.5, 0.0, 2.0, 0.0]);
    assert_eq!(set[0].mass_factor, 1.1);
    assert_eq!(set[0].seed, 3);
    assert_eq!(set[1], Instance::nominal(Scenario::Helix));
    err_naming(
        &text.replace("mass_factor = 1.1", "mass_factor = 20.0"),
        &["scenarios.instances[0].mass_factor", "[0.1, 10]"],
    );
    err_naming(
        &text.replace(
            "scenario = \"helix\"",
            "scenario = \"helix\"\nnoise = [-1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]",
        ),
        &["scenarios.instances[1].noise[0]"],
    );
    // Both forms, or neither, are errors.
    let both = format!("{text}\n[scenarios.sample]\ncount = 2\nseed = 1\n");
    err_naming(
        &both,
        &["scenarios.instances", "scenarios.sample", "one of them"],
    );
    err_naming("[scenarios]\n", &["[scenarios] is empty"]);
}

#[test]
fn without_a_set_the_nominal_instances_of_tune_scenarios_and_with_both_an_error() {
    let cfg = parse("[tune]\nscenarios = [\"step\", \"circle\"]\n").unwrap();
    assert_eq!(
        cfg.instances(),
        Instance::nominal_set(&[Scenario::Step, Scenario::Circle])
    );
    let both = format!("{SAMPLED}\n[tune]\nscenarios = [\"circle\"]\n");
    err_naming(&both, &["tune.scenarios", "[scenarios]", "both"]);
}

#[test]
fn overrides_and_dump_reach_the_set() {
    let cfg = parse(SAMPLED).unwrap();
    let o = cfg
        .with_overrides(&[
            "scenarios.sample.seed=8".into(),
            "scenarios.sample.count=5".into(),
        ])
        .unwrap();
    assert_eq!(spec(&o).seed, 8);
    assert_eq!(o.instances().len(), 5);
    let e = cfg
        .with_overrides(&["scenarios.sample.mass_factor=[2.0, 1.0]".into()])
        .expect_err("swapped range")
        .to_string();
    assert!(e.contains("scenarios.sample.mass_factor"), "{e}");
    // --dump-config round-trips (the set is kept; no set, no [scenarios] table).
    let back = parse(&cfg.to_toml()).unwrap();
    assert_eq!(back, cfg);
    assert_eq!(back.instances(), cfg.instances());
    assert!(!Config::default().to_toml().contains("[scenarios"));
}

fn load(name: &str) -> Config {
    Config::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn robust_configs_differ_only_in_the_seed() {
    let train = load("robust.toml");
    let held = load("robust-heldout.toml");
    let default = load("default.toml");
    let (ts, hs) = (spec(&train), spec(&held));
    assert_eq!(ts.count, 64);
    assert_ne!(ts.seed, hs.seed);
    // Same ranges: equal once the seed is the same.
    let mut same = held.clone();
    same.scenarios
        .as_mut()
        .unwrap()
        .sample
        .as_mut()
        .unwrap()
        .seed = ts.seed;
    assert_eq!(same, train);
    assert_eq!(same.instances(), train.instances());
    // ... and the drawn values differ.
    let (a, b) = (train.instances(), held.instances());
    assert_eq!(a.len(), 64);
    assert!(a
        .iter()
        .zip(&b)
        .all(|(x, y)| x.mass_factor != y.mass_factor && x.seed != y.seed));
    // The robust set's ranges, and the rest as in configs/default.toml.
    assert_eq!(ts.mass_factor, [0.8, 1.2]);
    assert_eq!(ts.inertia_factor, [0.8, 1.2]);
    assert_eq!(ts.wind_force, 1.0);
    assert!(ts.turbulence.is_some());
    assert!(ts.noise.position > 0.0 && ts.noise.angle > 0.0);
    assert!(train.rotors.enabled);
    assert_eq!(train.sim, default.sim);
    // The robust configs aggregate by CVaR; the rest of [tune] is the default one.
    assert_eq!(
        train.tune,
        quadtune::config::tune_section::TuneConfig {
            aggregate: quadtune::instances::aggregate::Aggregate::Cvar,
            ..default.tune.clone()
        }
    );
    assert_eq!(train.vehicle, default.vehicle);
    assert_eq!(train.reading, default.reading);
    assert_eq!(train.cost, default.cost);
    assert_eq!(train.gains, default.gains);
}
