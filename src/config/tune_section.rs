//! Tuner settings (the `[tune]` section): the target controller and its genes, the GA's
//! operators and rates, the stop criteria and where the scores come from.
//!
//! The tuner simulates with the configuration's `[sim]` step and horizon (the built-in
//! `configs/default.toml` uses a short horizon so that a default run takes minutes on a CPU)
//! on the scenarios listed here; loops not listed in `loops` are held at `[gains]`.

use crate::choice::choice;
use crate::evaluator::Backend;
use crate::field::FieldError;
use crate::model::controller::{LOOPS, LPID_PARAMS, NLPID_PARAMS};
use crate::model::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which controller the tuner searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetController {
    /// 12 genes per loop (eq. 6, eq. 19's Gamma).
    #[default]
    Nlpid,
    /// 3 genes per loop (kp, ki, kd of eq. 5).
    Lpid,
}

choice!(TargetController, "controller", { Nlpid => "nlpid", Lpid => "lpid" });

impl TargetController {
    pub fn params(&self) -> &'static [&'static str] {
        match self {
            TargetController::Nlpid => &NLPID_PARAMS,
            TargetController::Lpid => &LPID_PARAMS,
        }
    }
}

/// The optimiser (`tune.optimizer`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// The paper's real-coded GA (the operators below).
    #[default]
    Ga,
    /// CMA-ES with IPOP restarts on the unit box (`cmaes_*`).
    Cmaes,
    /// NSGA-II on eq. 19's two halves J1 (ITAE) and J2 (USQR), population
    /// `nsga2_population`, the GA's crossover and mutation.
    Nsga2,
}

choice!(OptimizerKind, "optimizer", { Ga => "ga", Cmaes => "cmaes", Nsga2 => "nsga2" });

/// Real-coded crossover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrossoverKind {
    /// Simulated binary crossover (bounded), distribution index `sbx_eta`.
    #[default]
    Sbx,
    /// Blend crossover BLX-alpha, `blx_alpha`.
    Blx,
}

choice!(CrossoverKind, "crossover", { Sbx => "sbx", Blx => "blx" });

/// Mutation operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MutationKind {
    /// Polynomial mutation (bounded), distribution index `mutation_eta`.
    #[default]
    Polynomial,
    /// Gaussian noise of `mutation_sigma` times the gene's bound width.
    Gaussian,
}

choice!(MutationKind, "mutation", { Polynomial => "polynomial", Gaussian => "gaussian" });

/// An entry of `tune.bounds`: a range for a parameter, or a table of ranges for one loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a range [lo, hi] (for one gene in every tuned loop) or a loop table { gene = [lo, hi], ... }"
)]
pub enum BoundSpec {
    Range([f64; 2]),
    Loop(BTreeMap<String, [f64; 2]>),
}

/// `tune.generations` when the evaluation budget alone limits the run (the largest value
/// TOML holds).
pub const NO_GENERATION_LIMIT: u64 = i64::MAX as u64;

use crate::evaluator::reference::MAX_CPU_THREADS;

/// What the tuner minimises per scenario instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Eq. 19's OPI plus `oscillation_weight` times how far each loop's oscillation measure
    /// is above its tolerance (`[oscillation]`): eq. 19 does not weigh phi and theta, so
    /// without this the attitude loops are free to chatter.
    #[default]
    Flyable,
    /// Eq. 19's OPI alone, as the paper tunes (what the reproduction uses).
    Paper,
    /// The `[requirements]` bounds as hard goals: the least violation first, then the soft
    /// objective (`requirements.soft`) among the candidates that meet them all.
    Requirements,
}

choice!(Objective, "objective", { Flyable => "flyable", Paper => "paper", Requirements => "requirements" });

/// The shape of CMA-ES's covariance (`tune.cmaes_covariance`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CmaesCovariance {
    /// One block per controller loop: the genes of a loop learn their correlations, genes of
    /// different loops stay uncorrelated, and each block adapts at the rates of its own
    /// dimension (12, not 72: a rank-one rate about 30 times higher). The loops of the
    /// cascade tune nearly apart (docs/design/tuning-quality.md has the measurement).
    #[default]
    PerLoop,
    /// One full covariance over every gene (Hansen's CMA-ES as it stands; pycma's default).
    Full,
}

