//! The GPU kernel with loop gains and delays (shaders/cascade.wgsl `loop_output`) and its
//! error envelope (shaders/envelope.wgsl): against the f64 reference and the f32 lanes on
//! random broken loops, bit for bit across the dispatch split, and in a margin search.
//!
//! Without an adapter these tests skip with a printed reason; with `CI` set they fail.

// Loops over windows and loops index several parallel arrays at once.
#![allow(clippy::needless_range_loop)]

use crate::parity::*;
use crate::support::{split_runs, test_context};
use quadtune::analysis::margins::{margin_text, simulated_margins, MarginOptions};
use quadtune::evaluator::{Evaluator, Genome, GpuEvaluator, GpuOptions, LanesEvaluator};
use quadtune::instances::{ControlDelay, ControlLoop, Instance};
use quadtune::model::scenario::Scenario;
use quadtune::sim::physics::ControlUpdate;
use quadtune::sim::{Envelope, RunCosts, ENVELOPE_WINDOWS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Envelope tolerance against the f64 reference, on runs the cost comparison finds
/// well-conditioned: |GPU - reference| <= ENV_TOL x (the loop's largest |e| over the
/// windows) + ENV_FLOOR, per bound of every window.
const ENV_TOL: f64 = 2e-3;
const ENV_FLOOR: f64 = 1e-6;

fn gpu(test: &str, samples_per_dispatch: u32) -> Option<GpuEvaluator> {
    let ctx = test_context(test)?;
    let options = GpuOptions {
        samples_per_dispatch,
        ..Default::default()
    };
    Some(GpuEvaluator::new(ctx, options).expect("GPU evaluator"))
}

/// Random broken loops: instance i flies the step (even i) or the circle, one random loop's
/// gain log-uniform in [0.1, 10], every fifth all six gains so, and (with `delays`) two in
/// three a delay of 1..=25 controller updates on a random loop, every seventh with a
/// controller period of 3 dt (the delay counts updates, not steps).
fn broken_loops(rng: &mut impl Rng, n: usize, dt: f64, delays: bool) -> Vec<Instance> {
    fn gain(rng: &mut impl Rng) -> f64 {
        ((rng.random::<f64>() * 2.0 - 1.0) * 10f64.ln()).exp()
    }
    (0..n)
        .map(|i| {
            let scenario = if i % 2 == 0 {
                Scenario::Step
            } else {
                Scenario::Circle
            };
            let mut inst = Instance::nominal(scenario);
            if i % 5 == 4 {
                for l in 0..6 {
                    inst.loop_gain[l] = gain(rng);
                }
            } else {
                let l = rng.random_range(0..6);
                inst.loop_gain[l] = gain(rng);
            }
            if delays && i % 3 != 0 {
                inst.delay = Some(ControlDelay {
                    control_loop: ControlLoop::ALL[rng.random_range(0..6)],
                    periods: rng.random_range(1..=25),
                });
                if i % 7 == 6 {
                    inst.control_period = Some(3.0 * dt);
                }
            }
            inst
        })
        .collect()
}

/// The envelope mismatches of one pair (GPU `g` against the reference `r`).
fn envelope_mismatches(what: &str, g: &Envelope, r: &Envelope) -> Vec<String> {
    let mut bad = Vec::new();
    for l in 0..6 {
        let scale = (0..ENVELOPE_WINDOWS)
            .flat_map(|w| [r.high[w][l].abs(), r.low[w][l].abs()])
            .fold(0.0, f64::max);
        let tol = ENV_TOL * scale + ENV_FLOOR;
        for w in 0..ENVELOPE_WINDOWS {
            for (name, gv, rv) in [
                ("high", g.high[w][l], r.high[w][l]),
                ("low", g.low[w][l], r.low[w][l]),
            ] {
                let d = (gv - rv).abs();
                if d > tol || d.is_nan() {
                    bad.push(format!(
                        "{what}: loop {l} window {w} {name} gpu {gv} reference {rv} (tol {tol:.1e})"
                    ));
                }
            }
        }
    }
    bad
}

/// GPU against the f64 reference with random loop gains and delays, step and circle, zoh (with
/// delays) and every-stage (gains only: a delay needs zoh), at the parity tolerances; the
/// envelope within ENV_TOL of the reference's, and unreached windows where the f32 lanes have
/// them.
#[test]
fn gpu_matches_the_reference_with_gains_and_delays() {
    let Some(mut g) = gpu("gpu_matches_the_reference_with_gains_and_delays", 700) else {
        return;
    };
    let seed = seed();
    eprintln!("seed {seed} on {}", g.name());
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6b0f);
    let pop: Vec<Genome> = population(&mut rng, 16)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 4 != 3)
        .map(|(_, g)| g)
        .collect();
    let dt = 2e-3;
    let mut lanes = LanesEvaluator::new(0).expect("lanes");
    let mut failures = Vec::new();
    for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
        let mut ph = physics(4.0, dt);
        ph.reading.control_update = update;
        let inst = broken_loops(&mut rng, 24, dt, update == ControlUpdate::Zoh);
        let gc = g.evaluate(&ph, &pop, &inst).expect("gpu");
        assert!(g.stats().dispatches_per_chunk >= 3, "{:?}", g.stats());
        let cc = cpu().evaluate(&ph, &pop, &inst).expect("reference");
        let lc = lanes.evaluate(&ph, &pop, &inst).expect("lanes");
        let tw = f32_twin_instances(&ph, &pop, &inst);
        let label = format!("{update:?}, broken loops");
        let c = compare(&gc, &cc, &tw, &scenarios_of(&inst), (OPI_TOL, AXIS_TOL));
        assert!(c.converged * 3 >= gc.len(), "{}", c.report(&label));
        c.assert_ok(&label, seed);
        let (mut compared, mut worst) = (0, 0.0f64);
        for (i, ((gr, rr), lr)) in gc.iter().zip(&cc).zip(&lc).enumerate() {
            let what = format!("{update:?} run {i} ({:?})", inst[i % inst.len()]);
            let (ge, re, le) = (
                gr.envelope.expect("gpu envelope"),
                rr.envelope.expect("reference envelope"),
                lr.envelope.expect("lanes envelope"),
            );
            if gr.diverged || rr.diverged {
                if gr.steps == lr.steps && gr.diverged == lr.diverged {
                    for w in 0..ENVELOPE_WINDOWS {
                        let reached = |e: &Envelope| e.high[w][0].is_finite();
                        if reached(&ge) != reached(&le) {
                            failures.push(format!("{what}: window {w} reached on one side"));
                        }
                    }
                }
                continue;
            }
            let well = metrics(gr, rr, &tw[i], (OPI_TOL, AXIS_TOL))
                .iter()
                .all(|(_, gv, rv, _, tol)| rel(*gv, *rv) <= *tol);
            if !well {
                continue;
            }
            compared += 1;
            for l in 0..6 {
                let scale = (0..ENVELOPE_WINDOWS)
                    .flat_map(|w| [re.high[w][l].abs(), re.low[w][l].abs()])
                    .fold(0.0, f64::max);
                for w in 0..ENVELOPE_WINDOWS {
                    let d = (ge.high[w][l] - re.high[w][l])
                        .abs()
                        .max((ge.low[w][l] - re.low[w][l]).abs());
                    worst = worst.max(d / (scale + ENV_FLOOR));
                }
            }
            failures.extend(envelope_mismatches(&what, &ge, &re));
        }
        eprintln!(
            "{label}: envelopes of {compared} runs compared, worst |gpu - reference| / scale \
             {worst:.2e}"
        );
        assert!(compared * 3 >= gc.len(), "{compared} envelopes compared");
    }
    assert!(
        failures.is_empty(),
        "seed {seed}: {} envelope mismatches:\n{}",
        failures.len(),
        failures[..failures.len().min(12)].join("\n")
    );
}

