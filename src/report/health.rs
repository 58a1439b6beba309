//! The report's loop-health and scenario-set sections: the oscillation measure per loop (a
//! flag on loops above `oscillation.tolerance`), how long each rotor sat at a limit, and the
//! aggregate of the per-instance OPIs over a `[scenarios]` set.

use super::markdown::g;
use super::robust::Saturation;
use super::FigureRef;
use crate::instances::stats::Summary;
use crate::sim::cost::AXES;
use crate::sim::physics::Physics;
use std::fmt::Write;

/// One run's health: a controller on a scenario.
pub struct HealthRow {
    pub label: String,
    pub scenario: String,
    pub oscillation: [f64; 6],
    pub saturation: Option<Saturation>,
}

/// One controller over a scenario set.
pub struct SetRow {
    pub label: String,
    pub summary: Summary,
    pub instances: usize,
    pub diverged: usize,
    /// Instances with a loop above its oscillation tolerance.
    pub unsettled: usize,
    /// Largest oscillation measure per loop over the instances.
    pub max_oscillation: [f64; 6],
    /// Largest share of samples any rotor sat at a limit, over the instances.
    pub worst_saturation: Option<f64>,
    /// Figure stems of the bands.
    pub figures: Vec<String>,
}

fn pct(v: f64) -> String {
    format!("{:.1}", 100.0 * v)
}

/// "value" or "value !" when above the tolerance.
fn flagged(v: f64, tol: f64) -> String {
    if v <= tol {
        g(v)
    } else {
        format!("**{} !**", g(v))
    }
}

/// The loop-health section of report.md.
pub fn health_section(rows: &[HealthRow], physics: &Physics) -> String {
    let mut md = String::new();
    let osc = &physics.oscillation;
    let _ = writeln!(md, "## Loop health: oscillation and rotor limits\n");
    let _ = writeln!(
        md,
        "Oscillation measure: the RMS rate of change of each loop's control signal over the \
         last {} s of the run (U_x, U_y in m/s³, f_t in N/s, τ in N m/s); **!** marks a loop \
         above its `oscillation.tolerance` ({}).\n",
        g(osc.window),
        AXES.iter()
            .zip(&osc.tolerance)
            .map(|(a, t)| format!("{a} {}", g(*t)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "| controller | case | {} |\n|---|---|{}",
        AXES.join(" | "),
        "---|".repeat(6)
    );
    for r in rows {
        let cells: Vec<String> = (0..6)
            .map(|l| flagged(r.oscillation[l], osc.tolerance[l]))
            .collect();
        table_row(&mut md, &r.label, &r.scenario, &cells);
    }
    let _ = writeln!(md);
    if physics.rotors.enabled {
        let _ = writeln!(
            md,
            "Rotor limits (`[rotors]`, ω_max = {} rad/s, thrust-to-weight {}): % of samples at \
             which each rotor's commanded speed sat at 0 / at ω_max.\n",
            g(physics.rotors.max_speed),
            g(physics.rotors.thrust_to_weight(&physics.vehicle))
        );
        let _ = writeln!(
            md,
            "| controller | case | rotor 1 | rotor 2 | rotor 3 | rotor 4 |\n|---|---|---|---|---|---|"
        );
        for r in rows {
            if let Some(s) = &r.saturation {
                let cells: Vec<String> = (0..4)
                    .map(|i| format!("{} / {}", pct(s.at_zero[i]), pct(s.at_max[i])))
                    .collect();
                table_row(&mut md, &r.label, &r.scenario, &cells);
            }
        }
        let _ = writeln!(md);
    } else {
        let _ = writeln!(md, "Rotor limits: off (`[rotors] enabled = false`).\n");
    }
    md
}

/// The scenario-set section of report.md.
pub fn set_section(
    rows: &[SetRow],
    what: &str,
    figures: &[FigureRef],
    physics: &Physics,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "## Scenario set\n");
    let alpha = rows.first().map_or(0.2, |r| r.summary.alpha);
    let _ = writeln!(
        md,
        "{what}. Per controller: mean, worst and CVaR_{} (mean of the worst {} % of the \
         instances) of the per-instance OPI (eq. 19, or the divergence penalty), from the CPU \
         f64 reference.\n",
        g(alpha),
        g(100.0 * alpha)
    );
    let _ = writeln!(
        md,
        "| controller | instances | mean OPI | worst | CVaR | diverged | unsettled | worst rotor % |\n\
         |---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            r.label,
            r.instances,
            g(r.summary.mean),
            g(r.summary.worst),
            g(r.summary.cvar),
            r.diverged,
            r.unsettled,
            r.worst_saturation.map_or("–".into(), pct)
        );
    }
    let _ = writeln!(
        md,
        "\n*unsettled*: instances with some loop above its oscillation tolerance; *worst rotor \
         %*: the largest share of samples any rotor sat at 0 or ω_max in any instance.\n"
    );
    let _ = writeln!(
        md,
        "Largest oscillation measure per loop over the instances:\n\n| controller | {} |\n|---|{}",
        AXES.join(" | "),
        "---|".repeat(6)
    );
    for r in rows {
        let cells: Vec<String> = (0..6)
            .map(|l| flagged(r.max_oscillation[l], physics.oscillation.tolerance[l]))
            .collect();
        let _ = writeln!(md, "| {} | {} |", r.label, cells.join(" | "));
    }
    let _ = writeln!(md);
    for r in rows {
        for stem in &r.figures {
            if let Some(f) = figures.iter().find(|f| &f.stem == stem) {
                let _ = writeln!(
                    md,
                    "![{}]({}.png)\n\n*{}* ([SVG]({}.svg))\n",
                    f.caption, f.stem, f.caption, f.stem
                );
            }
        }
    }
    md
}

/// One markdown row: the controller, the case, then the cells.
fn table_row(md: &mut String, label: &str, scenario: &str, cells: &[String]) {
    let _ = writeln!(md, "| {label} | {scenario} | {} |", cells.join(" | "));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loops_above_tolerance_are_flagged() {
        let physics = Physics::default();
        let mut osc = [0.0; 6];
        osc[4] = 10.0 * physics.oscillation.tolerance[4];
        let md = health_section(
            &[HealthRow {
                label: "C".into(),
                scenario: "step".into(),
                oscillation: osc,
                saturation: None,
            }],
            &physics,
        );
        let row = md.lines().find(|l| l.starts_with("| C |")).unwrap();
        assert_eq!(row.matches('!').count(), 1, "{row}");
        assert!(row.contains(&format!("**{} !**", g(osc[4]))), "{row}");
        assert!(md.contains("Rotor limits: off"));
    }
}
