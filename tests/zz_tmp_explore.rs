use quadtune::config::*;
use quadtune::paper;
use quadtune::scenario::*;
use quadtune::sim::*;
#[test]
fn explore() {
    for g in [paper::nlpid_gains(), paper::lpid_gains()] {
        let mut v = vec![];
        for dt in [4e-3, 2e-3, 1e-3, 5e-4] {
            let mut p = Physics::default(); p.sim.dt = dt;
            let a = run::<f64>(&p, &g.genome(), Scenario::Step);
            p.reading.control_update = ControlUpdate::EveryStage;
            let b = run::<f64>(&p, &g.genome(), Scenario::Step);
            println!("{} dt {dt} zoh {} {} every {} {}", g.kind(), a.opi, a.diverged, b.opi, b.diverged);
            v.push((a.opi, b.opi));
        }
        for w in v.windows(3) { println!("ratio zoh {} every {}", (w[0].0-w[1].0)/(w[1].0-w[2].0), (w[0].1-w[1].1)/(w[1].1-w[2].1)); }
    }
}
