//! The steady-state errors of the trajectory cases (src/report/mod.rs) and the tuning
//! history reader (src/report/history.rs).

use quadtune::analysis::{analyse, tracked_outputs};
use quadtune::config::Config;
use quadtune::model::paper;
use quadtune::model::scenario::Scenario;
use quadtune::report::history::History;
use quadtune::report::{steady_window, CaseRun, SteadyState, STEADY_WINDOW_S};

fn paper_config(kind: &str) -> Config {
    let p = format!("{}/configs/paper-{kind}.toml", env!("CARGO_MANIFEST_DIR"));
    Config::load(std::path::Path::new(&p)).unwrap()
}

#[test]
fn window_is_the_last_full_circle_period() {
    assert!((STEADY_WINDOW_S - 20.0).abs() < 1e-12);
    assert_eq!(steady_window(50.0), [30.0, 50.0]);
    assert_eq!(steady_window(100.0), [80.0, 100.0]);
    assert_eq!(steady_window(10.0), [0.0, 10.0]);
}

#[test]
fn circle_errors_are_computed_over_the_window() {
    for kind in ["lpid", "nlpid"] {
        let cfg = paper_config(kind);
        let ph = cfg.physics();
        let a = analyse(&ph, &cfg.gains, Scenario::Circle, 1);
        let ss = SteadyState::of_run(&a, &ph).unwrap();
        assert_eq!(ss.window_s, [30.0, 50.0]);
        // Recompute by hand: every step with 30 <= t <= 50, e = r - y, altitude h = -z.
        let mut n = 0;
        let mut sq = [0.0; 4];
        let mut peak = [0.0f64; 4];
        for p in &a.trace {
            if p.t < 30.0 - 1e-9 || p.t > 50.0 + 1e-9 {
                continue;
            }
            let y = tracked_outputs(p, -1.0);
            for (k, ax) in [0, 1, 2, 5].into_iter().enumerate() {
                let e = p.reference[k] - y[ax];
                sq[k] += e * e;
                peak[k] = peak[k].max(e.abs());
            }
            n += 1;
        }
        assert_eq!(n, 20001);
        assert_eq!(ss.samples, n);
        for k in 0..4 {
            let rms = 100.0 * (sq[k] / n as f64).sqrt();
            assert!(
                (ss.rms_pct[k] - rms).abs() <= 1e-9 * rms.max(1e-9),
                "{kind} {k}"
            );
            assert!((ss.peak_pct[k] - 100.0 * peak[k]).abs() <= 1e-12);
        }
        // The circle is tracked with an error of the size the paper reports (tens of % for
        // LPID, a few % for NLPID), and z converges (e_z ~ 0).
        let (ex, ey, ez) = (ss.rms_pct[0], ss.rms_pct[1], ss.rms_pct[2]);
        if kind == "lpid" {
            assert!(ex > 10.0 && ey > 10.0, "{ex} {ey}");
        } else {
            assert!(ex < 10.0 && ey < 10.0, "{ex} {ey}");
        }
        assert!(ez < 0.1, "{ez}");
        // The window matters: including the transient (from t = 0) changes the numbers.
        let all = SteadyState::of(&a.trace, [0.0, 50.0], -1.0).unwrap();
        assert!(all.peak_pct[1] > ss.peak_pct[1]);

        // CaseRun keeps these numbers after thinning the trace for the figures.
        let run = CaseRun::from_full(a, &ph);
        assert_eq!(run.steady.as_ref(), Some(&ss));
        assert!(run.analysis.trace.len() <= 50_000 / 5 + 2);
        assert_eq!(run.analysis.trace.last().unwrap().t, 50.0);
    }
}

#[test]
fn no_samples_in_the_window_gives_none() {
    let cfg = paper_config("nlpid");
    let ph = cfg.physics();
    let a = analyse(&ph, &paper::nlpid_gains(), Scenario::Step, 1000);
    assert!(SteadyState::of(&a.trace, [60.0, 80.0], -1.0).is_none());
    assert!(SteadyState::of(&[], [0.0, 1.0], -1.0).is_none());
}

#[test]
fn history_reads_the_documented_columns() {
    let h = History::parse(
        "generation,best,mean,std,diverged,evals_per_s,elapsed_s\n\
         0,5.5,100.0,3.0,4,1000.0,0.5\n\
         1,3.25,80.0,2.0,3,1100.0,1.0\n",
    );
    assert_eq!(h.rows.len(), 2);
    assert!(h.missing_columns.is_empty());
    assert_eq!(h.skipped, 0);
    let r = h.rows[1];
    assert_eq!(r.generation, 1.0);
    assert_eq!(r.best, Some(3.25));
    assert_eq!(r.mean, Some(80.0));
    assert_eq!(r.std, Some(2.0));
    assert_eq!(r.diverged, Some(3.0));
    assert_eq!(r.evals_per_s, Some(1100.0));
    assert_eq!(r.elapsed_s, Some(1.0));
    assert_eq!(h.final_best(), Some(3.25));
    assert!(h.has_curve());
}

#[test]
fn history_is_tolerant() {
    // Reordered and extra columns, a missing column, comments, blank lines, NaN / inf / empty
    // cells, CRLF, quotes, a line with no number at all.
    let h = History::parse(
        "# written by the tuner\r\n\
         \"elapsed_s\", Best ,generation,extra,mean\r\n\
         0.5,5.5,0,x,1e6\r\n\
         \r\n\
         1.0,NaN,1,y,inf\r\n\
         not,a,number,at,all\r\n\
         1.5,,2,z,\r\n\
         2.0,1.25,3,w,40\r\n",
    );
    assert_eq!(h.rows.len(), 4);
    assert_eq!(h.skipped, 1);
    assert_eq!(h.missing_columns, vec!["std", "diverged", "evals_per_s"]);
    assert_eq!(h.rows[0].best, Some(5.5));
    assert_eq!(h.rows[0].mean, Some(1e6));
    assert_eq!(h.rows[0].elapsed_s, Some(0.5));
    assert_eq!(h.rows[1].best, None);
    assert_eq!(h.rows[1].mean, None);
    assert_eq!(h.rows[2].best, None);
    assert_eq!(h.rows[3].generation, 3.0);
    assert_eq!(h.rows[3].diverged, None);
    assert_eq!(h.final_best(), Some(1.25));

    // No header: the documented order.
    let h = History::parse("0,2.0,3.0,1.0,0,10,0.1\n1,1.0,2.0,1.0,0,10,0.2\n");
    assert_eq!(h.rows.len(), 2);
    assert_eq!(h.rows[1].best, Some(1.0));
    assert_eq!(h.rows[1].elapsed_s, Some(0.2));

    // Empty or header-only: nothing to plot.
    assert!(!History::parse("").has_curve());
    assert!(!History::parse("generation,best\n").has_curve());
    assert_eq!(History::parse("").final_best(), None);
}
