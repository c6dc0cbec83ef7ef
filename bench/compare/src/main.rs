//! `nanompc-compare`: nanompc against OpEn (PANOC) and Clarabel on the reference problem's helix
//! closed loop, in one process and one run.
//!
//! ```text
//! cargo run --release --manifest-path bench/compare/Cargo.toml -- [--horizon 10|20|50]... [--reps R] [--json]
//! ```

use nanompc_compare::bench::{BenchConfig, HorizonReport, Timing, run_horizon};
use nanompc_compare::open::Scaling;
use serde::Serialize;
use std::collections::BTreeMap;
use std::process::ExitCode;

const USAGE: &str =
    "usage: nanompc-compare [--horizon N]... [--reps R] [--steps S] [--open-tol EPS] [--json]
  --horizon N    shooting intervals over 1 s (repeatable or comma-separated; default 10,20)
  --reps R       timed repetitions of the 20 s closed loop, times pooled (default 3)
  --steps S      control steps per repetition (default: the whole 20 s)
  --open-tol EPS OpEn's tolerance on |gamma FPR|_2 (default: mapped from our 1e-4, see docs)
  --open-memory M  OpEn's L-BFGS memory (default 40)
  --open-scaling S none | jacobi: PANOC on u = D v (default jacobi)
  --open-stop S  kkt: end each OpEn solve with our KKT test, tightening eps (default);
                 eps: OpEn's own test with the mapped eps only
  --trace        one line per control step on stderr
  --json         one JSON object instead of the tables";

struct Args {
    horizons: Vec<usize>,
    reps: usize,
    steps: Option<usize>,
    open_tol: Option<f64>,
    open_memory: usize,
    open_scaling: Scaling,
    open_kkt_guard: bool,
    trace: bool,
    json: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        horizons: Vec::new(),
        reps: 3,
        steps: None,
        open_tol: None,
        open_memory: nanompc_compare::open::LBFGS_MEMORY,
        open_scaling: Scaling::Jacobi,
        open_kkt_guard: true,
        trace: false,
        json: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name}: missing value"));
        match arg.as_str() {
            "--horizon" => {
                for s in value("--horizon")?.split(',') {
                    let n: usize = s
                        .trim()
                        .parse()
                        .map_err(|e| format!("--horizon {s}: {e}"))?;
                    if !(1..=400).contains(&n) {
                        return Err(format!("--horizon {n}: out of range 1..=400"));
                    }
                    a.horizons.push(n);
                }
            }
            "--reps" => {
                let v = value("--reps")?;
                a.reps = v.parse().map_err(|e| format!("--reps {v}: {e}"))?;
                if a.reps == 0 {
                    return Err("--reps: at least 1".into());
                }
            }
            "--steps" => {
                let v = value("--steps")?;
                a.steps = Some(v.parse().map_err(|e| format!("--steps {v}: {e}"))?);
            }
            "--open-tol" => {
                let v = value("--open-tol")?;
                let e: f64 = v.parse().map_err(|e| format!("--open-tol {v}: {e}"))?;
                if !(e > 0.0 && e.is_finite()) {
                    return Err(format!("--open-tol {v}: must be positive"));
                }
                a.open_tol = Some(e);
            }
            "--open-memory" => {
                let v = value("--open-memory")?;
                a.open_memory = v.parse().map_err(|e| format!("--open-memory {v}: {e}"))?;
                if a.open_memory == 0 {
                    return Err("--open-memory: at least 1".into());
                }
            }
            "--open-scaling" => {
                a.open_scaling = match value("--open-scaling")?.as_str() {
                    "none" => Scaling::None,
                    "jacobi" => Scaling::Jacobi,
                    v => return Err(format!("--open-scaling {v}: none or jacobi")),
                }
            }
            "--open-stop" => {
                a.open_kkt_guard = match value("--open-stop")?.as_str() {
                    "kkt" => true,
                    "eps" => false,
                    v => return Err(format!("--open-stop {v}: kkt or eps")),
                }
            }
            "--trace" => a.trace = true,
            "--json" => a.json = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    if a.horizons.is_empty() {
        a.horizons = vec![10, 20];
    }
    Ok(a)
}

#[derive(Serialize)]
struct Report {
    problem: &'static str,
    scenario: &'static str,
    plant: &'static str,
    warm_start: &'static str,
    optimization_engine_version: &'static str,
    clarabel_version: &'static str,
    reps: usize,
    horizons: BTreeMap<String, HorizonReport>,
}

fn row(name: &str, t: &Timing) {
    println!(
        "  {:<36} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>9.2}",
        name, t.median_us, t.median_best_of_reps_us, t.p99_us, t.max_us, t.iterations_mean
    );
}

