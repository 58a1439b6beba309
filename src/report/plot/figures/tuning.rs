//! A tuning run's figures: the GA convergence curve (from history.csv) and the NSGA-II front.

use super::super::engine::{Dash, Figure, LegendEntry, Line, Panel};
use crate::report::history::History;
use plotters::style::RGBColor;

/// The GA convergence curve: best and mean OPI per generation (log scale when positive).
pub(super) fn convergence_figure(h: &History) -> Figure {
    let best: Vec<(f64, f64)> = h
        .rows
        .iter()
        .filter_map(|r| r.best.map(|b| (r.generation, b)))
        .collect();
    let mean: Vec<(f64, f64)> = h
        .rows
        .iter()
        .filter_map(|r| r.mean.map(|b| (r.generation, b)))
        .collect();
    let best_c = RGBColor(31, 119, 180);
    let mean_c = RGBColor(255, 127, 14);
    let mut legend = Vec::new();
    let mut lines = Vec::new();
    for (pts, color, dash, label) in [
        (best, best_c, Dash::Solid, "best OPI of the generation"),
        (mean, mean_c, Dash::Dashed, "population mean OPI"),
    ] {
        if pts.is_empty() {
            continue;
        }
        legend.push(LegendEntry {
            label: label.into(),
            color,
            dash,
            shade: false,
        });
        lines.push(Line {
            color,
            dash,
            pts,
            break_above: None,
        });
    }
    let mut panels = vec![Panel {
        caption: "(a) OPI of eq. 19 per generation".into(),
        x_desc: "generation".into(),
        y_desc: "OPI".into(),
        lines,
        log_y: true,
        ..Default::default()
    }];
    let div: Vec<(f64, f64)> = h
        .rows
        .iter()
        .filter_map(|r| r.diverged.map(|d| (r.generation, d)))
        .collect();
    if !div.is_empty() {
        let c = RGBColor(214, 39, 40);
        legend.push(LegendEntry {
            label: "diverged individuals".into(),
            color: c,
            dash: Dash::Solid,
            shade: false,
        });
        panels.push(Panel {
            caption: "(b) individuals that diverged".into(),
            x_desc: "generation".into(),
            y_desc: "diverged (as in history.csv)".into(),
            lines: vec![Line {
                color: c,
                dash: Dash::Solid,
                pts: div,
                break_above: None,
            }],
            ..Default::default()
        });
    }
    let n = panels.len();
    Figure {
        title: "GA convergence".into(),
        legend,
        panels,
        layout: (n, 1),
        size: (1000, if n == 2 { 860 } else { 560 }),
    }
}

/// The NSGA-II front in the (J1, J2) plane: the front as a line through its members (each
/// marked by a cross) and labelled points (the paper's controllers, the OPI-best member),
/// each a larger cross in its own colour. Points off the data range widen the axes.
pub(crate) fn pareto_figure(
    front: &[(f64, f64)],
    marks: &[(String, (f64, f64), RGBColor)],
) -> Figure {
    let all: Vec<(f64, f64)> = front
        .iter()
        .copied()
        .chain(marks.iter().map(|m| m.1))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let span = |f: fn(&(f64, f64)) -> f64| {
        let lo = all.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = all.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (hi - lo).max(1e-12)
    };
    let (sx, sy) = (span(|p| p.0), span(|p| p.1));
    let cross = |p: (f64, f64), k: f64, color: RGBColor| {
        [
            Line {
                color,
                dash: Dash::Solid,
                pts: vec![(p.0 - k * sx, p.1 - k * sy), (p.0 + k * sx, p.1 + k * sy)],
                break_above: None,
            },
            Line {
                color,
                dash: Dash::Solid,
                pts: vec![(p.0 - k * sx, p.1 + k * sy), (p.0 + k * sx, p.1 - k * sy)],
                break_above: None,
            },
        ]
    };
    let front_c = RGBColor(31, 119, 180);
    let mut lines = vec![Line {
        color: front_c,
        dash: Dash::Dashed,
        pts: front.to_vec(),
        break_above: None,
    }];
    for &p in front {
        lines.extend(cross(p, 0.006, front_c));
    }
    let mut legend = vec![LegendEntry {
        label: format!("NSGA-II front ({} members)", front.len()),
        color: front_c,
        dash: Dash::Dashed,
        shade: false,
    }];
    for (label, p, color) in marks {
        lines.extend(cross(*p, 0.02, *color));
        legend.push(LegendEntry {
            label: label.clone(),
            color: *color,
            dash: Dash::Solid,
            shade: false,
        });
    }
    Figure {
        title: "Pareto front of eq. 19's halves (J1 + J2 = OPI)".into(),
        legend,
        panels: vec![Panel {
            caption: "J1 = sum w_hat w1 ITAE / N1 against J2 = sum w_hat w2 USQR / N2".into(),
            x_desc: "J1 (ITAE part)".into(),
            y_desc: "J2 (USQR part)".into(),
            lines,
            ..Default::default()
        }],
        layout: (1, 1),
        size: (900, 700),
    }
}
