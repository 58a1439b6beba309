//! The points of a curve as drawn: thinned to at most [`MAX_POINTS`] (keeping each bucket's
//! extremes on time axes) and split where it jumps.

use super::Line;

/// Most points drawn per curve (curves are thinned evenly beyond this).
pub(super) const MAX_POINTS: usize = 1500;

/// Splits a curve where it jumps by more than `gap`.
pub(super) fn segments(pts: Vec<(f64, f64)>, gap: Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let Some(gap) = gap else {
        return vec![pts];
    };
    let mut out: Vec<Vec<(f64, f64)>> = vec![vec![]];
    for p in pts {
        let cur = out.last_mut().unwrap();
        if let Some(&q) = cur.last() {
            if ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt() > gap {
                out.push(vec![p]);
                continue;
            }
        }
        cur.push(p);
    }
    out
}

/// The points of a curve inside `xr` (for time axes), thinned to at most [`MAX_POINTS`].
pub(super) fn visible(l: &Line, xr: Option<(f64, f64)>) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = l
        .pts
        .iter()
        .copied()
        .filter(|&(x, y)| x.is_finite() && y.is_finite())
        .filter(|&(x, _)| xr.is_none_or(|(a, b)| x >= a && x <= b))
        .collect();
    if pts.len() <= MAX_POINTS {
        return pts;
    }
    if xr.is_some() {
        // A time series: keep each bucket's first, lowest and highest points (in time order)
        // so that spikes and fast oscillations keep their true extent.
        let buckets = MAX_POINTS / 3;
        let per = pts.len().div_ceil(buckets);
        let mut out = Vec::with_capacity(3 * buckets + 1);
        for chunk in pts.chunks(per) {
            let (mut lo, mut hi) = (0, 0);
            for (i, p) in chunk.iter().enumerate() {
                if p.1 < chunk[lo].1 {
                    lo = i;
                }
                if p.1 > chunk[hi].1 {
                    hi = i;
                }
            }
            let mut idx = [0, lo, hi];
            idx.sort_unstable();
            let mut last = usize::MAX;
            for i in idx {
                if i != last {
                    out.push(chunk[i]);
                    last = i;
                }
            }
        }
        out.push(*pts.last().unwrap());
        return out;
    }
    let stride = pts.len().div_ceil(MAX_POINTS);
    let last = pts.len() - 1;
    pts.iter()
        .enumerate()
        .filter(|(i, _)| i % stride == 0 || *i == last)
        .map(|(_, p)| *p)
        .collect()
}
