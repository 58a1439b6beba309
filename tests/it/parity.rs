//! What the parity tests of every fast path share: random valid populations, the paper's
//! configurations, and the comparison against the f64 reference with its tolerances and its
//! "ill-conditioned" rule (see [`Compare`]).

// Axis loops index several parallel [f64; 6] arrays at once; not every test file uses all.
#![allow(clippy::needless_range_loop, dead_code)]

use quadtune::config::Config;
use quadtune::evaluator::{Genome, ReferenceEvaluator};
use quadtune::model::controller::GENOME_LEN;
use quadtune::model::scenario::Scenario;
use quadtune::sim::cost::AXES;
use quadtune::sim::physics::{
    AltitudeSign, ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, RateSource,
};
use quadtune::sim::RunCosts;
use rand::Rng;

pub const PAPER_NLPID: &str = include_str!("../../configs/paper-nlpid.toml");
pub const PAPER_LPID: &str = include_str!("../../configs/paper-lpid.toml");

/// OPI tolerance (relative) for runs that did not diverge.
pub const OPI_TOL: f64 = 1e-3;
/// Per-axis ITAE / USQR tolerance (relative) for runs that did not diverge.
pub const AXIS_TOL: f64 = 2e-2;
/// Tighter tolerances reached (measured on lavapipe with 40x margin or more) for the
/// perturbed paper gains under every reading but error-difference: OPI up to ~3e-6 and
/// per-axis up to ~1.4e-5 relative.
pub const TIGHT_OPI_TOL: f64 = 1e-4;
pub const TIGHT_AXIS_TOL: f64 = 2e-3;
/// The paper's gains (50 s): OPI measured to 3e-7, per-axis to 2e-5 (ITAE_z).
pub const PAPER_OPI_TOL: f64 = 1e-5;
pub const PAPER_AXIS_TOL: f64 = 1e-3;

/// Oscillation measure: relative tolerance above the f32 rounding floor, and that floor as
/// a fraction of each loop's flagging tolerance (see [`compare_oscillation`]). Measured on
/// lavapipe: the helix's thrust (altitude error = a difference of two growing ~1 m numbers
/// in f32) carries rounding noise of ~4e-3 N/s in f32 where f64 has 1e-3, 8 % of f_t's
/// 0.05 tolerance; every other loop and case stays within 1 % of its tolerance.
pub const OSC_TOL: f64 = 2e-2;
pub const OSC_FLOOR: f64 = 0.1;

/// The random tests' seed: fixed (so that CI is deterministic: a rare ill-conditioned genome
/// must not fail one run in many), `GPU_PARITY_SEED=<n>` for another one, and
/// `GPU_PARITY_SEED=fresh` for a new one each run (printed), to explore.
pub fn seed() -> u64 {
    const DEFAULT: u64 = 20_261_216;
    match std::env::var("GPU_PARITY_SEED").ok().as_deref() {
        None => DEFAULT,
        Some("fresh") => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(DEFAULT),
        Some(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("GPU_PARITY_SEED = {v:?}: a number or 'fresh'")),
    }
}

pub fn config(text: &str) -> Config {
    Config::from_toml_str(text, "test").expect("config")
}

/// Physics of the paper's NLPID configuration with a short horizon.
pub fn physics(horizon: f64, dt: f64) -> Physics {
    let mut p = config(PAPER_NLPID).physics();
    p.sim.horizon = Some(horizon);
    p.sim.dt = dt;
    p
}

/// The GA's default box (tune_config's defaults): mu in [0.01, 2], alpha in [0.5, 1.5],
/// gains per loop group.
pub fn gene_box(i: usize) -> (f64, f64) {
    let (l, p) = (i / 12, i % 12);
    match p {
        6..=8 => return (0.01, 2.0),
        9..=11 => return (0.5, 1.5),
        _ => {}
    }
    let hi = match (l, p) {
        (0 | 1, 0 | 2) => 5.0,
        (0 | 1, 1 | 3) => 2.0,
        (0 | 1, _) => 0.5,
        (2, 0) => 60.0,
        (2, 4) => 40.0,
        (2, 2 | 1 | 5) => 20.0,
        (2, _) => 10.0,
        (_, 0 | 4) => 2.0,
        (_, 1 | 2) => 0.5,
        _ => 0.3,
    };
    (0.0, hi)
}

