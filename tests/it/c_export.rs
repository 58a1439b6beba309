//! The exported C controller, compiled with the system C compiler and flown: the f64 plant
//! of eq. 3 (this crate's, RK4 with the simulator's compensated sums) is closed around the
//! generated `qt_step`, which runs in a small C program that reads the measurements and the
//! reference on stdin and writes its outputs on stdout (binary doubles), and the trace is
//! compared with the f64 reference run (`simulate`'s) of the same configuration.

use crate::parity::{config, rel, PAPER_AXIS_TOL, PAPER_LPID, PAPER_NLPID};
use quadtune::export::c::{HEADER, SOURCE};
use quadtune::export::{self, ControllerSpec, Language, Precision, Provenance};
use quadtune::instances::Instance;
use quadtune::model::controller::Gains;
use quadtune::model::integrator::{compensated_add, rk4_increment, trapezoid_weight};
use quadtune::model::scenario::Scenario;
use quadtune::model::{derivative, idx, Actuation, Plant, RotorStage, N_STATES};
use quadtune::sim::physics::{
    ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, RateSource,
};
use quadtune::sim::{run_with, RunCosts};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_quadtune-gpu");

/// Doubles the harness reads per sample (12 states, 4 reference values, 4 rates) and writes
/// (errors, controls, attitude set-points, thrust, torques, squared speeds, speeds, limited).
const IN: usize = 20;
const OUT: usize = 27;

/// The test program: one `qt_step` per record on stdin, its outputs on stdout.
const HARNESS: &str = r#"#include <stdio.h>
#include "qt_controller.h"

int main(void)
{
    qt_state s;
    qt_measurement m;
    qt_reference r;
    qt_output o;
    double in[20], out[27];
    int i;
    qt_init(&s);
    while (fread(in, sizeof in[0], 20, stdin) == 20) {
        for (i = 0; i < 3; i++) {
            m.position[i] = (qt_real)in[i];
            m.attitude[i] = (qt_real)in[3 + i];
            m.velocity[i] = (qt_real)in[6 + i];
            m.body_rate[i] = (qt_real)in[9 + i];
        }
        for (i = 0; i < 4; i++) {
            r.value[i] = (qt_real)in[12 + i];
            r.rate[i] = (qt_real)in[16 + i];
        }
        qt_step(&s, &m, &r, &o);
        for (i = 0; i < 6; i++) {
            out[i] = o.error[i];
            out[6 + i] = o.control[i];
        }
        out[12] = o.attitude_setpoint[0];
        out[13] = o.attitude_setpoint[1];
        out[14] = o.thrust;
        for (i = 0; i < 3; i++) {
            out[15 + i] = o.torque[i];
        }
        for (i = 0; i < 4; i++) {
            out[18 + i] = o.rotor_speed_sq[i];
            out[22 + i] = o.rotor_speed[i];
        }
        out[26] = o.limited;
        if (fwrite(out, sizeof out[0], 27, stdout) != 27 || fflush(stdout) != 0) {
            return 1;
        }
    }
    return 0;
}
"#;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("c_export-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn provenance() -> Provenance {
    Provenance {
        config: "tests/it/c_export.rs".into(),
        source: "the paper's gains".into(),
    }
}

fn spec(ph: &Physics, gains: &Gains, inst: &Instance, precision: Precision) -> ControllerSpec {
    ControllerSpec::new(
        ph,
        gains,
        std::slice::from_ref(inst),
        precision,
        provenance(),
    )
    .expect("exportable")
}

