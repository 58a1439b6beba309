//! The run directory: its files, atomic writes, checkpoints, the resume check and the
//! [`RunFiles`] observer that keeps the directory up to date.

use super::problem::{objectives, optimizer, scored_on, GenomeMap, State};
use crate::config::Config;
use crate::model::controller::Gains;
use crate::optim::{AnyOptimizer, AnyState, Event, Fitness, Observer, Optimizer, Snapshot};
use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Names of the run directory's files.
pub mod files {
    pub const CONFIG: &str = "config.toml";
    pub const BEST_GAINS: &str = "best-gains.toml";
    pub const HISTORY: &str = "history.csv";
    pub const POPULATION: &str = "population.csv";
    pub const GENES: &str = "genes.csv";
    pub const CHECKPOINT: &str = "checkpoint.bin";
    pub const SUMMARY: &str = "summary.json";
    /// NSGA-II runs: the front, its members' gains and its plot (`pareto.png`, `.svg`).
    pub const PARETO: &str = "pareto.csv";
    pub const PARETO_DIR: &str = "pareto";
}

/// Writes `text` to `path` through a temporary file and a rename (never half a file).
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    write_atomic_bytes(path, text.as_bytes())
}

/// [`write_atomic`] for bytes.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The first bytes of a checkpoint: the format and its version.
pub const CHECKPOINT_MAGIC: &[u8; 8] = b"QTCKPT04";

/// A run state as checkpoint bytes: the magic, then the [`Snapshot`] in postcard (f64s as
/// 8 little-endian bytes, integers as varints).
pub fn checkpoint_bytes(state: &State) -> anyhow::Result<Vec<u8>> {
    let mut out = CHECKPOINT_MAGIC.to_vec();
    postcard::to_io(&state.snapshot(), &mut out).context("checkpoint serialises")?;
    Ok(out)
}

/// The state of checkpoint bytes.
pub fn state_from_checkpoint_bytes(bytes: &[u8]) -> Result<State, CheckpointError> {
    let body = bytes
        .strip_prefix(CHECKPOINT_MAGIC.as_slice())
        .ok_or(CheckpointError::BadMagic)?;
    let snap: Snapshot<AnyState> = postcard::from_bytes(body).map_err(CheckpointError::Corrupt)?;
    Ok(State::from_snapshot(snap)?)
}

