//! The closed loop: quadrotor (eq. 3) + inner loop (eq. 7-10) + outer loop (eq. 13-15),
//! integrated by RK4, with the ITAE/USQR integrals of Table 3 accumulated along the way.
//!
//! Quadrature matches the integrator. With the zero-order-hold controller (`zoh`) the samples
//! are taken once per step, before the plant moves, and every integral (the controllers'
//! error integrals and the cost integrals) is the composite trapezoid rule over the step
//! samples t_k = k dt, k = 0..=N. With the controller at every RK4 stage (`every-stage`) the
//! error integrals are extra ODE states and the cost integrals are integrated by the same RK4
//! stages (Simpson-like, fourth order), so the costs converge with the trajectory.
//!
//! The state of one run is a plain [`RunState`] that can be advanced in chunks: this is the
//! layout the GPU shader keeps between dispatches, and the CPU reference runs the same code.
//!
//! One source for every CPU path: `T` is `f64` (the reference), `f32` (the shader's twin) or
//! [`crate::num::Lanes`] (one genome per lane, all of one scenario, in lock-step). Branches
//! on values are masks; a lane that diverges is frozen (state, costs, step count) while the
//! others go on, and the run ends when every lane has diverged or finished.
//!
//! The parts: [`RunSetup`] (`setup`: one run's constants), the cascade of one sample
//! ([`control`], [`control_with`]: `cascade`), the [`RunState`] and its samples, plant steps
//! and whole runs ([`run`], [`run_with`]: `step`; the every-stage RK4 step in `stage`), and
//! the cost integrals with their scores ([`RunCosts`]: [`cost`]).

mod cascade;
pub mod cost;
pub mod envelope;
pub mod physics;
pub mod response;
mod setup;
mod stage;
mod step;

pub use cascade::{
    control, control_with, tracking_errors, ControlSample, LawInputs, LPHI, LPSI, LTHETA, LX, LY,
    LZ,
};
pub(crate) use cost::oscillation_measure;
pub use cost::RunCosts;
pub use envelope::{window_spreads, Envelope, ENVELOPE_WINDOWS};
pub use response::Response;
pub(crate) use setup::lane_compatible;
pub use setup::RunSetup;
pub use step::{run, run_with, RunState};
