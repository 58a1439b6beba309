//! Eq. 19's objective, the divergence penalty, and the step metrics of Table 6 on responses
//! whose rise, settling and overshoot are known in closed form.

use quadtune::model::paper;
use quadtune::sim::cost::{divergence_penalty, step_metrics, CostWeights};

#[test]
fn eq19_of_table11_gives_the_published_opi() {
    // Table 11's own ITAE/USQR through eq. 19 with the paper's weights (w1 = 0.6, w2 = 0.4,
    // w_hat = 0.25, N_2z = 4500) must give the OPI it prints.
    let w = CostWeights::default();
    for kind in ["lpid", "nlpid"] {
        let p = paper::published(kind).unwrap();
        // Table 11's axes are x, y, z, psi: spread them onto the six loops, phi/theta junk.
        let mut itae = [123.0; 6];
        let mut usqr = [456.0; 6];
        for (i, &ax) in paper::TABLE_AXES.iter().enumerate() {
            itae[ax] = p.itae[i];
            usqr[ax] = p.usqr[i];
        }
        let opi = w.opi(&itae, &usqr);
        assert!(
            (opi - p.opi).abs() < 1e-4,
            "{kind}: eq. 19 gives {opi}, Table 11 {}",
            p.opi
        );
    }
}

#[test]
fn eq19_weights_each_term() {
    let w = CostWeights::default();
    let unit = |i: usize| std::array::from_fn::<f64, 6, _>(|k| if k == i { 1.0 } else { 0.0 });
    let zero = [0.0; 6];
    // ITAE of x, y, z, psi: 0.25 * 0.6; phi and theta are not in the OPI.
    for (i, want) in [0.15, 0.15, 0.15, 0.0, 0.0, 0.15].into_iter().enumerate() {
        assert!(
            (w.opi(&unit(i), &zero) - want).abs() < 1e-15,
            "ITAE axis {i}"
        );
    }
    // USQR: 0.25 * 0.4 / N_2, N_2z = 4500.
    for (i, want) in [0.1, 0.1, 0.1 / 4500.0, 0.0, 0.0, 0.1]
        .into_iter()
        .enumerate()
    {
        assert!(
            (w.opi(&zero, &unit(i)) - want).abs() < 1e-15,
            "USQR axis {i}"
        );
    }
    let axis = w.axis_opi(&[2.0; 6], &[9000.0; 6]);
    assert!((axis[2] - (0.6 * 2.0 + 0.4 * 2.0)).abs() < 1e-12);
    assert!((axis[3] - (0.6 * 2.0 + 0.4 * 9000.0)).abs() < 1e-9);
}

#[test]
fn divergence_penalty_is_finite_and_worse_when_earlier() {
    let p = 1e6;
    assert_eq!(divergence_penalty(p, 1.0), p);
    assert_eq!(divergence_penalty(p, 0.0), 2.0 * p);
    let mut last = f64::INFINITY;
    for k in 0..=100 {
        let v = divergence_penalty(p, k as f64 / 100.0);
        assert!(v.is_finite() && v <= last && v >= p);
        last = v;
    }
    // Out-of-range fractions are clamped.
    assert_eq!(divergence_penalty(p, -3.0), 2.0 * p);
    assert_eq!(divergence_penalty(p, 7.0), p);
}

fn sampled(f: impl Fn(f64) -> f64, t_end: f64, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = (t_end / dt).round() as usize;
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    let y = t.iter().map(|&t| f(t)).collect();
    (t, y)
}

#[test]
fn first_order_step_metrics() {
    // y = 1 - exp(-t / tau): 10-90 % rise tau ln 9, 2 % settling tau ln 50, no overshoot.
    let (tau, dt) = (0.5, 1e-4);
    let (t, y) = sampled(|t| 1.0 - (-t / tau).exp(), 10.0, dt);
    let m = step_metrics(&t, &y, 1.0);
    let rise = m.rise_s.unwrap();
    let settle = m.settle_s.unwrap();
    assert!((rise - tau * 9f64.ln()).abs() < 1e-6, "rise {rise}");
    assert!((settle - tau * 50f64.ln()).abs() <= dt, "settle {settle}");
    assert_eq!(m.overshoot_pct, 0.0);
}

#[test]
fn second_order_overshoot() {
    // Underdamped unit step: M_p = 100 exp(-pi zeta / sqrt(1 - zeta^2)).
    for zeta in [0.2_f64, 0.45, 0.7] {
        let wn = 3.0;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let f = |t: f64| {
            1.0 - (-zeta * wn * t).exp()
                * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
        };
        let (t, y) = sampled(f, 20.0, 1e-4);
        let m = step_metrics(&t, &y, 1.0);
        let want = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(
            (m.overshoot_pct - want).abs() < 1e-4,
            "zeta {zeta}: {} vs {want}",
            m.overshoot_pct
        );
        // Settling: the last exit from the 2 % band is before the envelope enters it for good
        // (exp(-zeta wn t) / sqrt(1 - zeta^2) = 0.02) and after the first peak.
        let envelope = (0.02 * (1.0 - zeta * zeta).sqrt()).ln() / (-zeta * wn);
        let settle = m.settle_s.unwrap();
        assert!(
            settle <= envelope + 1e-4 && settle > std::f64::consts::PI / wd,
            "zeta {zeta}: {settle}"
        );
        assert!(m.rise_s.unwrap() > 0.0 && m.rise_s.unwrap() < std::f64::consts::PI / wd);
    }
}

#[test]
fn step_metrics_measure_from_the_initial_value() {
    // A step from 0.1 to 1 (the trajectory cases' start): percentages of the 0.9 span.
    let (tau, dt) = (0.2, 1e-4);
    let (t, y) = sampled(|t| 0.1 + 0.9 * (1.0 - (-t / tau).exp()), 5.0, dt);
    let m = step_metrics(&t, &y, 1.0);
    assert!((m.rise_s.unwrap() - tau * 9f64.ln()).abs() < 1e-6);
    assert!((m.settle_s.unwrap() - tau * 50f64.ln()).abs() <= dt);
    // A downward step is measured the same way.
    let (t, y) = sampled(|t| 1.0 - (1.0 - (-t / tau).exp()), 5.0, dt);
    let m = step_metrics(&t, &y, 0.0);
    assert!((m.rise_s.unwrap() - tau * 9f64.ln()).abs() < 1e-6);
}

#[test]
fn step_metrics_report_what_never_happens() {
    // Stuck at half way: never rises to 90 %, never settles.
    let (t, y) = sampled(|t| 0.5 * (1.0 - (-t).exp()), 10.0, 1e-3);
    let m = step_metrics(&t, &y, 1.0);
    assert_eq!((m.rise_s, m.settle_s), (None, None));
    // A sustained oscillation around the target never settles but does rise and overshoot.
    let (t, y) = sampled(|t| 1.0 - (3.0 * t).cos(), 10.0, 1e-3);
    let m = step_metrics(&t, &y, 1.0);
    assert!(m.rise_s.is_some() && m.settle_s.is_none());
    assert!((m.overshoot_pct - 100.0).abs() < 1e-3);
    // No step at all, and no samples at all.
    let m = step_metrics(&[0.0, 1.0], &[1.0, 1.0], 1.0);
    assert_eq!((m.rise_s, m.settle_s, m.overshoot_pct), (None, None, 0.0));
    let m = step_metrics(&[], &[], 1.0);
    assert_eq!((m.rise_s, m.settle_s, m.overshoot_pct), (None, None, 0.0));
}
