//! The closed loop: controller at its period, plant integrated in between, one log row per step.

use crate::controller::{Command, Controller, StepStats};
use crate::plant::{Plant, State};
use crate::scenario::Scenario;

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
    let period = controller.period_s();
    let duration = cfg.duration_s.unwrap_or(scenario.duration_s);
    let steps = (duration / period).round() as usize;
    let mut rows = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * period;
        let state = plant.state();
        let (cmd, stats) = controller.step(t, &state, scenario.reference.as_ref());
        let r = scenario.reference.sample(t);
        rows.push(Row {
            t,
            state,
            cmd,
            pos_ref: r.pos,
            vel_ref: r.vel,
            stats,
        });
        plant.advance(&cmd, period);
    }
    RunResult {
        scenario: scenario.name.clone(),
        controller: controller.name(),
        period_s: period,
        settled_from_s: scenario.settled_from_s,
        rows,
    }
}
