//! Theorem 1 (src/analysis/hurwitz.rs) against a numeric eigen-decomposition of A_c (nalgebra).

use nalgebra::Matrix3;
use quadtune::analysis::hurwitz::{check, closed_loop_matrix, deltas, loop_h, LoopHurwitz};
use quadtune::model::controller::{nlpid, Gains, LpidLoop, NlpidLoop, PerLoop};
use quadtune::model::paper;
use quadtune::model::Vehicle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A_c built independently of src/analysis/hurwitz.rs: the error dynamics of the proof,
/// e0' = e1, e1' = e2, e2' = -h U, with U the simulator's own control law (eq. 6 with
/// alpha = 1 and k_i2 = 0, parameters in genome order) applied to each unit error. A wrong
/// gain-to-coefficient mapping in the Hurwitz check would disagree with it.
fn a_c_from_the_law(h: f64, k: [f64; 3]) -> [[f64; 3]; 3] {
    let p = [
        k[0], 0.0, k[1], 0.0, k[2], 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0,
    ];
    // nlpid(p, e, e', integral of e) with the state (e0, e1, e2) = (integral, e, e').
    let u = |e0: f64, e1: f64, e2: f64| nlpid(&p, e1, e2, e0);
    [
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [
            -h * u(1.0, 0.0, 0.0),
            -h * u(0.0, 1.0, 0.0),
            -h * u(0.0, 0.0, 1.0),
        ],
    ]
}

#[test]
fn closed_loop_matrix_is_the_law_s() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100 {
        let h = log_uniform(&mut rng, 1e-2, 1e3);
        let k = [0, 1, 2].map(|_| log_uniform(&mut rng, 1e-4, 1e2));
        assert_eq!(
            closed_loop_matrix(h, k[0], k[1], k[2]),
            a_c_from_the_law(h, k)
        );
    }
}

/// Largest real part of the eigenvalues of A_c(h, k1, k2, k3).
fn abscissa(h: f64, k: [f64; 3]) -> f64 {
    let a = a_c_from_the_law(h, k);
    let m = Matrix3::from_row_slice(&[
        a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], a[2][0], a[2][1], a[2][2],
    ]);
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The size of the eigen-decomposition's rounding error: a few ulps of A_c's largest entry.
/// Real parts within `1e-12 * root_scale` of 0 are too close to the axis to decide.
fn root_scale(h: f64, k: [f64; 3]) -> f64 {
    1.0 + h * k[0].max(k[1]).max(k[2])
}

fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    (rng.random_range(lo.ln()..hi.ln())).exp()
}

fn random_loop(rng: &mut ChaCha8Rng) -> NlpidLoop {
    let mut g = || log_uniform(rng, 1e-4, 1e2);
    let (k11, k12, k21, k22, k31, k32) = (g(), g(), g(), g(), g(), g());
    NlpidLoop {
        k11,
        k12,
        k21,
        k22,
        k31,
        k32,
        mu1: 0.5,
        mu2: 0.5,
        mu3: 0.5,
        alpha1: 1.0,
        alpha2: 1.0,
        alpha3: 1.0,
    }
}

/// Compares a loop's verdict with the eigenvalues at its eight corners; returns false when the
/// eigenvalues are too close to the imaginary axis to decide (then nothing is asserted).
fn agrees(r: &LoopHurwitz) -> bool {
    let mut worst = f64::NEG_INFINITY;
    let mut scale: f64 = 0.0;
    for c in r.corners() {
        let re = abscissa(r.h, c);
        let s = root_scale(r.h, c);
        // Each corner alone: the three determinants decide it.
        let d = deltas(r.h, c[0], c[1], c[2]);
        let corner_pass = d.iter().all(|&v| v > 0.0);
        if re.abs() > 1e-12 * s {
            assert_eq!(
                corner_pass,
                re < 0.0,
                "corner {c:?} h {}: deltas {d:?}, max Re {re}",
                r.h
            );
        }
        worst = worst.max(re);
        scale = scale.max(s);
    }
    if worst.abs() <= 1e-12 * scale {
        return false;
    }
    assert_eq!(
        r.passes,
        worst < 0.0,
        "loop {:?}: max Re over the corners {worst}",
        r
    );
    true
}

#[test]
fn paper_gains_pass_with_positive_margins() {
    let v = Vehicle::default();
    for g in [paper::lpid_gains(), paper::nlpid_gains()] {
        let r = check(&g, &v);
        for l in &r.loops {
            assert!(l.passes, "{} {}: {l:?}", g.kind(), l.name);
            assert!(l.ratio > 1.0);
            assert!(agrees(l));
        }
        assert!(r.passes());
        assert!(r.min_ratio() > 1.0);
        assert!(r.failing_loops().is_empty());
    }
}

#[test]
fn h_per_loop() {
    let v = Vehicle::default();
    let h = loop_h(&v);
    assert_eq!(h[0], 1.0);
    assert_eq!(h[1], 1.0);
    assert_eq!(h[2], 1.0 / v.mass);
    assert_eq!(h[3], 1.0 / v.ix);
    assert_eq!(h[4], 1.0 / v.iy);
    assert_eq!(h[5], 1.0 / v.iz);
}

