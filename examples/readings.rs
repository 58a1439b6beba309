//! Every reading of the paper's open points, scored against Table 11: generates the
//! alternatives table of docs/reproduction.md.
//!
//! `cargo run --release --example readings`

use quadtune::analysis::analyse;
use quadtune::model::paper;
use quadtune::model::scenario::{Scenario, ALL_SCENARIOS};
use quadtune::sim::physics::{
    ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, Reading,
};

/// Mean |ln(ours / paper)| over Table 11's eight ITAE/USQR entries and the OPI.
fn distance(physics: &Physics, kind: &str) -> (f64, f64, bool) {
    let g = paper::gains_for(kind).unwrap();
    let p = paper::published(kind).unwrap();
    let a = analyse(physics, &g, Scenario::Step, 1000);
    let mut d = (a.costs.opi / p.opi).ln().abs();
    for (c, &axis) in paper::TABLE_AXES.iter().enumerate() {
        d +=
            (a.axes[axis].itae / p.itae[c]).ln().abs() + (a.axes[axis].usqr / p.usqr[c]).ln().abs();
    }
    let stable_everywhere = ALL_SCENARIOS
        .iter()
        .all(|&s| !analyse(physics, &g, s, 100_000).costs.diverged);
    (d / 9.0, a.costs.opi, stable_everywhere)
}

fn main() {
    println!("| feed-forward | eq. 15 | m/T uses | e-dot | update | LPID OPI | NLPID OPI | distance | stable on all 4 |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for ff in [false, true] {
        for mixing in [OuterMixing::PaperEq15, OuterMixing::ExactInverse] {
            for thrust in [OuterThrust::Live, OuterThrust::Hover] {
                for (der, upd) in [
                    (Derivative::MeasuredRate, ControlUpdate::Zoh),
                    (Derivative::MeasuredRate, ControlUpdate::EveryStage),
                    (Derivative::ErrorDifference, ControlUpdate::Zoh),
                ] {
                    let physics = Physics {
                        reading: Reading {
                            thrust_feedforward: ff,
                            outer_mixing: mixing,
                            outer_thrust: thrust,
                            derivative: der,
                            control_update: upd,
                            ..Reading::default()
                        },
                        ..Physics::default()
                    };
                    let (dl, ol, sl) = distance(&physics, "lpid");
                    let (dn, on, sn) = distance(&physics, "nlpid");
                    rows.push(((dl + dn) / 2.0, format!(
                        "| {ff} | {mixing:?} | {thrust:?} | {der:?} | {upd:?} | {ol:.4} | {on:.4} | {:.3} | {} |",
                        (dl + dn) / 2.0,
                        if sl && sn { "yes" } else { "no" }
                    )));
                }
            }
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, r) in rows {
        println!("{r}");
    }
    println!(
        "\npaper: LPID OPI {}, NLPID OPI {}",
        paper::published("lpid").unwrap().opi,
        paper::published("nlpid").unwrap().opi
    );
}
