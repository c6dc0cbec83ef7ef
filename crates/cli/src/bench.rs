//! `nanompc bench`: the reference problem of BENCHMARK.md exactly (plain reference, unshifted
//! warm start, the reference 27 g vehicle, N = 10, 20 or 50 over 1 s), repeated and timed.

use crate::config::{QpArg, SensArg};
use crate::error::CliError;
use crate::{Ctx, w};
use clap::{Args, ValueEnum};
use nanompc_sim::log::write_csv;
use nanompc_sim::metrics::TimeStats;
use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
use nanompc_sim::summary::Summary;
use nanompc_sim::{RatePlant, RunConfig, RunResult, Scenario, run};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The closed loops of the reference problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BenchScenario {
    /// Climb from the ground to (0, 0, 1) m and hold it, 20 s.
    Hover,
    /// The reference helix: radius 1 m, 6 s per turn, climbing 0.1 m/s, 20 s.
    Helix,
}

impl BenchScenario {
    fn scenario(self) -> Scenario {
        match self {
            BenchScenario::Hover => Scenario::hover(),
            BenchScenario::Helix => Scenario::helix(),
        }
    }
}

/// `nanompc bench`.
#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Shooting intervals N over tf = 1 s (the reference problem: 10, 20 or 50).
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=400))]
    pub horizon: u32,
    /// Which closed loop of the reference problem to time.
    #[arg(long, value_enum, default_value_t = BenchScenario::Helix)]
    pub scenario: BenchScenario,
    /// Repetitions of the whole 20 s closed loop; times are pooled over all of them, and "best
    /// step" takes each step's least time over them (the solver without the machine's
    /// interruptions).
    #[arg(long, default_value_t = 5, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=10000))]
    pub reps: u32,
    /// QP method.
    #[arg(long, value_enum, default_value_t = QpArg::Auto)]
    pub qp: QpArg,
    /// How the integrator's sensitivities are computed.
    #[arg(long, value_enum, default_value_t = SensArg::Structured)]
    pub sens: SensArg,
    /// Print one JSON object instead of the text summary.
    #[arg(long)]
    pub json: bool,
    /// Write DIR/log.csv (the first repetition) and DIR/summary.json.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Instead: what the soft path constraints cost. Flies pillar, crossing and corridor on the
    /// realistic plant with the keep-out rows (multi-ranger deck and tracker) and again without
    /// any rows, --reps times each (a step's time: the least of its repetitions), and compares
    /// the times per step (--horizon and --qp are not used).
    #[arg(long)]
    pub obstacles: bool,
}

/// What the acados figures are.
const ACADOS_SOURCE: &str =
    "quoted from BENCHMARK.md (measured on another machine and day, not run here)";

/// acados' median time per RTI step on the reference problem (BENCHMARK.md), microseconds.
fn acados_median_us(n: usize) -> Option<f64> {
    match n {
        10 => Some(65.0),
        20 => Some(144.0),
        50 => Some(434.0),
        _ => None,
    }
}

/// acados' helix RMSE over 20 s (BENCHMARK.md), m.
fn acados_helix_rmse(n: usize) -> Option<f64> {
    match n {
        10 => Some(0.01423),
        20 => Some(0.01265),
        50 => Some(0.01219),
        _ => None,
    }
}

const REFERENCE_PLANT: &str =
    "reference (rate model, RK4 x 10 per period, quaternion re-normalised)";

fn fly(config: &NmpcConfig, scenario: &Scenario) -> Result<RunResult, CliError> {
    fly_for(config, scenario, None)
}

fn fly_for(
    config: &NmpcConfig,
    scenario: &Scenario,
    duration_s: Option<f64>,
) -> Result<RunResult, CliError> {
    let mut ctl = NmpcController::new(config.clone())
        .map_err(|e| CliError::msg(format!("controller configuration: {e}")))?;
    let mut plant = RatePlant::new(&config.vehicle, scenario.initial, 10);
    Ok(run(
        &mut ctl,
        &mut plant,
        scenario,
        &RunConfig { duration_s },
    ))
}

