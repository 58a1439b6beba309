//! Margins by simulation: the "still settles" criterion on hand-built signals and on the
//! model, the envelope accumulator against its rule on a trace, and the margin search.

use crate::parity::*;
use quadtune::analysis::margins::{
    fitted_decay, margin_text, simulated_margins, step_size, MarginBounds, MarginError,
    MarginOptions, SettleCriterion,
};
use quadtune::evaluator::{Evaluator, LanesEvaluator};
use quadtune::instances::Instance;
use quadtune::model::scenario::Scenario;
use quadtune::sim::{run, run_with, window_spreads};

/// 40 s of a signal at 10 ms: samples 0..=4000.
fn signal(f: impl Fn(f64) -> f64) -> Vec<f64> {
    (0..=4000).map(|k| f(k as f64 * 0.01)).collect()
}

/// Whether `f` settles after a unit step.
fn settles(f: impl Fn(f64) -> f64) -> bool {
    SettleCriterion::default().spreads_settle(&window_spreads(&signal(f)), 1.0)
}

/// The windows cut the second half into quarters: the spread of a ramp is each quarter's rise.
#[test]
fn window_spreads_are_the_quarters_of_the_second_half() {
    let s = window_spreads(&signal(|t| t));
    // Samples 2000..=4000: 2001 of them, windows of 501 (the last 498): 5.00 s, 4.97 s.
    for (w, want) in [5.0, 5.0, 5.0, 4.97].into_iter().enumerate() {
        assert!((s[w] - want).abs() < 1e-9, "window {w}: {}", s[w]);
    }
    assert_eq!(
        window_spreads(&[]),
        [f64::NEG_INFINITY; 4].map(|v: f64| v - f64::INFINITY)
    );
}

/// Decaying, slowly decaying and offset signals settle; sustained, growing, re-growing ones
/// do not; a small sustained one is within the floor.
#[test]
fn settle_criterion_on_hand_built_signals() {
    let w = 3.0;
    assert!(settles(|t| (-0.3 * t).exp() * (w * t).sin()), "decaying");
    // Still 0.35 at the end: a final-error test would call it unstable.
    let slow = |t: f64| (-0.03 * t).exp() * (w * t).sin();
    let late = signal(slow)[3900..]
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(late > 0.29, "{late}");
    assert!(settles(slow), "slowly decaying");
    // A time constant of 200 s over a 40 s run: 0.976 per 5 s window, 0.93 over the three
    // window gaps (the end-to-end ratio of 0.8 called it unsettled).
    let slower = |t: f64| (-0.005 * t).exp() * (w * t).sin();
    let s = window_spreads(&signal(slower));
    assert!(s[3] > 0.9 * s[0], "{s:?}");
    assert!(settles(slower), "slower still");
    assert!(
        settles(|t| 0.3 + (-0.3 * t).exp() * (w * t).sin()),
        "offset"
    );
    assert!(settles(|t| (-0.1 * t).exp()), "monotone");
    assert!(!settles(|t| (w * t).sin()), "sustained");
    // Sustained with a period of up to a window (5 s), whatever its phase.
    for period in [1.0, 2.5, 5.0] {
        for k in 0..16 {
            let p = k as f64 * period / 16.0;
            let f = |t: f64| 0.5 * (2.0 * std::f64::consts::PI * (t + p) / period).sin();
            assert!(!settles(f), "sustained, period {period} s, phase {p}");
        }
    }
    // Slower than a window, a window's spread depends on the phase: the horizon must hold
    // a period of the slowest oscillation in each window.
    assert!(
        settles(|t| 0.5 * (0.4 * (t + 3.0)).sin()),
        "beyond the windows' reach"
    );
    assert!(!settles(|t| (0.02 * t).exp() * (w * t).sin()), "growing");
    assert!(
        !settles(|t| (0.002 * t).exp() * (w * t).sin()),
        "growing slowly"
    );
    // 0.99 per window: too slow a decay to tell from a sustained oscillation.
    assert!(
        !settles(|t| (-0.002 * t).exp() * (w * t).sin()),
        "decaying too slowly"
    );
    // Within the floor of 1 % of the step, sustained or growing: settled.
    assert!(settles(|t| 4e-3 * (w * t).sin()), "within the floor");
    assert!(!settles(|t| 6e-3 * (w * t).sin()), "above the floor");
    let c = SettleCriterion::default();
    let small = window_spreads(&signal(|t| 4e-3 * (w * t).sin()));
    assert!(
        c.spreads_settle(&small, 1.0) && !c.spreads_settle(&small, 0.5),
        "relative"
    );
    // A large transient in the first window, then an oscillation that grows.
    let regrowing = |t: f64| {
        (-(t - 20.0)).exp() * (2.0 * t).sin() + 0.05 * (0.1 * (t - 20.0)).exp() * (5.0 * t).sin()
    };
    let s = window_spreads(&signal(regrowing));
    assert!(fitted_decay(&s) < 0.98, "the fit alone would pass: {s:?}");
    assert!(!settles(regrowing), "re-growing");
    assert!(!settles(|t| if t > 30.0 { f64::NAN } else { 0.0 }), "NaN");
    // At rest until the second window, then oscillating above the floor.
    assert!(
        !settles(|t| if t > 26.0 { 0.1 * (w * t).sin() } else { 0.0 }),
        "from rest"
    );
}

