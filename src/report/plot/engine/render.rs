//! Drawing a [`Figure`]: title, legend, then each panel's mesh, shade, fills and curves (linear
//! or logarithmic y axis); writing it as PNG and SVG.

use super::axes::{log_tick, tick_format, x_range, y_range};
use super::font::{ensure_font, FONT};
use super::legend::{draw_legend, legend_rows};
use super::raster::PngBackend;
use super::series::{segments, visible};
use super::{Dash, Figure, Line, Panel, REFERENCE, SHADE};
use crate::report::plot::{backend_error, PlotError};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// The result of a drawing step on backend `DB`: plotters' error, which carries the backend's.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws a panel's grid, tick labels and axis descriptions (the same style on linear and
/// logarithmic y axes).
fn draw_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    p: &Panel,
    y_labels: usize,
    xfmt: &dyn Fn(&f64) -> String,
    yfmt: &dyn Fn(&f64) -> String,
) -> DrawResult<DB>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(&p.x_desc)
        .y_desc(&p.y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .light_line_style(RGBColor(244, 244, 244))
        .max_light_lines(4)
        .bold_line_style(RGBColor(215, 215, 215))
        .x_labels(8)
        .y_labels(y_labels)
        .x_label_formatter(xfmt)
        .y_label_formatter(yfmt)
        .draw()
}

/// Draws one curve (or one segment of it) in the line's colour and dash.
fn draw_curve<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    l: &Line,
    pts: Vec<(f64, f64)>,
) -> DrawResult<DB>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let style = l.color.stroke_width(2);
    match l.dash {
        Dash::Solid => chart.draw_series(LineSeries::new(pts, style)).map(|_| ()),
        Dash::Dashed => chart
            .draw_series(DashedLineSeries::new(pts, 8, 6, style))
            .map(|_| ()),
    }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> DrawResult<DB> {
    let mut xr = x_range(p);
    let time_axis = p.x_range.is_some();
    let clip = if time_axis { Some(xr) } else { None };
    let mut lines: Vec<(Line, Vec<(f64, f64)>)> = p
        .lines
        .iter()
        .map(|l| (l.clone(), visible(l, clip)))
        .collect();
    // References on top of the responses (they are dashed, so the curves show through).
    lines.sort_by_key(|(l, _)| l.color == REFERENCE);
    let mut yr = y_range(
        &p.lines,
        if time_axis {
            xr
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        },
    );
    let (pw, ph) = area.dim_in_pixel();
    let (x_label_area, y_label_area) = (52u32, 84u32);
    if p.equal_aspect {
        // Same metres per pixel on both axes.
        let w = (pw.saturating_sub(y_label_area + 30)).max(1) as f64;
        let h = (ph.saturating_sub(x_label_area + 60)).max(1) as f64;
        let (sx, sy) = ((xr.1 - xr.0) / w, (yr.1 - yr.0) / h);
        if sx > sy {
            let c = 0.5 * (yr.0 + yr.1);
            let half = 0.5 * sx * h;
            yr = (c - half, c + half);
        } else {
            let c = 0.5 * (xr.0 + xr.1);
            let half = 0.5 * sy * w;
            xr = (c - half, c + half);
        }
    }
    let log_y = p.log_y
        && p.lines
            .iter()
            .flat_map(|l| l.pts.iter())
            .all(|&(_, y)| y > 0.0 || !y.is_finite());
    let xfmt = tick_format(xr.0, xr.1);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&p.caption, (FONT, 21))
        .margin_top(6)
        .margin_left(10)
        .margin_right(24)
        .margin_bottom(6)
        .x_label_area_size(x_label_area)
        .y_label_area_size(y_label_area);
    if log_y {
        let (lo, hi) = p
            .lines
            .iter()
            .flat_map(|l| l.pts.iter())
            .filter(|&&(x, y)| y.is_finite() && (!time_axis || (x >= xr.0 && x <= xr.1)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, y)| {
                (a.min(y), b.max(y))
            });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            (lo / 1.3, hi * 1.3)
        } else {
            (lo.max(1e-12) / 2.0, lo.max(1e-12) * 2.0)
        };
        let mut chart = builder.build_cartesian_2d(xr.0..xr.1, (lo..hi).log_scale())?;
        let yfmt = |v: &f64| log_tick(*v);
        draw_mesh(&mut chart, p, 8, &xfmt, &yfmt)?;
        for (l, pts) in &lines {
            let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.1 > 0.0).collect();
            draw_curve(&mut chart, l, pts)?;
        }
        return Ok(());
    }
    let yfmt = tick_format(yr.0, yr.1);
    let mut chart = builder.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    draw_mesh(&mut chart, p, 7, &xfmt, &yfmt)?;
    if let Some((a, b)) = p.shade {
        let (a, b) = (a.max(xr.0), b.min(xr.1));
        if b > a {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a, yr.0), (b, yr.1)],
                SHADE.mix(0.45).filled(),
            )))?;
        }
    }
    for f in &p.fills {
        // Upper edge forward, lower edge back: one closed polygon.
        let pts: Vec<(f64, f64, f64)> = f
            .pts
            .iter()
            .copied()
            .filter(|q| q.0 >= xr.0 && q.0 <= xr.1 && q.1.is_finite() && q.2.is_finite())
            .collect();
        let poly: Vec<(f64, f64)> = pts
            .iter()
            .map(|q| (q.0, q.2.clamp(yr.0, yr.1)))
            .chain(pts.iter().rev().map(|q| (q.0, q.1.clamp(yr.0, yr.1))))
            .collect();
        if poly.len() >= 3 {
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                f.color.mix(0.35).filled(),
            )))?;
        }
    }
    for (l, pts) in lines {
        for seg in segments(pts, l.break_above) {
            draw_curve(&mut chart, &l, seg)?;
        }
    }
    Ok(())
}

impl Figure {
    /// Draws the figure on any plotters backend.
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        ensure_font();
        root.fill(&WHITE)?;
        let (w, _) = root.dim_in_pixel();
        let (title, rest) = root.split_vertically(46);
        title.draw(&Text::new(
            self.title.clone(),
            (w as i32 / 2, 26),
            TextStyle::from((FONT, 26).into_font()).pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        let rows = legend_rows(&rest, &self.legend);
        let (legend, body) = rest.split_vertically(8 + 26 * rows);
        draw_legend(&legend, &self.legend)?;
        let areas = body.split_evenly(self.layout);
        for (a, p) in areas.iter().zip(&self.panels) {
            draw_panel(a, p)?;
        }
        Ok(())
    }

    /// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2], PlotError> {
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        self.render(PngBackend::new(&png, self.size).into_drawing_area(), &png)?;
        self.render(SVGBackend::new(&svg, self.size).into_drawing_area(), &svg)?;
        Ok([png, svg])
    }

    /// Draws the figure on `root` and writes it out (`path` names the file in errors).
    fn render<DB>(&self, root: DrawingArea<DB, Shift>, path: &Path) -> Result<(), PlotError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        self.draw(&root).map_err(|e| PlotError::Draw {
            path: path.to_path_buf(),
            source: backend_error(e),
        })?;
        root.present().map_err(|e| PlotError::Write {
            path: path.to_path_buf(),
            source: backend_error(e),
        })
    }
}
