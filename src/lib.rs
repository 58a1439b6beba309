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
//! - [`export`]: the tuned controller as C99 source for the vehicle;
//! - [`report`]: markdown, plots, robustness and health reports;
//! - [`config`]: the TOML schema, overrides and errors; `[tune]` in [`config::tune_section`];
//! - [`tuning`]: the quadrotor tuning problem ([`tuning::problem`]) and its run directory
//!   ([`tuning::rundir`]).
//!
//! # Examples
//!
//! Score a population on the configured scenarios with the f64 reference (the lanes and the
//! GPU evaluator take the same call: [`evaluator::make_evaluator`] picks one by
//! [`evaluator::Backend`]):
//!
//! ```
//! use quadtune::config::Config;
//! use quadtune::evaluator::{Evaluator, ReferenceEvaluator};
//!
//! let cfg = Config::default().with_overrides(&["sim.horizon=5".into()])?;
//! let genome = cfg.gains.genome();
//! let mut evaluator = ReferenceEvaluator::new(1)?;
//! let costs = evaluator.evaluate(&cfg.physics(), &[genome, genome], &cfg.instances())?;
//! assert_eq!(costs.len(), 2 * cfg.instances().len());
//! assert!(costs[0].opi.is_finite() && !costs[0].diverged);
//! assert_eq!(costs[0], costs[1]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Simulate one run and read its trace and costs:
//!
//! ```
//! use quadtune::analysis::analyse;
//! use quadtune::config::Config;
//! use quadtune::model::scenario::Scenario;
//!
//! let cfg = Config::default().with_overrides(&["sim.horizon=5".into()])?;
//! let run = analyse(&cfg.physics(), &cfg.gains, Scenario::Step, 100);
//! assert_eq!(run.trace.len(), 5_000 / 100 + 1);
//! assert!(run.costs.opi > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Run an optimiser on any problem through the ask/tell [`optim::Executor`]:
//!
//! ```
//! use quadtune::optim::cmaes::Cmaes;
//! use quadtune::optim::{Bounds, Executor, Fitness, Problem, Termination};
//!
//! struct Sphere(Bounds);
//! impl Problem for Sphere {
//!     fn bounds(&self) -> &Bounds {
//!         &self.0
//!     }
//!     fn evaluate(&mut self, genes: &[Vec<f64>]) -> anyhow::Result<Vec<Fitness>> {
//!         Ok(genes
//!             .iter()
//!             .map(|x| Fitness::new(x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum(), false))
//!             .collect())
//!     }
//! }
//!
//! let problem = Sphere(Bounds::new(vec![-1.0; 4], vec![1.0; 4])?);
//! let (state, _reason) = Executor::new(problem, Cmaes::default(), 7)
//!     .termination(Termination { max_generations: 200, ..Default::default() })
//!     .run()?;
//! assert!(state.best_fitness.value < 1e-8);
//! assert!(state.best.iter().all(|v| (v - 0.3).abs() < 1e-3));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The lane types behind the f32 CPU evaluator run AVX2 / AVX-512 instructions unchecked, so
//! safe code cannot name them:
//!
//! ```compile_fail
//! let _ = quadtune::num::F32x16::splat(1.0);
//! ```
//!
//! ```compile_fail
//! use quadtune::num::simd::Simd;
//! ```

pub mod analysis;
pub mod choice;
pub mod config;
pub mod evaluator;
pub mod export;
pub mod field;
pub mod gpu;
pub mod instances;
pub mod model;
pub mod num;
pub mod optim;
pub mod report;
pub mod sim;
pub mod tuning;
