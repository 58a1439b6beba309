//! The closed loop of src/sim/: stability of the paper's gains under the default reading,
//! divergence handling, chunked advance, f32 against f64, the outer-loop inverse and the
//! quadrature of the cost integrals.

use quadtune::evaluator::{Evaluator, ReferenceEvaluator};
use quadtune::instances::aggregate::Aggregate;
use quadtune::instances::Instance;
use quadtune::model::controller::{Gains, GENOME_LEN};
use quadtune::model::paper;
use quadtune::model::scenario::{Scenario, ALL_SCENARIOS};
use quadtune::model::{self, idx, Actuation, Trig, N_STATES};
use quadtune::num::Real;
use quadtune::sim::physics::{AltitudeSign, OuterMixing, Physics};
use quadtune::sim::{control, run, run_with, RunSetup, RunState, LPSI, LX, LY, LZ};

fn paper_gains() -> [Gains; 2] {
    [paper::nlpid_gains(), paper::lpid_gains()]
}

/// Largest |error| of each loop over the last `window` seconds of a run.
fn late_errors(
    physics: &Physics,
    genome: &[f64; GENOME_LEN],
    s: Scenario,
    window: f64,
) -> [f64; 6] {
    let t_f = physics.sim.horizon_for(s);
    let mut worst = [0.0_f64; 6];
    run_with::<f64>(physics, genome, s, &mut |t, _, cs| {
        if t >= t_f - window {
            for (w, e) in worst.iter_mut().zip(cs.error) {
                *w = w.max(e.abs());
            }
        }
    });
    worst
}

#[test]
fn paper_gains_are_stable_on_all_scenarios_under_the_default_reading() {
    let physics = Physics::default();
    for g in paper_gains() {
        for s in ALL_SCENARIOS {
            let c = run::<f64>(&physics, &g.genome(), s);
            let name = format!("{} on {}", g.kind(), s.name());
            assert!(!c.diverged, "{name} diverged after {} steps", c.steps);
            assert_eq!(c.steps, physics.sim.steps_for(s), "{name}");
            assert!(c.opi.is_finite() && c.opi > 0.0, "{name}: OPI {}", c.opi);
            assert!(c.opi < physics.divergence.penalty, "{name}: OPI {}", c.opi);
            // Over the last 20 s of the circle and helix (one period, 2 pi / 0.1 pi), the
            // last 5 s of the step and square cases (the square's last step is at 70 s):
            let window = match s {
                Scenario::Step | Scenario::Square => 5.0,
                Scenario::Circle | Scenario::Helix => 20.0,
            };
            let e = late_errors(&physics, &g.genome(), s, window);
            // altitude and yaw hold their set-points inside the 2 % band of a unit step;
            assert!(
                e[LZ] < 0.02 && e[LPSI] < 0.02,
                "{name}: late z/psi errors {e:?}"
            );
            // x and y: inside the 2 % band for the steps; on the circle (radius 1) within
            // half the radius (the paper itself reports LPID circle errors of 27 % and 18 %).
            let xy = match s {
                Scenario::Step | Scenario::Square => 0.02,
                Scenario::Circle | Scenario::Helix => 0.5,
            };
            assert!(e[LX] < xy && e[LY] < xy, "{name}: late x/y errors {e:?}");
            // The attitude loops settle too.
            assert!(
                e[3] < 0.02 && e[4] < 0.02,
                "{name}: late phi/theta errors {e:?}"
            );
        }
    }
}

#[test]
fn step_responses_reach_the_set_points() {
    // The unit steps on x, y, altitude and psi end within 1e-3 of 1 (z is eq. 3's down axis:
    // the altitude the loop tracks is -z).
    let physics = Physics::default();
    for g in paper_gains() {
        let mut last = [0.0; N_STATES];
        run_with::<f64>(&physics, &g.genome(), Scenario::Step, &mut |_, x, _| {
            last = *x
        });
        for (what, v) in [
            ("x", last[idx::X]),
            ("y", last[idx::Y]),
            ("altitude -z", -last[idx::Z]),
            ("psi", last[idx::PSI]),
        ] {
            assert!((v - 1.0).abs() < 1e-3, "{}: final {what} = {v}", g.kind());
        }
    }
}

