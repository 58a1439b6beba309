//! Scenario instances on the CPU paths: the nominal case is reproduced exactly, a gust moves
//! the vehicle as its force predicts, Dryden turbulence has its specified variance and
//! correlation, the rotor stage keeps every speed in its bounds, and the draws are keyed.

use quadtune::evaluator::{Evaluator, LanesEvaluator};
use quadtune::instances::disturbance::{Disturbance, DrydenFilter, FilterState, TURBULENCE_BLOCK};
use quadtune::instances::{Gust, Instance, Turbulence};
use quadtune::model::paper::nlpid_gains;
use quadtune::model::scenario::Scenario;
use quadtune::model::{idx, Actuation, RotorLimits, RotorStage, Vehicle};
use quadtune::num::philox::normals4;
use quadtune::sim::physics::Physics;
use quadtune::sim::{run, run_with, RunCosts};

fn short(horizon: f64) -> Physics {
    let mut p = Physics::default();
    p.sim.horizon = Some(horizon);
    p
}

fn same_bits(a: &RunCosts, b: &RunCosts) -> bool {
    let bits = |c: &RunCosts| {
        let mut v: Vec<u64> = c.itae.iter().chain(&c.usqr).map(|x| x.to_bits()).collect();
        v.push(c.opi.to_bits());
        v
    };
    bits(a) == bits(b) && a.steps == b.steps && a.diverged == b.diverged
}

/// An instance that goes through every disturbance code path while disturbing nothing.
fn inert(scenario: Scenario) -> Instance {
    Instance {
        gust: Some(Gust {
            amplitude: 0.0,
            direction: [1.0, 0.0, 0.0],
            start: 0.5,
            length: 1.0,
        }),
        control_period: Some(1e-3),
        seed: 99,
        ..Instance::nominal(scenario)
    }
}

#[test]
fn factors_of_one_reproduce_the_nominal_scenario_exactly() {
    let ph = short(3.0);
    let g = nlpid_gains().genome();
    let mut lanes = LanesEvaluator::new(1).unwrap();
    for s in quadtune::model::scenario::ALL_SCENARIOS {
        let nominal = run::<f64>(&ph, &g, s);
        assert!(
            same_bits(&nominal, &run::<f64>(&ph, &g, inert(s))),
            "{s:?} f64"
        );
        let a = lanes.evaluate(&ph, &[g], &[Instance::nominal(s)]).unwrap();
        let b = lanes.evaluate(&ph, &[g], &[inert(s)]).unwrap();
        assert!(same_bits(&a[0], &b[0]), "{s:?} lanes");
    }
    let mut every = ph;
    every.reading.control_update = quadtune::sim::physics::ControlUpdate::EveryStage;
    let s = Scenario::Step;
    let inert_es = Instance {
        control_period: None,
        ..inert(s)
    };
    assert!(same_bits(
        &run::<f64>(&every, &g, s),
        &run::<f64>(&every, &g, inert_es)
    ));
}

#[test]
fn wide_rotor_limits_change_nothing_and_tight_ones_do() {
    let g = nlpid_gains().genome();
    let free = short(3.0);
    let mut wide = free;
    wide.rotors = RotorLimits {
        enabled: true,
        max_speed: 1e4,
        time_constant: 0.0,
    };
    let a = run::<f64>(&free, &g, Scenario::Step);
    assert!(same_bits(&a, &run::<f64>(&wide, &g, Scenario::Step)));
    let mut tight = free;
    tight.rotors.enabled = true;
    tight.rotors.max_speed = 200.0; // thrust-to-weight 1.3: the climb saturates
    let b = run::<f64>(&tight, &g, Scenario::Step);
    assert!(b.itae[2] > a.itae[2], "{} vs {}", b.itae[2], a.itae[2]);
}