choice!(CmaesCovariance, "cmaes_covariance", { PerLoop => "per-loop", Full => "full" });

/// CMA-ES's step sizes (`tune.cmaes_step_size`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CmaesStepSize {
    /// One step size over every gene (Hansen's CMA-ES as it stands).
    #[default]
    Shared,
    /// One step size per covariance block, each adapted by its own cumulative step-size
    /// adaptation at its block's dimension. On the default case it pays at population 16 and
    /// loses at 24 (docs/design/tuning-quality.md), so it is not the default. With
    /// `cmaes_covariance = "full"` there is one block, so one step size.
    PerBlock,
}

choice!(CmaesStepSize, "cmaes_step_size", { PerBlock => "per-block", Shared => "shared" });

/// The `[tune]` section of the configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuneConfig {
    /// The controller searched: "nlpid" (12 genes per loop) or "lpid" (3).
    pub controller: TargetController,
    /// Loops tuned; the others are held at the configuration's `[gains]`.
    pub loops: Vec<String>,
    /// Scenarios scored (nominal instances; `[scenarios]` gives a set instead), with
    /// `[sim]`'s dt and horizon.
    pub scenarios: Vec<Scenario>,
    /// The score of one run: "flyable" (default) or "paper" (eq. 19 alone).
    pub objective: Objective,
    /// Flyable objective: the penalty per tolerance of oscillation above the tolerance.
    pub oscillation_weight: f64,
    /// How the per-instance scores make an individual's fitness: mean | worst | cvar.
    pub aggregate: crate::instances::aggregate::Aggregate,
    /// CVaR: the fraction of worst instances averaged, (0, 1].
    pub cvar_alpha: f64,
    /// The optimiser: "ga" (default) | "cmaes" | "nsga2".
    pub optimizer: OptimizerKind,
    /// Individuals per generation (GA). `--population` sets the chosen optimiser's own
    /// population (this one, `nsga2_population` or `cmaes_population`).
    pub population: usize,
    /// Generations bred after the initial population (a stop criterion).
    pub generations: u64,
    /// Seed of the run's one ChaCha generator.
    pub seed: u64,
    /// Wall-clock budget for the whole run, s: stop before a generation that would pass it
    /// (0: none).
    pub time_budget_s: f64,
    /// Simulations (individuals x scenarios) for the whole run: stop before a generation
    /// whose batch could pass it (0: none).
    pub max_evaluations: u64,
    /// Stop after this many generations without improvement (0: never).
    pub stall_generations: u64,
    /// An improvement must lower the best OPI by more than this fraction.
    pub stall_tolerance: f64,
    /// Stop once the best OPI is at or below this.
    pub target_opi: Option<f64>,
    /// Best individuals copied unchanged into the next generation.
    pub elitism: usize,
    /// Individuals drawn per tournament.
    pub tournament_size: usize,
    pub crossover: CrossoverKind,
    /// Probability that a pair of parents is crossed (copied otherwise).
    pub crossover_rate: f64,
    /// SBX distribution index (larger: children nearer the parents).
    pub sbx_eta: f64,
    /// BLX-alpha widening.
    pub blx_alpha: f64,
    pub mutation: MutationKind,
    /// Probability that each gene of a child is mutated.
    pub mutation_rate: f64,
    /// Gaussian mutation: standard deviation as a fraction of the bound width.
    pub mutation_sigma: f64,
    /// Polynomial mutation distribution index.
    pub mutation_eta: f64,
    /// CMA-ES population of the first restart (0: 4 + floor(3 ln genes)); IPOP doubles it
    /// at each restart.
    pub cmaes_population: usize,
    /// NSGA-II individuals per generation. Smaller than the GA's: on this two-objective
    /// problem more generations pay better than a wider front (docs/design/optimisers.md).
    pub nsga2_population: usize,
    /// CMA-ES initial step size as a fraction of each gene's bound width.
    pub cmaes_sigma0: f64,
    /// CMA-ES initial step size, as a fraction of each gene's bound width, when
    /// `include_config_gains` puts the first mean at `[gains]` (`cmaes_sigma0` is the blank
    /// start's). The default 0.25 searches as widely as a blank start; smaller values search
    /// near the known controller, and on the default case reach a higher OPI
    /// (docs/design/tuning-quality.md).
    pub cmaes_gains_sigma0: f64,
    /// CMA-ES's covariance: per loop (the default) or full.
    pub cmaes_covariance: CmaesCovariance,
    /// CMA-ES's step sizes: one shared (the default) or one per covariance block.
    pub cmaes_step_size: CmaesStepSize,
    /// CMA-ES restarts after the first run (0: none).
    pub cmaes_restarts: u32,
    /// CMA-ES active covariance update (negative weights for the worst half; pycma's
    /// default). `false` gives the positive-weights-only update of Hansen & Ostermeier 2001.
    pub cmaes_active: bool,
    /// CMA-ES early restart: early in each restart (its first 2.5 of pycma's history lengths,
    /// 10 + 30 n / lambda generations), a best that improved by less than this fraction over
    /// the last history length ends the restart, and the next keeps its population (0: off).
    /// The default 0.07 leaves fewer runs near OPI 0.45 on the default case
    /// (docs/design/tuning-quality.md, "Two basins").
    pub cmaes_stall_restart: f64,
    /// Bounds overriding the built-in ones: `param = [lo, hi]` for every tuned loop, or
    /// `loop = { param = [lo, hi] }` for one loop, e.g. `k11 = [0.0, 3.0]`,
    /// `z = { k31 = [0.0, 40.0] }` (`--set tune.bounds.z.k31=[0,40]`).
    pub bounds: BTreeMap<String, BoundSpec>,
    /// Per loop (x, y, z, phi, theta, psi), a factor on the built-in bounds of its gains
    /// (k11..k32, or kp, ki, kd; not mu or alpha): a vehicle's
    /// [`crate::config::vehicles::similarity_factors`]. `bounds` entries are taken as given.
    pub bounds_scale: [f64; 6],
    /// Put the configuration's `[gains]` (clamped to the bounds) into the initial population
    /// (GA and NSGA-II), or make them CMA-ES's first mean (with step `cmaes_gains_sigma0`).
    /// On by default: a known, settled controller (the paper's, unless the config or
    /// `--gains` says otherwise) is what a flyable search needs to start from, and elitism
    /// keeps the result no worse than it (CMA-ES scores the start point in its first batch). The paper's method starts from random
    /// individuals (`configs/paper-*.toml` turn it off).
    pub include_config_gains: bool,
    /// Give individuals whose tuned loops fail Theorem 1 (Routh-Hurwitz on the linearised
    /// loops, src/analysis/hurwitz.rs) the divergence penalty without simulating them.
    pub require_hurwitz: bool,
    /// Write a checkpoint every this many generations (0: only at the end).
    pub checkpoint_every: u64,
    /// Also write `population.csv` every this many generations (0: only at the end and on
    /// Ctrl-C).
    pub population_file_every: u64,
    /// With `[requirements] margins` set: after the run, the best this many distinct
    /// candidates, in fitness order, have their margins found by simulation, and
    /// `best-gains.toml` is the first that meets the bounds (0: no filter).
    pub margin_filter: usize,
    /// Evaluator: auto | gpu | cpu.
    pub backend: Backend,
    /// CPU evaluator threads (0: every core).
    pub cpu_threads: usize,
}

