//! The step-response characteristics (`sim::response`): the f64 reference against a direct
//! computation from `simulate --csv`'s trace and from the analysis trace, the f32 lanes and
//! the GPU kernel (shaders/response.wgsl, runs split over several dispatches) against the
//! reference on random valid gains, the rotor-saturated share, the accumulators switched off
//! (`Physics::response_off`), the errors of a bad definition, and the feasible/infeasible
//! verdict of a specification on every path.

use crate::parity::*;
use crate::support::{split_runs, test_context};
use quadtune::analysis::analyse;
use quadtune::config::requirements::{AxisBounds, Measured, Requirements, RotorBounds, Verdict};
use quadtune::evaluator::{Evaluator, GpuEvaluator, GpuOptions, LanesEvaluator};
use quadtune::instances::aggregate::Aggregate;
use quadtune::instances::Instance;
use quadtune::model::scenario::Scenario;
use quadtune::model::RotorStage;
use quadtune::sim::cost::AXES;
use quadtune::sim::physics::Physics;
use quadtune::sim::response::{AxisResponse, ResponseDefinition, RESPONSE_AXES, RESPONSE_LOOPS};
use quadtune::sim::{run_with, RunCosts};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::process::Command;

/// The characteristics computed directly from a whole series (no accumulator): the
/// definitions of the module doc of `sim::response`, written out on arrays.
struct Direct {
    rise_s: Option<f64>,
    settle_s: Option<f64>,
    overshoot_pct: f64,
    undershoot_pct: f64,
    peak: f64,
    peak_s: f64,
    final_error: f64,
    max_error: f64,
    rms_error: f64,
}

