//! Configuration parsing, validation and `--set` overrides: the paper's configs load, and every
//! malformed input is an error that names the field at fault.

use quadtune::config::{Config, ConfigError};
use quadtune::model::controller::Gains;
use quadtune::model::paper;
use quadtune::sim::physics::{AltitudeSign, OuterMixing};

const NLPID: &str = include_str!("../../configs/paper-nlpid.toml");
const LPID: &str = include_str!("../../configs/paper-lpid.toml");

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml_str(text, "test.toml")
}

/// The config error's message, which must mention every one of `names`.
fn err_naming(r: Result<Config, ConfigError>, names: &[&str]) -> String {
    let e = match r {
        Ok(_) => panic!("expected an error naming {names:?}, got a config"),
        Err(e) => e.to_string(),
    };
    for n in names {
        assert!(e.contains(n), "error should name {n:?}: {e}");
    }
    e
}

fn nlpid() -> Config {
    parse(NLPID).unwrap()
}

#[test]
fn paper_configs_load_with_tables_4_and_5() {
    let n = nlpid();
    assert_eq!(n.gains, paper::nlpid_gains());
    assert_eq!(n.gains.kind(), "nlpid");
    let l = parse(LPID).unwrap();
    assert_eq!(l.gains, paper::lpid_gains());
    // Spot checks straight from the paper's tables.
    match n.gains {
        Gains::Nlpid(g) => {
            assert_eq!(
                (g.z.k11, g.z.k12, g.z.k31, g.z.k32),
                (27.5, 8.76, 18.49, 10.02)
            );
            assert_eq!((g.theta.mu2, g.psi.alpha3, g.x.k31), (1.43, 0.92, 1.81e-6));
        }
        _ => panic!("nlpid config gave {:?}", n.gains.kind()),
    }
    match l.gains {
        Gains::Lpid(g) => {
            assert_eq!((g.z.kp, g.z.ki, g.z.kd), (184.02, 103.73, 22.5));
            assert_eq!((g.x.kp, g.x.ki, g.x.kd), (0.28, 2.73e-6, 0.63));
        }
        _ => panic!("lpid config gave {:?}", l.gains.kind()),
    }
    // Both use Table 2, dt = 1 ms, the paper's OPI weights and the default reading.
    for c in [&n, &l] {
        let p = c.physics();
        assert_eq!(p.vehicle.mass, 0.964);
        assert_eq!(p.vehicle.ix, 8.5532e-3);
        assert_eq!(p.sim.dt, 1e-3);
        assert_eq!(p.reading, Config::default().reading);
        assert_eq!(p.reading.altitude, AltitudeSign::Up);
        assert_eq!(p.cost.z.usqr_norm, 4500.0);
        assert_eq!((p.cost.x.itae_weight, p.cost.x.usqr_weight), (0.6, 0.4));
        assert_eq!(p.cost.psi.axis_weight, 0.25);
        assert_eq!(p.cost.phi.axis_weight, 0.0);
    }
}

#[test]
fn config_round_trips_through_toml() {
    let c = nlpid();
    let again = parse(&c.to_toml()).unwrap();
    assert_eq!(again, c);
}

#[test]
fn unknown_fields_are_named() {
    err_naming(parse("[vehicle]\nmas = 1.0\n"), &["mas"]);
    err_naming(parse("[reading]\naltitud = \"up\"\n"), &["altitud"]);
    err_naming(parse("[simulation]\ndt = 0.001\n"), &["simulation"]);
    err_naming(parse("[sim]\ndt = 0.001\nhorizont = 3.0\n"), &["horizont"]);
    err_naming(parse("[cost.z]\nitae_weight = 0.6\nusqr_weight = 0.4\naxis_weight = 0.25\nitae_norm = 1.0\nusqr_norm = 4500.0\nextra = 1\n"), &["extra"]);
    // Inside a gains table.
    let bad = NLPID.replace("k11 = 27.5,", "k11 = 27.5, k13 = 1.0,");
    err_naming(parse(&bad), &["k13"]);
}

#[test]
fn bad_enum_values_are_named() {
    err_naming(parse("[reading]\naltitude = \"sideways\"\n"), &["sideways"]);
    err_naming(parse("[sim]\nscenario = \"spiral\"\n"), &["spiral"]);
}

#[test]
fn negative_or_zero_physical_parameters_are_named() {
    err_naming(parse("[vehicle]\nmass = -0.964\n"), &["vehicle.mass"]);
    err_naming(parse("[vehicle]\nmass = 0.0\n"), &["vehicle.mass"]);
    err_naming(parse("[vehicle]\niz = -1e-2\n"), &["vehicle.iz"]);
    err_naming(
        parse("[vehicle]\narm_length = 0\n"),
        &["vehicle.arm_length"],
    );
    err_naming(parse("[vehicle]\ngravity = -9.81\n"), &["vehicle.gravity"]);
}

#[test]
fn non_positive_dt_is_named() {
    for dt in ["0.0", "-0.001", "-1e-9"] {
        err_naming(parse(&format!("[sim]\ndt = {dt}\n")), &["sim.dt"]);
    }
}