/// A valid random population: a half of perturbed paper NLPID gains, a quarter of perturbed
/// paper LPID gains (exact k_i2 = 0, alpha = 1), a quarter uniform in the GA's box.
pub fn population(rng: &mut impl Rng, n: usize) -> Vec<Genome> {
    let nl = config(PAPER_NLPID).gains.genome();
    let lp = config(PAPER_LPID).gains.genome();
    (0..n)
        .map(|k| {
            let mut g = [0.0; GENOME_LEN];
            for i in 0..GENOME_LEN {
                let (lo, hi) = gene_box(i);
                let mut jitter = || (rng.random::<f64>() * 0.6 - 0.3).exp();
                g[i] = match k % 4 {
                    0 | 1 => (nl[i] * jitter()).clamp(lo, hi.max(nl[i])),
                    2 => {
                        if i % 12 >= 9 {
                            1.0
                        } else {
                            lp[i] * jitter()
                        }
                    }
                    _ => lo + rng.random::<f64>() * (hi - lo),
                };
            }
            g
        })
        .collect()
}

/// Worst relative errors against the f64 reference, per metric, and the failures.
///
/// A run that misses a tolerance counts as *ill-conditioned* (instead of failing) only when
/// the CPU's own f32 twin (`sim::run::<f32>`, the reference's code in the GPU's precision)
/// also misses the f64 result by more than a quarter of that tolerance: chattering of |e|^alpha
/// (alpha < 1) near e = 0 makes a few random genomes sensitive to any rounding. Those runs are
/// held to "no worse than f32 arithmetic itself" (gpu error <= max(tol, 4 x f32 error)),
/// counted (at most 10 % of the runs) and reported; the worst errors are over all other runs.
#[derive(Default)]
pub struct Compare {
    pub opi: f64,
    pub itae: [f64; 6],
    pub usqr: [f64; 6],
    pub converged: usize,
    pub diverged: usize,
    pub ill_conditioned: usize,
    pub failures: Vec<String>,
}

pub fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs().max(1e-300)
    }
}

/// The per-axis tolerance of the paper's gains, [`PAPER_AXIS_TOL`], but for the helix's
/// ITAE_z: its altitude reference grows to 20 m, so its settled error is a difference of two
/// ~20 m numbers, ~2e-6 m in f32, and ITAE_z weighs it by t (measured 2e-3 to 9e-3
/// relative, f32 on the CPU alike).
pub fn paper_itae_tol(sc: Scenario, axis: usize) -> f64 {
    if sc == Scenario::Helix && axis == 2 {
        2e-2
    } else {
        PAPER_AXIS_TOL
    }
}

/// One run of the paper's gains on a fast path against the f64 reference: neither diverged,
/// the same steps, the OPI within [`PAPER_OPI_TOL`], ITAE within [`paper_itae_tol`] and
/// USQR within `usqr_tol(sc, axis)` per axis.
pub fn assert_paper_run(
    what: &str,
    sc: Scenario,
    got: &RunCosts,
    reference: &RunCosts,
    usqr_tol: fn(Scenario, usize) -> f64,
) {
    assert!(!got.diverged && !reference.diverged, "{what} diverged");
    assert_eq!(got.steps, reference.steps, "{what}");
    assert!(
        rel(got.opi, reference.opi) <= PAPER_OPI_TOL,
        "{what}: OPI {} vs reference {}",
        got.opi,
        reference.opi
    );
    for a in 0..6 {
        assert!(
            rel(got.itae[a], reference.itae[a]) <= paper_itae_tol(sc, a),
            "{what} ITAE_{}: {} vs reference {}",
            AXES[a],
            got.itae[a],
            reference.itae[a]
        );
        assert!(
            rel(got.usqr[a], reference.usqr[a]) <= usqr_tol(sc, a),
            "{what} USQR_{}: {} vs reference {}",
            AXES[a],
            got.usqr[a],
            reference.usqr[a]
        );
    }
}