#[test]
fn literal_z_down_reading_diverges_with_a_finite_penalty() {
    let mut physics = Physics::default();
    physics.reading.altitude = AltitudeSign::DownLiteral;
    let total = physics.sim.steps_for(Scenario::Step);
    for g in paper_gains() {
        let c = run::<f64>(&physics, &g.genome(), Scenario::Step);
        assert!(
            c.diverged,
            "{}: the z-down literal reading should diverge",
            g.kind()
        );
        assert!(c.steps < total, "{}: a diverged run stops early", g.kind());
        assert!(c.opi.is_finite(), "{}: penalty {}", g.kind(), c.opi);
        // penalty * (2 - t_div / T): above the penalty, below twice it.
        let p = physics.divergence.penalty;
        assert!(
            c.opi >= p && c.opi <= 2.0 * p,
            "{}: OPI {}",
            g.kind(),
            c.opi
        );
        let want = p * (2.0 - c.steps as f64 / total as f64);
        assert!((c.opi - want).abs() < 1e-9 * p);
        // Positive feedback on altitude: e_z = 1 - z grows as z (down) grows.
        let mut z_end = 0.0;
        run_with::<f64>(&physics, &g.genome(), Scenario::Step, &mut |_, x, _| {
            z_end = x[idx::Z]
        });
        assert!(
            z_end < 0.0,
            "{}: it runs away upwards (z = {z_end})",
            g.kind()
        );
    }
}

fn absurd_genome() -> [f64; GENOME_LEN] {
    // Gains a thousand times too large everywhere: the attitude loops' k/I is ~1e5 1/s^2,
    // far beyond what RK4 at 1 ms can follow.
    let mut g = [1e3; GENOME_LEN];
    for l in 0..6 {
        g[l * 12 + 9..l * 12 + 12].copy_from_slice(&[1.0; 3]);
    }
    g
}

#[test]
fn absurd_gains_diverge_and_are_flagged_finite() {
    let physics = Physics::default();
    for s in ALL_SCENARIOS {
        let c = run::<f64>(&physics, &absurd_genome(), s);
        assert!(c.diverged, "{}", s.name());
        assert!(c.opi.is_finite() && c.opi >= physics.divergence.penalty);
        let c32 = run::<f32>(&physics, &absurd_genome(), s);
        assert!(c32.diverged && c32.opi.is_finite(), "f32 on {}", s.name());
    }
}

#[test]
fn a_diverging_member_does_not_disturb_its_population() {
    let physics = Physics::default();
    let good = paper::nlpid_gains().genome();
    let lpid = paper::lpid_gains().genome();
    let pop = vec![good, absurd_genome(), lpid, absurd_genome(), good];
    let scenarios = [Scenario::Step, Scenario::Square];
    let mut ev = ReferenceEvaluator::new(2).unwrap();
    let out = ev
        .evaluate(&physics, &pop, &Instance::nominal_set(&scenarios))
        .unwrap();
    assert_eq!(out.len(), pop.len() * scenarios.len());
    for (g, genome) in pop.iter().enumerate() {
        for (k, &s) in scenarios.iter().enumerate() {
            let alone = run::<f64>(&physics, genome, s);
            assert_eq!(
                out[g * scenarios.len() + k],
                alone,
                "member {g} on {}",
                s.name()
            );
        }
    }
    // The tuner's mean over the instances (tune.aggregate = "mean").
    let fitness: Vec<f64> = out
        .chunks(scenarios.len())
        .map(|c| Aggregate::Mean.of(&c.iter().map(|r| r.opi).collect::<Vec<_>>(), 1.0))
        .collect();
    assert!(fitness.iter().all(|f| f.is_finite()));
    assert!(fitness[1] > fitness[0] && fitness[3] > fitness[2]);
    assert!(fitness[0] < physics.divergence.penalty && fitness[2] < physics.divergence.penalty);
}