fn direct(def: &ResponseDefinition, t: &[f64], e: &[f64]) -> Direct {
    let e0 = e[0];
    let f: Vec<f64> = e.iter().map(|v| 1.0 - v / e0).collect();
    let crossing = |level: f64| {
        (1..f.len())
            .find(|&k| f[k - 1] < level && f[k] >= level)
            .map(|k| t[k - 1] + (t[k] - t[k - 1]) * (level - f[k - 1]) / (f[k] - f[k - 1]))
    };
    let [lo, hi] = def.rise_levels;
    let rise_s = crossing(lo).zip(crossing(hi)).map(|(a, b)| b - a);
    let settle_s = match f.iter().rposition(|v| (v - 1.0).abs() > def.settling_band) {
        None => Some(t[0]),
        Some(k) if k + 1 < f.len() => Some(t[k + 1]),
        Some(_) => None,
    };
    let (mut kp, mut low) = (0, f64::INFINITY);
    for (k, &v) in f.iter().enumerate() {
        if v > f[kp] {
            kp = k;
        }
        low = low.min(v);
    }
    Direct {
        rise_s,
        settle_s,
        overshoot_pct: (100.0 * (f[kp] - 1.0)).max(0.0),
        undershoot_pct: (-100.0 * low).max(0.0),
        peak: f[kp],
        peak_s: t[kp],
        final_error: e.last().unwrap().abs(),
        max_error: e.iter().fold(0.0, |m, v| m.max(v.abs())),
        rms_error: (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt(),
    }
}

fn close(what: &str, got: f64, want: f64, tol: f64, scale: f64) {
    assert!(
        (got - want).abs() <= tol * want.abs().max(scale),
        "{what}: {got} vs direct {want}"
    );
}

fn close_opt(what: &str, got: Option<f64>, want: Option<f64>, tol: f64) {
    match (got, want) {
        (Some(g), Some(w)) => close(what, g, w, tol, 1.0),
        _ => assert_eq!(got, want, "{what}"),
    }
}

/// The whole axis against the direct computation; the errors are the run's with their
/// Kahan carries (~1e-17), the trace's without.
fn check_axis(what: &str, r: &AxisResponse, d: &Direct, stepped: bool) {
    let tol = 1e-9;
    close(
        &format!("{what} final_error"),
        r.final_error,
        d.final_error,
        tol,
        1e-6,
    );
    close(
        &format!("{what} max_error"),
        r.max_error,
        d.max_error,
        tol,
        1e-6,
    );
    close(
        &format!("{what} rms_error"),
        r.rms_error,
        d.rms_error,
        tol,
        1e-6,
    );
    let Some(s) = r.step else {
        assert!(!stepped, "{what}: no step characteristics");
        return;
    };
    assert!(stepped, "{what}: step characteristics off a step");
    close_opt(&format!("{what} rise_s"), s.rise_s, d.rise_s, tol);
    close_opt(&format!("{what} settling_s"), s.settling_s, d.settle_s, tol);
    close(
        &format!("{what} overshoot"),
        s.overshoot_pct,
        d.overshoot_pct,
        tol,
        1.0,
    );
    close(
        &format!("{what} undershoot"),
        s.undershoot_pct,
        d.undershoot_pct,
        tol,
        1.0,
    );
    close(&format!("{what} peak"), s.peak, d.peak, tol, 1.0);
    assert_eq!(s.peak_s, d.peak_s, "{what} peak_s");
}

/// `simulate --json`'s figures of the paper's step are those computed directly from the
/// same run's `simulate --csv` trace (every sample at dt = 1 ms).
#[test]
fn simulate_json_is_the_csv_trace() {
    let dir = std::env::temp_dir().join(format!("quadtune-response-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("trace.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
        .args([
            "simulate",
            "--config",
            "configs/paper-nlpid.toml",
            "--json",
            "--csv",
        ])
        .arg(&csv)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run quadtune-gpu");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 50_001);
    let series = |name: &str| rows.iter().map(|r| r[col(name)]).collect::<Vec<f64>>();
    let t = series("t");
    let sign = config(PAPER_NLPID).physics().reading.altitude.factor();
    let outputs = [series("x"), series("y"), series("z"), series("psi")];
    let refs = ["x_ref", "y_ref", "alt_ref", "psi_ref"].map(series);
    let def = ResponseDefinition::default();
    for (a, name) in RESPONSE_AXES.iter().enumerate() {
        let s = if a == 2 { sign } else { 1.0 };
        let e: Vec<f64> = (0..t.len())
            .map(|k| refs[a][k] - s * outputs[a][k])
            .collect();
        let d = direct(&def, &t, &e);
        let ax = &j["axes"][name];
        let num = |k: &str| ax[k].as_f64();
        close_opt(&format!("{name} rise_s"), num("rise_s"), d.rise_s, 1e-9);
        close_opt(
            &format!("{name} settle_s"),
            num("settle_s"),
            d.settle_s,
            1e-9,
        );
        for (k, v, scale) in [
            ("overshoot_pct", d.overshoot_pct, 1.0),
            ("undershoot_pct", d.undershoot_pct, 1.0),
            ("peak", d.peak, 1.0),
            ("peak_s", d.peak_s, 1.0),
            ("final_error", d.final_error, 1e-6),
            ("max_error", d.max_error, 1e-6),
            ("rms_error", d.rms_error, 1e-6),
        ] {
            close(&format!("{name} {k}"), num(k).expect(k), v, 1e-9, scale);
        }
    }
    let controls = ["u_x", "u_y", "u_z", "u_phi", "u_theta", "u_psi"].map(series);
    for (l, name) in ["x", "y", "z", "phi", "theta", "psi"].iter().enumerate() {
        let want = controls[l].iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        let got = j["axes"][name]["max_control"].as_f64().unwrap();
        close(&format!("{name} max_control"), got, want, 1e-12, 1e-12);
    }
    // The paper's step: every axis rises and settles within the 50 s.
    for name in RESPONSE_AXES {
        assert!(j["axes"][name]["rise_s"].as_f64().unwrap() > 0.0, "{name}");
        assert!(
            j["axes"][name]["settle_s"].as_f64().unwrap() > 0.0,
            "{name}"
        );
    }
    assert!(j["axes"]["phi"]["rise_s"].is_null() && j["axes"]["phi"]["max_error"].is_null());
    assert_eq!(j["response_definition"]["settling_band"], 0.02);
}

/// A non-default definition (5-95 % rise, 5 % band) on both paper controllers, and the
/// tracking measures alone off the step, against the analysis trace (every sample).
#[test]
fn reference_is_the_analysis_trace() {
    for text in [PAPER_NLPID, PAPER_LPID] {
        let cfg = config(text);
        let mut ph = cfg.physics();
        ph.sim.horizon = Some(20.0);
        ph.response = ResponseDefinition {
            rise_levels: [0.05, 0.95],
            settling_band: 0.05,
        };
        for scenario in [Scenario::Step, Scenario::Circle] {
            let a = analyse(&ph, &cfg.gains, scenario, 1);
            let r = a
                .costs
                .response
                .expect("the reference measures the response");
            let t: Vec<f64> = a.trace.iter().map(|p| p.t).collect();
            for (i, &l) in RESPONSE_LOOPS.iter().enumerate() {
                let e: Vec<f64> = a.trace.iter().map(|p| p.error[l]).collect();
                let what = format!("{} {} {}", cfg.gains.kind(), scenario.name(), AXES[l]);
                check_axis(
                    &what,
                    &r.axes[i],
                    &direct(&ph.response, &t, &e),
                    scenario == Scenario::Step,
                );
            }
            for l in 0..6 {
                let want = a
                    .trace
                    .iter()
                    .fold(0.0, |m: f64, p| m.max(p.control[l].abs()));
                assert_eq!(r.max_control[l], want, "max |U| of loop {l}");
            }
            assert_eq!(r.saturated_fraction, 0.0, "rotor limits off");
        }
    }
}

/// With the rotor limits on and a weak vehicle (200 rad/s), the saturated share is the
/// fraction of the samples at which some rotor's commanded squared speed is outside
/// [0, omega_max^2], counted here from the commanded actuation: under zoh and every-stage,
/// with and without a motor lag (the runs reuse the limit stage's own test where it ran).
#[test]
fn saturated_share_counts_the_samples() {
    let cfg = config(PAPER_NLPID);
    for update in [
        quadtune::sim::physics::ControlUpdate::Zoh,
        quadtune::sim::physics::ControlUpdate::EveryStage,
    ] {
        for lag in [0.0, 0.02] {
            let mut ph: Physics = cfg.physics();
            ph.sim.horizon = Some(10.0);
            ph.reading.control_update = update;
            ph.rotors.enabled = true;
            ph.rotors.max_speed = 200.0;
            ph.rotors.time_constant = lag;
            let stage = RotorStage::<f64>::new(&ph.vehicle, ph.vehicle.arm_length, &ph.rotors);
            let (mut out, mut n) = (0u32, 0u32);
            let genome = cfg.gains.genome();
            let costs = run_with::<f64>(&ph, &genome, Scenario::Step, &mut |_, _, cs| {
                let sq = stage.squared_speeds(&cs.actuation());
                out += sq.iter().any(|&s| s < 0.0 || s > stage.max_sq) as u32;
                n += 1;
            });
            let got = costs.response.unwrap().saturated_fraction;
            assert!(
                out > 0 && out < n,
                "{update:?}, lag {lag}: the climb saturates some samples: {out} of {n}"
            );
            assert_eq!(got, out as f64 / n as f64, "{update:?}, lag {lag}");
        }
    }
}

/// Relative difference, against `scale` where the value is smaller.
fn rel_to(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / b.abs().max(scale)
}

/// The values' tolerance, relative (the errors against the step's size, 1).
const VALUE_TOL: f64 = 1e-4;

/// The f32 lanes against the f64 reference on random valid gains (step and circle, both
/// update modes, rotor limits on): the values within [`VALUE_TOL`], the times within one
/// dt. A run whose own costs (OPI, ITAE and USQR per axis) differ by more than that is
/// ill-conditioned (tests/it/parity.rs): counted, at most 10 %, not compared. The peak time
/// is the first sample of the largest value, so on a flat peak f32 rounding may move it by
/// more than one dt: there the reference's own progress at the lanes' peak time must be
/// within [`VALUE_TOL`] of its peak.
#[test]
fn lanes_match_the_reference() {
    against_the_reference(&mut LanesEvaluator::new(0).unwrap());
}

/// The GPU kernel's accumulators against the f64 reference, as [`lanes_match_the_reference`]
/// compares the lanes' (same runs, same tolerances), each run of 3001 samples split over 5
/// dispatches of 700 so that the accumulators cross dispatches.
#[test]
fn gpu_matches_the_reference() {
    let Some(ctx) = test_context("gpu_matches_the_reference") else {
        return;
    };
    let mut g = gpu_over_dispatches(ctx);
    against_the_reference(&mut g);
    assert_eq!(g.stats().dispatches_per_chunk, 5, "{:?}", g.stats());
}

/// A GPU evaluator of 700 samples per dispatch.
fn gpu_over_dispatches(ctx: std::sync::Arc<quadtune::gpu::GpuContext>) -> GpuEvaluator {
    let options = GpuOptions {
        samples_per_dispatch: 700,
        ..Default::default()
    };
    GpuEvaluator::new(ctx, options).expect("GPU evaluator")
}

/// The comparison of [`lanes_match_the_reference`] for one evaluator.
fn against_the_reference(ev: &mut dyn Evaluator) {
    let seed = seed();
    let pop = population(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5e71e), 64);
    let set = Instance::nominal_set(&[Scenario::Step, Scenario::Circle]);
    let mut parity = Parity::default();
    for update in [
        quadtune::sim::physics::ControlUpdate::Zoh,
        quadtune::sim::physics::ControlUpdate::EveryStage,
    ] {
        let mut ph = physics(6.0, 2e-3);
        ph.reading.control_update = update;
        ph.rotors.enabled = true;
        let lc = ev.evaluate(&ph, &pop, &set).unwrap();
        let cc = cpu().evaluate(&ph, &pop, &set).unwrap();
        parity.compare(&ph, &pop, &set, (&lc, &cc), &format!("{update:?} "));
    }
    parity.assert_close(&ev.name(), seed, 64);
}

/// The response comparisons of f32 runs with the reference's, as they accumulate: runs whose
/// costs already differ by more than [`VALUE_TOL`] are counted apart (ill-conditioned), and
/// peak times over one dt apart are checked against the f64 trace ([`flat_peak`]).
#[derive(Default)]
struct Parity {
    compared: usize,
    ill: usize,
    flat_peaks: usize,
    failures: Vec<String>,
}

impl Parity {
    /// The runs of `pop` over `set` (genome-major), the f32 path's and the reference's.
    fn compare(
        &mut self,
        ph: &Physics,
        pop: &[quadtune::evaluator::Genome],
        set: &[Instance],
        (lc, cc): (&[RunCosts], &[RunCosts]),
        label: &str,
    ) {
        for (i, (l, r)) in lc.iter().zip(cc).enumerate() {
            if l.diverged || r.diverged {
                continue;
            }
            let cost_rel = (0..6)
                .map(|a| rel(l.itae[a], r.itae[a]).max(rel(l.usqr[a], r.usqr[a])))
                .fold(rel(l.opi, r.opi), f64::max);
            if cost_rel > VALUE_TOL {
                self.ill += 1;
                continue;
            }
            self.compared += 1;
            let (genome, inst) = (&pop[i / set.len()], set[i % set.len()]);
            let what = format!(
                "{label}genome {} on {}",
                i / set.len(),
                inst.scenario.name()
            );
            let (m, peaks) = mismatches(&what, l, r, ph.sim.dt);
            self.failures.extend(m);
            for (a, t) in peaks {
                self.flat_peaks += 1;
                self.failures
                    .extend(flat_peak(ph, genome, inst, a, t, &what));
            }
        }
    }

    /// At least `min_compared` runs compared, at most one in ten ill-conditioned, no mismatch.
    fn assert_close(&self, name: &str, seed: u64, min_compared: usize) {
        let (compared, ill, failures) = (self.compared, self.ill, &self.failures);
        eprintln!(
            "response parity of {name}: {compared} compared, {ill} ill-conditioned, {} peak \
             times over one dt apart on a flat peak",
            self.flat_peaks
        );
        assert!(
            compared >= min_compared,
            "too few runs compared: {compared}"
        );
        assert!(ill * 10 <= compared + ill, "{ill} ill-conditioned runs");
        assert!(
            failures.is_empty(),
            "seed {seed}: {} mismatches:\n{}",
            failures.len(),
            failures[..failures.len().min(12)].join("\n")
        );
    }
}

/// The GPU's step measure comes from the host's e_0 of each instance: an instance with its
/// own steps (y's zero step leaves it unstepped) and an initial offset gives the reference's
/// characteristics, times within one dt, over a dispatch split.
#[test]
fn gpu_measures_each_instances_own_step() {
    let Some(ctx) = test_context("gpu_measures_each_instances_own_step") else {
        return;
    };
    let mut g = gpu_over_dispatches(ctx);
    let seed = seed();
    let pop = population(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x57e9), 48);
    let ph = physics(6.0, 2e-3);
    let mut own = Instance::nominal(Scenario::Step);
    own.step = [2.0, 0.0, -1.0, 0.5];
    own.initial_offset[quadtune::model::idx::X] = 0.3;
    let set = [own];
    let gc = g.evaluate(&ph, &pop, &set).unwrap();
    let rc = cpu().evaluate(&ph, &pop, &set).unwrap();
    for (i, l) in gc.iter().enumerate().filter(|(_, l)| !l.diverged) {
        let y = l.response.unwrap().axes[1];
        assert!(
            y.step.is_none(),
            "genome {i}: y has no step, so no step figures"
        );
    }
    let mut parity = Parity::default();
    parity.compare(&ph, &pop, &set, (&gc, &rc), "");
    parity.assert_close("the GPU on its own steps", seed, 32);
}

/// The mismatches of one f32 run (lanes or GPU), and the (axis, f32 time) of peak times over
/// one dt apart.
fn mismatches(what: &str, l: &RunCosts, r: &RunCosts, dt: f64) -> (Vec<String>, Vec<(usize, f64)>) {
    let (lr, rr) = (l.response.unwrap(), r.response.unwrap());
    // (name, lanes, reference, scale) of the values; (name, lanes, reference) of the times.
    let mut values = Vec::new();
    let mut times = Vec::new();
    let mut bad = Vec::new();
    let mut peaks = Vec::new();
    for (i, axis) in RESPONSE_AXES.iter().enumerate() {
        let (la, ra) = (&lr.axes[i], &rr.axes[i]);
        values.push((
            format!("{axis} final_error"),
            la.final_error,
            ra.final_error,
            1.0,
        ));
        values.push((format!("{axis} max_error"), la.max_error, ra.max_error, 1.0));
        values.push((format!("{axis} rms_error"), la.rms_error, ra.rms_error, 1.0));
        match (la.step, ra.step) {
            (Some(ls), Some(rs)) => {
                values.push((format!("{axis} peak"), ls.peak, rs.peak, 1.0));
                let (lo, ro) = (ls.overshoot_pct, rs.overshoot_pct);
                values.push((format!("{axis} overshoot_pct"), lo, ro, 100.0));
                let (lu, ru) = (ls.undershoot_pct, rs.undershoot_pct);
                values.push((format!("{axis} undershoot_pct"), lu, ru, 100.0));
                times.push((format!("{axis} rise_s"), ls.rise_s, rs.rise_s));
                times.push((format!("{axis} settling_s"), ls.settling_s, rs.settling_s));
                if (ls.peak_s - rs.peak_s).abs() > dt * (1.0 + 1e-6) {
                    peaks.push((i, ls.peak_s));
                }
            }
            (None, None) => {}
            _ => bad.push(format!("{what}: {axis} stepped in one only")),
        }
    }
    for (l, (a, b)) in lr.max_control.iter().zip(&rr.max_control).enumerate() {
        values.push((format!("max |U| of loop {l}"), *a, *b, 1e-6));
    }
    for (name, a, b, scale) in values {
        if rel_to(a, b, scale) > VALUE_TOL || a.is_nan() != b.is_nan() {
            bad.push(format!("{what}: {name} f32 {a} reference {b}"));
        }
    }
    for (name, a, b) in times {
        let ok = match (a, b) {
            (Some(a), Some(b)) => (a - b).abs() <= dt * (1.0 + 1e-6),
            _ => a == b,
        };
        if !ok {
            bad.push(format!("{what}: {name} f32 {a:?} reference {b:?}"));
        }
    }
    let samples = r.steps as f64 + 1.0;
    if (lr.saturated_fraction - rr.saturated_fraction).abs() * samples > 1.0 + 1e-9 {
        bad.push(format!(
            "{what}: saturated share f32 {} reference {} (over one sample apart)",
            lr.saturated_fraction, rr.saturated_fraction
        ));
    }
    (bad, peaks)
}

/// Checks from the f64 trace that the reference's progress on axis `a` at time `t` is within
/// [`VALUE_TOL`] of its peak.
fn flat_peak(
    ph: &Physics,
    genome: &quadtune::evaluator::Genome,
    instance: impl Into<Instance>,
    a: usize,
    t: f64,
    what: &str,
) -> Option<String> {
    let mut e = Vec::new();
    run_with::<f64>(ph, genome, instance, &mut |_, _, cs| {
        e.push(cs.error[RESPONSE_LOOPS[a]])
    });
    let f: Vec<f64> = e.iter().map(|v| 1.0 - v / e[0]).collect();
    let peak = f.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let at = f[(t / ph.sim.dt).round() as usize];
    (peak - at > VALUE_TOL * peak.abs().max(1.0)).then(|| {
        format!(
            "{what}: {} peak {peak} but {at} at the lanes' peak time {t}",
            RESPONSE_AXES[a]
        )
    })
}

/// The GPU's accumulators survive the split of a run over dispatches: 1, 4 and 31 dispatches
/// give the same bits, and with a weak vehicle (200 rad/s, motor lag, both update modes) its
/// saturated share is the reference's within one sample.
#[test]
fn gpu_response_survives_the_split() {
    let Some(ctx) = test_context("gpu_response_survives_the_split") else {
        return;
    };
    let cfg = config(PAPER_NLPID);
    let genomes = [cfg.gains.genome()];
    let set = Instance::nominal_set(&[Scenario::Step, Scenario::Circle]);
    for (update, lag) in [
        (quadtune::sim::physics::ControlUpdate::Zoh, 0.0),
        (quadtune::sim::physics::ControlUpdate::Zoh, 0.02),
        (quadtune::sim::physics::ControlUpdate::EveryStage, 0.0),
    ] {
        let mut ph = physics(6.0, 2e-3);
        ph.reading.control_update = update;
        ph.rotors.enabled = true;
        ph.rotors.max_speed = 200.0;
        ph.rotors.time_constant = lag;
        let runs = split_runs(&ctx, &ph, &genomes, &set, 3001, &[3001, 800, 100]);
        let what = format!("{update:?}, lag {lag}");
        for r in &runs[1..] {
            for (a, b) in r.iter().zip(&runs[0]) {
                assert!(a.response.is_some(), "{what}: no response");
                assert_eq!(a.response, b.response, "{what}: split changes the response");
            }
        }
        let reference = cpu().evaluate(&ph, &genomes, &set).unwrap();
        for (g, r) in runs[0].iter().zip(&reference) {
            let (gs, rs) = (g.response.unwrap(), r.response.unwrap());
            let samples = r.steps as f64 + 1.0;
            assert!(rs.saturated_fraction > 0.0, "{what}: the climb saturates");
            assert!(
                (gs.saturated_fraction - rs.saturated_fraction).abs() * samples <= 1.0 + 1e-9,
                "{what}: saturated share GPU {} reference {}",
                gs.saturated_fraction,
                rs.saturated_fraction
            );
        }
    }
}

/// `Physics::response_off` leaves every evaluator's costs as they are, bit for bit, and
/// gives `response: None`.
#[test]
fn response_off_changes_nothing_else() {
    let mut rng = ChaCha8Rng::seed_from_u64(seed() ^ 0x0ff);
    let pop = population(&mut rng, 8);
    let set = Instance::nominal_set(&[Scenario::Step, Scenario::Circle]);
    let mut on = physics(2.0, 2e-3);
    on.rotors.enabled = true;
    on.rotors.max_speed = 300.0;
    let off = Physics {
        response_off: true,
        ..on
    };
    let mut evs: Vec<Box<dyn Evaluator>> =
        vec![Box::new(cpu()), Box::new(LanesEvaluator::new(1).unwrap())];
    if let Some(ctx) = test_context("response_off_changes_nothing_else") {
        evs.push(Box::new(
            GpuEvaluator::new(ctx, GpuOptions::default()).expect("GPU evaluator"),
        ));
    }
    for ev in evs.iter_mut() {
        let a = ev.evaluate(&on, &pop, &set).unwrap();
        let b = ev.evaluate(&off, &pop, &set).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!(x.response.is_some(), "{}: on gives a response", ev.name());
            assert!(y.response.is_none(), "{}: off gives none", ev.name());
            let strip = |c: &RunCosts| RunCosts {
                response: None,
                ..*c
            };
            assert_eq!(strip(x), strip(y), "{}", ev.name());
        }
    }
}

