//! What an instance does to a run step by step: the disturbance force (gust, turbulence) and
//! the sensor noise, drawn in f64 from Philox blocks keyed by the instance seed and counted
//! by (step, block). The WGSL shader draws the same words and runs the same filter in f32.
//!
//! Blocks per step k: counters [k, 0..=2, 0, 0] give the twelve noise normals (four each, in
//! state order), [k, 3, 0, 0] the three turbulence normals (the fourth is unused).

use super::{Gust, Instance, Turbulence};
use crate::model::N_STATES;
use crate::num::philox::{key_of, normals4};

/// Block index of the turbulence draws.
pub const TURBULENCE_BLOCK: u32 = 3;

/// The per-step filter of Dryden turbulence: two first-order lags y1 (unit variance,
/// correlation time tau = L/V) and y2 = y1 / (1 + tau s) per axis; u = sigma_u y1 and
/// v, w = sigma/sqrt(2) (sqrt(3) y1 + (1 - sqrt(3)) y2), whose spectra are Dryden's
/// (1 + sqrt(3) tau s) / (1 + tau s)^2 filter of unit-variance white noise, variance sigma^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenFilter {
    /// exp(-dt / tau): y1's exact one-step decay.
    pub decay: [f64; 3],
    /// sqrt(1 - decay^2): keeps y1 at unit variance.
    pub drive: [f64; 3],
    /// Weights of y1 and y2 in the velocity, times the drag (force per unit state).
    pub w1: [f64; 3],
    pub w2: [f64; 3],
}

impl DrydenFilter {
    pub fn new(t: &Turbulence, dt: f64) -> Self {
        let decay: [f64; 3] = std::array::from_fn(|i| (-dt * t.airspeed / t.length[i]).exp());
        let s3 = 3f64.sqrt();
        let lateral = |s: f64| (s / 2f64.sqrt() * s3, s / 2f64.sqrt() * (1.0 - s3));
        let (v1, v2) = lateral(t.sigma[1]);
        let (z1, z2) = lateral(t.sigma[2]);
        DrydenFilter {
            decay,
            drive: decay.map(|a| (1.0 - a * a).sqrt()),
            w1: [t.sigma[0], v1, z1].map(|w| w * t.drag),
            w2: [0.0, v2, z2].map(|w| w * t.drag),
        }
    }

    /// The gust velocity times the drag (a force, N) of the filter state.
    pub fn force(&self, s: &FilterState) -> [f64; 3] {
        std::array::from_fn(|i| self.w1[i] * s.y1[i] + self.w2[i] * s.y2[i])
    }

    /// Advances the state by one step driven by three standard normals.
    pub fn advance(&self, s: &mut FilterState, n: [f64; 3]) {
        for (i, ni) in n.into_iter().enumerate() {
            let a = self.decay[i];
            s.y2[i] = a * s.y2[i] + (1.0 - a) * s.y1[i];
            s.y1[i] = a * s.y1[i] + self.drive[i] * ni;
        }
    }
}

/// The turbulence filter's state (starts at rest: still air at t = 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterState {
    pub y1: [f64; 3],
    pub y2: [f64; 3],
}

/// An instance's time-varying inputs, ready to step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    pub key: [u32; 2],
    /// Noise standard deviations, or None when no state is noisy.
    pub noise: Option<[f64; N_STATES]>,
    /// The gust with its direction normalised.
    pub gust: Option<Gust>,
    pub turbulence: Option<DrydenFilter>,
}

/// The disturbance of one step: an extra body-frame force held over the step and the noise
/// on each measured state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDisturbance {
    pub force: [f64; 3],
    pub noise: [f64; N_STATES],
}

impl Disturbance {
    pub fn new(inst: &Instance, dt: f64) -> Self {
        Disturbance {
            key: key_of(inst.seed),
            noise: inst.has_noise().then_some(inst.noise),
            gust: inst.gust.map(|g| {
                let n = g.direction.iter().map(|d| d * d).sum::<f64>().sqrt();
                Gust {
                    direction: g.direction.map(|d| d / n),
                    ..g
                }
            }),
            turbulence: inst.turbulence.map(|t| DrydenFilter::new(&t, dt)),
        }
    }

    /// Whether the force changes over the run (a gust or turbulence).
    pub fn varying_force(&self) -> bool {
        self.gust.is_some() || self.turbulence.is_some()
    }

    /// The gust force at time t, N.
    pub fn gust_force(&self, t: f64) -> [f64; 3] {
        match &self.gust {
            Some(g) if t >= g.start && t <= g.start + g.length => {
                let m = 0.5
                    * g.amplitude
                    * (1.0 - (std::f64::consts::TAU * (t - g.start) / g.length).cos());
                g.direction.map(|d| m * d)
            }
            _ => [0.0; 3],
        }
    }

    /// The disturbance of step k (at time t = k dt); advances the turbulence filter past it.
    pub fn step(&self, state: &mut FilterState, k: u32, t: f64) -> StepDisturbance {
        let mut force = self.gust_force(t);
        if let Some(f) = &self.turbulence {
            let tf = f.force(state);
            for i in 0..3 {
                force[i] += tf[i];
            }
            let n = normals4([k, TURBULENCE_BLOCK, 0, 0], self.key);
            f.advance(state, [n[0], n[1], n[2]]);
        }
        let mut noise = [0.0; N_STATES];
        if let Some(sd) = &self.noise {
            for b in 0..3 {
                let n = normals4([k, b as u32, 0, 0], self.key);
                for j in 0..4 {
                    noise[4 * b + j] = sd[4 * b + j] * n[j];
                }
            }
        }
        StepDisturbance { force, noise }
    }
}