/// Writes the controller and the harness into a fresh directory and compiles them with the
/// flags the firmware build is promised to pass (the controller also with
/// `-Wdouble-promotion`: in float nothing is computed in double); returns the program.
fn compile(spec: &ControllerSpec, name: &str) -> PathBuf {
    let dir = tmp(name);
    export::write(spec, Language::C, &dir).expect("write the C");
    std::fs::write(dir.join("harness.c"), HARNESS).unwrap();
    let exe = dir.join("harness");
    let object = dir.join("qt_controller.o");
    let cc = std::env::var("CC").unwrap_or_else(|_| "gcc".into());
    let flags = [
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-O2",
    ];
    let gcc = |args: &[&std::ffi::OsStr]| {
        let out = Command::new(&cc)
            .args(flags)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("cannot run the C compiler {cc:?}: {e}"));
        assert!(
            out.status.success(),
            "{name}: {cc} rejects the generated C:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let source = dir.join(SOURCE);
    gcc(&[
        "-Wdouble-promotion".as_ref(),
        "-Wconversion".as_ref(),
        "-Wshadow".as_ref(),
        "-c".as_ref(),
        source.as_os_str(),
        "-o".as_ref(),
        object.as_os_str(),
    ]);
    let harness = dir.join("harness.c");
    gcc(&[
        harness.as_os_str(),
        object.as_os_str(),
        "-lm".as_ref(),
        "-o".as_ref(),
        exe.as_os_str(),
    ]);
    exe
}

/// One closed-loop run, sample by sample: states, errors, controls, attitude set-points.
#[derive(Default)]
struct Trace {
    x: Vec<[f64; N_STATES]>,
    error: Vec<[f64; 6]>,
    control: Vec<[f64; 6]>,
    setpoint: Vec<[f64; 2]>,
    /// Samples at which a rotor speed was out of its limits (the C's `limited`).
    limited: usize,
}

/// The f64 reference (the simulator `simulate` runs) with its costs.
fn reference(ph: &Physics, gains: &Gains, inst: &Instance) -> (Trace, RunCosts) {
    let mut tr = Trace::default();
    let costs = run_with::<f64>(ph, &gains.genome(), *inst, &mut |_, x, cs| {
        tr.x.push(*x);
        tr.error.push(cs.error);
        tr.control.push(cs.control);
        tr.setpoint.push(cs.attitude_setpoint);
    });
    (tr, costs)
}

/// The plant of eq. 3 closed around the compiled controller: every control period the
/// program gets the plant state and the reference, and its thrust and torques are held
/// over the RK4 steps up to the next one.
fn fly(exe: &Path, ph: &Physics, inst: &Instance) -> Trace {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the harness");
    let mut to = BufWriter::new(child.stdin.take().unwrap());
    let mut from = BufReader::new(child.stdout.take().unwrap());
    let dt = ph.sim.dt;
    let steps = ph.sim.steps_for(inst.scenario);
    let stride = inst.control_stride(dt);
    let plant = Plant::<f64>::new(&inst.vehicle(&ph.vehicle), &inst.wind(&ph.wind));
    let sign = ph.reading.altitude.factor();
    let p0 = inst.scenario.initial_position();
    let mut x = [0.0; N_STATES];
    (x[idx::X], x[idx::Y], x[idx::Z]) = (p0[0], p0[1], sign * p0[2]);
    let mut carry = [0.0; N_STATES];
    let mut tr = Trace::default();
    let mut held = [0.0; OUT];
    for k in 0..=steps {
        let t = k as f64 * dt;
        if k % stride == 0 {
            let rf = match inst.scenario {
                Scenario::Step => quadtune::model::scenario::Reference {
                    value: inst.step,
                    rate: [0.0; 4],
                },
                s => s.reference::<f64>(t),
            };
            let mut rec = [0.0; IN];
            rec[..N_STATES].copy_from_slice(&x);
            rec[12..16].copy_from_slice(&rf.value);
            rec[16..20].copy_from_slice(&rf.rate);
            for v in rec {
                to.write_all(&v.to_ne_bytes()).unwrap();
            }
            to.flush().unwrap();
            let mut buf = [0u8; OUT * 8];
            from.read_exact(&mut buf).expect("the harness answers");
            for (h, b) in held.iter_mut().zip(buf.chunks_exact(8)) {
                *h = f64::from_ne_bytes(b.try_into().unwrap());
            }
            tr.limited += (held[26] != 0.0) as usize;
        }
        tr.x.push(x);
        tr.error.push(held[..6].try_into().unwrap());
        tr.control.push(held[6..12].try_into().unwrap());
        tr.setpoint.push(held[12..14].try_into().unwrap());
        if k < steps {
            let a = Actuation {
                thrust: held[14],
                torque: [held[15], held[16], held[17]],
            };
            let d = rk4_increment(
                &mut |_, s: &[f64; N_STATES]| derivative(&plant, s, &a),
                t,
                &x,
                dt,
            );
            for i in 0..N_STATES {
                compensated_add(&mut x[i], &mut carry[i], d[i]);
            }
        }
    }
    drop(to);
    assert!(child.wait().unwrap().success(), "the harness failed");
    tr
}

/// ITAE and USQR of a ZOH trace by the simulator's quadrature (the composite trapezoid rule
/// over the samples), scored like the simulator's.
fn costs(ph: &Physics, inst: &Instance, tr: &Trace) -> RunCosts {
    let n = ph.sim.steps_for(inst.scenario);
    let (mut itae, mut usqr) = ([0.0; 6], [0.0; 6]);
    for (k, (e, u)) in tr.error.iter().zip(&tr.control).enumerate() {
        let t = k as f64 * ph.sim.dt;
        let w = trapezoid_weight(k as u32, n, ph.sim.dt);
        for l in 0..6 {
            itae[l] += w * t * e[l].abs();
            usqr[l] += w * u[l] * u[l];
        }
    }
    RunCosts::score(ph, itae, usqr, [0.0; 6], false, n, n)
}

/// The samples at which the controller updates (between them the simulator's errors are
/// the true state's, for the costs, and the controller's are held).
fn updates<const N: usize>(v: &[[f64; N]], stride: usize) -> Vec<[f64; N]> {
    v.iter().step_by(stride).copied().collect()
}

/// The largest difference of two series of one signal, relative to the signal's peak.
fn worst<const N: usize>(got: &[[f64; N]], want: &[[f64; N]]) -> (f64, usize) {
    assert_eq!(got.len(), want.len(), "trace lengths");
    (0..N)
        .map(|i| {
            let peak = want.iter().map(|v| v[i].abs()).fold(0.0, f64::max);
            let d = got
                .iter()
                .zip(want)
                .map(|(g, w)| (g[i] - w[i]).abs())
                .fold(0.0, f64::max);
            (if d == 0.0 { 0.0 } else { d / peak.max(1e-300) }, i)
        })
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
}

/// The C in double against the reference: every state, error, control and set-point of the
/// trace within 1e-9 of its peak (the C sees the state without the simulator's Kahan carry,
/// a difference of an ulp that the stable loop does not grow), and the costs within 1e-9.
fn assert_double(what: &str, ph: &Physics, gains: &Gains, inst: &Instance) -> Trace {
    const TOL: f64 = 1e-9;
    let sp = spec(ph, gains, inst, Precision::Double);
    let exe = compile(&sp, &what.replace([' ', '=', ','], "_"));
    let got = fly(&exe, ph, inst);
    let (want, want_costs) = reference(ph, gains, inst);
    assert!(!want_costs.diverged, "{what}: the reference diverged");
    let stride = inst.control_stride(ph.sim.dt) as usize;
    for (name, (d, i)) in [
        ("state", worst(&got.x, &want.x)),
        (
            "error",
            worst(&updates(&got.error, stride), &updates(&want.error, stride)),
        ),
        ("control", worst(&got.control, &want.control)),
        ("set-point", worst(&got.setpoint, &want.setpoint)),
    ] {
        eprintln!("{what}: {name} [{i}] worst relative difference {d:.2e}");
        assert!(
            d <= TOL,
            "{what}: {name} [{i}] differs by {d:.3e} of its peak"
        );
    }
    if inst.control_period.is_none() {
        let c = costs(ph, inst, &got);
        assert!(
            rel(c.opi, want_costs.opi) <= TOL,
            "{what}: OPI {} vs {}",
            c.opi,
            want_costs.opi
        );
        for a in 0..6 {
            assert!(
                rel(c.itae[a], want_costs.itae[a]) <= TOL,
                "{what}: ITAE[{a}]"
            );
            assert!(
                rel(c.usqr[a], want_costs.usqr[a]) <= TOL,
                "{what}: USQR[{a}]"
            );
        }
    }
    got
}

/// The C in float against the f64 reference at the f32 lanes' tolerances for the paper's
/// gains over 50 s (tests/it/parity.rs: OPI 1e-5, ITAE and USQR 1e-3 per axis), and the
/// states within 1e-4 of each one's peak.
fn assert_float(what: &str, ph: &Physics, gains: &Gains, inst: &Instance) {
    let sp = spec(ph, gains, inst, Precision::Float);
    let exe = compile(
        &sp,
        &format!("{}_float", what.replace([' ', '=', ','], "_")),
    );
    let got = fly(&exe, ph, inst);
    let (want, want_costs) = reference(ph, gains, inst);
    let (d, i) = worst(&got.x, &want.x);
    eprintln!("{what} (float): state [{i}] worst relative difference {d:.2e}");
    assert!(
        d <= 1e-4,
        "{what} (float): state [{i}] differs by {d:.3e} of its peak"
    );
    let c = costs(ph, inst, &got);
    eprintln!(
        "{what} (float): OPI {:.3e} relative",
        rel(c.opi, want_costs.opi)
    );
    crate::parity::assert_paper_run(
        &format!("{what} (float)"),
        inst.scenario,
        &c,
        &want_costs,
        |_, _| PAPER_AXIS_TOL,
    );
}

fn paper(text: &str) -> (Physics, Gains) {
    let cfg = config(text);
    (cfg.physics(), cfg.gains)
}

/// The paper's NLPID and LPID gains, on the paper's 50 s step and the circle at dt = 1 ms,
/// in double and in float.
#[test]
fn paper_gains_fly_as_simulated() {
    for text in [PAPER_NLPID, PAPER_LPID] {
        let (ph, gains) = paper(text);
        for sc in [Scenario::Step, Scenario::Circle] {
            let what = format!("{} {}", gains.kind(), sc.name());
            let inst = Instance::nominal(sc);
            assert_double(&what, &ph, &gains, &inst);
            assert_float(&what, &ph, &gains, &inst);
        }
    }
}

/// Every reading option the fixed-step controller has, one at a time (10 s of the step and
/// the circle), in double: each changes the generated code.
#[test]
fn reading_options_fly_as_simulated() {
    use quadtune::sim::physics::AltitudeSign;
    let (base, nlpid) = paper(PAPER_NLPID);
    let (_, lpid) = paper(PAPER_LPID);
    let both: &[Scenario] = &[Scenario::Step, Scenario::Circle];
    let all: &[&Gains] = &[&nlpid, &lpid];
    let nlpid_only: &[&Gains] = &[&nlpid];
    let variant = |horizon: f64, f: fn(&mut Physics)| {
        let mut p = base;
        p.sim.horizon = Some(horizon);
        f(&mut p);
        p
    };
    let variants: Vec<(&str, Physics, &[&Gains], &[Scenario])> = vec![
        // The step's and the circle's kicks drive the error difference of the paper's LPID
        // gains, and of its NLPID gains on the circle, into divergence.
        (
            "error-difference",
            variant(10.0, |p| p.reading.derivative = Derivative::ErrorDifference),
            nlpid_only,
            &[Scenario::Step],
        ),
        (
            "body-states",
            variant(10.0, |p| p.reading.rates = RateSource::BodyStates),
            all,
            both,
        ),
        (
            "exact-inverse",
            variant(10.0, |p| p.reading.outer_mixing = OuterMixing::ExactInverse),
            all,
            both,
        ),
        (
            "hover thrust",
            variant(10.0, |p| p.reading.outer_thrust = OuterThrust::Hover),
            all,
            both,
        ),
        (
            "feedforward",
            variant(10.0, |p| {
                p.reading.thrust_feedforward = true;
                p.reading.min_thrust_fraction = 0.5;
            }),
            all,
            both,
        ),
        // Positive feedback on z: 0.5 s, before the NLPID leaves the divergence bounds (the
        // LPID does within 0.25 s).
        (
            "down-literal",
            variant(0.5, |p| p.reading.altitude = AltitudeSign::DownLiteral),
            nlpid_only,
            both,
        ),
        ("dt=2ms", variant(10.0, |p| p.sim.dt = 2e-3), all, both),
    ];
    for (name, ph, kinds, scenarios) in &variants {
        for gains in *kinds {
            for &sc in *scenarios {
                let what = format!("{} {} {name}", gains.kind(), sc.name());
                assert_double(&what, ph, gains, &Instance::nominal(sc));
            }
        }
    }
}

/// With rotor limits the C clamps the rotor speeds as the simulator's rotor stage does: at
/// max_speed = 200 rad/s (thrust-to-weight 1.3) the step's climb saturates the rotors, and
/// the C's delivered thrust and torques keep the trace on the reference's.
#[test]
fn rotor_limits_fly_as_simulated() {
    let (mut ph, nlpid) = paper(PAPER_NLPID);
    ph.sim.horizon = Some(10.0);
    ph.rotors.enabled = true;
    ph.rotors.max_speed = 200.0;
    let (_, lpid) = paper(PAPER_LPID);
    for gains in [&nlpid, &lpid] {
        let what = format!("{} rotors", gains.kind());
        let tr = assert_double(&what, &ph, gains, &Instance::nominal(Scenario::Step));
        assert!(tr.limited > 0, "{what}: the limits were never reached");
        eprintln!("{what}: limited at {} samples", tr.limited);
    }
}

/// A controller period of 4 steps (`control_period`): the C called every 4 ms, its outputs
/// held in between, as the simulator holds them.
#[test]
fn control_period_flies_as_simulated() {
    let (mut ph, gains) = paper(PAPER_NLPID);
    ph.sim.horizon = Some(10.0);
    let mut inst = Instance::nominal(Scenario::Step);
    inst.control_period = Some(4e-3);
    let sp = spec(&ph, &gains, &inst, Precision::Double);
    assert_eq!(sp.period, 4e-3);
    assert_double("nlpid period 4 ms", &ph, &gains, &inst);
}

/// `every-stage` evaluates the controller inside the RK4 stages, with its integrals as ODE
/// states: no fixed-step code has it, and the refusal names the field and the allowed value.
#[test]
fn every_stage_is_refused() {
    let (mut ph, gains) = paper(PAPER_NLPID);
    ph.reading.control_update = ControlUpdate::EveryStage;
    let err = ControllerSpec::new(&ph, &gains, &[], Precision::Double, provenance())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("reading.control_update") && err.contains("\"zoh\""),
        "{err}"
    );
}

