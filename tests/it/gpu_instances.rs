//! The GPU evaluator on scenario instances: the shader's Philox4x32-10 against
//! num/philox.rs, perturbed instances (vehicle factors, wind, gust, Dryden turbulence, sensor
//! noise, control period, rotor limits, motor lag) against the f64 reference, the oscillation measure
//! against the reference and the lane evaluator, and the nominal arithmetic kept exact when
//! the disturbance paths run with nothing to add.
//!
//! Without an adapter these tests skip with a printed reason; with `CI` set they fail.

use crate::parity::*;
use crate::probe::{probe_pipeline, read_back};
use crate::support::test_context;
use quadtune::evaluator::{
    Evaluator, Genome, GpuEvaluator, GpuOptions, GpuTestHooks, LanesEvaluator,
};
use quadtune::instances::{Gust, Instance, Turbulence};
use quadtune::model::scenario::ALL_SCENARIOS;
use quadtune::num::philox::{normals4, philox4x32_10};
use quadtune::sim::physics::{ControlUpdate, Physics};
use quadtune::sim::RunCosts;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn gpu(test: &str, options: GpuOptions) -> Option<GpuEvaluator> {
    let ctx = test_context(test)?;
    Some(GpuEvaluator::new(ctx, options).expect("GPU evaluator"))
}

/// A debug entry point appended to the evaluation shader: it calls the shader's own
/// `philox4x32_10` and `normals4` on each (counter, key) case.
const PHILOX_TEST_WGSL: &str = r#"
struct PhiloxCase {
    counter: vec4<u32>,
    key: vec4<u32>,
}
@group(0) @binding(5) var<storage, read> philox_cases: array<PhiloxCase>;
@group(0) @binding(6) var<storage, read_write> philox_out: array<vec4<u32>>;

@compute @workgroup_size(1)
fn philox_test(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = philox_cases[gid.x];
    philox_out[2u * gid.x] = philox4x32_10(c.counter, c.key.xy);
    philox_out[2u * gid.x + 1u] = bitcast<vec4<u32>>(normals4(c.counter, c.key.xy));
}
"#;

/// Runs the debug entry point on the cases; returns (words, normals) per case.
fn shader_philox(
    ctx: &quadtune::gpu::GpuContext,
    cases: &[([u32; 4], [u32; 2])],
) -> Vec<([u32; 4], [f32; 4])> {
    use wgpu::util::DeviceExt;
    let device = &ctx.device;
    let pipeline = probe_pipeline(device, "philox test", PHILOX_TEST_WGSL, "philox_test");
    let input: Vec<u32> = cases
        .iter()
        .flat_map(|(c, k)| [c[0], c[1], c[2], c[3], k[0], k[1], 0, 0])
        .collect();
    let inp = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("philox cases"),
        contents: bytemuck::cast_slice(&input),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let bytes = (cases.len() * 32) as u64;
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("philox out"),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("philox test"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 5,
                resource: inp.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 6,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(cases.len() as u32, 1, 1);
    }
    let words: Vec<u32> = read_back(ctx, enc, &out, bytes);
    words
        .chunks(8)
        .map(|w| {
            (
                [w[0], w[1], w[2], w[3]],
                [w[4], w[5], w[6], w[7]].map(f32::from_bits),
            )
        })
        .collect()
}

