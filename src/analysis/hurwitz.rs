//! Theorem 1 of the paper (Routh-Hurwitz on the linearised loops), for every loop and any gains.
//!
//! Each loop of the linearised model (eq. 19) is a double integrator `eta'' = h U`, with
//! `h = 1/Ix, 1/Iy, 1/Iz` for phi, theta, psi, `h = 1` for x and y (the virtual controls U_x,
//! U_y act as accelerations) and `h = 1/m` for z. With the NLPID law and alpha = 1 (Assumption
//! 1) the error dynamics are `[e0, e1, e2]' = A_c [e0, e1, e2]` with
//!
//! ```text
//! A_c = [  0      1      0   ]
//!       [  0      0      1   ]
//!       [ -h k3  -h k1  -h k2 ]
//! ```
//!
//! where k1 multiplies the error e, k2 its derivative and k3 its integral, so the
//! characteristic polynomial is `lambda^3 + h k2 lambda^2 + h k1 lambda + h k3` and the
//! Hurwitz determinants are
//!
//! ```text
//! Delta1 = h k2
//! Delta2 = h^2 k1 k2 - h k3
//! Delta3 = h k3 Delta2
//! ```
//!
//! Each nonlinear gain `k_i(beta) = k_i1 + k_i2 / (1 + exp(mu_i beta^2))` lies in the sector
//! `[k_i1, k_i1 + k_i2/2]`; the loop passes when all three determinants are positive for every
//! (k1, k2, k3) in that box. Over the box (all gains >= 0, h > 0):
//! - Delta1 is smallest at k2 = k21;
//! - Delta2 is smallest at the corner (k11, k21, k31 + k32/2): it grows with k1 and k2 and falls
//!   with k3;
//! - Delta3 = h^2 k3 (h k1 k2 - k3) is smallest at k1 = k11, k2 = k21 and, being concave in
//!   k3, at one of the two k3 ends.
//!
//! So the box is stable exactly when its eight corners are, and the deciding corner is
//! (k11, k21, k31 + k32/2) (with k31 > 0 needed for Delta3 at the lower k3 end). LPID gains are
//! the degenerate box k12 = k22 = k32 = 0 (k1 = kp, k2 = kd, k3 = ki).
//!
//! The check uses the whole closed sector, as the theorem does; it is conservative for
//! mu_i = 0 (then k_i is the constant k_i1 + k_i2/2) and ignores alpha (Assumption 1: the report
//! gives each loop's largest |alpha - 1| so the reader can judge how far the assumption is
//! stretched). It says nothing about the coupled nonlinear plant of eq. 3: a loop can pass and
//! the full simulation still diverge (or the reverse).

use crate::model::controller::{Gains, NlpidLoop, LOOPS};
use crate::model::Vehicle;
use serde::Serialize;

/// The three Hurwitz determinants of `lambda^3 + h k2 lambda^2 + h k1 lambda + h k3`.
pub fn deltas(h: f64, k1: f64, k2: f64, k3: f64) -> [f64; 3] {
    let d1 = h * k2;
    let d2 = h * (h * k1 * k2 - k3);
    let d3 = h * k3 * d2;
    [d1, d2, d3]
}

/// The closed-loop matrix A_c of the proof of Theorem 1, row-major, states `[e0, e1, e2]`.
pub fn closed_loop_matrix(h: f64, k1: f64, k2: f64, k3: f64) -> [[f64; 3]; 3] {
    [
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [-h * k3, -h * k1, -h * k2],
    ]
}

/// The plant gain h of each loop, in [`LOOPS`] order (x, y, z, phi, theta, psi).
pub fn loop_h(vehicle: &Vehicle) -> [f64; 6] {
    [
        1.0,
        1.0,
        1.0 / vehicle.mass,
        1.0 / vehicle.ix,
        1.0 / vehicle.iy,
        1.0 / vehicle.iz,
    ]
}

/// The verdict of Theorem 1 for one loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopHurwitz {
    /// Loop name (x, y, z, phi, theta, psi).
    pub name: &'static str,
    /// Plant gain h of eq. 19's general form.
    pub h: f64,
    /// Sector of k1 (on e): [k11, k11 + k12/2].
    pub k1: [f64; 2],
    /// Sector of k2 (on e-dot): [k21, k21 + k22/2].
    pub k2: [f64; 2],
    /// Sector of k3 (on the integral of e): [k31, k31 + k32/2].
    pub k3: [f64; 2],
    /// Smallest Delta1 over the sector box (at k2 = k21).
    pub delta1: f64,
    /// Smallest Delta2 over the sector box (at the worst corner).
    pub delta2: f64,
    /// Smallest Delta3 over the sector box.
    pub delta3: f64,
    /// The corner (k1, k2, k3) that decides Delta2: (k11, k21, k31 + k32/2).
    pub worst_corner: [f64; 3],
    /// `h k11 k21 / (k31 + k32/2)`: the loop is Hurwitz over its whole sector iff this exceeds
    /// 1 (with k21 > 0 and k31 > 0); it is the factor by which the integral gain could grow
    /// before the worst corner loses stability. Infinite when k31 + k32/2 = 0.
    pub ratio: f64,
    /// Largest |alpha_i - 1| of the loop (Assumption 1 sets them to 1); 0 for LPID.
    pub alpha_max_dev: f64,
    /// All three determinants positive (and finite) over the whole sector box.
    pub passes: bool,
}

