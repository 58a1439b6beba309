//! RK4's order, the Kahan sum, and the composite trapezoid the simulator's cost integrals use.

use quadtune::model::integrator::{rk4_increment, rk4_step, trapezoid_weight, KahanSum, Rhs};
use quadtune::num::Real;

/// x' = x cos t, x(0) = 1: x(t) = exp(sin t). Depends on both t and x.
fn solve<T: Real>(dt: f64, t_end: f64) -> T {
    let n = (t_end / dt).round() as usize;
    let dt_t = T::c(dt);
    let mut x = [T::one()];
    for k in 0..n {
        let t = T::c(k as f64 * dt);
        x = rk4_step(&mut |t: T, x: &[T; 1]| [x[0] * t.cos()], t, &x, dt_t);
    }
    x[0]
}

#[test]
fn rk4_is_fourth_order() {
    let t_end = 2.0_f64;
    let exact = t_end.sin().exp();
    let dts = [0.2, 0.1, 0.05, 0.025];
    let errs: Vec<f64> = dts
        .iter()
        .map(|&dt| (solve::<f64>(dt, t_end) - exact).abs())
        .collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        // 2^4 = 16 for a 4th-order method; 2nd order would give 4, 5th order 32.
        assert!(
            (13.0..19.0).contains(&ratio),
            "error ratio {ratio} on halving dt (errors {errs:?})"
        );
    }
    let order = (errs[0] / errs[3]).log2() / 3.0;
    assert!((order - 4.0).abs() < 0.2, "observed order {order}");
}

#[test]
fn rk4_is_fourth_order_on_a_linear_system() {
    // Harmonic oscillator x'' = -x from (1, 0): exact (cos t, -sin t).
    let run = |dt: f64| {
        let n = (std::f64::consts::TAU / dt).round() as usize;
        let dt = std::f64::consts::TAU / n as f64;
        let mut s = [1.0_f64, 0.0];
        for k in 0..n {
            s = rk4_step(&mut |_, s: &[f64; 2]| [s[1], -s[0]], k as f64 * dt, &s, dt);
        }
        ((s[0] - 1.0).powi(2) + s[1].powi(2)).sqrt()
    };
    let (e1, e2) = (run(0.1), run(0.05));
    let ratio = e1 / e2;
    assert!((14.0..18.0).contains(&ratio), "ratio {ratio} ({e1} / {e2})");
}

#[test]
fn rk4_is_exact_on_cubics() {
    // x' = 3 t^2 has the quartic-free solution t^3: RK4 (Simpson) integrates it exactly.
    let dt = 0.1;
    let mut x = [0.0_f64];
    for k in 0..30 {
        x = rk4_step(
            &mut |t: f64, _: &[f64; 1]| [3.0 * t * t],
            k as f64 * dt,
            &x,
            dt,
        );
    }
    assert!((x[0] - 27.0).abs() < 1e-12, "{}", x[0]);
}

#[test]
fn rk4_in_f32_converges_to_f32_precision() {
    let exact = 2.0_f64.sin().exp();
    let e32 = (solve::<f32>(1e-3, 2.0) as f64 - exact).abs();
    assert!(e32 < 2e-5, "f32 error {e32}");
}

/// x' = -x with the quadrature q' = t x^2 beside it, declared as one (`READS` = 1).
struct DecayWithQuadrature;

impl Rhs<f64, 2> for DecayWithQuadrature {
    const READS: usize = 1;
    fn slope(&mut self, t: f64, s: &[f64; 2], out: &mut [f64; 2]) {
        assert!(s[0].is_finite(), "the plant state is read");
        *out = [-s[0], t * s[0] * s[0]];
    }
}

#[test]
fn quadrature_states_get_increments_without_stage_values() {
    // The quadrature's entry of the start state is not read: NaN there changes nothing, and
    // both increments are bit for bit those of the plain closure, which forms every stage.
    let dt = 0.05;
    let mut x = [1.0, 0.0];
    let mut q = 0.0;
    for k in 0..40 {
        let t = k as f64 * dt;
        let full = rk4_increment(
            &mut |t: f64, s: &[f64; 2]| [-s[0], t * s[0] * s[0]],
            t,
            &x,
            dt,
        );
        let declared = rk4_increment(&mut DecayWithQuadrature, t, &[x[0], f64::NAN], dt);
        assert_eq!(
            full.map(f64::to_bits),
            declared.map(f64::to_bits),
            "step {k}"
        );
        x[0] += declared[0];
        q += declared[1];
    }
    // int_0^2 t e^(-2t) dt = (1 - 5 e^-4) / 4.
    let exact = (1.0 - 5.0 * (-4.0_f64).exp()) / 4.0;
    assert!((q - exact).abs() < 1e-6, "q = {q}, exact {exact}");
}

