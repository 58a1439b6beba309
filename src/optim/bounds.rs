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

    /// Each gene's place in its interval, in [0, 1] (clamped; 0.5 where the interval is one
    /// point): the unit-box coordinates that CMA-ES searches in.
    pub fn to_unit(&self, genes: &[f64]) -> Vec<f64> {
        genes
            .iter()
            .enumerate()
            .map(|(i, &g)| {
                let w = self.width(i);
                if w > 0.0 {
                    ((g - self.lo[i]) / w).clamp(0.0, 1.0)
                } else {
                    0.5
                }
            })
            .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_unit_places_each_gene_in_its_interval() {
        let b = Bounds::new(vec![0.0, -2.0, 1.0, 3.0], vec![4.0, 2.0, 1.0, 5.0]).unwrap();
        // Inside, at the ends, outside on either side (clamped), and a one-point interval.
        assert_eq!(b.to_unit(&[1.0, -2.0, 1.0, 7.0]), vec![0.25, 0.0, 0.5, 1.0]);
        assert_eq!(b.to_unit(&[4.0, 2.0, 0.0, -1.0]), vec![1.0, 1.0, 0.5, 0.0]);
        // The inverse of lo + width * u inside the box.
        let u = [0.1, 0.7, 0.3, 0.9];
        let genes: Vec<f64> = (0..4).map(|i| b.lo(i) + b.width(i) * u[i]).collect();
        for (i, v) in b.to_unit(&genes).iter().enumerate() {
            let want = if b.width(i) > 0.0 { u[i] } else { 0.5 };
            assert!((v - want).abs() < 1e-12, "gene {i}: {v} vs {want}");
        }
    }
}
