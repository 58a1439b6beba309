//! Precision of the f32 mirror (what the GPU computes) against the f64 reference: the worst
//! relative difference per axis over the paper's two controllers on the four scenarios.
//!
//! `cargo run --release --example f32_vs_f64`

use quadtune::model::paper;
use quadtune::model::scenario::ALL_SCENARIOS;
use quadtune::sim::cost::AXES;
use quadtune::sim::physics::Physics;
use quadtune::sim::run;

fn main() {
    let physics = Physics::default();
    println!(
        "{:<8} {:<7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}   {:>9}",
        "ctrl", "case", "x", "y", "z", "phi", "theta", "psi", "OPI"
    );
    for kind in ["lpid", "nlpid"] {
        let g = paper::gains_for(kind).unwrap().genome();
        for s in ALL_SCENARIOS {
            let a = run::<f64>(&physics, &g, s);
            let b = run::<f32>(&physics, &g, s);
            let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-30);
            let itae: Vec<String> = (0..AXES.len())
                .map(|i| format!("{:9.1e}", rel(a.itae[i], b.itae[i])))
                .collect();
            println!(
                "{kind:<8} {:<7} {}   {:9.1e}  (ITAE)",
                s.name(),
                itae.join(" "),
                rel(a.opi, b.opi)
            );
            let usqr: Vec<String> = (0..AXES.len())
                .map(|i| format!("{:9.1e}", rel(a.usqr[i], b.usqr[i])))
                .collect();
            println!("{:<8} {:<7} {}              (USQR)", "", "", usqr.join(" "));
        }
    }
}
