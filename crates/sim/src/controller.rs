//! The controller interface every controller (the NMPC, later the baselines) implements.

pub use crate::plant::Command;
use crate::plant::State;
use nanompc_traj::Trajectory;

/// How a control step ended: the engine's typed outcome, or the name a baseline controller or
/// the safety layer gives it. Logs and summaries write [`StepStatus::as_str`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepStatus {
    /// The solver returned a usable input, with this status.
    Solved(nanompc_ocp::Status),
    /// The solver failed with this error (the command is the model's safe input).
    Failed(nanompc_ocp::Error),
    /// A controller's or the safety layer's own name (`ok`, `reference_clamped`, ...).
    Other(&'static str),
}

impl StepStatus {
    /// The machine-readable name (`converged`, `softened`, `non_finite_state`, `ok`, ...).
    pub fn as_str(&self) -> &'static str {
        match self {
            StepStatus::Solved(s) => s.as_str(),
            StepStatus::Failed(e) => e.as_str(),
            StepStatus::Other(s) => s,
        }
    }
}

impl Default for StepStatus {
    fn default() -> Self {
        StepStatus::Other("")
    }
}

impl From<&'static str> for StepStatus {
    fn from(s: &'static str) -> Self {
        StepStatus::Other(s)
    }
}

impl PartialEq<&str> for StepStatus {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl core::fmt::Display for StepStatus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What one control step cost and how it ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Wall-clock time of the whole step in microseconds.
    pub solve_us: f64,
    /// Preparation phase in microseconds (0 for controllers without one).
    pub prepare_us: f64,
    /// Feedback phase in microseconds.
    pub feedback_us: f64,
    /// QP iterations.
    pub qp_iters: usize,
    /// How the step ended (the engine's typed status or error, or a controller's own name).
    pub status: StepStatus,
    /// Whether the step failed (an error; the command is then the safe fallback).
    pub failed: bool,
    /// The largest soft slack of the path constraints in the step's QP (0 without).
    pub slack_max: f64,
    /// How far the measured state violates the controller's path constraints: the largest row
    /// value `h(x)` when positive, else 0 (0 without constraints).
    pub constraint_violation: f64,
    /// Whether the path constraints shaped the step (the unconstrained QP step violated one).
    pub constrained: bool,
    /// Why the engine's dual active-set method gave up on the step's QP (the interior point
    /// solved it instead); `None` when it did not, and for controllers without one.
    pub qp_fallback: Option<nanompc_ocp::qp::ActiveSetError>,
}

/// A feedback controller run at a fixed period.
pub trait Controller {
    /// A short name for tables and logs.
    fn name(&self) -> &'static str;
    /// The control period in s.
    fn period_s(&self) -> f64;
    /// The command for the measured `state` at time `t`, tracking `reference`.
    fn step(&mut self, t: f64, state: &State, reference: &dyn Trajectory) -> (Command, StepStats);
}
