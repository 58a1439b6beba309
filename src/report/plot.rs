//! The report's figures, drawn with plotters into PNG and SVG.
//!
//! Every figure has a title, one legend row under it (shared by its panels, so it never
//! covers a curve), and panels with a caption and axis labels with units. Text is set in the
//! embedded DejaVu Sans (plotters' `ab_glyph` font path: no system fonts, fontconfig or
//! freetype needed).

use super::history::History;
use super::{altitude_sign, CaseRun, ControllerReport, FigureRef, STEADY_WINDOW_S};
use crate::analysis::{tracked_outputs, TracePoint};
use crate::model::scenario::{Scenario, CIRCLE_START};
use crate::sim::physics::Physics;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

const FONT: &str = "sans-serif";
/// Most points drawn per curve (curves are thinned evenly beyond this).
const MAX_POINTS: usize = 1500;

/// Registers the embedded font with plotters (once per process).
pub fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("fonts/DejaVuSans.ttf");
        if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_err() {
            panic!("the embedded DejaVu Sans font does not parse");
        }
    });
}

/// Line style of a curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dash {
    Solid,
    Dashed,
}

/// One curve.
#[derive(Debug, Clone)]
pub struct Line {
    pub color: RGBColor,
    pub dash: Dash,
    pub pts: Vec<(f64, f64)>,
    /// Break the curve where consecutive points are farther apart than this (a reference that
    /// jumps, drawn in a path projection, must not draw the jump).
    pub break_above: Option<f64>,
}

/// Splits a curve where it jumps by more than `gap`.
fn segments(pts: Vec<(f64, f64)>, gap: Option<f64>) -> Vec<Vec<(f64, f64)>> {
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

/// One panel (a chart with its own axes).
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub caption: String,
    pub x_desc: String,
    pub y_desc: String,
    pub lines: Vec<Line>,
    /// x range; from the data when absent.
    pub x_range: Option<(f64, f64)>,
    /// Same scale on both axes (x-y projections).
    pub equal_aspect: bool,
    /// A shaded x interval (the steady-state window).
    pub shade: Option<(f64, f64)>,
    /// Logarithmic y axis (falls back to linear when some value is not positive).
    pub log_y: bool,
    /// Filled bands drawn under the lines (linear axes only).
    pub fills: Vec<Fill>,
}

/// A filled band between two curves sampled at the same x values.
#[derive(Debug, Clone)]
pub struct Fill {
    pub color: RGBColor,
    /// (x, lower, upper).
    pub pts: Vec<(f64, f64, f64)>,
}

/// A legend entry: label, colour, dash; `shade` draws a filled box instead of a line.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    pub label: String,
    pub color: RGBColor,
    pub dash: Dash,
    pub shade: bool,
}

/// A whole figure.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub legend: Vec<LegendEntry>,
    pub panels: Vec<Panel>,
    /// Rows, columns.
    pub layout: (usize, usize),
    /// Pixels (PNG) / user units (SVG).
    pub size: (u32, u32),
}

const SHADE: RGBColor = RGBColor(255, 224, 150);
const REFERENCE: RGBColor = RGBColor(30, 30, 30);
const PALETTE: [RGBColor; 4] = [
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

/// The colour of a controller: LPID red, NLPID blue (the paper's two), others from a palette.
pub fn controller_color(c: &ControllerReport, i: usize) -> RGBColor {
    match c.paper_kind.as_deref() {
        Some("lpid") => RGBColor(214, 39, 40),
        Some("nlpid") => RGBColor(31, 119, 180),
        _ => PALETTE[i % PALETTE.len()],
    }
}

type DrawResult = Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// A tick label formatter suited to a range of this span.
fn tick_format(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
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
fn log_tick(v: f64) -> String {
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
fn y_range(lines: &[Line], xr: (f64, f64)) -> (f64, f64) {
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

fn x_range(p: &Panel) -> (f64, f64) {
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

/// The points of a curve inside `xr` (for time axes), thinned to at most [`MAX_POINTS`].
fn visible(l: &Line, xr: Option<(f64, f64)>) -> Vec<(f64, f64)> {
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

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> DrawResult {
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
                area.draw(&Rectangle::new([(x, y - 7), (x + sample, y + 7)], fill))
                    .map_err(err)?;
            } else if e.dash == Dash::Solid {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + sample, y)],
                    e.color.stroke_width(3),
                ))
                .map_err(err)?;
            } else {
                for k in 0..3 {
                    let x0 = x + k * 13;
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 8, y)],
                        e.color.stroke_width(3),
                    ))
                    .map_err(err)?;
                }
            }
            area.draw(&Text::new(
                e.label.clone(),
                (x + sample + 8, y),
                font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(err)?;
            x += widths[i] + gap;
        }
    }
    Ok(())
}

