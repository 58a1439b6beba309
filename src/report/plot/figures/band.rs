//! The spread of one controller's responses over a scenario set.

use super::super::engine::{Dash, Figure, Fill, LegendEntry, Line, Panel, REFERENCE};
use super::{case_title, AXIS_DESC, AXIS_TITLE};
use crate::report::robust::Band;
use plotters::style::RGBColor;

/// The spread of one controller's responses over a scenario set: per axis, the min/max
/// envelope of all instances (shaded, edges thin) around the nominal instance's response.
pub fn band_figure(band: &Band, label: &str, color: RGBColor) -> Figure {
    let edge = RGBColor(
        ((color.0 as u16 + 255) / 2) as u8,
        ((color.1 as u16 + 255) / 2) as u8,
        ((color.2 as u16 + 255) / 2) as u8,
    );
    let t_end = band
        .t
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max)
        .max(band.nominal.last().map_or(0.0, |p| p.0));
    let letters = ["a", "b", "c", "d", "e", "f"];
    let panels = [0usize, 1, 2, 5, 3, 4]
        .iter()
        .enumerate()
        .map(|(k, &axis)| {
            let lo: Vec<(f64, f64)> = band
                .t
                .iter()
                .zip(&band.lo)
                .map(|(t, v)| (*t, v[axis]))
                .collect();
            let hi: Vec<(f64, f64)> = band
                .t
                .iter()
                .zip(&band.hi)
                .map(|(t, v)| (*t, v[axis]))
                .collect();
            let edge_line = |pts: Vec<(f64, f64)>| Line {
                color: edge,
                dash: Dash::Solid,
                pts,
                break_above: None,
            };
            Panel {
                caption: format!("({}) {}", letters[k], AXIS_TITLE[axis]),
                x_desc: "time t (s)".into(),
                y_desc: AXIS_DESC[axis].into(),
                fills: vec![Fill {
                    color,
                    pts: band
                        .t
                        .iter()
                        .zip(band.lo.iter().zip(&band.hi))
                        .map(|(t, (l, h))| (*t, l[axis], h[axis]))
                        .collect(),
                }],
                lines: vec![
                    edge_line(lo),
                    edge_line(hi),
                    Line {
                        color: REFERENCE,
                        dash: Dash::Solid,
                        pts: band.nominal.iter().map(|(t, v)| (*t, v[axis])).collect(),
                        break_above: None,
                    },
                ],
                x_range: Some((0.0, t_end.max(1e-9))),
                ..Default::default()
            }
        })
        .collect();
    let diverged = if band.diverged > 0 {
        format!(", {} diverged (their traces end early)", band.diverged)
    } else {
        String::new()
    };
    Figure {
        title: format!(
            "{label} over the scenario set: {} ({} instances{diverged})",
            case_title(band.scenario),
            band.instances
        ),
        legend: vec![
            LegendEntry {
                label: "min/max envelope over the instances".into(),
                color,
                dash: Dash::Solid,
                shade: true,
            },
            LegendEntry {
                label: "nominal instance".into(),
                color: REFERENCE,
                dash: Dash::Solid,
                shade: false,
            },
        ],
        panels,
        layout: (3, 2),
        size: (1300, 1200),
    }
}
