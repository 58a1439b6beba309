//! quadtune: NLPID tuning for the 6-DOF quadrotor of Najm & Ibraheem, with a CPU reference
//! and a WGSL/wgpu evaluator.
//!
//! Data path: [`config`] -> [`scenario`] -> [`evaluator`] (cpu | gpu) -> [`cost`] -> GA.

pub mod analysis;
pub mod config;
pub mod controller;
pub mod cost;
pub mod evaluator;
pub mod ga;
pub mod gpu;
pub mod hurwitz;
pub mod integrator;
pub mod model;
pub mod num;
pub mod paper;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod tune;
pub mod tune_config;