/// A bad definition is an error naming the field and its range, from the library and from
/// every evaluator (the batch is refused before any run).
#[test]
fn bad_definitions_name_the_field() {
    let good = ResponseDefinition::default();
    let cases = [
        ([0.9, 0.1], 0.02, "requirements.rise_levels"),
        ([0.0, 0.9], 0.02, "requirements.rise_levels"),
        ([0.1, 1.0], 0.02, "requirements.rise_levels"),
        ([f64::NAN, 0.9], 0.02, "requirements.rise_levels"),
        ([0.1, 0.9], 0.0, "requirements.settling_band"),
        ([0.1, 0.9], 1.0, "requirements.settling_band"),
        ([0.1, 0.9], -0.1, "requirements.settling_band"),
        ([0.1, 0.9], f64::INFINITY, "requirements.settling_band"),
    ];
    assert!(good.validate("requirements").is_ok());
    for (levels, band, field) in cases {
        let def = ResponseDefinition {
            rise_levels: levels,
            settling_band: band,
        };
        let e = def.validate("requirements").unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("allowed range"), "{e}");
        let mut ph = physics(1.0, 1e-3);
        ph.response = def;
        let g = config(PAPER_NLPID).gains.genome();
        let set = Instance::nominal_set(&[Scenario::Step]);
        let e = cpu().evaluate(&ph, &[g], &set).unwrap_err().to_string();
        assert!(e.contains(field), "reference: {e}");
        let e = LanesEvaluator::new(1)
            .unwrap()
            .evaluate(&ph, &[g], &set)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "lanes: {e}");
    }
}

