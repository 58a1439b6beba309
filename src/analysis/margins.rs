//! Stability margins by simulation, loop at a time, for any controller (NLPID or LPID): the
//! closed loop flown with one loop's law output multiplied or delayed
//! ([`Instance::loop_gain`], [`Instance::delay`]), judged by whether it still settles.
//!
//! - gain margins: the largest and the smallest multiplier on the loop's output for which the
//!   closed loop still settles (`gain_up` >= 1 >= `gain_down`);
//! - delay margin: the longest extra delay on the loop's output, in whole controller periods,
//!   for which it still settles.
//!
//! "Still settles" is [`SettleCriterion`]: the run stays inside the divergence bounds and, in
//! every loop, the error's spread (max e - min e per window of the run's second half,
//! [`crate::sim::envelope`]) in the last window is at most `floor` times the step size, or
//! the four windows' spreads fall by a fitted ratio per window (least squares on their
//! logarithms) of at most `decay` and the last is no larger than the largest middle one. A
//! slowly decaying oscillation settles; a sustained one (a limit cycle) or a growing one does
//! not, unless it stays within the floor; neither does an oscillation that grows again after
//! the step's transient.
//!
//! The search: for each loop and each of the three margins an interval between a settling
//! value (1, or no delay) and the end of the searched range. The first batch flies the
//! nominal loop and `candidates` values spread over each of the 18 intervals (a multiplier
//! log-spaced, a delay in whole periods); the first value that fails, counted from the
//! nominal side, ends its interval and the value before it starts it. Each further round
//! flies `candidates` values inside every interval left, so the interval shrinks by
//! `candidates + 1` per batch; a margin is the last value seen to settle (the end of the range,
//! flagged, when every value settled). Every candidate is one [`Instance`] of one batch, on
//! any [`Evaluator`] that gives the error envelope (the f64 reference, the f32 lanes, and the
//! GPU kernel, which computes it for batches with loop gains or delays, as these are).

use crate::evaluator::{EvalError, Evaluator};
use crate::field::FieldError;
use crate::instances::{ControlDelay, ControlLoop, Instance, MAX_CONTROL_DELAY, MAX_LOOP_GAIN};
use crate::model::controller::{Gains, LOOPS};
use crate::model::scenario::Scenario;
use crate::sim::envelope::{Envelope, ENVELOPE_WINDOWS};
use crate::sim::physics::{ControlUpdate, Physics};
use crate::sim::RunCosts;
use serde::{Deserialize, Serialize};

/// When a run still settles (see the module's text).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleCriterion {
    /// The largest fitted ratio of one window's spread to the one before (the exponential
    /// of the least-squares slope of ln spread over the four windows) that still counts as
    /// a decay, in (0, 1).
    pub decay: f64,
    /// A last window's spread at or below this fraction of the instance's step size counts
    /// as settled whatever the decay, in [0, 1): a residual oscillation well inside a
    /// settling band, and the floor of f32 rounding.
    pub floor: f64,
}

impl Default for SettleCriterion {
    fn default() -> Self {
        SettleCriterion {
            decay: 0.98,
            floor: 0.01,
        }
    }
}

/// The exponential of the least-squares slope of ln s over the window index: the fitted ratio
/// of one window's spread to the one before (NaN unless every spread is positive and finite).
pub fn fitted_decay(s: &[f64; ENVELOPE_WINDOWS]) -> f64 {
    let n = ENVELOPE_WINDOWS as f64;
    let mid = (n - 1.0) / 2.0;
    let mean = s.iter().map(|v| v.ln()).sum::<f64>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for (w, v) in s.iter().enumerate() {
        let d = w as f64 - mid;
        num += d * (v.ln() - mean);
        den += d * d;
    }
    (num / den).exp()
}

/// The step size of an instance: the largest change of the step's references x, y,
/// altitude (m) and psi (rad) from the start; None for a trajectory scenario.
pub fn step_size(instance: &Instance) -> Option<f64> {
    use crate::model::idx;
    if instance.scenario != Scenario::Step {
        return None;
    }
    let o = &instance.initial_offset;
    let [x, y, alt, psi] = instance.step;
    // The offset's z points down: the altitude starts at -z.
    let changes = [
        x - o[idx::X],
        y - o[idx::Y],
        alt + o[idx::Z],
        psi - o[idx::PSI],
    ];
    Some(changes.iter().fold(0.0f64, |a, c| a.max(c.abs())))
}

