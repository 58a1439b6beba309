//! CMA-ES on the classic test functions, in the bounds' unit box with the defaults (mean at
//! the centre, sigma0 = 0.25 of each width, population 4 + floor(3 ln n)).
//!
//! The evaluation counts to reach f <= 1e-8 are checked against the ranges usually quoted
//! for CMA-ES with default settings at n = 10 (Hansen & Ostermeier, "Completely
//! Derandomized Self-Adaptation in Evolution Strategies", Evol. Comput. 9(2), 2001, and
//! pycma's documented runs): sphere about 1,000-2,000 f-evaluations, the ellipsoid of
//! condition 1e6 about 6,000-9,000, Rosenbrock about 5,000-10,000 (a run that falls into its
//! local minimum restarts). The bounds below widen them a little for the 1e-8 target and
//! the seed-to-seed spread; the figures are quoted from those sources' plots as we read
//! them, not re-derived here. The active update (the default, as in pycma) learns an
//! ill-conditioned covariance faster: Jastrebski & Arnold (CEC 2006) and Hansen & Ros
//! (BBOB-2010, "Benchmarking a weighted negative covariance matrix update") report up to
//! about 2x fewer evaluations on the ellipsoid and little change on the sphere, so the active
//! ellipsoid range is 3,000-6,500 and the positive-only one keeps 4,500-9,000. Measured
//! (median of 5 seeds): active sphere 1,420, ellipsoid 4,050, Rosenbrock 5,100; positive-only
//! ellipsoid 5,840; active sphere at n = 72: 8,752 (3 seeds).

use quadtune::optim::cmaes::{default_population, Cmaes, CmaesState, MAX_STD};
use quadtune::optim::{
    Bounds, Executor, Fitness, Optimizer, Problem, Termination, TerminationReason,
};

struct Func {
    bounds: Bounds,
    f: fn(&[f64]) -> f64,
}

impl Problem for Func {
    fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        Ok(genes
            .iter()
            .map(|g| {
                assert!(
                    self.bounds.contains(g),
                    "evaluated outside the bounds: {g:?}"
                );
                Fitness::new((self.f)(g), false)
            })
            .collect())
    }
}

/// Optimum at x_i = 1 (0.6 of the way through [-5, 5]).
fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - 1.0).powi(2)).sum()
}

fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    x.iter()
        .enumerate()
        .map(|(i, v)| 1e6f64.powf(i as f64 / (n - 1.0)) * (v - 1.0).powi(2))
        .sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Evaluations to reach 1e-8.
fn evals_to_target(f: fn(&[f64]) -> f64, n: usize, seed: u64, cm: &Cmaes) -> u64 {
    let p = Func {
        bounds: Bounds::new(vec![-5.0; n], vec![5.0; n]).unwrap(),
        f,
    };
    let (s, r) = Executor::new(p, cm.clone(), seed)
        .termination(Termination {
            max_generations: u64::MAX,
            max_evaluations: Some(2_000_000),
            target: Some(1e-8),
            ..Default::default()
        })
        .run()
        .unwrap();
    assert_eq!(r, TerminationReason::TargetReached, "seed {seed}");
    assert!(s.best_fitness.value <= 1e-8);
    s.evaluations
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort();
    v[v.len() / 2]
}

fn check(name: &str, f: fn(&[f64]) -> f64, n: usize, seeds: u64, lo: u64, hi: u64) -> u64 {
    check_with(&Cmaes::default(), name, f, n, seeds, lo, hi)
}

fn check_with(
    cm: &Cmaes,
    name: &str,
    f: fn(&[f64]) -> f64,
    n: usize,
    seeds: u64,
    lo: u64,
    hi: u64,
) -> u64 {
    let runs: Vec<u64> = (1..=seeds).map(|s| evals_to_target(f, n, s, cm)).collect();
    let m = median(runs.clone());
    eprintln!("{name} n={n}: evaluations to 1e-8 {runs:?}, median {m}");
    assert!(
        (lo..=hi).contains(&m),
        "{name} n={n}: median {m} evaluations outside [{lo}, {hi}] ({runs:?})"
    );
    m
}

#[test]
fn sphere_10() {
    check("sphere", sphere, 10, 5, 800, 2_000);
}

/// The active update against the positive-only one on the same seeds: it must learn the
/// 1e6 conditioning faster, each within its literature range.
#[test]
fn ellipsoid_10_active_beats_positive_only() {
    let active = check("ellipsoid", ellipsoid, 10, 5, 3_000, 6_500);
    let passive = Cmaes {
        active: false,
        ..Cmaes::default()
    };
    let positive = check_with(
        &passive,
        "ellipsoid (positive only)",
        ellipsoid,
        10,
        5,
        4_500,
        9_000,
    );
    assert!(
        active < positive,
        "active {active} evaluations, positive-only {positive}"
    );
}

#[test]
fn rosenbrock_10() {
    check("rosenbrock", rosenbrock, 10, 5, 4_000, 10_000);
}

/// n = 72 (the tuner's NLPID genome): on the sphere the evaluations grow about linearly
/// with n (the sphere row at n = 10 times 72 / 10 and a slower log-population gain).
#[test]
fn sphere_72() {
    check("sphere", sphere, 72, 3, 6_000, 14_000);
}

/// The ellipsoid at n = 72 needs the covariance to learn 72 scales, roughly n^2 times the
/// sphere's work: too slow for every test run (`cargo test --release --test it
/// cmaes::ellipsoid_72 -- --ignored`).
#[test]
#[ignore]
fn ellipsoid_72() {
    check("ellipsoid", ellipsoid, 72, 1, 150_000, 450_000);
}