/// Rows the legend needs at this width.
fn legend_rows<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[LegendEntry]) -> u32 {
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

/// Draws a panel's grid, tick labels and axis descriptions (the same style on linear and
/// logarithmic y axes).
fn draw_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    p: &Panel,
    y_labels: usize,
    xfmt: &dyn Fn(&f64) -> String,
    yfmt: &dyn Fn(&f64) -> String,
) -> DrawResult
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
        .map_err(err)
}

/// Draws one curve (or one segment of it) in the line's colour and dash.
fn draw_curve<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    l: &Line,
    pts: Vec<(f64, f64)>,
) -> DrawResult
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
    .map_err(err)
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> DrawResult {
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
        let mut chart = builder
            .build_cartesian_2d(xr.0..xr.1, (lo..hi).log_scale())
            .map_err(err)?;
        let yfmt = |v: &f64| log_tick(*v);
        draw_mesh(&mut chart, p, 8, &xfmt, &yfmt)?;
        for (l, pts) in &lines {
            let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.1 > 0.0).collect();
            draw_curve(&mut chart, l, pts)?;
        }
        return Ok(());
    }
    let yfmt = tick_format(yr.0, yr.1);
    let mut chart = builder
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(err)?;
    draw_mesh(&mut chart, p, 7, &xfmt, &yfmt)?;
    if let Some((a, b)) = p.shade {
        let (a, b) = (a.max(xr.0), b.min(xr.1));
        if b > a {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, yr.0), (b, yr.1)],
                    SHADE.mix(0.45).filled(),
                )))
                .map_err(err)?;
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
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    f.color.mix(0.35).filled(),
                )))
                .map_err(err)?;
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
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        ensure_font();
        root.fill(&WHITE).map_err(err)?;
        let (w, _) = root.dim_in_pixel();
        let (title, rest) = root.split_vertically(46);
        title
            .draw(&Text::new(
                self.title.clone(),
                (w as i32 / 2, 26),
                TextStyle::from((FONT, 26).into_font()).pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(err)?;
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
    pub fn save(&self, dir: &Path, stem: &str) -> anyhow::Result<[PathBuf; 2]> {
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        self.render(
            super::raster::PngBackend::new(&png, self.size).into_drawing_area(),
            &png,
        )?;
        self.render(SVGBackend::new(&svg, self.size).into_drawing_area(), &svg)?;
        Ok([png, svg])
    }

    /// Draws the figure on `root` and writes it out (`path` names the file in errors).
    fn render<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        path: &Path,
    ) -> anyhow::Result<()> {
        self.draw(&root)
            .map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("writing {}: {e:?}", path.display()))?;
        Ok(())
    }
}

/// Axis names, symbols and units, in the six-axis order (x, y, z, phi, theta, psi).
const AXIS_TITLE: [&str; 6] = [
    "x position",
    "y position",
    "altitude",
    "roll φ",
    "pitch θ",
    "yaw ψ",
];
const AXIS_DESC: [&str; 6] = [
    "x (m)",
    "y (m)",
    "altitude h = −z (m)",
    "φ (rad)",
    "θ (rad)",
    "ψ (rad)",
];
const CONTROL_DESC: [&str; 6] = [
    "U_x (m/s²)",
    "U_y (m/s²)",
    "f_t (N)",
    "τ_x (N·m)",
    "τ_y (N·m)",
    "τ_z (N·m)",
];
const CONTROL_NAME: [&str; 6] = [
    "virtual control U_x",
    "virtual control U_y",
    "thrust f_t",
    "roll torque τ_x",
    "pitch torque τ_y",
    "yaw torque τ_z",
];

fn series(trace: &[TracePoint], f: impl Fn(&TracePoint) -> f64) -> Vec<(f64, f64)> {
    trace.iter().map(|p| (p.t, f(p))).collect()
}

