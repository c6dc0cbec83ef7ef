//! The per-step CSV log: one row per control step, columns [`HEADER`].
//!
//! `t` (s); the measured state `px..pz` (m), `qw..qz`, `vx..vz` (m/s); the command applied from
//! `t` on, `T` (N) and `wx..wz` (rad/s); the reference position and velocity `*_ref`; the
//! reference attitude by differential flatness `qw_ref..qz_ref` (`Row::quat_ref`); the position
//! error (m); the solver's times (us), QP iterations and status; `qp_fallback`, why the dual
//! active-set method gave up on the step's QP (`degenerate`, `too_many_active`, ...; empty when
//! it did not). `solve_us`, `prepare_us` and `feedback_us` are wall-clock times
//! ([`TIMING_COLUMNS`]); every other column is deterministic.

use crate::runner::RunResult;
use std::io::{self, Write};

/// The log's column names, in order.
pub const HEADER: &str = "t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,T,wx,wy,wz,px_ref,py_ref,pz_ref,vx_ref,vy_ref,vz_ref,\
qw_ref,qx_ref,qy_ref,qz_ref,pos_err_m,solve_us,prepare_us,feedback_us,qp_iters,status,qp_fallback";

/// The wall-clock columns of [`HEADER`] (all others repeat exactly from run to run).
pub const TIMING_COLUMNS: [&str; 3] = ["solve_us", "prepare_us", "feedback_us"];

/// Writes `run` as CSV: a header line, then one row per control step (the input applied at t).
pub fn write_csv(run: &RunResult, mut w: impl Write) -> io::Result<()> {
    writeln!(w, "{HEADER}")?;
    for r in &run.rows {
        let s = &r.state;
        write!(w, "{:.4}", r.t)?;
        for v in s.pos.iter().chain(&s.quat).chain(&s.vel) {
            write!(w, ",{v:.9}")?;
        }
        write!(w, ",{:.9}", r.cmd.thrust_n)?;
        for v in r
            .cmd
            .rates_rad_s
            .iter()
            .chain(&r.pos_ref)
            .chain(&r.vel_ref)
            .chain(&r.quat_ref)
        {
            write!(w, ",{v:.9}")?;
        }
        writeln!(
            w,
            ",{:.9},{:.3},{:.3},{:.3},{},{},{}",
            r.pos_err_m(),
            r.stats.solve_us,
            r.stats.prepare_us,
            r.stats.feedback_us,
            r.stats.qp_iters,
            r.stats.status,
            r.stats.qp_fallback.map_or("", |e| e.as_str())
        )?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{StepStats, StepStatus};
    use crate::metrics::Metrics;
    use crate::plant::{Command, State};
    use crate::runner::Row;
    use nanompc_ocp::qp::ActiveSetError;
    use nanompc_ocp::{Error, Status};

    fn row(t: f64, status: StepStatus, qp_fallback: Option<ActiveSetError>) -> Row {
        Row {
            t,
            state: State::at_rest([0.0, 0.0, 1.0]),
            cmd: Command::default(),
            pos_ref: [0.0, 0.0, 1.0],
            vel_ref: [0.0; 3],
            quat_ref: [1.0, 0.0, 0.0, 0.0],
            stats: StepStats {
                status,
                qp_fallback,
                ..StepStats::default()
            },
        }
    }

    #[test]
    fn each_step_logs_its_status_and_qp_fallback_and_the_metrics_count_them() {
        let converged = StepStatus::Solved(Status::Converged);
        let run = RunResult {
            scenario: "hover".into(),
            controller: "nmpc",
            period_s: 0.1,
            settled_from_s: 0.0,
            rows: vec![
                row(0.0, converged, None),
                row(0.1, converged, Some(ActiveSetError::Degenerate)),
                row(0.2, StepStatus::Failed(Error::NonFiniteState), None),
                row(0.3, converged, Some(ActiveSetError::Degenerate)),
            ],
        };
        let mut buf = Vec::new();
        write_csv(&run, &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], HEADER);
        let last_two = |l: &str| -> (String, String) {
            let c: Vec<&str> = l.split(',').collect();
            assert_eq!(c.len(), HEADER.split(',').count(), "{l}");
            (c[c.len() - 2].into(), c[c.len() - 1].into())
        };
        assert!(HEADER.ends_with(",status,qp_fallback"));
        assert_eq!(last_two(lines[1]), ("converged".into(), "".into()));
        assert_eq!(
            last_two(lines[2]),
            ("converged".into(), "degenerate".into())
        );
        assert_eq!(last_two(lines[3]), ("non_finite_state".into(), "".into()));
        let m = Metrics::of(&run);
        assert_eq!(m.status_counts.get("converged"), Some(&3));
        assert_eq!(m.status_counts.get("non_finite_state"), Some(&1));
        assert_eq!(m.status_counts.len(), 2);
        assert_eq!(m.qp_fallback_counts.get("degenerate"), Some(&2));
        assert_eq!(m.qp_fallback_counts.len(), 1);
    }
}
