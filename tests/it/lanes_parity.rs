//! The lane-parallel f32 CPU evaluator against the f64 reference, with the GPU's tolerances
//! (tests/it/parity.rs), and lane by lane against the scalar f32 run of the same source.
//!
//! The random tests use a fixed seed (printed); `GPU_PARITY_SEED=<n>` picks another one and
//! `GPU_PARITY_SEED=fresh` a new one each run.

use crate::parity::*;
use quadtune::evaluator::{Evaluator, Genome, Isa, LanesEvaluator};
use quadtune::instances::Instance;
use quadtune::model::scenario::{Scenario, ALL_SCENARIOS};
use quadtune::sim::physics::ControlUpdate;
use quadtune::sim::RunCosts;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn lanes() -> LanesEvaluator {
    LanesEvaluator::new(0).expect("lanes evaluator")
}

/// 256 random valid individuals over all four scenarios (6 s at dt = 2 ms), both update
/// modes, at the parity tolerances: OPI 1e-3, per axis 2e-2.
#[test]
fn parity_random_population() {
    let seed = seed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pop = population(&mut rng, 256);
    for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
        let mut ph = physics(6.0, 2e-3);
        ph.reading.control_update = update;
        let mut ev = lanes();
        let lc = ev
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("lanes");
        let cc = cpu()
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("reference");
        let tw = f32_twin(&ph, &pop, &ALL_SCENARIOS);
        let c = compare(&lc, &cc, &tw, &ALL_SCENARIOS, (OPI_TOL, AXIS_TOL));
        assert!(
            c.converged >= 256,
            "too few converged runs: {}",
            c.converged
        );
        c.assert_ok(&format!("lanes ({}), {update:?}", ev.name()), seed);
    }
}

/// Every reading option at the tight tolerances (error-difference: the parity ones), as the GPU.
#[test]
fn parity_reading_options() {
    let seed = seed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pop: Vec<Genome> = population(&mut rng, 86)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 4 != 3)
        .map(|(_, g)| g)
        .collect();
    let mut failed = Vec::new();
    for (label, ph) in reading_variants(physics(4.0, 2e-3)) {
        let lc = lanes()
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("lanes");
        let cc = cpu()
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("reference");
        let tw = f32_twin(&ph, &pop, &ALL_SCENARIOS);
        let difference =
            ph.reading.derivative == quadtune::sim::physics::Derivative::ErrorDifference;
        let tol = if difference {
            (OPI_TOL, AXIS_TOL)
        } else {
            (TIGHT_OPI_TOL, TIGHT_AXIS_TOL)
        };
        let c = compare(&lc, &cc, &tw, &ALL_SCENARIOS, tol);
        let cap = if difference { 5 } else { 10 };
        eprintln!("{}", c.report(label));
        if !c.failures.is_empty() || c.ill_conditioned * cap > c.converged + c.diverged {
            failed.push(format!(
                "{label}: {:?}",
                c.failures.iter().take(4).collect::<Vec<_>>()
            ));
        }
    }
    assert!(failed.is_empty(), "seed {seed}:\n{}", failed.join("\n"));
}

/// The paper's gains on all four cases at the paper's horizons (dt = 1 ms), both modes.
#[test]
fn paper_gains_same_costs() {
    for text in [PAPER_NLPID, PAPER_LPID] {
        for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
            let cfg = config(text);
            let mut ph = cfg.physics();
            ph.reading.control_update = update;
            let genome = cfg.gains.genome();
            let lc = lanes()
                .evaluate(&ph, &[genome], &Instance::nominal_set(&ALL_SCENARIOS))
                .unwrap();
            let cc = cpu()
                .evaluate(&ph, &[genome], &Instance::nominal_set(&ALL_SCENARIOS))
                .unwrap();
            for ((l, r), sc) in lc.iter().zip(&cc).zip(ALL_SCENARIOS) {
                let what = format!("{} {update:?} on {}", cfg.gains.kind(), sc.name());
                // The helix's USQR_z as loose as its ITAE_z (2e-2).
                assert_paper_run(&what, sc, l, r, paper_itae_tol);
            }
        }
    }
}

/// Each lane reproduces the scalar f32 run of its genome bit for bit, on every instruction
/// set this CPU has, with partial blocks (padding lanes) and lanes that diverge at different
/// times beside lanes that do not (the masks).
#[test]
fn every_lane_is_the_scalar_f32_run() {
    let seed = seed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // 37 genomes: no block width divides it. The uniform quarter diverges often.
    let pop = population(&mut rng, 37);
    for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
        let mut ph = physics(3.0, 2e-3);
        ph.reading.control_update = update;
        let twin: Vec<RunCosts> = f32_twin(&ph, &pop, &ALL_SCENARIOS);
        let diverged = twin.iter().filter(|c| c.diverged).count();
        assert!(
            diverged > 0 && diverged < twin.len(),
            "seed {seed}: want a mix, {diverged} diverged"
        );
        for isa in Isa::available() {
            let mut ev = LanesEvaluator::with_isa(2, isa).unwrap();
            let lc = ev
                .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
                .unwrap();
            for (i, (l, t)) in lc.iter().zip(&twin).enumerate() {
                assert_eq!(l, t, "seed {seed}, {} {update:?}: pair {i}", isa.name());
            }
        }
    }
}