/// The RMS position error as BENCHMARK.md's acados figures take it: at the control instants
/// and the final state, 20 s after the start (201 points at N = 10). The run is one period
/// longer, so that its last logged state is the one at 20 s.
fn rmse_like_acados(config: &NmpcConfig, scenario: &Scenario) -> Result<(f64, usize), CliError> {
    let r = fly_for(
        config,
        scenario,
        Some(scenario.duration_s + config.period_s()),
    )?;
    let n = r.rows.len();
    let ss: f64 = r.rows.iter().map(|x| x.pos_err_m().powi(2)).sum();
    Ok(((ss / n.max(1) as f64).sqrt(), n))
}

#[derive(serde::Serialize)]
struct BenchReport {
    #[serde(flatten)]
    summary: Summary,
    reps: u32,
    /// Where the acados figures come from: quoted from BENCHMARK.md (measured on another machine
    /// and day), not run here; ratios against them are estimates.
    acados_source: &'static str,
    acados_median_us: Option<f64>,
    speedup_vs_acados: Option<f64>,
    acados_helix_rmse_m: Option<f64>,
    /// The position RMSE over the points acados' figure uses (the control instants and the final
    /// state), and how many.
    rmse_pos_like_acados_m: f64,
    rmse_points_like_acados: usize,
    /// RTI step times with each step's least time over the repetitions: every repetition does
    /// the same work, so this takes out what the machine adds (interrupts, other processes).
    step_best_us: TimeStats,
}

/// Statistics of each step's least time over the repetitions laid end to end in `times`
/// (`steps` values each).
fn per_step_best(times: &[f64], steps: usize) -> TimeStats {
    let steps = steps.max(1);
    let mut best: Vec<f64> = times.iter().take(steps).copied().collect();
    for rep in times.chunks(steps).skip(1) {
        for (b, t) in best.iter_mut().zip(rep) {
            *b = b.min(*t);
        }
    }
    TimeStats::of(&best)
}

/// `nanompc bench --obstacles`.
fn cmd_bench_obstacles(a: &BenchArgs, ctx: &mut Ctx<'_>) -> Result<(), CliError> {
    use nanompc_sim::campaign::{ControllerSet, constraint_cost};
    let pc = nanompc_sim::plant13::PlantConfig::default();
    let v = pc
        .nominal_vehicle()
        .map_err(|e| CliError::msg(format!("realistic plant: {e}")))?;
    let set = ControllerSet::realistic(v);
    let mut out = Vec::new();
    for name in nanompc_sim::scenario::OBSTACLE_NAMES {
        out.push(
            constraint_cost(
                name,
                &set,
                &pc,
                crate::outputs::DEFAULT_SEED,
                a.reps as usize,
            )
            .map_err(|e| CliError::msg(format!("{name}: {e}")))?,
        );
    }
    if a.json {
        let text = serde_json::to_string(&out).map_err(|e| CliError::msg(e.to_string()))?;
        return w(ctx.out, &(text + "\n"));
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "path-constraint cost: realistic plant, NMPC N = {} over {} s at 100 Hz, times per RTI step in us (each the least of {} repetitions)",
        set.nmpc.horizon, set.nmpc.tf_s, a.reps
    );
    let _ = writeln!(
        s,
        "  {:<9} {:>21} {:>21} {:>27} {:>7} {:>8}",
        "scenario",
        "no rows: median p99",
        "rows: median p99",
        "shaped steps: n median p99",
        "ratio",
        "ratio*"
    );
    for c in &out {
        let _ = writeln!(
            s,
            "  {:<9} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>6} {:>9.1} {:>10.1} {:>7.2} {:>8.2}",
            c.scenario,
            c.unconstrained_us.median,
            c.unconstrained_us.p99,
            c.constrained_us.median,
            c.constrained_us.p99,
            c.active_steps,
            c.active_us.median,
            c.active_us.p99,
            c.ratio_median,
            c.ratio_active_median
        );
    }
    let _ = writeln!(
        s,
        "  ratio: median with rows / median without; ratio*: median of the steps the constraints shaped / median without"
    );
    w(ctx.out, &s)
}