/// A run with loop gains and delays gives the same bits whatever the dispatch split: the
/// delay rings and the envelopes persist between dispatches.
#[test]
fn gains_delays_and_envelope_survive_the_split() {
    let Some(ctx) = test_context("gains_delays_and_envelope_survive_the_split") else {
        return;
    };
    let dt = 2e-3;
    let ph = physics(6.0, dt);
    let genomes = [config(PAPER_NLPID).gains.genome()];
    let mut set = broken_loops(&mut ChaCha8Rng::seed_from_u64(seed() ^ 0x5b1), 14, dt, true);
    // The longest delay there is, across several splits of its ring's updates.
    set[1].delay = Some(ControlDelay {
        control_loop: ControlLoop::Z,
        periods: quadtune::instances::MAX_CONTROL_DELAY,
    });
    assert!(set.iter().any(|i| i.control_period.is_some()));
    let runs = split_runs(&ctx, &ph, &genomes, &set, 3001, &[3001, 800, 100]);
    for (r, spd) in runs.iter().zip([3001, 800, 100]) {
        assert!(r.iter().all(|c| c.envelope.is_some()), "{spd}: no envelope");
    }
    for r in &runs[1..] {
        assert_eq!(r, &runs[0], "the split changes a result");
    }
    // The delays do something: the same set without them differs.
    let undelayed: Vec<Instance> = set.iter().map(|i| Instance { delay: None, ..*i }).collect();
    let mut g = GpuEvaluator::new(ctx, GpuOptions::default()).unwrap();
    let u = g.evaluate(&ph, &genomes, &undelayed).unwrap();
    for (i, (a, b)) in runs[0].iter().zip(&u).enumerate() {
        if set[i].delay.is_some() {
            assert_ne!(a, b, "instance {i}: the delay changed nothing");
        }
    }
}