#[test]
fn divergence_bounds_stop_the_run() {
    // A 1 m step cannot stay within |x| <= 0.5 m: flagged when x passes 0.5.
    let mut physics = Physics::default();
    physics.divergence.max_position = 0.5;
    let mut x_max = 0.0_f64;
    let mut samples = 0;
    let c = run_with::<f64>(
        &physics,
        &paper::nlpid_gains().genome(),
        Scenario::Step,
        &mut |_, x, _| {
            x_max = x_max.max(x[idx::X].abs().max(x[idx::Y].abs()).max(x[idx::Z].abs()));
            samples += 1;
        },
    );
    assert!(c.diverged);
    assert!(c.steps < physics.sim.steps_for(Scenario::Step));
    assert!(
        x_max <= 0.5,
        "samples after the bound was crossed were observed: {x_max}"
    );
    assert_eq!(samples, c.steps);
}

fn chunked<T: Real + PartialEq>(
    physics: &Physics,
    genome: &[f64; GENOME_LEN],
    s: Scenario,
    chunk: u32,
) where
    T::Mask: PartialEq,
{
    let su = RunSetup::<T>::new(physics, genome, s);
    let mut one = RunState::new(&su);
    let mut trace_one = Vec::new();
    one.advance(&su, u32::MAX, &mut |t, x, _| trace_one.push((t, *x)));
    let mut parts = RunState::new(&su);
    let mut trace_parts = Vec::new();
    let mut calls = 0;
    while !parts.finished(&su) {
        let n = parts.advance(&su, chunk, &mut |t, x, _| trace_parts.push((t, *x)));
        assert!(n <= chunk && n > 0);
        calls += 1;
    }
    let samples = trace_one.len() as u32;
    assert_eq!(
        calls,
        samples.div_ceil(chunk),
        "chunk {chunk}, {samples} samples"
    );
    assert_eq!(parts.advance(&su, chunk, &mut |_, _, _| ()), 0);
    assert_eq!(trace_one.len(), trace_parts.len());
    assert_eq!(trace_one, trace_parts, "chunk {chunk}");
    assert_eq!(one.x, parts.x);
    assert_eq!(one.e_int, parts.e_int);
    assert_eq!(one.itae, parts.itae);
    assert_eq!(one.usqr, parts.usqr);
    assert_eq!(one.sample, parts.sample);
    assert_eq!(one.diverged, parts.diverged);
    assert_eq!(one.costs(physics, &su), parts.costs(physics, &su));
}

#[test]
fn chunked_advance_equals_one_shot() {
    let mut physics = Physics::default();
    physics.sim.horizon = Some(12.0);
    for g in paper_gains() {
        for chunk in [1, 997, 5000] {
            chunked::<f64>(&physics, &g.genome(), Scenario::Step, chunk);
            chunked::<f32>(&physics, &g.genome(), Scenario::Circle, chunk);
        }
    }
    // A diverging run too (it stops mid-chunk).
    chunked::<f64>(&physics, &absurd_genome(), Scenario::Step, 7);
    // And the every-stage reading.
    physics.reading.control_update = quadtune::sim::physics::ControlUpdate::EveryStage;
    chunked::<f64>(
        &physics,
        &paper::nlpid_gains().genome(),
        Scenario::Square,
        333,
    );
}

#[test]
fn run_takes_n_plus_one_samples() {
    let mut physics = Physics::default();
    physics.sim.dt = 0.01;
    physics.sim.horizon = Some(3.0);
    let mut ts = Vec::new();
    let c = run_with::<f64>(
        &physics,
        &paper::nlpid_gains().genome(),
        Scenario::Step,
        &mut |t, _, _| ts.push(t),
    );
    assert_eq!(ts.len(), 301);
    assert_eq!(c.steps, 300);
    assert_eq!(ts[0], 0.0);
    assert!((ts[300] - 3.0).abs() < 1e-12);
}