impl SettleCriterion {
    /// `prefix` names the settings in the messages (e.g. "margins").
    pub fn validate(&self, prefix: &str) -> Result<(), FieldError> {
        if !(self.decay.is_finite() && self.decay > 0.0 && self.decay < 1.0) {
            return Err(format!(
                "{prefix}.decay = {} is outside the allowed range (0, 1)",
                self.decay
            )
            .into());
        }
        if !(self.floor.is_finite() && self.floor >= 0.0 && self.floor < 1.0) {
            return Err(format!(
                "{prefix}.floor = {} is outside the allowed range [0, 1) (a fraction of the \
                 step size)",
                self.floor
            )
            .into());
        }
        Ok(())
    }

    /// Whether one loop's window spreads (first window first) settle after a step of
    /// `step` (m or rad; see [`step_size`]).
    pub fn spreads_settle(&self, s: &[f64; ENVELOPE_WINDOWS], step: f64) -> bool {
        let last = s[ENVELOPE_WINDOWS - 1];
        if !s.iter().all(|v| v.is_finite()) {
            return false;
        }
        if last <= self.floor * step {
            return true;
        }
        // Above the floor, a window with no spread before it means a growth from rest.
        if s.iter().any(|&v| v <= 0.0) {
            return false;
        }
        let middle = s[1..ENVELOPE_WINDOWS - 1]
            .iter()
            .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        fitted_decay(s) <= self.decay && last <= middle
    }

    /// Whether every loop of an envelope settles after a step of `step`.
    pub fn envelope_settles(&self, e: &Envelope, step: f64) -> bool {
        (0..6).all(|l| self.spreads_settle(&e.spreads(l), step))
    }

    /// Whether a run of `instance` settles: not diverged, and its envelope settles. None when
    /// the run carries no envelope (a GPU batch without loop gains or delays) or the instance is
    /// not a step.
    pub fn settles(&self, c: &RunCosts, instance: &Instance) -> Option<bool> {
        let e = c.envelope.as_ref()?;
        let step = step_size(instance)?;
        Some(!c.diverged && self.envelope_settles(e, step))
    }

    /// The criterion in words (report.json's "criterion").
    pub fn describe(&self) -> String {
        format!(
            "settles: inside the divergence bounds, and in every loop the error's spread \
             (max e - min e) over the last quarter of the run's second half is at most {} x \
             the step size, or the spreads of the four quarters fall by a fitted ratio of at \
             most {} per quarter (least squares on their logarithms) and the last is no \
             larger than the largest of the two middle ones",
            self.floor, self.decay
        )
    }
}

/// How the margins are searched.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarginOptions {
    /// The multipliers searched, [low, high] with low < 1 < high.
    pub gain_range: [f64; 2],
    /// The longest delay searched, ms (whole controller periods below it).
    pub max_delay_ms: f64,
    /// Batches (the first included): each shrinks every interval by `candidates + 1`.
    pub rounds: u32,
    /// Values flown per interval and batch.
    pub candidates: u32,
    pub criterion: SettleCriterion,
    /// The instance every candidate perturbs (the nominal step by default); it must not
    /// itself set `loop_gain` or `delay`.
    pub instance: Instance,
}

impl Default for MarginOptions {
    fn default() -> Self {
        MarginOptions {
            gain_range: [0.1, 10.0],
            max_delay_ms: 1000.0,
            rounds: 3,
            candidates: 7,
            criterion: SettleCriterion::default(),
            instance: Instance::default(),
        }
    }
}

/// Most rounds and candidates per interval.
pub const MAX_ROUNDS: u32 = 12;
pub const MAX_CANDIDATES: u32 = 64;

impl MarginOptions {
    /// The controller period, s, of the base instance under `physics`.
    pub fn control_period(&self, physics: &Physics) -> f64 {
        self.instance.control_stride(physics.sim.dt) as f64 * physics.sim.dt
    }

    /// The longest delay searched, in controller periods.
    pub fn max_delay_periods(&self, physics: &Physics) -> u32 {
        let p = self.control_period(physics) * 1e3;
        // The small slack keeps a whole multiple (20 ms at 2 ms) whole.
        ((self.max_delay_ms / p) * (1.0 + 1e-12)).floor() as u32
    }