/// Checkpoint bytes that do not hold a run state.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    #[error("not a quadtune-gpu checkpoint of this version (bad magic)")]
    BadMagic,
    #[error("corrupt checkpoint")]
    Corrupt(#[source] postcard::Error),
    #[error(transparent)]
    Snapshot(#[from] crate::optim::SnapshotError),
}

/// The history as CSV.
/// The history as CSV; `constrained` (the requirements objective) adds the feasible fraction
/// of each generation and its best violation.
pub fn history_csv(state: &State, constrained: bool) -> String {
    let mut s = String::from("generation,best,mean,std,diverged,evals_per_s,elapsed_s,evaluations");
    s += if constrained {
        ",feasible,best_violation\n"
    } else {
        "\n"
    };
    for h in &state.history {
        s += &format!(
            "{},{:?},{:?},{:?},{},{:.1},{:.3},{}",
            h.generation,
            h.best,
            h.mean,
            h.std,
            h.diverged,
            h.evals_per_s,
            h.elapsed_s,
            h.total_evaluations
        );
        if constrained {
            s += &format!(",{:?},{:?}", h.feasible, h.best_infeasibility);
        }
        s.push('\n');
    }
    s
}

/// The population as CSV, best first: rank, opi (the score), diverged, then one column per
/// gene; `constrained` (the requirements objective) adds each individual's violation of
/// `[requirements]` after diverged (0: it meets them), by which the rows are ordered first.
pub fn population_csv(state: &State, names: &[String], constrained: bool) -> String {
    let (population, fitness) = (state.population(), state.fitness());
    let mut idx: Vec<usize> = (0..population.len()).collect();
    idx.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
    let mut s = format!(
        "rank,opi,diverged,{}{}\n",
        if constrained { "violation," } else { "" },
        names.join(",")
    );
    for (r, &i) in idx.iter().enumerate() {
        let genes: Vec<String> = population[i].iter().map(|g| format!("{g:?}")).collect();
        s += &format!("{},{:?},{},", r, fitness[i].value, fitness[i].diverged);
        if constrained {
            s += &format!("{:?},", fitness[i].infeasibility);
        }
        s += &genes.join(",");
        s.push('\n');
    }
    s
}

/// The gains the margin filter chose as TOML (the fitness-best when it chose none), with a
/// comment saying where they come from and what the filter found.
pub fn filtered_gains_toml(
    cfg: &Config,
    map: &GenomeMap,
    state: &State,
    filter: &super::filter::MarginFilter,
) -> String {
    let c = filter.chosen();
    if c.rank == 0 && c.genes == state.best {
        return format!("# {}\n{}", filter.message, best_gains_toml(cfg, map, state));
    }
    let scen = [scored_on(cfg)];
    let horizon = match cfg.sim.horizon {
        Some(h) => format!("{h} s"),
        None => "the paper's horizon".into(),
    };
    let mut s = format!(
        "# Gains of a quadtune-gpu tuning run (seed {}) chosen by its margin filter: \
         candidate {} of the run's best in fitness order (0: the fitness-best), score {:?}{}.\n",
        cfg.tune.seed,
        c.rank,
        c.score,
        if c.fitness.diverged {
            " (diverged)"
        } else {
            ""
        },
    );
    s += &format!("# {}\n", filter.message);
    s += &format!(
        "# {} with dt = {} s and T = {horizon}.\n\
         # Score them on the paper's 50 s step case: quadtune-gpu simulate --gains FILE\n",
        scen.join(", "),
        cfg.sim.dt,
    );
    s += &toml::to_string(&map.gains(&c.genes)).expect("gains serialise");
    s
}

/// The best gains as TOML, with a comment saying where they come from.
pub fn best_gains_toml(cfg: &Config, map: &GenomeMap, state: &State) -> String {
    let gains = map.gains(&state.best);
    let scen = [scored_on(cfg)];
    let horizon = match cfg.sim.horizon {
        Some(h) => format!("{h} s"),
        None => "the paper's horizon".into(),
    };
    let mut s = format!(
        "# Best gains of a quadtune-gpu tuning run (seed {}): score {:?}{} at generation {},\n\
         # {} with dt = {} s and T = {}.\n\
         # Score them on the paper's 50 s step case: quadtune-gpu simulate --gains FILE\n",
        cfg.tune.seed,
        state.best_fitness.value,
        if state.best_fitness.diverged {
            " (diverged)"
        } else {
            ""
        },
        state
            .history
            .iter()
            .find(|h| h.best == state.best_fitness.value)
            .map_or(state.generation, |h| h.generation),
        scen.join(", "),
        cfg.sim.dt,
        horizon,
    );
    s += &toml::to_string(&gains).expect("gains serialise");
    s
}

/// The tuned genes and their bounds as CSV.
pub fn genes_csv(map: &GenomeMap) -> String {
    let mut s = String::from("gene,lo,hi\n");
    for g in map.specs() {
        s += &format!("{},{:?},{:?}\n", g.name, g.lo, g.hi);
    }
    s
}

/// Reads a run directory's checkpoint.
pub fn load_checkpoint(dir: &Path) -> anyhow::Result<State> {
    let p = dir.join(files::CHECKPOINT);
    let bytes = std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
    state_from_checkpoint_bytes(&bytes).with_context(|| p.display().to_string())
}

/// The settings a resumed run may change: stop criteria, checkpoint interval and evaluator.
/// Anything else would make the continued run a different run.
pub fn check_resume_compatible(saved: &Config, new: &Config) -> anyhow::Result<()> {
    let mut a = saved.clone();
    let b = &new.tune;
    a.tune.generations = b.generations;
    a.tune.max_evaluations = b.max_evaluations;
    a.tune.time_budget_s = b.time_budget_s;
    a.tune.stall_generations = b.stall_generations;
    a.tune.target_opi = b.target_opi;
    a.tune.checkpoint_every = b.checkpoint_every;
    a.tune.population_file_every = b.population_file_every;
    a.tune.margin_filter = b.margin_filter;
    a.tune.backend = b.backend;
    a.tune.cpu_threads = b.cpu_threads;
    a.gpu.adapters = new.gpu.adapters.clone();
    if &a != new {
        let ta = toml::Value::try_from(&a).expect("config serialises");
        let tb = toml::Value::try_from(new).expect("config serialises");
        let mut diff = Vec::new();
        diff_paths("", &ta, &tb, &mut diff);
        anyhow::bail!(
            "cannot resume with a different configuration ({}); a resumed run may change only \
             tune.generations, max_evaluations, time_budget_s, stall_generations, target_opi, checkpoint_every, \
             population_file_every, margin_filter, backend, cpu_threads and gpu.adapters",
            diff.join(", ")
        );
    }
    Ok(())
}

fn diff_paths(prefix: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
    match (a, b) {
        (toml::Value::Table(ta), toml::Value::Table(tb)) => {
            let mut keys: Vec<&String> = ta.keys().chain(tb.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (ta.get(k), tb.get(k)) {
                    (Some(x), Some(y)) => diff_paths(&p, x, y, out),
                    (x, y) => out.push(format!(
                        "{p}: {} vs {}",
                        x.map_or("absent".into(), |v| v.to_string()),
                        y.map_or("absent".into(), |v| v.to_string())
                    )),
                }
            }
        }
        _ if a != b => out.push(format!("{prefix}: {a} in the run vs {b} now")),
        _ => {}
    }
}

/// Writes the run directory as the run goes.
pub struct RunFiles {
    dir: PathBuf,
    cfg: Config,
    map: GenomeMap,
    evaluator: String,
    optimizer: AnyOptimizer,
    written_best: Option<Fitness>,
    started: std::time::Instant,
    filter: Option<super::filter::Settings>,
    filtered: FilterSlot,
}

/// Where [`RunFiles`] leaves the margin filter's outcome for the caller.
pub type FilterSlot = Arc<Mutex<Option<super::filter::MarginFilter>>>;

impl RunFiles {
    pub fn new(dir: &Path, cfg: &Config, map: &GenomeMap, evaluator: String) -> Self {
        RunFiles {
            dir: dir.to_path_buf(),
            cfg: cfg.clone(),
            map: map.clone(),
            evaluator,
            optimizer: optimizer(cfg, map),
            written_best: None,
            started: std::time::Instant::now(),
            filter: None,
            filtered: FilterSlot::default(),
        }
    }

    /// Runs the margin filter when the run ends (before `best-gains.toml` and `summary.json`
    /// are written), leaving its outcome in `slot`.
    pub fn with_margin_filter(mut self, filter: super::filter::Settings, slot: FilterSlot) -> Self {
        self.filter = Some(filter);
        self.filtered = slot;
        self
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn checkpoint(&self, state: &State) -> anyhow::Result<()> {
        write_atomic_bytes(&self.path(files::CHECKPOINT), &checkpoint_bytes(state)?)
    }

    fn population_file(&self, state: &State) -> anyhow::Result<()> {
        write_atomic(
            &self.path(files::POPULATION),
            &population_csv(state, &self.map.names(), self.constrained()),
        )
    }

    /// `pareto.csv`, `pareto/member-NNN.toml` and the front's plot, with the paper's two
    /// controllers scored on the tuning case (CPU reference) for comparison.
    fn pareto(&self, st: &crate::optim::nsga2::Nsga2State) -> anyhow::Result<()> {
        use crate::optim::nsga2::objectives as objs;
        let front = st.front();
        let names = self.map.names();
        let mut csv = format!("member,j1,j2,opi,{}\n", names.join(","));
        let dir = self.path(files::PARETO_DIR);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let scen = [scored_on(&self.cfg)];
        for (k, &i) in front.iter().enumerate() {
            let f = &st.fitness[i];
            let j = objs(f);
            let genes: Vec<String> = st.population[i].iter().map(|g| format!("{g:?}")).collect();
            csv += &format!(
                "{k},{:?},{:?},{:?},{}\n",
                j[0],
                j[1],
                j[0] + j[1],
                genes.join(",")
            );
            let text = format!(
                "# NSGA-II front member {k} (seed {}): J1 {:?}, J2 {:?}, score {:?}: {}\n\
                 # quadtune-gpu simulate --gains FILE | report --gains FILE\n{}",
                self.cfg.tune.seed,
                j[0],
                j[1],
                f.value,
                scen.join(", "),
                toml::to_string(&self.map.gains(&st.population[i])).expect("gains serialise")
            );
            write_atomic(&dir.join(format!("member-{k:03}.toml")), &text)?;
        }
        write_atomic(&self.path(files::PARETO), &csv)?;
        // The paper's controllers on the same case, and the member with the lowest OPI.
        let physics = self.cfg.physics();
        let instances = self.cfg.instances();
        let t = &self.cfg.tune;
        let paper = |g: Gains| -> (f64, f64) {
            let halves: Vec<[f64; 2]> = instances
                .iter()
                .map(|&inst| {
                    let c = crate::sim::run::<f64>(&physics, &g.genome(), inst);
                    objectives(&physics.cost, &c.itae, &c.usqr)
                })
                .collect();
            let [j1, j2] = [0, 1].map(|h| {
                let v: Vec<f64> = halves.iter().map(|o| o[h]).collect();
                t.aggregate.of(&v, t.cvar_alpha)
            });
            (j1, j2)
        };
        let pts: Vec<(f64, f64)> = front
            .iter()
            .map(|&i| {
                let j = objs(&st.fitness[i]);
                (j[0], j[1])
            })
            .collect();
        let mut marks = vec![
            (
                "paper NLPID (Table 5)".to_string(),
                paper(crate::model::paper::nlpid_gains()),
                plotters::style::RGBColor(31, 90, 200),
            ),
            (
                "paper LPID (Table 4)".to_string(),
                paper(crate::model::paper::lpid_gains()),
                plotters::style::RGBColor(214, 39, 40),
            ),
        ];
        if let Some(&b) = front
            .iter()
            .min_by(|&&a, &&b| st.fitness[a].total_cmp(&st.fitness[b]))
        {
            let j = objs(&st.fitness[b]);
            marks.push((
                format!("lowest OPI member ({:.4})", st.fitness[b].value),
                (j[0], j[1]),
                plotters::style::RGBColor(44, 160, 44),
            ));
        }
        crate::report::plot::pareto_figure(&pts, &marks).save(&self.dir, "pareto")?;
        Ok(())
    }

    fn constrained(&self) -> bool {
        self.cfg.tune.objective == crate::config::tune_section::Objective::Requirements
    }

    /// Whether the best meets the specification, its violation, the last generation's
    /// feasible fraction, and the best's table of requirements as the f64 reference judges
    /// it (with the unmet ones named).
    fn requirements_summary(
        &self,
        state: &State,
        best: (&[f64], &Fitness),
    ) -> anyhow::Result<serde_json::Value> {
        let (genes, best) = best;
        let verdict = crate::tuning::judge(&self.cfg, &self.map.gains(genes));
        Ok(serde_json::json!({
            "feasible": best.feasible(),
            "best_violation": best.infeasibility,
            "feasible_fraction": state.history.last().map_or(0.0, |h| h.feasible),
            "first_feasible_evaluations": state
                .history
                .iter()
                .find(|h| h.feasible > 0.0)
                .map(|h| h.total_evaluations),
            "unmet": verdict.unmet(),
            "reference_violation": verdict.violation,
            "results": verdict.results,
        }))
    }

    fn best(&mut self, state: &State) -> anyhow::Result<()> {
        if self.written_best != Some(state.best_fitness) && !state.best.is_empty() {
            write_atomic(
                &self.path(files::BEST_GAINS),
                &best_gains_toml(&self.cfg, &self.map, state),
            )?;
            self.written_best = Some(state.best_fitness);
        }
        Ok(())
    }
}

impl Observer<AnyState> for RunFiles {
    fn observe(&mut self, state: &State, event: Event) -> anyhow::Result<()> {
        match event {
            Event::Started { .. } => {
                std::fs::create_dir_all(&self.dir)
                    .with_context(|| format!("cannot create {}", self.dir.display()))?;
                write_atomic(&self.path(files::CONFIG), &self.cfg.to_toml())?;
                write_atomic(&self.path(files::GENES), &genes_csv(&self.map))?;
            }
            Event::Generation => {
                write_atomic(
                    &self.path(files::HISTORY),
                    &history_csv(state, self.constrained()),
                )?;
                self.best(state)?;
                let every = self.cfg.tune.checkpoint_every;
                if every > 0 && state.generation.is_multiple_of(every) {
                    self.checkpoint(state)?;
                }
                let pop = self.cfg.tune.population_file_every;
                if pop > 0 && state.generation.is_multiple_of(pop) {
                    self.population_file(state)?;
                }
            }
            Event::Finished(reason) => {
                write_atomic(
                    &self.path(files::HISTORY),
                    &history_csv(state, self.constrained()),
                )?;
                let filtered = match &self.filter {
                    Some(f) => Some(super::filter::run(f, &self.cfg, &self.map, state)?),
                    None => None,
                };
                self.written_best = None;
                match &filtered {
                    Some(f) if !state.best.is_empty() => write_atomic(
                        &self.path(files::BEST_GAINS),
                        &filtered_gains_toml(&self.cfg, &self.map, state, f),
                    )?,
                    _ => self.best(state)?,
                }
                self.checkpoint(state)?;
                self.population_file(state)?;
                if let AnyState::Nsga2(st) = &state.opt {
                    self.pareto(st)?;
                }
                let total = state.eval_s + state.host_s;
                let summary = serde_json::json!({
                    "termination": reason,
                    "reason": reason.to_string(),
                    "optimizer": self.optimizer.name(),
                    "optimizer_stop": self.optimizer.stop(&state.opt),
                    "optimizer_state": self.optimizer.summary(&state.opt),
                    "max_evaluations": self.cfg.tune.max_evaluations,
                    "generation": state.generation,
                    "objective": self.cfg.tune.objective.name(),
                    // The fitness minimised (the OPI under the paper objective).
                    "best_score": state.best_fitness.value,
                    // Eq. 19's OPI of the best individual (its two halves, each aggregated
                    // over the instances; the aggregated OPI itself under the mean).
                    "best_opi": state.best_fitness.objectives.map_or(state.best_fitness.value, |j| j[0] + j[1]),
                    "best_diverged": state.best_fitness.diverged,
                    "evaluations": state.evaluations,
                    "elapsed_s": state.elapsed_s,
                    "invocation_wall_s": self.started.elapsed().as_secs_f64(),
                    "evaluation_s": state.eval_s,
                    "host_s": state.host_s,
                    "host_fraction": if total > 0.0 { state.host_s / total } else { 0.0 },
                    "host_s_per_generation": state.host_s / (state.generation + 1) as f64,
                    "evaluator": self.evaluator,
                    "controller": self.cfg.tune.controller.name(),
                    "genes": self.map.len(),
                    "population": state.population().len(),
                    "seed": self.cfg.tune.seed,
                });
                let mut summary = summary;
                // The candidate best-gains.toml holds.
                let kept = filtered
                    .as_ref()
                    .map(|f| f.chosen())
                    .map_or((state.best.as_slice(), &state.best_fitness), |c| {
                        (c.genes.as_slice(), &c.fitness)
                    });
                if self.constrained() {
                    summary["requirements"] = self.requirements_summary(state, kept)?;
                }
                if let Some(f) = &filtered {
                    summary["margin_filter"] = serde_json::to_value(f)?;
                }
                write_atomic(
                    &self.path(files::SUMMARY),
                    &serde_json::to_string_pretty(&summary)?,
                )?;
                if filtered.is_some() {
                    *self.filtered.lock().unwrap_or_else(|p| p.into_inner()) = filtered;
                }
            }
        }
        Ok(())
    }
}
