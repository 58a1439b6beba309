//! The GA's operators and driver on toy problems: bounds, selection pressure, elitism,
//! ordering of diverged individuals, NaN-free statistics.

use quadtune::optim::ga::*;
use quadtune::optim::*;
use rand::Rng;

/// Random bounds (some genes fixed, some at 0, some wide) and two parents inside them, some on
/// the edges.
fn random_case(rng: &mut OptRng) -> (Bounds, Vec<f64>, Vec<f64>) {
    let n = rng.random_range(1..40);
    let mut lo = Vec::new();
    let mut hi = Vec::new();
    for _ in 0..n {
        let a: f64 = match rng.random_range(0..4) {
            0 => 0.0,
            1 => rng.random_range(-1e3..1e3),
            2 => rng.random_range(0.0..1e-5),
            _ => rng.random_range(0.0..100.0),
        };
        let w: f64 = match rng.random_range(0..4) {
            0 => 0.0,
            1 => rng.random_range(0.0..1e-9),
            _ => rng.random_range(0.0..500.0),
        };
        lo.push(a);
        hi.push(a + w);
    }
    let b = Bounds::new(lo, hi).unwrap();
    let pick = |rng: &mut OptRng, i: usize| -> f64 {
        match rng.random_range(0..5) {
            0 => b.lo(i),
            1 => b.hi(i),
            _ => b.clamp(i, b.lo(i) + rng.random::<f64>() * b.width(i)),
        }
    };
    let p1: Vec<f64> = (0..n).map(|i| pick(rng, i)).collect();
    let p2: Vec<f64> = (0..n).map(|i| pick(rng, i)).collect();
    (b, p1, p2)
}

#[test]
fn every_operator_keeps_genes_inside_bounds() {
    let crossovers = [
        AnyCrossover::Sbx(Sbx { eta: 0.0 }),
        AnyCrossover::Sbx(Sbx { eta: 2.0 }),
        AnyCrossover::Sbx(Sbx { eta: 30.0 }),
        AnyCrossover::Blx(BlxAlpha { alpha: 0.0 }),
        AnyCrossover::Blx(BlxAlpha { alpha: 0.5 }),
        AnyCrossover::Blx(BlxAlpha { alpha: 3.0 }),
    ];
    let mutations = [
        AnyMutation::Gaussian(GaussianMutation {
            rate: 1.0,
            sigma: 0.1,
        }),
        AnyMutation::Gaussian(GaussianMutation {
            rate: 0.5,
            sigma: 10.0,
        }),
        AnyMutation::Polynomial(PolynomialMutation {
            rate: 1.0,
            eta: 0.0,
        }),
        AnyMutation::Polynomial(PolynomialMutation {
            rate: 0.3,
            eta: 20.0,
        }),
    ];
    for seed in 0..2000u64 {
        let mut rng = rng_from_seed(seed);
        let (b, p1, p2) = random_case(&mut rng);
        assert!(b.contains(&p1) && b.contains(&p2));
        let s = b.sample(&mut rng);
        assert!(b.contains(&s), "seed {seed}: sample {s:?} outside");
        for c in &crossovers {
            let (c1, c2) = c.crossover(&p1, &p2, &b, &mut rng);
            assert!(
                b.contains(&c1),
                "seed {seed}: {c:?} gave {c1:?} outside {b:?}"
            );
            assert!(
                b.contains(&c2),
                "seed {seed}: {c:?} gave {c2:?} outside {b:?}"
            );
        }
        for m in &mutations {
            let mut g = p1.clone();
            for _ in 0..5 {
                m.mutate(&mut g, &b, &mut rng);
                assert!(
                    b.contains(&g),
                    "seed {seed}: {m:?} gave {g:?} outside {b:?}"
                );
            }
        }
    }
}

