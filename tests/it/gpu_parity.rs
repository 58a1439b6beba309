//! GPU (f32, WGSL) against the CPU reference (f64) on random valid populations, the paper's
//! gains and adversarial genomes, on whatever adapter exists (lavapipe in CI).
//!
//! Without an adapter these tests skip with a printed reason; with `CI` set they fail.
//! The random tests use a fixed seed (printed); `GPU_PARITY_SEED=<n>` picks another one and
//! `GPU_PARITY_SEED=fresh` a new one each run.

// Axis loops index several parallel [f64; 6] arrays at once.
#![allow(clippy::needless_range_loop)]

use crate::parity::*;
use crate::support::test_context;
use quadtune::evaluator::{EvalError, Evaluator, Genome, GpuEvaluator, GpuOptions, GpuTestHooks};
use quadtune::gpu::error::WithSources;
use quadtune::gpu::GpuError;
use quadtune::instances::Instance;
use quadtune::model::controller::GENOME_LEN;
use quadtune::model::scenario::{Scenario, ALL_SCENARIOS};
use quadtune::sim::cost::AXES;
use quadtune::sim::physics::{ControlUpdate, Derivative};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn gpu(test: &str, options: GpuOptions) -> Option<GpuEvaluator> {
    let ctx = test_context(test)?;
    Some(GpuEvaluator::new(ctx, options).expect("GPU evaluator"))
}

/// 256 random valid individuals over all four scenarios, horizon 6 s at dt = 2 ms (3001
/// samples) split over 4 dispatches of 800 samples.
#[test]
fn parity_random_population() {
    let options = GpuOptions {
        samples_per_dispatch: 800,
        ..Default::default()
    };
    let Some(mut g) = gpu("parity_random_population", options) else {
        return;
    };
    let seed = seed();
    eprintln!("parity_random_population: seed {seed} on {}", g.name());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pop = population(&mut rng, 256);
    let ph = physics(6.0, 2e-3);
    let t0 = std::time::Instant::now();
    let gc = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect("gpu evaluate");
    let tg = t0.elapsed();
    let t0 = std::time::Instant::now();
    let cc = cpu()
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect("cpu evaluate");
    eprintln!("gpu {tg:?}, cpu {:?}, stats {:?}", t0.elapsed(), g.stats());
    assert!(g.stats().dispatches_per_chunk >= 3, "{:?}", g.stats());
    let tw = f32_twin(&ph, &pop, &ALL_SCENARIOS);
    let c = compare(&gc, &cc, &tw, &ALL_SCENARIOS, (OPI_TOL, AXIS_TOL));
    assert!(
        c.converged >= 256,
        "too few converged runs to compare: {}",
        c.converged
    );
    c.assert_ok("random population", seed);
}