    /// Checks every option; the error names the option (prefix `margins`) and its range.
    pub fn validate(&self, physics: &Physics) -> Result<(), FieldError> {
        let [lo, hi] = self.gain_range;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < 1.0 && 1.0 < hi) {
            return Err(format!(
                "margins.gain_range = [{lo}, {hi}] must bracket 1: 0 < low < 1 < high"
            )
            .into());
        }
        if hi > MAX_LOOP_GAIN {
            return Err(format!(
                "margins.gain_range high = {hi} is outside the allowed range (1, {MAX_LOOP_GAIN}]"
            )
            .into());
        }
        let period_ms = self.control_period(physics) * 1e3;
        let most = MAX_CONTROL_DELAY as f64 * period_ms;
        if !(self.max_delay_ms.is_finite()
            && self.max_delay_ms >= 0.0
            && self.max_delay_ms <= most * (1.0 + 1e-12))
        {
            return Err(format!(
                "margins.max_delay_ms = {} is outside the allowed range [0, {most}] ms \
                 ({MAX_CONTROL_DELAY} controller periods of {period_ms} ms)",
                self.max_delay_ms
            )
            .into());
        }
        if !(1..=MAX_ROUNDS).contains(&self.rounds) {
            return Err(format!(
                "margins.rounds = {} is outside the allowed range [1, {MAX_ROUNDS}]",
                self.rounds
            )
            .into());
        }
        if !(1..=MAX_CANDIDATES).contains(&self.candidates) {
            return Err(format!(
                "margins.candidates = {} is outside the allowed range [1, {MAX_CANDIDATES}]",
                self.candidates
            )
            .into());
        }
        self.criterion.validate("margins")?;
        match step_size(&self.instance) {
            None => {
                return Err(format!(
                    "margins.instance.scenario = {}: the margins fly the step scenario \
                     (the settle criterion's floor is a fraction of its step size)",
                    format!("{:?}", self.instance.scenario).to_lowercase()
                )
                .into())
            }
            Some(s) if !(s > 0.0 && s.is_finite()) => {
                return Err(format!(
                    "margins.instance.step = {:?} changes no reference: at least one step \
                     must be nonzero (the settle criterion's floor is a fraction of it)",
                    self.instance.step
                )
                .into())
            }
            Some(_) => {}
        }
        if self.instance.perturbs_loops() {
            return Err(
                "margins.instance sets loop_gain or delay: the search sets them itself".into(),
            );
        }
        self.instance.validate("margins.instance", physics.sim.dt)?;
        if self.max_delay_ms > 0.0 && physics.reading.control_update != ControlUpdate::Zoh {
            return Err(
                "margins.max_delay_ms > 0 needs reading.control_update = \"zoh\" (a delay \
                 counts controller updates); set it to 0 for the gain margins alone"
                    .into(),
            );
        }
        Ok(())
    }
}

/// One loop's margins.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopMargin {
    /// The loop's name (x, y, z, phi, theta, psi).
    #[serde(rename = "loop")]
    pub name: &'static str,
    /// The largest multiplier seen to settle (>= 1).
    pub gain_up: f64,
    /// The smallest multiplier seen to settle (<= 1).
    pub gain_down: f64,
    /// 20 log10 of each (>= 0 and <= 0).
    pub gain_up_db: f64,
    pub gain_down_db: f64,
    /// The longest extra delay seen to settle, ms.
    pub delay_ms: f64,
    /// Whether each is the end of the searched range (every value there settled: the
    /// margin is at least this).
    pub gain_up_at_limit: bool,
    pub gain_down_at_limit: bool,
    pub delay_at_limit: bool,
}

/// The margins of the six loops of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarginTable {
    pub loops: Vec<LoopMargin>,
    /// Whether the nominal loop settles (when not, every margin is 1 / 1 / 0 ms).
    pub nominal_settles: bool,
    /// The criterion in words.
    pub criterion: String,
    /// The controller period a delay counts, ms.
    pub control_period_ms: f64,
    /// Runs flown and batches.
    pub simulations: usize,
    pub batches: usize,
}

/// Margin requirements: each absent bound is not checked.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarginBounds {
    /// Least gain margin, dB, both ways: gain_up_db >= this and gain_down_db <= -this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_db: Option<f64>,
    /// Least delay margin, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<f64>,
}

