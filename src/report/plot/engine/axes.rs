//! Axis ranges (from the data, padded; equal aspect for x-y projections) and tick labels.

use super::{Line, Panel};

/// A tick label formatter suited to a range of this span.
pub(super) fn tick_format(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs();
    let big = lo.abs().max(hi.abs());
    let sci = big >= 1e5 || (big > 0.0 && big < 1e-3) || (span > 0.0 && span < 1e-4);
    let decimals = if span > 0.0 {
        (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    move |v: &f64| {
        if v.abs() < 1e-12 * big.max(1e-300) {
            "0".to_string()
        } else if sci {
            format!("{v:.1e}")
        } else {
            let s = format!("{v:.decimals$}");
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        }
    }
}

/// A tick label on a log axis: plain between 0.01 and 1e4, else "3.2e5" (mantissa trimmed).
pub(super) fn log_tick(v: f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if (1e-2..1e4).contains(&v.abs()) {
        let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 4) as usize;
        trim(format!("{v:.digits$}"))
    } else {
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
            None => s,
        }
    }
}

/// Data range of the curves' points whose x lies in `xr`, padded.
pub(super) fn y_range(lines: &[Line], xr: (f64, f64)) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for l in lines {
        for &(x, y) in &l.pts {
            if x >= xr.0 && x <= xr.1 && y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    pad(lo, hi)
}

fn pad(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let floor = 1e-6f64.max(0.05 * lo.abs().max(hi.abs()));
    if span <= 1e-9 * lo.abs().max(hi.abs()).max(1e-12) {
        return (lo - floor, hi + floor);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

pub(super) fn x_range(p: &Panel) -> (f64, f64) {
    if let Some(r) = p.x_range {
        return r;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for l in &p.lines {
        for &(x, _) in &l.pts {
            if x.is_finite() {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    if p.equal_aspect {
        pad(lo, hi)
    } else if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        pad(lo, hi)
    }
}