/// A batch without loop gains or delays runs the lean program: no envelope, and the same
/// bits as a batch where one extra instance breaks a loop (the others' arithmetic is kept).
#[test]
fn unbroken_batches_stay_lean() {
    let Some(mut g) = gpu("unbroken_batches_stay_lean", 800) else {
        return;
    };
    let ph = physics(3.0, 2e-3);
    let genomes = [
        config(PAPER_NLPID).gains.genome(),
        config(PAPER_LPID).gains.genome(),
    ];
    let plain = Instance::nominal_set(&[Scenario::Step, Scenario::Circle]);
    let lean = g.evaluate(&ph, &genomes, &plain).unwrap();
    assert!(lean.iter().all(|c| c.envelope.is_none()));
    let mut broken = plain.clone();
    let mut extra = Instance::nominal(Scenario::Step);
    extra.loop_gain[3] = 1.5;
    broken.push(extra);
    let full = g.evaluate(&ph, &genomes, &broken).unwrap();
    for gi in 0..genomes.len() {
        for j in 0..plain.len() {
            let f = full[gi * broken.len() + j];
            assert!(f.envelope.is_some());
            let f = RunCosts {
                envelope: None,
                ..f
            };
            assert_eq!(lean[gi * plain.len() + j], f, "genome {gi}, instance {j}");
        }
    }
    // The lanes' envelope of the same runs, to f32 rounding.
    let lanes = LanesEvaluator::new(0)
        .unwrap()
        .evaluate(&ph, &genomes, &broken)
        .unwrap();
    for (i, (a, b)) in full.iter().zip(&lanes).enumerate() {
        let bad = envelope_mismatches(
            &format!("run {i}"),
            &a.envelope.unwrap(),
            &b.envelope.unwrap(),
        );
        assert!(bad.is_empty(), "{}", bad.join("\n"));
    }
}

/// The margin search on the GPU agrees with the lanes' on the paper's LPID and NLPID gains:
/// gain margins within 0.5 dB (the search's resolution after one disagreeing candidate of its
/// second round), delay margins within one controller period.
#[test]
fn gpu_margins_agree_with_the_lanes() {
    let Some(mut g) = gpu("gpu_margins_agree_with_the_lanes", 16_384) else {
        return;
    };
    let ph = physics(15.0, 2e-3);
    let options = MarginOptions {
        max_delay_ms: 200.0,
        ..Default::default()
    };
    let period_ms = options.control_period(&ph) * 1e3;
    for cfg in [PAPER_LPID, PAPER_NLPID] {
        let gains = config(cfg).gains;
        let mut lanes = LanesEvaluator::new(0).unwrap();
        let l = simulated_margins(&ph, &gains, &mut lanes, &options).expect("lanes margins");
        let t = simulated_margins(&ph, &gains, &mut g, &options).expect("gpu margins");
        eprintln!("gpu:\n{}\nlanes:\n{}", margin_text(&t), margin_text(&l));
        assert!(t.nominal_settles && l.nominal_settles);
        assert_eq!(t.batches, l.batches);
        for (m, n) in t.loops.iter().zip(&l.loops) {
            assert!((m.gain_up_db - n.gain_up_db).abs() < 0.5, "{m:?} vs {n:?}");
            assert!(
                (m.gain_down_db - n.gain_down_db).abs() < 0.5,
                "{m:?} vs {n:?}"
            );
            assert!(
                (m.delay_ms - n.delay_ms).abs() <= period_ms * (1.0 + 1e-9),
                "{m:?} vs {n:?}"
            );
        }
    }
}
