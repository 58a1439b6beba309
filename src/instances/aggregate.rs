//! An individual's fitness over a scenario set, from its per-instance scores (`tune.aggregate`):
//! the mean, the worst case, or the CVaR tail mean (the mean of the worst alpha fraction),
//! with the statistics of [`super::stats`].

use serde::{Deserialize, Serialize};

/// How per-instance scores are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// The mean over the instances (the paper's choice for one instance).
    #[default]
    Mean,
    /// The largest score.
    Worst,
    /// The mean of the worst alpha fraction of the scores, the boundary one weighted by its
    /// share (`tune.cvar_alpha`; [`super::stats::cvar`]).
    Cvar,
}

crate::choice::choice!(Aggregate, "aggregate", { Mean => "mean", Worst => "worst", Cvar => "cvar" });

impl Aggregate {
    /// The aggregate of `scores` (non-empty); `alpha` in (0, 1] is used by CVaR only.
    pub fn of(self, scores: &[f64], alpha: f64) -> f64 {
        match self {
            Aggregate::Mean => mean(scores),
            Aggregate::Worst => worst(scores),
            Aggregate::Cvar => cvar(scores, alpha),
        }
    }
}

pub use super::stats::{cvar, mean};

/// The largest score (NaN if any is NaN: a broken run is never hidden).
pub fn worst(scores: &[f64]) -> f64 {
    scores.iter().copied().fold(
        f64::NEG_INFINITY,
        |a, b| if b.is_nan() || b > a { b } else { a },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        let s = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        assert_eq!(mean(&s), 31.0 / 8.0);
        assert_eq!(worst(&s), 9.0);
        assert_eq!(cvar(&s, 0.25), 7.5);
        assert!((cvar(&s, 0.3) - (9.0 + 6.0 + 0.4 * 5.0) / 2.4).abs() < 1e-12);
        assert_eq!(cvar(&s, 1.0), mean(&s));
        assert_eq!(cvar(&s, 1e-9), 9.0);
    }

    #[test]
    fn worst_is_at_least_the_mean_and_cvar_between() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let n = rng.random_range(1..40);
            let s: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..10.0)).collect();
            let a = rng.random_range(0.01..1.0);
            let (m, w, c) = (mean(&s), worst(&s), cvar(&s, a));
            assert!(
                w >= m - 1e-12 && c >= m - 1e-12 && c <= w + 1e-12,
                "{m} {c} {w}"
            );
        }
    }

    #[test]
    fn nan_is_the_worst() {
        assert!(worst(&[1.0, f64::NAN, 2.0]).is_nan());
    }
}
