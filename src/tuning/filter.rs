//! The margin filter: when `[requirements] margins` sets a bound and `tune.margin_filter = K`
//! is above 0, the run's best K distinct candidates, in fitness order, have their gain and
//! delay margins found by simulation ([`crate::analysis::margins`]) after the optimiser ends,
//! and `best-gains.toml` is the first that meets the bounds. When none does, the fitness-best
//! is kept and the closest (the smallest [`margin_violation`]) is named.
//!
//! A filter, not a constraint: one candidate's margins take a few hundred runs (a passing
//! one about 130 here, a failing one up to about 300) where its score takes one, so scoring
//! every candidate's margins would multiply a run's cost by that much.
//!
//! The search ends at the bounds (multipliers up to 10^(gain_db / 20) and down to its
//! inverse, delays up to `delay_ms` in whole controller periods): a margin that meets its
//! bound shows as at the end of the range (at least the bound), and a search whose every
//! value settles in the first batch flies no more. The gain margins are searched over
//! [`MarginOptions`]' default range when only a delay bound is set; the delays are not
//! searched when only a gain bound is. The candidates fly the configuration's nominal step
//! (the `[vehicle]`, `sim.dt` and `sim.horizon` of the run, as `check --margins` does) on the
//! f64 reference when `tune.backend = "reference"`, else on the f32 lanes.

use super::problem::{GenomeMap, State};
use crate::analysis::margins::{simulated_margins, MarginBounds, MarginOptions, MarginTable};
use crate::config::Config;
use crate::evaluator::{make_evaluator, Backend, Evaluator};
use crate::field::FieldError;
use crate::instances::{MAX_CONTROL_DELAY, MAX_LOOP_GAIN};
use crate::optim::Fitness;
use crate::sim::physics::{ControlUpdate, Physics};
use serde::Serialize;

/// The filter a configuration asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Candidates checked at most (`tune.margin_filter`).
    pub candidates: usize,
    pub bounds: MarginBounds,
    /// The search that checks them.
    pub options: MarginOptions,
}

/// Relative slack on the searched range's end, so that a margin at the end of the range is
/// not read as below a bound it equals by rounding.
const END_SLACK: f64 = 1e-9;

/// The filter of `cfg`: None when no margin bound is set or `tune.margin_filter` is 0. An
/// error names the setting and its allowed range.
pub fn settings(cfg: &Config) -> Result<Option<Settings>, FieldError> {
    let bounds = cfg.requirements.margins.unwrap_or_default();
    let k = cfg.tune.margin_filter;
    if k == 0 || !bounds.any() {
        return Ok(None);
    }
    bounds.validate("requirements.margins")?;
    let physics = cfg.physics();
    let mut options = MarginOptions::default();
    if let Some(b) = bounds.gain_db {
        let most = 20.0 * MAX_LOOP_GAIN.log10();
        let hi = 10f64.powf(b / 20.0) * (1.0 + END_SLACK);
        if hi > MAX_LOOP_GAIN {
            return Err(format!(
                "requirements.margins.gain_db = {b} is outside the range tune's margin filter \
                 searches, (0, {most}) dB (multipliers up to {MAX_LOOP_GAIN}); set \
                 tune.margin_filter = 0 to tune without the filter"
            )
            .into());
        }
        options.gain_range = [1.0 / hi, hi];
    }
    options.max_delay_ms = 0.0;
    if let Some(b) = bounds.delay_ms {
        if physics.reading.control_update != ControlUpdate::Zoh {
            return Err(format!(
                "requirements.margins.delay_ms = {b} needs reading.control_update = \"zoh\" \
                 for tune's margin filter (a delay counts controller updates); set \
                 tune.margin_filter = 0 to tune without the filter"
            )
            .into());
        }
        let period = options.control_period(&physics);
        let period_ms = period * 1e3;
        let most = MAX_CONTROL_DELAY as f64 * period_ms;
        // Whole periods, at least the bound as the margin table computes a delay.
        let mut periods = (b / (period * 1e3)).ceil().max(1.0) as u64;
        while (periods as f64) * period * 1e3 < b {
            periods += 1;
        }
        if periods > MAX_CONTROL_DELAY as u64 {
            return Err(format!(
                "requirements.margins.delay_ms = {b} is outside the range tune's margin filter \
                 searches, (0, {most}] ms ({MAX_CONTROL_DELAY} controller periods of {} ms); \
                 set tune.margin_filter = 0 to tune without the filter",
                period_ms
            )
            .into());
        }
        options.max_delay_ms = periods as f64 * period * 1e3;
    }
    options.validate(&physics)?;
    Ok(Some(Settings {
        candidates: k,
        bounds,
        options,
    }))
}