#[test]
fn solver_generations_stay_inside_bounds() {
    // The whole breeding step (selection, crossover, mutation, elitism) on random scores.
    for seed in 0..200u64 {
        let mut rng = rng_from_seed(seed);
        let (b, _, _) = random_case(&mut rng);
        let ga = GeneticAlgorithm {
            population: 12,
            selection: Tournament { size: 3 },
            crossover: AnyCrossover::Sbx(Sbx { eta: 5.0 }),
            crossover_rate: 0.9,
            mutation: AnyMutation::Polynomial(PolynomialMutation {
                rate: 0.5,
                eta: 5.0,
            }),
            elitism: Elitism { count: 2 },
            seeds: vec![vec![1e9; b.len()]],
        };
        let pop = ga.initial(&b, &mut rng);
        assert!(pop.iter().all(|g| b.contains(g)), "seed {seed}: initial");
        let fitness: Vec<Fitness> = (0..12)
            .map(|_| Fitness::new(rng.random(), rng.random_bool(0.2)))
            .collect();
        let Ask { genes: next, known } = ga.next_generation(&pop, &fitness, &b, &mut rng);
        assert_eq!(next.len(), 12);
        assert_eq!(known.len(), 12);
        assert!(next.iter().all(|g| b.contains(g)), "seed {seed}: offspring");
    }
}

#[test]
fn tournament_prefers_the_better_at_the_expected_rate() {
    // n distinct scores; rank r (0 = best) wins a size-k tournament with replacement with
    // probability ((n - r) / n)^k - ((n - r - 1) / n)^k.
    let n = 8;
    let fitness: Vec<Fitness> = (0..n)
        .map(|i| Fitness::new(((i * 5) % n) as f64, false))
        .collect();
    let draws = 200_000;
    for k in [1usize, 2, 3, 5] {
        let t = Tournament { size: k };
        let mut rng = rng_from_seed(42 + k as u64);
        let mut count = vec![0usize; n];
        for _ in 0..draws {
            count[fitness[t.select(&fitness, &mut rng)].value as usize] += 1;
        }
        for (r, &c) in count.iter().enumerate() {
            let p = ((n - r) as f64 / n as f64).powi(k as i32)
                - ((n - r - 1) as f64 / n as f64).powi(k as i32);
            let f = c as f64 / draws as f64;
            let sigma = (p * (1.0 - p) / draws as f64).sqrt();
            assert!(
                (f - p).abs() < 5.0 * sigma + 1e-9,
                "size {k}, rank {r}: frequency {f:.5}, expected {p:.5}"
            );
        }
    }
    // Two individuals, size 2: the better wins 3/4 of the time.
    let two = [Fitness::new(2.0, false), Fitness::new(1.0, false)];
    let mut rng = rng_from_seed(7);
    let wins = (0..draws)
        .filter(|_| Tournament { size: 2 }.select(&two, &mut rng) == 1)
        .count();
    let f = wins as f64 / draws as f64;
    assert!((f - 0.75).abs() < 0.005, "better of two won {f}");
}

#[test]
fn diverged_individuals_rank_last_and_statistics_have_no_nan() {
    let ok_bad = Fitness::new(1e9, false);
    let div_small = Fitness::new(0.1, true);
    let nan = Fitness::new(f64::NAN, false);
    let inf = Fitness::new(f64::INFINITY, false);
    assert!(nan.diverged && inf.diverged);
    assert!(ok_bad.better_than(&div_small));
    assert!(ok_bad.better_than(&nan));
    assert!(div_small.better_than(&nan));
    assert!(!nan.better_than(&nan));

    let pop = [div_small, nan, ok_bad, inf, Fitness::new(3.0, false)];
    let st = statistics(&pop);
    assert_eq!(st.best_index, 4);
    assert_eq!(st.best, 3.0);
    assert_eq!(st.diverged, 3);
    assert_eq!(st.mean, (1e9 + 3.0) / 2.0);
    assert!(st.std.is_finite());
    let order = Elitism { count: 5 }.select(&pop);
    assert_eq!(order[..3], [4, 2, 0]);

    // All diverged, some non-finite: still finite numbers.
    let all = [nan, inf, div_small, Fitness::new(f64::NEG_INFINITY, true)];
    let st = statistics(&all);
    assert!(st.best.is_finite() && st.mean.is_finite() && st.std.is_finite());
    assert_eq!(st.diverged, 4);
    let st = statistics(&[nan, inf]);
    assert!(st.best.is_finite() && st.mean.is_finite() && st.std.is_finite());
    let st = statistics(&[]);
    assert_eq!((st.best, st.mean, st.std, st.diverged), (0.0, 0.0, 0.0, 0));

    // Tournaments treat the diverged one (with the smaller value) as the worse: with two
    // individuals and size 2 the other wins 3/4 of the time.
    let two = [div_small, ok_bad];
    let mut rng = rng_from_seed(1);
    let n = 100_000;
    let wins = (0..n)
        .filter(|_| Tournament { size: 2 }.select(&two, &mut rng) == 1)
        .count();
    assert!((wins as f64 / n as f64 - 0.75).abs() < 0.01, "{wins}");
}

