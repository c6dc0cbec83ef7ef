//! The closed loop: controller at its period, plant integrated in between, one log row per step.

use crate::controller::{Command, Controller, StepStats};
use crate::plant::{Plant, State};
use crate::scenario::Scenario;
use nanompc_quad::FlatRef;
use nanompc_quad::flatness::full_state_reference_after;

/// One control step of a run: the state measured at `t`, the command applied from `t` on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time in s.
    pub t: f64,
    /// Measured state.
    pub state: State,
    /// Command applied over `[t, t + period)`.
    pub cmd: Command,
    /// Reference position at `t` in m.
    pub pos_ref: [f64; 3],
    /// Reference velocity at `t` in m/s.
    pub vel_ref: [f64; 3],
    /// The attitude the reference implies at `t` by differential flatness (`[qw, qx, qy, qz]`,
    /// sign continuous along the run from the initial attitude): what a flat-reference
    /// controller is asked to track, and what any controller must fly to follow the reference.
    pub quat_ref: [f64; 4],
    /// Solver statistics of the step.
    pub stats: StepStats,
}

impl Row {
    /// Euclidean position error in m.
    pub fn pos_err_m(&self) -> f64 {
        let d: f64 = (0..3)
            .map(|i| (self.state.pos[i] - self.pos_ref[i]).powi(2))
            .sum();
        d.sqrt()
    }
}

/// Options of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunConfig {
    /// Length in s (the scenario's when `None`).
    pub duration_s: Option<f64>,
}

/// Options of [`run_with`]: [`RunConfig`] plus what the log's derived columns need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Length in s (the scenario's when `None`).
    pub duration_s: Option<f64>,
    /// Gravity in m/s^2 for the logged reference attitude (`Row::quat_ref`).
    pub gravity_m_s2: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            duration_s: None,
            gravity_m_s2: 9.81,
        }
    }
}

impl From<&RunConfig> for RunOptions {
    fn from(c: &RunConfig) -> Self {
        Self {
            duration_s: c.duration_s,
            ..Self::default()
        }
    }
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: &'static str,
    /// Control period in s.
    pub period_s: f64,
    /// Settled-error window start in s.
    pub settled_from_s: f64,
    /// One row per control step.
    pub rows: Vec<Row>,
}

/// Runs `controller` on `plant` through `scenario`.
pub fn run(
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    scenario: &Scenario,
    cfg: &RunConfig,
) -> RunResult {
    run_with(controller, plant, scenario, &cfg.into(), &mut |_, _| {})
}

/// Number of control steps of a run of `duration_s` at `period_s`.
pub fn step_count(duration_s: f64, period_s: f64) -> usize {
    (duration_s / period_s).round() as usize
}

/// Runs `controller` on `plant` through `scenario`, calling `progress(done, total)` after each
/// control step. The controller is given [`Plant::measured`], the log holds [`Plant::state`];
/// the run ends early when [`Plant::halted`] reports a crash.
pub fn run_with(
    controller: &mut dyn Controller,
    plant: &mut dyn Plant,
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> RunResult {
    let period = controller.period_s();
    let duration = opts.duration_s.unwrap_or(scenario.duration_s);
    let steps = step_count(duration, period);
    let mut rows = Vec::with_capacity(steps);
    let s0 = plant.state();
    // The reference attitude is mass-independent: unit mass.
    let mut att = FlatRef {
        pos: s0.pos,
        quat: s0.quat,
        vel: s0.vel,
        thrust_n: 0.0,
        rates_rad_s: [0.0; 3],
        free_fall: false,
    };
    for k in 0..steps {
        if plant.halted().is_some() {
            break;
        }
        let t = k as f64 * period;
        // The truth is logged (the metrics are on it); the controller gets the measurement.
        let state = plant.state();
        let measured = plant.measured();
        let (cmd, stats) = controller.step(t, &measured, scenario.reference.as_ref());
        let r = scenario.reference.sample(t);
        att = full_state_reference_after(&att, &r, 1.0, opts.gravity_m_s2);
        rows.push(Row {
            t,
            state,
            cmd,
            pos_ref: r.pos,
            vel_ref: r.vel,
            quat_ref: att.quat,
            stats,
        });
        plant.advance(&cmd, period);
        progress(k + 1, steps);
    }
    RunResult {
        scenario: scenario.name.clone(),
        controller: controller.name(),
        period_s: period,
        settled_from_s: scenario.settled_from_s,
        rows,
    }
}