/// Bad settings are errors naming the field: an instruction set this CPU lacks is refused
/// (when there is one), and so is a run too long for f32 sample times.
#[test]
fn lanes_refuse_what_they_cannot_do() {
    let mut ph = physics(1.0, 1e-3);
    ph.sim.horizon = Some(17_000.0);
    let g = config(PAPER_NLPID).gains.genome();
    let e = lanes()
        .evaluate(&ph, &[g], &Instance::nominal_set(&[Scenario::Step]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("2^24") && e.contains("reference"), "{e}");
    if !Isa::available().contains(&Isa::Avx512) {
        let e = LanesEvaluator::with_isa(1, Isa::Avx512)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("avx512"), "{e}");
    }
}

/// Perturbed scenario instances (tests/it/parity.rs's `random_instances`: vehicle factors, wind,
/// gust, Dryden turbulence, sensor noise, a 4-dt controller period on every other
/// instance) under zoh with rotor limits off and on, and under every-stage (no control
/// period), at the parity tolerances; the oscillation measure agrees with the reference.
#[test]
fn parity_perturbed_instances() {
    let seed = seed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1057);
    let pop: Vec<Genome> = population(&mut ChaCha8Rng::seed_from_u64(seed), 32)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 4 != 3)
        .map(|(_, g)| g)
        .collect();
    let mut ph = physics(4.0, 2e-3);
    ph.oscillation.window = 1.5;
    let zoh = random_instances(&mut rng, 15, ph.sim.dt, Some(4));
    let es = random_instances(&mut rng, 10, ph.sim.dt, None);
    for (label, update, rotors, inst) in [
        ("zoh", ControlUpdate::Zoh, false, &zoh),
        ("zoh, rotor limits", ControlUpdate::Zoh, true, &zoh),
        ("every-stage", ControlUpdate::EveryStage, false, &es),
        (
            "every-stage, rotor limits",
            ControlUpdate::EveryStage,
            true,
            &es,
        ),
    ] {
        ph.reading.control_update = update;
        ph.rotors.enabled = rotors;
        let lc = lanes().evaluate(&ph, &pop, inst).expect("lanes");
        let cc = cpu().evaluate(&ph, &pop, inst).expect("reference");
        let tw = f32_twin_instances(&ph, &pop, inst);
        let c = compare(&lc, &cc, &tw, &scenarios_of(inst), (OPI_TOL, AXIS_TOL));
        assert!(c.converged * 2 >= lc.len(), "{label}: {}", c.report(label));
        c.assert_ok(&format!("lanes, {label}"), seed);
        let (fail, worst) =
            compare_oscillation(&lc, &cc, &ph.oscillation.tolerance, OSC_TOL, OSC_FLOOR);
        eprintln!("{label}: oscillation worst rel. error above the floor {worst:.2e}");
        assert!(
            fail.is_empty(),
            "{label}: oscillation vs reference: {fail:#?}"
        );
    }
}

/// The copy for a batch: narrower only where the wider copy's blocks would leave threads
/// idle or lanes empty; the widest where the work is the same.
#[test]
fn small_batches_run_on_a_narrower_copy() {
    // CMA-ES's default population on 2 threads: two 8-lane blocks, not one 16-lane one.
    assert_eq!(Isa::Avx2x2.for_batch(16, 1, 2), Isa::Avx2);
    assert_eq!(Isa::Avx2x2.for_batch(17, 1, 2), Isa::Avx2x2);
    assert_eq!(Isa::Avx2x2.for_batch(4096, 1, 2), Isa::Avx2x2);
    assert_eq!(Isa::Avx2x2.for_batch(16, 2, 2), Isa::Avx2x2);
    assert_eq!(Isa::Avx2x2.for_batch(4, 1, 2), Isa::Avx2);
    assert_eq!(Isa::Avx512x2.for_batch(4096, 64, 2), Isa::Avx512x2);
    assert_eq!(Isa::Avx512x2.for_batch(16, 1, 2), Isa::Avx512);
    assert_eq!(Isa::Avx512.for_batch(16, 1, 2), Isa::Avx512);
    assert_eq!(Isa::Baseline.for_batch(1, 1, 8), Isa::Baseline);
}
