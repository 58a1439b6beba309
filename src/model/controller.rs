//! The NLPID law of eq. 6, the LPID law of eq. 5, and the gain sets of the six loops.

use crate::field::FieldError;
use crate::num::{Mask, Real};
use serde::{Deserialize, Serialize};

/// The six control loops, in the order of eq. 19's Gamma.
pub const LOOPS: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];
/// Parameters per NLPID loop (eq. 19's Gamma_sigma order).
pub const NLPID_PARAMS: [&str; 12] = [
    "k11", "k12", "k21", "k22", "k31", "k32", "mu1", "mu2", "mu3", "alpha1", "alpha2", "alpha3",
];
/// Parameters per LPID loop.
pub const LPID_PARAMS: [&str; 3] = ["kp", "ki", "kd"];
/// Genes in a full NLPID genome (12 per loop, 6 loops).
pub const GENOME_LEN: usize = 72;

/// Largest argument passed to exp in k(beta): beyond it k2/(1+exp) is below 1e-34 anyway, and
/// clamping keeps f32 (GPU) from overflowing to inf.
pub const EXP_ARG_MAX: f64 = 80.0;

/// One NLPID loop: the 12 parameters of eq. 6 in eq. 19's order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NlpidLoop {
    pub k11: f64,
    pub k12: f64,
    pub k21: f64,
    pub k22: f64,
    pub k31: f64,
    pub k32: f64,
    pub mu1: f64,
    pub mu2: f64,
    pub mu3: f64,
    pub alpha1: f64,
    pub alpha2: f64,
    pub alpha3: f64,
}

impl NlpidLoop {
    pub fn to_array(&self) -> [f64; 12] {
        [
            self.k11,
            self.k12,
            self.k21,
            self.k22,
            self.k31,
            self.k32,
            self.mu1,
            self.mu2,
            self.mu3,
            self.alpha1,
            self.alpha2,
            self.alpha3,
        ]
    }
    pub fn from_array(a: [f64; 12]) -> Self {
        NlpidLoop {
            k11: a[0],
            k12: a[1],
            k21: a[2],
            k22: a[3],
            k31: a[4],
            k32: a[5],
            mu1: a[6],
            mu2: a[7],
            mu3: a[8],
            alpha1: a[9],
            alpha2: a[10],
            alpha3: a[11],
        }
    }
}

/// One LPID loop of eq. 5 (Table 4's columns: kp, ki, kd).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LpidLoop {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl LpidLoop {
    /// The NLPID parameters that reduce eq. 6 to eq. 5 exactly: k_i2 = 0 and alpha_i = 1.
    pub fn as_nlpid(&self) -> NlpidLoop {
        NlpidLoop {
            k11: self.kp,
            k12: 0.0,
            k21: self.kd,
            k22: 0.0,
            k31: self.ki,
            k32: 0.0,
            mu1: 0.0,
            mu2: 0.0,
            mu3: 0.0,
            alpha1: 1.0,
            alpha2: 1.0,
            alpha3: 1.0,
        }
    }
}

/// Per-loop tables of a gain set, as written in TOML.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerLoop<L> {
    pub x: L,
    pub y: L,
    pub z: L,
    pub phi: L,
    pub theta: L,
    pub psi: L,
}

impl<L: Copy> PerLoop<L> {
    pub fn as_array(&self) -> [L; 6] {
        [self.x, self.y, self.z, self.phi, self.theta, self.psi]
    }
    pub fn from_array(a: [L; 6]) -> Self {
        PerLoop {
            x: a[0],
            y: a[1],
            z: a[2],
            phi: a[3],
            theta: a[4],
            psi: a[5],
        }
    }
}

/// A complete controller: six NLPID loops or six LPID loops.
// Both variants are small Copy tables (576 and 144 bytes); boxing would lose Copy.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "controller", rename_all = "lowercase")]
pub enum Gains {
    Nlpid(PerLoop<NlpidLoop>),
    Lpid(PerLoop<LpidLoop>),
}