/// A toy problem: a shifted sphere whose scores are NaN or "diverged" in some regions.
struct Toy {
    bounds: Bounds,
    calls: usize,
}

impl Problem for Toy {
    fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
        self.calls += genes.len();
        Ok(genes
            .iter()
            .map(|g| {
                let v: f64 = g.iter().map(|x| (x - 0.3) * (x - 0.3)).sum();
                if g[0] > 0.9 {
                    Fitness::new(f64::NAN, false)
                } else if g[1] > 0.9 {
                    Fitness::new(1e6, true)
                } else {
                    Fitness::new(v, false)
                }
            })
            .collect())
    }
}

fn toy_ga(elitism: usize, pop: usize) -> GeneticAlgorithm<Tournament, AnyCrossover, AnyMutation> {
    GeneticAlgorithm {
        population: pop,
        selection: Tournament { size: 2 },
        crossover: AnyCrossover::Blx(BlxAlpha { alpha: 0.5 }),
        crossover_rate: 0.9,
        mutation: AnyMutation::Gaussian(GaussianMutation {
            rate: 0.3,
            sigma: 0.2,
        }),
        elitism: Elitism { count: elitism },
        seeds: vec![],
    }
}

fn toy(n: usize) -> Toy {
    Toy {
        bounds: Bounds::new(vec![0.0; n], vec![1.0; n]).unwrap(),
        calls: 0,
    }
}

#[test]
fn elitism_never_loses_the_best() {
    for seed in 0..40u64 {
        let ex = Executor::new(toy(6), toy_ga(1, 16), seed).termination(Termination {
            max_generations: 25,
            ..Default::default()
        });
        let (state, reason) = ex.run().unwrap();
        assert_eq!(reason, TerminationReason::MaxGenerations);
        assert_eq!(state.history.len(), 26);
        for w in state.history.windows(2) {
            assert!(
                w[1].best <= w[0].best,
                "seed {seed}: best rose from {} to {} at generation {}",
                w[0].best,
                w[1].best,
                w[1].generation
            );
        }
        for h in &state.history {
            assert!(h.best.is_finite() && h.mean.is_finite() && h.std.is_finite());
        }
        // The best ever is in the final population.
        assert!(state.population().contains(&state.best));
    }
}

#[test]
fn executor_is_deterministic_and_resumes_exactly() {
    let term = |g| Termination {
        max_generations: g,
        ..Default::default()
    };
    let (a, _) = Executor::new(toy(5), toy_ga(2, 20), 9)
        .termination(term(12))
        .run()
        .unwrap();
    let (b, _) = Executor::new(toy(5), toy_ga(2, 20), 9)
        .termination(term(12))
        .run()
        .unwrap();
    let strip = |s: &State<GaState>| -> Vec<(u64, f64, f64, f64, u64)> {
        s.history
            .iter()
            .map(|h| (h.generation, h.best, h.mean, h.std, h.diverged))
            .collect()
    };
    assert_eq!(strip(&a), strip(&b));
    assert_eq!(a.population(), b.population());

    let (half, _) = Executor::new(toy(5), toy_ga(2, 20), 9)
        .termination(term(5))
        .run()
        .unwrap();
    // Through the serialised snapshot, as a checkpoint would.
    let text = toml::to_string(&half.snapshot()).unwrap();
    let back = State::from_snapshot(toml::from_str(&text).unwrap()).unwrap();
    let (c, _) = Executor::resume(toy(5), toy_ga(2, 20), back)
        .termination(term(12))
        .run()
        .unwrap();
    assert_eq!(strip(&a), strip(&c));
    assert_eq!(a.population(), c.population());
    assert_eq!(a.best, c.best);
    assert_eq!(a.fitness(), c.fitness());

    // A different seed is a different run.
    let (d, _) = Executor::new(toy(5), toy_ga(2, 20), 10)
        .termination(term(12))
        .run()
        .unwrap();
    assert_ne!(a.population(), d.population());
}

