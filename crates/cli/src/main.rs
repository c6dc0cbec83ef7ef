//! `nanompc`: closed-loop NMPC simulation and benchmarks for nano quadrotors.

use clap::{Args, Parser, Subcommand, ValueEnum};
use nanompc_ocp::{QpMethod, WarmStart};
use nanompc_sim::log::write_csv;
use nanompc_sim::nmpc::{NmpcConfig, NmpcController, Sensitivities};
use nanompc_sim::summary::Summary;
use nanompc_sim::{RatePlant, RunConfig, RunResult, Scenario, run};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "nanompc",
    version,
    about = "Embedded nonlinear MPC for nano quadrotors: simulate and benchmark"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Fly a scenario in closed loop and print a summary.
    Sim(SimArgs),
    /// Run the reference problem of BENCHMARK.md (the acados comparison) and report solver times.
    Bench(BenchArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ScenarioName {
    /// Climb from the ground to (0, 0, 1) m and hold it, 20 s.
    Hover,
    /// The reference helix: radius 1 m, 6 s per turn, climbing 0.1 m/s, 20 s.
    Helix,
}

impl ScenarioName {
    fn scenario(self) -> Scenario {
        match self {
            ScenarioName::Hover => Scenario::hover(),
            ScenarioName::Helix => Scenario::helix(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum WarmStartArg {
    /// Start each step from the previous solution as it is (acados' default).
    Keep,
    /// Shift the previous solution by one stage.
    Shift,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum QpArg {
    /// Condensed below N = 8, Riccati from there on.
    Auto,
    /// Full condensing and a dense Cholesky factorisation.
    Condensed,
    /// Riccati recursion on the multiple-shooting structure (linear in N).
    Riccati,
}

impl QpArg {
    fn method(self) -> QpMethod {
        match self {
            QpArg::Auto => QpMethod::Auto,
            QpArg::Condensed => QpMethod::Condensed,
            QpArg::Riccati => QpMethod::Riccati,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum SensArg {
    /// The rate model's structure-exploiting sensitivities.
    Structured,
    /// Generic forward-mode dual numbers (what any user model gets).
    Dual,
}

#[derive(Args, Debug)]
struct Engine {
    /// QP method.
    #[arg(long, value_enum, default_value_t = QpArg::Auto)]
    qp: QpArg,
    /// How the integrator's sensitivities are computed.
    #[arg(long, value_enum, default_value_t = SensArg::Structured)]
    sens: SensArg,
}

impl Engine {
    fn apply(&self, c: &mut NmpcConfig) {
        c.qp_method = self.qp.method();
        c.sensitivities = match self.sens {
            SensArg::Structured => Sensitivities::Structured,
            SensArg::Dual => Sensitivities::Dual,
        };
    }
}

#[derive(Args, Debug)]
struct Output {
    /// Print one JSON object instead of the text summary.
    #[arg(long)]
    json: bool,
    /// Write DIR/log.csv (one row per control step) and DIR/summary.json.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct SimArgs {
    /// Scenario to fly.
    #[arg(value_enum)]
    scenario: ScenarioName,
    /// Shooting intervals N (the control period is tf / N).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=400))]
    horizon: u32,
    /// Horizon length tf in seconds.
    #[arg(long, default_value_t = 1.0)]
    tf: f64,
    /// Runge-Kutta steps per shooting interval.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    rk_steps: u32,
    /// Runge-Kutta stages: 1 Euler, 2 midpoint, 3 Kutta, 4 classic RK4.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=4))]
    rk_stages: u32,
    /// Warm start of each new step.
    #[arg(long, value_enum, default_value_t = WarmStartArg::Keep)]
    warm_start: WarmStartArg,
    /// Length of the run in seconds (default: the scenario's).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    engine: Engine,
    #[command(flatten)]
    output: Output,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Shooting intervals N over tf = 1 s (the reference problem: 10, 20 or 50).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=400))]
    horizon: u32,
    /// Which closed loop of the reference problem to time.
    #[arg(long, value_enum, default_value_t = ScenarioName::Helix)]
    scenario: ScenarioName,
    /// Repetitions of the whole 20 s closed loop; times are pooled over all of them.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=10000))]
    reps: u32,
    #[command(flatten)]
    engine: Engine,
    #[command(flatten)]
    output: Output,
}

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

fn fly(
    config: &NmpcConfig,
    scenario: &Scenario,
    duration_s: Option<f64>,
) -> Result<RunResult, String> {
    let mut ctl = NmpcController::new(config.clone())
        .map_err(|e| format!("controller configuration: {e}"))?;
    let mut plant = RatePlant::new(&config.vehicle, scenario.initial, 10);
    Ok(run(
        &mut ctl,
        &mut plant,
        scenario,
        &RunConfig { duration_s },
    ))
}

fn write_outputs(dir: &Path, run: &RunResult, summary: &Summary) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{}: cannot create directory: {e}", dir.display()))?;
    let log = dir.join("log.csv");
    let f = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    write_csv(run, std::io::BufWriter::new(f)).map_err(|e| format!("{}: {e}", log.display()))?;
    let sj = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| format!("summary: {e}"))?;
    std::fs::write(&sj, text + "\n").map_err(|e| format!("{}: {e}", sj.display()))?;
    Ok(())
}

fn cmd_sim(a: &SimArgs) -> Result<(), String> {
    if !(a.tf > 0.0 && a.tf.is_finite() && a.tf <= 60.0) {
        return Err(format!("--tf: {} is out of range (0, 60] s", a.tf));
    }
    if let Some(d) = a.duration
        && !(d > 0.0 && d.is_finite() && d <= 3600.0)
    {
        return Err(format!("--duration: {d} is out of range (0, 3600] s"));
    }
    let mut config = NmpcConfig::reference(a.horizon as usize);
    config.tf_s = a.tf;
    config.rk_steps = a.rk_steps as usize;
    config.rk_stages = a.rk_stages as usize;
    config.warm_start = match a.warm_start {
        WarmStartArg::Keep => WarmStart::Keep,
        WarmStartArg::Shift => WarmStart::Shift,
    };
    a.engine.apply(&mut config);
    let scenario = a.scenario.scenario();
    let run = fly(&config, &scenario, a.duration)?;
    let summary = Summary::of(&run, &config, REFERENCE_PLANT);
    if let Some(dir) = &a.output.out {
        write_outputs(dir, &run, &summary)?;
    }
    if a.output.json {
        println!(
            "{}",
            serde_json::to_string(&summary).map_err(|e| e.to_string())?
        );
    } else {
        println!("{}", summary.to_text());
        if let Some(dir) = &a.output.out {
            println!(
                "  wrote                  {}/log.csv, {}/summary.json",
                dir.display(),
                dir.display()
            );
        }
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct BenchReport {
    #[serde(flatten)]
    summary: Summary,
    reps: u32,
    acados_median_us: Option<f64>,
    speedup_vs_acados: Option<f64>,
    acados_helix_rmse_m: Option<f64>,
}

fn cmd_bench(a: &BenchArgs) -> Result<(), String> {
    let n = a.horizon as usize;
    let mut config = NmpcConfig::reference(n);
    a.engine.apply(&mut config);
    let scenario = a.scenario.scenario();
    // Every repetition is the same deterministic closed loop; only the times differ.
    let mut pooled: Option<RunResult> = None;
    for _ in 0..a.reps {
        let r = fly(&config, &scenario, None)?;
        match &mut pooled {
            None => pooled = Some(r),
            Some(p) => {
                if let Some(bad) = p
                    .rows
                    .iter()
                    .zip(&r.rows)
                    .position(|(x, y)| x.state != y.state)
                {
                    return Err(format!(
                        "repetition diverged from the first at step {bad}: the closed loop is not deterministic"
                    ));
                }
                p.rows.extend(r.rows);
            }
        }
    }
    let pooled = pooled.ok_or("no repetition ran")?;
    let first = fly(&config, &scenario, None)?;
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
    summary.first_step_us = one.first_step_us;
    let acados = acados_median_us(n);
    let report = BenchReport {
        speedup_vs_acados: acados.map(|t| t / summary.metrics.solve_us.median),
        acados_median_us: acados,
        acados_helix_rmse_m: if a.scenario == ScenarioName::Helix {
            acados_helix_rmse(n)
        } else {
            None
        },
        reps: a.reps,
        summary,
    };
    if let Some(dir) = &a.output.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create directory: {e}", dir.display()))?;
        let log = dir.join("log.csv");
        let f = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        write_csv(&first, std::io::BufWriter::new(f))
            .map_err(|e| format!("{}: {e}", log.display()))?;
        let sj = dir.join("summary.json");
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(&sj, text + "\n").map_err(|e| format!("{}: {e}", sj.display()))?;
    }
    if a.output.json {
        println!(
            "{}",
            serde_json::to_string(&report).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    let m = &report.summary.metrics;
    println!(
        "reference problem (BENCHMARK.md), {} closed loop, N = {n}, {} reps x {} steps",
        scenario.name, a.reps, m.steps
    );
    println!(
        "  {:<10} {:>10} {:>10} {:>10} {:>10}",
        "phase [us]", "median", "mean", "p99", "max"
    );
    let ph = |v: &dyn Fn(&nanompc_sim::runner::Row) -> f64| {
        nanompc_sim::metrics::TimeStats::of(&pooled_values(&pooled, v))
    };
    for (name, st) in [
        ("prepare", ph(&|r| r.stats.prepare_us)),
        ("feedback", ph(&|r| r.stats.feedback_us)),
        ("rti step", m.solve_us),
    ] {
        println!(
            "  {:<10} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
            name, st.median, st.mean, st.p99, st.max
        );
    }
    println!(
        "  first step {:.1} us; QP iterations mean {:.2}, max {}",
        report.summary.first_step_us, m.qp_iters_mean, m.qp_iters_max
    );
    println!(
        "  position RMSE {:.5} m (t >= 5 s: {:.6} m), failures {}",
        m.rmse_pos_m, m.rmse_pos_settled_m, m.failures
    );
    if let (Some(t), Some(s)) = (report.acados_median_us, report.speedup_vs_acados) {
        print!("  acados: {t:.0} us per RTI step -> {s:.2}x faster");
        match report.acados_helix_rmse_m {
            Some(r) => println!(
                "; acados helix RMSE {r:.5} m ({:+.2} %)",
                100.0 * (m.rmse_pos_m / r - 1.0)
            ),
            None => println!(),
        }
    }
    Ok(())
}

fn pooled_values(run: &RunResult, f: &dyn Fn(&nanompc_sim::runner::Row) -> f64) -> Vec<f64> {
    run.rows.iter().map(f).collect()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.command {
        Cmd::Sim(a) => cmd_sim(a),
        Cmd::Bench(a) => cmd_bench(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nanompc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