impl Default for TuneConfig {
    fn default() -> Self {
        TuneConfig {
            controller: TargetController::Nlpid,
            optimizer: OptimizerKind::Ga,
            loops: LOOPS.iter().map(|s| s.to_string()).collect(),
            scenarios: vec![Scenario::Step],
            objective: Objective::Flyable,
            oscillation_weight: 0.05,
            aggregate: Default::default(),
            cvar_alpha: 0.2,
            population: 256,
            generations: 40,
            seed: 1,
            time_budget_s: 180.0,
            max_evaluations: 0,
            stall_generations: 0,
            stall_tolerance: 0.0,
            target_opi: None,
            elitism: 2,
            tournament_size: 3,
            crossover: CrossoverKind::Sbx,
            crossover_rate: 0.9,
            sbx_eta: 10.0,
            blx_alpha: 0.5,
            mutation: MutationKind::Polynomial,
            mutation_rate: 0.05,
            mutation_sigma: 0.1,
            mutation_eta: 20.0,
            cmaes_population: 0,
            nsga2_population: 64,
            cmaes_sigma0: 0.25,
            cmaes_gains_sigma0: 0.25,
            cmaes_covariance: CmaesCovariance::PerLoop,
            cmaes_step_size: CmaesStepSize::Shared,
            cmaes_restarts: 9,
            cmaes_active: true,
            cmaes_stall_restart: 0.07,
            bounds: BTreeMap::new(),
            bounds_scale: [1.0; 6],
            include_config_gains: true,
            require_hurwitz: false,
            checkpoint_every: 5,
            population_file_every: 0,
            margin_filter: DEFAULT_MARGIN_FILTER,
            backend: Backend::Auto,
            cpu_threads: 0,
        }
    }
}