/// (name, gpu, f64, f32 twin, tolerance) of every compared metric of a run.
pub fn metrics(
    g: &RunCosts,
    r: &RunCosts,
    f: &RunCosts,
    (opi_tol, axis_tol): (f64, f64),
) -> Vec<(String, f64, f64, f64, f64)> {
    let mut m = vec![("OPI".to_string(), g.opi, r.opi, f.opi, opi_tol)];
    for a in 0..6 {
        m.push((
            format!("ITAE_{}", AXES[a]),
            g.itae[a],
            r.itae[a],
            f.itae[a],
            axis_tol,
        ));
        m.push((
            format!("USQR_{}", AXES[a]),
            g.usqr[a],
            r.usqr[a],
            f.usqr[a],
            axis_tol,
        ));
    }
    m
}

pub fn compare(
    gpu: &[RunCosts],
    cpu: &[RunCosts],
    twin: &[RunCosts],
    scenarios: &[Scenario],
    tol: (f64, f64),
) -> Compare {
    let mut c = Compare::default();
    for (i, ((g, r), f)) in gpu.iter().zip(cpu).zip(twin).enumerate() {
        let what = format!(
            "genome {} on {}",
            i / scenarios.len(),
            scenarios[i % scenarios.len()].name()
        );
        if g.diverged != r.diverged {
            if f.diverged != r.diverged {
                // f32 itself flips this run: ill-conditioned at the divergence boundary.
                c.ill_conditioned += 1;
            } else {
                c.failures.push(format!(
                    "{what}: diverged gpu {} (after {} steps) vs cpu {} (after {} steps)",
                    g.diverged, g.steps, r.diverged, r.steps
                ));
            }
            continue;
        }
        if r.diverged {
            c.diverged += 1;
            continue;
        }
        c.converged += 1;
        if g.steps != r.steps {
            c.failures
                .push(format!("{what}: steps gpu {} vs cpu {}", g.steps, r.steps));
        }
        let m = metrics(g, r, f, tol);
        let strict_ok = m.iter().all(|(_, gv, rv, _, tol)| rel(*gv, *rv) <= *tol);
        let ill = !strict_ok
            && (f.diverged
                || m.iter()
                    .any(|(_, _, rv, fv, tol)| rel(*fv, *rv) > tol / 4.0));
        if ill {
            c.ill_conditioned += 1;
        }
        for (k, (name, gv, rv, fv, tol)) in m.iter().enumerate() {
            let e = rel(*gv, *rv);
            let limit = if ill {
                tol.max(4.0 * rel(*fv, *rv))
            } else {
                *tol
            };
            if !ill {
                match k {
                    0 => c.opi = c.opi.max(e),
                    _ if k % 2 == 1 => c.itae[(k - 1) / 2] = c.itae[(k - 1) / 2].max(e),
                    _ => c.usqr[(k - 2) / 2] = c.usqr[(k - 2) / 2].max(e),
                }
            }
            if e > limit || e.is_nan() {
                c.failures.push(format!(
                    "{what}: {name} gpu {gv} cpu {rv} (rel {e:.2e} > {limit:.1e}; f32 twin {fv}){}",
                    if ill { ", ill-conditioned" } else { "" }
                ));
            }
        }
    }
    c
}

impl Compare {
    pub fn report(&self, label: &str) -> String {
        let mut s = format!(
            "{label}: {} converged ({} ill-conditioned), {} diverged; worst rel. error of \
             the well-conditioned runs: OPI {:.2e}\n",
            self.converged, self.ill_conditioned, self.diverged, self.opi
        );
        for a in 0..6 {
            s += &format!(
                "  {:<5} ITAE {:.2e}  USQR {:.2e}\n",
                AXES[a], self.itae[a], self.usqr[a]
            );
        }
        s
    }
    pub fn assert_ok(&self, label: &str, seed: u64) {
        let report = self.report(label);
        eprintln!("{report}");
        assert!(
            self.failures.is_empty(),
            "{label} (seed {seed}; replay with GPU_PARITY_SEED={seed}): {} mismatches, first \
             ones:\n{}\n{report}",
            self.failures.len(),
            self.failures
                .iter()
                .take(12)
                .cloned()
                .collect::<Vec<_>>()
                .join("\n")
        );
        assert!(
            self.ill_conditioned * 10 <= self.converged + self.diverged,
            "{label} (seed {seed}): {} of {} runs are ill-conditioned (over 10 %)",
            self.ill_conditioned,
            self.converged + self.diverged
        );
    }
}

