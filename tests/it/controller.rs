//! The NLPID law of eq. 6, the LPID law of eq. 5, and the genome mapping of eq. 19's Gamma.

use quadtune::model::controller::{
    lpid, nlpid, nlpid_term, nonlinear_gain, signed_power, Gains, LpidLoop, NlpidLoop, PerLoop,
    GENOME_LEN, LOOPS, NLPID_PARAMS,
};
use quadtune::model::paper;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(0xc017_2011)
}

#[test]
fn gain_stays_in_its_sector_and_peaks_at_zero() {
    let mut rng = rng();
    for _ in 0..20_000 {
        let k1 = rng.random_range(0.0..50.0);
        let k2 = rng.random_range(0.0..20.0);
        let mu = rng.random_range(0.0..5.0);
        let beta = rng.random_range(-20.0..20.0);
        let k: f64 = nonlinear_gain(k1, k2, mu, beta);
        let eps = 1e-12 * (k1 + k2);
        assert!(
            k >= k1 - eps && k <= k1 + k2 / 2.0 + eps,
            "k({beta}) = {k} outside [{k1}, {}] (k2 {k2}, mu {mu})",
            k1 + k2 / 2.0
        );
        // Even in beta, and at beta = 0 the top of the sector: k1 + k2 / 2.
        assert_eq!(k, nonlinear_gain(k1, k2, mu, -beta));
        let k0: f64 = nonlinear_gain(k1, k2, mu, 0.0);
        assert!((k0 - (k1 + k2 / 2.0)).abs() <= 1e-14 * (k1 + k2 + 1.0));
    }
}

#[test]
fn gain_matches_eq6_at_hand_values() {
    // Fig. 2's example, k11 = 20, k12 = 5: k(0) = 22.5, k(1) = 20 + 5 / (1 + e) at mu = 1.
    let e = std::f64::consts::E;
    assert_eq!(nonlinear_gain(20.0, 5.0, 1.0, 0.0), 22.5);
    assert!((nonlinear_gain(20.0, 5.0, 1.0, 1.0) - (20.0 + 5.0 / (1.0 + e))).abs() < 1e-14);
    assert!((nonlinear_gain(20.0, 5.0, 0.5, 2.0) - (20.0 + 5.0 / (1.0 + e * e))).abs() < 1e-14);
    // Large errors: the gain falls to k1 (the exp argument is clamped, so f32 stays finite).
    let far: f32 = nonlinear_gain(20.0, 5.0, 1.0, 1e6);
    assert!(far.is_finite() && (far - 20.0).abs() < 1e-6, "{far}");
    let far64: f64 = nonlinear_gain(20.0, 5.0, 1.0, 1e200);
    assert_eq!(far64, 20.0);
}

#[test]
fn gain_decreases_with_the_error_magnitude() {
    let mut rng = rng();
    for _ in 0..2000 {
        let (k1, k2, mu) = (
            rng.random_range(0.0..10.0),
            rng.random_range(0.1..10.0),
            rng.random_range(0.01..3.0),
        );
        let a: f64 = rng.random_range(0.0..3.0);
        let b = a + rng.random_range(0.01..1.0);
        assert!(nonlinear_gain(k1, k2, mu, a) > nonlinear_gain(k1, k2, mu, b));
    }
}

#[test]
fn signed_power_on_negative_bases() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(signed_power(-8.0, 1.0 / 3.0), -2.0));
    assert!(close(signed_power(8.0, 1.0 / 3.0), 2.0));
    assert!(close(signed_power(-4.0, 0.5), -2.0));
    // The odd extension |b|^a sign(b), not b^a: (-2)^2 would be +4.
    assert!(close(signed_power(-2.0, 2.0), -4.0));
    assert!(close(signed_power(-0.25, 0.5), -0.5));
    assert_eq!(signed_power(-3.5, 1.0), -3.5);
    assert_eq!(signed_power(0.0, 0.93), 0.0);
    assert_eq!(signed_power(-0.0, 0.93), 0.0);
    // f32 (the GPU's precision) never takes pow of a negative number, so never NaN.
    let v: f32 = signed_power(-0.7, 0.95);
    assert!((v as f64 + 0.7f64.powf(0.95)).abs() < 1e-6, "{v}");
    let mut rng = rng();
    for _ in 0..10_000 {
        let b: f64 = rng.random_range(-100.0..100.0);
        let a: f64 = rng.random_range(0.05..3.0);
        let s = signed_power(b, a);
        assert!(s.is_finite());
        let mag = b.abs().powf(a);
        assert!(
            (s.abs() - mag).abs() <= 1e-12 * mag.max(1.0),
            "{s} vs |{b}|^{a}"
        );
        assert!(s * b >= 0.0, "sign of {s} for base {b}");
        let s32: f32 = signed_power(b as f32, a as f32);
        assert!(!s32.is_nan());
    }
}