impl LoopHurwitz {
    /// Checks one loop with plant gain `h`.
    pub fn of(name: &'static str, h: f64, l: &NlpidLoop) -> LoopHurwitz {
        let k1 = [l.k11, l.k11 + 0.5 * l.k12];
        let k2 = [l.k21, l.k21 + 0.5 * l.k22];
        let k3 = [l.k31, l.k31 + 0.5 * l.k32];
        let worst = [k1[0], k2[0], k3[1]];
        let [delta1, delta2, _] = deltas(h, worst[0], worst[1], worst[2]);
        let delta3 = deltas(h, k1[0], k2[0], k3[0])[2].min(deltas(h, k1[0], k2[0], k3[1])[2]);
        let ratio = if k3[1] > 0.0 {
            h * k1[0] * k2[0] / k3[1]
        } else {
            f64::INFINITY
        };
        let alpha_max_dev = [l.alpha1, l.alpha2, l.alpha3]
            .iter()
            .map(|a| (a - 1.0).abs())
            .fold(0.0, f64::max);
        let finite = [h, k1[1], k2[1], k3[1]].iter().all(|v| v.is_finite());
        let passes = finite
            && h > 0.0
            && k1[0] >= 0.0
            && delta1 > 0.0
            && delta2 > 0.0
            && delta3 > 0.0
            && delta1.is_finite()
            && delta2.is_finite()
            && delta3.is_finite();
        LoopHurwitz {
            name,
            h,
            k1,
            k2,
            k3,
            delta1,
            delta2,
            delta3,
            worst_corner: worst,
            ratio,
            alpha_max_dev,
            passes,
        }
    }

    /// The eight corners (k1, k2, k3) of the sector box.
    pub fn corners(&self) -> [[f64; 3]; 8] {
        let mut out = [[0.0; 3]; 8];
        for (i, c) in out.iter_mut().enumerate() {
            *c = [self.k1[i & 1], self.k2[(i >> 1) & 1], self.k3[(i >> 2) & 1]];
        }
        out
    }

    /// Which determinants fail, e.g. "Delta2, Delta3"; empty when the loop passes.
    pub fn failing(&self) -> String {
        let mut f = Vec::new();
        for (n, d) in
            ["Delta1", "Delta2", "Delta3"]
                .iter()
                .zip([self.delta1, self.delta2, self.delta3])
        {
            if !(d > 0.0 && d.is_finite()) {
                f.push(*n);
            }
        }
        f.join(", ")
    }
}

/// Theorem 1 for all six loops of a controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HurwitzReport {
    /// "nlpid" or "lpid".
    pub controller: &'static str,
    /// Per loop, in [`LOOPS`] order.
    pub loops: [LoopHurwitz; 6],
}

impl HurwitzReport {
    /// Every loop Hurwitz over its whole sector.
    pub fn passes(&self) -> bool {
        self.loops.iter().all(|l| l.passes)
    }

    /// The smallest [`LoopHurwitz::ratio`] over the loops that have k21 > 0 and k31 > 0, or 0
    /// if some loop has k21 = 0 or k31 = 0: above 1 iff [`passes`](Self::passes) (for finite
    /// gains). A scalar for a tuner's penalty.
    pub fn min_ratio(&self) -> f64 {
        self.loops
            .iter()
            .map(|l| {
                if l.delta1 > 0.0 && l.k3[0] > 0.0 {
                    l.ratio
                } else {
                    0.0
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Names of the loops that fail.
    pub fn failing_loops(&self) -> Vec<&'static str> {
        self.loops
            .iter()
            .filter(|l| !l.passes)
            .map(|l| l.name)
            .collect()
    }
}

/// Checks Theorem 1 for every loop of `gains` on `vehicle` (LPID gains as k_i2 = 0).
pub fn check(gains: &Gains, vehicle: &Vehicle) -> HurwitzReport {
    let loops = match gains {
        Gains::Nlpid(g) => g.as_array(),
        Gains::Lpid(g) => g.as_array().map(|l| l.as_nlpid()),
    };
    let h = loop_h(vehicle);
    let mut i = 0;
    let out = loops.map(|l| {
        let r = LoopHurwitz::of(LOOPS[i], h[i], &l);
        i += 1;
        r
    });
    HurwitzReport {
        controller: gains.kind(),
        loops: out,
    }
}