/// The CPU's f32 twin of the reference (same code, f32), for the conditioning of each run.
pub fn f32_twin(ph: &Physics, pop: &[Genome], scenarios: &[Scenario]) -> Vec<RunCosts> {
    use rayon::prelude::*;
    (0..pop.len() * scenarios.len())
        .into_par_iter()
        .map(|i| {
            quadtune::sim::run::<f32>(
                ph,
                &pop[i / scenarios.len()],
                scenarios[i % scenarios.len()],
            )
        })
        .collect()
}

/// The f64 reference evaluator.
pub fn cpu() -> ReferenceEvaluator {
    ReferenceEvaluator::new(0).expect("cpu")
}

/// The paper's reading and every `Reading` option changed one at a time (plus a wind case).
pub fn reading_variants(base: Physics) -> Vec<(&'static str, Physics)> {
    vec![
        ("paper reading", base),
        ("altitude = down-literal", {
            let mut p = base;
            p.reading.altitude = AltitudeSign::DownLiteral;
            p
        }),
        ("thrust_feedforward = true", {
            let mut p = base;
            p.reading.thrust_feedforward = true;
            p
        }),
        ("outer_mixing = exact-inverse", {
            let mut p = base;
            p.reading.outer_mixing = OuterMixing::ExactInverse;
            p
        }),
        ("outer_thrust = hover", {
            let mut p = base;
            p.reading.outer_thrust = OuterThrust::Hover;
            p
        }),
        ("rates = body-states", {
            let mut p = base;
            p.reading.rates = RateSource::BodyStates;
            p
        }),
        ("derivative = error-difference", {
            let mut p = base;
            p.reading.derivative = Derivative::ErrorDifference;
            p
        }),
        ("control_update = every-stage", {
            let mut p = base;
            p.reading.control_update = ControlUpdate::EveryStage;
            p
        }),
        ("min_thrust_fraction = 0.5, wind", {
            let mut p = base;
            p.reading.min_thrust_fraction = 0.5;
            p.wind.force = [0.2, -0.1, 0.3];
            p.wind.torque = [1e-3, -2e-3, 5e-4];
            p
        }),
    ]
}

