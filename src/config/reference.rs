//! The configuration reference: every key of the file with its allowed values and a one-line
//! description, by section ([`SECTIONS`]), and its rendering as markdown ([`markdown`], what
//! `quadtune-gpu config-reference` prints and docs/configuration.md holds).
//!
//! Defaults are not written here: they are read from [`Config::default`] (the value an absent
//! key takes) and from a built-in configuration file. The allowed ranges are the ones the
//! sections' `validate` enforce; the integration test `config_reference` probes every key
//! through [`Config::with_overrides`] with values just outside each range (and on each closed
//! edge) and checks that the error names the key exactly when the table says it should.

use super::requirements::{Scope, Soft};
use super::tune_section::{
    CmaesCovariance, CmaesStepSize, CrossoverKind, MutationKind, Objective, OptimizerKind,
    TargetController, MAX_MARGIN_FILTER,
};
use super::Config;
use crate::choice::Choice;
use crate::evaluator::reference::MAX_CPU_THREADS;
use crate::evaluator::Backend;
use crate::instances::aggregate::Aggregate;
use crate::instances::sample::MAX_INSTANCES;
use crate::instances::MAX_CONTROL_DELAY;
use crate::model::controller::LOOPS;
use crate::model::scenario::Scenario;
use crate::sim::physics::{
    AltitudeSign, ControlUpdate, Derivative, OuterMixing, OuterThrust, RateSource,
};
use std::fmt::Write as _;

/// One end of an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Edge {
    /// The value itself is allowed.
    Closed(f64),
    /// Values up to, not including, this one.
    Open(f64),
    /// No limit on this side.
    Unbounded,
}

/// An interval of numbers, with its unit ("" for none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: Edge,
    pub hi: Edge,
    pub unit: &'static str,
}

/// What a key accepts.
#[derive(Debug, Clone, Copy)]
pub enum Allowed {
    /// A finite number in the interval; with `len > 0`, an array of `len` such numbers.
    Number {
        range: Interval,
        len: usize,
    },
    /// A range `[lo, hi]` with lo <= hi, both in the interval.
    Span(Interval),
    /// A non-negative integer in the interval.
    Integer(Interval),
    Bool,
    /// One name of the list.
    OneOf(fn() -> Vec<&'static str>),
    /// A non-empty list of names of the list (each once when `distinct`).
    Names {
        of: fn() -> Vec<&'static str>,
        distinct: bool,
    },
    /// A rule the interval types do not express, with values (TOML) that break it.
    Rule {
        text: &'static str,
        breaking: &'static [&'static str],
    },
}

/// The default a reference shows for a key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DefaultValue {
    /// The value [`Config::default`] (with the section's `setup`) gives the key.
    Schema,
    /// The key is absent by default; the text says what that means.
    Absent(&'static str),
    /// The section needs the key.
    Required,
}

/// One key of a section.
#[derive(Debug, Clone, Copy)]
pub struct Key {
    /// The key below the section; `<loop>` / `<axis>` stand for each of x, y, z, phi, theta,
    /// psi, `<group>` for each of position, angle, velocity, rate.
    pub name: &'static str,
    pub allowed: Allowed,
    pub default: DefaultValue,
    pub about: &'static str,
}

/// One table of the configuration file.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// Its dotted path; `[]` marks an array of tables (`scenarios.instances[]`).
    pub name: &'static str,
    /// When the section's keys apply, if not always (shown beside its heading).
    pub when: &'static str,
    pub about: &'static str,
    /// Overrides (`key=value`) that make the section present, for tables absent by default.
    pub setup: &'static [&'static str],
    pub keys: &'static [Key],
}

impl Section {
    /// The full dotted path of one of its keys.
    pub fn path(&self, key: &Key) -> String {
        format!("{}.{}", self.name, key.name)
    }
}

/// The placeholders a key name may hold and the names each stands for.
pub const PLACEHOLDERS: [(&str, &[&str]); 4] = [
    ("<loop>", &LOOPS),
    ("<axis>", &crate::sim::cost::AXES),
    ("<group>", &["position", "angle", "velocity", "rate"]),
    ("<stepped>", &crate::sim::response::RESPONSE_AXES),
];

const fn iv(lo: Edge, hi: Edge, unit: &'static str) -> Interval {
    Interval { lo, hi, unit }
}

use Edge::{Closed, Open, Unbounded};

const ANY: Interval = iv(Unbounded, Unbounded, "");
const POSITIVE: Interval = iv(Open(0.0), Unbounded, "");
const NON_NEGATIVE: Interval = iv(Closed(0.0), Unbounded, "");
const UNIT_CLOSED: Interval = iv(Closed(0.0), Closed(1.0), "");
const FACTOR: Interval = iv(Closed(0.1), Closed(10.0), "");

const fn num(range: Interval) -> Allowed {
    Allowed::Number { range, len: 0 }
}

const fn nums(len: usize, range: Interval) -> Allowed {
    Allowed::Number { range, len }
}

const fn int(lo: f64) -> Allowed {
    Allowed::Integer(iv(Closed(lo), Unbounded, ""))
}

const fn key(name: &'static str, allowed: Allowed, about: &'static str) -> Key {
    Key {
        name,
        allowed,
        default: DefaultValue::Schema,
        about,
    }
}

const fn absent(
    name: &'static str,
    allowed: Allowed,
    when_absent: &'static str,
    about: &'static str,
) -> Key {
    Key {
        name,
        allowed,
        default: DefaultValue::Absent(when_absent),
        about,
    }
}

const fn required(name: &'static str, allowed: Allowed, about: &'static str) -> Key {
    Key {
        name,
        allowed,
        default: DefaultValue::Required,
        about,
    }
}

