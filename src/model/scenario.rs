//! Reference signals: the unit-step tuning case and the trajectories of Tables 8-10.

use crate::num::{Mask, Real};
use serde::{Deserialize, Serialize};

/// A reference scenario of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scenario {
    /// Unit steps on x, y, z and psi at t = 0 from rest at the origin (the tuning case).
    Step,
    /// Table 8: circle of radius 1 from t = 5 s, z = psi = 1; t_f = 50 s.
    Circle,
    /// Table 9: the circle with z = 0.2 t; t_f = 100 s.
    Helix,
    /// Table 10: x = u(t-10) - u(t-50), y = u(t-30) - u(t-70) (the printed "(t-30)" read as
    /// a step), z = psi = 1; t_f = 100 s.
    Square,
}

pub const ALL_SCENARIOS: [Scenario; 4] = [
    Scenario::Step,
    Scenario::Circle,
    Scenario::Helix,
    Scenario::Square,
];

/// Angular rate of the circle and helix, rad/s (0.1 pi).
pub const CIRCLE_RATE: f64 = 0.1 * std::f64::consts::PI;
/// The circle and helix start at this time, s; before it x and y references are zero.
pub const CIRCLE_START: f64 = 5.0;
/// The helix's climb rate, m/s (z = 0.2 t).
pub const HELIX_CLIMB_RATE: f64 = 0.2;
/// The square's x reference is u(t - SQUARE_X_ON) - u(t - SQUARE_X_OFF), s.
pub const SQUARE_X_ON: f64 = 10.0;
pub const SQUARE_X_OFF: f64 = 50.0;
/// The square's y reference is u(t - SQUARE_Y_ON) - u(t - SQUARE_Y_OFF), s.
pub const SQUARE_Y_ON: f64 = 30.0;
pub const SQUARE_Y_OFF: f64 = 70.0;

/// Reference values and their time derivatives for the four tracked outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<T> {
    /// x, y, altitude, psi.
    pub value: [T; 4],
    /// d/dt of `value` (zero across the steps: a step's impulse is not fed to the derivative).
    pub rate: [T; 4],
}

crate::choice::choice!(Scenario, "scenario", {
    Step => "step",
    Circle => "circle",
    Helix => "helix",
    Square => "square",
});

impl Scenario {
    /// Index used in the GPU scenario table (the shader's `SCENARIO_*`).
    pub fn code(&self) -> u32 {
        match self {
            Scenario::Step => 0,
            Scenario::Circle => 1,
            Scenario::Helix => 2,
            Scenario::Square => 3,
        }
    }

    /// The paper's final time t_f, s. The step test's is not stated; 50 s is our reading
    /// (see docs/reproduction.md: it is what Table 11's USQR_z implies).
    pub fn paper_horizon(&self) -> f64 {
        match self {
            Scenario::Step => 50.0,
            Scenario::Circle => 50.0,
            Scenario::Helix | Scenario::Square => 100.0,
        }
    }

    /// Initial tracked outputs (x, y, altitude): zero for the step, 0.1 m each for the
    /// trajectory cases ("the initial values are x = 0.1, y = 0.1, z = 0.1").
    pub fn initial_position(&self) -> [f64; 3] {
        match self {
            Scenario::Step => [0.0; 3],
            _ => [0.1; 3],
        }
    }

    /// The reference at time t.
    #[inline(always)]
    pub fn reference<T: Real>(&self, t: T) -> Reference<T> {
        let one = T::one();
        let zero = T::zero();
        // Every lane shares the time; the masks keep one source for scalars and lanes.
        let step = |t0: f64| T::select(t.ge(T::c(t0)), one, zero);
        match self {
            Scenario::Step => Reference {
                value: [one, one, one, one],
                rate: [zero; 4],
            },
            Scenario::Circle | Scenario::Helix => {
                let started = t.ge(T::c(CIRCLE_START));
                let (x, y, dx, dy) = if started.any() {
                    let w = T::c(CIRCLE_RATE);
                    // Wrapped first, as on the GPU: f32 sin/cos of a large phase lose digits.
                    let (s, c) = crate::num::wrap_angle(w * t).sin_cos();
                    let on = |v: T| T::select(started, v, zero);
                    (on(c), on(s), on(-w * s), on(w * c))
                } else {
                    (zero, zero, zero, zero)
                };
                let (z, dz) = if *self == Scenario::Helix {
                    (T::c(HELIX_CLIMB_RATE) * t, T::c(HELIX_CLIMB_RATE))
                } else {
                    (one, zero)
                };
                Reference {
                    value: [x, y, z, one],
                    rate: [dx, dy, dz, zero],
                }
            }
            Scenario::Square => Reference {
                value: [
                    step(SQUARE_X_ON) - step(SQUARE_X_OFF),
                    step(SQUARE_Y_ON) - step(SQUARE_Y_OFF),
                    one,
                    one,
                ],
                rate: [zero; 4],
            },
        }
    }
}