#[test]
fn rotor_speeds_never_leave_their_bounds() {
    use rand::{Rng, SeedableRng};
    let v = Vehicle::default();
    let lim = RotorLimits {
        enabled: true,
        max_speed: 250.0,
        time_constant: 0.0,
    };
    let stage = RotorStage::<f64>::new(&v, v.arm_length, &lim);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let max_sq = 250.0f64 * 250.0;
    for _ in 0..10_000 {
        let a = Actuation {
            thrust: rng.random_range(-10.0..40.0),
            torque: [
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-0.2..0.2),
            ],
        };
        let out = stage.limit(&a);
        for s in stage.squared_speeds(&out) {
            assert!(
                s >= -1e-9 * max_sq && s <= max_sq * (1.0 + 1e-9),
                "{s} from {a:?}"
            );
        }
        // Inside the limits the command passes unchanged.
        let inside = stage
            .squared_speeds(&a)
            .iter()
            .all(|&s| (0.0..=max_sq).contains(&s));
        if inside {
            assert_eq!(out, a);
        }
    }
    assert!((lim.thrust_to_weight(&v) - 2.02).abs() < 0.01);
}

/// Body-frame velocity u right after a 1-cosine gust along x_body, against the same run
/// without it, on a hover (zero steps, thrust feed-forward): about the impulse over m.
#[test]
fn a_one_cosine_gust_moves_the_vehicle_as_its_force_predicts() {
    let mut ph = short(1.0);
    ph.reading.thrust_feedforward = true;
    let g = nlpid_gains().genome();
    let hover = Instance {
        step: [0.0; 4],
        ..Instance::nominal(Scenario::Step)
    };
    let (amp, start, len) = (1.0, 0.2, 0.1);
    for (dir, state, pos) in [
        ([1.0, 0.0, 0.0], idx::U, idx::X),
        ([0.0, -2.0, 0.0], idx::V, idx::Y),
    ] {
        let gusty = Instance {
            gust: Some(Gust {
                amplitude: amp,
                direction: dir,
                start,
                length: len,
            }),
            ..hover
        };
        let at_end = |inst: Instance| {
            let mut v = (0.0, 0.0);
            run_with::<f64>(&ph, &g, inst, &mut |t, x, _| {
                if (t - (start + len)).abs() < 1e-9 {
                    v = (x[state], x[pos]);
                }
            });
            v
        };
        let (v0, p0) = at_end(hover);
        let (v1, p1) = at_end(gusty);
        let sign = dir[0] + dir[1];
        let sign = sign.signum();
        // Impulse of the 1-cosine: amplitude * length / 2.
        let expected = sign * amp * len / 2.0 / Vehicle::default().mass;
        let dv = v1 - v0;
        assert!(v0.abs() < 1e-9, "the hover is at rest: {v0}");
        assert!(
            (dv - expected).abs() < 0.05 * expected.abs(),
            "dv {dv} expected {expected}"
        );
        assert!((p1 - p0) * sign > 0.0, "moved the wrong way: {}", p1 - p0);
    }
}

/// The per-step Dryden filter: variance sigma^2 and the MIL-F-8785C correlations
/// R_u = s^2 exp(-x/tau), R_w = s^2 (1 - x/(2 tau)) exp(-x/tau), tau = L/V, within sampling
/// error of a 5000 s record.
#[test]
fn dryden_turbulence_has_its_variance_and_correlation() {
    let dt = 0.002;
    let t = Turbulence {
        sigma: [1.5, 1.0, 0.7],
        length: [2.0, 2.0, 2.0],
        airspeed: 10.0,
        drag: 1.0,
    };
    let tau = t.length[0] / t.airspeed;
    let f = DrydenFilter::new(&t, dt);
    let n = 2_500_000usize;
    let mut st = FilterState::default();
    let mut series = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    for k in 0..n + 2000 {
        let force = f.force(&st);
        let z = normals4([k as u32, TURBULENCE_BLOCK, 0, 0], [7, 0]);
        f.advance(&mut st, [z[0], z[1], z[2]]);
        if k >= 2000 {
            for i in 0..3 {
                series[i].push(force[i]);
            }
        }
    }
    let cov = |x: &[f64], lag: usize| {
        let m = x.len() - lag;
        (0..m).map(|i| x[i] * x[i + lag]).sum::<f64>() / m as f64
    };
    // Independent samples in the record: about T / (2 tau) = 12,500: 1 % on the variance.
    for (i, s) in t.sigma.iter().enumerate() {
        let var = cov(&series[i], 0);
        assert!(
            (var / (s * s) - 1.0).abs() < 0.05,
            "axis {i}: variance {var} vs {}",
            s * s
        );
        for lag_tau in [0.5, 1.0, 2.0] {
            let lag = (lag_tau * tau / dt).round() as usize;
            let x = lag as f64 * dt / tau;
            let expect = if i == 0 {
                (-x).exp()
            } else {
                (1.0 - x / 2.0) * (-x).exp()
            };
            let r = cov(&series[i], lag) / (s * s);
            assert!(
                (r - expect).abs() < 0.04,
                "axis {i} lag {lag_tau} tau: {r} vs {expect}"
            );
        }
    }
}