#[test]
fn f_is_odd_in_beta() {
    let mut rng = rng();
    for _ in 0..20_000 {
        let k1 = rng.random_range(0.0..50.0);
        let k2 = rng.random_range(0.0..20.0);
        let mu = rng.random_range(0.0..5.0);
        let alpha = rng.random_range(0.3..2.0);
        let beta: f64 = rng.random_range(-10.0..10.0);
        let f = nlpid_term(k1, k2, mu, alpha, beta);
        assert_eq!(f, -nlpid_term(k1, k2, mu, alpha, -beta), "beta {beta}");
        // Sign follows beta (k > 0), and the magnitude is k(beta) |beta|^alpha.
        assert!(f * beta >= 0.0);
        let want = nonlinear_gain(k1, k2, mu, beta) * beta.abs().powf(alpha);
        assert!((f.abs() - want).abs() <= 1e-12 * want.max(1.0));
    }
    assert_eq!(nlpid_term(1.0, 1.0, 1.0, 0.9, 0.0), 0.0);
}

#[test]
fn nlpid_with_alpha_one_and_k2_zero_is_lpid() {
    let mut rng = rng();
    for _ in 0..20_000 {
        let (kp, ki, kd) = (
            rng.random_range(0.0..200.0),
            rng.random_range(0.0..100.0),
            rng.random_range(0.0..30.0),
        );
        let (e, ed, ei) = (
            rng.random_range(-5.0..5.0),
            rng.random_range(-50.0..50.0),
            rng.random_range(-10.0..10.0),
        );
        let want: f64 = lpid(kp, ki, kd, e, ed, ei);
        // Any mu: with k2 = 0 the gain is k1 whatever the exponential does.
        let mu = rng.random_range(0.0..5.0);
        let p = [kp, 0.0, kd, 0.0, ki, 0.0, mu, mu, mu, 1.0, 1.0, 1.0];
        let got = nlpid(&p, e, ed, ei);
        assert!(
            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{got} vs {want}"
        );
        // The mapping the LPID configs go through.
        let l = LpidLoop { kp, ki, kd };
        assert_eq!(nlpid(&l.as_nlpid().to_array(), e, ed, ei), want);
    }
}

#[test]
fn lpid_is_eq5() {
    // U = Kp e + Kd e' + Ki int e: check each gain multiplies its own signal.
    assert_eq!(lpid(2.0, 0.0, 0.0, 3.0, 5.0, 7.0), 6.0);
    assert_eq!(lpid(0.0, 2.0, 0.0, 3.0, 5.0, 7.0), 14.0);
    assert_eq!(lpid(0.0, 0.0, 2.0, 3.0, 5.0, 7.0), 10.0);
}

#[test]
fn nlpid_routes_each_parameter_to_its_term() {
    // Distinct parameters per term (eq. 19's Gamma order: k11 k12 k21 k22 k31 k32 mu1 mu2 mu3
    // alpha1 alpha2 alpha3); feeding one signal at a time isolates f1, f2, f3.
    let l = NlpidLoop {
        k11: 1.5,
        k12: 0.7,
        k21: 2.5,
        k22: 1.1,
        k31: 3.5,
        k32: 0.3,
        mu1: 0.4,
        mu2: 0.9,
        mu3: 1.7,
        alpha1: 0.8,
        alpha2: 1.2,
        alpha3: 0.6,
    };
    let p = l.to_array();
    let (e, ed, ei) = (0.8_f64, -1.3, 2.2);
    let f1 = nlpid_term(1.5, 0.7, 0.4, 0.8, e);
    let f2 = nlpid_term(2.5, 1.1, 0.9, 1.2, ed);
    let f3 = nlpid_term(3.5, 0.3, 1.7, 0.6, ei);
    assert_eq!(nlpid(&p, e, 0.0, 0.0), f1);
    assert_eq!(nlpid(&p, 0.0, ed, 0.0), f2);
    assert_eq!(nlpid(&p, 0.0, 0.0, ei), f3);
    assert!((nlpid(&p, e, ed, ei) - (f1 + f2 + f3)).abs() < 1e-14);
    // And by hand for f2: (k21 + k22/(1 + exp(mu2 ed^2))) |ed|^alpha2 sign(ed).
    let by_hand = -(2.5 + 1.1 / (1.0 + (0.9 * 1.69_f64).exp())) * 1.3_f64.powf(1.2);
    assert!((f2 - by_hand).abs() < 1e-12);
}

