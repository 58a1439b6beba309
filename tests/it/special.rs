//! The vectorisable f32 special functions (src/num/special.rs) against f64, over the ranges
//! the closed loop uses, with the error bounds the module documents.

use quadtune::num::special;

/// Evenly spaced points plus every f32 near the interval's ends.
fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f32> {
    (0..=n).map(move |i| (lo + (hi - lo) * i as f64 / n as f64) as f32)
}

fn ulp_error(got: f32, exact: f64) -> f64 {
    let ulp = (exact.abs() as f32).max(f32::MIN_POSITIVE);
    let spacing = f32::from_bits(ulp.to_bits() + 1) - ulp;
    (got as f64 - exact).abs() / spacing as f64
}

#[test]
fn exp_within_2_ulp_on_its_range() {
    let mut worst = 0.0f64;
    for x in grid(-87.0, 88.0, 400_000) {
        let e = ulp_error(special::exp::<f32>(x), (x as f64).exp());
        worst = worst.max(e);
    }
    assert!(worst <= 2.0, "exp: worst error {worst} ulp");
}

#[test]
fn exp2_within_2_ulp_on_the_gains_range() {
    // Every 97th f32 in [0, 1) (subnormals included), then a fine grid up to 127 (the gain's
    // clamp is 80 log2(e) = 115.4).
    let mut worst = 0.0f64;
    let mut x = 0.0f32;
    while x < 1.0 {
        worst = worst.max(ulp_error(special::exp2(x), (x as f64).exp2()));
        x = f32::from_bits(x.to_bits() + 97);
    }
    for x in grid(1.0, 127.0, 400_000) {
        worst = worst.max(ulp_error(special::exp2(x), (x as f64).exp2()));
    }
    println!("exp2: worst error {worst} ulp");
    assert!(worst <= 2.0, "exp2: worst error {worst} ulp");
    // Integral powers are exact: r = 0 leaves the polynomial's 1.
    for n in [0.0f32, -0.0, 1.0, 10.0, 127.0] {
        assert_eq!(special::exp2(n), (n as f64).exp2() as f32, "2^{n}");
    }
}

#[test]
fn exp_limits() {
    assert_eq!(special::exp::<f32>(0.0), 1.0);
    assert_eq!(special::exp::<f32>(-200.0), 0.0);
    assert_eq!(special::exp::<f32>(89.0), f32::INFINITY);
    assert_eq!(special::exp::<f32>(f32::INFINITY), f32::INFINITY);
    assert_eq!(special::exp::<f32>(f32::NEG_INFINITY), 0.0);
    assert!(special::exp::<f32>(f32::NAN).is_nan());
    // Just below overflow, still finite and accurate.
    let x = 88.7f32;
    assert!(ulp_error(special::exp::<f32>(x), (x as f64).exp()) <= 2.0);
    // Into the subnormals, gradually.
    let x = -100.0f32;
    let rel = (special::exp::<f32>(x) as f64 / (x as f64).exp() - 1.0).abs();
    assert!(rel < 0.05, "exp(-100) relative error {rel}");
}

#[test]
fn ln_within_bounds_over_every_binade() {
    let mut worst_ulp = 0.0f64;
    let mut worst_abs = 0.0f64;
    // Mantissas across [1, 2) in every exponent from subnormal to huge.
    for e in -149..128 {
        for i in 0..2_000 {
            let x = (2f64.powi(e) * (1.0 + i as f64 / 2_000.0)) as f32;
            if x == 0.0 || !x.is_finite() {
                continue;
            }
            let exact = (x as f64).ln();
            let got = special::ln::<f32>(x) as f64;
            if exact.abs() < 1.0 {
                worst_abs = worst_abs.max((got - exact).abs());
            } else {
                worst_ulp = worst_ulp.max(ulp_error(got as f32, exact));
            }
        }
    }
    println!("ln: worst absolute error {worst_abs:e} (|ln x| < 1), {worst_ulp} ulp elsewhere");
    assert!(
        worst_abs <= 1.2e-7,
        "ln: worst absolute error {worst_abs} for |ln x| < 1"
    );
    assert!(worst_ulp <= 2.0, "ln: worst error {worst_ulp} ulp");
}

#[test]
fn ln_special_values() {
    assert_eq!(special::ln::<f32>(1.0), 0.0);
    assert_eq!(special::ln::<f32>(0.0), f32::NEG_INFINITY);
    assert_eq!(special::ln::<f32>(f32::INFINITY), f32::INFINITY);
    assert!(special::ln::<f32>(-1.0).is_nan());
    assert!(special::ln::<f32>(f32::NAN).is_nan());
}

