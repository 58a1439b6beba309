//! f64 reference runs over a scenario set, for `simulate` and `report`: per-instance costs,
//! how long each rotor's commanded speed sat at a limit, and the envelope (band) of the
//! tracked outputs over the instances around the nominal response.

use crate::instances::Instance;
use crate::model::controller::Gains;
use crate::model::scenario::Scenario;
use crate::model::{idx, RotorStage, N_STATES};
use crate::sim::physics::Physics;
use crate::sim::{run_with, ControlSample, RunCosts};
use rayon::prelude::*;
use serde::Serialize;

/// Fraction of the samples at which each rotor's commanded speed was outside [0, max_speed]
/// (so clamped to 0 or to max_speed), rotors 1..4 of eq. 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Saturation {
    pub at_zero: [f64; 4],
    pub at_max: [f64; 4],
}

impl Saturation {
    /// The largest fraction of time any rotor sat at either limit.
    pub fn worst(&self) -> f64 {
        self.at_zero
            .iter()
            .zip(&self.at_max)
            .map(|(a, b)| a + b)
            .fold(0.0, f64::max)
    }
}

/// Counts, sample by sample, the rotors whose commanded speed is out of bounds.
pub struct SaturationCounter {
    stage: RotorStage<f64>,
    zero: [u64; 4],
    max: [u64; 4],
    samples: u64,
}

impl SaturationCounter {
    /// A counter for an instance's flown vehicle; None when `[rotors]` is off.
    pub fn new(physics: &Physics, instance: &Instance) -> Option<Self> {
        physics.rotors.enabled.then(|| {
            let flown = instance.vehicle(&physics.vehicle);
            SaturationCounter {
                stage: RotorStage::new(&flown, flown.arm_length, &physics.rotors),
                zero: [0; 4],
                max: [0; 4],
                samples: 0,
            }
        })
    }

    /// One sample's commanded actuation (the controller's output, before the limits).
    pub fn observe(&mut self, cs: &ControlSample<f64>) {
        let sq = self.stage.squared_speeds(&cs.actuation());
        for (r, s) in sq.iter().enumerate() {
            if *s < 0.0 {
                self.zero[r] += 1;
            } else if *s > self.stage.max_sq {
                self.max[r] += 1;
            }
        }
        self.samples += 1;
    }

    pub fn fractions(&self) -> Saturation {
        let n = self.samples.max(1) as f64;
        Saturation {
            at_zero: self.zero.map(|c| c as f64 / n),
            at_max: self.max.map(|c| c as f64 / n),
        }
    }
}

/// The outputs the loops track at a state: x, y, altitude (as the altitude loop sees it),
/// phi, theta, psi.
pub fn tracked(x: &[f64; N_STATES], altitude_sign: f64) -> [f64; 6] {
    [
        x[idx::X],
        x[idx::Y],
        altitude_sign * x[idx::Z],
        x[idx::PHI],
        x[idx::THETA],
        x[idx::PSI],
    ]
}

/// One instance's f64 reference run.
#[derive(Debug, Clone)]
pub struct InstanceRun {
    pub index: usize,
    pub instance: Instance,
    pub costs: RunCosts,
    /// None when `[rotors]` is off.
    pub saturation: Option<Saturation>,
    /// (t, tracked outputs) every `record_every`-th sample, when asked for.
    pub trace: Vec<(f64, [f64; 6])>,
}

/// Runs one instance in f64; records the tracked outputs every `record_every` samples
/// (none when 0).
pub fn run_instance(
    physics: &Physics,
    gains: &Gains,
    index: usize,
    instance: &Instance,
    record_every: usize,
) -> InstanceRun {
    let mut counter = SaturationCounter::new(physics, instance);
    let sign = physics.reading.altitude.factor();
    let mut trace = Vec::new();
    let mut k = 0usize;
    let costs = run_with::<f64>(physics, &gains.genome(), *instance, &mut |t, x, cs| {
        if let Some(c) = counter.as_mut() {
            c.observe(cs);
        }
        if record_every > 0 && k.is_multiple_of(record_every) {
            trace.push((t, tracked(x, sign)));
        }
        k += 1;
    });
    InstanceRun {
        index,
        instance: *instance,
        costs,
        saturation: counter.map(|c| c.fractions()),
        trace,
    }
}

/// Runs every instance (in parallel), in index order.
pub fn run_set(
    physics: &Physics,
    gains: &Gains,
    instances: &[Instance],
    record_every: usize,
) -> Vec<InstanceRun> {
    instances
        .par_iter()
        .enumerate()
        .map(|(i, inst)| run_instance(physics, gains, i, inst, record_every))
        .collect()
}