impl MarginBounds {
    /// `prefix` names the bounds in the messages.
    pub fn validate(&self, prefix: &str) -> Result<(), FieldError> {
        for (name, v) in [("gain_db", self.gain_db), ("delay_ms", self.delay_ms)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!(
                        "{prefix}.{name} = {v} is outside the allowed range (0, inf), finite"
                    )
                    .into());
                }
            }
        }
        Ok(())
    }

    /// Each margin below its bound, in words (empty: every bound met).
    pub fn check(&self, t: &MarginTable) -> Vec<String> {
        let mut out = Vec::new();
        for m in &t.loops {
            if let Some(b) = self.gain_db {
                if m.gain_up_db < b {
                    out.push(format!(
                        "{}: gain margin up {:.2} dB < {b} dB",
                        m.name, m.gain_up_db
                    ));
                }
                if -m.gain_down_db < b {
                    out.push(format!(
                        "{}: gain margin down {:.2} dB > -{b} dB",
                        m.name, m.gain_down_db
                    ));
                }
            }
            if let Some(b) = self.delay_ms {
                if m.delay_ms < b {
                    out.push(format!(
                        "{}: delay margin {} ms < {b} ms",
                        m.name, m.delay_ms
                    ));
                }
            }
        }
        out
    }

    /// Whether some bound is set.
    pub fn any(&self) -> bool {
        self.gain_db.is_some() || self.delay_ms.is_some()
    }
}

/// Why margins could not be found.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MarginError {
    /// An option out of range (the message names it and its range).
    #[error("{0}")]
    Option(FieldError),
    /// The evaluator failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// The evaluator's results carry no error envelope.
    #[error(
        "the {evaluator} evaluator gave no error envelope, which margins need: use the cpu, \
         reference or gpu backend"
    )]
    NoEnvelope { evaluator: String },
}

/// Which margin an interval searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Up,
    Down,
    Delay,
}

/// One margin's search: `ok` settles, `fail` (when known) does not; values are ln(multiplier)
/// or delay periods.
#[derive(Debug, Clone, Copy)]
struct Interval {
    l: usize,
    kind: Kind,
    ok: f64,
    fail: Option<f64>,
    /// The end of the range (round 0 spreads its candidates up to it).
    end: f64,
}

impl Interval {
    /// This round's candidate values (none when the interval cannot shrink).
    fn candidates(&self, k: u32, first: bool) -> Vec<f64> {
        let (a, b) = match (first, self.fail) {
            (true, _) => (self.ok, self.end),
            (false, Some(f)) => (self.ok, f),
            (false, None) => return Vec::new(),
        };
        if a == b {
            return Vec::new();
        }
        // Round 0: k values up to the range's end; later: k inside the interval.
        let n = if first { k } else { k + 1 };
        let mut v: Vec<f64> = (1..=k).map(|j| a + (b - a) * j as f64 / n as f64).collect();
        if self.kind == Kind::Delay {
            v = v.into_iter().map(f64::round).collect();
            v.dedup();
            v.retain(|&d| d != a && (first || d != b));
        }
        v
    }

    /// The instance of a candidate value.
    fn instance(&self, base: &Instance, v: f64) -> Instance {
        let mut i = *base;
        match self.kind {
            Kind::Up | Kind::Down => i.loop_gain[self.l] = v.exp(),
            Kind::Delay => {
                i.delay = Some(ControlDelay {
                    control_loop: ControlLoop::ALL[self.l],
                    periods: v as u32,
                })
            }
        }
        i
    }

    /// Narrows to the first failing value (from the nominal side) and the one before it.
    fn update(&mut self, values: &[f64], settles: &[bool]) {
        for (&v, &s) in values.iter().zip(settles) {
            if s {
                self.ok = v;
            } else {
                self.fail = Some(v);
                return;
            }
        }
    }
}