/// Runs `nanompc bench`.
pub fn cmd_bench(a: &BenchArgs, ctx: &mut Ctx<'_>) -> Result<(), CliError> {
    if let Some(dir) = &a.out {
        crate::outputs::check_out_dir(dir)?;
    }
    if a.obstacles {
        return cmd_bench_obstacles(a, ctx);
    }
    let n = a.horizon as usize;
    let mut config = NmpcConfig::reference(n);
    config.qp_method = a.qp.method();
    config.sensitivities = a.sens.sensitivities();
    let scenario = a.scenario.scenario();
    // Every repetition is the same deterministic closed loop; only the times differ.
    let mut pooled: Option<RunResult> = None;
    for _ in 0..a.reps {
        let r = fly(&config, &scenario)?;
        match &mut pooled {
            None => pooled = Some(r),
            Some(p) => {
                if let Some(bad) = p
                    .rows
                    .iter()
                    .zip(&r.rows)
                    .position(|(x, y)| x.state != y.state)
                {
                    return Err(CliError::msg(format!(
                        "repetition diverged from the first at step {bad}: the closed loop is not deterministic"
                    )));
                }
                p.rows.extend(r.rows);
            }
        }
    }
    let pooled = pooled.ok_or_else(|| CliError::msg("no repetition ran"))?;
    let first = fly(&config, &scenario)?;
    let mut summary = Summary::of(&pooled, &config, REFERENCE_PLANT);
    // Tracking metrics are those of one run; times are pooled over all repetitions.
    let one = Summary::of(&first, &config, REFERENCE_PLANT);
    summary.metrics.steps = one.metrics.steps;
    summary.metrics.rmse_pos_m = one.metrics.rmse_pos_m;
    summary.metrics.rmse_pos_settled_m = one.metrics.rmse_pos_settled_m;
    summary.metrics.max_pos_err_m = one.metrics.max_pos_err_m;
    summary.metrics.final_pos_err_m = one.metrics.final_pos_err_m;
    summary.metrics.failures = one.metrics.failures;
    summary.metrics.qp_not_converged = one.metrics.qp_not_converged;
    summary.metrics.status_counts = one.metrics.status_counts.clone();
    summary.metrics.qp_fallback_counts = one.metrics.qp_fallback_counts.clone();
    summary.first_step_us = one.first_step_us;
    let acados = acados_median_us(n);
    let times: Vec<f64> = pooled.rows.iter().map(|r| r.stats.solve_us).collect();
    let step_best_us = per_step_best(&times, first.rows.len());
    let (rmse_like, points_like) = rmse_like_acados(&config, &scenario)?;
    let report = BenchReport {
        step_best_us,
        acados_source: ACADOS_SOURCE,
        rmse_pos_like_acados_m: rmse_like,
        rmse_points_like_acados: points_like,
        speedup_vs_acados: acados.map(|t| t / summary.metrics.solve_us.median),
        acados_median_us: acados,
        acados_helix_rmse_m: if a.scenario == BenchScenario::Helix {
            acados_helix_rmse(n)
        } else {
            None
        },
        reps: a.reps,
        summary,
    };
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::msg(format!("{}: cannot create directory: {e}", dir.display()))
        })?;
        let log = dir.join("log.csv");
        let f = std::fs::File::create(&log).map_err(|e| crate::error::io_err(&log, e))?;
        write_csv(&first, std::io::BufWriter::new(f)).map_err(|e| crate::error::io_err(&log, e))?;
        let sj = dir.join("summary.json");
        let text =
            serde_json::to_string_pretty(&report).map_err(|e| CliError::msg(e.to_string()))?;
        std::fs::write(&sj, text + "\n").map_err(|e| crate::error::io_err(&sj, e))?;
    }
    if a.json {
        let text = serde_json::to_string(&report).map_err(|e| CliError::msg(e.to_string()))?;
        return w(ctx.out, &(text + "\n"));
    }
    let m = &report.summary.metrics;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "reference problem (BENCHMARK.md), {} closed loop, N = {n}, {} reps x {} steps",
        scenario.name, a.reps, m.steps
    );
    let _ = writeln!(
        s,
        "  {:<10} {:>10} {:>10} {:>10} {:>10}",
        "phase [us]", "median", "mean", "p99", "max"
    );
    let ph = |v: &dyn Fn(&nanompc_sim::runner::Row) -> f64| {
        nanompc_sim::metrics::TimeStats::of(&pooled.rows.iter().map(v).collect::<Vec<f64>>())
    };
    for (name, st) in [
        ("prepare", ph(&|r| r.stats.prepare_us)),
        ("feedback", ph(&|r| r.stats.feedback_us)),
        ("rti step", m.solve_us),
    ] {
        let _ = writeln!(
            s,
            "  {:<10} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
            name, st.median, st.mean, st.p99, st.max
        );
    }
    let b = &report.step_best_us;
    let _ = writeln!(
        s,
        "  {:<10} {:>10.2} {:>10.2} {:>10.2} {:>10.2}   (each step's best of {} reps; p99/median {:.2})",
        "best step",
        b.median,
        b.mean,
        b.p99,
        b.max,
        a.reps,
        if b.median > 0.0 {
            b.p99 / b.median
        } else {
            0.0
        }
    );
    let _ = writeln!(
        s,
        "  first step {:.1} us; QP iterations mean {:.2}, max {}",
        report.summary.first_step_us, m.qp_iters_mean, m.qp_iters_max
    );
    let _ = writeln!(
        s,
        "  position RMSE {:.5} m (t >= 5 s: {:.6} m), failures {}",
        m.rmse_pos_m, m.rmse_pos_settled_m, m.failures
    );
    let qp = report.summary.config.qp_method;
    let _ = writeln!(
        s,
        "  QP: {qp}{}",
        if qp == "condensed" {
            " (full condensing and a dense interior point: acados' own configuration)"
        } else {
            " (acados' own configuration is --qp condensed: full condensing, dense interior point)"
        }
    );
    if let (Some(t), Some(sp)) = (report.acados_median_us, report.speedup_vs_acados) {
        let _ = writeln!(
            s,
            "  acados, quoted from BENCHMARK.md (another machine and day, not run here): {t:.0} us \
             per RTI step; this run's median is {sp:.2}x less (an estimate)"
        );
        if let Some(r) = report.acados_helix_rmse_m {
            let _ = writeln!(
                s,
                "  helix RMSE over the {} points acados' figure uses (control instants and the final \
                 state): {:.5} m, acados {r:.5} m ({:+.2} %)",
                report.rmse_points_like_acados,
                report.rmse_pos_like_acados_m,
                100.0 * (report.rmse_pos_like_acados_m / r - 1.0)
            );
        }
    }
    w(ctx.out, &s)
}

#[cfg(test)]
mod tests {
    use super::per_step_best;

    #[test]
    fn per_step_best_takes_each_steps_minimum_over_repetitions() {
        // Three repetitions of four steps; a disturbance in each repetition at a different step.
        let times = [
            1.0, 2.0, 9.0, 4.0, //
            5.0, 2.5, 3.0, 4.0, //
            1.5, 2.0, 3.0, 8.0,
        ];
        let b = per_step_best(&times, 4);
        // Best per step: 1, 2, 3, 4.
        assert!((b.mean - 2.5).abs() < 1e-12, "mean {}", b.mean);
        assert!((b.max - 4.0).abs() < 1e-12, "max {}", b.max);
        // A single repetition is its own best; a short last repetition only lowers its steps.
        let one = per_step_best(&times[..4], 4);
        assert!((one.max - 9.0).abs() < 1e-12);
        let short = per_step_best(&times[..6], 4);
        assert!((short.mean - (1.0 + 2.0 + 9.0 + 4.0) / 4.0).abs() < 1e-12);
    }
}