fn names<T: Choice>() -> Vec<&'static str> {
    T::ALL.iter().map(|c| c.name()).collect()
}

fn loops() -> Vec<&'static str> {
    LOOPS.to_vec()
}

fn controllers() -> Vec<&'static str> {
    names::<TargetController>()
}

const NLPID_GAIN: Allowed = num(NON_NEGATIVE);
const NLPID_ALPHA: Allowed = num(POSITIVE);

const GUST_SETUP: &str =
    "scenarios.instances=[{gust={amplitude=1.0, direction=[1.0, 0.0, 0.0], start=0.0, length=1.0}}]";
const TURBULENCE_SETUP: &str = "scenarios.instances=[{turbulence={sigma=[1.0, 1.0, 1.0], \
     length=[10.0, 10.0, 10.0], airspeed=10.0, drag=0.1}}]";
const SAMPLE_COUNT: &str = "scenarios.sample.count=1";
const SAMPLE_SEED: &str = "scenarios.sample.seed=1";
const LPID_SETUP: &str = "gains={controller=\"lpid\", x={kp=0.3, ki=0.0, kd=0.6}, \
     y={kp=0.3, ki=0.0, kd=0.6}, z={kp=184.0, ki=104.0, kd=22.5}, \
     phi={kp=0.5, ki=0.0, kd=0.1}, theta={kp=0.5, ki=0.0, kd=0.1}, psi={kp=0.5, ki=0.0, kd=0.1}}";