/// Measured on the paper's gains (dt = 1 ms, default reading), f32 against f64, worst case over
/// both controllers and all four scenarios (`cargo run --release --example f32_vs_f64`), with
/// the plant state, the error integrals and the cost sums all Kahan-compensated:
///   USQR, per axis:  relative 1.0e-6                                  -> tolerance 1e-4
///   OPI:             relative 2.5e-6                                  -> tolerance 1e-4
///   ITAE, per axis:  relative 5.7e-5 (LPID square, z), except z on the helix, whose reference
///                    grows to 20 m (8.6e-3): ITAE relative 1e-3, z on the helix 2e-2
/// Without compensation the f32 error integral of z (~0.4, ulp 3e-8) stopped moving once
/// dt |e_z| fell below half an ulp, leaving a steady error: ITAE_z was off by 5-22 %.
#[test]
fn f32_and_f64_runs_agree() {
    let physics = Physics::default();
    for g in paper_gains() {
        for s in ALL_SCENARIOS {
            let a = run::<f64>(&physics, &g.genome(), s);
            let b = run::<f32>(&physics, &g.genome(), s);
            let name = format!("{} on {}", g.kind(), s.name());
            assert!(!a.diverged && !b.diverged, "{name}");
            assert_eq!(a.steps, b.steps);
            for ax in 0..6 {
                let helix_z = s == Scenario::Helix && ax == 2;
                let tol = if helix_z { 2e-2 } else { 1e-3 } * a.itae[ax];
                let d = (a.itae[ax] - b.itae[ax]).abs();
                assert!(
                    d < tol,
                    "{name} axis {ax}: ITAE {} vs {} (tol {tol})",
                    a.itae[ax],
                    b.itae[ax]
                );
                let d = (a.usqr[ax] - b.usqr[ax]).abs();
                assert!(
                    d < 1e-4 * a.usqr[ax],
                    "{name} axis {ax}: USQR {} vs {}",
                    a.usqr[ax],
                    b.usqr[ax]
                );
            }
            assert!(
                (a.opi - b.opi).abs() < 1e-4 * a.opi,
                "{name}: OPI {} vs {}",
                a.opi,
                b.opi
            );
        }
        let mut xs = Vec::new();
        run_with::<f64>(&physics, &g.genome(), Scenario::Step, &mut |_, x, _| {
            xs.push(*x)
        });
        let mut k = 0;
        let mut worst = 0.0_f64;
        run_with::<f32>(&physics, &g.genome(), Scenario::Step, &mut |_, x, _| {
            for i in 0..N_STATES {
                worst = worst.max((x[i] as f64 - xs[k][i]).abs());
            }
            k += 1;
        });
        assert_eq!(k, xs.len());
        assert!(worst < 1e-3, "{}: states differ by {worst}", g.kind());
    }
}

/// A genome whose only non-zero law is U = e on the x and y loops (k11 = 1, alpha = 1), and
/// whose thrust is the feed-forward m g alone.
fn unit_xy_genome() -> [f64; GENOME_LEN] {
    let mut g = [0.0; GENOME_LEN];
    for l in 0..6 {
        g[l * 12 + 9..l * 12 + 12].copy_from_slice(&[1.0; 3]);
    }
    g[0] = 1.0;
    g[12] = 1.0;
    g
}

/// The inertial (x, y) acceleration eq. 3 gives at rest at an attitude, thrust f.
fn xy_accel(physics: &Physics, phi: f64, theta: f64, psi: f64, f: f64) -> (f64, f64) {
    let plant = model::Plant::<f64>::new(&physics.vehicle, &physics.wind);
    let mut s = [0.0; N_STATES];
    s[idx::PHI] = phi;
    s[idx::THETA] = theta;
    s[idx::PSI] = psi;
    let d = model::derivative(
        &plant,
        &s,
        &Actuation {
            thrust: f,
            torque: [0.0; 3],
        },
    );
    let r = model::rotation(&Trig::of(phi, theta, psi));
    let acc = |row: usize| r[row][0] * d[idx::U] + r[row][1] * d[idx::V] + r[row][2] * d[idx::W];
    (acc(0), acc(1))
}