/// A specification that the random-gains parity set both meets and misses: x's overshoot and
/// settling time, z's settling time and the rotors' saturated share, each bound at the 70th
/// percentile of the reference's values over the set.
fn parity_specification(reference: &[RunCosts]) -> Requirements {
    let pick = |f: &dyn Fn(&quadtune::sim::response::Response) -> Option<f64>| {
        let mut v: Vec<f64> = reference
            .iter()
            .filter(|c| !c.diverged)
            .filter_map(|c| f(c.response.as_ref()?))
            .collect();
        v.sort_by(f64::total_cmp);
        v[v.len() * 7 / 10]
    };
    let x = |r: &quadtune::sim::response::Response| r.axes[0].step;
    let z = |r: &quadtune::sim::response::Response| r.axes[2].step;
    Requirements {
        x: Some(AxisBounds {
            overshoot_pct: Some(pick(&|r| x(r).map(|s| s.overshoot_pct))),
            settling_s: Some(pick(&|r| x(r)?.settling_s)),
            ..Default::default()
        }),
        z: Some(AxisBounds {
            settling_s: Some(pick(&|r| z(r)?.settling_s)),
            ..Default::default()
        }),
        rotors: Some(RotorBounds {
            saturated_fraction: Some(pick(&|r| Some(r.saturated_fraction)).max(1e-3)),
        }),
        ..Default::default()
    }
}

