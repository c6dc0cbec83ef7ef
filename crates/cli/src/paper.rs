//! `nanompc paper`: the paper's four experiments in the paper's settings, and its table of solver
//! times with our tracking metrics beside it.

use crate::outputs::Outcome;
use serde::Serialize;
use std::fmt::Write as _;

/// What the paper reports for one experiment (its text, section 5; "CPU sec" converted to ms).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperTimes {
    /// Average solver time in ms.
    pub avg_ms: f64,
    /// Maximum solver time in ms.
    pub max_ms: f64,
    /// A remark on the figures, if any.
    pub note: Option<&'static str>,
}

/// The paper's reported solver times for scenario `name`.
pub fn paper_times(name: &str) -> Option<PaperTimes> {
    Some(match name {
        // "The average solver computation time is 0.00010268 CPU sec while the solver maximum
        // computation time is 0.000493765 CPU sec."
        "hover" => PaperTimes {
            avg_ms: 0.10268,
            max_ms: 0.493765,
            note: None,
        },
        // "9.0456e-5 CPU sec, and the solver maximum computation time is 42.861e-5 CPU sec."
        "steps" => PaperTimes {
            avg_ms: 0.090456,
            max_ms: 0.42861,
            note: None,
        },
        // "The average solver computation time for takeoff_cruise_land is 0.01587208s while the
        // solver maximum computation time is 0.00968526s."
        "takeoff-cruise-land" => PaperTimes {
            avg_ms: 15.87208,
            max_ms: 9.68526,
            note: Some(
                "as printed in the paper's text; inconsistent: the average exceeds the maximum",
            ),
        },
        // "The average solver computation time for helical trajectory tracking is 0.003206390s
        // while the solver maximum computation time is 0.00597095."
        "helix" => PaperTimes {
            avg_ms: 3.20639,
            max_ms: 5.97095,
            note: None,
        },
        _ => return None,
    })
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct PaperRow {
    /// Scenario.
    pub scenario: String,
    /// The paper's figures.
    pub paper: Option<PaperTimes>,
    /// Our average solver time per step in ms.
    pub avg_ms: f64,
    /// Our maximum in ms (includes the first, cold step).
    pub max_ms: f64,
    /// Our median in ms.
    pub median_ms: f64,
    /// Position RMSE over the run, m.
    pub rmse_pos_m: f64,
    /// Position RMSE from `settled_from_s` on, m.
    pub rmse_pos_settled_m: f64,
    /// Start of the settled window, s.
    pub settled_from_s: f64,
    /// Largest position error, m.
    pub max_pos_err_m: f64,
    /// Steps that failed.
    pub failures: usize,
    /// Control steps.
    pub steps: usize,
}

impl PaperRow {
    /// The row of a finished run.
    pub fn of(o: &Outcome) -> Self {
        let m = &o.summary.metrics;
        Self {
            scenario: o.summary.scenario.clone(),
            paper: paper_times(&o.summary.scenario),
            avg_ms: m.solve_us.mean / 1e3,
            max_ms: m.solve_us.max / 1e3,
            median_ms: m.solve_us.median / 1e3,
            rmse_pos_m: m.rmse_pos_m,
            rmse_pos_settled_m: m.rmse_pos_settled_m,
            settled_from_s: o.summary.settled_from_s,
            max_pos_err_m: m.max_pos_err_m,
            failures: m.failures,
            steps: m.steps,
        }
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// A length in m: 5 decimals, e-notation below 0.1 mm.
fn metres(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-4 {
        format!("{x:.2e}")
    } else {
        format!("{x:.5}")
    }
}

/// The table as markdown (also what the command prints).
pub fn table_markdown(rows: &[PaperRow]) -> String {
    let mut s = String::new();
    s.push_str(
        "| experiment | paper avg (ms) | paper max (ms) | nanompc avg (ms) | nanompc max (ms) | \
         nanompc median (ms) | RMSE (m) | settled RMSE (m) | max error (m) | failures |\n",
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        let mark = if r.paper.and_then(|p| p.note).is_some() {
            " (a)"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "| {} | {}{mark} | {}{mark} | {:.4} | {:.4} | {:.4} | {} | {} | {} | {} |",
            r.scenario,
            opt(r.paper.map(|p| p.avg_ms), 6),
            opt(r.paper.map(|p| p.max_ms), 6),
            r.avg_ms,
            r.max_ms,
            r.median_ms,
            metres(r.rmse_pos_m),
            metres(r.rmse_pos_settled_m),
            metres(r.max_pos_err_m),
            r.failures
        );
    }
    let mut notes: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            r.paper
                .and_then(|p| p.note)
                .map(|n| format!("{}: {n}", r.scenario))
        })
        .collect();
    notes.dedup();
    if !notes.is_empty() {
        s.push('\n');
        for n in notes {
            let _ = writeln!(s, "(a) {n}.");
        }
    }
    s
}

/// DIR/paper.md: the table with how it was made.
pub fn paper_markdown(rows: &[PaperRow], command: &str) -> String {
    let mut s = String::from("# The paper's experiments, reproduced by nanompc\n\n");
    let _ = writeln!(
        s,
        "Made by `{command}`: the `paper` preset (42 g vehicle, N = 10, tf = 1 s, 10 Hz, 20 s, \
         ERK 4 stages x 3 steps, RTI with full condensing, the plain reference), one folder per \
         experiment with its log, summary, configuration, figures, animation and report.\n"
    );
    s.push_str(
        "Solver time is wall clock per control step (both RTI phases, the first cold step \
         included). The paper's times are its text's \"CPU sec\" figures in ms (acados on the \
         authors' machine); ours are from this machine, so compare orders of magnitude. \
         Tracking errors are the 3-D position error at the control instants; the settled \
         RMSE counts t >= 5 s.\n\n",
    );
    s.push_str(&table_markdown(rows));
    s.push_str("\nPer experiment: ");
    let links: Vec<String> = rows
        .iter()
        .map(|r| format!("[{0}]({0}/report.md)", r.scenario))
        .collect();
    s.push_str(&links.join(", "));
    s.push('\n');
    s
}
