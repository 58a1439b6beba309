//! quadtune: NLPID tuning for the 6-DOF quadrotor of Najm & Ibraheem, with a CPU reference
//! and a WGSL/wgpu evaluator.
//!
//! Data path: [`config`] -> [`instances`] (the scenario set, references in
//! [`model::scenario`]) -> [`evaluator`] (reference | lanes | gpu) -> [`sim`] costs
//! ([`sim::cost`]) -> [`optim`] (GA, CMA-ES, NSGA-II) -> [`tuning`] (run directory).
//!
//! The layers, each importing only those above it (doc links aside):
//! - [`num`]: scalar and lane traits, masks, Philox, special functions;
//! - [`model`]: the plant of eq. 3, the NLPID/LPID controllers, RK4, the references, the
//!   paper's gains and tables;
//! - [`instances`]: scenario instances (vehicle, air, disturbance), sampled sets, aggregation;
//! - [`sim`]: the plain-data physics settings ([`sim::physics`]), one resumable closed-loop run
//!   and its costs ([`sim::cost`]);
//! - [`gpu`]: the wgpu context, the kernel and its layout twins;
//! - [`evaluator`]: scoring a batch (f64 reference, f32 lanes, GPU) and the backend choice;
//! - [`optim`]: the optimisers behind one interface, bounds, the executor;
//! - [`analysis`]: single-run traces and metrics, the Hurwitz check;
//! - [`report`]: markdown, plots, robustness and health reports;
//! - [`config`]: the TOML schema, overrides and errors; `[tune]` in [`config::tune_section`];
//! - [`tuning`]: the quadrotor tuning problem ([`tuning::problem`]) and its run directory
//!   ([`tuning::rundir`]).

pub mod analysis;
pub mod choice;
pub mod config;
pub mod evaluator;
pub mod field;
pub mod gpu;
pub mod instances;
pub mod model;
pub mod num;
pub mod optim;
pub mod report;
pub mod sim;
pub mod tuning;