/// The fitted decay is the least-squares ratio per window, and the step size is the largest
/// change of a reference from the start.
#[test]
fn fitted_decay_and_step_size() {
    let s = [8.0, 4.0, 2.0, 1.0];
    assert!((fitted_decay(&s) - 0.5).abs() < 1e-12);
    // ln s = 0, 0, 0, 3 at window offsets -1.5, -0.5, 0.5, 1.5: slope 1.5 x 3 / 5 = 0.9.
    let s = [1.0, 1.0, 1.0, 3f64.exp()];
    assert!(
        (fitted_decay(&s) - 0.9f64.exp()).abs() < 1e-12,
        "{}",
        fitted_decay(&s)
    );
    assert!(fitted_decay(&[1.0, 0.0, 1.0, 1.0]).is_nan());
    let mut i = Instance::nominal(Scenario::Step);
    assert_eq!(step_size(&i), Some(1.0));
    i.step = [0.0, 0.2, 0.5, 1.3];
    i.initial_offset[quadtune::model::idx::PSI] = 1.0;
    i.initial_offset[quadtune::model::idx::Z] = 0.2; // 0.2 m below the origin: altitude -0.2
    assert!(
        (step_size(&i).unwrap() - 0.7).abs() < 1e-12,
        "{:?}",
        step_size(&i)
    );
    assert_eq!(step_size(&Instance::nominal(Scenario::Circle)), None);
}

