//! `report.md`: the tables (Theorem 1, Tables 11, 6, 7, the steady-state errors of the cases)
//! and the figures, with the paper's values beside ours where it has them.

use super::history::History;
use super::{CaseRun, ControllerReport, FigureRef, STEADY_NAMES, STEADY_WINDOW_S};
use crate::analysis::hurwitz::HurwitzReport;
use crate::model::paper;
use crate::model::scenario::{Scenario, ALL_SCENARIOS};
use crate::sim::cost::AXES;
use crate::sim::physics::Physics;
use std::fmt::Write;

/// Everything the Markdown shows.
pub struct MarkdownInput<'a> {
    pub controllers: &'a [ControllerReport],
    pub physics: &'a Physics,
    pub figures: &'a [FigureRef],
    pub history: Option<&'a History>,
    /// Where the gains came from, e.g. "the paper's Tables 4 and 5".
    pub source: String,
    /// The command line that made the report.
    pub command: String,
    /// Extra remarks (warnings while reading a run directory, ...).
    pub notes: &'a [String],
}

/// A number in a table: 4 significant digits (trailing zeros dropped), scientific outside
/// [1e-3, 1e5).
pub fn g(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.3e}");
    }
    let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("–".into(), g)
}

fn paper_of(c: &ControllerReport) -> Option<paper::Published> {
    c.paper_kind.as_deref().and_then(paper::published)
}

/// The controllers that have a step-test run, with that run.
fn step_runs(ctrls: &[ControllerReport]) -> impl Iterator<Item = (&ControllerReport, &CaseRun)> {
    ctrls
        .iter()
        .filter_map(|c| c.run(Scenario::Step).map(|r| (c, r)))
}

fn figure(md: &mut String, figs: &[FigureRef], stem: &str) {
    if let Some(f) = figs.iter().find(|f| f.stem == stem) {
        let _ = writeln!(
            md,
            "![{}]({}.png)\n\n*{}* ([SVG]({}.svg))\n",
            f.caption, f.stem, f.caption, f.stem
        );
    }
}

/// Theorem 1's table for one controller.
pub fn hurwitz_table(md: &mut String, h: &HurwitzReport) {
    let _ = writeln!(
        md,
        "| loop | h | k1 ∈ [k11, k11+k12/2] | k2 ∈ [k21, k21+k22/2] | k3 ∈ [k31, k31+k32/2] | min Δ1 | min Δ2 | min Δ3 | ratio h·k11·k21/(k31+k32/2) | max \\|α−1\\| | verdict |"
    );
    let _ = writeln!(md, "|---|---:|---|---|---|---:|---:|---:|---:|---:|---|");
    for l in &h.loops {
        let verdict = if l.passes {
            "pass".to_string()
        } else {
            format!("**FAIL** ({})", l.failing())
        };
        let _ = writeln!(
            md,
            "| {} | {} | [{}, {}] | [{}, {}] | [{}, {}] | {} | {} | {} | {} | {} | {} |",
            l.name,
            g(l.h),
            g(l.k1[0]),
            g(l.k1[1]),
            g(l.k2[0]),
            g(l.k2[1]),
            g(l.k3[0]),
            g(l.k3[1]),
            g(l.delta1),
            g(l.delta2),
            g(l.delta3),
            g(l.ratio),
            g(l.alpha_max_dev),
            verdict
        );
    }
}