/// A "nice" upper time limit >= t (1, 2, 2.5, 5 x 10^k), capped at the horizon.
fn nice_end(t: f64, horizon: f64) -> f64 {
    if !(t.is_finite() && t > 0.0) || t >= horizon {
        return horizon;
    }
    let e = 10f64.powf(t.log10().floor());
    let m = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .find(|m| m * e >= t - 1e-12)
        .unwrap_or(10.0);
    (m * e).min(horizon)
}

/// The time shown in a step figure: 2 x the slowest settling time of the axis (for phi and
/// theta, 1.2 x that of x and y, which drive them), at least 2 s, rounded up to a round
/// number; the whole run if one never settles.
fn step_window(ctrls: &[ControllerReport], axis: usize, horizon: f64) -> f64 {
    let axes: &[usize] = match axis {
        3 | 4 => &[0, 1],
        a => &[a],
    };
    let mut worst: f64 = 0.0;
    for c in ctrls {
        let Some(r) = c.run(Scenario::Step) else {
            continue;
        };
        if r.analysis.costs.diverged {
            return horizon;
        }
        for &a in axes {
            match r.analysis.axes[a].settle_s {
                Some(s) => worst = worst.max(s),
                None => return horizon,
            }
        }
    }
    let factor = if axis == 3 || axis == 4 { 1.2 } else { 2.0 };
    nice_end((factor * worst).max(2.0), horizon)
}

/// The run whose trace is longest (the references are common to all controllers, but a run
/// that diverged stops early).
fn reference_run(ctrls: &[ControllerReport], s: Scenario) -> Option<&CaseRun> {
    ctrls
        .iter()
        .filter_map(|c| c.run(s))
        .max_by_key(|r| r.analysis.trace.len())
}

fn controller_legend(ctrls: &[ControllerReport], s: Scenario) -> Vec<LegendEntry> {
    ctrls
        .iter()
        .enumerate()
        .map(|(i, c)| LegendEntry {
            label: match c.run(s) {
                Some(r) if r.analysis.costs.diverged => format!(
                    "{} (diverged at t = {} s)",
                    c.label,
                    r.analysis.trace.last().map_or(0.0, |p| p.t)
                ),
                _ => c.label.clone(),
            },
            color: controller_color(c, i),
            dash: Dash::Solid,
            shade: false,
        })
        .collect()
}

fn reference_entry(label: &str) -> LegendEntry {
    LegendEntry {
        label: label.into(),
        color: REFERENCE,
        dash: Dash::Dashed,
        shade: false,
    }
}

/// The step-test figure of one axis: (a) the response with its reference, (b) the control.
pub fn step_figure(ctrls: &[ControllerReport], physics: &Physics, axis: usize) -> Figure {
    let sign = altitude_sign(physics);
    let horizon = physics.sim.horizon_for(Scenario::Step);
    let t_end = step_window(ctrls, axis, horizon);
    let mut legend = controller_legend(ctrls, Scenario::Step);
    let mut top = Vec::new();
    let mut bottom = Vec::new();
    let attitude = axis == 3 || axis == 4;
    for (i, c) in ctrls.iter().enumerate() {
        let Some(r) = c.run(Scenario::Step) else {
            continue;
        };
        let tr = &r.analysis.trace;
        let color = controller_color(c, i);
        if attitude {
            // phi_de, theta_de come from each controller's own outer loop.
            let k = if axis == 3 { 4 } else { 5 };
            top.push(Line {
                color,
                dash: Dash::Dashed,
                pts: series(tr, |p| p.reference[k]),
                break_above: None,
            });
        }
        top.push(Line {
            color,
            dash: Dash::Solid,
            pts: series(tr, |p| tracked_outputs(p, sign)[axis]),
            break_above: None,
        });
        bottom.push(Line {
            color,
            dash: Dash::Solid,
            pts: series(tr, |p| p.control[axis]),
            break_above: None,
        });
    }
    if attitude {
        let sym = if axis == 3 { "φ_de" } else { "θ_de" };
        legend.push(LegendEntry {
            label: format!("set-point {sym} from the outer loop (dashed, controller's colour)"),
            color: RGBColor(110, 110, 110),
            dash: Dash::Dashed,
            shade: false,
        });
    } else if let Some(r) = reference_run(ctrls, Scenario::Step) {
        let k = [0, 1, 2, 9, 9, 3][axis];
        top.insert(
            0,
            Line {
                color: REFERENCE,
                dash: Dash::Dashed,
                pts: series(&r.analysis.trace, |p| p.reference[k]),
                break_above: None,
            },
        );
        legend.push(reference_entry("reference (unit step)"));
    }
    let what = if attitude {
        "(no step of its own: driven by the x and y steps)"
    } else {
        "(unit step at t = 0)"
    };
    Figure {
        title: format!("Step test: {} {what}", AXIS_TITLE[axis]),
        legend,
        panels: vec![
            Panel {
                caption: format!("(a) {} response", AXIS_TITLE[axis]),
                x_desc: "time t (s)".into(),
                y_desc: AXIS_DESC[axis].into(),
                lines: top,
                x_range: Some((0.0, t_end)),
                ..Default::default()
            },
            Panel {
                caption: format!("(b) {}", CONTROL_NAME[axis]),
                x_desc: "time t (s)".into(),
                y_desc: CONTROL_DESC[axis].into(),
                lines: bottom,
                x_range: Some((0.0, t_end)),
                ..Default::default()
            },
        ],
        layout: (2, 1),
        size: (1100, 860),
    }
}

