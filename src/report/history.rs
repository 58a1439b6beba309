//! A tolerant reader of a tuning run's `history.csv` (one row per GA generation).
//!
//! Expected columns: `generation,best,mean,std,diverged,evals_per_s,elapsed_s`. The reader
//! finds columns by header name (any order, extra columns ignored, names case-insensitive and
//! trimmed); without a header row it assumes that order. Blank lines and `#` comments are
//! skipped; a cell that is empty or not a number (also `nan`, `inf`) reads as missing; a row
//! without a usable generation number falls back to its row index, and a row that has no
//! number at all is skipped and counted.

use serde::Serialize;
use std::path::Path;

/// The documented column order.
pub const COLUMNS: [&str; 7] = [
    "generation",
    "best",
    "mean",
    "std",
    "diverged",
    "evals_per_s",
    "elapsed_s",
];

/// One generation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HistoryRow {
    pub generation: f64,
    /// Best OPI of the generation.
    pub best: Option<f64>,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    /// Individuals that diverged (count or fraction, as the tuner writes it).
    pub diverged: Option<f64>,
    pub evals_per_s: Option<f64>,
    pub elapsed_s: Option<f64>,
}

/// The parsed history.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct History {
    pub rows: Vec<HistoryRow>,
    /// Lines that could not be read (no number at all).
    pub skipped: usize,
    /// Expected columns that were not found in the header.
    pub missing_columns: Vec<String>,
}

fn num(s: Option<&str>) -> Option<f64> {
    let v: f64 = s?.trim().trim_matches('"').parse().ok()?;
    v.is_finite().then_some(v)
}

impl History {
    /// Parses CSV text.
    pub fn parse(text: &str) -> History {
        let mut lines = text
            .lines()
            .map(|l| l.trim())
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .peekable();
        let split = |l: &str| -> Vec<String> {
            l.split([',', ';', '\t'])
                .map(|c| c.trim().trim_matches('"').to_string())
                .collect()
        };
        // Column index of each expected field.
        let mut index: [Option<usize>; 7] = [
            Some(0),
            Some(1),
            Some(2),
            Some(3),
            Some(4),
            Some(5),
            Some(6),
        ];
        let mut missing = Vec::new();
        if let Some(first) = lines.peek() {
            let cells = split(first);
            let is_header = cells
                .iter()
                .any(|c| !c.is_empty() && num(Some(c)).is_none());
            if is_header {
                let names: Vec<String> = cells.iter().map(|c| c.to_ascii_lowercase()).collect();
                for (i, col) in COLUMNS.iter().enumerate() {
                    index[i] = names.iter().position(|n| n == col).or_else(|| {
                        // A few spellings another writer might use.
                        let alt: &[&str] = match *col {
                            "generation" => &["gen", "g", "iteration"],
                            "best" => &["best_opi", "min", "best_fitness"],
                            "mean" => &["mean_opi", "avg", "average"],
                            "std" => &["stddev", "std_opi", "sd"],
                            "diverged" => &["n_diverged", "diverged_frac"],
                            "evals_per_s" => &["evals/s", "throughput"],
                            "elapsed_s" => &["elapsed", "time_s", "wall_s"],
                            _ => &[],
                        };
                        names.iter().position(|n| alt.contains(&n.as_str()))
                    });
                    if index[i].is_none() {
                        missing.push(col.to_string());
                    }
                }
                lines.next();
            }
        }
        let mut rows = Vec::new();
        let mut skipped = 0;
        for (k, l) in lines.enumerate() {
            let cells = split(l);
            let get = |i: usize| num(index[i].and_then(|j| cells.get(j)).map(|s| s.as_str()));
            if cells.iter().all(|c| num(Some(c)).is_none()) {
                skipped += 1;
                continue;
            }
            rows.push(HistoryRow {
                generation: get(0).unwrap_or(k as f64),
                best: get(1),
                mean: get(2),
                std: get(3),
                diverged: get(4),
                evals_per_s: get(5),
                elapsed_s: get(6),
            });
        }
        History {
            rows,
            skipped,
            missing_columns: missing,
        }
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> std::io::Result<History> {
        Ok(History::parse(&std::fs::read_to_string(path)?))
    }

    /// The best OPI over the whole run.
    pub fn final_best(&self) -> Option<f64> {
        self.rows
            .iter()
            .filter_map(|r| r.best)
            .fold(None, |m, v| Some(m.map_or(v, |m: f64| m.min(v))))
    }

    /// Whether there is anything to plot.
    pub fn has_curve(&self) -> bool {
        self.rows
            .iter()
            .any(|r| r.best.is_some() || r.mean.is_some())
    }
}