/// The criterion's options are checked, naming the field.
#[test]
fn settle_criterion_options_are_checked() {
    for (c, want) in [
        (
            SettleCriterion {
                decay: 1.0,
                ..Default::default()
            },
            "margins.decay = 1",
        ),
        (
            SettleCriterion {
                decay: 0.0,
                ..Default::default()
            },
            "margins.decay = 0",
        ),
        (
            SettleCriterion {
                floor: -1.0,
                ..Default::default()
            },
            "margins.floor = -1 is outside the allowed range [0, 1)",
        ),
        (
            SettleCriterion {
                floor: 1.0,
                ..Default::default()
            },
            "margins.floor = 1 is outside the allowed range [0, 1)",
        ),
    ] {
        let e = c.validate("margins").unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
}

/// The accumulated envelope is the rule applied to the run's own error trace (f64 and f32).
#[test]
fn envelope_is_the_rule_on_the_trace() {
    let ph = physics(3.0, 2e-3);
    let genome = config(PAPER_NLPID).gains.genome();
    let mut errors: Vec<[f64; 6]> = Vec::new();
    let c = run_with::<f64>(&ph, &genome, Scenario::Step, &mut |_, _, s| {
        errors.push(s.error)
    });
    let e = c.envelope.expect("envelope");
    for l in 0..6 {
        let series: Vec<f64> = errors.iter().map(|r| r[l]).collect();
        assert_eq!(e.spreads(l), window_spreads(&series), "loop {l}");
    }
    let mut errors: Vec<[f32; 6]> = Vec::new();
    let c = run_with::<f32>(&ph, &genome, Scenario::Step, &mut |_, _, s| {
        errors.push(s.error)
    });
    let e = c.envelope.expect("envelope");
    for l in 0..6 {
        let series: Vec<f64> = errors.iter().map(|r| r[l] as f64).collect();
        let want = window_spreads(&series);
        for (w, v) in want.iter().enumerate() {
            assert_eq!(e.spread(w, l) as f32, *v as f32, "f32, loop {l} window {w}");
        }
    }
}

/// On the model: the paper's gains settle; a large gain on phi's output or a long delay on it
/// does not; the lanes agree with the reference.
#[test]
fn settle_criterion_on_the_model() {
    let ph = physics(15.0, 2e-3);
    let c = SettleCriterion::default();
    for cfg in [PAPER_NLPID, PAPER_LPID] {
        let genome = config(cfg).gains.genome();
        assert_eq!(
            c.settles(
                &run::<f64>(&ph, &genome, Scenario::Step),
                &Instance::default()
            ),
            Some(true)
        );
        let mut hot = Instance::nominal(Scenario::Step);
        hot.loop_gain[3] = 200.0;
        let mut late = Instance::nominal(Scenario::Step);
        late.delay = Some(quadtune::instances::ControlDelay {
            control_loop: quadtune::instances::ControlLoop::Phi,
            periods: 400,
        });
        let set = [Instance::nominal(Scenario::Step), hot, late];
        let r = cpu().evaluate(&ph, &[genome], &set).unwrap();
        let l = LanesEvaluator::new(0)
            .unwrap()
            .evaluate(&ph, &[genome], &set)
            .unwrap();
        let v: Vec<_> = r.iter().zip(&set).map(|(x, i)| c.settles(x, i)).collect();
        assert_eq!(v, [Some(true), Some(false), Some(false)]);
        let w: Vec<_> = l.iter().zip(&set).map(|(x, i)| c.settles(x, i)).collect();
        assert_eq!(v, w);
    }
}

/// The margins of the paper's LPID and NLPID gains: every loop has some margin each way,
/// the search's own claims hold (the margin settles, a value just past it does not), the
/// lanes and the reference agree to the search's resolution, and the bounds check them.
#[test]
fn margins_of_the_paper_gains() {
    let ph = physics(15.0, 2e-3);
    let options = MarginOptions {
        max_delay_ms: 300.0,
        ..Default::default()
    };
    for cfg in [PAPER_LPID, PAPER_NLPID] {
        let gains = config(cfg).gains;
        let mut lanes = LanesEvaluator::new(0).unwrap();
        let t = simulated_margins(&ph, &gains, &mut lanes, &options).expect("margins");
        eprintln!("{}", margin_text(&t));
        assert!(t.nominal_settles);
        assert_eq!(t.batches, 3);
        let r = simulated_margins(&ph, &gains, &mut cpu(), &options).expect("reference margins");
        for (m, n) in t.loops.iter().zip(&r.loops) {
            assert!(
                m.gain_up > 1.0 && m.gain_down < 1.0 && m.delay_ms > 0.0,
                "{m:?}"
            );
            assert!((m.gain_up_db - 20.0 * m.gain_up.log10()).abs() < 1e-9);
            assert!(m.gain_down_db < 0.0);
            // One step of the last round: ln(10) / 7 / 8^2 in ln, about 0.05 dB; a delay period.
            assert!((m.gain_up_db - n.gain_up_db).abs() < 0.5, "{m:?} vs {n:?}");
            assert!(
                (m.gain_down_db - n.gain_down_db).abs() < 0.5,
                "{m:?} vs {n:?}"
            );
            assert!((m.delay_ms - n.delay_ms).abs() <= 10.0, "{m:?} vs {n:?}");
        }
        // The search's claims, checked on single runs.
        let c = options.criterion;
        let genome = gains.genome();
        for (l, m) in t.loops.iter().enumerate() {
            let mut at = Instance::nominal(Scenario::Step);
            at.loop_gain[l] = m.gain_up;
            let mut past = at;
            past.loop_gain[l] = m.gain_up * 1.05;
            let out = lanes.evaluate(&ph, &[genome], &[at, past]).unwrap();
            assert_eq!(
                c.settles(&out[0], &at),
                Some(true),
                "{} at {}",
                m.name,
                m.gain_up
            );
            if !m.gain_up_at_limit {
                assert_eq!(
                    c.settles(&out[1], &past),
                    Some(false),
                    "{} past {}",
                    m.name,
                    m.gain_up
                );
            }
        }
        let none = MarginBounds::default();
        assert!(none.check(&t).is_empty() && !none.any());
        let tight = MarginBounds {
            gain_db: Some(100.0),
            delay_ms: Some(1e4),
        };
        assert_eq!(
            tight.check(&t).len(),
            18,
            "every margin below impossible bounds"
        );
    }
}

/// Bad options are errors naming the option and its range; the GPU's results (no envelope)
/// are refused by name.
#[test]
fn margin_options_are_checked() {
    let ph = physics(2.0, 2e-3);
    let gains = config(PAPER_NLPID).gains;
    let bad = |o: MarginOptions| {
        simulated_margins(&ph, &gains, &mut cpu(), &o)
            .unwrap_err()
            .to_string()
    };
    let d = MarginOptions::default();
    let e = bad(MarginOptions {
        gain_range: [1.5, 10.0],
        ..d
    });
    assert!(
        e.contains("margins.gain_range = [1.5, 10] must bracket 1"),
        "{e}"
    );
    let e = bad(MarginOptions {
        gain_range: [0.1, 0.9],
        ..d
    });
    assert!(e.contains("must bracket 1"), "{e}");
    let e = bad(MarginOptions {
        max_delay_ms: -5.0,
        ..d
    });
    assert!(
        e.contains("margins.max_delay_ms = -5 is outside the allowed range [0, 2046] ms"),
        "{e}"
    );
    let e = bad(MarginOptions {
        max_delay_ms: 3000.0,
        ..d
    });
    assert!(e.contains("margins.max_delay_ms = 3000"), "{e}");
    let e = bad(MarginOptions { rounds: 0, ..d });
    assert!(
        e.contains("margins.rounds = 0 is outside the allowed range [1, 12]"),
        "{e}"
    );
    let e = bad(MarginOptions {
        candidates: 65,
        ..d
    });
    assert!(e.contains("margins.candidates = 65"), "{e}");
    let mut inst = Instance::nominal(Scenario::Step);
    inst.loop_gain[0] = 2.0;
    let e = bad(MarginOptions {
        instance: inst,
        ..d
    });
    assert!(e.contains("margins.instance sets loop_gain"), "{e}");
    let e = bad(MarginOptions {
        instance: Instance::nominal(Scenario::Circle),
        ..d
    });
    assert!(e.contains("margins.instance.scenario = circle:"), "{e}");
    let mut flat = Instance::nominal(Scenario::Step);
    flat.step = [0.0; 4];
    let e = bad(MarginOptions {
        instance: flat,
        ..d
    });
    assert!(
        e.contains("margins.instance.step = [0.0, 0.0, 0.0, 0.0] changes no"),
        "{e}"
    );
    let b = MarginBounds {
        gain_db: Some(-1.0),
        delay_ms: None,
    };
    let e = b.validate("requirements.margins").unwrap_err().to_string();
    assert!(e.contains("requirements.margins.gain_db = -1"), "{e}");
    // An evaluator without the envelope.
    struct NoEnvelope;
    impl Evaluator for NoEnvelope {
        fn name(&self) -> String {
            "test".into()
        }
        fn evaluate(
            &mut self,
            physics: &quadtune::Physics,
            genomes: &[quadtune::evaluator::Genome],
            instances: &[Instance],
        ) -> Result<Vec<quadtune::sim::RunCosts>, quadtune::EvalError> {
            let mut v = cpu().evaluate(physics, genomes, instances)?;
            v.iter_mut().for_each(|c| c.envelope = None);
            Ok(v)
        }
    }
    let e = simulated_margins(&ph, &gains, &mut NoEnvelope, &d).unwrap_err();
    assert!(matches!(e, MarginError::NoEnvelope { .. }), "{e}");
}
