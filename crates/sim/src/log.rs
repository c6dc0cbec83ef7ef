//! The per-step CSV log: one row per control step, columns [`HEADER`].
//!
//! `t` (s); the measured state `px..pz` (m), `qw..qz`, `vx..vz` (m/s); the command applied from
//! `t` on, `T` (N) and `wx..wz` (rad/s); the reference position and velocity `*_ref`; the
//! reference attitude by differential flatness `qw_ref..qz_ref` (`Row::quat_ref`); the position
//! error (m); the solver's times (us), QP iterations and status. `solve_us`, `prepare_us` and
//! `feedback_us` are wall-clock times ([`TIMING_COLUMNS`]); every other column is deterministic.

use crate::runner::RunResult;
use std::io::{self, Write};

/// The log's column names, in order.
pub const HEADER: &str = "t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,T,wx,wy,wz,px_ref,py_ref,pz_ref,vx_ref,vy_ref,vz_ref,\
qw_ref,qx_ref,qy_ref,qz_ref,pos_err_m,solve_us,prepare_us,feedback_us,qp_iters,status";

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
            ",{:.9},{:.3},{:.3},{:.3},{},{}",
            r.pos_err_m(),
            r.stats.solve_us,
            r.stats.prepare_us,
            r.stats.feedback_us,
            r.stats.qp_iters,
            r.stats.status
        )?;
    }
    w.flush()
}
