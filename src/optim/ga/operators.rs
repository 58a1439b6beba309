//! The GA's operators: small traits over `&mut impl Rng` (also NSGA-II's variation).

use crate::optim::bounds::Bounds;
use crate::optim::fitness::Fitness;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Picks a parent index from a scored population.
pub trait Selection {
    fn select(&self, fitness: &[Fitness], rng: &mut impl Rng) -> usize;
}

/// Makes two children from two parents; the children stay inside `bounds`.
pub trait Crossover {
    fn crossover(
        &self,
        p1: &[f64],
        p2: &[f64],
        bounds: &Bounds,
        rng: &mut impl Rng,
    ) -> (Vec<f64>, Vec<f64>);
}

/// Perturbs genes in place; they stay inside `bounds`.
pub trait Mutation {
    fn mutate(&self, genes: &mut [f64], bounds: &Bounds, rng: &mut impl Rng);
}

/// Tournament selection with replacement: `size` uniform draws, the best wins (ties: the
/// first drawn). The best of n distinct individuals wins with probability 1 - (1 - 1/n)^size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tournament {
    pub size: usize,
}

impl Selection for Tournament {
    fn select(&self, fitness: &[Fitness], rng: &mut impl Rng) -> usize {
        assert!(!fitness.is_empty(), "selection from an empty population");
        let n = fitness.len();
        let mut best = rng.random_range(0..n);
        for _ in 1..self.size.max(1) {
            let c = rng.random_range(0..n);
            if fitness[c].better_than(&fitness[best]) {
                best = c;
            }
        }
        best
    }
}

/// Simulated binary crossover (Deb & Agrawal 1995) in its bounded form (Deb's NSGA-II code):
/// each gene crosses with probability 1/2, with distribution index `eta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sbx {
    pub eta: f64,
}

impl Crossover for Sbx {
    fn crossover(
        &self,
        p1: &[f64],
        p2: &[f64],
        bounds: &Bounds,
        rng: &mut impl Rng,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut c1 = p1.to_vec();
        let mut c2 = p2.to_vec();
        let e1 = 1.0 / (self.eta + 1.0);
        for i in 0..p1.len() {
            let cross: bool = rng.random_bool(0.5);
            let u: f64 = rng.random();
            let swap: bool = rng.random_bool(0.5);
            let (lo, hi) = (bounds.lo(i), bounds.hi(i));
            if !cross || (p1[i] - p2[i]).abs() <= 1e-14 * (1.0 + p1[i].abs()) || hi <= lo {
                continue;
            }
            let (y1, y2) = if p1[i] < p2[i] {
                (p1[i], p2[i])
            } else {
                (p2[i], p1[i])
            };
            let d = y2 - y1;
            let betaq = |beta: f64| {
                let alpha = 2.0 - beta.powf(-(self.eta + 1.0));
                if u <= 1.0 / alpha {
                    (u * alpha).powf(e1)
                } else {
                    (1.0 / (2.0 - u * alpha)).powf(e1)
                }
            };
            let b1 = betaq(1.0 + 2.0 * (y1 - lo) / d);
            let b2 = betaq(1.0 + 2.0 * (hi - y2) / d);
            let a = bounds.clamp(i, 0.5 * ((y1 + y2) - b1 * d));
            let b = bounds.clamp(i, 0.5 * ((y1 + y2) + b2 * d));
            if swap {
                c1[i] = b;
                c2[i] = a;
            } else {
                c1[i] = a;
                c2[i] = b;
            }
        }
        bounds.clamp_all(&mut c1);
        bounds.clamp_all(&mut c2);
        (c1, c2)
    }
}

/// Blend crossover BLX-alpha (Eshelman & Schaffer 1993): each child gene uniform in the
/// parents' interval widened by `alpha` times its length on both sides, clamped to the bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlxAlpha {
    pub alpha: f64,
}