fn case_title(s: Scenario) -> &'static str {
    match s {
        Scenario::Step => "Step test",
        Scenario::Circle => "Case 1: circular trajectory (Table 8)",
        Scenario::Helix => "Case 2: helical trajectory (Table 9)",
        Scenario::Square => "Case 3: square trajectory (Table 10)",
    }
}

/// A trajectory case in its x-y and x-altitude projections, with the reference.
pub fn trajectory_figure(ctrls: &[ControllerReport], physics: &Physics, s: Scenario) -> Figure {
    let sign = altitude_sign(physics);
    let mut xy = Vec::new();
    let mut xz = Vec::new();
    if let Some(r) = reference_run(ctrls, s) {
        let tr = &r.analysis.trace;
        xy.push(Line {
            color: REFERENCE,
            dash: Dash::Dashed,
            // One lap of the circle/helix reference is the whole top view (laps drawn over each
            // other would fill in the dashes).
            pts: tr
                .iter()
                .filter(|p| {
                    !matches!(s, Scenario::Circle | Scenario::Helix)
                        || p.t <= CIRCLE_START + STEADY_WINDOW_S + 0.05
                })
                .map(|p| (p.reference[0], p.reference[1]))
                .collect(),
            // The circle's start (0, 0) -> (0, 1) is a jump, not a path; the square's jumps
            // are its sides.
            break_above: (s != Scenario::Square).then_some(0.1),
        });
        xz.push(Line {
            color: REFERENCE,
            dash: Dash::Dashed,
            pts: tr
                .iter()
                .map(|p| (p.reference[0], p.reference[2]))
                .collect(),
            break_above: (s != Scenario::Square).then_some(0.1),
        });
    }
    for (i, c) in ctrls.iter().enumerate() {
        let Some(r) = c.run(s) else { continue };
        let tr = &r.analysis.trace;
        let color = controller_color(c, i);
        // x against output `k` (1: y, top view; 2: altitude, side view).
        let path = |k: usize| -> Line {
            Line {
                color,
                dash: Dash::Solid,
                pts: tr
                    .iter()
                    .map(|p| {
                        let y = tracked_outputs(p, sign);
                        (y[0], y[k])
                    })
                    .collect(),
                break_above: None,
            }
        };
        xy.push(path(1));
        xz.push(path(2));
    }
    let mut legend = controller_legend(ctrls, s);
    legend.push(reference_entry("reference trajectory"));
    let horizon = physics.sim.horizon_for(s);
    Figure {
        title: format!("{} — paths over 0-{horizon} s", case_title(s)),
        legend,
        panels: vec![
            Panel {
                caption: "(a) x-y projection (top view)".into(),
                x_desc: "x (m)".into(),
                y_desc: "y (m)".into(),
                lines: xy,
                equal_aspect: true,
                ..Default::default()
            },
            Panel {
                caption: "(b) x-altitude projection (side view)".into(),
                x_desc: "x (m)".into(),
                y_desc: "altitude h = −z (m)".into(),
                lines: xz,
                ..Default::default()
            },
        ],
        layout: (1, 2),
        size: (1400, 680),
    }
}