/// Random perturbed scenario instances, valid at sim.dt = `dt`: instance i flies scenario
/// i % 4 (a random step size on the step case) with mass, inertia and arm factors in
/// [0.8, 1.2], a constant wind force (up to 0.5 N per axis) and torque, a small initial
/// offset, and, in turn, a 1-cosine gust, Dryden turbulence, sensor noise and a controller
/// period of `period_steps` x dt (when given: it needs the zoh update). Every instance has
/// its own seed. Instance 0 is nominal apart from its factors, so each kind of disturbance
/// also appears alone and together with the others.
pub fn random_instances(
    rng: &mut impl Rng,
    n: usize,
    dt: f64,
    period_steps: Option<u32>,
) -> Vec<quadtune::instances::Instance> {
    use quadtune::instances::{Gust, Instance, Turbulence};
    use quadtune::model::scenario::ALL_SCENARIOS;
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    (0..n)
        .map(|i| {
            let mut inst = Instance::nominal(ALL_SCENARIOS[i % 4]);
            if inst.scenario == Scenario::Step {
                inst.step = [u(-1.5, 1.5), u(-1.5, 1.5), u(0.5, 2.0), u(-1.0, 1.0)];
            }
            inst.mass_factor = u(0.8, 1.2);
            inst.inertia_factor = [u(0.8, 1.2), u(0.8, 1.2), u(0.8, 1.2)];
            inst.arm_factor = u(0.8, 1.2);
            inst.wind_force = [u(-0.5, 0.5), u(-0.5, 0.5), u(-0.5, 0.5)];
            inst.wind_torque = [u(-1e-3, 1e-3), u(-1e-3, 1e-3), u(-1e-3, 1e-3)];
            inst.initial_offset[0] = u(-0.1, 0.1);
            inst.initial_offset[5] = u(-0.05, 0.05);
            inst.seed = (u(0.0, 1.0) * 9.0e15) as u64;
            let kind = i % 5;
            if i > 0 && (kind == 1 || kind == 4) {
                inst.gust = Some(Gust {
                    amplitude: u(0.2, 1.0),
                    direction: [u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)],
                    start: u(0.2, 1.5),
                    length: u(0.3, 1.5),
                });
            }
            if i > 0 && (kind == 2 || kind == 4) {
                inst.turbulence = Some(Turbulence {
                    sigma: [u(0.5, 1.5), u(0.5, 1.5), u(0.2, 1.0)],
                    length: [u(50.0, 200.0), u(50.0, 200.0), u(20.0, 100.0)],
                    airspeed: u(5.0, 15.0),
                    drag: u(0.05, 0.3),
                });
            }
            if i > 0 && (kind == 3 || kind == 4) {
                // Position noise of a few mm, attitude of ~0.1-0.5 mrad, rates of ~1 mrad/s.
                for s in 0..12 {
                    inst.noise[s] = match s {
                        0..=2 => u(1e-3, 5e-3),
                        3..=5 => u(1e-4, 5e-4),
                        6..=8 => u(1e-3, 5e-3),
                        _ => u(5e-4, 2e-3),
                    };
                }
            }
            if let Some(p) = period_steps {
                if i % 2 == 1 {
                    inst.control_period = Some(p as f64 * dt);
                }
            }
            inst.validate(&format!("random instance {i}"), dt)
                .expect("random instance is valid");
            inst
        })
        .collect()
}

/// The scenario of each instance (for [`compare`]'s messages).
pub fn scenarios_of(instances: &[quadtune::instances::Instance]) -> Vec<Scenario> {
    instances.iter().map(|i| i.scenario).collect()
}

/// [`f32_twin`] on scenario instances.
pub fn f32_twin_instances(
    ph: &Physics,
    pop: &[Genome],
    instances: &[quadtune::instances::Instance],
) -> Vec<RunCosts> {
    use rayon::prelude::*;
    let n = instances.len();
    (0..pop.len() * n)
        .into_par_iter()
        .map(|i| quadtune::sim::run::<f32>(ph, &pop[i / n], instances[i % n]))
        .collect()
}

/// Compares the oscillation measures of `fast` (an f32 path) and `reference`, run by run and
/// loop by loop, for runs that neither diverged. The measure is an RMS of control-signal
/// differences, and f32 rounds each U_k: where a loop has settled, its differences are of
/// the size of that rounding and agree only in absolute terms. So the agreement is relative
/// (`rel_tol`) above a floor of `floor` x the loop's flagging tolerance
/// (`oscillation.tolerance`): below it the measures cannot disagree about a flag except
/// within that fraction of the threshold. Returns the failures and the worst relative
/// error above the floor.
pub fn compare_oscillation(
    fast: &[RunCosts],
    reference: &[RunCosts],
    tolerance: &[f64; 6],
    rel_tol: f64,
    floor: f64,
) -> (Vec<String>, f64) {
    let mut failures = Vec::new();
    let mut worst: f64 = 0.0;
    for (i, (f, r)) in fast.iter().zip(reference).enumerate() {
        if f.diverged || r.diverged {
            continue;
        }
        for l in 0..6 {
            let (a, b) = (f.oscillation[l], r.oscillation[l]);
            let noise = floor * tolerance[l];
            let e = (a - b).abs();
            if e > noise {
                worst = worst.max(rel(a, b));
            }
            if !(a.is_finite() && e <= rel_tol * b.abs() + noise) {
                failures.push(format!(
                    "run {i} loop {}: oscillation {a} vs {b} (rel {:.2e}, floor {noise:.2e})",
                    AXES[l],
                    rel(a, b)
                ));
            }
        }
    }
    (failures, worst)
}