/// The shader's Philox4x32-10 gives the same words as num/philox.rs (Random123's known
/// answers, the counters the disturbances use, random counters and keys with high bits
/// set, which exercise the 16-bit-halves multiplication), and its f32 Box-Muller normals
/// are those of `normals4` to f32 accuracy.
#[test]
fn shader_philox_matches_cpu() {
    let Some(ctx) = test_context("shader_philox_matches_cpu") else {
        return;
    };
    let mut cases = vec![
        ([0; 4], [0; 2]),
        ([u32::MAX; 4], [u32::MAX; 2]),
        (
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
        ),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    for k in 0..40u32 {
        let key = [rng.random(), rng.random()];
        cases.push(([k * 997, k % 4, 0, 0], key));
        cases.push((rng.random(), key));
    }
    let got = shader_philox(&ctx, &cases);
    let mut worst: f64 = 0.0;
    for ((c, k), (words, normals)) in cases.iter().zip(&got) {
        assert_eq!(*words, philox4x32_10(*c, *k), "counter {c:x?} key {k:x?}");
        let want = normals4(*c, *k);
        for (g, w) in normals.iter().zip(want) {
            // f32 Box-Muller: log, sqrt, sin and cos in f32 and the 24-bit uniform rounded
            // to f32 (near u = 1, -2 ln u loses its low bits: |dr| <= sqrt(6e-8)).
            let e = (*g as f64 - w).abs();
            worst = worst.max(e / w.abs().max(1.0));
            assert!(
                e <= 1e-5 * w.abs().max(1.0) || e <= 2.5e-4 && w.abs() < 0.05,
                "counter {c:x?} key {k:x?}: normal {g} vs {w}"
            );
        }
    }
    eprintln!(
        "{} Philox cases: words equal, normals within {worst:.2e}",
        cases.len()
    );
}

/// A population for the perturbed-instance tests: perturbed paper NLPID / LPID gains (the
/// uniform quarter is left to the nominal tests: chaotic genomes are ill-conditioned in any
/// precision, and noise or clamping adds nothing to learn from them).
fn perturbed_population(n: usize) -> Vec<Genome> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    population(&mut rng, n + n / 3 + 1)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 4 != 3)
        .map(|(_, g)| g)
        .take(n)
        .collect()
}

/// Reference, lanes and GPU on the same pairs; asserts the cost parity of GPU and lanes
/// and that the three oscillation measures agree.
fn check_instances(
    g: &mut GpuEvaluator,
    label: &str,
    ph: &Physics,
    pop: &[Genome],
    inst: &[Instance],
) {
    let seed = seed();
    let gc = g.evaluate(ph, pop, inst).expect("gpu evaluate");
    let cc = cpu().evaluate(ph, pop, inst).expect("reference evaluate");
    let lc = LanesEvaluator::new(0)
        .expect("lanes")
        .evaluate(ph, pop, inst)
        .expect("lanes evaluate");
    let tw = f32_twin_instances(ph, pop, inst);
    let sc = scenarios_of(inst);
    let c = compare(&gc, &cc, &tw, &sc, (OPI_TOL, AXIS_TOL));
    assert!(
        c.converged * 2 >= gc.len(),
        "{label}: too few converged runs: {}",
        c.report(label)
    );
    c.assert_ok(&format!("gpu, {label}"), seed);
    let tol = &ph.oscillation.tolerance;
    for (name, fast) in [("gpu", &gc), ("lanes", &lc)] {
        let (fail, worst) = compare_oscillation(fast, &cc, tol, OSC_TOL, OSC_FLOOR);
        eprintln!("{label}: {name} oscillation worst rel. error above the floor {worst:.2e}");
        assert!(
            fail.is_empty(),
            "{label}: {name} oscillation vs reference: {fail:#?}"
        );
    }
    let (fail, _) = compare_oscillation(&gc, &lc, tol, OSC_TOL, OSC_FLOOR);
    assert!(
        fail.is_empty(),
        "{label}: gpu vs lanes oscillation: {fail:#?}"
    );
}