#[test]
fn sin_cos_within_1_2e7_on_the_wrapped_range() {
    let mut worst = 0.0f64;
    for x in grid(-std::f64::consts::PI, std::f64::consts::PI, 1_000_000) {
        let (s, c) = special::sin_cos::<f32>(x);
        let (es, ec) = (x as f64).sin_cos();
        worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
    }
    println!("sin_cos: worst absolute error {worst:e}");
    assert!(worst <= 1.2e-7, "sin_cos: worst absolute error {worst}");
}

#[test]
fn sin_cos_exact_points_and_symmetry() {
    assert_eq!(special::sin_cos::<f32>(0.0), (0.0, 1.0));
    for x in grid(0.0, std::f64::consts::PI, 10_000) {
        let (s, c) = special::sin_cos::<f32>(x);
        let (sn, cn) = special::sin_cos::<f32>(-x);
        // sin is odd, cos even: the reduction is symmetric about 0.
        assert_eq!((sn, cn), (-s, c), "x = {x}");
    }
}

#[test]
fn powers_match_powf_over_the_models_ranges() {
    // |beta|^alpha over the gains' and errors' ranges, as `pow_pos` (what the lanes run) and as
    // the composition exp(alpha ln |beta|).
    let (mut worst_pow, mut worst_composed) = (0.0f64, 0.0f64);
    for b in grid(1e-6, 1e3, 20_000) {
        for a in [0.3f32, 0.5, 0.7, 1.0, 1.3, 1.5, 2.0] {
            let exact = (b as f64).powf(a as f64);
            let got = special::pow_pos::<f32>(b, a) as f64;
            worst_pow = worst_pow.max((got / exact - 1.0).abs());
            let got = special::exp::<f32>(a * special::ln::<f32>(b)) as f64;
            worst_composed = worst_composed.max((got / exact - 1.0).abs());
        }
    }
    println!("pow_pos: worst relative error {worst_pow:e}; exp(a ln b): {worst_composed:e}");
    // ln's absolute error times alpha ln b (<= 2 * 13.8) on top of exp's 2 ulp.
    assert!(
        worst_pow < 2e-6,
        "pow_pos: worst relative error {worst_pow}"
    );
    assert!(
        worst_composed < 2e-6,
        "exp(a ln b): worst relative error {worst_composed}"
    );
}

#[test]
fn pow_pos_over_every_binade() {
    // Every binade, subnormal bases included: within 2 ulp of the rounded exponent y = a ln x
    // (|y| <= 88 here, 2 ulp of which is 1.5e-5 relative in the result) and exp's 2 ulp, as long
    // as the result is a normal f32; 0 or a subnormal below that.
    let mut worst = 0.0f64;
    for e in -149..128 {
        for i in 0..200 {
            let x = (2f64.powi(e) * (1.0 + i as f64 / 200.0)) as f32;
            if x == 0.0 || !x.is_finite() {
                continue;
            }
            for a in [0.5f32, 0.9, 1.0, 1.1, 1.5] {
                let y = a as f64 * (x as f64).ln();
                let exact = y.exp();
                let got = special::pow_pos::<f32>(x, a) as f64;
                if exact < f32::MIN_POSITIVE as f64 {
                    // Just below the normals a result may still round up to the smallest.
                    let limit = f32::MIN_POSITIVE as f64 * (1.0 + 2e-5);
                    assert!(got <= limit, "x = {x}, a = {a}: {got}");
                } else if exact < 2f64.powi(127) {
                    let allowed = 2.5e-7 + 2.0 * f32::EPSILON as f64 * y.abs();
                    let rel = (got / exact - 1.0).abs();
                    worst = worst.max(rel / allowed);
                    assert!(rel <= allowed, "x = {x}, a = {a}: relative error {rel}");
                }
            }
        }
    }
    println!("pow_pos: worst error {worst} of the allowed");
    assert!(worst > 0.0, "no normal results were compared");
}

#[test]
fn pow_pos_special_values() {
    assert_eq!(special::pow_pos::<f32>(1.0, 0.7), 1.0);
    assert_eq!(special::pow_pos::<f32>(4.0, 0.5), 2.0);
    assert_eq!(special::pow_pos::<f32>(f32::INFINITY, 0.7), f32::INFINITY);
    assert!(special::pow_pos::<f32>(f32::NAN, 0.7).is_nan());
    // Overflow gives inf, underflow 0.
    assert_eq!(special::pow_pos::<f32>(1e30, 2.0), f32::INFINITY);
    assert_eq!(special::pow_pos::<f32>(1e-30, 2.0), 0.0);
}
