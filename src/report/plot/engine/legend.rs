//! The legend: one row of entries under the title (more rows when they do not fit), centred.

use super::font::FONT;
use super::render::DrawResult;
use super::{Dash, LegendEntry, SHADE};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> DrawResult<DB> {
    let font = TextStyle::from((FONT, 17).into_font());
    let (w, _) = area.dim_in_pixel();
    let sample = 34i32;
    let gap = 26i32;
    let widths: Vec<i32> = entries
        .iter()
        .map(|e| {
            let (tw, _) = area
                .estimate_text_size(&e.label, &font)
                .unwrap_or((100, 16));
            sample + 8 + tw as i32
        })
        .collect();
    // Break into rows that fit.
    let mut rows: Vec<Vec<usize>> = vec![vec![]];
    let mut used = 0;
    for (i, &wd) in widths.iter().enumerate() {
        let need = if used == 0 { wd } else { used + gap + wd };
        if need > w as i32 - 20 && used > 0 {
            rows.push(vec![i]);
            used = wd;
        } else {
            rows.last_mut().unwrap().push(i);
            used = need;
        }
    }
    for (r, row) in rows.iter().enumerate() {
        let total: i32 = row.iter().map(|&i| widths[i]).sum::<i32>() + gap * (row.len() as i32 - 1);
        let mut x = (w as i32 - total) / 2;
        let y = 14 + 26 * r as i32;
        for &i in row {
            let e = &entries[i];
            if e.shade {
                // The entry's own colour (the steady-state window's entry is SHADE).
                let fill = if e.color == SHADE {
                    SHADE.filled()
                } else {
                    e.color.mix(0.35).filled()
                };
                area.draw(&Rectangle::new([(x, y - 7), (x + sample, y + 7)], fill))?;
            } else if e.dash == Dash::Solid {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + sample, y)],
                    e.color.stroke_width(3),
                ))?;
            } else {
                for k in 0..3 {
                    let x0 = x + k * 13;
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 8, y)],
                        e.color.stroke_width(3),
                    ))?;
                }
            }
            area.draw(&Text::new(
                e.label.clone(),
                (x + sample + 8, y),
                font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
            x += widths[i] + gap;
        }
    }
    Ok(())
}

/// Rows the legend needs at this width.
pub(super) fn legend_rows<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> u32 {
    let font = TextStyle::from((FONT, 17).into_font());
    let (w, _) = area.dim_in_pixel();
    let mut rows = 1;
    let mut used = 0i32;
    for e in entries {
        let (tw, _) = area
            .estimate_text_size(&e.label, &font)
            .unwrap_or((100, 16));
        let wd = 42 + tw as i32;
        let need = if used == 0 { wd } else { used + 26 + wd };
        if need > w as i32 - 20 && used > 0 {
            rows += 1;
            used = wd;
        } else {
            used = need;
        }
    }
    rows
}
