//! Per-gene box bounds.

use rand::Rng;

/// Bounds that are not a box.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoundsError {
    #[error("bounds: {lo} lower and {hi} upper values")]
    Lengths { lo: usize, hi: usize },
    #[error("bounds of gene {gene}: [{lo}, {hi}] must be finite")]
    NotFinite { gene: usize, lo: f64, hi: f64 },
    #[error("bounds of gene {gene}: lo = {lo} > hi = {hi}")]
    Inverted { gene: usize, lo: f64, hi: f64 },
}

/// Closed intervals [lo_i, hi_i], one per gene (lo_i == hi_i fixes a gene).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Bounds {
    /// Checks that both are finite, of the same length and lo <= hi.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Result<Self, BoundsError> {
        if lo.len() != hi.len() {
            return Err(BoundsError::Lengths {
                lo: lo.len(),
                hi: hi.len(),
            });
        }
        for (gene, (&l, &h)) in lo.iter().zip(&hi).enumerate() {
            if !(l.is_finite() && h.is_finite()) {
                return Err(BoundsError::NotFinite { gene, lo: l, hi: h });
            }
            if l > h {
                return Err(BoundsError::Inverted { gene, lo: l, hi: h });
            }
        }
        Ok(Bounds { lo, hi })
    }

    pub fn len(&self) -> usize {
        self.lo.len()
    }
    pub fn is_empty(&self) -> bool {
        self.lo.is_empty()
    }
    pub fn lo(&self, i: usize) -> f64 {
        self.lo[i]
    }
    pub fn hi(&self, i: usize) -> f64 {
        self.hi[i]
    }
    pub fn width(&self, i: usize) -> f64 {
        self.hi[i] - self.lo[i]
    }

    /// x clamped into gene i's interval (NaN goes to lo).
    pub fn clamp(&self, i: usize, x: f64) -> f64 {
        if x.is_nan() {
            self.lo[i]
        } else {
            x.clamp(self.lo[i], self.hi[i])
        }
    }

    /// Clamps every gene.
    pub fn clamp_all(&self, genes: &mut [f64]) {
        for (i, g) in genes.iter_mut().enumerate() {
            *g = self.clamp(i, *g);
        }
    }

    /// Whether every gene lies inside its interval.
    pub fn contains(&self, genes: &[f64]) -> bool {
        genes.len() == self.len()
            && genes
                .iter()
                .enumerate()
                .all(|(i, &g)| g >= self.lo[i] && g <= self.hi[i])
    }

    /// A uniform draw inside the box.
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<f64> {
        (0..self.len())
            .map(|i| {
                let u: f64 = rng.random();
                self.clamp(i, self.lo[i] + u * self.width(i))
            })
            .collect()
    }
}
