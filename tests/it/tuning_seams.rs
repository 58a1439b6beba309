//! The library seams the Python package stands on: the per-run costs behind a batch's
//! scores, and the executor's run over a caller-supplied problem.

use quadtune::config::Config;
use quadtune::evaluator::{Evaluator, LanesEvaluator, ReferenceEvaluator};
use quadtune::optim::{Bounds, Fitness, Problem};
use quadtune::tuning;
use quadtune::tuning::problem::{objectives, QuadProblem};
use quadtune::tuning::rundir::files;
use std::path::PathBuf;

const DEFAULT: &str = include_str!("../../configs/default.toml");

fn cfg(sets: &[&str]) -> Config {
    let base = Config::from_toml_str(DEFAULT, "configs/default.toml").unwrap();
    let mut all = vec![
        "sim.horizon=0.5".to_string(),
        "tune.backend=\"cpu\"".to_string(),
        "tune.time_budget_s=0.0".to_string(),
        "tune.population=8".to_string(),
        "tune.generations=2".to_string(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    base.with_overrides(&all).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-seams-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn evaluate_detailed_keeps_the_runs_behind_the_scores() {
    let c = cfg(&[
        "tune.require_hurwitz=true",
        "tune.loops=[\"x\"]",
        "tune.objective=\"paper\"",
    ]);
    let mut p = QuadProblem::new(&c, Box::new(ReferenceEvaluator::new(0).unwrap()));
    let good = p.map().genes_of(&c.gains);
    let mut bad = good.clone();
    bad[2] = 0.0; // no derivative: fails Theorem 1, never simulated
    bad[3] = 0.0;
    let batch = [good.clone(), bad, good];
    let d = p.evaluate_detailed(&batch).unwrap();
    assert_eq!(d.fitness, p.evaluate(&batch).unwrap());
    assert_eq!(d.simulated, vec![0, 2]);
    let runs = p.runs_per_individual();
    assert_eq!(d.costs.len(), 2 * runs);
    assert_eq!(p.set_len(), 1);
    // Paper objective: the score is the run's OPI, and J1 + J2 its two halves.
    let c0 = d.costs[0];
    assert_eq!(d.fitness[0].value, c0.opi);
    let j = objectives(&c.cost, &c0.itae, &c0.usqr);
    assert_eq!(d.fitness[0].objectives, Some(j));
    assert!((j[0] + j[1] - c0.opi).abs() < 1e-12 * c0.opi);
    assert_eq!(d.fitness[1], Fitness::new(p.reject_score(), true));
}

/// A problem that scores through another (as a remote evaluator would).
struct Forward(QuadProblem, Bounds, usize);

impl Problem for Forward {
    fn bounds(&self) -> &Bounds {
        &self.1
    }
    fn runs_per_individual(&self) -> usize {
        self.0.runs_per_individual()
    }
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        self.2 += genes.len();
        self.0.evaluate(genes)
    }
}

#[test]
fn run_problem_writes_the_run_of_run_with() {
    let c = cfg(&[]);
    let a = tmp("with");
    let b = tmp("problem");
    let lanes = || -> Box<dyn Evaluator + Send> { Box::new(LanesEvaluator::new(0).unwrap()) };
    tuning::run_with(&c, &a, None, None, vec![], lanes()).unwrap();
    let inner = QuadProblem::new(&c, lanes());
    let bounds = inner.map().bounds();
    let name = inner.evaluator_name();
    let out =
        tuning::run_problem(&c, &b, None, None, vec![], Forward(inner, bounds, 0), name).unwrap();
    for f in [
        files::POPULATION,
        files::BEST_GAINS,
        files::GENES,
        files::CONFIG,
    ] {
        assert_eq!(
            std::fs::read_to_string(a.join(f)).unwrap(),
            std::fs::read_to_string(b.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(out.state.generation, 2);
    // Bounds of other genes than the configuration's are refused.
    let other = QuadProblem::new(&cfg(&["tune.loops=[\"z\"]"]), lanes());
    let ob = other.map().bounds();
    let e = tuning::run_problem(
        &c,
        &tmp("other"),
        None,
        None,
        vec![],
        Forward(other, ob, 0),
        "x".into(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("bounds differ from the 72 genes"),
        "{e}"
    );
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}