#[test]
fn kahan_sum_beats_naive_f32_summation() {
    let n = 1_000_000;
    let v = 0.1_f32;
    let exact = v as f64 * n as f64;
    let mut k = KahanSum::<f32>::zero();
    let mut naive = 0.0_f32;
    for _ in 0..n {
        k.add(v);
        naive += v;
    }
    let ulp = f32::EPSILON as f64 * exact;
    let ek = (k.sum as f64 - exact).abs();
    let en = (naive as f64 - exact).abs();
    assert!(ek <= ulp, "Kahan error {ek} (one ulp {ulp})");
    assert!(en > 100.0 * ulp, "naive error {en} should be far worse");
}

#[test]
fn trapezoid_weights_are_half_at_the_ends() {
    let dt = 0.25_f64;
    assert_eq!(trapezoid_weight(0, 8, dt), 0.125);
    assert_eq!(trapezoid_weight(8, 8, dt), 0.125);
    for k in 1..8 {
        assert_eq!(trapezoid_weight(k, 8, dt), 0.25);
    }
    // They sum to the interval length.
    let total: f64 = (0..=8).map(|k| trapezoid_weight(k, 8, dt)).sum();
    assert_eq!(total, 2.0);
}

/// The simulator's quadrature: sum of trapezoid_weight(k) * f(t_k), Kahan-compensated,
/// t_k = k dt, k = 0..=n.
fn quadrature<T: Real>(f: impl Fn(T) -> T, n: u32, dt: f64) -> f64 {
    let dt = T::c(dt);
    let mut s = KahanSum::<T>::zero();
    for k in 0..=n {
        let t = T::c(k as f64) * dt;
        s.add(trapezoid_weight(k, n, dt) * f(t));
    }
    s.sum.f64()
}

#[test]
fn itae_and_usqr_of_exp_minus_t_within_1e6() {
    // e(t) = u(t) = exp(-t) over [0, 20] at dt = 1 ms.
    // ITAE = int t e^-t = 1 - (T + 1) e^-T; USQR = int e^-2t = (1 - e^-2T) / 2.
    let (t_f, dt) = (20.0_f64, 1e-3);
    let n = (t_f / dt).round() as u32;
    let itae_exact = 1.0 - (t_f + 1.0) * (-t_f).exp();
    let usqr_exact = 0.5 * (1.0 - (-2.0 * t_f).exp());
    let itae = quadrature(|t: f64| t * (-t).exp().abs(), n, dt);
    let usqr = quadrature(|t: f64| (-t).exp() * (-t).exp(), n, dt);
    assert!(
        (itae - itae_exact).abs() < 1e-6,
        "ITAE {itae} vs {itae_exact}"
    );
    assert!(
        (usqr - usqr_exact).abs() < 1e-6,
        "USQR {usqr} vs {usqr_exact}"
    );
    // The trapezoid error is -(dt^2/12) [f'(T) - f'(0)]: check the rule is really trapezoid
    // (a rectangle rule would be off by ~dt/2 = 5e-4 on USQR).
    let predicted = dt * dt / 12.0 * 2.0; // f = e^-2t: f'(0) = -2, f'(T) ~ 0
    assert!(((usqr - usqr_exact) - predicted).abs() < 1e-9);
}

#[test]
fn itae_and_usqr_of_exp_minus_t_in_f32() {
    let (t_f, dt) = (20.0_f64, 1e-3);
    let n = (t_f / dt).round() as u32;
    let itae_exact = 1.0 - (t_f + 1.0) * (-t_f).exp();
    let usqr_exact = 0.5 * (1.0 - (-2.0 * t_f).exp());
    let itae = quadrature(|t: f32| t * (-t).exp(), n, dt);
    let usqr = quadrature(|t: f32| (-2.0 * t).exp(), n, dt);
    // f32 evaluation of t and exp costs a few 1e-7 relative; the Kahan sum keeps the rest.
    assert!((itae - itae_exact).abs() < 2e-6, "ITAE {itae}");
    assert!((usqr - usqr_exact).abs() < 2e-6, "USQR {usqr}");
}