#[test]
fn draws_are_keyed_by_seed_and_step() {
    let inst = Instance {
        noise: [0.01; 12],
        turbulence: Some(Turbulence {
            sigma: [1.0; 3],
            length: [3.0; 3],
            airspeed: 5.0,
            drag: 0.25,
        }),
        seed: 11,
        ..Instance::nominal(Scenario::Step)
    };
    let walk = |inst: &Instance| {
        let d = Disturbance::new(inst, 1e-3);
        let mut st = FilterState::default();
        (0..500)
            .map(|k| d.step(&mut st, k, k as f64 * 1e-3))
            .collect::<Vec<_>>()
    };
    let a = walk(&inst);
    assert_eq!(a, walk(&inst), "a rerun draws the same noise");
    let b = walk(&Instance { seed: 12, ..inst });
    assert!(a.iter().zip(&b).all(|(x, y)| x.noise[0] != y.noise[0]));
    // The noise has the stated standard deviation.
    let sd = (a.iter().map(|s| s.noise[3] * s.noise[3]).sum::<f64>() / a.len() as f64).sqrt();
    assert!((sd / 0.01 - 1.0).abs() < 0.2, "{sd}");
}

#[test]
fn noise_and_a_slower_autopilot_change_the_costs_but_not_by_much() {
    let ph = short(10.0);
    let g = nlpid_gains().genome();
    let nominal = run::<f64>(&ph, &g, Scenario::Step);
    let noisy = run::<f64>(
        &ph,
        &g,
        Instance {
            noise: [0.002; 12],
            seed: 5,
            ..Instance::nominal(Scenario::Step)
        },
    );
    let slow = run::<f64>(
        &ph,
        &g,
        Instance {
            control_period: Some(4e-3),
            ..Instance::nominal(Scenario::Step)
        },
    );
    for c in [&noisy, &slow] {
        assert!(!c.diverged && c.opi != nominal.opi);
        assert!(
            (c.opi / nominal.opi - 1.0).abs() < 0.1,
            "{} vs {}",
            c.opi,
            nominal.opi
        );
    }
    // Noise the controller reacts to makes the controls move: more oscillation.
    assert!(noisy.oscillation[3] > nominal.oscillation[3]);
}

#[test]
fn bad_instances_name_the_field() {
    let bad = Instance {
        mass_factor: 0.0,
        ..Instance::nominal(Scenario::Step)
    };
    let e = bad.validate("scenarios.instances[2]", 1e-3).unwrap_err().0;
    assert!(
        e.contains("scenarios.instances[2].mass_factor") && e.contains("[0.1, 10]"),
        "{e}"
    );
    let bad = Instance {
        control_period: Some(2.5e-3),
        ..Instance::nominal(Scenario::Step)
    };
    let e = bad.validate("i", 1e-3).unwrap_err().0;
    assert!(e.contains("control_period"), "{e}");
    let mut lanes = LanesEvaluator::new(1).unwrap();
    let e = lanes
        .evaluate(&short(1.0), &[nlpid_gains().genome()], &[bad])
        .unwrap_err()
        .to_string();
    assert!(e.contains("control_period"), "{e}");
}

