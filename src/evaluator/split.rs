//! One batch over several evaluators at once: each part scores a contiguous share of the
//! genomes, in proportion to the throughput it showed on the previous batch, and the parts
//! run concurrently. Every genome's result depends on that genome alone, so the results are
//! those of one evaluator of the same kind, in the batch's order.
//!
//! Its main use is several GPU adapters in one process ([`SplitEvaluator::on_adapters`],
//! `--adapters`), each with its own device and queue; any [`Evaluator`] can be a part.

use super::{check_inputs, EvalError, Evaluator, Genome, GpuEvaluator, GpuOptions};
use crate::field::FieldError;
use crate::gpu::select::{open_adapters, AdapterSelection, SelectError};
use crate::gpu::AdapterPolicy;
use crate::instances::Instance;
use crate::sim::physics::Physics;
use crate::sim::RunCosts;
use std::sync::Arc;
use std::time::Instant;

/// One part: its label (what errors and reports call it), its evaluator, and the throughput
/// it showed when it last ran.
struct Part {
    label: String,
    evaluator: Box<dyn Evaluator + Send>,
    /// Genome-runs (genome x scenario instance) per second on the last batch it scored.
    rate: Option<f64>,
}

/// What one part did in the last batch.
#[derive(Debug, Clone, PartialEq)]
pub struct PartRun {
    pub label: String,
    /// Genomes it scored (0: it sat the batch out).
    pub genomes: usize,
    /// Wall time of its share, s (`None` when it had none).
    pub seconds: Option<f64>,
}

/// Scores each batch on several evaluators at once, split by measured throughput.
pub struct SplitEvaluator {
    parts: Vec<Part>,
    last: Vec<PartRun>,
}

impl SplitEvaluator {
    /// Over these `(label, evaluator)` parts (at least one). The first batch is split evenly;
    /// every later one by the throughput each part showed on the batch before.
    pub fn new(parts: Vec<(String, Box<dyn Evaluator + Send>)>) -> Result<Self, EvalError> {
        if parts.is_empty() {
            return Err(EvalError::Option(FieldError(
                "a split evaluator needs at least one part (0 given)".into(),
            )));
        }
        Ok(SplitEvaluator {
            parts: parts
                .into_iter()
                .map(|(label, evaluator)| Part {
                    label,
                    evaluator,
                    rate: None,
                })
                .collect(),
            last: Vec::new(),
        })
    }

    /// A GPU evaluator per adapter the selection picks (one context, device and queue each),
    /// with the same options.
    pub fn on_adapters(
        selection: &AdapterSelection,
        policy: AdapterPolicy,
        options: GpuOptions,
    ) -> Result<Self, EvalError> {
        let chosen = open_adapters(selection, policy).map_err(select_error)?;
        let mut parts: Vec<(String, Box<dyn Evaluator + Send>)> = Vec::new();
        for (k, c) in chosen.into_iter().enumerate() {
            let label = format!("{} [part {k}]", c.label());
            let ev = GpuEvaluator::new(Arc::new(c.context), options)?;
            parts.push((label, Box::new(ev)));
        }
        Self::new(parts)
    }

    /// The one part's evaluator when there is one part (nothing to split), else `self`.
    pub fn into_single(mut self) -> Result<Box<dyn Evaluator + Send>, Self> {
        if self.parts.len() == 1 {
            Ok(self.parts.pop().expect("one part").evaluator)
        } else {
            Err(self)
        }
    }

    /// How many parts share a batch.
    pub fn len(&self) -> usize {
        self.parts.len()
    }

    /// Always false: a split evaluator has at least one part.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// The parts' labels, in order.
    pub fn labels(&self) -> Vec<String> {
        self.parts.iter().map(|p| p.label.clone()).collect()
    }

    /// Each part's throughput on the last batch it scored, genome-runs per second (`None`
    /// before it first ran).
    pub fn rates(&self) -> Vec<Option<f64>> {
        self.parts.iter().map(|p| p.rate).collect()
    }

    /// Sets the throughputs the next batch is split by, as if measured (tests of the split
    /// without timings; `None`: not measured). Fails unless there is one entry per part.
    #[cfg(feature = "testing")]
    pub fn set_rates(&mut self, rates: &[Option<f64>]) -> Result<(), EvalError> {
        if rates.len() != self.parts.len() {
            return Err(EvalError::Option(FieldError(format!(
                "{} rates for {} parts",
                rates.len(),
                self.parts.len()
            ))));
        }
        for (p, &r) in self.parts.iter_mut().zip(rates) {
            p.rate = r;
        }
        Ok(())
    }

    /// What each part did in the last batch (empty before the first).
    pub fn last_split(&self) -> &[PartRun] {
        &self.last
    }

    /// The weights the next batch is split by: each part's last throughput; a part not yet
    /// measured counts as the mean of those that are (all unmeasured: equal weights).
    pub fn weights(&self) -> Vec<f64> {
        let measured: Vec<f64> = self.parts.iter().filter_map(|p| p.rate).collect();
        let fill = if measured.is_empty() {
            1.0
        } else {
            measured.iter().sum::<f64>() / measured.len() as f64
        };
        self.parts.iter().map(|p| p.rate.unwrap_or(fill)).collect()
    }
}