/// Every section of the configuration, in file order.
pub const SECTIONS: &[Section] = &[
    Section {
        name: "vehicle",
        when: "",
        about: "The quadrotor's physical parameters (Table 2 of the paper by default).",
        setup: &[],
        keys: &[
            key("mass", num(iv(Open(0.0), Unbounded, "kg")), "Total mass m."),
            key("gravity", num(iv(Open(0.0), Unbounded, "m/s^2")), "Gravitational acceleration g."),
            key("ix", num(iv(Open(0.0), Unbounded, "kg m^2")), "Moment of inertia about x_body."),
            key("iy", num(iv(Open(0.0), Unbounded, "kg m^2")), "Moment of inertia about y_body."),
            key("iz", num(iv(Open(0.0), Unbounded, "kg m^2")), "Moment of inertia about z_body."),
            key("thrust_coeff", num(iv(Open(0.0), Unbounded, "N s^2")), "Thrust coefficient b (eq. 2)."),
            key("drag_coeff", num(iv(Open(0.0), Unbounded, "N m s^2")), "Drag coefficient d (eq. 2)."),
            key("arm_length", num(iv(Open(0.0), Unbounded, "m")), "Motor-to-centre arm length l (eq. 2)."),
            absent("preset", Allowed::Rule { text: "`paper`, `crazyflie`, `450` (configs/vehicles/, built in) or the path of a vehicle file (relative to this file)", breaking: &["\"no-such-vehicle\"", "1", "true"] }, "none", "A vehicle laid under this file: its [vehicle], [rotors], [gains], [cost], [oscillation] and tune.bounds_scale, with this file's own keys over them (`--vehicle` lays one over the whole configuration instead). docs/guide.md, \"Your own vehicle\"."),
        ],
    },
    Section {
        name: "wind",
        when: "",
        about: "A constant disturbance in eq. 3, in the body frame.",
        setup: &[],
        keys: &[
            key("force", nums(3, iv(Unbounded, Unbounded, "N")), "Body-frame force [x, y, z]."),
            key("torque", nums(3, iv(Unbounded, Unbounded, "N m")), "Body-frame torque [x, y, z]."),
        ],
    },
    Section {
        name: "reading",
        when: "",
        about: "The decisions the paper leaves open (docs/reproduction.md explains each).",
        setup: &[],
        keys: &[
            key("altitude", Allowed::OneOf(names::<AltitudeSign>), "How the altitude loop reads eq. 3's z-down axis: `up` tracks height -z (z_de = +1 is a 1 m climb); `down-literal` is the text as printed (positive feedback: diverges)."),
            key("thrust_feedforward", Allowed::Bool, "f_t = m g + PID(e_z) when true; when false the integral must supply the hover thrust."),
            key("outer_mixing", Allowed::OneOf(names::<OuterMixing>), "How U_x, U_y become phi_de, theta_de: eq. 15 as printed, or the exact inverse of eq. 4's small-angle form."),
            key("outer_thrust", Allowed::OneOf(names::<OuterThrust>), "The T of eq. 15's m/T: the live commanded thrust, or the hover thrust m g."),
            key("derivative", Allowed::OneOf(names::<Derivative>), "What e' is: reference rate minus measured output rate, or the step difference of the error (needs control_update = \"zoh\")."),
            key("rates", Allowed::OneOf(names::<RateSource>), "Where measured output rates come from: the kinematic rates of the tracked outputs, or the body states u, v, w, p, q, r."),
            key("control_update", Allowed::OneOf(names::<ControlUpdate>), "When the controller runs: once per step, held over the RK4 step (zero-order hold), or at every RK4 stage."),
            key("min_thrust_fraction", num(iv(Open(0.0), Closed(1.0), "")), "Floor of the thrust used in m/T, as a fraction of m g."),
        ],
    },
    Section {
        name: "sim",
        when: "",
        about: "Integration: a fixed-step RK4.",
        setup: &[],
        keys: &[
            key("dt", num(iv(Open(0.0), Closed(0.1), "s")), "The RK4 step (at most 1e8 steps per run)."),
            absent("horizon", Allowed::Rule { text: "[sim.dt, inf) s, at most 1e8 steps", breaking: &["0.0001", "1e6", "nan"] }, "each scenario's paper horizon (step and circle 50 s, helix and square 100 s)", "Simulated time per run."),
            key("scenario", Allowed::OneOf(names::<Scenario>), "The scenario `simulate` runs."),
        ],
    },
    Section {
        name: "cost",
        when: "",
        about: "Eq. 19's weights per axis: opi_i = w1 ITAE_i / N1 + w2 USQR_i / N2, OPI = sum of w_hat_i opi_i (the paper's weights by default; phi and theta weigh 0).",
        setup: &[],
        keys: &[
            key("<axis>.itae_weight", num(NON_NEGATIVE), "w_1i, the ITAE weight."),
            key("<axis>.usqr_weight", num(NON_NEGATIVE), "w_2i, the USQR (control effort) weight."),
            key("<axis>.axis_weight", num(NON_NEGATIVE), "w_hat_i, the axis' weight in the OPI."),
            key("<axis>.itae_norm", num(POSITIVE), "N_1i, the ITAE normaliser."),
            key("<axis>.usqr_norm", num(POSITIVE), "N_2i, the USQR normaliser."),
        ],
    },
    Section {
        name: "divergence",
        when: "",
        about: "When a run counts as diverged: it stops and scores penalty * (2 - t_div / T), above any converging run and worse the earlier it diverged.",
        setup: &[],
        keys: &[
            key("max_position", num(iv(Open(0.0), Unbounded, "m")), "Largest |x|, |y|, |z|."),
            key("max_velocity", num(iv(Open(0.0), Unbounded, "m/s")), "Largest |u|, |v|, |w|."),
            key("max_tilt", num(iv(Open(0.0), Open(std::f64::consts::FRAC_PI_2), "rad")), "Largest |phi|, |theta| (eq. 3's Euler kinematics is singular at pi/2)."),
            key("max_rate", num(iv(Open(0.0), Unbounded, "rad/s")), "Largest |p|, |q|, |r|."),
            key("penalty", num(POSITIVE), "The OPI scale given to diverged runs."),
        ],
    },
    Section {
        name: "rotors",
        when: "",
        about: "The rotor-limit stage: the commanded thrust and torques go through eq. 2's mixing, each squared rotor speed is clamped to [0, max_speed^2], and the result is mapped back.",
        setup: &[],
        keys: &[
            key("enabled", Allowed::Bool, "Whether the stage acts."),
            key("max_speed", num(iv(Open(0.0), Unbounded, "rad/s")), "omega_max (250 rad/s gives Table 2's vehicle a thrust-to-weight ratio of 2.02)."),
            key("time_constant", num(iv(Closed(0.0), Unbounded, "s")), "Motor lag tau: each rotor's thrust follows the clamped command through 1 / (1 + tau s); 0: none; above 0 needs enabled = true."),
        ],
    },
    Section {
        name: "gpu",
        when: "with --backend gpu, or auto on hardware adapters",
        about: "Which adapters the GPU evaluator runs on; with several, each gets its own device and queue, and every batch is split among them by their measured throughput.",
        setup: &[],
        keys: &[
            absent("adapters", Allowed::Rule { text: "\"all\", a count N >= 1 (the N best), or a list of adapter indices (as `info` numbers them, `#I` for one alone) and name parts, e.g. \"0,1\"", breaking: &["0", "\"\"", "\"0,\""] }, "one adapter, the best (the section is then left out of dumps)", "The adapters (`--adapters`)."),
        ],
    },
    Section {
        name: "oscillation",
        when: "",
        about: "The oscillation measure: each loop's RMS rate of change of its control over the last `window` seconds of a run.",
        setup: &[],
        keys: &[
            key("window", num(iv(Open(0.0), Unbounded, "s")), "Length of the final part of the run measured."),
            key("tolerance", nums(6, POSITIVE), "Per loop (U_x, U_y in m/s^3, f_t in N/s, tau_x..z in N m/s): above it a loop is flagged as not settling (and the flyable objective pays for the excess)."),
        ],
    },
    Section {
        name: "gains",
        when: "",
        about: "The controller `simulate` runs and the tuner holds its untuned loops at (the paper's NLPID gains of Table 5 by default). One table per loop.",
        setup: &[],
        keys: &[
            key("controller", Allowed::OneOf(controllers), "Which law the tables hold: eq. 6 (nlpid, 12 parameters per loop) or eq. 5 (lpid, 3)."),
            key("<loop>.k11", NLPID_GAIN, "NLPID: k_1 of the proportional term's k(e)."),
            key("<loop>.k12", NLPID_GAIN, "NLPID: k_2 of the proportional term's k(e)."),
            key("<loop>.k21", NLPID_GAIN, "NLPID: k_1 of the derivative term's k(e')."),
            key("<loop>.k22", NLPID_GAIN, "NLPID: k_2 of the derivative term's k(e')."),
            key("<loop>.k31", NLPID_GAIN, "NLPID: k_1 of the integral term's k(int e)."),
            key("<loop>.k32", NLPID_GAIN, "NLPID: k_2 of the integral term's k(int e)."),
            key("<loop>.mu1", NLPID_GAIN, "NLPID: mu of the proportional term, k(beta) = k1 + k2 / (1 + exp(mu beta^2))."),
            key("<loop>.mu2", NLPID_GAIN, "NLPID: mu of the derivative term."),
            key("<loop>.mu3", NLPID_GAIN, "NLPID: mu of the integral term."),
            key("<loop>.alpha1", NLPID_ALPHA, "NLPID: the proportional term's power, |e|^alpha sign(e)."),
            key("<loop>.alpha2", NLPID_ALPHA, "NLPID: the derivative term's power."),
            key("<loop>.alpha3", NLPID_ALPHA, "NLPID: the integral term's power."),
        ],
    },
    Section {
        name: "gains",
        when: "with controller = \"lpid\"",
        about: "With controller = \"lpid\": the linear PID of eq. 5, one table per loop.",
        setup: &[LPID_SETUP],
        keys: &[
            required("<loop>.kp", num(NON_NEGATIVE), "LPID: the proportional gain."),
            required("<loop>.ki", num(NON_NEGATIVE), "LPID: the integral gain."),
            required("<loop>.kd", num(NON_NEGATIVE), "LPID: the derivative gain."),
        ],
    },
    Section {
        name: "tune",
        when: "",
        about: "The tuner (`tune`): the controller and genes searched, the optimiser and its operators, the stop criteria, the evaluator. It simulates with [sim]'s step and horizon.",
        setup: &[],
        keys: &[
            key("controller", Allowed::OneOf(controllers), "The controller searched: nlpid (12 genes per loop) or lpid (3)."),
            key("loops", Allowed::Names { of: loops, distinct: true }, "Loops tuned; the others are held at [gains]."),
            key("scenarios", Allowed::Names { of: names::<Scenario>, distinct: true }, "Scenarios scored as nominal instances (a [scenarios] set replaces them; both given is an error)."),
            key("objective", Allowed::OneOf(names::<Objective>), "The score of one run: flyable (eq. 19's OPI plus the oscillation penalty), paper (eq. 19 alone), or requirements (the least [requirements] violation first, then `requirements.soft` among the candidates that meet every bound)."),
            key("oscillation_weight", num(NON_NEGATIVE), "Flyable objective: the penalty per tolerance of oscillation above [oscillation]'s tolerance."),
            key("aggregate", Allowed::OneOf(names::<Aggregate>), "How the per-instance scores make a fitness: the mean, the worst, or the CVaR tail mean."),
            key("cvar_alpha", num(iv(Open(0.0), Closed(1.0), "")), "CVaR: the fraction of worst instances averaged."),
            key("optimizer", Allowed::OneOf(names::<OptimizerKind>), "The optimiser: the paper's real-coded GA, CMA-ES with IPOP restarts, or NSGA-II on eq. 19's ITAE and USQR halves."),
            key("population", int(2.0), "GA individuals per generation (`--population` sets the chosen optimiser's own)."),
            key("generations", int(0.0), "Generations bred after the initial population (a stop criterion)."),
            key("seed", int(0.0), "Seed of the run's one ChaCha random generator."),
            key("time_budget_s", num(iv(Closed(0.0), Unbounded, "s")), "Wall-clock budget: stop before a generation that would pass it (0: none)."),
            key("max_evaluations", int(0.0), "Simulations (individuals x instances) for the run: stop before a batch that could pass it (0: none)."),
            key("stall_generations", int(0.0), "Stop after this many generations without improvement (0: never)."),
            key("stall_tolerance", num(iv(Closed(0.0), Open(1.0), "")), "An improvement must lower the best score by more than this fraction."),
            absent("target_opi", num(ANY), "no target", "Stop once the best score is at or below this."),
            key("elitism", Allowed::Rule { text: "integer in [0, tune.population - 1]", breaking: &["256"] }, "Best individuals copied unchanged into the next generation."),
            key("tournament_size", Allowed::Rule { text: "integer in [1, tune.population]", breaking: &["0", "257"] }, "Individuals drawn per tournament."),
            key("crossover", Allowed::OneOf(names::<CrossoverKind>), "Real-coded crossover: simulated binary (sbx_eta) or blend BLX-alpha (blx_alpha)."),
            key("crossover_rate", num(UNIT_CLOSED), "Probability that a pair of parents is crossed (copied otherwise)."),
            key("sbx_eta", num(NON_NEGATIVE), "SBX distribution index (larger: children nearer the parents)."),
            key("blx_alpha", num(NON_NEGATIVE), "BLX-alpha widening."),
            key("mutation", Allowed::OneOf(names::<MutationKind>), "Mutation: bounded polynomial (mutation_eta) or Gaussian (mutation_sigma)."),
            key("mutation_rate", num(UNIT_CLOSED), "Probability that each gene of a child is mutated."),
            key("mutation_sigma", num(POSITIVE), "Gaussian mutation: standard deviation as a fraction of the gene's bound width."),
            key("mutation_eta", num(NON_NEGATIVE), "Polynomial mutation distribution index."),
            key("cmaes_population", Allowed::Rule { text: "0 (4 + floor(3 ln genes)) or an integer in [2, inf)", breaking: &["1"] }, "CMA-ES population of the first restart; IPOP doubles it at each restart."),
            key("nsga2_population", int(2.0), "NSGA-II individuals per generation."),
            key("cmaes_sigma0", num(iv(Open(0.0), Closed(1.0), "")), "CMA-ES initial step size as a fraction of each gene's bound width."),
            key("cmaes_gains_sigma0", num(iv(Open(0.0), Closed(1.0), "")), "CMA-ES initial step size (fraction of each gene's bound width) when include_config_gains puts the first mean at [gains]."),
            key("cmaes_covariance", Allowed::OneOf(names::<CmaesCovariance>), "CMA-ES covariance: per-loop (one block per controller loop, each learning at its own dimension's rates) or full (one matrix over every gene)."),
            key("cmaes_step_size", Allowed::OneOf(names::<CmaesStepSize>), "CMA-ES step sizes: shared (one over every gene) or per-block (one per covariance block, each adapted at its block's dimension; pays at population 16, loses at 24 on the default case)."),
            key("cmaes_restarts", Allowed::Integer(iv(Closed(0.0), Closed(30.0), "")), "CMA-ES restarts after the first run."),
            key("cmaes_active", Allowed::Bool, "CMA-ES active covariance update (negative weights for the worst half); false: positive weights only."),
            key("cmaes_stall_restart", num(iv(Closed(0.0), Open(1.0), "")), "CMA-ES early restart: within the first 2.5 history lengths (10 + 30 n / lambda generations) of a restart, a best that improved by less than this fraction over the last history length ends it, and the next restart keeps the population; 0: off."),
            key("bounds", Allowed::Rule { text: "a table of `gene = [lo, hi]` (every tuned loop) or `loop = { gene = [lo, hi] }` (one loop); lo <= hi, finite, gains >= 0, mu and alpha > 0", breaking: &["{k11=[-1.0, 1.0]}", "{k11=[2.0, 1.0]}", "{z={k11=[-1.0, 0.0]}}", "{mu1=[0.0, 1.0]}", "{no_such_gene=[0.0, 1.0]}", "{no_such_loop={k11=[0.0, 1.0]}}"] }, "Bounds replacing the built-in ones (which bracket the paper's Tables 4-5); genes.csv in a run directory lists them all."),
            key("bounds_scale", nums(6, POSITIVE), "Per loop (x, y, z, phi, theta, psi): a factor on the built-in bounds of its gains (every k, or kp, ki, kd; not mu or alpha); `bounds` entries are taken as given. The presets set 1, 1, m/m_paper, Ix/Ix_paper, Iy/Iy_paper, Iz/Iz_paper (`quadtune-gpu info` prints them for a vehicle)."),
            key("include_config_gains", Allowed::Bool, "Put [gains] (clamped to the bounds) into the initial population (GA, NSGA-II) or make them CMA-ES's first mean (step cmaes_gains_sigma0)."),
            key("require_hurwitz", Allowed::Bool, "Give individuals whose tuned loops fail Theorem 1 (Routh-Hurwitz) the divergence penalty without simulating them."),
            key("checkpoint_every", int(0.0), "Write a checkpoint every this many generations (0: only at the end)."),
            key("population_file_every", int(0.0), "Also write population.csv every this many generations (0: only at the end and on Ctrl-C)."),
            key("margin_filter", Allowed::Integer(iv(Closed(0.0), Closed(MAX_MARGIN_FILTER as f64), "")), "With [requirements] margins set: after the run, the margins by simulation of the best this many distinct candidates, in fitness order; best-gains.toml is the first that meets the bounds, else the fitness-best (summary.json names the closest); 0: no filter."),
            key("backend", Allowed::OneOf(names::<Backend>), "Evaluator: auto (a hardware GPU, else the CPU lanes), gpu, cpu (f32 SIMD lanes) or reference (f64)."),
            key("cpu_threads", Allowed::Integer(iv(Closed(0.0), Closed(MAX_CPU_THREADS as f64), "")), "CPU evaluator threads (0: every core)."),
        ],
    },
    Section {
        name: "requirements",
        when: "",
        about: "A step-response specification: bounds on the characteristics of each stepped axis and on the rotors (hard goals of `tune.objective = \"requirements\"`, judged by `check --requirements` and `report`), and how the characteristics are measured. Each bound's violation is max(value / bound - 1, 0); a candidate meets the specification when their sum is 0. A time never reached counts as twice the larger of the horizon and the bound.",
        setup: &[],
        keys: &[
            key("rise_levels", Allowed::Rule { text: "[low, high] with 0 < low < high < 1", breaking: &["[0.0, 0.9]", "[0.9, 0.1]", "[0.1, 1.0]", "[nan, 0.9]"] }, "The fractions of the step between which the rise time runs."),
            key("settling_band", num(iv(Open(0.0), Open(1.0), "")), "The settling band, a fraction of the step: settled after the last sample outside it."),
            key("scope", Allowed::OneOf(names::<Scope>), "On a scenario set: a requirement holds on every instance (its violation is the worst instance's), or on the `tune.aggregate` of its value over the instances."),
            key("soft", Allowed::OneOf(names::<Soft>), "What the requirements objective minimises among the candidates that meet every bound: eq. 19's OPI, or the flyable objective (OPI plus the oscillation penalty)."),
            absent("<stepped>.overshoot_pct", num(iv(Open(0.0), Unbounded, "%")), "not required", "Largest overshoot, % of the step (step instances)."),
            absent("<stepped>.undershoot_pct", num(iv(Open(0.0), Unbounded, "%")), "not required", "Largest undershoot, % of the step (step instances)."),
            absent("<stepped>.settling_s", num(iv(Open(0.0), Unbounded, "s")), "not required", "Latest settling time into the band (step instances)."),
            absent("<stepped>.rise_s", num(iv(Open(0.0), Unbounded, "s")), "not required", "Longest rise time between the rise levels (step instances)."),
            absent("<stepped>.final_error", num(iv(Open(0.0), Unbounded, "m or rad")), "not required", "Largest |error| at the end of the horizon."),
            absent("<stepped>.max_error", num(iv(Open(0.0), Unbounded, "m or rad")), "not required", "Largest |error| over the run."),
            absent("<stepped>.rms_error", num(iv(Open(0.0), Unbounded, "m or rad")), "not required", "Largest RMS error over the run."),
            absent("<stepped>.max_control", num(iv(Open(0.0), Unbounded, "")), "not required", "Largest |U| of the axis' loop (U_x, U_y in m/s^2, f_t in N, tau_z in N m)."),
            absent("rotors.saturated_fraction", num(iv(Open(0.0), Closed(1.0), "")), "not required", "Largest fraction of the samples with some rotor commanded outside [0, max_speed^2] (needs rotors.enabled to be measured)."),
            absent("margins.gain_db", num(iv(Open(0.0), Unbounded, "dB")), "not required", "Least gain margin, both ways, that `check --margins` and tune's margin filter (tune.margin_filter) accept."),
            absent("margins.delay_ms", num(iv(Open(0.0), Unbounded, "ms")), "not required", "Least delay margin that `check --margins` and tune's margin filter accept (the filter needs reading.control_update = \"zoh\")."),
        ],
    },
    Section {
        name: "scenarios.sample",
        when: "",
        about: "A sampled scenario set: every instance drawn from the ranges below, each from its own ChaCha20 stream of `seed` (the same seed gives the same set; a larger count extends it).",
        setup: &[SAMPLE_COUNT, SAMPLE_SEED],
        keys: &[
            required("count", Allowed::Integer(iv(Closed(1.0), Closed(MAX_INSTANCES as f64), "")), "Number of instances."),
            required("seed", int(0.0), "Key of the set."),
            key("scenarios", Allowed::Names { of: names::<Scenario>, distinct: false }, "Instance i flies scenarios[i % len]."),
            key("step", nums(4, ANY), "Step sizes (x, y, altitude, psi; m, m, m, rad) of step instances."),
            key("mass_factor", Allowed::Span(FACTOR), "Range of the factor on the vehicle's mass."),
            key("inertia_factor", Allowed::Span(FACTOR), "Range of the factors on Ix, Iy, Iz (each drawn independently)."),
            key("arm_factor", Allowed::Span(FACTOR), "Range of the factor on the arm length."),
            key("wind_force", num(iv(Closed(0.0), Unbounded, "N")), "Largest constant wind force (magnitude uniform in [0, this], direction uniform on the sphere)."),
            key("wind_torque", num(iv(Closed(0.0), Unbounded, "N m")), "Largest constant wind torque (likewise)."),
            key("noise.<group>", num(NON_NEGATIVE), "Sensor-noise standard deviation of the group's states (m, rad, m/s, rad/s)."),
            key("initial_offset.<group>", Allowed::Span(ANY), "Range of the offset added to each initial state of the group (eq. 1's frame: z points down)."),
            absent("control_period", Allowed::Rule { text: "a whole multiple of sim.dt, s", breaking: &["0.0015", "0.0"] }, "the controller runs every step", "Controller update period of every instance."),
        ],
    },
    Section {
        name: "scenarios.sample.gust",
        when: "",
        about: "Ranges of a 1-cosine gust per sampled instance (absent: no gust); its direction is uniform on the sphere.",
        setup: &[SAMPLE_COUNT, SAMPLE_SEED, "scenarios.sample.gust={amplitude=[0.0, 1.0], start=[0.0, 1.0], length=[1.0, 2.0]}"],
        keys: &[
            required("amplitude", Allowed::Span(iv(Closed(0.0), Unbounded, "N")), "Range of the peak force."),
            required("start", Allowed::Span(iv(Closed(0.0), Unbounded, "s")), "Range of the onset."),
            required("length", Allowed::Span(iv(Open(0.0), Unbounded, "s")), "Range of the duration."),
        ],
    },
    Section {
        name: "scenarios.sample.turbulence",
        when: "",
        about: "Dryden turbulence, the same parameters for every sampled instance, each with its own realisation (absent: none). The keys are those of an instance's turbulence below.",
        setup: &[SAMPLE_COUNT, SAMPLE_SEED, "scenarios.sample.turbulence={sigma=[1.0, 1.0, 1.0], length=[10.0, 10.0, 10.0], airspeed=10.0, drag=0.1}"],
        keys: &[
            required("sigma", nums(3, iv(Closed(0.0), Unbounded, "m/s")), "RMS gust velocities sigma_u, sigma_v, sigma_w."),
            required("length", Allowed::Rule { text: "3 numbers in (0, inf) m, each at least 10 sim.dt x airspeed", breaking: &["[0.0, 0.0, 0.0]", "[0.01, 0.01, 0.01]", "[nan, nan, nan]"] }, "Scale lengths L_u, L_v, L_w."),
            required("airspeed", num(iv(Open(0.0), Unbounded, "m/s")), "Airspeed V the spectra are written for."),
            required("drag", num(iv(Closed(0.0), Unbounded, "N s/m")), "Linear drag turning gust velocity into force."),
        ],
    },
    Section {
        name: "scenarios.instances[]",
        when: "",
        about: "An explicit scenario set: one `[[scenarios.instances]]` table per instance (give this or [scenarios.sample], not both). Absent keys take the nominal instance's values.",
        setup: &["scenarios.instances=[{}]"],
        keys: &[
            key("scenario", Allowed::OneOf(names::<Scenario>), "The reference flown."),
            key("step", nums(4, ANY), "Step sizes on x, y, altitude, psi (m, m, m, rad); the step scenario only."),
            key("mass_factor", num(FACTOR), "Factor on the vehicle's mass (the controller keeps the nominal mass)."),
            key("inertia_factor", nums(3, FACTOR), "Factors on Ix, Iy, Iz."),
            key("arm_factor", num(FACTOR), "Factor on the arm length (seen by the rotor-limit stage only)."),
            key("wind_force", nums(3, iv(Unbounded, Unbounded, "N")), "Constant body-frame force added to [wind]'s."),
            key("wind_torque", nums(3, iv(Unbounded, Unbounded, "N m")), "Constant body-frame torque added to [wind]'s."),
            key("initial_offset", nums(12, ANY), "Added to the scenario's initial state (eq. 1's order and frame)."),
            key("noise", nums(12, NON_NEGATIVE), "Standard deviation of the noise on each measured state (eq. 1's order), per step; the costs score the true states."),
            absent("control_period", Allowed::Rule { text: "a whole multiple of sim.dt, s", breaking: &["0.0015", "0.0"] }, "the controller runs every step", "Controller update period (with control_update = \"zoh\")."),
            key("loop_gain", nums(6, iv(Closed(0.0), Closed(1000.0), "")), "Factor on each loop's law output (x, y, z, phi, theta, psi; 1: nominal): U_x, U_y before the attitude mixing, the altitude law before the hover feed-forward, the torques."),
            key("seed", int(0.0), "Key of the instance's random draws (noise, turbulence)."),
        ],
    },
    Section {
        name: "scenarios.instances[].gust",
        when: "",
        about: "A 1-cosine gust: amplitude/2 (1 - cos(2 pi (t - start)/length)) along direction from start to start + length (absent: none).",
        setup: &[GUST_SETUP],
        keys: &[
            required("amplitude", num(iv(Unbounded, Unbounded, "N")), "Peak force."),
            required("direction", Allowed::Rule { text: "3 finite numbers, not all 0", breaking: &["[0.0, 0.0, 0.0]", "[nan, 0.0, 0.0]"] }, "Body-frame direction (normalised when used)."),
            required("start", num(iv(Unbounded, Unbounded, "s")), "Onset."),
            required("length", num(iv(Open(0.0), Unbounded, "s")), "Duration."),
        ],
    },
    Section {
        name: "scenarios.instances[].turbulence",
        when: "",
        about: "Dryden turbulence (MIL-F-8785C) on the body axes, turned into a force by a linear drag (absent: none).",
        setup: &[TURBULENCE_SETUP],
        keys: &[
            required("sigma", nums(3, iv(Closed(0.0), Unbounded, "m/s")), "RMS gust velocities sigma_u, sigma_v, sigma_w."),
            required("length", Allowed::Rule { text: "3 numbers in (0, inf) m, each at least 10 sim.dt x airspeed", breaking: &["[0.0, 0.0, 0.0]", "[0.01, 0.01, 0.01]", "[nan, nan, nan]"] }, "Scale lengths L_u, L_v, L_w."),
            required("airspeed", num(iv(Open(0.0), Unbounded, "m/s")), "Airspeed V the spectra are written for."),
            required("drag", num(iv(Closed(0.0), Unbounded, "N s/m")), "Linear drag turning gust velocity into force."),
        ],
    },
    Section {
        name: "scenarios.instances[].delay",
        when: "with control_update = \"zoh\"",
        about: "An extra transport delay on one loop's law output (absent: none): at each controller update the loop applies the output its law computed `periods` updates before (0 before the first of them).",
        setup: &["scenarios.instances=[{delay={loop=\"x\", periods=1}}]"],
        keys: &[
            required("loop", Allowed::OneOf(loops), "The delayed loop."),
            required("periods", Allowed::Integer(iv(Closed(0.0), Closed(MAX_CONTROL_DELAY as f64), "")), "The delay in controller updates (control_period, or sim.dt without one)."),
        ],
    },
];