#[test]
fn outer_loop_inverts_the_small_angle_translational_dynamics() {
    // Eq. 13-15's intent: the attitude set-points make the plant's (x, y)'' equal (U_x, U_y).
    // The "exact-inverse" reading does that at every yaw.
    let mut physics = Physics::default();
    physics.reading.thrust_feedforward = true;
    physics.reading.outer_mixing = OuterMixing::ExactInverse;
    let su = RunSetup::<f64>::new(&physics, &unit_xy_genome(), Scenario::Step);
    let mg = physics.vehicle.hover_thrust();
    for psi in [0.0, 0.4, 1.3, -2.2, 3.0] {
        for (ux, uy) in [(1e-3, 0.0), (0.0, 1e-3), (-7e-4, 4e-4)] {
            let mut x = [0.0; N_STATES];
            x[idx::X] = 1.0 - ux; // step reference 1: e_x = U_x
            x[idx::Y] = 1.0 - uy;
            x[idx::PSI] = psi;
            let cs = control(&su, 0.0, &x, &[0.0; N_STATES], &mut |_, _, rate| {
                (rate, 0.0)
            });
            assert!((cs.control[LX] - ux).abs() < 1e-15 && (cs.control[LY] - uy).abs() < 1e-15);
            assert!(
                (cs.control[LZ] - mg).abs() < 1e-12,
                "thrust {}",
                cs.control[LZ]
            );
            let [phi_de, theta_de] = cs.attitude_setpoint;
            let (ax, ay) = xy_accel(&physics, phi_de, theta_de, psi, cs.control[LZ]);
            let scale = ux.abs().max(uy.abs());
            assert!(
                (ax - ux).abs() < 1e-3 * scale && (ay - uy).abs() < 1e-3 * scale,
                "psi {psi}: wanted ({ux}, {uy}), the set-points give ({ax}, {ay})"
            );
        }
    }
}

#[test]
fn printed_eq15_is_not_the_inverse_and_cannot_steer_x_at_zero_yaw() {
    // Eq. 15 as printed (the default reading, see docs/reproduction.md point 3): its rows
    // [-s, c] and [-s, -c] are dependent at psi = 0, where a U_x request makes no tilt at all,
    // and a U_y request also pitches, accelerating x.
    let mut physics = Physics::default();
    physics.reading.thrust_feedforward = true;
    physics.reading.outer_mixing = OuterMixing::PaperEq15;
    let su = RunSetup::<f64>::new(&physics, &unit_xy_genome(), Scenario::Step);
    let at = |psi: f64, ux: f64, uy: f64| {
        let mut x = [0.0; N_STATES];
        x[idx::X] = 1.0 - ux;
        x[idx::Y] = 1.0 - uy;
        x[idx::PSI] = psi;
        let cs = control(&su, 0.0, &x, &[0.0; N_STATES], &mut |_, _, rate| {
            (rate, 0.0)
        });
        let [phi_de, theta_de] = cs.attitude_setpoint;
        (
            phi_de,
            theta_de,
            xy_accel(&physics, phi_de, theta_de, psi, cs.control[LZ]),
        )
    };
    let (phi_de, theta_de, _) = at(0.0, 1e-3, 0.0);
    assert!(
        phi_de.abs() < 1e-15 && theta_de.abs() < 1e-15,
        "{phi_de} {theta_de}"
    );
    let (_, _, (ax, _)) = at(0.0, 0.0, 1e-3);
    assert!(
        ax.abs() > 0.5e-3,
        "paper-eq15 should couple U_y into x'' ({ax})"
    );
    // At the scenarios' psi = 1 rad it does steer x (x'' has the sign of U_x).
    let (_, _, (ax, _)) = at(1.0, 1e-3, 0.0);
    assert!(ax > 0.5e-3, "x'' = {ax} for U_x = 1e-3 at psi = 1");
}