/// How far a table is below the bounds: over the loops, each margin's shortfall as a
/// fraction of its bound, 1 - margin / bound clipped to [0, 1] (the gain margins up and down
/// in dB, the delay in ms), added up. 0 exactly when every bound is met.
pub fn margin_violation(bounds: &MarginBounds, t: &MarginTable) -> f64 {
    let short = |v: f64, b: f64| {
        if v >= b {
            0.0
        } else {
            (1.0 - v / b).clamp(0.0, 1.0).max(f64::MIN_POSITIVE)
        }
    };
    t.loops
        .iter()
        .map(|m| {
            let gain = bounds
                .gain_db
                .map_or(0.0, |b| short(m.gain_up_db, b) + short(-m.gain_down_db, b));
            let delay = bounds.delay_ms.map_or(0.0, |b| short(m.delay_ms, b));
            gain + delay
        })
        .sum()
}

/// One candidate the filter checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Checked {
    /// Its place among the distinct candidates in fitness order (0: the fitness-best).
    pub rank: usize,
    /// Its score and the rest of its fitness.
    pub score: f64,
    pub fitness: Fitness,
    pub genes: Vec<f64>,
    /// Whether every margin meets its bound.
    pub meets: bool,
    /// [`margin_violation`].
    pub violation: f64,
    /// Each margin below its bound, in words.
    pub below: Vec<String>,
    pub margins: MarginTable,
}

/// What the filter did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarginFilter {
    /// `tune.margin_filter`: the most candidates it would check.
    pub candidates: usize,
    pub bounds: MarginBounds,
    /// The candidates checked, in fitness order, up to the first that meets the bounds.
    pub checked: Vec<Checked>,
    /// Whether one met them.
    pub met: bool,
    /// The rank of the candidate `best-gains.toml` holds: the first that met the bounds, else
    /// the fitness-best (0).
    pub chosen: usize,
    /// When none met: the rank of the one with the smallest violation.
    pub closest: Option<usize>,
    /// Runs flown and the filter's wall time, s.
    pub simulations: usize,
    pub wall_s: f64,
    /// The evaluator that flew them.
    pub evaluator: String,
    /// The outcome in one line.
    pub message: String,
}

impl MarginFilter {
    /// The checked candidate of a rank.
    pub fn at(&self, rank: usize) -> Option<&Checked> {
        self.checked.iter().find(|c| c.rank == rank)
    }

    /// The candidate `best-gains.toml` holds.
    pub fn chosen(&self) -> &Checked {
        self.at(self.chosen)
            .expect("the chosen candidate was checked")
    }
}

/// The bounds in words ("gain >= 6 dB both ways, delay >= 20 ms").
fn bounds_text(b: &MarginBounds) -> String {
    let mut v = Vec::new();
    if let Some(g) = b.gain_db {
        v.push(format!("gain margin >= {g} dB both ways"));
    }
    if let Some(d) = b.delay_ms {
        v.push(format!("delay margin >= {d} ms"));
    }
    v.join(", ")
}

/// The run's best `k` distinct candidates in fitness order ([`Fitness::total_cmp`]): the
/// best seen and the final population.
pub fn candidates(state: &State, k: usize) -> Vec<(Vec<f64>, Fitness)> {
    let mut all: Vec<(&Vec<f64>, &Fitness)> = Vec::new();
    if !state.best.is_empty() {
        all.push((&state.best, &state.best_fitness));
    }
    all.extend(state.population().iter().zip(state.fitness()));
    // Stable: the best seen comes first among equal scores.
    all.sort_by(|a, b| a.1.total_cmp(b.1));
    let mut out: Vec<(Vec<f64>, Fitness)> = Vec::new();
    for (g, f) in all {
        if out.len() == k {
            break;
        }
        if !out.iter().any(|(h, _)| h == g) {
            out.push((g.clone(), *f));
        }
    }
    out
}