/// Per scenario of a set: the min/max envelope of each tracked output over its instances,
/// sample by sample, and the nominal instance's response.
#[derive(Debug, Clone)]
pub struct Band {
    pub scenario: Scenario,
    /// Instances in the band, and how many of them diverged (their traces end early).
    pub instances: usize,
    pub diverged: usize,
    pub t: Vec<f64>,
    pub lo: Vec<[f64; 6]>,
    pub hi: Vec<[f64; 6]>,
    /// (t, outputs) of the nominal instance (the scenario with the set's step sizes).
    pub nominal: Vec<(f64, [f64; 6])>,
}

/// The envelope of recorded traces (same sampling; shorter ones cover fewer samples).
pub fn envelope(traces: &[&[(f64, [f64; 6])]]) -> (Vec<f64>, Vec<[f64; 6]>, Vec<[f64; 6]>) {
    let n = traces.iter().map(|t| t.len()).max().unwrap_or(0);
    let mut t = Vec::with_capacity(n);
    let mut lo = vec![[f64::INFINITY; 6]; n];
    let mut hi = vec![[f64::NEG_INFINITY; 6]; n];
    for k in 0..n {
        let mut time = f64::NAN;
        for tr in traces {
            if let Some((tk, y)) = tr.get(k) {
                time = *tk;
                for a in 0..6 {
                    lo[k][a] = lo[k][a].min(y[a]);
                    hi[k][a] = hi[k][a].max(y[a]);
                }
            }
        }
        t.push(time);
    }
    (t, lo, hi)
}

/// The bands of a set's runs (recorded with `record_every`), one per scenario present.
pub fn bands(
    physics: &Physics,
    gains: &Gains,
    runs: &[InstanceRun],
    record_every: usize,
) -> Vec<Band> {
    let mut out = Vec::new();
    for sc in crate::model::scenario::ALL_SCENARIOS {
        let of: Vec<&InstanceRun> = runs.iter().filter(|r| r.instance.scenario == sc).collect();
        if of.is_empty() {
            continue;
        }
        let traces: Vec<&[(f64, [f64; 6])]> = of.iter().map(|r| r.trace.as_slice()).collect();
        let (t, lo, hi) = envelope(&traces);
        let nominal = Instance {
            step: of[0].instance.step,
            ..Instance::nominal(sc)
        };
        out.push(Band {
            scenario: sc,
            instances: of.len(),
            diverged: of.iter().filter(|r| r.costs.diverged).count(),
            t,
            lo,
            hi,
            nominal: run_instance(physics, gains, 0, &nominal, record_every).trace,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_is_the_pointwise_min_and_max() {
        let a = vec![(0.0, [1.0; 6]), (1.0, [2.0; 6]), (2.0, [0.0; 6])];
        let b = vec![(0.0, [-1.0; 6]), (1.0, [5.0; 6])];
        let (t, lo, hi) = envelope(&[&a, &b]);
        assert_eq!(t, vec![0.0, 1.0, 2.0]);
        assert_eq!(lo[0], [-1.0; 6]);
        assert_eq!(hi[1], [5.0; 6]);
        // Past the shorter trace, only the longer one counts.
        assert_eq!((lo[2], hi[2]), ([0.0; 6], [0.0; 6]));
    }

    #[test]
    fn saturation_counts_each_bound_per_rotor() {
        let mut physics = Physics::default();
        physics.rotors.enabled = true;
        let mut c = SaturationCounter::new(&physics, &Instance::default()).unwrap();
        let v = physics.vehicle;
        let sample = |thrust: f64, tx: f64| ControlSample {
            error: [0.0; 6],
            control: [0.0, 0.0, thrust, tx, 0.0, 0.0],
            attitude_setpoint: [0.0; 2],
            reference: [0.0; 4],
        };
        // Hover: inside the bounds.
        c.observe(&sample(v.hover_thrust(), 0.0));
        // Thrust beyond 4 b omega_max^2: every rotor at its maximum.
        c.observe(&sample(5.0 * v.thrust_coeff * 250.0 * 250.0, 0.0));
        // Hover with a large roll torque: rotor 1 (o3 - o1 = tau_x / (b l)) below 0.
        c.observe(&sample(
            v.hover_thrust(),
            2.0 * v.hover_thrust() * v.arm_length,
        ));
        let f = c.fractions();
        // Rotor 3 (o3 = (f/2 + tau_x/(b l))/2 = 1.25 f) is also above the maximum then.
        let third = 1.0 / 3.0;
        assert_eq!(f.at_max, [third, third, 2.0 * third, third]);
        assert_eq!(f.at_zero, [third, 0.0, 0.0, 0.0]);
        assert!((f.worst() - 2.0 / 3.0).abs() < 1e-12);
        // Off when [rotors] is disabled.
        assert!(SaturationCounter::new(&Physics::default(), &Instance::default()).is_none());
    }
}
