//! Classical margins of LPID loops (src/analysis/linear): the margin routine on textbook loops
//! worked by hand, the Jacobians against analytic derivatives, the linearised closed loop
//! against Theorem 1, and the gain margins against the f64 simulator.

use nalgebra::Complex;
use quadtune::analysis::hurwitz;
use quadtune::analysis::linear::margins::{db, siso_margins, Domain};
use quadtune::analysis::linear::{
    classical_margins, classical_margins_at, Jacobians, LinearModel, OperatingPoint, NLPID_REASON,
};
use quadtune::model::controller::{nonlinear_gain, Gains, LpidLoop, PerLoop, LOOPS};
use quadtune::model::idx;
use quadtune::model::scenario::Scenario;
use quadtune::sim::physics::ControlUpdate;
use quadtune::{Config, Instance, Physics};
use std::f64::consts::PI;

fn config(name: &str) -> Config {
    Config::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name)).unwrap()
}

fn s(w: f64) -> Complex<f64> {
    Complex::new(0.0, w)
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

#[test]
fn third_order_loop_has_its_hand_margins() {
    // L = 25 / (s^3 + 10 s^2 + 10 s + 10). At w = sqrt(10) the denominator is
    // -10 w^2 + 10 = -90 (real): GM = 90 / 25 = 3.6. |L| = 1 where
    // (10 - 10 w^2)^2 + (10 w - w^3)^2 = 625, w = 1.7844; PM = 29.11 deg there.
    let l = |w: f64| {
        let s = s(w);
        25.0 / (s * s * s + 10.0 * s * s + 10.0 * s + 10.0)
    };
    let m = siso_margins(&l, Domain::Continuous, 1e-3, 1e3);
    close(m.gain_margin_db.unwrap(), db(3.6), 1e-9, "GM");
    close(m.phase_crossover_rad_s.unwrap(), 10f64.sqrt(), 1e-9, "w_pc");
    assert_eq!(m.lower_gain_margin_db, None);
    let wc = m.gain_crossover_rad_s.unwrap();
    let p = |w: f64| (10.0 - 10.0 * w * w).powi(2) + (10.0 * w - w * w * w).powi(2) - 625.0;
    assert!(p(wc).abs() < 1e-6, "|L(w_c)| = 1: residual {}", p(wc));
    close(wc, 1.7844, 1e-4, "w_gc");
    // arg L = -atan2(10 w - w^3, 10 - 10 w^2).
    let pm = 180.0
        - (10.0 * wc - wc.powi(3))
            .atan2(10.0 - 10.0 * wc * wc)
            .to_degrees();
    close(m.phase_margin_deg.unwrap(), pm, 1e-9, "PM");
    close(pm, 29.1104, 1e-3, "PM (MATLAB allmargin)");
    close(
        m.delay_margin_s.unwrap(),
        pm.to_radians() / wc,
        1e-12,
        "delay margin",
    );
    // The disk margin against its definition on a dense grid, and inside the classical ones.
    let peak = (0..200_000)
        .map(|i| 10f64.powf(-3.0 + 6.0 * i as f64 / 200_000.0))
        .map(|w| {
            let v = l(w);
            ((1.0 - v) / (1.0 + v)).norm()
        })
        .fold(0.0, f64::max);
    close(m.disk_margin.unwrap(), 2.0 / peak, 1e-6, "disk margin");
    let [lo, hi] = m.disk_gain_db().unwrap();
    assert!(hi < m.gain_margin_db.unwrap() && lo < 0.0);
    assert!(m.disk_phase_deg().unwrap() < m.phase_margin_deg.unwrap());
}

#[test]
fn integrator_and_pd_double_integrator_have_their_hand_margins() {
    // L = k / s: crosses |L| = 1 at w = k with arg -90 deg; never reaches -180 deg;
    // |(1 - L) / (1 + L)| = |(s - k) / (s + k)| = 1: alpha = 2.
    let k = 3.0;
    let m = siso_margins(&|w| k / s(w), Domain::Continuous, 1e-3, 1e4);
    close(m.gain_crossover_rad_s.unwrap(), k, 1e-9, "w_gc");
    close(m.phase_margin_deg.unwrap(), 90.0, 1e-9, "PM");
    assert_eq!(m.gain_margin_db, None);
    assert_eq!(m.lower_gain_margin_db, None);
    close(m.disk_margin.unwrap(), 2.0, 1e-9, "alpha");
    // PD on a double integrator, L = (kd s + kp) / s^2: |L| = 1 at
    // w^2 = (kd^2 + sqrt(kd^4 + 4 kp^2)) / 2, PM = atan(kd w / kp).
    let (kp, kd) = (4.0, 1.5);
    let m = siso_margins(
        &|w| (kd * s(w) + kp) / (s(w) * s(w)),
        Domain::Continuous,
        1e-3,
        1e4,
    );
    let wc = ((kd * kd + (kd.powi(4) + 4.0 * kp * kp).sqrt()) / 2.0).sqrt();
    close(m.gain_crossover_rad_s.unwrap(), wc, 1e-9, "w_gc");
    close(
        m.phase_margin_deg.unwrap(),
        (kd * wc / kp).atan().to_degrees(),
        1e-8,
        "PM",
    );
    assert_eq!(m.gain_margin_db, None);
}

#[test]
fn sampled_integrator_has_its_hand_margins() {
    // L(z) = K / (z - 1), period h: at the Nyquist frequency z = -1, L = -K/2: GM = 2/K.
    // |e^{j th} - 1| = 2 sin(th/2) = K at th = 2 asin(K/2), where arg L = -(90 + th/2) deg.
    let (k, h) = (0.5, 0.01);
    let l = |w: f64| k / (Complex::new(0.0, w * h).exp() - 1.0);
    let m = siso_margins(&l, Domain::Discrete { period_s: h }, 1e-3, 1e9);
    close(m.gain_margin_db.unwrap(), db(2.0 / k), 1e-9, "GM");
    close(m.phase_crossover_rad_s.unwrap(), PI / h, 1e-9, "w_pc");
    let th = 2.0 * (k / 2.0).asin();
    close(m.gain_crossover_rad_s.unwrap(), th / h, 1e-9, "w_gc");
    close(
        m.phase_margin_deg.unwrap(),
        90.0 - (th / 2.0).to_degrees(),
        1e-8,
        "PM",
    );
}

#[test]
fn jacobians_match_the_analytic_derivatives_at_hover() {
    let cfg = config("configs/paper-lpid.toml");
    let ph = cfg.physics();
    let v = ph.vehicle;
    let psi = 1.0;
    let j = Jacobians::at_hover(&ph, psi).unwrap();
    let tol = 1e-7;
    // Eq. 3: w' = ... - f_t / m (z down), p' = tau_x / Ix, u' = -g sin(theta), v' = g sin(phi).
    close(j.plant_a[(idx::W, 0)], -1.0 / v.mass, tol, "dw'/df_t");
    close(j.plant_a[(idx::P, 1)], 1.0 / v.ix, tol * 1e3, "dp'/dtau_x");
    close(j.plant_a[(idx::R, 3)], 1.0 / v.iz, tol * 1e3, "dr'/dtau_z");
    close(
        j.plant_x[(idx::U, idx::THETA)],
        -v.gravity,
        tol,
        "du'/dtheta",
    );
    close(j.plant_x[(idx::V, idx::PHI)], v.gravity, tol, "dv'/dphi");
    // x' = cos(psi) u - sin(psi) v at level attitude.
    close(j.plant_x[(idx::X, idx::U)], psi.cos(), tol, "dx'/du");
    close(j.plant_x[(idx::X, idx::V)], -psi.sin(), tol, "dx'/dv");
    // The altitude loop tracks h = -z: e_z = z_de + z.
    close(j.err_x[(2, idx::Z)], 1.0, tol, "de_z/dz");
    close(j.act_u[(0, 2)], 1.0, tol, "thrust/U_z");
    // Eq. 15 as printed at hover (T = m g): phi_de = (-s U_x + c U_y) / g,
    // theta_de = (-s U_x - c U_y) / g.
    let g = v.gravity;
    close(j.err_u[(3, 0)], -psi.sin() / g, tol, "de_phi/dU_x");
    close(j.err_u[(3, 1)], psi.cos() / g, tol, "de_phi/dU_y");
    close(j.err_u[(4, 0)], -psi.sin() / g, tol, "de_theta/dU_x");
    close(j.err_u[(4, 1)], -psi.cos() / g, tol, "de_theta/dU_y");
    // The measured rate fed to the x loop's e' is -x'.
    close(j.rate_x[(0, idx::U)], -psi.cos(), tol, "rate_x/du");
}

/// Every root of each Theorem-1 polynomial lambda^3 + h kd lambda^2 + h kp lambda + h ki
/// for the given loops is an eigenvalue of the linearised closed loop.
fn theorem_1_roots_are_eigenvalues(gains: &Gains, loops: &[usize]) {
    let mut ph = config("configs/paper-lpid.toml").physics();
    ph.reading.control_update = ControlUpdate::EveryStage;
    let model = LinearModel::new(&ph, gains, &OperatingPoint::default()).unwrap();
    let ev = model.closed_loop_eigenvalues(&[1.0; 6]).unwrap();
    let h = hurwitz::loop_h(&ph.vehicle);
    let Gains::Lpid(g) = gains else { panic!() };
    for &l in loops {
        let k = g.as_array()[l];
        let a = hurwitz::closed_loop_matrix(h[l], k.kp, k.kd, k.ki);
        let a = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
        let roots = a.complex_eigenvalues();
        for r in roots.iter() {
            let d = ev
                .iter()
                .map(|e| (e - r).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                d <= 1e-5 * r.norm().max(1.0),
                "{} loop: Theorem 1's root {r} is {d} from every eigenvalue",
                LOOPS[l]
            );
        }
        // Stable exactly when Theorem 1 passes (these roots are the loop's).
        let passes = hurwitz::check(gains, &ph.vehicle).loops[l].passes;
        assert_eq!(roots.iter().all(|r| r.re < 0.0), passes, "{}", LOOPS[l]);
    }
}

#[test]
fn linearised_closed_loop_holds_theorem_1_s_roots() {
    let cfg = config("configs/paper-lpid.toml");
    // z and psi are decoupled at hover whatever the other gains.
    theorem_1_roots_are_eigenvalues(&cfg.gains, &[2, 5]);
    // With the outer loops off, phi and theta are too.
    let Gains::Lpid(mut g) = cfg.gains else {
        panic!()
    };
    let zero = LpidLoop {
        kp: 0.0,
        ki: 0.0,
        kd: 0.0,
    };
    (g.x, g.y) = (zero, zero);
    theorem_1_roots_are_eigenvalues(&Gains::Lpid(g), &[2, 3, 4, 5]);
    // A z loop that fails Theorem 1 (ki above h kp kd) is unstable in the linearisation.
    let Gains::Lpid(mut bad) = cfg.gains else {
        panic!()
    };
    bad.z.ki = 2.0 * bad.z.kp * bad.z.kd / cfg.vehicle.mass;
    theorem_1_roots_are_eigenvalues(&Gains::Lpid(bad), &[2]);
    let mut ph = cfg.physics();
    ph.reading.control_update = ControlUpdate::EveryStage;
    let m = classical_margins(&ph, &Gains::Lpid(bad)).unwrap();
    assert_eq!(m.closed_loop_stable, Some(false));
}

#[test]
fn continuous_z_loop_lower_margin_is_theorem_1_s_ratio() {
    // Every-stage, the z loop is h (kd s^2 + kp s + ki) / s^3: it crosses -180 deg at
    // w = sqrt(ki / kd) with gain h kp kd / ki (Theorem 1's ratio) and never again.
    let cfg = config("configs/paper-lpid.toml");
    let mut ph = cfg.physics();
    ph.reading.control_update = ControlUpdate::EveryStage;
    let m = classical_margins(&ph, &cfg.gains).unwrap();
    assert_eq!(m.domain, Some(Domain::Continuous));
    let z = m.loops[2].margins;
    let hz = hurwitz::check(&cfg.gains, &cfg.vehicle).loops[2];
    close(
        z.lower_gain_margin_db.unwrap(),
        -db(hz.ratio),
        1e-6,
        "lower GM",
    );
    let Gains::Lpid(g) = cfg.gains else { panic!() };
    close(
        z.lower_phase_crossover_rad_s.unwrap(),
        (g.z.ki / g.z.kd).sqrt(),
        1e-6,
        "w_pc",
    );
    assert_eq!(
        z.gain_margin_db, None,
        "a continuous z loop has no upper limit"
    );
    // Sampled (ZOH at dt), the hold bounds it.
    let m = classical_margins(&cfg.physics(), &cfg.gains).unwrap();
    assert_eq!(
        m.domain,
        Some(Domain::Discrete {
            period_s: cfg.sim.dt
        })
    );
    assert!(m.loops[2].margins.gain_margin_db.unwrap() > 20.0);
}

#[test]
fn gain_margins_are_where_the_eigenvalues_cross() {
    let cfg = config("configs/paper-lpid.toml");
    let ph = cfg.physics();
    let model = LinearModel::new(&ph, &cfg.gains, &OperatingPoint::default()).unwrap();
    let cm = classical_margins(&ph, &cfg.gains).unwrap();
    assert_eq!(cm.closed_loop_stable, Some(true));
    for l in 0..6 {
        let m = cm.loops[l].margins;
        for (gm, what) in [
            (m.gain_margin_db.unwrap(), "upper"),
            (m.lower_gain_margin_db.unwrap(), "lower"),
        ] {
            let mut k = [1.0; 6];
            let g = 10f64.powf(gm / 20.0);
            let inside = if gm > 0.0 { 0.99 } else { 1.01 };
            k[l] = g * inside;
            assert_eq!(model.is_stable(&k), Some(true), "{} {what}", LOOPS[l]);
            k[l] = g / inside;
            assert_eq!(model.is_stable(&k), Some(false), "{} {what}", LOOPS[l]);
        }
    }
}

#[test]
fn nlpid_margins_are_not_defined() {
    let cfg = config("configs/paper-nlpid.toml");
    let m = classical_margins(&cfg.physics(), &cfg.gains).unwrap();
    assert!(!m.defined);
    let reason = m.reason.as_deref().unwrap();
    assert!(reason.starts_with(NLPID_REASON), "{reason}");
    assert!(reason.contains("gains."), "{reason}");
    assert_eq!(m.loops.len(), 6);
    let json = serde_json::to_value(&m).unwrap();
    for l in json["loops"].as_array().unwrap() {
        for key in [
            "gain_margin_db",
            "phase_margin_deg",
            "gain_crossover_rad_s",
            "phase_crossover_rad_s",
            "disk_margin",
        ] {
            assert!(l[key].is_null(), "{key} = {}", l[key]);
        }
    }
    assert_eq!(json["defined"], false);
}

#[test]
fn nlpid_with_unit_alphas_linearises_to_k1_plus_half_k2() {
    let cfg = config("configs/paper-lpid.toml");
    let Gains::Lpid(g) = cfg.gains else { panic!() };
    // k(0) = k1 + k2 / 2: split each gain into k1 = 0.6 k, k2 = 0.8 k.
    let nl = g.as_array().map(|l| {
        let mut n = l.as_nlpid();
        n.k11 = 0.6 * l.kp;
        n.k12 = 0.8 * l.kp;
        n.k21 = 0.6 * l.kd;
        n.k22 = 0.8 * l.kd;
        n.k31 = 0.6 * l.ki;
        n.k32 = 0.8 * l.ki;
        n.mu1 = 3.0;
        n
    });
    // The simulator's k(beta) at beta = 0.
    close(nonlinear_gain(0.6, 0.8, 3.0, 0.0), 1.0, 1e-15, "k(0)");
    let a = classical_margins(&cfg.physics(), &cfg.gains).unwrap();
    let b = classical_margins(&cfg.physics(), &Gains::Nlpid(PerLoop::from_array(nl))).unwrap();
    assert!(b.defined);
    for (x, y) in a.loops.iter().zip(&b.loops) {
        let (p, q) = (
            x.margins.gain_margin_db.unwrap(),
            y.margins.gain_margin_db.unwrap(),
        );
        close(p, q, 1e-6, x.name);
    }
}

#[test]
fn bad_input_names_the_field() {
    let cfg = config("configs/paper-lpid.toml");
    let ph = cfg.physics();
    let op = OperatingPoint {
        psi: f64::NAN,
        control_stride: 1,
    };
    let e = classical_margins_at(&ph, &cfg.gains, &op).unwrap_err();
    assert!(e.to_string().contains("operating_point.psi"), "{e}");
    let op = OperatingPoint {
        psi: 1.0,
        control_stride: 0,
    };
    let e = classical_margins_at(&ph, &cfg.gains, &op).unwrap_err();
    assert!(
        e.to_string().contains("operating_point.control_stride"),
        "{e}"
    );
    let Gains::Lpid(mut g) = cfg.gains else {
        panic!()
    };
    g.x.kd = -1.0;
    let e = classical_margins(&ph, &Gains::Lpid(g)).unwrap_err();
    assert!(e.to_string().contains("gains.x.kd"), "{e}");
    let mut weak = ph;
    weak.rotors.enabled = true;
    weak.rotors.max_speed = 100.0; // 4 b w^2 = 3.1 N < m g = 9.5 N
    let e = classical_margins(&weak, &cfg.gains).unwrap_err();
    assert!(e.to_string().contains("rotors.max_speed"), "{e}");
    assert!(e.to_string().contains("cannot lift"), "{e}");
    let mut bad = ph;
    bad.vehicle.mass = -1.0;
    let e = classical_margins(&bad, &cfg.gains).unwrap_err();
    assert!(e.to_string().contains("vehicle.mass"), "{e}");
}

#[test]
fn a_slower_controller_period_lowers_the_sampled_margin() {
    let cfg = config("configs/paper-lpid.toml");
    let ph = cfg.physics();
    let one = classical_margins(&ph, &cfg.gains).unwrap();
    let op = OperatingPoint {
        psi: 1.0,
        control_stride: 4,
    };
    let four = classical_margins_at(&ph, &cfg.gains, &op).unwrap();
    assert_eq!(
        four.domain,
        Some(Domain::Discrete {
            period_s: 4.0 * ph.sim.dt
        })
    );
    for (a, b) in one.loops.iter().zip(&four.loops) {
        let (a, b) = (a.margins, b.margins);
        assert!(
            b.gain_margin_db.unwrap() < a.gain_margin_db.unwrap(),
            "{a:?} {b:?}"
        );
    }
    // The decoupled z and psi loops lose the phase of the longer hold, about half the added
    // period (1.5 ms) at the crossover.
    for l in [2, 5] {
        let (a, b) = (one.loops[l].margins, four.loops[l].margins);
        let drop = a.phase_margin_deg.unwrap() - b.phase_margin_deg.unwrap();
        let expect = (a.gain_crossover_rad_s.unwrap() * 1.5 * ph.sim.dt).to_degrees();
        assert!(
            drop > 0.5 * expect && drop < 2.0 * expect,
            "{} loop: PM drops {drop} deg, half a period predicts {expect}",
            LOOPS[l]
        );
    }
}

// ---- The simulation cross-check ----

fn scaled(g: &Gains, l: usize, k: f64) -> Gains {
    let Gains::Lpid(p) = g else { panic!() };
    let mut a = p.as_array();
    a[l] = LpidLoop {
        kp: a[l].kp * k,
        ki: a[l].ki * k,
        kd: a[l].kd * k,
    };
    Gains::Lpid(PerLoop::from_array(a))
}

/// Whether the f64 simulator settles: from hover at psi = 1 rad (the thrust feedforward
/// holds it from t = 0), 1 mm / 1 mrad steps on x, y, z and psi; settled when the run
/// stays within the divergence bounds and the largest |e| of the six loops over the last
/// quarter of the horizon is below that over the quarter before (or at rounding level).
fn settles(ph: &Physics, g: &Gains, horizon: f64) -> bool {
    let mut ph = *ph;
    ph.sim.horizon = Some(horizon);
    let mut inst = Instance::nominal(Scenario::Step);
    let step = 1e-3;
    inst.step = [step, step, step, 1.0 + step];
    inst.initial_offset[idx::PSI] = 1.0;
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let costs = quadtune::sim::run_with::<f64>(&ph, &g.genome(), inst, &mut |t, _, cs| {
        let m = cs.error.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        if t >= 0.75 * horizon {
            late = late.max(m);
        } else if t >= 0.5 * horizon {
            early = early.max(m);
        }
    });
    !costs.diverged && (late < early || late < 1e-12)
}

/// The simulated gain margin of loop l, dB, by bisection within 1.5 dB of `guess`: the
/// upper one when `guess` > 0 (settled below it), else the lower one (settled above it).
fn simulated_gain_margin(ph: &Physics, g: &Gains, l: usize, guess: f64, w_pc: f64) -> f64 {
    // Some 200 periods of the crossover's oscillation (1 s at least).
    let horizon = (200.0 * 2.0 * PI / w_pc).clamp(1.0, 200.0);
    let run = |d: f64| settles(ph, &scaled(g, l, 10f64.powf(d / 20.0)), horizon);
    let side = if guess > 0.0 { 1.5 } else { -1.5 };
    let (mut a, mut b) = (guess - side, guess + side);
    assert!(run(a), "{} loop: not settled at {a} dB", LOOPS[l]);
    assert!(!run(b), "{} loop: settled at {b} dB", LOOPS[l]);
    for _ in 0..7 {
        let mid = 0.5 * (a + b);
        if run(mid) {
            a = mid;
        } else {
            b = mid;
        }
    }
    0.5 * (a + b)
}

fn tuned_sets(table4: &Gains) -> [(&'static str, Gains); 3] {
    let Gains::Lpid(t) = table4 else { panic!() };
    let l = |kp, ki, kd| LpidLoop { kp, ki, kd };
    // A stiffer set: faster outer loops, stronger attitude loops.
    let stiff = PerLoop {
        x: l(0.8, 0.01, 1.2),
        y: l(0.8, 0.01, 1.2),
        z: l(60.0, 30.0, 15.0),
        phi: l(3.0, 1.0, 0.4),
        theta: l(3.0, 1.0, 0.4),
        psi: l(2.0, 0.5, 0.8),
    };
    // Table 4 perturbed loop by loop.
    let f = [1.3, 0.8, 0.6, 1.5, 2.0, 0.7];
    let mut arr = t.as_array();
    for (a, k) in arr.iter_mut().zip(f) {
        *a = l(a.kp * k, a.ki * k, a.kd * k);
    }
    [
        ("Table 4", *table4),
        ("stiff", Gains::Lpid(stiff)),
        ("Table 4 perturbed", Gains::Lpid(PerLoop::from_array(arr))),
    ]
}

/// The tuner's LPID gains (`quadtune-gpu --controller lpid --seed N`, seeds 1 and 2): outer
/// loops with little gain margin, attitude loops with little phase margin.
fn tuner_sets() -> [(&'static str, Gains); 2] {
    let tuned = |seed: u32| {
        let path = format!(
            "{}/docs/linear/lpid-tuned-seed{seed}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        quadtune::config::load_gains(std::path::Path::new(&path)).unwrap()
    };
    [("tuned seed 1", tuned(1)), ("tuned seed 2", tuned(2))]
}

#[test]
fn simulated_and_linearised_gain_margins_agree_within_half_a_db() {
    let cfg = config("configs/paper-lpid.toml");
    let mut ph = cfg.physics();
    // Hover from t = 0 (the linearisation does not depend on it); no rotor limits.
    ph.reading.thrust_feedforward = true;
    ph.rotors.enabled = false;
    for (name, g) in tuned_sets(&cfg.gains) {
        let cm = classical_margins(&ph, &g).unwrap();
        assert_eq!(cm.closed_loop_stable, Some(true), "{name}");
        let mut line = format!("{name}:");
        for (l, lm) in cm.loops.iter().enumerate() {
            let m = lm.margins;
            let lin = m.gain_margin_db.unwrap();
            let sim = simulated_gain_margin(&ph, &g, l, lin, m.phase_crossover_rad_s.unwrap());
            line += &format!(" {} {lin:.2}/{sim:.2}", lm.name);
            assert!(
                (sim - lin).abs() <= 0.5,
                "{name}, {} loop: simulated {sim} dB, linearised {lin} dB",
                lm.name
            );
        }
        // The figures the guide quotes (linearised / simulated, dB).
        eprintln!("{line}");
    }
}

#[test]
fn simulated_and_linearised_lower_gain_margins_agree_within_half_a_db() {
    // The inner loops' lower margins (their phase crosses -180 deg near 1-5 rad/s; the x and
    // y loops' near 1e-3 rad/s are beyond a simulation's reach).
    let cfg = config("configs/paper-lpid.toml");
    let mut ph = cfg.physics();
    ph.reading.thrust_feedforward = true;
    ph.rotors.enabled = false;
    let cm = classical_margins(&ph, &cfg.gains).unwrap();
    let mut line = "Table 4, lower:".to_string();
    for l in [2, 3, 4, 5] {
        let m = cm.loops[l].margins;
        let lin = m.lower_gain_margin_db.unwrap();
        let w = m.lower_phase_crossover_rad_s.unwrap();
        let sim = simulated_gain_margin(&ph, &cfg.gains, l, lin, w);
        line += &format!(" {} {lin:.2}/{sim:.2}", LOOPS[l]);
        assert!(
            (sim - lin).abs() <= 0.5,
            "{} loop: simulated {sim} dB, linearised {lin} dB",
            LOOPS[l]
        );
    }
    eprintln!("{line}");
}

/// The two methods on the same loops: the search by simulation (`analysis::margins` with the
/// default criterion, on the f64 reference: 1 mm / 1 mrad steps from hover at psi = 1 rad
/// with the thrust feedforward, rotor limits off, 20 s) against the linearisation, on Table 4
/// the two other LPID sets and the tuner's two. Every loop's upper gain margin within 0.5 dB; the inner
/// loops' (z, phi, theta, psi) lower ones within 0.7 dB where their phase crossover is
/// faster than 1 rad/s, and never beyond the linearised one by more than 0.1 dB; the inner
/// loops' delay margins within one controller period and 5 % of PM / omega_c (the search
/// counts whole periods), and so are the x and y loops' where the linearised one is inside
/// the 500 ms searched (the others are checked to reach its end). Not compared: the x and y
/// loops' lower margins (their phase crossovers near 1e-3 rad/s are beyond a 20 s run).
#[test]
fn margin_search_agrees_with_the_linearisation() {
    use quadtune::analysis::margins::{simulated_margins, MarginOptions, SettleCriterion};

    let cfg = config("configs/paper-lpid.toml");
    let mut ph = cfg.physics();
    ph.reading.thrust_feedforward = true;
    ph.rotors.enabled = false;
    ph.sim.horizon = Some(20.0);
    let step = 1e-3;
    let mut instance = Instance::nominal(Scenario::Step);
    instance.step = [step, step, step, 1.0 + step];
    instance.initial_offset[idx::PSI] = 1.0;
    let options = MarginOptions {
        gain_range: [1e-3, 1e3],
        max_delay_ms: 500.0,
        rounds: 4,
        criterion: SettleCriterion::default(),
        instance,
        ..Default::default()
    };
    let mut reference = quadtune::evaluator::ReferenceEvaluator::new(0).unwrap();
    let mut failures = Vec::new();
    for (name, g) in tuned_sets(&cfg.gains).into_iter().chain(tuner_sets()) {
        let lin = classical_margins(&ph, &g).unwrap();
        let sim = simulated_margins(&ph, &g, &mut reference, &options).unwrap();
        assert!(
            sim.nominal_settles,
            "{name}: the nominal loop does not settle"
        );
        let mut line = format!("{name} (linearised / searched):");
        for (l, (lm, sm)) in lin.loops.iter().zip(&sim.loops).enumerate() {
            let m = lm.margins;
            let period_ms = sim.control_period_ms;
            let up = m.gain_margin_db.unwrap();
            line += &format!(" {} {up:.2}/{:.2} dB", lm.name, sm.gain_up_db);
            if (up - sm.gain_up_db).abs() > 0.5 {
                failures.push(format!(
                    "{name} {}: gain up {up} / {}",
                    lm.name, sm.gain_up_db
                ));
            }
            let down = m.lower_gain_margin_db.unwrap();
            line += &format!(", {down:.2}/{:.2} dB", sm.gain_down_db);
            let w_lower = m.lower_phase_crossover_rad_s.unwrap();
            let off = sm.gain_down_db - down;
            if l >= 2 && (off < -0.1 || (w_lower > 1.0 && off > 0.7)) {
                failures.push(format!(
                    "{name} {}: gain down {down} / {} (crossover {w_lower} rad/s)",
                    lm.name, sm.gain_down_db
                ));
            }
            let delay = 1e3 * m.delay_margin_s.unwrap();
            line += &format!(", {delay:.1}/{:.1} ms", sm.delay_ms);
            // The outer loops' delay margins are compared where they are inside the 500 ms
            // searched, and must reach its end where they are beyond it.
            let inside = l >= 2 || delay < 500.0;
            if inside && (delay - sm.delay_ms).abs() > period_ms + 0.05 * delay {
                failures.push(format!(
                    "{name} {}: delay {delay} / {} ms",
                    lm.name, sm.delay_ms
                ));
            }
            if !inside && !sm.delay_at_limit {
                failures.push(format!(
                    "{name} {}: delay {delay} / {} ms, not at the 500 ms end",
                    lm.name, sm.delay_ms
                ));
            }
        }
        eprintln!("{line}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