/// Every reading option of `Reading`, one at a time against the paper's reading, on a
/// smaller random population (64 perturbed paper NLPID / LPID individuals x 4 scenarios,
/// 4 s at dt = 2 ms, 3 dispatches), at the tight tolerances (error-difference: the parity ones).
#[test]
fn parity_reading_options() {
    let options = GpuOptions {
        samples_per_dispatch: 700,
        ..Default::default()
    };
    let Some(mut g) = gpu("parity_reading_options", options) else {
        return;
    };
    let seed = seed();
    eprintln!("parity_reading_options: seed {seed}");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // The perturbed paper gains only (the uniform quarter is covered by the test above):
    // under error-difference, uniform genomes with alpha_2 < 1 amplify rounding noise
    // through |de/dt|^alpha_2 and are chaotic in any precision.
    let pop: Vec<Genome> = population(&mut rng, 86)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 4 != 3)
        .map(|(_, g)| g)
        .collect();
    let base = physics(4.0, 2e-3);
    let variants = reading_variants(base);
    let mut failed = Vec::new();
    for (label, ph) in &variants {
        let gc = g
            .evaluate(ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("gpu evaluate");
        let cc = cpu()
            .evaluate(ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("cpu evaluate");
        let tw = f32_twin(ph, &pop, &ALL_SCENARIOS);
        // The parity tolerances for error-difference (it differentiates f32 rounding noise);
        // tighter ones, from measurement, everywhere else.
        let tol = if ph.reading.derivative == Derivative::ErrorDifference {
            (OPI_TOL, AXIS_TOL)
        } else {
            (TIGHT_OPI_TOL, TIGHT_AXIS_TOL)
        };
        let c = compare(&gc, &cc, &tw, &ALL_SCENARIOS, tol);
        // Ill-conditioned runs allowed: 10 %, 20 % under error-difference (measured: up to 8 %).
        let cap = if ph.reading.derivative == Derivative::ErrorDifference {
            5
        } else {
            10
        };
        eprintln!("{}", c.report(label));
        if !c.failures.is_empty() || c.ill_conditioned * cap > c.converged + c.diverged {
            failed.push(format!(
                "{label}: {} mismatches, {} ill-conditioned: {}",
                c.failures.len(),
                c.ill_conditioned,
                c.failures
                    .iter()
                    .take(4)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("; ")
            ));
        }
    }
    assert!(
        failed.is_empty(),
        "seed {seed} (replay with GPU_PARITY_SEED={seed}):\n{}",
        failed.join("\n")
    );
}

/// The paper's gains (Tables 4, 5) under the paper's configuration and full step horizon
/// (50 s at dt = 1 ms: 50,001 samples, 4 dispatches) give the same OPI on both backends.
#[test]
fn paper_gains_same_opi() {
    let Some(mut g) = gpu("paper_gains_same_opi", GpuOptions::default()) else {
        return;
    };
    // All four cases at the paper's horizons (50, 50, 100, 100 s at dt = 1 ms): the circle's
    // start at 5 s, the helix's climb and the square's corners at 10-70 s all run on the GPU.
    let scen = ALL_SCENARIOS;
    for (name, text) in [("NLPID", PAPER_NLPID), ("LPID", PAPER_LPID)] {
        let cfg = config(text);
        let ph = cfg.physics();
        let genome = cfg.gains.genome();
        let gpu_costs = g
            .evaluate(&ph, &[genome], &Instance::nominal_set(&scen))
            .expect("gpu");
        let cpu_costs = cpu()
            .evaluate(&ph, &[genome], &Instance::nominal_set(&scen))
            .expect("cpu");
        assert!(g.stats().dispatches_per_chunk >= 4);
        for ((gc, cc), sc) in gpu_costs.iter().zip(&cpu_costs).zip(scen) {
            let what = format!("paper {name} on {}", sc.name());
            eprintln!(
                "{what}: OPI gpu {:.6} cpu {:.6} (rel {:.2e})",
                gc.opi,
                cc.opi,
                rel(gc.opi, cc.opi),
            );
            for a in 0..6 {
                eprintln!(
                    "  {:<5} ITAE rel {:.2e}  USQR rel {:.2e}",
                    AXES[a],
                    rel(gc.itae[a], cc.itae[a]),
                    rel(gc.usqr[a], cc.usqr[a])
                );
            }
            assert_paper_run(&what, sc, gc, cc, |_, _| PAPER_AXIS_TOL);
        }
    }
}

/// Genomes that break naive numerics: huge gains, alpha at its bounds and far outside them,
/// beta = 0 terms (zero gains, zero initial errors), huge mu. Every result is finite or
/// flagged, the GPU flags agree with the CPU, and nothing panics.
#[test]
fn adversarial_genomes_finite_or_flagged() {
    let Some(mut g) = gpu(
        "adversarial_genomes_finite_or_flagged",
        GpuOptions::default(),
    ) else {
        return;
    };
    let paper = config(PAPER_NLPID).gains.genome();
    let mut pop: Vec<Genome> = Vec::new();
    let set = |base: &Genome, f: &dyn Fn(usize, f64) -> f64| {
        let mut g = *base;
        for (i, v) in g.iter_mut().enumerate() {
            *v = f(i, *v);
        }
        g
    };
    pop.push([0.0; GENOME_LEN]); // every term beta * 0
    pop.push(set(&paper, &|i, v| if i % 12 < 6 { v * 1e6 } else { v })); // huge gains
    pop.push(set(&paper, &|i, v| if i % 12 < 6 { 1e30 } else { v })); // f32 overflow
    pop.push(set(&paper, &|i, v| if i % 12 < 6 { 3e38 } else { v })); // f32 max
    pop.push(set(&paper, &|i, v| if i % 12 >= 9 { 0.5 } else { v })); // alpha at lower bound
    pop.push(set(&paper, &|i, v| if i % 12 >= 9 { 1.5 } else { v })); // alpha at upper bound
    pop.push(set(&paper, &|i, v| if i % 12 >= 9 { 1e-3 } else { v })); // alpha ~ 0
    pop.push(set(&paper, &|i, v| if i % 12 >= 9 { 20.0 } else { v })); // alpha huge
    pop.push(set(&paper, &|i, v| {
        if (6..9).contains(&(i % 12)) {
            1e30
        } else {
            v
        }
    })); // exp arg
    pop.push(set(&paper, &|i, v| {
        if (6..9).contains(&(i % 12)) {
            0.0
        } else {
            v
        }
    })); // mu = 0
    pop.push(set(&paper, &|i, v| {
        if i % 12 < 6 && i / 12 == 2 {
            0.0
        } else {
            v
        }
    })); // no thrust
    pop.push(set(&paper, &|i, v| {
        if i / 12 >= 3 && i % 12 < 6 {
            v * 1e4
        } else {
            v
        }
    }));
    let mut ph = physics(3.0, 2e-3);
    for (label, update) in [
        ("zoh", ControlUpdate::Zoh),
        ("every-stage", ControlUpdate::EveryStage),
    ] {
        ph.reading.control_update = update;
        let gc = g
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("gpu evaluate");
        let cc = cpu()
            .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
            .expect("cpu evaluate");
        let mut flagged = 0;
        for (i, (r, c)) in gc.iter().zip(&cc).enumerate() {
            let what = format!(
                "{label}: adversarial genome {} on {}",
                i / 4,
                ALL_SCENARIOS[i % 4].name()
            );
            assert!(r.opi.is_finite(), "{what}: OPI {}", r.opi);
            if r.diverged {
                flagged += 1;
                assert!(
                    r.opi >= ph.divergence.penalty,
                    "{what}: diverged but OPI {}",
                    r.opi
                );
            } else {
                assert!(
                    r.itae
                        .iter()
                        .chain(&r.usqr)
                        .all(|v| v.is_finite() && *v >= 0.0),
                    "{what}: not flagged yet non-finite or negative: {r:?}"
                );
            }
            // f32 overflows where f64 does not (gains near f32::MAX): the GPU may flag more.
            let f32_overflow = i / 4 == 2 || i / 4 == 3;
            if !f32_overflow {
                assert_eq!(r.diverged, c.diverged, "{what}: gpu {r:?} cpu {c:?}");
            }
        }
        eprintln!(
            "{label}: {flagged} of {} adversarial runs flagged",
            gc.len()
        );
    }
}

/// The output buffer is poisoned before each run and every element must be overwritten:
/// with the dispatches suppressed the evaluation is an error, never stale numbers; with one
/// dispatch short it is an error too; then a full run on the same buffers is fine.
#[test]
fn output_poisoned_and_checked() {
    let Some(mut g) = gpu("output_poisoned_and_checked", GpuOptions::default()) else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    let pop = population(&mut rng, 8);
    let ph = physics(2.0, 2e-3);
    let good = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect("first run");
    let opts = g.options();
    g.set_test_hooks(GpuTestHooks {
        debug_max_dispatches: Some(0),
        ..Default::default()
    });
    let e = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect_err("poisoned outputs must be an error");
    assert!(
        matches!(e, EvalError::Gpu(GpuError::Unwritten { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("poisoned"), "{e}");
    g.set_test_hooks(GpuTestHooks {
        debug_max_dispatches: Some(2),
        ..Default::default()
    });
    g.set_options(GpuOptions {
        samples_per_dispatch: 300,
        ..opts
    })
    .unwrap();
    let e = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect_err("a missing dispatch must be an error");
    assert!(
        matches!(
            e,
            EvalError::Gpu(GpuError::MissingDispatches {
                ran: 2,
                expected,
                ..
            }) if expected > 2
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("dispatches ran"), "{e}");
    g.set_test_hooks(GpuTestHooks::default());
    g.set_options(opts).unwrap();
    let again = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .expect("full run after the errors");
    assert_eq!(
        good, again,
        "same inputs, same buffers: bit-identical results"
    );
    assert_eq!(
        g.buffer_builds(),
        1,
        "buffers are built once per population size"
    );
}

/// The dispatch split is what keeps long runs right on lavapipe: 70 s at dt = 1 ms is 70,001
/// samples. Split (default), the step counter equals the steps requested and the costs match
/// the CPU; unsplit (one dispatch, forced past the safety check), lavapipe cuts the loop at
/// 65,535 iterations and the evaluator reports the step mismatch. Samples per dispatch past
/// the safe maximum are rejected.
#[test]
fn dispatch_split_is_required() {
    let Some(mut g) = gpu("dispatch_split_is_required", GpuOptions::default()) else {
        return;
    };
    let cfg = config(PAPER_NLPID);
    let mut ph = cfg.physics();
    ph.sim.horizon = Some(70.0);
    let genome = cfg.gains.genome();
    let scen = [Scenario::Step];
    let split = g
        .evaluate(&ph, &[genome], &Instance::nominal_set(&scen))
        .expect("split run")[0];
    assert_eq!(split.steps, 70_000);
    assert!(!split.diverged);
    assert!(g.stats().dispatches_per_chunk >= 5, "{:?}", g.stats());
    let cc = cpu()
        .evaluate(&ph, &[genome], &Instance::nominal_set(&scen))
        .unwrap()[0];
    assert!(
        rel(split.opi, cc.opi) <= OPI_TOL,
        "split {} cpu {}",
        split.opi,
        cc.opi
    );

    let too_many = GpuOptions {
        samples_per_dispatch: 70_001,
        ..Default::default()
    };
    let e = g
        .set_options(too_many)
        .expect_err("unsafe samples_per_dispatch accepted");
    assert!(e.to_string().contains("65535"), "{e}");
    g.set_test_hooks(GpuTestHooks {
        unchecked_split: true,
        ..Default::default()
    });
    g.set_options(too_many).unwrap();
    let unsplit = g.evaluate(&ph, &[genome], &Instance::nominal_set(&scen));
    let lavapipe = g.context().summary.name.contains("llvmpipe");
    match unsplit {
        Err(e) => {
            eprintln!("unsplit run rejected: {e}");
            assert!(
                matches!(e, EvalError::Gpu(GpuError::StepMismatch { .. })),
                "{e:?}"
            );
            assert!(e.to_string().contains("step mismatch"), "{e}");
        }
        Ok(r) => {
            assert_eq!(g.stats().dispatches_per_chunk, 1);
            assert!(
                !lavapipe,
                "lavapipe ran 70,001 loop iterations in one dispatch: {r:?}; this test \
                 then does not exercise the split"
            );
            eprintln!("{} runs unsplit loops to the end", g.name());
        }
    }
}

/// Large populations are chunked: a chunked run (5 genomes per chunk) is bit-identical to
/// an unchunked one.
#[test]
fn chunking_is_transparent() {
    let Some(mut g) = gpu("chunking_is_transparent", GpuOptions::default()) else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    let pop = population(&mut rng, 23);
    let ph = physics(1.0, 2e-3);
    let whole = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .unwrap();
    assert_eq!(g.stats().chunks, 1);
    g.set_options(GpuOptions {
        max_genomes_per_chunk: 5,
        ..g.options()
    })
    .unwrap();
    let chunked = g
        .evaluate(&ph, &pop, &Instance::nominal_set(&ALL_SCENARIOS))
        .unwrap();
    assert_eq!(g.stats().chunks, 5);
    assert_eq!(whole, chunked);
    assert!(g.max_genomes_per_chunk(4) == 5);
    g.set_options(GpuOptions::default()).unwrap();
    eprintln!(
        "limits allow {} genomes x 4 scenarios per chunk",
        g.max_genomes_per_chunk(4)
    );
}

/// A WGSL error is an `Err` naming the shader, not a panic.
#[test]
fn wgsl_error_is_an_error() {
    let Some(ctx) = test_context("wgsl_error_is_an_error") else {
        return;
    };
    let broken = quadtune::gpu::kernel::EVALUATE_WGSL.replace("fn main(", "fn main(((");
    let e = quadtune::gpu::kernel::EvaluateKernel::from_source(&ctx, &broken)
        .expect_err("broken WGSL compiled");
    assert!(
        matches!(e, GpuError::ShaderCompile { variant: None, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("does not compile"), "{e}");
    // The chain ends in wgpu's message, which names the broken line.
    let chain = WithSources(&e).to_string();
    assert!(chain.contains("fn main((("), "{chain}");
    // The context is still usable afterwards.
    quadtune::gpu::kernel::EvaluateKernel::new(&ctx).expect("good WGSL compiles");
}

/// A GPU error's chain names each cause once: the evaluator's error is the GPU error itself
/// (no prefix that repeats it), a wgpu error underneath is its source, and a context error
/// carries no source. Needs no adapter.
#[test]
fn gpu_errors_chain_each_message_once() {
    let poll = EvalError::from(GpuError::Poll {
        source: wgpu::PollError::Timeout,
    });
    assert_eq!(poll.to_string(), "waiting for the device");
    let timeout = wgpu::PollError::Timeout.to_string();
    assert_eq!(
        WithSources(&poll).to_string(),
        format!("waiting for the device: {timeout}")
    );
    assert_eq!(
        format!("{:#}", anyhow::Error::from(poll)),
        format!("waiting for the device: {timeout}")
    );
    let none = quadtune::gpu::ContextError::NoAdapter {
        found: Vec::new(),
        policy: quadtune::gpu::AdapterPolicy::Any,
        filter: None,
    };
    let text = none.to_string();
    let e = EvalError::from(GpuError::from(none));
    assert_eq!(e.to_string(), text);
    assert!(std::error::Error::source(&e).is_none(), "{e:?}");
    assert_eq!(format!("{:#}", anyhow::Error::from(e)), text);
}

/// A lost device is an error on the next evaluation, not a panic or stale numbers.
#[test]
fn device_loss_is_an_error() {
    if test_context("device_loss_is_an_error").is_none() {
        return;
    }
    // A context of its own: the shared one must survive.
    let ctx = std::sync::Arc::new(
        quadtune::gpu::GpuContext::new(quadtune::gpu::AdapterPolicy::Any).unwrap(),
    );
    let mut g = GpuEvaluator::new(ctx.clone(), GpuOptions::default()).unwrap();
    let ph = physics(0.5, 2e-3);
    let genome = config(PAPER_NLPID).gains.genome();
    g.evaluate(&ph, &[genome], &Instance::nominal_set(&[Scenario::Step]))
        .expect("healthy device");
    ctx.device.destroy();
    let e = g
        .evaluate(&ph, &[genome], &Instance::nominal_set(&[Scenario::Step]))
        .expect_err("a destroyed device evaluated");
    eprintln!("after device loss: {e}");
    assert!(
        matches!(e, EvalError::Gpu(GpuError::DeviceLost { .. })),
        "{e:?}"
    );
}

/// A GA re-scores fewer genomes some generations (elites and duplicates are skipped): smaller
/// batches reuse the buffers, and only a larger one grows them.
#[test]
fn buffers_are_reused_when_the_batch_shrinks() {
    let Some(mut g) = gpu(
        "buffers_are_reused_when_the_batch_shrinks",
        GpuOptions::default(),
    ) else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    let pop = population(&mut rng, 24);
    let ph = physics(0.5, 2e-3);
    let scen = [Scenario::Step];
    let full = g
        .evaluate(&ph, &pop[..16], &Instance::nominal_set(&scen))
        .expect("16 genomes");
    let fewer = g
        .evaluate(&ph, &pop[..11], &Instance::nominal_set(&scen))
        .expect("11 genomes");
    assert_eq!(
        &full[..11],
        &fewer[..],
        "a smaller batch in larger buffers: same results"
    );
    g.evaluate(&ph, &pop[..16], &Instance::nominal_set(&scen))
        .expect("16 genomes again");
    assert_eq!(g.buffer_builds(), 1, "no rebuild for a batch that fits");
    g.evaluate(&ph, &pop, &Instance::nominal_set(&scen))
        .expect("24 genomes");
    assert_eq!(
        g.buffer_builds(),
        2,
        "a larger batch grows the buffers once"
    );
    g.evaluate(&ph, &pop[..16], &Instance::nominal_set(&scen))
        .expect("16 genomes after growing");
    assert_eq!(g.buffer_builds(), 2);
}
