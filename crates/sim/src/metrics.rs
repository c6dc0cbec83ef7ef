//! Summary statistics of a run.

use crate::controller::StepStatus;
use crate::runner::RunResult;
use nanompc_ocp::Status;
use serde::Serialize;
use std::collections::BTreeMap;

/// Order statistics of per-step solver times.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TimeStats {
    /// Median in microseconds.
    pub median: f64,
    /// Mean.
    pub mean: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl TimeStats {
    /// Statistics of `v` (all zero for an empty slice).
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let mut s = v.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        Self {
            median: percentile_sorted(&s, 0.5),
            mean: s.iter().sum::<f64>() / s.len() as f64,
            p99: percentile_sorted(&s, 0.99),
            max: s[s.len() - 1],
        }
    }
}

/// Nearest-rank percentile of sorted data (`q` in [0, 1]); the median of an even count is the
/// mean of the two middle values.
pub fn percentile_sorted(s: &[f64], q: f64) -> f64 {
    if s.is_empty() {
        return f64::NAN;
    }
    if q == 0.5 {
        let n = s.len();
        return if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        };
    }
    let rank = (q * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// Tracking and solver metrics of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Control steps.
    pub steps: usize,
    /// RMS of the 3-D position error at the control instants, whole run.
    pub rmse_pos_m: f64,
    /// The same from `settled_from_s` on.
    pub rmse_pos_settled_m: f64,
    /// Largest position error.
    pub max_pos_err_m: f64,
    /// Position error at the last control instant.
    pub final_pos_err_m: f64,
    /// Whole-step solver time.
    pub solve_us: TimeStats,
    /// Median of the preparation phase.
    pub prepare_us_median: f64,
    /// Median of the feedback phase.
    pub feedback_us_median: f64,
    /// Mean QP iterations per step.
    pub qp_iters_mean: f64,
    /// Largest QP iteration count.
    pub qp_iters_max: usize,
    /// Steps that ended in an error (safe command applied).
    pub failures: usize,
    /// Steps whose QP stopped at its iteration limit.
    pub qp_not_converged: usize,
    /// Largest violation of the controller's path constraints by the measured state (the
    /// largest positive row value `h(x)`: metres for obstacles, walls and the floor; 0 without
    /// constraints).
    pub constraint_violation_max: f64,
    /// Largest soft slack of any step's QP (0 without constraints).
    pub slack_max: f64,
    /// Steps whose QP had to soften the constraints (status `softened`).
    pub softened_steps: usize,
    /// Steps whose QP the path constraints shaped (its unconstrained step violated one).
    pub constrained_steps: usize,
    /// Steps per status name (the log's `status` column: `converged`, `softened`,
    /// `non_finite_state`, `ok`, ...).
    pub status_counts: BTreeMap<&'static str, usize>,
    /// Steps whose QP the dual active-set method gave up on, per reason (the log's
    /// `qp_fallback` column: `degenerate`, `too_many_active`, ...); empty when it never did.
    pub qp_fallback_counts: BTreeMap<&'static str, usize>,
}

/// How often each name occurs (`None`s left out).
fn count(names: impl Iterator<Item = Option<&'static str>>) -> BTreeMap<&'static str, usize> {
    let mut m = BTreeMap::new();
    for n in names.flatten() {
        *m.entry(n).or_insert(0) += 1;
    }
    m
}

impl Metrics {
    /// Computes the metrics of `run`.
    pub fn of(run: &RunResult) -> Self {
        let rows = &run.rows;
        let errs: Vec<f64> = rows.iter().map(|r| r.pos_err_m()).collect();
        let rms = |e: &mut dyn Iterator<Item = f64>| {
            let (s, n) = e.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        let settled = &mut rows
            .iter()
            .zip(&errs)
            .filter(|(r, _)| r.t >= run.settled_from_s - 1e-9)
            .map(|(_, e)| *e);
        let solve: Vec<f64> = rows.iter().map(|r| r.stats.solve_us).collect();
        let prep: Vec<f64> = rows.iter().map(|r| r.stats.prepare_us).collect();
        let fb: Vec<f64> = rows.iter().map(|r| r.stats.feedback_us).collect();
        let qp: Vec<usize> = rows.iter().map(|r| r.stats.qp_iters).collect();
        Self {
            steps: rows.len(),
            rmse_pos_m: rms(&mut errs.iter().copied()),
            rmse_pos_settled_m: rms(settled),
            max_pos_err_m: errs.iter().copied().fold(0.0, f64::max),
            final_pos_err_m: errs.last().copied().unwrap_or(f64::NAN),
            solve_us: TimeStats::of(&solve),
            prepare_us_median: TimeStats::of(&prep).median,
            feedback_us_median: TimeStats::of(&fb).median,
            qp_iters_mean: if qp.is_empty() {
                0.0
            } else {
                qp.iter().sum::<usize>() as f64 / qp.len() as f64
            },
            qp_iters_max: qp.iter().copied().max().unwrap_or(0),
            failures: rows.iter().filter(|r| r.stats.failed).count(),
            qp_not_converged: rows
                .iter()
                .filter(|r| r.stats.status == StepStatus::Solved(Status::QpNotConverged))
                .count(),
            constraint_violation_max: rows
                .iter()
                .map(|r| r.stats.constraint_violation)
                .fold(0.0, f64::max),
            slack_max: rows.iter().map(|r| r.stats.slack_max).fold(0.0, f64::max),
            softened_steps: rows
                .iter()
                .filter(|r| r.stats.status == StepStatus::Solved(Status::Softened))
                .count(),
            constrained_steps: rows.iter().filter(|r| r.stats.constrained).count(),
            status_counts: count(rows.iter().map(|r| Some(r.stats.status.as_str()))),
            qp_fallback_counts: count(rows.iter().map(|r| r.stats.qp_fallback.map(|e| e.as_str()))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        let s = TimeStats::of(&v);
        assert_eq!(s.median, 50.5);
        assert_eq!(s.p99, 99.0);
        assert_eq!(s.max, 100.0);
        assert_eq!(s.mean, 50.5);
        assert_eq!(TimeStats::of(&[3.0, 1.0, 2.0]).median, 2.0);
    }
}