#[test]
fn genome_layout_follows_eq19() {
    let g = paper::nlpid_gains();
    let genome = g.genome();
    assert_eq!(genome.len(), GENOME_LEN);
    // Table 5 spot checks at their genome positions (loop * 12 + parameter).
    let at = |lp: &str, p: &str| {
        let l = LOOPS.iter().position(|&n| n == lp).unwrap();
        let i = NLPID_PARAMS.iter().position(|&n| n == p).unwrap();
        genome[l * 12 + i]
    };
    assert_eq!(at("x", "k11"), 1.51);
    assert_eq!(at("y", "k31"), 5.72e-5);
    assert_eq!(at("z", "k32"), 10.02);
    assert_eq!(at("z", "mu3"), 0.98);
    assert_eq!(at("phi", "mu1"), 0.07);
    assert_eq!(at("theta", "mu2"), 1.43);
    assert_eq!(at("theta", "alpha2"), 1.0);
    assert_eq!(at("psi", "alpha3"), 0.92);
    assert_eq!(Gains::from_genome(&genome), g);
}

#[test]
fn lpid_genome_maps_table4_columns() {
    // Table 4's columns are kp, ki, kd; eq. 5 puts kp on e, kd on e', ki on int e.
    let genome = paper::lpid_gains().genome();
    let z = &genome[2 * 12..3 * 12];
    assert_eq!(z[0], 184.02); // k11 = kp
    assert_eq!(z[2], 22.5); // k21 = kd
    assert_eq!(z[4], 103.73); // k31 = ki
    assert_eq!([z[1], z[3], z[5]], [0.0; 3]);
    assert_eq!([z[9], z[10], z[11]], [1.0; 3]);
    let x = &genome[..12];
    assert_eq!((x[0], x[2], x[4]), (0.28, 0.63, 2.73e-6));
}

#[test]
fn paper_gains_validate_and_bad_gains_are_named() {
    paper::nlpid_gains().validate().unwrap();
    paper::lpid_gains().validate().unwrap();
    let mut genome = paper::nlpid_gains().genome();
    genome[3 * 12 + 5] = -1.0; // phi.k32
    let err = Gains::from_genome(&genome).validate().unwrap_err().0;
    assert!(err.contains("gains.phi.k32"), "{err}");
    let mut genome = paper::nlpid_gains().genome();
    genome[5 * 12 + 9] = 0.0; // psi.alpha1 must be > 0
    let err = Gains::from_genome(&genome).validate().unwrap_err().0;
    assert!(err.contains("gains.psi.alpha1"), "{err}");
    let mut genome = paper::nlpid_gains().genome();
    genome[2 * 12 + 6] = f64::NAN; // z.mu1
    let err = Gains::from_genome(&genome).validate().unwrap_err().0;
    assert!(err.contains("gains.z.mu1"), "{err}");
    let l = LpidLoop {
        kp: 1.0,
        ki: f64::INFINITY,
        kd: 1.0,
    };
    let err = Gains::Lpid(PerLoop::from_array([l; 6]))
        .validate()
        .unwrap_err()
        .0;
    assert!(err.contains("gains.x.ki"), "{err}");
}

#[test]
fn lanes_mixing_linear_and_unit_cases_keep_each_lane_exact() {
    // Within one lane block some genomes have k2 = 0 or alpha = 1 and others not: those lanes
    // must still give k1 and |beta| sign(beta) exactly, and every other lane its scalar f32
    // value (the lanes skip selects that such lanes do not need).
    use quadtune::num::Lanes;
    let k1 = Lanes([2.0f32, 2.0, 0.5, 7.0]);
    let k2 = Lanes([0.0f32, 1.5, 0.0, 3.0]);
    let mu = Lanes([0.3f32, 0.3, 1.2, 0.05]);
    let beta = Lanes([-0.7f32, -0.7, 3.0, 1e-3]);
    let alpha = Lanes([1.0f32, 0.8, 1.0, 1.3]);
    let gain = nonlinear_gain(k1, k2, mu, beta).0;
    let power = signed_power(beta, alpha).0;
    for i in 0..4 {
        let scalar_gain = nonlinear_gain(k1.0[i], k2.0[i], mu.0[i], beta.0[i]);
        let scalar_power = signed_power(beta.0[i], alpha.0[i]);
        assert_eq!(gain[i].to_bits(), scalar_gain.to_bits(), "gain, lane {i}");
        assert_eq!(
            power[i].to_bits(),
            scalar_power.to_bits(),
            "power, lane {i}"
        );
        if k2.0[i] == 0.0 {
            assert_eq!(gain[i], k1.0[i], "k2 = 0 gives k1, lane {i}");
        }
        if alpha.0[i] == 1.0 {
            assert_eq!(power[i], beta.0[i], "alpha = 1 gives beta, lane {i}");
        }
    }
    // No lane with alpha = 1: the unselected power still equals each lane's scalar value.
    let alpha = Lanes([0.6f32, 0.8, 1.4, 1.3]);
    let power = signed_power(beta, alpha).0;
    for (i, p) in power.iter().enumerate() {
        let scalar = signed_power(beta.0[i], alpha.0[i]);
        assert_eq!(p.to_bits(), scalar.to_bits(), "power, lane {i}");
    }
}