#[test]
fn nan_and_infinity_are_named() {
    err_naming(parse("[vehicle]\nmass = nan\n"), &["vehicle.mass"]);
    err_naming(parse("[sim]\ndt = nan\n"), &["sim.dt"]);
    err_naming(parse("[sim]\nhorizon = nan\n"), &["sim.horizon"]);
    err_naming(parse("[vehicle]\nix = inf\n"), &["vehicle.ix"]);
    err_naming(
        parse("[wind]\nforce = [0.0, nan, 0.0]\n"),
        &["wind.force[1]"],
    );
    err_naming(
        parse("[divergence]\npenalty = inf\n"),
        &["divergence.penalty"],
    );
    err_naming(
        parse("[cost.x]\nitae_weight = nan\nusqr_weight = 0.4\naxis_weight = 0.25\nitae_norm = 1.0\nusqr_norm = 1.0\n"),
        &["cost.x.itae_weight"],
    );
    let bad = NLPID.replace("mu2 = 0.36, mu3 = 0.98", "mu2 = nan, mu3 = 0.98");
    err_naming(parse(&bad), &["gains.z.mu2"]);
}

#[test]
fn horizon_shorter_than_dt_is_named() {
    err_naming(
        parse("[sim]\ndt = 0.001\nhorizon = 0.0005\n"),
        &["sim.horizon"],
    );
    err_naming(parse("[sim]\nhorizon = 0.0\n"), &["sim.horizon"]);
    err_naming(parse("[sim]\nhorizon = -5.0\n"), &["sim.horizon"]);
    // A horizon of exactly one step is allowed.
    let c = parse("[sim]\ndt = 0.01\nhorizon = 0.01\n").unwrap();
    assert_eq!(c.sim.steps_for(c.sim.scenario), 1);
}

#[test]
fn bad_gains_are_named() {
    let bad = NLPID.replace("k11 = 0.77", "k11 = -0.77");
    err_naming(parse(&bad), &["gains.phi.k11"]);
    let bad = NLPID.replace("alpha1 = 0.98", "alpha1 = 0.0");
    err_naming(parse(&bad), &["gains.psi.alpha1"]);
    let bad = LPID.replace("ki = 103.73", "ki = -103.73");
    err_naming(parse(&bad), &["gains.z.ki"]);
    // A loop missing a parameter, a missing loop, an unknown controller.
    let bad = NLPID.replace("k32 = 10.02,", "");
    err_naming(parse(&bad), &["k32"]);
    let bad: String = LPID
        .lines()
        .filter(|l| !l.starts_with("theta"))
        .collect::<Vec<_>>()
        .join("\n");
    err_naming(parse(&bad), &["theta"]);
    let bad = LPID.replace("controller = \"lpid\"", "controller = \"pid\"");
    err_naming(parse(&bad), &["pid"]);
}

#[test]
fn overrides_apply_any_field() {
    let c = nlpid()
        .with_overrides(&[
            "sim.dt=0.002".into(),
            "sim.horizon=3".into(),
            "reading.altitude=down-literal".into(),
            "reading.outer_mixing=\"exact-inverse\"".into(),
            "vehicle.mass=1.5".into(),
            "gains.z.k11=30.0".into(),
            "cost.z.usqr_norm=1000".into(),
        ])
        .unwrap();
    assert_eq!(c.sim.dt, 0.002);
    assert_eq!(c.sim.horizon, Some(3.0));
    assert_eq!(c.reading.altitude, AltitudeSign::DownLiteral);
    assert_eq!(c.reading.outer_mixing, OuterMixing::ExactInverse);
    assert_eq!(c.vehicle.mass, 1.5);
    assert_eq!(c.cost.z.usqr_norm, 1000.0);
    match c.gains {
        Gains::Nlpid(g) => assert_eq!(g.z.k11, 30.0),
        _ => panic!("controller changed"),
    }
    // Later overrides win; no overrides is the identity.
    let c = nlpid()
        .with_overrides(&["sim.dt=0.002".into(), "sim.dt=0.005".into()])
        .unwrap();
    assert_eq!(c.sim.dt, 0.005);
    assert_eq!(nlpid().with_overrides(&[]).unwrap(), nlpid());
}

#[test]
fn overrides_with_unknown_keys_are_named() {
    err_naming(nlpid().with_overrides(&["sim.dtt=0.01".into()]), &["dtt"]);
    err_naming(nlpid().with_overrides(&["vehicle.mas=1".into()]), &["mas"]);
    err_naming(nlpid().with_overrides(&["wibble=1".into()]), &["wibble"]);
    err_naming(nlpid().with_overrides(&["gains.z.k99=1".into()]), &["k99"]);
    // A key through a non-table, and a missing '='.
    err_naming(nlpid().with_overrides(&["sim.dt.x=1".into()]), &["sim.dt"]);
    err_naming(
        nlpid().with_overrides(&["sim.dt".into()]),
        &["sim.dt", "key=value"],
    );
}

#[test]
fn overrides_are_validated() {
    err_naming(nlpid().with_overrides(&["sim.dt=nan".into()]), &["sim.dt"]);
    err_naming(nlpid().with_overrides(&["sim.dt=0".into()]), &["sim.dt"]);
    err_naming(
        nlpid().with_overrides(&["vehicle.mass=nan".into()]),
        &["vehicle.mass"],
    );
    err_naming(
        nlpid().with_overrides(&["vehicle.mass=-1".into()]),
        &["vehicle.mass"],
    );
    err_naming(
        nlpid().with_overrides(&["sim.horizon=0.0001".into()]),
        &["sim.horizon"],
    );
    err_naming(
        nlpid().with_overrides(&["gains.x.k21=-inf".into()]),
        &["gains.x.k21"],
    );
    err_naming(
        nlpid().with_overrides(&["reading.altitude=sideways".into()]),
        &["sideways"],
    );
    // A string where a number belongs names the field's value.
    err_naming(
        nlpid().with_overrides(&["vehicle.mass=heavy".into()]),
        &["heavy"],
    );
}