impl Crossover for BlxAlpha {
    fn crossover(
        &self,
        p1: &[f64],
        p2: &[f64],
        bounds: &Bounds,
        rng: &mut impl Rng,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut c1 = Vec::with_capacity(p1.len());
        let mut c2 = Vec::with_capacity(p1.len());
        for i in 0..p1.len() {
            let (a, b) = (p1[i].min(p2[i]), p1[i].max(p2[i]));
            let d = self.alpha * (b - a);
            let (lo, hi) = (a - d, b + d);
            let u1: f64 = rng.random();
            let u2: f64 = rng.random();
            c1.push(bounds.clamp(i, lo + u1 * (hi - lo)));
            c2.push(bounds.clamp(i, lo + u2 * (hi - lo)));
        }
        (c1, c2)
    }
}

/// Gaussian mutation: each gene with probability `rate` gets N(0, (sigma * width)^2) added,
/// then is clamped to its bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianMutation {
    pub rate: f64,
    /// Standard deviation as a fraction of the gene's bound width.
    pub sigma: f64,
}

impl Mutation for GaussianMutation {
    fn mutate(&self, genes: &mut [f64], bounds: &Bounds, rng: &mut impl Rng) {
        for (i, g) in genes.iter_mut().enumerate() {
            let hit = rng.random_bool(self.rate.clamp(0.0, 1.0));
            if hit {
                let z: f64 = StandardNormal.sample(rng);
                *g = bounds.clamp(i, *g + z * self.sigma * bounds.width(i));
            }
        }
    }
}

/// Polynomial mutation (Deb & Goyal 1996), bounded form: each gene with probability `rate`,
/// distribution index `eta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolynomialMutation {
    pub rate: f64,
    pub eta: f64,
}

impl Mutation for PolynomialMutation {
    fn mutate(&self, genes: &mut [f64], bounds: &Bounds, rng: &mut impl Rng) {
        let p = 1.0 / (self.eta + 1.0);
        for (i, g) in genes.iter_mut().enumerate() {
            let hit = rng.random_bool(self.rate.clamp(0.0, 1.0));
            if !hit {
                continue;
            }
            let u: f64 = rng.random();
            let (lo, hi) = (bounds.lo(i), bounds.hi(i));
            let w = hi - lo;
            if w <= 0.0 {
                *g = lo;
                continue;
            }
            let y = bounds.clamp(i, *g);
            let d1 = (y - lo) / w;
            let d2 = (hi - y) / w;
            let dq = if u < 0.5 {
                let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(self.eta + 1.0);
                v.powf(p) - 1.0
            } else {
                let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(self.eta + 1.0);
                1.0 - v.powf(p)
            };
            *g = bounds.clamp(i, y + dq * w);
        }
    }
}

/// The crossover chosen in the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyCrossover {
    Sbx(Sbx),
    Blx(BlxAlpha),
}

impl Crossover for AnyCrossover {
    fn crossover(
        &self,
        p1: &[f64],
        p2: &[f64],
        bounds: &Bounds,
        rng: &mut impl Rng,
    ) -> (Vec<f64>, Vec<f64>) {
        match self {
            AnyCrossover::Sbx(c) => c.crossover(p1, p2, bounds, rng),
            AnyCrossover::Blx(c) => c.crossover(p1, p2, bounds, rng),
        }
    }
}

/// The mutation chosen in the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyMutation {
    Gaussian(GaussianMutation),
    Polynomial(PolynomialMutation),
}

impl Mutation for AnyMutation {
    fn mutate(&self, genes: &mut [f64], bounds: &Bounds, rng: &mut impl Rng) {
        match self {
            AnyMutation::Gaussian(m) => m.mutate(genes, bounds, rng),
            AnyMutation::Polynomial(m) => m.mutate(genes, bounds, rng),
        }
    }
}

/// Elitism: the `count` best individuals go to the next generation unchanged (and are not
/// scored again).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elitism {
    pub count: usize,
}

impl Elitism {
    /// Indices of the `count` best, best first (stable: ties keep their order).
    pub fn select(&self, fitness: &[Fitness]) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..fitness.len()).collect();
        idx.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
        idx.truncate(self.count.min(fitness.len()));
        idx
    }
}