/// Perturbed instances under zoh (vehicle factors, wind, gust, turbulence, noise, a 4-dt
/// controller period on every other instance), rotor limits off, on, and on with a 30 ms
/// motor lag; then every-stage
/// (no control period: it needs zoh). 4 s at dt = 2 ms over 3 dispatches.
#[test]
fn parity_perturbed_instances() {
    let options = GpuOptions {
        samples_per_dispatch: 800,
        ..Default::default()
    };
    let Some(mut g) = gpu("parity_perturbed_instances", options) else {
        return;
    };
    let seed = seed();
    eprintln!("parity_perturbed_instances: seed {seed} on {}", g.name());
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1057);
    let pop = perturbed_population(24);
    let mut ph = physics(4.0, 2e-3);
    // The window covers the last 1.5 s: the late, settling part.
    ph.oscillation.window = 1.5;
    let zoh = random_instances(&mut rng, 15, ph.sim.dt, Some(4));
    check_instances(&mut g, "zoh", &ph, &pop, &zoh);
    assert_eq!(g.stats().dispatches_per_chunk, 3);
    ph.rotors.enabled = true;
    check_instances(&mut g, "zoh, rotor limits", &ph, &pop, &zoh);
    ph.rotors.time_constant = 0.03;
    check_instances(&mut g, "zoh, rotor limits and motor lag", &ph, &pop, &zoh);
    ph.rotors.time_constant = 0.0;
    ph.rotors.enabled = false;
    ph.reading.control_update = ControlUpdate::EveryStage;
    let es = random_instances(&mut rng, 10, ph.sim.dt, None);
    check_instances(&mut g, "every-stage", &ph, &pop, &es);
    ph.rotors.enabled = true;
    check_instances(&mut g, "every-stage, rotor limits", &ph, &pop, &es);
    ph.rotors.time_constant = 0.03;
    check_instances(
        &mut g,
        "every-stage, rotor limits and motor lag",
        &ph,
        &pop,
        &es,
    );
}

