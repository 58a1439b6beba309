//! quadtune: NLPID tuning for the 6-DOF quadrotor of Najm & Ibraheem, with a CPU reference
//! and a WGSL/wgpu evaluator.
//!
//! Data path: [`config`] -> [`scenario`] -> [`evaluator`] (reference | lanes | gpu) -> [`cost`]
//! -> [`optim`] (GA, CMA-ES, NSGA-II) -> [`tune`] (run directory).

pub mod analysis;
pub mod config;
pub mod controller;
pub mod cost;
pub mod evaluator;
/// The former home of the GA: everything of [`optim`] and [`optim::ga`] under the old path.
pub mod ga {
    pub use crate::optim::ga::*;
    pub use crate::optim::*;
}
pub mod gpu;
pub mod hurwitz;
pub mod instances;
pub mod integrator;
pub mod model;
pub mod num;
pub mod optim;
pub mod paper;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod tune;
pub mod tune_config;