/// The gain and delay margins of every loop of `gains` (see the module's text), flown on
/// `evaluator` under `physics`.
pub fn simulated_margins(
    physics: &Physics,
    gains: &Gains,
    evaluator: &mut dyn Evaluator,
    options: &MarginOptions,
) -> Result<MarginTable, MarginError> {
    physics
        .validate()
        .map_err(|e| MarginError::Eval(EvalError::Config(e)))?;
    gains
        .validate()
        .map_err(|e| MarginError::Eval(EvalError::Config(e)))?;
    options.validate(physics).map_err(MarginError::Option)?;
    let genome = [gains.genome()];
    let c = &options.criterion;
    let settles_all = |costs: &[RunCosts], ev: &dyn Evaluator| {
        costs
            .iter()
            .map(|r| c.settles(r, &options.instance))
            .collect::<Option<Vec<bool>>>()
            .ok_or_else(|| MarginError::NoEnvelope {
                evaluator: ev.name(),
            })
    };
    let [lo, hi] = options.gain_range;
    let max_delay = options.max_delay_periods(physics);
    let mut intervals = Vec::new();
    for l in 0..6 {
        for (kind, end) in [
            (Kind::Up, hi.ln()),
            (Kind::Down, lo.ln()),
            (Kind::Delay, max_delay as f64),
        ] {
            intervals.push(Interval {
                l,
                kind,
                ok: 0.0,
                fail: None,
                end,
            });
        }
    }
    let (mut simulations, mut batches) = (0, 0);
    let mut nominal_settles = true;
    for round in 0..options.rounds {
        let first = round == 0;
        // The gain candidates first (one lane group), then each loop's delays.
        let values: Vec<Vec<f64>> = intervals
            .iter()
            .map(|iv| iv.candidates(options.candidates, first))
            .collect();
        let mut order: Vec<usize> = (0..intervals.len()).collect();
        order.sort_by_key(|&i| (intervals[i].kind == Kind::Delay, intervals[i].l));
        let mut batch: Vec<Instance> = Vec::new();
        if first {
            batch.push(options.instance);
        }
        let mut at: Vec<(usize, usize)> = vec![(0, 0); intervals.len()];
        for &i in &order {
            let start = batch.len();
            batch.extend(
                values[i]
                    .iter()
                    .map(|&v| intervals[i].instance(&options.instance, v)),
            );
            at[i] = (start, batch.len());
        }
        if batch.is_empty() {
            break;
        }
        let costs = evaluator.evaluate(physics, &genome, &batch)?;
        simulations += batch.len();
        batches += 1;
        let settles = settles_all(&costs, evaluator)?;
        if first && !settles[0] {
            nominal_settles = false;
            break;
        }
        for (i, iv) in intervals.iter_mut().enumerate() {
            let (s, e) = at[i];
            iv.update(&values[i], &settles[s..e]);
        }
    }
    let period = options.control_period(physics);
    let loops = (0..6)
        .map(|l| {
            let get = |k: Kind| {
                intervals
                    .iter()
                    .find(|iv| iv.l == l && iv.kind == k)
                    .copied()
                    .expect("three intervals per loop")
            };
            let (up, down, delay) = (get(Kind::Up), get(Kind::Down), get(Kind::Delay));
            let limit = |iv: &Interval| nominal_settles && iv.fail.is_none();
            let value = |iv: &Interval| if nominal_settles { iv.ok } else { 0.0 };
            LoopMargin {
                name: LOOPS[l],
                gain_up: value(&up).exp(),
                gain_down: value(&down).exp(),
                gain_up_db: 20.0 * value(&up) / std::f64::consts::LN_10,
                gain_down_db: 20.0 * value(&down) / std::f64::consts::LN_10,
                delay_ms: value(&delay) * period * 1e3,
                gain_up_at_limit: limit(&up),
                gain_down_at_limit: limit(&down),
                delay_at_limit: limit(&delay) || max_delay == 0,
            }
        })
        .collect();
    Ok(MarginTable {
        loops,
        nominal_settles,
        criterion: c.describe(),
        control_period_ms: period * 1e3,
        simulations,
        batches,
    })
}

/// The table as text: per loop the gain margins as factors and dB and the delay margin
/// (">=" marks the end of the searched range).
pub fn margin_text(t: &MarginTable) -> String {
    let mut s = String::new();
    if !t.nominal_settles {
        s += "the nominal loop does not settle: no margins\n";
    }
    s += &format!(
        "{:<6} {:>10} {:>10} {:>10} {:>10} {:>11}\n",
        "loop", "gain up", "dB", "gain down", "dB", "delay ms"
    );
    let ge = |limit: bool| if limit { ">=" } else { "" };
    let le = |limit: bool| if limit { "<=" } else { "" };
    for m in &t.loops {
        s += &format!(
            "{:<6} {:>10} {:>10} {:>10} {:>10} {:>11}\n",
            m.name,
            format!("{}{:.3}", ge(m.gain_up_at_limit), m.gain_up),
            format!("{}{:.2}", ge(m.gain_up_at_limit), m.gain_up_db),
            format!("{}{:.3}", le(m.gain_down_at_limit), m.gain_down),
            format!("{}{:.2}", le(m.gain_down_at_limit), m.gain_down_db),
            format!("{}{:.1}", ge(m.delay_at_limit), m.delay_ms),
        );
    }
    s += &format!(
        "{} runs in {} batches; delays in controller periods of {} ms; {}\n",
        t.simulations, t.batches, t.control_period_ms, t.criterion
    );
    s
}