#[test]
fn every_evaluated_point_is_inside_the_bounds() {
    // The optimum outside the box pulls the search onto its faces.
    fn far(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 40.0).powi(2)).sum()
    }
    let p = Func {
        bounds: Bounds::new(
            vec![-1.0, 0.0, 2.0, -3.0, 0.5, 7.0],
            vec![1.0, 0.001, 2.0, 3.0, 0.6, 70.0],
        )
        .unwrap(),
        f: far,
    };
    let mut seen = Vec::new();
    struct Spy<'a>(&'a mut Vec<Vec<f64>>);
    impl quadtune::optim::Observer<quadtune::optim::cmaes::CmaesState> for Spy<'_> {
        fn observe(
            &mut self,
            s: &quadtune::optim::State<quadtune::optim::cmaes::CmaesState>,
            _: quadtune::optim::Event,
        ) -> anyhow::Result<()> {
            self.0.extend(s.population().iter().cloned());
            Ok(())
        }
    }
    let b = p.bounds.clone();
    let (s, _) = Executor::new(p, Cmaes::default(), 4)
        .termination(Termination {
            max_generations: 300,
            ..Default::default()
        })
        .add_observer(Spy(&mut seen))
        .run()
        .unwrap();
    assert!(seen.len() > 1000);
    assert!(seen.iter().all(|g| b.contains(g)));
    // It finds the corner nearest the far optimum.
    assert!(
        (s.best[0] - 1.0).abs() < 1e-3 && (s.best[5] - 40.0).abs() < 1e-3,
        "{:?}",
        s.best
    );
}

#[test]
fn default_population_and_restarts_double_it() {
    assert_eq!(default_population(10), 10);
    assert_eq!(default_population(72), 16);
    assert_eq!(default_population(2), 6);
    // A flat function stops each restart on tolfun; IPOP doubles the population.
    fn flat(_: &[f64]) -> f64 {
        1.0
    }
    let p = Func {
        bounds: Bounds::new(vec![0.0; 5], vec![1.0; 5]).unwrap(),
        f: flat,
    };
    let cm = Cmaes {
        max_restarts: 3,
        ..Default::default()
    };
    // Far more generations than four restarts on a flat function take: a bound, should
    // the restarts never converge.
    let (s, r) = Executor::new(p, cm.clone(), 1)
        .termination(Termination {
            max_generations: 100_000,
            ..Default::default()
        })
        .run()
        .unwrap();
    assert_eq!(r, TerminationReason::Converged);
    let recs = &s.opt.restarts;
    assert_eq!(recs.len(), 4);
    for (k, rec) in recs.iter().enumerate() {
        assert_eq!(rec.population, 8 << k);
        assert_eq!(rec.reason.name(), "tolfun");
    }
    assert!(cm.stop(&s.opt).unwrap().contains("tolfun"));
    // A population of 4096 is accepted.
    let big = Cmaes {
        population: 4096,
        ..Default::default()
    };
    let st = big
        .init(&Bounds::new(vec![0.0; 72], vec![1.0; 72]).unwrap())
        .unwrap();
    assert_eq!(st.lambda, 4096);
}

/// pycma's `maxstd`: after every update no coordinate's standard deviation sigma sqrt(C_ii) is
/// above 1/3 of its bound range, even on a slope whose optimum lies outside the box, where the
/// evolution path stays long and CSA keeps raising sigma (a large population, as on a GPU).
#[test]
fn standard_deviations_stay_within_a_third_of_the_box() {
    fn slope(x: &[f64]) -> f64 {
        -x.iter().sum::<f64>()
    }
    let n = 10;
    let p = Func {
        bounds: Bounds::new(vec![0.0; n], vec![1.0; n]).unwrap(),
        f: slope,
    };
    struct StdSpy<'a> {
        widest: &'a mut f64,
        largest_sigma: &'a mut f64,
        seen: &'a mut usize,
    }
    impl quadtune::optim::Observer<CmaesState> for StdSpy<'_> {
        fn observe(
            &mut self,
            s: &quadtune::optim::State<CmaesState>,
            _: quadtune::optim::Event,
        ) -> anyhow::Result<()> {
            let o = &s.opt;
            for i in 0..o.n {
                *self.widest = self.widest.max(o.sigma * o.cov[i * o.n + i].sqrt());
            }
            *self.largest_sigma = self.largest_sigma.max(o.sigma);
            *self.seen += 1;
            Ok(())
        }
    }
    let (mut widest, mut largest_sigma, mut seen) = (0.0f64, 0.0f64, 0usize);
    let cm = Cmaes {
        population: 256,
        max_restarts: 0,
        ..Cmaes::default()
    };
    Executor::new(p, cm, 3)
        .termination(Termination {
            max_generations: 40,
            ..Default::default()
        })
        .add_observer(StdSpy {
            widest: &mut widest,
            largest_sigma: &mut largest_sigma,
            seen: &mut seen,
        })
        .run()
        .unwrap();
    eprintln!("widest std {widest}, largest sigma {largest_sigma}, {seen} states");
    assert!(seen >= 30, "{seen} states observed");
    // The slope pulls every coordinate outward and CSA keeps raising sigma: the cap must
    // bind (the widest standard deviation sits on it) and never be passed.
    assert!(
        widest >= MAX_STD * (1.0 - 1e-9),
        "the cap never bound (widest std {widest}, largest sigma {largest_sigma}): the test \
         does not exercise it"
    );
    assert!(
        widest <= MAX_STD * (1.0 + 1e-12),
        "a standard deviation reached {widest} > {MAX_STD}"
    );
}