/// The whole `report.md`.
pub fn markdown(inp: &MarkdownInput) -> String {
    let ctrls = inp.controllers;
    let ph = inp.physics;
    let mut md = String::new();
    let names: Vec<&str> = ctrls.iter().map(|c| c.label.as_str()).collect();
    let _ = writeln!(
        md,
        "# Quadrotor controller report: {}\n",
        names.join(" vs ")
    );
    let _ = writeln!(
        md,
        "Gains: {}. Made by `{}`; the numbers are those `quadtune-gpu simulate --json \
         --backend reference` prints for the same gains, configuration and scenario (`report.json` has them all).\n",
        inp.source, inp.command
    );
    let _ = writeln!(
        md,
        "Simulation: RK4, dt = {} s; horizons step {} s, circle {} s, helix {} s, square {} s. \
         Reading of the paper: `{}`.\n",
        ph.sim.dt,
        ph.sim.horizon_for(Scenario::Step),
        ph.sim.horizon_for(Scenario::Circle),
        ph.sim.horizon_for(Scenario::Helix),
        ph.sim.horizon_for(Scenario::Square),
        serde_json::to_string(&ph.reading).unwrap_or_default()
    );
    for n in inp.notes {
        let _ = writeln!(md, "> Note: {n}\n");
    }

    // Theorem 1.
    let _ = writeln!(
        md,
        "## Stability: Theorem 1 (Routh-Hurwitz over the gain sectors)\n"
    );
    let _ = writeln!(
        md,
        "Each loop of the linearised model is η'' = h·U with h = 1 (x, y), 1/m (z), 1/Ix, 1/Iy, \
         1/Iz (φ, θ, ψ). With α = 1 (Assumption 1) the closed loop has the characteristic \
         polynomial λ³ + h·k2·λ² + h·k1·λ + h·k3 (k1 on e, k2 on ė, k3 on ∫e), and \
         Δ1 = h·k2, Δ2 = h²·k1·k2 − h·k3, Δ3 = h·k3·Δ2. The minima are over the sector box; \
         the deciding corner is (k11, k21, k31 + k32/2). A loop passes when all three are \
         positive; the ratio is the factor by which the integral gain could grow before \
         the worst corner loses stability (pass ⇔ ratio > 1 with k21, k31 > 0). The check \
         concerns the linearised, decoupled loops only.\n"
    );
    for c in ctrls {
        let verdict = if c.hurwitz.passes() {
            "passes in every loop".to_string()
        } else {
            format!("FAILS in {}", c.hurwitz.failing_loops().join(", "))
        };
        let _ = writeln!(md, "### {}: {verdict}\n", c.label);
        hurwitz_table(&mut md, &c.hurwitz);
        let _ = writeln!(md);
    }

    // Step test.
    let _ = writeln!(md, "## Step test (Tables 6, 7 and 11)\n");
    let _ = writeln!(
        md,
        "Unit steps on x, y, altitude and ψ at t = 0 from rest, {} s. \"paper\" columns: the \
         paper's published value for its own gains (shown only for the paper's controllers).\n",
        ph.sim.horizon_for(Scenario::Step)
    );
    for (c, r) in step_runs(ctrls) {
        if r.analysis.costs.diverged {
            let _ = writeln!(
                md,
                "> **{}** diverged on the step test after {} steps; its numbers cover the run \
                 up to then and its OPI is the divergence penalty.\n",
                c.label, r.analysis.costs.steps
            );
        }
    }
    let _ = writeln!(md, "### Table 11: performance indices per axis\n");
    let _ = writeln!(
        md,
        "| axis | controller | ITAE | paper | USQR | paper | opi_i (eq. 19) |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|");
    for (a, name) in AXES.iter().enumerate() {
        let col = paper::TABLE_AXES.iter().position(|&k| k == a);
        for (c, r) in step_runs(ctrls) {
            let ax = &r.analysis.axes[a];
            let p = paper_of(c);
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {} | {} |",
                c.label,
                g(ax.itae),
                opt(p.zip(col).map(|(p, i)| p.itae[i])),
                g(ax.usqr),
                opt(p.zip(col).map(|(p, i)| p.usqr[i])),
                g(ax.opi)
            );
        }
    }
    for (c, r) in step_runs(ctrls) {
        let _ = writeln!(
            md,
            "| **OPI** | {} | | | | {} | **{}** |",
            c.label,
            opt(paper_of(c).map(|p| p.opi)),
            g(r.analysis.costs.opi)
        );
    }
    let _ = writeln!(md, "\n(The OPI row's \"paper\" value is Table 11's OPI.)\n");

    let _ = writeln!(md, "### Table 6: rise time, settling time, overshoot\n");
    let _ = writeln!(
        md,
        "| axis | controller | t_r (s) | paper | t_s (s) | paper | M_p (%) | paper |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|");
    for (col, &a) in paper::TABLE_AXES.iter().enumerate() {
        for (c, r) in step_runs(ctrls) {
            let ax = &r.analysis.axes[a];
            let p = paper_of(c);
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                AXES[a],
                c.label,
                opt(ax.rise_s),
                opt(p.map(|p| p.rise_s[col])),
                opt(ax.settle_s),
                opt(p.map(|p| p.settle_s[col])),
                opt(ax.overshoot_pct),
                opt(p.map(|p| p.overshoot_pct[col])),
            );
        }
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "### Table 7: roll and pitch peaks (rad)\n");
    let _ = writeln!(
        md,
        "| controller | φ min | paper | φ max | paper | θ min | paper | θ max | paper |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (c, r) in step_runs(ctrls) {
        let (phi, th) = (&r.analysis.axes[3], &r.analysis.axes[4]);
        let p = paper_of(c);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.label,
            g(phi.min),
            opt(p.map(|p| p.phi_peaks.0)),
            g(phi.max),
            opt(p.map(|p| p.phi_peaks.1)),
            g(th.min),
            opt(p.map(|p| p.theta_peaks.0)),
            g(th.max),
            opt(p.map(|p| p.theta_peaks.1)),
        );
    }
    let _ = writeln!(
        md,
        "\n(Table 7 labels its rows \"θ\" and \"ψ\" under the caption \"Roll and Pitch\"; we read \
         the first as φ and the second as θ: the labels shifted by one, as the sign pattern of \
         our responses suggests; see docs/reproduction.md.)\n"
    );
    for (stem, _) in super::plot::STEP_FIGURES {
        figure(&mut md, inp.figures, stem);
    }

    // Trajectory cases.
    let _ = writeln!(md, "## Trajectory cases (Tables 8-10)\n");
    let _ = writeln!(
        md,
        "Start at x = y = z = 0.1 m (height 0.1 m), the rest of the states zero. \
         **Steady-state window:** the last {w:.0} s of each run, [T − {w:.0} s, T] with both ends \
         included — one full period (2π/0.1π = {w:.0} s) of the circle and the helix \
         (with these horizons: {windows}). The error is e = reference − output at every integration \
         step in the window (altitude h = −z); we give its RMS and its peak |e| in % of 1 m \
         (1 rad for ψ: the circle's radius and the height of the steps). The paper quotes one \
         percentage per axis for the circle without saying which statistic; we show its values \
         beside ours.\n",
        w = STEADY_WINDOW_S,
        windows = ALL_SCENARIOS
            .iter()
            .filter(|&&sc| sc != Scenario::Step)
            .map(|&sc| {
                let [a, b] = super::steady_window(ph.sim.horizon_for(sc));
                format!("[{a:.0}, {b:.0}] s for the {}", sc.name())
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "| case | controller | window (s) | e_x % RMS / peak | paper e_x % | e_y % RMS / peak | paper e_y % | e_z % RMS / peak | paper e_z % | e_ψ % RMS / peak | OPI |"
    );
    let _ = writeln!(md, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for s in [Scenario::Circle, Scenario::Helix, Scenario::Square] {
        for c in ctrls {
            let Some(r) = c.run(s) else { continue };
            let pp = if s == Scenario::Circle {
                c.paper_kind
                    .as_deref()
                    .and_then(paper::circle_steady_state_pct)
            } else {
                None
            };
            let opi = if r.analysis.costs.diverged {
                format!("diverged ({})", g(r.analysis.costs.opi))
            } else {
                g(r.analysis.costs.opi)
            };
            match &r.steady {
                Some(ss) => {
                    let e = |k: usize| format!("{} / {}", g(ss.rms_pct[k]), g(ss.peak_pct[k]));
                    let _ = writeln!(
                        md,
                        "| {} | {} | [{}, {}] | {} | {} | {} | {} | {} | {} | {} | {} |",
                        s.name(),
                        c.label,
                        g(ss.window_s[0]),
                        g(ss.window_s[1]),
                        e(0),
                        opt(pp.map(|p| p[0])),
                        e(1),
                        opt(pp.map(|p| p[1])),
                        e(2),
                        opt(pp.map(|p| p[2])),
                        e(3),
                        opi
                    );
                }
                None => {
                    let _ = writeln!(
                        md,
                        "| {} | {} | – | no samples in the window (diverged) | | | | | | | {} |",
                        s.name(),
                        c.label,
                        opi
                    );
                }
            }
        }
    }
    let _ = writeln!(md, "\nITAE and USQR of every axis on every case:\n");
    let _ = writeln!(
        md,
        "| case | controller | {} | {} |",
        AXES.map(|a| format!("ITAE {a}")).join(" | "),
        AXES.map(|a| format!("USQR {a}")).join(" | ")
    );
    let _ = writeln!(md, "|---|---|{}", "---:|".repeat(12));
    for s in ALL_SCENARIOS {
        for c in ctrls {
            let Some(r) = c.run(s) else { continue };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                s.name(),
                c.label,
                r.analysis
                    .axes
                    .iter()
                    .map(|a| g(a.itae))
                    .collect::<Vec<_>>()
                    .join(" | "),
                r.analysis
                    .axes
                    .iter()
                    .map(|a| g(a.usqr))
                    .collect::<Vec<_>>()
                    .join(" | "),
            );
        }
    }
    let _ = writeln!(md);
    for s in [Scenario::Circle, Scenario::Helix, Scenario::Square] {
        let _ = writeln!(md, "### {}\n", s.name());
        figure(&mut md, inp.figures, &format!("{}_paths", s.name()));
        figure(&mut md, inp.figures, &format!("{}_time", s.name()));
    }

    if let Some(h) = inp.history {
        let _ = writeln!(md, "## GA convergence\n");
        let _ = writeln!(
            md,
            "{} generations read from `history.csv`{}{}; best OPI {}.\n",
            h.rows.len(),
            if h.skipped > 0 {
                format!(" ({} unreadable lines skipped)", h.skipped)
            } else {
                String::new()
            },
            if h.missing_columns.is_empty() {
                String::new()
            } else {
                format!(" (columns not found: {})", h.missing_columns.join(", "))
            },
            opt(h.final_best())
        );
        figure(&mut md, inp.figures, "convergence");
    }
    let _ = writeln!(
        md,
        "---\nSteady-state error axes: {}. Figures are PNG (embedded) and SVG (linked).",
        STEADY_NAMES.join(", ")
    );
    md
}