#[test]
fn the_flyable_penalty_reads_still_air_noise_free_runs() {
    use quadtune::tuning::problem::oscillation_probes;
    let quiet = Instance::nominal(Scenario::Step);
    let noisy = Instance {
        noise: [0.01; 12],
        mass_factor: 1.1,
        wind_force: [0.5, 0.0, 0.0],
        seed: 4,
        ..quiet
    };
    // Quiet instances are their own probes; nothing is added.
    let mut runs = vec![noisy, quiet, noisy];
    assert_eq!(oscillation_probes(&mut runs), vec![1]);
    assert_eq!(runs.len(), 3);
    // Every instance disturbed: the nominal instance of the first one's reference is added.
    let mut runs = vec![
        Instance {
            step: [2.0, 0.0, 1.0, 0.0],
            ..noisy
        },
        noisy,
    ];
    assert_eq!(oscillation_probes(&mut runs), vec![2]);
    assert_eq!(
        runs[2],
        Instance {
            step: [2.0, 0.0, 1.0, 0.0],
            ..Instance::nominal(Scenario::Step)
        }
    );
}

/// The motor lag's held value is the exact mean of the first-order response over each step:
/// summed over the steps it gives the integral of 1 - exp(-t/tau) for a unit step.
#[test]
fn the_motor_lag_delivers_the_exact_impulse() {
    use quadtune::model::MotorLag;
    let (tau, dt, n) = (0.05, 1e-3, 200);
    let lag = MotorLag::<f64>::new(tau, dt);
    let mut state = [0.0; 4];
    let target = [1.0, 2.0, 0.5, 0.0];
    let mut impulse = [0.0; 4];
    for _ in 0..n {
        let mean = lag.step(&mut state, &target);
        for i in 0..4 {
            impulse[i] += mean[i] * dt;
        }
    }
    let t = n as f64 * dt;
    let unit = t - tau * (1.0 - (-t / tau).exp());
    for i in 0..4 {
        assert!(
            (impulse[i] - target[i] * unit).abs() < 1e-12,
            "{i}: {}",
            impulse[i]
        );
        let end = target[i] * (1.0 - (-t / tau).exp());
        assert!((state[i] - end).abs() < 1e-12);
    }
}

#[test]
fn a_slower_motor_moves_the_costs_further() {
    let g = nlpid_gains().genome();
    let mut ph = short(5.0);
    ph.rotors.enabled = true;
    let at = |tau: f64| {
        let mut p = ph;
        p.rotors.time_constant = tau;
        run::<f64>(&p, &g, Scenario::Step)
    };
    let none = at(0.0);
    let tiny = at(1e-7);
    let (fast, slow) = (at(0.01), at(0.05));
    let gap = |c: &RunCosts| (c.opi / none.opi - 1.0).abs();
    assert!(gap(&tiny) < 1e-6, "tau -> 0 is no lag: {}", gap(&tiny));
    assert!(!fast.diverged && !slow.diverged);
    assert!(
        gap(&fast) > 1e-6 && gap(&slow) > gap(&fast),
        "{} {}",
        gap(&fast),
        gap(&slow)
    );
    // A lag without the rotor stage is a configuration error naming the field.
    let mut bad = quadtune::config::Config::default();
    bad.rotors.time_constant = 0.02;
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("rotors.time_constant") && e.contains("rotors.enabled"),
        "{e}"
    );
}

#[test]
fn the_lanes_fly_the_motor_lag_as_the_reference_does() {
    use quadtune::evaluator::ReferenceEvaluator;
    let mut ph = short(5.0);
    ph.rotors.enabled = true;
    ph.rotors.time_constant = 0.03;
    let g = nlpid_gains().genome();
    let inst = [Instance::nominal(Scenario::Step)];
    let l = LanesEvaluator::new(1)
        .unwrap()
        .evaluate(&ph, &[g], &inst)
        .unwrap();
    let r = ReferenceEvaluator::new(1)
        .unwrap()
        .evaluate(&ph, &[g], &inst)
        .unwrap();
    // The GPU parity tolerance on the OPI (tests/it/parity.rs).
    assert!(
        (l[0].opi / r[0].opi - 1.0).abs() < 1e-3,
        "{} vs {}",
        l[0].opi,
        r[0].opi
    );
    let free = run::<f64>(&short(5.0), &g, Scenario::Step);
    assert_ne!(r[0].opi, free.opi);
}
