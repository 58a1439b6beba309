//! pycma's default boundary handling (`BoundTransform`, i.e.
//! `BoxConstraintsLinQuadTransformation` in pycma's transformations.py) on the unit box:
//! any real maps into [0, 1], linearly inside [lb + al, ub - au] and quadratically in the
//! margins, after a periodic shift and a mirror into [lb - al, ub + au].

/// Margins for lb = 0, ub = 1: al = min((ub - lb) / 2, (1 + |lb|) / 20),
/// au = min((ub - lb) / 2, (1 + |ub|) / 20).
pub const AL: f64 = 0.05;
pub const AU: f64 = 0.1;

/// The point of [0, 1] a genotype coordinate stands for.
pub fn unit(x: f64) -> f64 {
    let (lb, ub, al, au) = (0.0, 1.0, AL, AU);
    if !x.is_finite() {
        return 0.5;
    }
    let mut x = x;
    if x < lb - 2.0 * al - (ub - lb) / 2.0 || x > ub + 2.0 * au + (ub - lb) / 2.0 {
        let r = 2.0 * (ub - lb + al + au); // period
        let s = lb - 2.0 * al - (ub - lb) / 2.0; // start
        x -= r * ((x - s) / r).floor();
    }
    if x > ub + au {
        x -= 2.0 * (x - ub - au);
    }
    if x < lb - al {
        x += 2.0 * (lb - al - x);
    }
    let y = if x < lb + al {
        lb + (x - (lb - al)).powi(2) / 4.0 / al
    } else if x < ub - au {
        x
    } else {
        ub - (x - (ub + au)).powi(2) / 4.0 / au
    };
    y.clamp(lb, ub)
}

/// A genotype coordinate that [`unit()`] maps onto `u` in [0, 1]: `u` itself on the linear
/// part, the inverse of the quadratic in the margins (the one inside [-al, 1 + au]).
pub fn genotype(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    if u < AL {
        (4.0 * AL * u).sqrt() - AL
    } else if u > 1.0 - AU {
        1.0 + AU - (4.0 * AU * (1.0 - u)).sqrt()
    } else {
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_inside_continuous_and_into_the_box() {
        for x in [0.05, 0.2, 0.5, 0.89] {
            assert_eq!(unit(x), x);
        }
        // The quadratic margins meet the line with value and slope.
        assert!((unit(AL) - AL).abs() < 1e-15);
        assert!((unit(1.0 - AU) - (1.0 - AU)).abs() < 1e-15);
        assert_eq!(unit(-AL), 0.0);
        assert_eq!(unit(1.0 + AU), 1.0);
        // Mirror: just outside maps to the same point as just inside the margin.
        assert!((unit(-AL - 0.01) - unit(-AL + 0.01)).abs() < 1e-15);
        // Periodic: period 2 (1 + al + au).
        let p = 2.0 * (1.0 + AL + AU);
        assert!((unit(0.3 + 7.0 * p) - 0.3).abs() < 1e-12);
        let mut prev = unit(-50.0);
        for k in 0..200_000 {
            let x = -50.0 + k as f64 * 5e-4;
            let y = unit(x);
            assert!((0.0..=1.0).contains(&y), "{x} -> {y}");
            assert!((y - prev).abs() < 2e-3, "jump at {x}");
            prev = y;
        }
    }

    #[test]
    fn genotype_inverts_unit_on_the_box() {
        for k in 0..=1000 {
            let u = k as f64 / 1000.0;
            let x = genotype(u);
            assert!((-AL..=1.0 + AU).contains(&x), "{u} -> {x}");
            assert!((unit(x) - u).abs() < 1e-12, "{u} -> {x} -> {}", unit(x));
        }
        assert_eq!(genotype(0.0), -AL);
        assert_eq!(genotype(1.0), 1.0 + AU);
        assert_eq!(genotype(0.5), 0.5);
    }
}