/// The disturbance paths with nothing to add give the nominal run's numbers bit for bit: a
/// zero-amplitude gust and zero-sigma turbulence (the force path runs and adds zeros), rotor
/// limits too wide to bind, a control period of one dt and explicit unit step sizes, all in
/// the program with every path compiled in; the lean nominal program against it. Also a
/// chunked evaluation of a mixed set equals the unchunked one (the grid is instance-major).
#[test]
fn nominal_arithmetic_is_kept() {
    // One program for every set below (every path compiled in, whatever the set takes), so
    // that the bits compare; the lean nominal program is checked against it at the end of
    // each mode.
    let all_paths = GpuTestHooks {
        all_paths: true,
        ..Default::default()
    };
    let Some(mut g) = gpu("nominal_arithmetic_is_kept", GpuOptions::default()) else {
        return;
    };
    g.set_test_hooks(all_paths);
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    let pop = population(&mut rng, 12);
    for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
        let mut ph = physics(2.0, 2e-3);
        ph.reading.control_update = update;
        ph.wind.force = [0.1, -0.2, 0.05];
        let nominal = Instance::nominal_set(&ALL_SCENARIOS);
        let quiet: Vec<Instance> = nominal
            .iter()
            .map(|&n| Instance {
                gust: Some(Gust {
                    amplitude: 0.0,
                    direction: [0.3, -1.0, 0.2],
                    start: 0.5,
                    length: 1.0,
                }),
                turbulence: Some(Turbulence {
                    sigma: [0.0; 3],
                    length: [100.0; 3],
                    airspeed: 10.0,
                    drag: 0.2,
                }),
                control_period: (update == ControlUpdate::Zoh).then_some(ph.sim.dt),
                seed: 99,
                ..n
            })
            .collect();
        let a = g.evaluate(&ph, &pop, &nominal).expect("nominal");
        let b = g.evaluate(&ph, &pop, &quiet).expect("quiet disturbances");
        assert_eq!(
            a, b,
            "{update:?}: quiet disturbances changed the nominal arithmetic"
        );
        // Wide rotor limits still bind where a command asks for a negative squared rotor
        // speed; the runs in which they never bind are those the f64 reference scores the
        // same with and without them: there the GPU must too, bit for bit.
        let mut wide = ph;
        wide.rotors.enabled = true;
        wide.rotors.max_speed = 1e6;
        let c = g
            .evaluate(&wide, &pop, &nominal)
            .expect("wide rotor limits");
        let r0 = cpu().evaluate(&ph, &pop, &nominal).expect("reference");
        let r1 = cpu()
            .evaluate(&wide, &pop, &nominal)
            .expect("reference, wide limits");
        let inactive: Vec<usize> = (0..r0.len()).filter(|&i| r0[i] == r1[i]).collect();
        assert!(
            inactive.len() * 4 >= r0.len(),
            "{update:?}: only {} inactive runs",
            inactive.len()
        );
        for &i in &inactive {
            assert_eq!(
                a[i], c[i],
                "{update:?}, run {i}: rotor limits that never bind changed it"
            );
        }
        // The oscillation measure is there (finite) on every converged run.
        assert!(a
            .iter()
            .filter(|r| !r.diverged)
            .all(|r| r.oscillation.iter().all(|v| v.is_finite())));
        g.set_test_hooks(GpuTestHooks::default());
        let lean = g
            .evaluate(&ph, &pop, &nominal)
            .expect("nominal, lean program");
        g.set_test_hooks(all_paths);
        // The lean program computes the same values in a different compiled order: under zoh
        // the same bits here, under every-stage within 5e-9 relative (f32 rounding; the
        // parity tolerances against f64 are 1e-4 and looser). Only the full program adds the
        // envelope.
        for (i, (l, f)) in lean.iter().zip(&a).enumerate() {
            assert!(l.envelope.is_none() && f.envelope.is_some(), "run {i}");
            if update == ControlUpdate::Zoh {
                let f = RunCosts {
                    envelope: None,
                    ..*f
                };
                assert_eq!(*l, f, "zoh, run {i}: the lean program changed the bits");
            }
            let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-30);
            assert_eq!(l.diverged, f.diverged, "{update:?}, run {i}");
            assert!(
                rel(l.opi, f.opi) <= 1e-7,
                "{update:?}, run {i}: {l:?} vs {f:?}"
            );
            for k in 0..l.itae.len() {
                assert!(
                    rel(l.itae[k], f.itae[k]) <= 1e-6,
                    "{update:?}, run {i}, ITAE {k}"
                );
                assert!(
                    rel(l.usqr[k], f.usqr[k]) <= 1e-6,
                    "{update:?}, run {i}, USQR {k}"
                );
            }
        }
    }
    // Chunked = unchunked on a mixed set (instances with different horizons and flags).
    let ph = physics(1.0, 2e-3);
    let mixed = random_instances(&mut rng, 6, ph.sim.dt, Some(3));
    let whole = g.evaluate(&ph, &pop, &mixed).unwrap();
    g.set_options(GpuOptions {
        max_genomes_per_chunk: 5,
        ..g.options()
    })
    .unwrap();
    let chunked = g.evaluate(&ph, &pop, &mixed).unwrap();
    assert_eq!(g.stats().chunks, 3);
    assert_eq!(whole, chunked, "chunking changed the results");
}

/// Instances that differ only in their seed draw different noise (the key reaches the
/// shader), and the same seed draws the same noise on a rerun.
#[test]
fn noise_follows_the_seed() {
    let Some(mut g) = gpu("noise_follows_the_seed", GpuOptions::default()) else {
        return;
    };
    let ph = physics(1.0, 2e-3);
    let genome = config(PAPER_NLPID).gains.genome();
    let mut inst = Instance::nominal(quadtune::model::scenario::Scenario::Step);
    inst.noise = [2e-3; 12];
    let set = [inst, Instance { seed: 1, ..inst }, inst];
    let r = g.evaluate(&ph, &[genome], &set).expect("noisy");
    assert_eq!(r[0], r[2], "same seed, same noise");
    assert_ne!(r[0].usqr, r[1].usqr, "another seed, other noise");
    let again = g.evaluate(&ph, &[genome], &set).expect("rerun");
    assert_eq!(r, again);
}
