//! The tuner on the real simulator (CPU backend, short horizons, dt = 2 ms): reproducibility,
//! resume, progress over generations, run files, configuration errors.

use quadtune::config::Config;
use quadtune::evaluator::{Evaluator, ReferenceEvaluator};
use quadtune::model::controller::{Gains, LOOPS};
use quadtune::optim::{Problem, TerminationReason};
use quadtune::tuning;
use quadtune::tuning::problem::{GenomeMap, QuadProblem, State};
use quadtune::tuning::rundir::{files, CheckpointError};
use quadtune::tuning::Outcome;
use std::path::{Path, PathBuf};

const DEFAULT: &str = include_str!("../../configs/default.toml");

fn cfg(sets: &[&str]) -> Config {
    let base = Config::from_toml_str(DEFAULT, "configs/default.toml").unwrap();
    let mut all = vec![
        "sim.dt=0.002".to_string(),
        "sim.horizon=3.0".to_string(),
        "tune.backend=\"cpu\"".to_string(),
        "tune.time_budget_s=600.0".to_string(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    base.with_overrides(&all).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-ga-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn cpu() -> Box<dyn Evaluator + Send> {
    Box::new(ReferenceEvaluator::new(0).unwrap())
}

/// history.csv without the timing columns (evals_per_s, elapsed_s).
fn history_without_timing(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join(files::HISTORY))
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
        .collect()
}

fn read(dir: &std::path::Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap()
}

/// A run of `c` into `dir` on the f64 reference, resumed from `state` when given.
fn run(c: &Config, dir: &Path, state: Option<State>) -> Outcome {
    tuning::run_with(c, dir, state, None, vec![], cpu()).unwrap()
}

/// A fresh run of `c` into `dir`.
fn tune(c: &Config, dir: &Path) -> Outcome {
    run(c, dir, None)
}

/// Resumes the run in `dir` from its own files (config.toml and the checkpoint) up to
/// `generations`; returns the saved configuration, the generation resumed at and the outcome.
fn resume_to(dir: &Path, generations: u64) -> (Config, u64, Outcome) {
    let saved = Config::load(&dir.join(files::CONFIG)).unwrap();
    let mut more = saved.clone();
    more.tune.generations = generations;
    tuning::rundir::check_resume_compatible(&saved, &more).unwrap();
    let state = tuning::rundir::load_checkpoint(dir).unwrap();
    let resumed_at = state.generation;
    (saved, resumed_at, run(&more, dir, Some(state)))
}

/// The two runs wrote the same history (but for its timing), best gains and population.
fn assert_same_run_files(a: &Path, b: &Path) {
    assert_eq!(history_without_timing(a), history_without_timing(b));
    assert_eq!(read(a, files::BEST_GAINS), read(b, files::BEST_GAINS));
    assert_eq!(read(a, files::POPULATION), read(b, files::POPULATION));
}

fn remove_dirs<const N: usize>(dirs: [PathBuf; N]) {
    for d in dirs {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn same_seed_gives_the_same_history_and_gains() {
    let c = cfg(&["tune.population=24", "tune.generations=4"]);
    let (a, b) = (tmp("seed-a"), tmp("seed-b"));
    let ra = tune(&c, &a);
    let rb = tune(&c, &b);
    assert_eq!(ra.reason, TerminationReason::MaxGenerations);
    assert_same_run_files(&a, &b);
    assert_eq!(history_without_timing(&a).len(), 6); // header + generations 0..=4
    assert_eq!(ra.best_gains, rb.best_gains);
    // Another seed: another run.
    let c2 = cfg(&["tune.population=24", "tune.generations=4", "tune.seed=2"]);
    let d = tmp("seed-d");
    tune(&c2, &d);
    assert_ne!(read(&a, files::POPULATION), read(&d, files::POPULATION));
    remove_dirs([a, b, d]);
}

/// The GA's best OPIs per generation are pinned: those of `quadtune-gpu --backend cpu --seed 1
/// --time-budget 0 --generations 4 --population 24 --horizon 3 --dt 0.002` at commit 91b226a.
#[test]
fn ga_history_is_pinned_to_commit_91b226a() {
    // The code pinned had eq. 19 alone as its objective and a random initial population.
    let c = cfg(&[
        "tune.population=24",
        "tune.generations=4",
        "tune.objective=paper",
        "tune.include_config_gains=false",
    ]);
    let d = tmp("pinned");
    let r = tune(&c, &d);
    let best: Vec<f64> = r.state.history.iter().map(|h| h.best).collect();
    assert_eq!(
        best,
        [
            1.6328031523573034,
            1.5542306759374807,
            1.159982090345963,
            0.9390323683174875,
            0.9390323683174875
        ]
    );
    let mean: Vec<f64> = r.state.history.iter().map(|h| h.mean).collect();
    assert_eq!(mean[0], 4.872399207335818);
    assert_eq!(mean[4], 1.3190272965274608);
    // history.csv's evaluations column is the running total of the per-generation counts.
    let mut total = 0;
    for h in &r.state.history {
        total += h.evaluations;
        assert_eq!(h.total_evaluations, total);
    }
    assert_eq!(r.state.evaluations, total);
    let last = read(&d, files::HISTORY).lines().last().unwrap().to_string();
    assert!(last.ends_with(&format!(",{total}")), "{last}");
    remove_dirs([d]);
}

#[test]
fn resume_equals_uninterrupted() {
    let full = cfg(&[
        "tune.population=24",
        "tune.generations=7",
        "tune.checkpoint_every=2",
    ]);
    let a = tmp("resume-a");
    tune(&full, &a);

    // The same run stopped at generation 3, then resumed (from the files) to 7.
    let part = cfg(&[
        "tune.population=24",
        "tune.generations=3",
        "tune.checkpoint_every=2",
    ]);
    let b = tmp("resume-b");
    let r = tune(&part, &b);
    assert_eq!(r.state.generation, 3);
    let (saved, resumed_at, r) = resume_to(&b, 7);
    assert_eq!(saved, part);
    assert_eq!(resumed_at, 3);
    assert_eq!(r.state.generation, 7);
    assert_same_run_files(&a, &b);

    // Only the stop criteria and the evaluator may change on resume.
    let mut other = saved.clone();
    other.tune.mutation_rate = 0.5;
    let e = tuning::rundir::check_resume_compatible(&saved, &other).unwrap_err();
    assert!(e.to_string().contains("tune.mutation_rate"), "{e}");
    remove_dirs([a, b]);
}

#[test]
fn small_tuning_beats_its_initial_best() {
    let c = cfg(&[
        "tune.population=64",
        "tune.generations=15",
        "sim.horizon=5.0",
    ]);
    let d = tmp("small");
    let r = tune(&c, &d);
    let h = &r.state.history;
    assert_eq!(h.len(), 16);
    let (first, last) = (h[0].best, h[15].best);
    eprintln!("initial best {first}, final best {last}");
    assert!(
        last < 0.7 * first,
        "best OPI went from {first} to {last} only"
    );
    assert!(!r.state.best_fitness.diverged);
    for w in h.windows(2) {
        assert!(w[1].best <= w[0].best);
    }
    for row in h {
        assert!(row.best.is_finite() && row.mean.is_finite() && row.std.is_finite());
    }
    // The best gains load back (as simulate --gains does) and score what the tuner said.
    let text = read(&d, files::BEST_GAINS);
    let gains: Gains = toml::from_str(&text).unwrap();
    gains.validate().unwrap();
    let costs = quadtune::sim::run::<f64>(
        &c.physics(),
        &gains.genome(),
        quadtune::model::scenario::Scenario::Step,
    );
    // The default (flyable) objective: eq. 19's OPI plus the oscillation penalty.
    let ph = c.physics();
    let penalty = c.tune.oscillation_weight * ph.oscillation.excess(&costs.oscillation);
    assert_eq!(costs.opi + penalty, r.state.best_fitness.value);
    // Every run file is there.
    for f in [
        files::CONFIG,
        files::HISTORY,
        files::POPULATION,
        files::CHECKPOINT,
        files::GENES,
        files::SUMMARY,
    ] {
        assert!(d.join(f).exists(), "{f} missing");
    }
    let pop = read(&d, files::POPULATION);
    assert_eq!(pop.lines().count(), 65);
    assert!(pop.starts_with("rank,opi,diverged,x.k11,x.k12"));
    remove_dirs([d]);
}

#[test]
fn held_loops_keep_the_config_gains_and_lpid_targets_write_lpid() {
    // Tune only x and y of an LPID controller; the rest is held at the paper's LPID gains.
    let mut c = cfg(&[
        "tune.controller=\"lpid\"",
        "tune.loops=[\"x\", \"y\"]",
        "tune.population=16",
        "tune.generations=2",
    ]);
    c.gains = quadtune::model::paper::lpid_gains();
    let map = GenomeMap::new(&c);
    assert_eq!(map.len(), 6);
    assert_eq!(
        map.names(),
        ["x.kp", "x.ki", "x.kd", "y.kp", "y.ki", "y.kd"]
    );
    let genes = vec![0.5, 0.01, 1.0, 0.6, 0.02, 1.1];
    let g = map.genome(&genes);
    let held = c.gains.genome();
    assert_eq!(&g[24..], &held[24..]);
    assert_eq!(
        &g[..12],
        &[0.5, 0.0, 1.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    );
    match map.gains(&genes) {
        Gains::Lpid(p) => {
            assert_eq!((p.x.kp, p.x.ki, p.x.kd), (0.5, 0.01, 1.0));
            assert_eq!(
                p.z,
                match quadtune::model::paper::lpid_gains() {
                    Gains::Lpid(q) => q.z,
                    _ => unreachable!(),
                }
            );
        }
        other => panic!("expected LPID gains, got {other:?}"),
    }
    assert_eq!(map.genes_of(&map.gains(&genes)), genes);
    let d = tmp("lpid");
    let r = tune(&c, &d);
    let back: Gains = toml::from_str(&read(&d, files::BEST_GAINS)).unwrap();
    assert_eq!(back, r.best_gains);
    assert!(matches!(back, Gains::Lpid(_)));
    remove_dirs([d]);

    // NLPID with held NLPID loops: 12 genes per tuned loop, held loops untouched.
    let c = cfg(&["tune.loops=[\"z\"]"]);
    let map = GenomeMap::new(&c);
    assert_eq!(map.len(), 12);
    assert!(map.names().iter().all(|n| n.starts_with("z.")));
    let g = map.genome(&[1.0; 12]);
    let held = c.gains.genome();
    assert_eq!(&g[..24], &held[..24]);
    assert_eq!(&g[36..], &held[36..]);
    assert_eq!(&g[24..36], &[1.0; 12]);
}

#[test]
fn default_bounds_bracket_the_papers_gains() {
    for (kind, gains) in [
        ("nlpid", quadtune::model::paper::nlpid_gains()),
        ("lpid", quadtune::model::paper::lpid_gains()),
    ] {
        let c = cfg(&[&format!("tune.controller=\"{kind}\"")]);
        let map = GenomeMap::new(&c);
        assert_eq!(map.len(), if kind == "nlpid" { 72 } else { 18 });
        let b = map.bounds();
        let genes = map.genes_of(&gains);
        for (i, s) in map.specs().iter().enumerate() {
            assert!(
                genes[i] >= b.lo(i) && genes[i] <= b.hi(i),
                "{kind} {}: paper value {} outside [{}, {}]",
                s.name,
                genes[i],
                b.lo(i),
                b.hi(i)
            );
            assert!(b.lo(i) >= 0.0);
            if s.name.contains("alpha") {
                assert_eq!((b.lo(i), b.hi(i)), (0.5, 1.5));
            }
            if s.name.contains("mu") {
                assert!(b.lo(i) > 0.0);
            }
        }
    }
    // Overrides: all loops, then one loop.
    let c = cfg(&[
        "tune.bounds.k11=[0.0, 3.0]",
        "tune.bounds.z.k11=[1.0, 50.0]",
    ]);
    let map = GenomeMap::new(&c);
    let b = map.bounds();
    let i = |n: &str| map.names().iter().position(|x| x == n).unwrap();
    assert_eq!((b.lo(i("x.k11")), b.hi(i("x.k11"))), (0.0, 3.0));
    assert_eq!((b.lo(i("z.k11")), b.hi(i("z.k11"))), (1.0, 50.0));
}

#[test]
fn bad_input_names_the_field() {
    let base = Config::from_toml_str(DEFAULT, "default").unwrap();
    let err = |set: &str| -> String {
        match base.with_overrides(&[set.to_string()]) {
            Ok(_) => panic!("{set} was accepted"),
            Err(e) => {
                // The message is said once: an error chain (the CLI prints `{:#}`) adds
                // nothing to it.
                let shown = e.to_string();
                assert_eq!(format!("{:#}", anyhow::Error::new(e)), shown, "{set}");
                shown
            }
        }
    };
    for (set, want) in [
        ("tune.population=0", "tune.population = 0"),
        ("tune.population=1", "tune.population = 1"),
        (
            "tune.bounds.k11=[2.0, 1.0]",
            "tune.bounds.k11 = [2, 1]: lo > hi",
        ),
        ("tune.bounds.z.k31=[5.0, 1.0]", "tune.bounds.z.k31"),
        ("tune.bounds.kq=[0.0, 1.0]", "unknown gene 'kq'"),
        ("tune.bounds.kp=[0.0, 1.0]", "unknown gene 'kp'"),
        ("tune.bounds.w.k11=[0.0, 1.0]", "unknown loop 'w'"),
        ("tune.bounds.k11=[-1.0, 1.0]", "tune.bounds.k11"),
        ("tune.bounds.alpha1=[0.0, 1.0]", "alpha1 must be positive"),
        ("tune.loops=[\"x\", \"w\"]", "unknown loop 'w'"),
        ("tune.loops=[]", "tune.loops is empty"),
        ("tune.loops=[\"x\", \"x\"]", "listed twice"),
        ("tune.scenarios=[]", "tune.scenarios is empty"),
        ("tune.mutation_rate=-0.1", "tune.mutation_rate = -0.1"),
        ("tune.crossover_rate=-1.0", "tune.crossover_rate = -1"),
        ("tune.crossover_rate=1.5", "tune.crossover_rate = 1.5"),
        ("tune.mutation_sigma=0.0", "tune.mutation_sigma"),
        ("tune.sbx_eta=-1.0", "tune.sbx_eta"),
        ("tune.elitism=256", "tune.elitism = 256"),
        ("tune.tournament_size=0", "tune.tournament_size = 0"),
        ("tune.time_budget_s=-5.0", "tune.time_budget_s = -5"),
        ("tune.stall_tolerance=-0.5", "tune.stall_tolerance"),
        ("tune.popsize=10", "popsize"),
        ("tune.cmaes_gains_sigma0=0.0", "tune.cmaes_gains_sigma0 = 0"),
        ("tune.cmaes_gains_sigma0=1.5", "(0, 1]"),
        ("tune.cmaes_covariance=\"diagonal\"", "cmaes_covariance"),
        ("tune.cmaes_step_size=\"per-gene\"", "cmaes_step_size"),
    ] {
        let e = err(set);
        assert!(
            e.contains(want),
            "{set}: error '{e}' does not contain '{want}'"
        );
    }
    // LPID genes are only valid for an LPID target.
    let lp = base
        .with_overrides(&[
            "tune.controller=\"lpid\"".into(),
            "tune.bounds.kp=[0.0, 1.0]".into(),
        ])
        .unwrap();
    assert_eq!(lp.tune.genes().len(), 18);
}

#[test]
fn hurwitz_failures_get_the_penalty_without_simulating() {
    let c = cfg(&["tune.require_hurwitz=true", "tune.loops=[\"x\"]"]);
    let mut p = QuadProblem::new(&c, cpu());
    // k21 = 0 (no derivative) fails Delta1; the paper's x loop passes.
    let paper = p.map().genes_of(&c.gains);
    let mut bad = paper.clone();
    bad[2] = 0.0;
    bad[3] = 0.0;
    let f = p.evaluate(&[paper.clone(), bad]).unwrap();
    assert!(!f[0].diverged, "{f:?}");
    assert!(f[1].diverged);
    assert_eq!(f[1].value, 2.0 * c.divergence.penalty);
    let rep = quadtune::analysis::hurwitz::check(&p.map().gains(&paper), &c.vehicle);
    assert!(rep.loops[0].passes);
    assert_eq!(LOOPS[0], "x");
}

#[test]
fn cmaes_resume_equals_uninterrupted() {
    let sets = |g: &'static str| {
        vec![
            "tune.optimizer=\"cmaes\"",
            g,
            "tune.checkpoint_every=2",
            "sim.horizon=1.0",
        ]
    };
    let full = cfg(&sets("tune.generations=9"));
    let a = tmp("cm-resume-a");
    let ra = tune(&full, &a);
    assert_eq!(ra.state.population().len(), 16); // 4 + floor(3 ln 72)
    let part = cfg(&sets("tune.generations=4"));
    let b = tmp("cm-resume-b");
    tune(&part, &b);
    let (_, resumed_at, rb) = resume_to(&b, 9);
    assert_eq!(resumed_at, 4);
    assert_same_run_files(&a, &b);
    assert_eq!(ra.state.opt, rb.state.opt);
    // A GA checkpoint does not resume as CMA-ES.
    let g = cfg(&["tune.population=8", "tune.generations=1", "sim.horizon=1.0"]);
    let c = tmp("cm-resume-c");
    tune(&g, &c);
    let ga_state = tuning::rundir::load_checkpoint(&c).unwrap();
    let e = tuning::run_with(&full, &c, Some(ga_state), None, vec![], cpu()).unwrap_err();
    assert!(e.to_string().contains("tune.optimizer"), "{e}");
    remove_dirs([a, b, c]);
}

#[test]
fn max_evaluations_stops_before_a_batch_that_could_pass_it() {
    // GA, population 24, elitism 2: 24 first, then at most 22 a generation.
    let c = cfg(&[
        "tune.population=24",
        "tune.generations=100",
        "tune.max_evaluations=70",
        "sim.horizon=1.0",
    ]);
    let d = tmp("maxev-ga");
    let r = tune(&c, &d);
    assert_eq!(r.reason, TerminationReason::MaxEvaluations);
    assert_eq!(r.state.generation, 2);
    assert!(r.state.evaluations <= 70 && r.state.evaluations + 22 > 70);
    // CMA-ES, population 16: six batches, the first also scoring the config's gains
    // (include_config_gains): 17 + 5 x 16 = 97; the seventh would pass 100.
    let c = cfg(&[
        "tune.optimizer=\"cmaes\"",
        "tune.generations=100",
        "tune.max_evaluations=100",
        "sim.horizon=1.0",
    ]);
    let e = tmp("maxev-cm");
    let r = tune(&c, &e);
    assert_eq!(r.reason, TerminationReason::MaxEvaluations);
    assert_eq!(r.state.evaluations, 97);
    let summary: serde_json::Value = serde_json::from_str(&read(&e, files::SUMMARY)).unwrap();
    assert_eq!(summary["termination"], "max-evaluations");
    assert_eq!(summary["optimizer"], "cmaes");
    assert_eq!(summary["optimizer_state"]["population"], 16);
    let hist = read(&e, files::HISTORY);
    assert!(hist.lines().last().unwrap().ends_with(",97"), "{hist}");
    remove_dirs([d, e]);
}

#[test]
fn checkpoint_is_binary_and_population_file_waits_for_the_end() {
    let c = cfg(&[
        "tune.population=16",
        "tune.generations=3",
        "tune.checkpoint_every=1",
        "sim.horizon=1.0",
    ]);
    let d = tmp("binary");
    // While the run goes, population.csv is not written (population_file_every = 0).
    struct NoPopFile(PathBuf, usize);
    impl quadtune::optim::Observer<quadtune::optim::AnyState> for NoPopFile {
        fn observe(
            &mut self,
            _: &tuning::problem::State,
            e: quadtune::optim::Event,
        ) -> anyhow::Result<()> {
            if e == quadtune::optim::Event::Generation {
                assert!(!self.0.join(files::POPULATION).exists());
                assert!(self.0.join(files::CHECKPOINT).exists());
                self.1 += 1;
            }
            Ok(())
        }
    }
    let mut spy = NoPopFile(d.clone(), 0);
    let r = tuning::run_with(&c, &d, None, None, vec![Box::new(&mut spy)], cpu()).unwrap();
    assert_eq!(spy.1, 4);
    assert!(d.join(files::POPULATION).exists());
    let bytes = std::fs::read(d.join(files::CHECKPOINT)).unwrap();
    assert!(bytes.starts_with(tuning::rundir::CHECKPOINT_MAGIC));
    // Compact: about 8 bytes a gene (72 genes x 16 individuals) plus the history.
    assert!(bytes.len() < 16 * 72 * 8 + 4000, "{} bytes", bytes.len());
    let back = tuning::rundir::state_from_checkpoint_bytes(&bytes).unwrap();
    assert_eq!(back.opt, r.state.opt);
    assert_eq!(back.history, r.state.history);
    let e = tuning::rundir::state_from_checkpoint_bytes(b"population = []").unwrap_err();
    assert!(matches!(e, CheckpointError::BadMagic), "{e}");
    assert!(e.to_string().contains("magic"), "{e}");
    let e = tuning::rundir::state_from_checkpoint_bytes(&bytes[..bytes.len() / 2]).unwrap_err();
    assert!(matches!(e, CheckpointError::Corrupt(_)), "{e}");
    assert!(e.to_string().contains("corrupt"), "{e}");
    // Asked for, it comes every N generations.
    let c = cfg(&[
        "tune.population=16",
        "tune.generations=1",
        "tune.population_file_every=1",
        "sim.horizon=1.0",
    ]);
    let d2 = tmp("binary-pop");
    struct PopFile(PathBuf);
    impl quadtune::optim::Observer<quadtune::optim::AnyState> for PopFile {
        fn observe(
            &mut self,
            _: &tuning::problem::State,
            e: quadtune::optim::Event,
        ) -> anyhow::Result<()> {
            if e == quadtune::optim::Event::Generation {
                assert!(self.0.join(files::POPULATION).exists());
            }
            Ok(())
        }
    }
    tuning::run_with(
        &c,
        &d2,
        None,
        None,
        vec![Box::new(PopFile(d2.clone()))],
        cpu(),
    )
    .unwrap();
    let summary: serde_json::Value = serde_json::from_str(&read(&d, files::SUMMARY)).unwrap();
    let (h, e) = (
        summary["host_s"].as_f64().unwrap(),
        summary["evaluation_s"].as_f64().unwrap(),
    );
    assert!(h > 0.0 && e > 0.0 && h + e <= summary["elapsed_s"].as_f64().unwrap() + 1e-9);
    remove_dirs([d, d2]);
}

#[test]
fn a_population_that_cannot_fit_is_refused_with_the_estimate() {
    let c = cfg(&["tune.population=100000000"]);
    let e = tuning::check_memory(&c, Some(8_000_000_000))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tune.population = 100000000 does not fit"),
        "{e}"
    );
    let per = tuning::bytes_per_individual(72, 1);
    assert!((2_000..8_000).contains(&per), "{per}");
    assert!(e.contains(&format!("{per} bytes per individual")), "{e}");
    assert!(e.contains(&format!("about {}", 8_000_000_000 / per)), "{e}");
    tuning::check_memory(&cfg(&["tune.population=4096"]), Some(8_000_000_000)).unwrap();
    let c = cfg(&[
        "tune.optimizer=\"cmaes\"",
        "tune.cmaes_population=100000000",
    ]);
    let e = tuning::check_memory(&c, Some(8_000_000_000))
        .unwrap_err()
        .to_string();
    assert!(e.contains("tune.cmaes_population"), "{e}");
}

#[test]
fn host_time_per_generation_is_measured() {
    let c = cfg(&[]);
    for opt in ["ga", "cmaes"] {
        let c = c
            .clone()
            .with_overrides(&[format!("tune.optimizer=\"{opt}\"")])
            .unwrap();
        let t = tuning::host_time_per_generation(&c, 256, 3).unwrap();
        eprintln!("{opt}: host time per generation at 256: {t:?}");
        assert!(t > std::time::Duration::ZERO && t < std::time::Duration::from_secs(5));
    }
}

/// By default the config's gains (the paper's NLPID) are one of the initial individuals, so
/// that a default tuning never ends worse than them; turned off, generation 0 is random and
/// scores worse than they do.
#[test]
fn the_default_search_starts_from_the_config_gains() {
    let base = cfg(&[
        "tune.population=8",
        "tune.generations=1",
        "tune.objective=paper",
    ]);
    assert!(base.tune.include_config_gains);
    let paper = quadtune::sim::run::<f64>(
        &base.physics(),
        &base.gains.genome(),
        quadtune::model::scenario::Scenario::Step,
    )
    .opi;
    let d = tmp("seeded");
    let r = tune(&base, &d);
    // The paper's gains lie inside the built-in bounds: the seed is them, unclamped.
    assert_eq!(r.state.history[0].best, paper);
    assert!(r.state.best_fitness.value <= paper);
    let mut blank = base.clone();
    blank.tune.include_config_gains = false;
    let e = tmp("blank");
    let r = tune(&blank, &e);
    assert!(
        r.state.history[0].best > paper,
        "{} vs {paper}",
        r.state.history[0].best
    );
    remove_dirs([d, e]);
}

#[test]
fn the_cmaes_of_a_config_has_one_block_per_loop_and_starts_at_its_gains() {
    let c = cfg(&["tune.optimizer=\"cmaes\""]);
    let map = GenomeMap::new(&c);
    let cm = tuning::problem::cmaes(&c, &map);
    // One shared step size by default; "per-block" gives one per block.
    assert!(!cm.per_block_sigma);
    let per_block = cfg(&[
        "tune.optimizer=\"cmaes\"",
        "tune.cmaes_step_size=\"per-block\"",
    ]);
    assert!(tuning::problem::cmaes(&per_block, &GenomeMap::new(&per_block)).per_block_sigma);
    // The early restart's threshold reaches the optimiser (0.07 by default, 0 turns it off).
    assert_eq!(cm.stall_restart, 0.07);
    let off = cfg(&["tune.optimizer=\"cmaes\"", "tune.cmaes_stall_restart=0"]);
    assert_eq!(
        tuning::problem::cmaes(&off, &GenomeMap::new(&off)).stall_restart,
        0.0
    );
    // One block id per gene, the loop's: 6 blocks of 12.
    assert_eq!(cm.blocks.len(), 72);
    for l in 0..6 {
        assert_eq!(
            cm.blocks.iter().filter(|&&b| b == l).count(),
            12,
            "loop {l}"
        );
    }
    for (i, name) in map.names().iter().enumerate() {
        let lp = LOOPS[cm.blocks[i]];
        assert!(name.starts_with(&format!("{lp}.")), "{name} in block {lp}");
    }
    // include_config_gains (on in configs/default.toml): the first mean is [gains] in the
    // unit box, with the configured step.
    let start = cm.start.expect("a known start");
    assert_eq!(start.sigma, c.tune.cmaes_gains_sigma0);
    let b = map.bounds();
    for (i, (&u, &g)) in start.mean.iter().zip(&map.genes_of(&c.gains)).enumerate() {
        let want = ((g - b.lo(i)) / b.width(i)).clamp(0.0, 1.0);
        assert!((u - want).abs() < 1e-12, "gene {i}: {u} vs {want}");
    }
    // "full" and a blank start.
    let full = cfg(&[
        "tune.optimizer=\"cmaes\"",
        "tune.cmaes_covariance=\"full\"",
        "tune.include_config_gains=false",
    ]);
    let cm = tuning::problem::cmaes(&full, &GenomeMap::new(&full));
    assert!(cm.blocks.is_empty() && cm.start.is_none());
}