#[test]
fn worst_corner_is_low_k1_low_k2_high_k3() {
    let g = paper::nlpid_gains();
    let r = check(&g, &Vehicle::default());
    let z = &r.loops[2];
    let Gains::Nlpid(p) = g else { unreachable!() };
    assert_eq!(z.worst_corner, [p.z.k11, p.z.k21, p.z.k31 + p.z.k32 / 2.0]);
    let d = deltas(z.h, z.worst_corner[0], z.worst_corner[1], z.worst_corner[2]);
    assert_eq!(z.delta2, d[1]);
    // Delta2 at every corner is at least the reported minimum.
    for c in z.corners() {
        assert!(deltas(z.h, c[0], c[1], c[2])[1] >= z.delta2);
        assert!(deltas(z.h, c[0], c[1], c[2])[2] >= z.delta3);
    }
}

#[test]
fn random_gains_agree_with_eigenvalues() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let v = Vehicle::default();
    let h = loop_h(&v);
    let (mut decided, mut pass, mut fail) = (0, 0, 0);
    for _ in 0..1000 {
        let loops = [(); 6].map(|_| random_loop(&mut rng));
        let g = Gains::Nlpid(PerLoop::from_array(loops));
        let r = check(&g, &v);
        for (i, l) in r.loops.iter().enumerate() {
            assert_eq!(l.h, h[i]);
            if agrees(l) {
                decided += 1;
            }
            if l.passes {
                pass += 1;
            } else {
                fail += 1;
            }
        }
        assert_eq!(r.passes(), r.loops.iter().all(|l| l.passes));
        assert_eq!(r.passes(), r.min_ratio() > 1.0);
    }
    assert!(decided > 5900, "decided {decided}");
    assert!(pass > 500 && fail > 500, "pass {pass} fail {fail}");
}

#[test]
fn near_the_boundary_agrees_with_eigenvalues() {
    // Put the worst corner at h k11 k21 / (k31 + k32/2) = 1 +- eps, eps down to 1e-7.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let v = Vehicle::default();
    let h = loop_h(&v);
    let (mut decided, mut pass, mut fail) = (0, 0, 0);
    for n in 0..6000 {
        let mut l = random_loop(&mut rng);
        let i = n % 6;
        let eps = log_uniform(&mut rng, 1e-7, 1e-1) * if rng.random::<bool>() { 1.0 } else { -1.0 };
        let k3hi = h[i] * l.k11 * l.k21 / (1.0 + eps);
        // Split k3hi between k31 and k32/2.
        let share = rng.random_range(0.05..1.0);
        l.k31 = k3hi * share;
        l.k32 = 2.0 * (k3hi - l.k31);
        let r = LoopHurwitz::of("t", h[i], &l);
        assert_eq!(r.passes, eps > 0.0, "eps {eps}: {r:?}");
        if agrees(&r) {
            decided += 1;
        }
        if r.passes {
            pass += 1;
        } else {
            fail += 1;
        }
    }
    assert!(decided > 5000, "decided {decided}");
    assert!(pass > 2000 && fail > 2000);
}

#[test]
fn interior_points_of_a_passing_box_are_stable() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    for _ in 0..3000 {
        let l = random_loop(&mut rng);
        let r = LoopHurwitz::of("t", 1.0, &l);
        if !r.passes {
            continue;
        }
        for _ in 0..4 {
            let k = [
                rng.random_range(r.k1[0]..=r.k1[1]),
                rng.random_range(r.k2[0]..=r.k2[1]),
                rng.random_range(r.k3[0]..=r.k3[1]),
            ];
            assert!(deltas(1.0, k[0], k[1], k[2]).iter().all(|&d| d > 0.0));
            assert!(abscissa(1.0, k) < 0.0, "{k:?}");
        }
        checked += 1;
    }
    assert!(checked > 300);
}

#[test]
fn lpid_is_the_degenerate_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let v = Vehicle::default();
    for _ in 0..1000 {
        let mut g = || log_uniform(&mut rng, 1e-4, 1e2);
        let l = [(); 6].map(|_| LpidLoop {
            kp: g(),
            ki: g(),
            kd: g(),
        });
        let r = check(&Gains::Lpid(PerLoop::from_array(l)), &v);
        for (li, lr) in l.iter().zip(r.loops.iter()) {
            assert_eq!(lr.k1, [li.kp, li.kp]);
            assert_eq!(lr.k2, [li.kd, li.kd]);
            assert_eq!(lr.k3, [li.ki, li.ki]);
            assert_eq!(lr.alpha_max_dev, 0.0);
            agrees(lr);
        }
    }
}

#[test]
fn zero_integral_or_derivative_gain_fails() {
    let v = Vehicle::default();
    let mut l = paper::lpid_gains();
    if let Gains::Lpid(p) = &mut l {
        p.x.ki = 0.0;
        p.y.kd = 0.0;
    }
    let r = check(&l, &v);
    assert!(!r.passes());
    assert_eq!(r.failing_loops(), vec!["x", "y"]);
    assert_eq!(r.loops[0].failing(), "Delta3");
    assert!(r.loops[1].failing().contains("Delta1"));
    assert_eq!(r.min_ratio(), 0.0);
}
