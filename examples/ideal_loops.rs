//! The paper's own linearised model (eq. 15.5 / Theorem 1): each loop as a double integrator
//! eta'' = h U, closed by the NLPID or LPID law with the paper's gains, a unit step from rest.
//! Its ITAE is what a loop achieves with a perfect inner loop and no coupling, i.e. the best
//! case any reading of the cascade can approach. Used by docs/reproduction.md.
//!
//! `cargo run --release --example ideal_loops`

use quadtune::model::controller::{nlpid, LOOPS};
use quadtune::model::integrator::rk4_step;
use quadtune::model::paper;
use quadtune::model::Vehicle;

/// ITAE, USQR and settled error of eta'' = h U(e, e', int e) for a unit step over `horizon` s.
fn ideal_itae(params: &[f64; 12], h: f64, dt: f64, horizon: f64) -> (f64, f64, f64) {
    let steps = (horizon / dt).round() as usize;
    // state: eta, eta', integral of e
    let mut x = [0.0f64; 3];
    let mut itae = 0.0;
    let mut usqr = 0.0;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let e = 1.0 - x[0];
        let w = if k == 0 || k == steps { 0.5 * dt } else { dt };
        itae += w * t * e.abs();
        usqr += w * nlpid(params, e, -x[1], x[2]).powi(2);
        if k == steps {
            break;
        }
        x = rk4_step(
            &mut |_, s: &[f64; 3]| {
                let e = 1.0 - s[0];
                [s[1], h * nlpid(params, e, -s[1], s[2]), e]
            },
            t,
            &x,
            dt,
        );
    }
    (itae, usqr, 1.0 - x[0])
}

fn main() {
    let v = Vehicle::default();
    let h = [1.0, 1.0, 1.0 / v.mass, 1.0 / v.ix, 1.0 / v.iy, 1.0 / v.iz];
    println!("Unit step on eta'' = h U (eq. 15.5), T = 50 s, dt = 1 ms: ITAE / USQR (final error)");
    println!(
        "{:<6} {:>32} {:>32}",
        "loop", "LPID (Table 4)", "NLPID (Table 5)"
    );
    let lp = paper::lpid_gains().genome();
    let nl = paper::nlpid_gains().genome();
    let p = |g: &[f64; 72], l: usize| -> [f64; 12] { g[l * 12..(l + 1) * 12].try_into().unwrap() };
    for (l, name) in LOOPS.iter().enumerate() {
        let (a, ua, ea) = ideal_itae(&p(&lp, l), h[l], 1e-3, 50.0);
        let (b, ub, eb) = ideal_itae(&p(&nl, l), h[l], 1e-3, 50.0);
        println!(
            "{name:<6} {a:>10.4} / {ua:>9.4} ({ea:>+8.1e}) {b:>10.4} / {ub:>9.4} ({eb:>+8.1e})"
        );
    }
    // Any reading of eq. 12-15 (matrix, m/T, thrust) changes, to first order, only the gain
    // kappa between U_x, U_y and the achieved acceleration. The best ITAE over all kappa:
    println!("\nBest ITAE over an outer-loop gain kappa in [0.01, 1000] (eta'' = kappa U):");
    for (l, name) in LOOPS.iter().enumerate().take(2) {
        for (kind, g) in [("LPID", &lp), ("NLPID", &nl)] {
            let best = (0..=100)
                .map(|i| 10f64.powf(-2.0 + 5.0 * i as f64 / 100.0))
                .map(|kappa| (ideal_itae(&p(g, l), kappa, 2e-3, 50.0).0, kappa))
                .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
            println!(
                "{name:<6} {kind:<6} min ITAE {:.4} at kappa = {:.3}",
                best.0, best.1
            );
        }
    }
}