fn fmt_number(x: f64) -> String {
    if x == std::f64::consts::FRAC_PI_2 {
        "pi/2".into()
    } else {
        format!("{x}")
    }
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.lo, self.hi) {
            (Unbounded, Unbounded) => f.write_str("any")?,
            (lo, hi) => {
                match lo {
                    Closed(x) => write!(f, "[{}", fmt_number(x))?,
                    Open(x) => write!(f, "({}", fmt_number(x))?,
                    Unbounded => f.write_str("(-inf")?,
                }
                match hi {
                    Closed(x) => write!(f, ", {}]", fmt_number(x))?,
                    Open(x) => write!(f, ", {})", fmt_number(x))?,
                    Unbounded => f.write_str(", inf)")?,
                }
            }
        }
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

fn code_list(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl std::fmt::Display for Allowed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Allowed::Number { range, len } => {
                let what = match len {
                    0 => "number".to_string(),
                    n => format!("{n} numbers"),
                };
                match (range.lo, range.hi) {
                    (Unbounded, Unbounded) if range.unit.is_empty() => write!(f, "{what}, finite"),
                    (Unbounded, Unbounded) => write!(f, "{what}, finite, {}", range.unit),
                    _ if *len == 0 => write!(f, "number in {range}"),
                    _ => write!(f, "{what}, each in {range}"),
                }
            }
            Allowed::Span(range) => match (range.lo, range.hi) {
                (Unbounded, Unbounded) => f.write_str("[lo, hi], lo <= hi, finite"),
                _ => write!(f, "[lo, hi], lo <= hi, both in {range}"),
            },
            Allowed::Integer(range) => write!(f, "integer in {range}"),
            Allowed::Bool => f.write_str("`true` or `false`"),
            Allowed::OneOf(names) => write!(f, "one of {}", code_list(&names())),
            Allowed::Names { of, distinct: true } => {
                write!(f, "list of distinct names of {}", code_list(&of()))
            }
            Allowed::Names {
                of,
                distinct: false,
            } => {
                write!(
                    f,
                    "non-empty list of names of {} (repeats allowed)",
                    code_list(&of())
                )
            }
            Allowed::Rule { text, .. } => f.write_str(text),
        }
    }
}