#[test]
fn cost_integrals_are_trapezoids_of_the_samples() {
    // Zero gains and the m g feed-forward: the vehicle hovers at the origin, so each step's
    // error is exactly 1 and U_z = m g. Trapezoid: ITAE = int_0^T t dt = T^2/2 (exact for a
    // linear integrand; a rectangle rule would add T dt / 2), USQR_z = (m g)^2 T.
    let mut physics = Physics::default();
    physics.reading.thrust_feedforward = true;
    physics.sim.horizon = Some(10.0);
    let mut genome = [0.0; GENOME_LEN];
    for l in 0..6 {
        genome[l * 12 + 9..l * 12 + 12].copy_from_slice(&[1.0; 3]);
    }
    let t_f = 10.0_f64;
    let mg = physics.vehicle.hover_thrust();
    let c = run::<f64>(&physics, &genome, Scenario::Step);
    assert!(!c.diverged);
    for ax in [LX, LY, LZ, LPSI] {
        assert!(
            (c.itae[ax] - t_f * t_f / 2.0).abs() < 1e-8,
            "axis {ax}: ITAE {}",
            c.itae[ax]
        );
    }
    assert!(c.itae[3].abs() < 1e-12 && c.itae[4].abs() < 1e-12);
    assert!(
        (c.usqr[LZ] - mg * mg * t_f).abs() < 1e-8,
        "USQR_z {}",
        c.usqr[LZ]
    );
    for ax in [LX, LY, 3, 4, LPSI] {
        assert_eq!(c.usqr[ax], 0.0);
    }
    // The same in f32 (Kahan-summed): within a few ulps of the sums.
    let c = run::<f32>(&physics, &genome, Scenario::Step);
    assert!((c.itae[LX] - 50.0).abs() < 1e-4, "f32 ITAE {}", c.itae[LX]);
    assert!(
        (c.usqr[LZ] - mg * mg * t_f).abs() < 1e-3 * mg * mg,
        "f32 USQR {}",
        c.usqr[LZ]
    );
    // The OPI of eq. 19 from those integrals.
    let c = run::<f64>(&physics, &genome, Scenario::Step);
    let w = physics.cost;
    assert!((c.opi - w.opi(&c.itae, &c.usqr)).abs() < 1e-12 * c.opi);
}

#[test]
fn controller_error_integral_is_a_trapezoid_from_zero() {
    // Only k31 = 2 on x (U_x = 2 int e_x), everything else zero, thrust feed-forward: the vehicle
    // hovers, e_x = 1, so U_x(t_k) = 2 t_k exactly.
    let mut physics = Physics::default();
    physics.reading.thrust_feedforward = true;
    physics.sim.horizon = Some(2.0);
    let mut genome = [0.0; GENOME_LEN];
    for l in 0..6 {
        genome[l * 12 + 9..l * 12 + 12].copy_from_slice(&[1.0; 3]);
    }
    genome[4] = 2.0;
    // Keep the attitude set-points from moving the vehicle: no attitude gains, so no torque.
    let mut seen = 0;
    run_with::<f64>(&physics, &genome, Scenario::Step, &mut |t, _, cs| {
        assert!(
            (cs.control[LX] - 2.0 * t).abs() < 1e-12,
            "t {t}: U_x {}",
            cs.control[LX]
        );
        seen += 1;
    });
    assert_eq!(seen, 2001);
}

#[test]
fn controller_error_integral_of_a_varying_error_is_the_trapezoid() {
    // The circle, with only k31 = 1 on x and the m g feed-forward: no torque ever acts, so the
    // vehicle hovers at its initial x = 0.1 and e_x(t) = x_ref(t) - 0.1 is known in closed form:
    // x_ref = 0 before 5 s, cos(w t) after (continuous: cos(5 w) = cos(pi/2) = 0), so
    // int_0^t e_x = -0.1 t + [t >= 5] (sin(w t) - 1) / w. The trapezoid is within
    // ~dt^2 of it; a rectangle rule would be off by ~dt/2 |e| ~ 5e-4.
    let mut physics = Physics::default();
    physics.reading.thrust_feedforward = true;
    physics.sim.horizon = Some(20.0);
    let mut genome = [0.0; GENOME_LEN];
    for l in 0..6 {
        genome[l * 12 + 9..l * 12 + 12].copy_from_slice(&[1.0; 3]);
    }
    genome[4] = 1.0;
    let w = quadtune::model::scenario::CIRCLE_RATE;
    let mut worst = 0.0_f64;
    let mut x_seen = Vec::new();
    run_with::<f64>(&physics, &genome, Scenario::Circle, &mut |t, x, cs| {
        let exact = -0.1 * t
            + if t >= 5.0 {
                ((w * t).sin() - 1.0) / w
            } else {
                0.0
            };
        worst = worst.max((cs.control[LX] - exact).abs());
        x_seen.push(x[idx::X]);
    });
    assert!(worst < 1e-6, "U_x = int e_x off by {worst}");
    assert!(
        x_seen.iter().all(|&x| (x - 0.1).abs() < 1e-12),
        "the vehicle moved"
    );
}