/// Whether a reference run lies within the f32 paths' tolerance of one of its bounds (a time
/// within two dt, overshoot within 0.05 points, the saturated share within two samples, any
/// other value within [`VALUE_TOL`]): there the verdict may differ and is not compared.
fn borderline(v: &Verdict, dt: f64, samples: f64) -> bool {
    v.results.iter().any(|r| {
        let Some(value) = r.value else {
            return false;
        };
        let tol = match r.key {
            "settling_s" | "rise_s" => 2.0 * dt,
            "overshoot_pct" | "undershoot_pct" => 0.05,
            "saturated_fraction" => 2.0 / samples,
            _ => VALUE_TOL,
        };
        (value - r.bound).abs() <= tol
    })
}

/// Every path (f64 reference, f32 lanes, the GPU kernel) gives the same feasible/infeasible
/// verdict on the random-gains parity set of [`lanes_match_the_reference`] (step, both update
/// modes, rotor limits on), except for runs within the f32 tolerance of a bound and
/// ill-conditioned runs; the set holds both verdicts, so the comparison can fail.
#[test]
fn every_path_gives_the_same_verdict() {
    let seed = seed();
    let pop = population(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5e71e), 64);
    let (horizon, dt) = (6.0, 2e-3);
    let mut paths: Vec<Box<dyn Evaluator>> = vec![Box::new(LanesEvaluator::new(0).unwrap())];
    if let Some(ctx) = test_context("every_path_gives_the_same_verdict") {
        paths.push(Box::new(
            GpuEvaluator::new(ctx, GpuOptions::default()).expect("GPU evaluator"),
        ));
    }
    let set = Instance::nominal_set(&[Scenario::Step]);
    let mut runs = Vec::new();
    for update in [
        quadtune::sim::physics::ControlUpdate::Zoh,
        quadtune::sim::physics::ControlUpdate::EveryStage,
    ] {
        let mut ph = physics(horizon, dt);
        ph.reading.control_update = update;
        ph.rotors.enabled = true;
        let reference = cpu().evaluate(&ph, &pop, &set).unwrap();
        runs.push((update, ph, reference));
    }
    let all: Vec<RunCosts> = runs.iter().flat_map(|r| r.2.clone()).collect();
    let spec = parity_specification(&all);
    let judge = |c: &RunCosts| {
        let response = c.response.expect("characteristics");
        let run = Measured {
            response: &response,
            horizon,
        };
        spec.assess(&[run], Aggregate::Mean, 0.0)
    };
    for ev in paths.iter_mut() {
        let (mut same, mut skipped, mut feasible) = (0, 0, 0);
        let mut differ = Vec::new();
        for (update, ph, reference) in &runs {
            let fast = ev.evaluate(ph, &pop, &set).unwrap();
            for (i, (f, r)) in fast.iter().zip(reference).enumerate() {
                if f.diverged || r.diverged {
                    continue;
                }
                let (vf, vr) = (judge(f), judge(r));
                let ill = rel(f.opi, r.opi) > VALUE_TOL;
                if ill || borderline(&vr, dt, horizon / dt) {
                    skipped += 1;
                    continue;
                }
                if vf.feasible == vr.feasible {
                    same += 1;
                    feasible += usize::from(vr.feasible);
                } else {
                    differ.push(format!(
                        "{update:?} genome {i}: {} {}, reference {} (unmet {:?} / {:?})",
                        ev.name(),
                        vf.feasible,
                        vr.feasible,
                        vf.unmet(),
                        vr.unmet()
                    ));
                }
            }
        }
        eprintln!(
            "verdicts of {}: {same} agree ({feasible} feasible), {skipped} borderline or \
             ill-conditioned",
            ev.name()
        );
        assert!(differ.is_empty(), "seed {seed}: {}", differ.join("\n"));
        assert!(same >= 64, "too few verdicts compared: {same}");
        assert!(
            feasible > 0 && feasible < same,
            "the set holds one verdict only ({feasible} of {same} feasible)"
        );
    }
}