/// Checks `candidates` (fitness order) in turn until one meets the bounds, flying each on
/// `evaluator` under `physics`.
pub fn choose(
    settings: &Settings,
    physics: &Physics,
    map: &GenomeMap,
    candidates: &[(Vec<f64>, Fitness)],
    evaluator: &mut dyn Evaluator,
) -> anyhow::Result<MarginFilter> {
    anyhow::ensure!(!candidates.is_empty(), "the margin filter has no candidate");
    let started = std::time::Instant::now();
    let mut checked = Vec::new();
    let mut simulations = 0;
    for (rank, (genes, fitness)) in candidates.iter().enumerate() {
        let table = simulated_margins(physics, &map.gains(genes), evaluator, &settings.options)?;
        simulations += table.simulations;
        let below = settings.bounds.check(&table);
        let c = Checked {
            rank,
            score: fitness.value,
            fitness: *fitness,
            genes: genes.clone(),
            meets: below.is_empty(),
            violation: margin_violation(&settings.bounds, &table),
            below,
            margins: table,
        };
        let meets = c.meets;
        checked.push(c);
        if meets {
            break;
        }
    }
    let last = checked.last().expect("one was checked");
    let met = last.meets;
    let chosen = if met { last.rank } else { 0 };
    let closest = (!met).then(|| {
        checked
            .iter()
            .min_by(|a, b| a.violation.total_cmp(&b.violation))
            .map_or(0, |c| c.rank)
    });
    let want = bounds_text(&settings.bounds);
    let n = checked.len();
    let message = match (met, chosen, closest) {
        (true, 0, _) => format!(
            "margin filter: the fitness-best (score {:.6}) meets {want}",
            checked[0].score
        ),
        (true, r, _) => format!(
            "margin filter: candidate {r} of the best {n} in fitness order (score {:.6}; the \
             fitness-best scores {:.6}) is the first to meet {want}; best-gains.toml holds it",
            checked[r].score, checked[0].score
        ),
        (false, _, c) => {
            let c = &checked[c.unwrap_or(0)];
            let best = &checked[0];
            format!(
                "margin filter: none of the best {n} meets {want}: the closest is candidate \
                 {}{} (score {:.6}, margin violation {:.4}: {}); best-gains.toml keeps the \
                 fitness-best (score {:.6}, margin violation {:.4}, {} margins below their \
                 bounds)",
                c.rank,
                if c.rank == 0 {
                    " (the fitness-best)"
                } else {
                    ""
                },
                c.score,
                c.violation,
                c.below.join(", "),
                best.score,
                best.violation,
                best.below.len()
            )
        }
    };
    Ok(MarginFilter {
        candidates: settings.candidates,
        bounds: settings.bounds,
        checked,
        met,
        chosen,
        closest,
        simulations,
        wall_s: started.elapsed().as_secs_f64(),
        evaluator: evaluator.name(),
        message,
    })
}

/// The evaluator the filter flies on: the f64 reference for `tune.backend = "reference"`,
/// else the f32 lanes, on every other backend too: a few hundred runs, which do not pay for
/// opening a GPU device of their own.
pub fn evaluator(cfg: &Config) -> anyhow::Result<Box<dyn Evaluator + Send>> {
    let backend = match cfg.tune.backend {
        Backend::Reference => Backend::Reference,
        _ => Backend::Cpu,
    };
    Ok(make_evaluator(backend, cfg.tune.cpu_threads)?)
}

/// The filter on the end of a run: its best candidates from `state`.
pub fn run(
    settings: &Settings,
    cfg: &Config,
    map: &GenomeMap,
    state: &State,
) -> anyhow::Result<MarginFilter> {
    let started = std::time::Instant::now();
    let mut ev = evaluator(cfg)?;
    let mut f = choose(
        settings,
        &cfg.physics(),
        map,
        &candidates(state, settings.candidates),
        ev.as_mut(),
    )?;
    f.wall_s = started.elapsed().as_secs_f64();
    Ok(f)
}