/// One tuned gene: its name ("x.k11"), its loop index and parameter index, and its bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneSpec {
    pub name: String,
    pub loop_index: usize,
    pub param_index: usize,
    pub lo: f64,
    pub hi: f64,
}

/// The built-in bounds of a parameter in a loop: they bracket the paper's Tables 4-5 (every
/// gain >= 0, mu in [0.01, 2], alpha in [0.5, 1.5]).
pub fn default_bounds(controller: TargetController, loop_name: &str, param: &str) -> [f64; 2] {
    #[derive(PartialEq)]
    enum Group {
        Outer,
        Altitude,
        Attitude,
    }
    let g = match loop_name {
        "x" | "y" => Group::Outer,
        "z" => Group::Altitude,
        _ => Group::Attitude,
    };
    match controller {
        TargetController::Nlpid => {
            if param.starts_with("mu") {
                return [0.01, 2.0];
            }
            if param.starts_with("alpha") {
                return [0.5, 1.5];
            }
            // Table 5: outer k11 ~1.5, k21 ~1-2.5, tiny k3*; z k11 27.5, k21 8.8, k31 18.5;
            // attitude k11 0.5-0.8, k21 0.1-0.2, k31 0.3-1.1.
            match (g, param) {
                (Group::Outer, "k11" | "k21") => [0.0, 5.0],
                (Group::Outer, "k12" | "k22") => [0.0, 2.0],
                (Group::Outer, _) => [0.0, 0.5],
                (Group::Altitude, "k11") => [0.0, 60.0],
                (Group::Altitude, "k31") => [0.0, 40.0],
                (Group::Altitude, "k21" | "k12" | "k32") => [0.0, 20.0],
                (Group::Altitude, _) => [0.0, 10.0],
                (Group::Attitude, "k11" | "k31") => [0.0, 2.0],
                (Group::Attitude, "k12" | "k21") => [0.0, 0.5],
                (Group::Attitude, _) => [0.0, 0.3],
            }
        }
        // Table 4: outer kp ~0.3, ki ~1e-5, kd ~0.6-0.9; z 184, 104, 22.5; attitude < 1.
        TargetController::Lpid => match (g, param) {
            (Group::Outer, "kp") => [0.0, 2.0],
            (Group::Outer, "ki") => [0.0, 0.5],
            (Group::Outer, _) => [0.0, 3.0],
            (Group::Altitude, "kp") => [0.0, 300.0],
            (Group::Altitude, "ki") => [0.0, 200.0],
            (Group::Altitude, _) => [0.0, 50.0],
            (Group::Attitude, "kd") => [0.0, 1.0],
            (Group::Attitude, _) => [0.0, 2.0],
        },
    }
}

/// Candidates the margin filter checks by default, and the most it may check: each costs
/// about a hundred to three hundred runs (docs/guide.md, "Stability margins by simulation").
pub const DEFAULT_MARGIN_FILTER: usize = 8;
pub const MAX_MARGIN_FILTER: usize = 64;

fn range_err(field: &str, value: impl std::fmt::Display, range: &str) -> FieldError {
    FieldError(format!(
        "tune.{field} = {value} is outside the allowed range {range}"
    ))
}

impl TuneConfig {
    /// The chosen optimiser's population key and its value as configured (CMA-ES: 0 for
    /// its default).
    pub fn population_field(&self) -> (&'static str, usize) {
        match self.optimizer {
            OptimizerKind::Ga => ("tune.population", self.population),
            OptimizerKind::Nsga2 => ("tune.nsga2_population", self.nsga2_population),
            OptimizerKind::Cmaes => ("tune.cmaes_population", self.cmaes_population),
        }
    }

    /// Sets the chosen optimiser's population (what `--population` does).
    pub fn set_optimizer_population(&mut self, population: usize) {
        match self.optimizer {
            OptimizerKind::Ga => self.population = population,
            OptimizerKind::Nsga2 => self.nsga2_population = population,
            OptimizerKind::Cmaes => self.cmaes_population = population,
        }
    }