/// How many of `n` genomes each part scores, in proportion to `weights` (largest remainder:
/// each part gets the floor of its exact share, the rest go one each to the largest
/// fractions, ties to the earlier part). When there are at least as many genomes as parts,
/// every part gets at least one (taken from the largest share), so every part's throughput is
/// measured again on every batch. Weights that are not finite and positive count as the mean
/// of those that are (all of them: equal shares). The shares sum to `n`.
pub fn shares(n: usize, weights: &[f64]) -> Vec<usize> {
    let k = weights.len();
    if k == 0 {
        return Vec::new();
    }
    let ok: Vec<f64> = weights
        .iter()
        .copied()
        .filter(|w| w.is_finite() && *w > 0.0)
        .collect();
    let fill = if ok.is_empty() {
        1.0
    } else {
        ok.iter().sum::<f64>() / ok.len() as f64
    };
    let w: Vec<f64> = weights
        .iter()
        .map(|&x| if x.is_finite() && x > 0.0 { x } else { fill })
        .collect();
    let total: f64 = w.iter().sum();
    let exact: Vec<f64> = w.iter().map(|x| n as f64 * x / total).collect();
    let mut out: Vec<usize> = exact.iter().map(|e| (e.floor() as usize).min(n)).collect();
    let assigned: usize = out.iter().sum();
    if assigned > n {
        // Rounding above n (only by float error): trim from the largest shares.
        for _ in 0..assigned - n {
            let i = argmax(&out);
            out[i] -= 1;
        }
    } else {
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&a, &b| {
            let (fa, fb) = (exact[a] - out[a] as f64, exact[b] - out[b] as f64);
            fb.total_cmp(&fa).then(a.cmp(&b))
        });
        for &i in order.iter().cycle().take(n - assigned) {
            out[i] += 1;
        }
    }
    if n >= k {
        for i in 0..k {
            if out[i] == 0 {
                let j = argmax(&out);
                out[j] -= 1;
                out[i] = 1;
            }
        }
    }
    out
}

/// The index of the largest value (the first of equals).
fn argmax(v: &[usize]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// A selection error as an evaluation error: the selection's faults are the caller's input,
/// a missing adapter or device is the device's.
fn select_error(e: SelectError) -> EvalError {
    match e {
        SelectError::Context(c) => EvalError::Gpu(c.into()),
        other => EvalError::Option(FieldError(other.to_string())),
    }
}

impl Evaluator for SplitEvaluator {
    fn name(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| p.evaluator.name()).collect();
        if names.iter().all(|n| *n == names[0]) {
            format!("{} x{}", names[0], names.len())
        } else {
            names.join(" + ")
        }
    }

    fn evaluate(
        &mut self,
        physics: &Physics,
        genomes: &[Genome],
        instances: &[Instance],
    ) -> Result<Vec<RunCosts>, EvalError> {
        // The shared checks on the whole batch, so that their messages number the genomes
        // as the caller does.
        check_inputs(physics, genomes, instances)?;
        let counts = shares(genomes.len(), &self.weights());
        let mut ranges = Vec::with_capacity(counts.len());
        let mut start = 0;
        for &c in &counts {
            ranges.push(start..start + c);
            start += c;
        }
        let ns = instances.len();
        type Outcome = Option<(Result<Vec<RunCosts>, EvalError>, f64)>;
        let outcomes: Vec<Outcome> = std::thread::scope(|s| {
            let handles: Vec<_> = self
                .parts
                .iter_mut()
                .zip(&ranges)
                .map(|(part, r)| {
                    let batch = &genomes[r.clone()];
                    (!batch.is_empty()).then(|| {
                        s.spawn(move || {
                            let t0 = Instant::now();
                            let res = part.evaluator.evaluate(physics, batch, instances);
                            (res, t0.elapsed().as_secs_f64())
                        })
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.map(|h| match h.join() {
                        Ok(v) => v,
                        Err(panic) => std::panic::resume_unwind(panic),
                    })
                })
                .collect()
        });
        let mut out = Vec::with_capacity(genomes.len() * ns);
        let mut first_error = None;
        self.last = Vec::with_capacity(self.parts.len());
        for ((part, r), outcome) in self.parts.iter_mut().zip(ranges).zip(outcomes) {
            let genomes_here = r.len();
            let seconds = outcome.as_ref().map(|(_, t)| *t);
            self.last.push(PartRun {
                label: part.label.clone(),
                genomes: genomes_here,
                seconds,
            });
            let Some((res, t)) = outcome else { continue };
            let wrap = |source: EvalError| EvalError::Part {
                part: part.label.clone(),
                first: r.start,
                end: r.end,
                source: Box::new(source),
            };
            match res {
                Ok(costs) if costs.len() == genomes_here * ns => {
                    part.rate = Some((genomes_here * ns) as f64 / t.max(1e-9));
                    if first_error.is_none() {
                        out.extend(costs);
                    }
                }
                Ok(costs) => {
                    first_error.get_or_insert(wrap(EvalError::PartResultCount {
                        expected: genomes_here * ns,
                        got: costs.len(),
                    }));
                }
                Err(e) => {
                    first_error.get_or_insert(wrap(e));
                }
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(out),
        }
    }
}