/// The configuration a section's defaults are read from: [`Config::default`] with the
/// section's `setup`, as a TOML value.
pub fn section_base(section: &Section) -> Result<toml::Value, super::ConfigError> {
    let setup: Vec<String> = section.setup.iter().map(|s| s.to_string()).collect();
    let cfg = Config::default().with_overrides(&setup)?;
    Ok(toml::Value::try_from(&cfg).expect("config serialises"))
}

/// The value at a dotted path (`[]` takes an array's first element; placeholders take
/// their first name), if present.
pub fn lookup<'a>(root: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut path = path.to_string();
    for (p, names) in PLACEHOLDERS {
        path = path.replace(p, names[0]);
    }
    let mut cur = root;
    for part in path.split('.') {
        let (name, first) = match part.strip_suffix("[]") {
            Some(n) => (n, true),
            None => (part, false),
        };
        cur = cur.get(name)?;
        if first {
            cur = cur.get(0)?;
        }
    }
    Some(cur)
}

/// The concrete paths a key stands for, each with the name its placeholder took ("" without
/// one).
pub fn expand(path: &str) -> Vec<(&'static str, String)> {
    for (p, names) in PLACEHOLDERS {
        if path.contains(p) {
            return names.iter().map(|n| (*n, path.replace(p, n))).collect();
        }
    }
    vec![("", path.to_string())]
}

