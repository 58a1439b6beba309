//! Statistics of per-instance OPIs over a scenario set: mean, worst case and CVaR.
//!
//! The OPI is a cost (lower is better), so the tail that matters is the upper one:
//! CVaR_alpha is the mean of the worst alpha fraction of the instances, with the instance at
//! the boundary weighted by its fractional share (alpha n need not be whole). It lies between
//! the mean (alpha = 1) and the worst case (alpha -> 0).

use serde::Serialize;

/// The CVaR level `simulate` reports.
pub const REPORT_ALPHA: f64 = 0.2;

/// Mean, worst case and CVaR_alpha of a set of OPIs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub mean: f64,
    pub worst: f64,
    pub cvar: f64,
    pub alpha: f64,
}

/// The mean of the values.
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// CVaR_alpha (upper tail) of the values; alpha in (0, 1].
pub fn cvar(values: &[f64], alpha: f64) -> f64 {
    assert!(!values.is_empty(), "cvar of an empty set");
    assert!(
        alpha > 0.0 && alpha <= 1.0,
        "alpha = {alpha} outside (0, 1]"
    );
    let mut v = values.to_vec();
    v.sort_by(|a, b| b.total_cmp(a));
    let k = alpha * v.len() as f64;
    let (mut sum, mut weight) = (0.0, 0.0);
    for x in v {
        let w = (k - weight).min(1.0);
        if w <= 0.0 {
            break;
        }
        sum += w * x;
        weight += w;
    }
    sum / weight
}

/// Mean, worst and CVaR_alpha of a non-empty set.
pub fn summarise(values: &[f64], alpha: f64) -> Summary {
    assert!(!values.is_empty(), "summary of an empty set");
    Summary {
        mean: mean(values),
        worst: super::aggregate::worst(values),
        cvar: cvar(values, alpha),
        alpha,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: [f64; 5] = [3.0, 1.0, 4.0, 1.5, 9.0];

    #[test]
    fn worst_is_never_below_the_mean_and_cvar_lies_between() {
        for alpha in [0.01, 0.2, 0.5, 0.77, 1.0] {
            let s = summarise(&V, alpha);
            assert!(s.worst >= s.mean);
            assert!(
                s.cvar <= s.worst + 1e-12 && s.cvar >= s.mean - 1e-12,
                "{s:?}"
            );
        }
        let s = summarise(&V, 0.2);
        assert_eq!(s.mean, 18.5 / 5.0);
        assert_eq!(s.worst, 9.0);
    }

    #[test]
    fn cvar_at_one_is_the_mean_and_at_one_instance_the_worst() {
        assert!((cvar(&V, 1.0) - mean(&V)).abs() < 1e-12);
        // alpha n = 1: the worst instance alone.
        assert_eq!(cvar(&V, 0.2), 9.0);
        // alpha n = 2: the two worst.
        assert_eq!(cvar(&V, 0.4), 6.5);
    }

    #[test]
    fn cvar_weights_the_boundary_instance_by_its_share() {
        // alpha n = 1.5: (9 + 0.5 * 4) / 1.5.
        assert!((cvar(&V, 0.3) - 11.0 / 1.5).abs() < 1e-12);
        // A constant set has every statistic equal.
        let s = summarise(&[2.5; 7], 0.2);
        assert_eq!((s.mean, s.worst, s.cvar), (2.5, 2.5, 2.5));
    }
}