/// A trajectory case against time: x, y and altitude with their references, the
/// steady-state window shaded.
pub fn time_figure(ctrls: &[ControllerReport], physics: &Physics, s: Scenario) -> Figure {
    let sign = altitude_sign(physics);
    let horizon = physics.sim.horizon_for(s);
    let window = super::steady_window(horizon);
    let mut panels = Vec::new();
    for (k, axis) in [0usize, 1, 2].into_iter().enumerate() {
        let mut lines = Vec::new();
        if let Some(r) = reference_run(ctrls, s) {
            lines.push(Line {
                color: REFERENCE,
                dash: Dash::Dashed,
                pts: series(&r.analysis.trace, |p| p.reference[k]),
                break_above: None,
            });
        }
        for (i, c) in ctrls.iter().enumerate() {
            let Some(r) = c.run(s) else { continue };
            lines.push(Line {
                color: controller_color(c, i),
                dash: Dash::Solid,
                pts: series(&r.analysis.trace, |p| tracked_outputs(p, sign)[axis]),
                break_above: None,
            });
        }
        panels.push(Panel {
            caption: format!("({}) {}", ["a", "b", "c"][k], AXIS_TITLE[axis]),
            x_desc: "time t (s)".into(),
            y_desc: AXIS_DESC[axis].into(),
            lines,
            x_range: Some((0.0, horizon)),
            shade: Some((window[0], window[1])),
            ..Default::default()
        });
    }
    let mut legend = controller_legend(ctrls, s);
    legend.push(reference_entry("reference"));
    legend.push(LegendEntry {
        label: format!(
            "steady-state window (last {STEADY_WINDOW_S:.0} s: {:.0}-{:.0} s)",
            window[0], window[1]
        ),
        color: SHADE,
        dash: Dash::Solid,
        shade: true,
    });
    Figure {
        title: format!("{} — outputs against time", case_title(s)),
        legend,
        panels,
        layout: (3, 1),
        size: (1100, 1050),
    }
}

/// The GA convergence curve: best and mean OPI per generation (log scale when positive).
pub fn convergence_figure(h: &History) -> Figure {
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

/// The step-test figures in the order [`write_all`] writes them (and the report shows them):
/// file stem and the axis drawn.
pub const STEP_FIGURES: [(&str, usize); 6] = [
    ("step_x", 0),
    ("step_y", 1),
    ("step_z", 2),
    ("step_psi", 5),
    ("step_phi", 3),
    ("step_theta", 4),
];

/// Draws every figure of a report into `dir`; returns them in the order written.
pub fn write_all(
    ctrls: &[ControllerReport],
    physics: &Physics,
    history: Option<&History>,
    dir: &Path,
) -> anyhow::Result<Vec<FigureRef>> {
    let mut out = Vec::new();
    let mut save = |f: Figure, stem: String| -> anyhow::Result<()> {
        f.save(dir, &stem)?;
        out.push(FigureRef {
            stem,
            caption: f.title.clone(),
            size: [f.size.0, f.size.1],
        });
        Ok(())
    };
    for (stem, axis) in STEP_FIGURES {
        save(step_figure(ctrls, physics, axis), stem.to_string())?;
    }
    for s in [Scenario::Circle, Scenario::Helix, Scenario::Square] {
        save(
            trajectory_figure(ctrls, physics, s),
            format!("{}_paths", s.name()),
        )?;
        save(time_figure(ctrls, physics, s), format!("{}_time", s.name()))?;
    }
    if let Some(h) = history.filter(|h| h.has_curve()) {
        save(convergence_figure(h), "convergence".to_string())?;
    }
    Ok(out)
}

/// The NSGA-II front in the (J1, J2) plane: the front as a line through its members (each
/// marked by a cross) and labelled points (the paper's controllers, the OPI-best member),
/// each a larger cross in its own colour. Points off the data range widen the axes.
pub fn pareto_figure(front: &[(f64, f64)], marks: &[(String, (f64, f64), RGBColor)]) -> Figure {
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

/// The spread of one controller's responses over a scenario set: per axis, the min/max
/// envelope of all instances (shaded, edges thin) around the nominal instance's response.
pub fn band_figure(band: &super::robust::Band, label: &str, color: RGBColor) -> Figure {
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