    /// Checks every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), FieldError> {
        let w = self.oscillation_weight;
        if !(w.is_finite() && w >= 0.0) {
            return Err(range_err("oscillation_weight", w, "[0, inf), finite"));
        }
        let a = self.cvar_alpha;
        if !(a.is_finite() && a > 0.0 && a <= 1.0) {
            return Err(range_err("cvar_alpha", a, "(0, 1]"));
        }
        if self.population < 2 {
            return Err(range_err("population", self.population, "[2, inf)"));
        }
        if self.margin_filter > MAX_MARGIN_FILTER {
            return Err(range_err(
                "margin_filter",
                self.margin_filter,
                &format!("[0, {MAX_MARGIN_FILTER}] (0: no filter)"),
            ));
        }
        if self.cpu_threads > MAX_CPU_THREADS {
            return Err(range_err(
                "cpu_threads",
                self.cpu_threads,
                &format!("[0, {MAX_CPU_THREADS}] (0: every core)"),
            ));
        }
        let b = self.time_budget_s;
        if !(b.is_finite() && b >= 0.0) {
            return Err(range_err(
                "time_budget_s",
                b,
                "[0, inf) s, finite (0: none)",
            ));
        }
        if !(self.stall_tolerance.is_finite() && (0.0..1.0).contains(&self.stall_tolerance)) {
            return Err(range_err("stall_tolerance", self.stall_tolerance, "[0, 1)"));
        }
        if let Some(t) = self.target_opi {
            if !t.is_finite() {
                return Err(range_err("target_opi", t, "finite numbers"));
            }
        }
        if self.elitism >= self.population {
            return Err(range_err(
                "elitism",
                self.elitism,
                &format!("[0, tune.population - 1 = {}]", self.population - 1),
            ));
        }
        if self.tournament_size < 1 || self.tournament_size > self.population {
            return Err(range_err(
                "tournament_size",
                self.tournament_size,
                &format!("[1, tune.population = {}]", self.population),
            ));
        }
        for (f, v) in [
            ("crossover_rate", self.crossover_rate),
            ("mutation_rate", self.mutation_rate),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(range_err(f, v, "[0, 1]"));
            }
        }
        for (f, v) in [
            ("sbx_eta", self.sbx_eta),
            ("blx_alpha", self.blx_alpha),
            ("mutation_eta", self.mutation_eta),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(range_err(f, v, "[0, inf), finite"));
            }
        }
        if self.nsga2_population < 2 {
            return Err(range_err(
                "nsga2_population",
                self.nsga2_population,
                "[2, inf)",
            ));
        }
        if self.cmaes_population == 1 {
            return Err(range_err(
                "cmaes_population",
                self.cmaes_population,
                "0 (4 + floor(3 ln genes)) or [2, inf)",
            ));
        }
        for (field, s0) in [
            ("cmaes_sigma0", self.cmaes_sigma0),
            ("cmaes_gains_sigma0", self.cmaes_gains_sigma0),
        ] {
            if !(s0.is_finite() && s0 > 0.0 && s0 <= 1.0) {
                return Err(range_err(field, s0, "(0, 1] (fraction of the width)"));
            }
        }
        if !(self.cmaes_stall_restart.is_finite() && (0.0..1.0).contains(&self.cmaes_stall_restart))
        {
            return Err(range_err(
                "cmaes_stall_restart",
                self.cmaes_stall_restart,
                "[0, 1) (0: off)",
            ));
        }
        if self.cmaes_restarts > 30 {
            return Err(range_err("cmaes_restarts", self.cmaes_restarts, "[0, 30]"));
        }
        if !(self.mutation_sigma.is_finite() && self.mutation_sigma > 0.0) {
            return Err(range_err(
                "mutation_sigma",
                self.mutation_sigma,
                "(0, inf), finite",
            ));
        }
        if self.loops.is_empty() {
            return Err(format!(
                "tune.loops is empty: name at least one of {}",
                LOOPS.join(", ")
            )
            .into());
        }
        for (i, l) in self.loops.iter().enumerate() {
            if !LOOPS.contains(&l.as_str()) {
                return Err(format!(
                    "tune.loops: unknown loop '{l}' (known: {})",
                    LOOPS.join(", ")
                )
                .into());
            }
            if self.loops[..i].contains(l) {
                return Err(format!("tune.loops: loop '{l}' is listed twice").into());
            }
        }
        if self.scenarios.is_empty() {
            return Err(
                "tune.scenarios is empty: name at least one of step, circle, helix, square".into(),
            );
        }
        for (i, s) in self.scenarios.iter().enumerate() {
            if self.scenarios[..i].contains(s) {
                return Err(format!("tune.scenarios: '{}' is listed twice", s.name()).into());
            }
        }
        for (i, &f) in self.bounds_scale.iter().enumerate() {
            if !(f.is_finite() && f > 0.0) {
                return Err(format!(
                    "tune.bounds_scale[{i}] = {f} is outside the allowed range (0, inf) (the \
                     {} loop's factor)",
                    LOOPS[i]
                )
                .into());
            }
        }
        for (key, spec) in &self.bounds {
            match spec {
                BoundSpec::Range(r) => self.check_bound(None, key, *r)?,
                BoundSpec::Loop(t) => {
                    if !LOOPS.contains(&key.as_str()) {
                        return Err(format!(
                            "tune.bounds.{key}: unknown loop '{key}' (known: {}; a parameter \
                             takes [lo, hi])",
                            LOOPS.join(", ")
                        )
                        .into());
                    }
                    for (p, r) in t {
                        self.check_bound(Some(key), p, *r)?;
                    }
                }
            }
        }
        Ok(())
    }

    fn check_bound(
        &self,
        lp: Option<&str>,
        param: &str,
        [lo, hi]: [f64; 2],
    ) -> Result<(), FieldError> {
        let key = match lp {
            Some(l) => format!("{l}.{param}"),
            None => param.to_string(),
        };
        let params = self.controller.params();
        if !params.contains(&param) {
            return Err(format!(
                "tune.bounds.{key}: unknown gene '{param}' for tune.controller = \"{}\" \
                 (known: {})",
                self.controller.name(),
                params.join(", ")
            )
            .into());
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(format!("tune.bounds.{key} = [{lo}, {hi}] must be finite").into());
        }
        if lo > hi {
            return Err(
                format!("tune.bounds.{key} = [{lo}, {hi}]: lo > hi (need lo <= hi)").into(),
            );
        }
        // alpha and mu must be positive (eq. 6: alpha_i, mu_i in R+); gains may reach 0.
        let positive = param.starts_with("alpha") || param.starts_with("mu");
        if (positive && lo <= 0.0) || (!positive && lo < 0.0) {
            return Err(format!(
                "tune.bounds.{key} = [{lo}, {hi}]: lo = {lo} is outside {} ({param} must be {})",
                if positive { "(0, inf)" } else { "[0, inf)" },
                if positive { "positive" } else { "non-negative" }
            )
            .into());
        }
        Ok(())
    }

    /// Indices (in [`LOOPS`] order) of the tuned loops.
    pub fn tuned_loops(&self) -> Vec<usize> {
        (0..LOOPS.len())
            .filter(|&i| self.loops.iter().any(|l| l == LOOPS[i]))
            .collect()
    }

    /// The tuned genes in genome order (loops in [`LOOPS`] order, parameters in the
    /// controller's order) with their bounds: built-in (times `bounds_scale`), then `param`,
    /// then `loop = { param }`.
    pub fn genes(&self) -> Vec<GeneSpec> {
        let params = self.controller.params();
        let mut out = Vec::new();
        for l in self.tuned_loops() {
            let ln = LOOPS[l];
            for (p, &pn) in params.iter().enumerate() {
                let mut b = default_bounds(self.controller, ln, pn);
                if !(pn.starts_with("mu") || pn.starts_with("alpha")) {
                    b = b.map(|x| x * self.bounds_scale[l]);
                }
                if let Some(BoundSpec::Range(o)) = self.bounds.get(pn) {
                    b = *o;
                }
                if let Some(BoundSpec::Loop(t)) = self.bounds.get(ln) {
                    if let Some(o) = t.get(pn) {
                        b = *o;
                    }
                }
                out.push(GeneSpec {
                    name: format!("{ln}.{pn}"),
                    loop_index: l,
                    param_index: p,
                    lo: b[0],
                    hi: b[1],
                });
            }
        }
        out
    }
}