/// The values of `path` in `root` for which `keep(concrete path, value)` holds, as a cell:
/// one value when the key has no placeholder or every name has the same value, else one per
/// name (`x` 1.5, `y` 1.4, ...). None when no value is kept.
fn values_cell(
    root: &toml::Value,
    path: &str,
    keep: impl Fn(&str, Option<&toml::Value>) -> bool,
) -> Option<String> {
    let kept: Vec<(&str, &toml::Value)> = expand(path)
        .iter()
        .filter_map(|(name, concrete)| {
            let v = lookup(root, concrete);
            if keep(concrete, v) {
                v.map(|v| (*name, v))
            } else {
                None
            }
        })
        .collect();
    let all = expand(path).len();
    match kept.first() {
        None => None,
        Some((_, first)) if kept.len() == all && kept.iter().all(|(_, v)| v == first) => {
            Some(format!("`{first}`"))
        }
        Some(_) => Some(
            kept.iter()
                .map(|(name, v)| format!("{name} `{v}`"))
                .collect::<Vec<_>>()
                .join(", "),
        ),
    }
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The reference as markdown: one table per section, each key with its allowed values, its
/// default (from [`Config::default`]), what `builtin` (a built-in configuration file, named
/// `builtin_name`) sets where it differs, and its description.
pub fn markdown(builtin_name: &str, builtin: &Config) -> String {
    let builtin = toml::Value::try_from(builtin).expect("config serialises");
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(w, "# Configuration reference\n");
    let _ = writeln!(
        w,
        "<!-- Generated by `quadtune-gpu config-reference > docs/configuration.md` from the \
         schema (src/config/reference.rs); a test fails when this file differs. -->\n"
    );
    let _ = writeln!(
        w,
        "Every key of a configuration file (`--config FILE`), by section. Any key can also be \
         set on the command line with `--set key=value` (a TOML value; bare words are strings), \
         and `--dump-config` prints the resolved configuration. Unknown keys are errors, and a \
         value outside its allowed range is an error naming the key and the range.\n"
    );
    let _ = writeln!(
        w,
        "*Default* is the value an absent key takes. *{builtin_name}* is what that built-in \
         file sets where it differs: `tune` uses it when no `--config` is given (`simulate` \
         and `report` use configs/paper-nlpid.toml, which sets the paper's values: the \
         defaults). `<loop>` and `<axis>` stand for each of {}; `<group>` for each of {}; \
         `<stepped>` for each of {}.\n",
        code_list(PLACEHOLDERS[0].1),
        code_list(PLACEHOLDERS[2].1),
        code_list(PLACEHOLDERS[3].1)
    );
    for section in SECTIONS {
        let base = section_base(section).expect("a section's setup is a valid configuration");
        let heading = match section.name.strip_suffix("[]") {
            Some(array) => format!("[[{array}]]"),
            None => match section.name.split_once("[].") {
                Some((array, table)) => {
                    format!("[{array}.{table}] (in a [[{array}]] table)")
                }
                None => format!("[{}]", section.name),
            },
        };
        let heading = if section.when.is_empty() {
            heading
        } else {
            format!("{heading}, {}", section.when)
        };
        let _ = writeln!(w, "## {heading}\n\n{}\n", section.about);
        let _ = writeln!(
            w,
            "| Key | Allowed | Default | {builtin_name} | Description |\n|---|---|---|---|---|"
        );
        for key in section.keys {
            let path = section.path(key);
            let default = match key.default {
                DefaultValue::Schema => values_cell(&base, &path, |_, v| v.is_some())
                    .unwrap_or_else(|| panic!("{path}: no default in the schema")),
                DefaultValue::Absent(meaning) => format!("absent: {meaning}"),
                DefaultValue::Required => "required".into(),
            };
            let differs = if section.setup.is_empty() {
                values_cell(&builtin, &path, |concrete, v| {
                    v.is_some() && v != lookup(&base, concrete)
                })
                .unwrap_or_default()
            } else {
                String::new()
            };
            let _ = writeln!(
                w,
                "| `{}` | {} | {} | {} | {} |",
                key.name,
                cell(&key.allowed.to_string()),
                cell(&default),
                cell(&differs),
                cell(key.about)
            );
        }
        let _ = writeln!(w);
    }
    out
}