#[test]
fn stop_criteria() {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    // Target.
    let (s, r) = Executor::new(toy(3), toy_ga(1, 20), 3)
        .termination(Termination {
            max_generations: 1000,
            target: Some(0.05),
            ..Default::default()
        })
        .run()
        .unwrap();
    assert_eq!(r, TerminationReason::TargetReached);
    assert!(s.best_fitness.value <= 0.05);
    // Stall: a flat problem never improves after generation 0.
    struct Flat(Bounds);
    impl Problem for Flat {
        fn bounds(&self) -> &Bounds {
            &self.0
        }
        fn evaluate(&mut self, g: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
            Ok(vec![Fitness::new(1.0, false); g.len()])
        }
    }
    let (s, r) = Executor::new(
        Flat(Bounds::new(vec![0.0], vec![1.0]).unwrap()),
        toy_ga(1, 8),
        3,
    )
    .termination(Termination {
        max_generations: 1000,
        stall_generations: 4,
        ..Default::default()
    })
    .run()
    .unwrap();
    assert_eq!(r, TerminationReason::Stalled);
    assert_eq!(s.generation, 4);
    // Interrupt: stops before breeding.
    let stop = Arc::new(AtomicBool::new(true));
    let (s, r) = Executor::new(toy(3), toy_ga(1, 8), 3)
        .termination(Termination {
            max_generations: 1000,
            stop: Some(stop),
            ..Default::default()
        })
        .run()
        .unwrap();
    assert_eq!(r, TerminationReason::Interrupted);
    assert_eq!(s.generation, 0);
    // Time budget. The generation limit (far above what 0.05 s allows) ends the run
    // should the budget be missed.
    let (_, r) = Executor::new(toy(3), toy_ga(1, 8), 3)
        .termination(Termination {
            max_generations: 1_000_000,
            time_budget_s: Some(0.05),
            ..Default::default()
        })
        .run()
        .unwrap();
    assert_eq!(r, TerminationReason::TimeBudget);
}

#[test]
fn elites_and_unchanged_copies_are_not_rescored() {
    let mut ga = toy_ga(3, 10);
    ga.crossover_rate = 0.0;
    ga.mutation = AnyMutation::Gaussian(GaussianMutation {
        rate: 0.0,
        sigma: 0.1,
    });
    let (s, _) = Executor::new(toy(4), ga, 5)
        .termination(Termination {
            max_generations: 3,
            ..Default::default()
        })
        .run()
        .unwrap();
    // Only the initial population was scored: every later child is a copy.
    assert_eq!(s.evaluations, 10);
}

#[test]
fn bounds_reject_bad_input() {
    let e = Bounds::new(vec![1.0], vec![0.0]).unwrap_err();
    assert_eq!(
        e,
        BoundsError::Inverted {
            gene: 0,
            lo: 1.0,
            hi: 0.0
        }
    );
    assert!(e.to_string().contains("lo = 1 > hi = 0"), "{e}");
    assert!(matches!(
        Bounds::new(vec![0.0], vec![f64::NAN]),
        Err(BoundsError::NotFinite { gene: 0, .. })
    ));
    assert!(matches!(
        Bounds::new(vec![0.0], vec![]),
        Err(BoundsError::Lengths { lo: 1, hi: 0 })
    ));
    assert!(Bounds::new(vec![0.0, 1.0], vec![1.0]).is_err());
}