impl Gains {
    /// "nlpid" or "lpid".
    pub fn kind(&self) -> &'static str {
        match self {
            Gains::Nlpid(_) => "nlpid",
            Gains::Lpid(_) => "lpid",
        }
    }

    /// The 72-gene NLPID genome (loops in [`LOOPS`] order, each in [`NLPID_PARAMS`] order).
    /// LPID gains map onto it exactly (k_i2 = 0, alpha = 1).
    pub fn genome(&self) -> [f64; GENOME_LEN] {
        let loops = match self {
            Gains::Nlpid(g) => g.as_array(),
            Gains::Lpid(g) => g.as_array().map(|l| l.as_nlpid()),
        };
        let mut out = [0.0; GENOME_LEN];
        for (i, l) in loops.iter().enumerate() {
            out[i * 12..(i + 1) * 12].copy_from_slice(&l.to_array());
        }
        out
    }

    /// Rebuilds NLPID gains from a genome.
    pub fn from_genome(g: &[f64; GENOME_LEN]) -> Gains {
        let l = |i: usize| NlpidLoop::from_array(g[i * 12..(i + 1) * 12].try_into().unwrap());
        Gains::Nlpid(PerLoop::from_array([l(0), l(1), l(2), l(3), l(4), l(5)]))
    }

    /// Checks every gain: finite, k's and mu's >= 0, alpha > 0. Names the first bad one.
    pub fn validate(&self) -> Result<(), FieldError> {
        match self {
            Gains::Nlpid(g) => {
                for (name, l) in LOOPS.iter().zip(g.as_array()) {
                    for (p, v) in NLPID_PARAMS.iter().zip(l.to_array()) {
                        let ok = v.is_finite()
                            && if p.starts_with("alpha") {
                                v > 0.0
                            } else {
                                v >= 0.0
                            };
                        if !ok {
                            let range = if p.starts_with("alpha") {
                                "(0, inf)"
                            } else {
                                "[0, inf)"
                            };
                            return Err(format!(
                                "gains.{name}.{p} = {v} is outside {range} (finite)"
                            )
                            .into());
                        }
                    }
                }
            }
            Gains::Lpid(g) => {
                for (name, l) in LOOPS.iter().zip(g.as_array()) {
                    for (p, v) in LPID_PARAMS.iter().zip([l.kp, l.ki, l.kd]) {
                        if !(v.is_finite() && v >= 0.0) {
                            return Err(format!(
                                "gains.{name}.{p} = {v} is outside [0, inf) (finite)"
                            )
                            .into());
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// One loop's parameters in the working precision, in genome order, except that the three mu
/// (indices [`MU`]) hold mu / [`Real::LN_BASE`] (mu itself in f64, mu log2(e) in f32), scaled
/// before rounding to the working precision.
pub type LoopParams<T> = [T; 12];

/// Where a loop's three mu sit in [`NLPID_PARAMS`].
pub const MU: std::ops::Range<usize> = 6..9;

/// The factor 1 / [`Real::LN_BASE`] that turns mu into the form [`LoopParams`] hold (1 in
/// f64, log2(e) in f32).
#[inline(always)]
pub fn mu_scale<T: Real>() -> f64 {
    1.0 / T::LN_BASE
}

/// The nonlinear gain of eq. 6: k(beta) = k1 + k2 / (1 + exp(mu beta^2)),
/// with the exp argument clamped to [`EXP_ARG_MAX`].
#[inline(always)]
pub fn nonlinear_gain<T: Real>(k1: T, k2: T, mu: T, beta: T) -> T {
    nonlinear_gain_scaled(k1, k2, mu * T::c(mu_scale::<T>()), beta)
}

/// [`nonlinear_gain`] given mu / [`Real::LN_BASE`] (as [`LoopParams`] hold it): exp(mu beta^2)
/// is then [`Real::exp_base`] of (mu / LN_BASE) beta^2 (2^(mu log2(e) beta^2) on the f32
/// types, which needs neither the multiplication by log2(e) nor a reduction by ln 2 inside).
#[inline(always)]
pub fn nonlinear_gain_scaled<T: Real>(k1: T, k2: T, mu_scaled: T, beta: T) -> T {
    // k2 = 0 (every LPID gain) gives k1 exactly: the exp is skipped when every lane has it,
    // and otherwise such a lane adds 0 / (1 + e^arg) = 0 (the clamp keeps e^arg finite, NaN
    // included: min(NaN, max) is max on every number type).
    if k2.eq(T::zero()).all() {
        return k1;
    }
    let arg = (mu_scaled * beta * beta).min(T::c(EXP_ARG_MAX / T::LN_BASE));
    k1 + k2 / (T::one() + arg.exp_base())
}

/// |beta|^alpha sign(beta), taking the power only of |beta| (pow of a negative base is
/// undefined in WGSL) and short-cutting alpha = 1 so that LPID gains reproduce eq. 5 exactly.
#[inline(always)]
pub fn signed_power<T: Real>(beta: T, alpha: T) -> T {
    let a = beta.abs();
    let unit = alpha.eq(T::one());
    let mag = if unit.all() {
        a
    } else {
        // 0^alpha = 0 (alpha > 0), selected here: `powf_pos` leaves 0 unspecified.
        let p = T::select(a.eq(T::zero()), T::zero(), a.powf_pos(alpha));
        // exp(ln a) is not a to the last bit: alpha = 1 lanes take a itself. (A tuned
        // population rarely holds an exact 1 beside other values: no select then.)
        if unit.any() {
            T::select(unit, a, p)
        } else {
            p
        }
    };
    mag.copysign(beta)
}

/// f_i(beta) of eq. 6.
#[inline(always)]
pub fn nlpid_term<T: Real>(k1: T, k2: T, mu: T, alpha: T, beta: T) -> T {
    nonlinear_gain(k1, k2, mu, beta) * signed_power(beta, alpha)
}

/// [`nlpid_term`] given mu / [`Real::LN_BASE`].
#[inline(always)]
fn nlpid_term_scaled<T: Real>(k1: T, k2: T, mu_scaled: T, alpha: T, beta: T) -> T {
    nonlinear_gain_scaled(k1, k2, mu_scaled, beta) * signed_power(beta, alpha)
}

/// U = f1(e) + f2(e') + f3(int e) of eq. 6, parameters in genome order.
#[inline(always)]
pub fn nlpid<T: Real>(p: &[T; 12], e: T, e_dot: T, e_int: T) -> T {
    nlpid_term(p[0], p[1], p[6], p[9], e)
        + nlpid_term(p[2], p[3], p[7], p[10], e_dot)
        + nlpid_term(p[4], p[5], p[8], p[11], e_int)
}

/// [`nlpid`] on [`LoopParams`] (the mu given as mu / [`Real::LN_BASE`]): what the simulator
/// runs.
#[inline(always)]
pub fn nlpid_scaled<T: Real>(p: &LoopParams<T>, e: T, e_dot: T, e_int: T) -> T {
    nlpid_term_scaled(p[0], p[1], p[6], p[9], e)
        + nlpid_term_scaled(p[2], p[3], p[7], p[10], e_dot)
        + nlpid_term_scaled(p[4], p[5], p[8], p[11], e_int)
}

/// Eq. 5: the linear PID law.
#[inline(always)]
pub fn lpid<T: Real>(kp: T, ki: T, kd: T, e: T, e_dot: T, e_int: T) -> T {
    kp * e + kd * e_dot + ki * e_int
}