/// Instances with different control periods have no one exported period.
#[test]
fn mixed_control_periods_are_refused() {
    let (ph, gains) = paper(PAPER_NLPID);
    let a = Instance::nominal(Scenario::Step);
    let mut b = a;
    b.control_period = Some(5e-3);
    let err = ControllerSpec::new(&ph, &gains, &[a, a, b], Precision::Float, provenance())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("scenarios.instances[2].control_period"),
        "{err}"
    );
}

/// Bad gains and physics are refused with the simulator's own errors.
#[test]
fn bad_input_is_refused() {
    let (mut ph, gains) = paper(PAPER_NLPID);
    let mut g = gains.genome();
    g[9] = 0.0;
    let err = ControllerSpec::new(
        &ph,
        &Gains::from_genome(&g),
        &[],
        Precision::Double,
        provenance(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("gains.x.alpha1"), "{err}");
    ph.sim.dt = -1.0;
    let err = ControllerSpec::new(&ph, &gains, &[], Precision::Double, provenance())
        .unwrap_err()
        .to_string();
    assert!(err.contains("sim.dt"), "{err}");
}

/// The `static const` values of `text`, by name.
fn constants(text: &str) -> std::collections::HashMap<String, String> {
    text.lines()
        .filter_map(|l| l.strip_prefix("static const qt_real QT_"))
        .map(|l| {
            let (name, rest) = l.split_once(" = ").expect("name = value");
            let value = rest.split(';').next().unwrap();
            (name.to_string(), value.to_string())
        })
        .collect()
}

/// The emitted constants and gains are the simulator's values, rounded once to the
/// precision: the rotor stage's products and reciprocals, the hover thrust, the periods.
#[test]
fn emitted_constants_are_the_simulators() {
    let (mut ph, gains) = paper(PAPER_NLPID);
    ph.rotors.enabled = true;
    ph.reading.thrust_feedforward = true;
    ph.reading.derivative = Derivative::ErrorDifference;
    let inst = Instance::nominal(Scenario::Step);
    let v = ph.vehicle;
    let r = RotorStage::<f64>::new(&v, v.arm_length, &ph.rotors);
    let want = [
        ("MASS", v.mass),
        ("HOVER_THRUST", v.hover_thrust()),
        (
            "MIN_THRUST",
            ph.reading.min_thrust_fraction * v.hover_thrust(),
        ),
        ("HALF_PERIOD", 0.5 * ph.sim.dt),
        ("INV_PERIOD", 1.0 / ph.sim.dt),
        ("PI", std::f64::consts::PI),
        ("TWO_PI", std::f64::consts::TAU),
        ("B", r.b),
        ("BL", r.bl),
        ("D", r.d),
        ("INV_B", r.inv_b),
        ("INV_BL", r.inv_bl),
        ("INV_D", r.inv_d),
        ("MAX_SQ", r.max_sq),
    ];
    for precision in [Precision::Double, Precision::Float] {
        let sp = spec(&ph, &gains, &inst, precision);
        let files = export::generate(&sp, Language::C);
        let src = &files.iter().find(|(n, _)| n == SOURCE).unwrap().1;
        let got = constants(src);
        assert_eq!(got.len(), want.len(), "{got:?}");
        let parse = |s: &str| match precision {
            Precision::Double => s.parse::<f64>().unwrap(),
            Precision::Float => s.strip_suffix('f').unwrap().parse::<f32>().unwrap() as f64,
        };
        let round = |x: f64| match precision {
            Precision::Double => x,
            Precision::Float => x as f32 as f64,
        };
        for (name, value) in want {
            let lit = got.get(name).unwrap_or_else(|| panic!("QT_{name} missing"));
            assert_eq!(parse(lit), round(value), "QT_{name} = {lit}");
        }
        // The gains table: every gene, row by row.
        let table = src
            .split("qt_gains[6][12] = {")
            .nth(1)
            .and_then(|t| t.split("};").next())
            .expect("the gains table");
        let lits: Vec<f64> = table
            .lines()
            .filter_map(|l| l.trim().strip_prefix('{'))
            .flat_map(|l| {
                l.split('}')
                    .next()
                    .unwrap()
                    .split(", ")
                    .map(parse)
                    .collect::<Vec<_>>()
            })
            .collect();
        let genome: Vec<f64> = gains.genome().iter().map(|&g| round(g)).collect();
        assert_eq!(lits, genome);
    }
}

/// The files' header names the configuration, the gains' source, the period and the reading.
#[test]
fn header_names_configuration_reading_and_source() {
    let (ph, gains) = paper(PAPER_LPID);
    let mut sp = spec(
        &ph,
        &gains,
        &Instance::nominal(Scenario::Step),
        Precision::Float,
    );
    sp.provenance.source = "runs/a*/b.toml".into();
    for (name, text) in export::generate(&sp, Language::C) {
        assert!(name == HEADER || name == SOURCE);
        for needle in [
            "LPID cascade",
            "as C99 in float",
            "Configuration: tests/it/c_export.rs",
            "Gains from:    runs/a* /b.toml",
            "Period:        0.001 s",
            "outer_mixing = \"paper-eq15\"",
            "control_update = \"zoh\"",
            "[rotors]",
        ] {
            assert!(text.contains(needle), "{name} lacks {needle:?}:\n{text}");
        }
        assert!(!text.contains("double"), "{name} in float mentions double");
    }
}

fn export_cli(args: &[&str]) -> std::process::Output {
    Command::new(BIN)
        .arg("export")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run quadtune-gpu")
}

/// `quadtune-gpu export` writes both files from a gains file; bad flags and readings are
/// errors naming the flag or field.
#[test]
fn cli_writes_and_refuses() {
    let dir = tmp("cli");
    let gains = dir.join("gains.toml");
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/paper-lpid.toml"),
    )
    .unwrap();
    let table = text.split("[gains]").nth(1).expect("a [gains] table");
    std::fs::write(&gains, table).unwrap();
    let out_dir = dir.join("out");
    let g = gains.to_str().unwrap();
    let o = out_dir.to_str().unwrap();
    let out = export_cli(&[
        "--gains",
        g,
        "--lang",
        "c",
        "--out",
        o,
        "--precision",
        "float",
        "--dt",
        "0.002",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let src = std::fs::read_to_string(out_dir.join(SOURCE)).unwrap();
    assert!(src.contains("with sim.dt=0.002"), "{src}");
    assert!(src.contains("static const qt_real qt_gains[6][3]"));
    assert!(out_dir.join(HEADER).is_file());
    for (args, names) in [
        (
            vec![
                "--gains",
                g,
                "--lang",
                "c",
                "--out",
                o,
                "--set",
                "reading.control_update=every-stage",
            ],
            vec!["reading.control_update", "zoh"],
        ),
        (
            vec!["--gains", g, "--lang", "rust", "--out", o],
            vec!["--lang", "c"],
        ),
        (
            vec![
                "--gains",
                g,
                "--lang",
                "c",
                "--out",
                o,
                "--precision",
                "half",
            ],
            vec!["--precision", "float", "double"],
        ),
        (
            vec!["--gains", "no/such.toml", "--lang", "c", "--out", o],
            vec!["no/such.toml"],
        ),
        (
            vec!["--gains", g, "--lang", "c", "--out", o, "--dt", "0"],
            vec!["sim.dt"],
        ),
    ] {
        let out = export_cli(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        for n in names {
            assert!(err.contains(n), "{args:?}: stderr should name {n:?}: {err}");
        }
    }
}