#[test]
fn zoh_converges_at_first_order_to_the_continuous_controller() {
    // The zero-order hold delays the control by up to one step, an O(dt) perturbation; the
    // every-stage controller at a fine step is the continuous limit. Halving dt must halve the
    // ZOH's distance to it.
    for g in paper_gains() {
        let costs = |dt: f64, update: quadtune::sim::physics::ControlUpdate| {
            let mut p = Physics::default();
            p.sim.dt = dt;
            p.reading.control_update = update;
            let c = run::<f64>(&p, &g.genome(), Scenario::Step);
            assert!(!c.diverged);
            [c.itae[LZ], c.usqr[LZ], c.itae[LPSI]]
        };
        use quadtune::sim::physics::ControlUpdate::{EveryStage, Zoh};
        let limit = costs(5e-4, EveryStage);
        let coarse = costs(2e-3, Zoh);
        let fine = costs(1e-3, Zoh);
        for i in 0..3 {
            let ratio = (coarse[i] - limit[i]) / (fine[i] - limit[i]);
            assert!(
                (1.7..2.3).contains(&ratio),
                "{} quantity {i}: error ratio {ratio} ({} {} -> {})",
                g.kind(),
                coarse[i],
                fine[i],
                limit[i]
            );
        }
    }
}

#[test]
fn every_stage_costs_converge_with_the_integrator() {
    // With the controller at every stage, the cost integrals are integrated by the same RK4
    // stages as the trajectory: every ITAE and USQR at dt = 1 ms is within 1e-5 relative of
    // the same cost at dt = 0.1 ms (the trapezoid over step samples left the LPID's USQR_psi
    // 7.5e-4 away). Where the dynamics are smooth: the NLPID under the default reading, and
    // both controllers with m/T at the hover thrust. (The paper's LPID commands thrust down to
    // -19.6 N, below the floor of the live m/T: that kink in the dynamics limits any fixed-step
    // integrator to low order, whatever the quadrature; see docs/performance.md.)
    use quadtune::sim::physics::ControlUpdate::EveryStage;
    use quadtune::sim::physics::OuterThrust;
    let [nlpid, lpid] = paper_gains();
    let costs = |g: &Gains, hover: bool, dt: f64| {
        let mut p = Physics::default();
        p.sim.dt = dt;
        p.reading.control_update = EveryStage;
        if hover {
            p.reading.outer_thrust = OuterThrust::Hover;
        }
        let c = run::<f64>(&p, &g.genome(), Scenario::Step);
        assert!(!c.diverged);
        c
    };
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    for (g, hover) in [(&nlpid, false), (&nlpid, true), (&lpid, true)] {
        let (coarse, fine) = (costs(g, hover, 1e-3), costs(g, hover, 1e-4));
        for a in 0..6 {
            for (what, c, f) in [
                ("ITAE", coarse.itae[a], fine.itae[a]),
                ("USQR", coarse.usqr[a], fine.usqr[a]),
            ] {
                assert!(
                    rel(c, f) <= 1e-5,
                    "{} (hover m/T: {hover}) {what}_{}: {c} at 1 ms vs {f} at 0.1 ms (rel {:.2e})",
                    g.kind(),
                    quadtune::sim::cost::AXES[a],
                    rel(c, f)
                );
            }
        }
        assert!(rel(coarse.opi, fine.opi) <= 1e-5);
    }
    // Fourth order: halving dt divides the LPID's USQR_psi error by about 16 (a trapezoid: 4).
    let reference = costs(&lpid, true, 1e-4).usqr[5];
    let e2 = (costs(&lpid, true, 2e-3).usqr[5] - reference).abs();
    let e1 = (costs(&lpid, true, 1e-3).usqr[5] - reference).abs();
    assert!(
        (10.0..24.0).contains(&(e2 / e1)),
        "error ratio {} ({e2:.3e} -> {e1:.3e})",
        e2 / e1
    );
}
