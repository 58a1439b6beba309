//! NSGA-II: sorting and crowding on hand-made scores, a two-objective toy, and the tuner's
//! run directory (front non-dominated, J1 + J2 = OPI, members loadable).

use quadtune::optim::nsga2::{crowding_distance, dominates, non_dominated_sort, Nsga2};
use quadtune::optim::{
    AnyCrossover, AnyMutation, Bounds, Executor, Fitness, PolynomialMutation, Problem, Sbx,
    Termination,
};

fn f2(a: f64, b: f64) -> Fitness {
    Fitness::with_objectives(a + b, false, [a, b])
}

#[test]
fn sorting_and_crowding_by_hand() {
    let f = vec![
        f2(1.0, 5.0),
        f2(2.0, 3.0),
        f2(3.0, 1.0),
        f2(2.0, 4.0), // dominated by (2, 3)
        f2(4.0, 4.0), // dominated by (2, 3) and (3, 1)
        Fitness::new(0.1, true),
    ];
    assert!(dominates(&f[1], &f[3]) && !dominates(&f[0], &f[2]));
    assert!(
        dominates(&f[4], &f[5]),
        "a diverged one is dominated by every other"
    );
    assert_eq!(non_dominated_sort(&f), vec![0, 0, 0, 1, 2, 3]);
    let d = crowding_distance(&f, &[0, 1, 2]);
    assert!(d[0].is_infinite() && d[2].is_infinite());
    // Middle: (3 - 1) / 2 + (5 - 1) / 4 = 2.
    assert!((d[1] - 2.0).abs() < 1e-12, "{d:?}");
}

#[test]
fn constrained_domination_ranks_the_violation_first() {
    let feasible = f2(5.0, 5.0);
    let slightly = f2(1.0, 1.0).with_violation(0.1);
    let badly = f2(0.5, 0.5).with_violation(0.3);
    // Better objectives do not help an infeasible individual.
    assert!(dominates(&feasible, &slightly) && dominates(&feasible, &badly));
    assert!(dominates(&slightly, &badly) && !dominates(&badly, &slightly));
    // Equal violations compare by the objectives.
    let also = f2(1.5, 1.5).with_violation(0.1);
    assert!(dominates(&slightly, &also));
    assert_eq!(
        non_dominated_sort(&[badly, also, slightly, feasible, f2(6.0, 4.0)]),
        vec![3, 2, 1, 0, 0]
    );
}

/// ZDT1 (Zitzler, Deb & Thiele 2000): f1 = x1, f2 = g (1 - sqrt(x1 / g)),
/// g = 1 + 9 mean(x2..xn); the front is g = 1.
struct Zdt1(Bounds);

impl Problem for Zdt1 {
    fn bounds(&self) -> &Bounds {
        &self.0
    }
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        Ok(genes
            .iter()
            .map(|x| {
                let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
                let a = x[0];
                let b = g * (1.0 - (a / g).sqrt());
                f2(a, b)
            })
            .collect())
    }
}

#[test]
fn zdt1_front_is_non_dominated_spread_and_near_the_true_front() {
    let n = 10;
    let opt = Nsga2 {
        population: 60,
        crossover: AnyCrossover::Sbx(Sbx { eta: 15.0 }),
        crossover_rate: 0.9,
        mutation: AnyMutation::Polynomial(PolynomialMutation {
            rate: 1.0 / n as f64,
            eta: 20.0,
        }),
        seeds: vec![],
    };
    let (s, _) = Executor::new(
        Zdt1(Bounds::new(vec![0.0; n], vec![1.0; n]).unwrap()),
        opt,
        3,
    )
    .termination(Termination {
        max_generations: 150,
        ..Default::default()
    })
    .run()
    .unwrap();
    let front = s.opt.front();
    assert!(front.len() >= 30, "{}", front.len());
    for &a in &front {
        for &b in &front {
            assert!(!dominates(&s.opt.fitness[a], &s.opt.fitness[b]));
        }
        let [f1, f2v] = s.opt.fitness[a].objectives.unwrap();
        // Near the true front f2 = 1 - sqrt(f1).
        assert!(f2v - (1.0 - f1.sqrt()) < 0.1, "({f1}, {f2v})");
    }
    let f1: Vec<f64> = front
        .iter()
        .map(|&i| s.opt.fitness[i].objectives.unwrap()[0])
        .collect();
    let (lo, hi) = f1
        .iter()
        .fold((1.0f64, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(lo < 0.05 && hi > 0.9, "spread [{lo}, {hi}]");
}

#[test]
fn tuner_front_is_non_dominated_and_members_load() {
    use quadtune::config::Config;
    use quadtune::evaluator::ReferenceEvaluator;
    use quadtune::tuning;
    use quadtune::tuning::rundir::files;
    let base =
        Config::from_toml_str(include_str!("../../configs/default.toml"), "default").unwrap();
    let c = base
        .with_overrides(&[
            "sim.horizon=2.0".to_string(),
            "tune.backend=\"cpu\"".to_string(),
            "tune.optimizer=\"nsga2\"".to_string(),
            // Eq. 19's halves and their sum, as the paper scores them.
            "tune.objective=\"paper\"".to_string(),
            "tune.nsga2_population=24".to_string(),
            "tune.generations=3".to_string(),
            "tune.time_budget_s=0".to_string(),
        ])
        .unwrap();
    let d = std::env::temp_dir().join(format!("qt-nsga2-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let r = tuning::run_with(
        &c,
        &d,
        None,
        None,
        vec![],
        Box::new(ReferenceEvaluator::new(0).unwrap()),
    )
    .unwrap();
    let csv = std::fs::read_to_string(d.join(files::PARETO)).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(!rows.is_empty());
    for a in &rows {
        // J1 + J2 = OPI.
        assert!(
            (a[1] + a[2] - a[3]).abs() <= 1e-12 * a[3].abs().max(1.0),
            "{a:?}"
        );
        for b in &rows {
            let dom = a[1] <= b[1] && a[2] <= b[2] && (a[1] < b[1] || a[2] < b[2]);
            assert!(!dom, "{a:?} dominates {b:?}");
        }
    }
    // Each member's gains load and score what pareto.csv says.
    for (k, row) in rows.iter().enumerate() {
        let p = d
            .join(files::PARETO_DIR)
            .join(format!("member-{k:03}.toml"));
        let g: quadtune::model::controller::Gains =
            toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let cst = quadtune::sim::run::<f64>(
            &c.physics(),
            &g.genome(),
            quadtune::model::scenario::Scenario::Step,
        );
        // pareto.csv's opi is J1 + J2: eq. 19's OPI up to the order of the sum.
        assert!(
            (cst.opi - row[3]).abs() <= 1e-12 * cst.opi,
            "{} vs {}",
            cst.opi,
            row[3]
        );
        let j = tuning::problem::objectives(&c.physics().cost, &cst.itae, &cst.usqr);
        assert_eq!([j[0], j[1]], [row[1], row[2]]);
    }
    assert!(d.join("pareto.png").exists() && d.join("pareto.svg").exists());
    // The OPI-best ever is no worse than the front's best member.
    let front_best = rows.iter().map(|r| r[3]).fold(f64::INFINITY, f64::min);
    assert!(r.state.best_fitness.value <= front_best);
    let _ = std::fs::remove_dir_all(d);
}