fn print_table(r: &HorizonReport) {
    let s = &r.solvers;
    let a = &r.agreement;
    let q = &r.ratios;
    println!(
        "reference problem, helix closed loop, N = {}: {} reps x {} steps (plant RMSE {:.5} m)",
        r.n, r.reps, r.steps, a.rmse_pos_m
    );
    println!(
        "  {:<36} {:>10} {:>10} {:>10} {:>10} {:>9}",
        "solver [us]", "median", "best-of-R", "p99", "max", "iters"
    );
    println!("  -- full NLP to KKT 1e-4 --");
    row("nanompc full SQP (iters: SQP)", &s.nanompc_sqp);
    row("OpEn PANOC (iters: PANOC)", &s.open_panoc);
    row("nanompc RTI step (prepare+feedback)", &s.nanompc_rti_step);
    println!(
        "  OpEn / nanompc SQP: {:.1}x (per-step median {:.1}x, best of reps {:.1}x); OpEn / RTI step: {:.1}x",
        q.open_over_sqp,
        q.open_over_sqp_per_step_median,
        q.open_over_sqp_best_of_reps,
        q.open_over_rti_step
    );
    println!(
        "  SQP: {:.2} QP iterations per solve, kkt max {:.1e}, not converged {}; OpEn: {:.1} gradients and {:.2} rounds per solve, eps {:.2e}, memory {}, scaling {}, stop {}, not converged {} ({} errors)",
        r.counts.nanompc_sqp_qp_iterations_mean,
        a.sqp_kkt_max,
        a.sqp_not_converged,
        r.counts.open_gradient_evaluations_mean,
        r.counts.open_rounds_mean,
        r.open_tolerance,
        r.open_lbfgs_memory,
        r.open_scaling,
        if r.open_kkt_guard { "kkt" } else { "eps" },
        a.open_not_converged,
        a.open_errors
    );
    println!(
        "  OpEn solution in our KKT measure: max {:.2e} ({} steps above 1e-4); first input vs SQP: thrust {:.1e} N, rates {:.1e} rad/s",
        a.open_kkt_max,
        a.open_kkt_above_tol,
        a.first_input_thrust_max_abs_diff_n,
        a.first_input_rates_max_abs_diff_rad_s
    );
    println!(
        "  vs the exact solution (SQP to KKT 1e-9): OpEn thrust {:.1e} N, rates {:.1e} rad/s; nanompc SQP thrust {:.1e} N, rates {:.1e} rad/s",
        a.open_vs_exact_thrust_max_abs_diff_n,
        a.open_vs_exact_rates_max_abs_diff_rad_s,
        a.sqp_vs_exact_thrust_max_abs_diff_n,
        a.sqp_vs_exact_rates_max_abs_diff_rad_s
    );
    println!("  -- condensed QP of each RTI step ({} QPs) --", a.qps);
    row("Clarabel setup + solve", &s.clarabel_setup_solve);
    row("Clarabel update + solve", &s.clarabel_update_solve);
    row("nanompc QP step as run", &s.nanompc_qp_as_run);
    row("nanompc IPM forced, cold", &s.nanompc_ipm_cold);
    row("nanompc IPM forced, warm", &s.nanompc_ipm_warm);
    row(
        "nanompc condensed feedback phase",
        &s.nanompc_condensed_feedback,
    );
    println!(
        "  Clarabel (update+solve) / ours: as run {:.1}x (best of reps {:.1}x), IPM cold {:.1}x ({:.1}x), IPM warm {:.1}x, feedback {:.1}x; setup+solve / as run {:.1}x, / IPM cold {:.1}x",
        q.clarabel_update_solve_over_qp_as_run,
        q.clarabel_update_solve_over_qp_as_run_best_of_reps,
        q.clarabel_update_solve_over_ipm_cold,
        q.clarabel_update_solve_over_ipm_cold_best_of_reps,
        q.clarabel_update_solve_over_ipm_warm,
        q.clarabel_update_solve_over_condensed_feedback,
        q.clarabel_setup_solve_over_qp_as_run,
        q.clarabel_setup_solve_over_ipm_cold
    );
    println!(
        "  agreement: max |z_Clarabel - z_IPM| {:.1e}, |z_Clarabel - z_as_run| {:.1e}; QPs with active bounds {}, IPM needed {}; Clarabel not solved {}",
        a.clarabel_vs_ipm_max_abs_diff,
        a.clarabel_vs_as_run_max_abs_diff,
        a.qps_with_active_bounds,
        a.qps_ipm_needed,
        a.clarabel_not_solved
    );
    println!(
        "  vs the exact QP solution (active set, Cholesky): Clarabel {:.1e}, IPM cold {:.1e}, as run {:.1e} ({} QPs without one); as run vs the solver's own step {:.1e}",
        a.clarabel_vs_exact_max_abs_diff,
        a.ipm_vs_exact_max_abs_diff,
        a.as_run_vs_exact_max_abs_diff,
        a.exact_qp_unavailable,
        a.as_run_vs_feedback_step_max_abs_diff
    );
    println!();
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("nanompc-compare: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut report = Report {
        problem: "BENCHMARK.md reference problem (rate model, RK4 x 3, W, bounds, tf = 1 s)",
        scenario: "helix, 20 s",
        plant: "rate model, RK4 x 10 per period, quaternion re-normalised; driven by the nanompc RTI step",
        warm_start: "every solver from its own previous solution, unshifted",
        optimization_engine_version: "0.12.0",
        clarabel_version: "0.11.1",
        reps: args.reps,
        horizons: BTreeMap::new(),
    };
    for &n in &args.horizons {
        let mut cfg = BenchConfig::new(n);
        cfg.reps = args.reps;
        cfg.steps = args.steps;
        cfg.open_tolerance = args.open_tol;
        cfg.open_lbfgs_memory = args.open_memory;
        cfg.open_scaling = args.open_scaling;
        cfg.open_kkt_guard = args.open_kkt_guard;
        cfg.trace = args.trace;
        let r = run_horizon(&cfg);
        if !args.json {
            print_table(&r);
        }
        report.horizons.insert(n.to_string(), r);
    }
    if args.json {
        match serde_json::to_string(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("nanompc-compare: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
