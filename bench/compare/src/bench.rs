//! The closed loop that times every solver at the same measured states.
//!
//! The plant is the reference plant ([`RatePlant`]: the rate model, RK4 x 10 per period,
//! quaternion re-normalised), driven by our RTI solver exactly as in `nanompc bench` (QP method
//! `Auto`, warm start `Keep`), so the loop is the reference problem's helix closed loop. At every
//! control instant, on the measured state of that loop and with the same references:
//!
//! 1. our RTI step (`prepare` + `feedback`), which produces the command;
//! 2. our full SQP (`RtiSolver::solve`, KKT tolerance 1e-4) from its own previous solution;
//! 3. OpEn's PANOC on the single-shooting OCP from its own previous solution;
//! 4. a second RTI solver with `QpMethod::Condensed` exposes the condensed QP after `prepare`;
//!    Clarabel and our interior point solve that QP, then this solver's `feedback` is timed.
//!
//! Every solver keeps its own iterate (no solver's solution is handed to another). Times are
//! interleaved within each control instant, so a noisy machine slows all of them alike; the
//! ratios are of medians over the run, with the median of per-step ratios alongside.

use crate::open::{OpenPanoc, Scaling};
use crate::problem::{Reference, Solver};
use crate::qp::{
    ClarabelData, OurQp, OwnedQp, clarabel_result, clarabel_setup, clarabel_update, max_abs_diff,
    polish,
};
use crate::shooting::SingleShooting;
use clarabel::solver::{DefaultSolver, IPSolver};
use nanompc_ocp::linalg::row_start;
use nanompc_ocp::{QpMethod, Status};
use nanompc_quad::{NU, NX};
use nanompc_sim::metrics::percentile_sorted;
use nanompc_sim::{Command, Plant, RatePlant, Scenario};
use serde::Serialize;
use std::time::Instant;

/// The benchmark's options for one horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchConfig {
    /// Shooting intervals N.
    pub n: usize,
    /// Timed repetitions of the whole closed loop (times pooled over all of them).
    pub reps: usize,
    /// Control steps of the untimed warm-up loop before the timed ones.
    pub warmup_steps: usize,
    /// Control steps per repetition (`None`: the scenario's 20 s).
    pub steps: Option<usize>,
    /// OpEn's tolerance on `|gamma FPR|_2` (`None`: mapped from ours, [`open_tolerance`]).
    pub open_tolerance: Option<f64>,
    /// OpEn's iteration limit.
    pub open_max_iter: usize,
    /// OpEn's L-BFGS memory.
    pub open_lbfgs_memory: usize,
    /// OpEn's variable scaling.
    pub open_scaling: Scaling,
    /// End OpEn's solves with our KKT test (tightening epsilon while it fails); otherwise
    /// OpEn's own test with the mapped epsilon alone.
    pub open_kkt_guard: bool,
    /// Print one line per control step to stderr (OpEn's iterations, times).
    pub trace: bool,
}

impl BenchConfig {
    /// The defaults for horizon `n`.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            reps: 3,
            warmup_steps: 20,
            steps: None,
            open_tolerance: None,
            open_max_iter: 20_000,
            open_lbfgs_memory: crate::open::LBFGS_MEMORY,
            open_scaling: Scaling::Jacobi,
            open_kkt_guard: true,
            trace: false,
        }
    }
}

/// Our full SQP's KKT tolerance (the paper's).
pub const SQP_TOL: f64 = 1e-4;

/// The largest eigenvalue of a packed symmetric positive semidefinite matrix (power iteration).
pub fn largest_eigenvalue(n: usize, h: &[f64]) -> f64 {
    let mut v = vec![1.0 / (n as f64).sqrt(); n];
    let mut w = vec![0.0; n];
    let mut lam = 0.0;
    for _ in 0..500 {
        nanompc_ocp::linalg::symv_packed(n, h, &v, &mut w);
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm > 0.0) {
            return 0.0;
        }
        let next = norm;
        for i in 0..n {
            v[i] = w[i] / norm;
        }
        if (next - lam).abs() <= 1e-12 * next {
            return next;
        }
        lam = next;
    }
    lam
}

/// OpEn's tolerance equivalent to our KKT tolerance 1e-4 (see [`crate::open`]) for PANOC on
/// the variables `v = u / d`: `epsilon = 1e-4 gamma min_i d_i`, with `gamma = 0.95 / L` and `L`
/// the largest eigenvalue of `D H D`, `H` the condensed Gauss-Newton Hessian of `qp` (the
/// Hessian of the single-shooting objective up to second-order terms of the dynamics).
pub fn open_tolerance_of(qp: &OwnedQp, d: &[f64]) -> f64 {
    let mut dhd = qp.h.clone();
    for i in 0..qp.n {
        for j in 0..=i {
            dhd[row_start(i) + j] *= d[i] * d[j];
        }
    }
    let d_min = d.iter().copied().fold(f64::INFINITY, f64::min);
    SQP_TOL * 0.95 / largest_eigenvalue(qp.n, &dhd) * d_min
}

/// [`open_tolerance_of`] for the unscaled problem at the helix start.
pub fn open_tolerance(problem: &Reference) -> f64 {
    let qp = helix_start_qp(problem);
    open_tolerance_of(&qp, &vec![1.0; qp.n])
}

/// The condensed QP of the first RTI step of the helix (cold start at hover).
pub fn helix_start_qp(problem: &Reference) -> OwnedQp {
    let scenario = Scenario::helix();
    let x0 = scenario.initial.rate_state();
    let mut s = problem.solver(QpMethod::Condensed);
    let mut xref = vec![[0.0; NX]; problem.n() + 1];
    problem.state_refs(0.0, scenario.reference.as_ref(), &mut xref);
    problem.set_references(&mut s, &xref);
    s.initialize(&x0, &problem.u_ref());
    s.prepare().expect("prepare at the helix start");
    OwnedQp::of(&s.condensed_qp(&x0).expect("condensed QP"))
}

/// Order statistics of one timed quantity, microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Median.
    pub median_us: f64,
    /// 99th percentile (nearest rank).
    pub p99_us: f64,
    /// Maximum (the first call included).
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Median over control steps of the fastest of the repetitions at that step: every
    /// repetition does the same work at step k, so this strips most of the time a shared machine
    /// steals, which inflates long solves more than short ones.
    pub median_best_of_reps_us: f64,
    /// Mean iterations of the solver (SQP, PANOC or interior-point iterations).
    pub iterations_mean: f64,
    /// Maximum iterations.
    pub iterations_max: f64,
}

impl Timing {
    /// Statistics of `times` (repetition after repetition, `steps` each).
    fn of(times: &[f64], iters: &[f64], steps: usize) -> Self {
        let reps = times.len() / steps.max(1);
        let mut best: Vec<f64> = (0..steps.max(1))
            .map(|k| {
                (0..reps)
                    .map(|r| times[r * steps + k])
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        best.sort_by(f64::total_cmp);
        let mut s = times.to_vec();
        s.sort_by(f64::total_cmp);
        let mean = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        Self {
            median_us: percentile_sorted(&s, 0.5),
            p99_us: percentile_sorted(&s, 0.99),
            max_us: s.last().copied().unwrap_or(f64::NAN),
            mean_us: mean(times),
            median_best_of_reps_us: percentile_sorted(&best, 0.5),
            iterations_mean: mean(iters),
            iterations_max: iters.iter().copied().fold(f64::NAN, f64::max),
        }
    }
}

#[derive(Default)]
struct Series {
    t: Vec<f64>,
    it: Vec<f64>,
}

impl Series {
    fn push(&mut self, t_us: f64, it: usize) {
        self.t.push(t_us);
        self.it.push(it as f64);
    }
    fn timing(&self, steps: usize) -> Timing {
        Timing::of(&self.t, &self.it, steps)
    }
}

#[derive(Default)]
struct Samples {
    rti_step: Series,
    rti_prepare: Series,
    rti_feedback: Series,
    sqp: Series,
    sqp_qp_iters: Vec<f64>,
    open: Series,
    open_gradients: Vec<f64>,
    open_rounds: Vec<f64>,
    open_costs: Vec<f64>,
    cond_prepare: Series,
    cond_feedback: Series,
    clarabel_setup_solve: Series,
    clarabel_update_solve: Series,
    ours_as_run: Series,
    ours_ipm_cold: Series,
    ours_ipm_warm: Series,
}

/// Agreement and accuracy checks of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Agreement {
    /// max over steps of `|u0_OpEn - u0_SQP|` for the thrust, N.
    pub first_input_thrust_max_abs_diff_n: f64,
    /// max over steps of `|u0_OpEn - u0_SQP|_inf` for the body rates, rad/s.
    pub first_input_rates_max_abs_diff_rad_s: f64,
    /// max over steps of `|u0_OpEn - u0*|` for the thrust, N (`u0*`: our SQP to KKT 1e-9).
    pub open_vs_exact_thrust_max_abs_diff_n: f64,
    /// max over steps of `|u0_OpEn - u0*|_inf` for the body rates, rad/s.
    pub open_vs_exact_rates_max_abs_diff_rad_s: f64,
    /// max over steps of `|u0_SQP - u0*|` for the thrust, N.
    pub sqp_vs_exact_thrust_max_abs_diff_n: f64,
    /// max over steps of `|u0_SQP - u0*|_inf` for the body rates, rad/s.
    pub sqp_vs_exact_rates_max_abs_diff_rad_s: f64,
    /// Exact (KKT 1e-9) solves that did not converge.
    pub exact_not_converged: usize,
    /// max over steps of OpEn's solution's KKT residual in our measure (`|u - Pi(u - grad J)|_inf`).
    pub open_kkt_max: f64,
    /// Steps at which that residual exceeded our 1e-4.
    pub open_kkt_above_tol: usize,
    /// Solves OpEn ended without meeting the test (iteration limit, or an error), after which
    /// its iterate is reset to the warm start; the accuracy figures above exclude them.
    pub open_not_converged: usize,
    /// Of those, solves OpEn aborted with an error (non-finite cost at a line-search point).
    pub open_errors: usize,
    /// max over steps of our full SQP's KKT residual.
    pub sqp_kkt_max: f64,
    /// Full SQP solves that did not converge (or failed).
    pub sqp_not_converged: usize,
    /// QPs compared.
    pub qps: usize,
    /// QPs whose solution has at least one active bound.
    pub qps_with_active_bounds: usize,
    /// QPs that the unconstrained shortcut did not solve (our IPM ran).
    pub qps_ipm_needed: usize,
    /// max over QPs of `|z_Clarabel - z_ours|_inf`, our IPM forced (cold start).
    pub clarabel_vs_ipm_max_abs_diff: f64,
    /// max over QPs of `|z_Clarabel - z_ours|_inf`, our QP step as run.
    pub clarabel_vs_as_run_max_abs_diff: f64,
    /// max over QPs of `|z_Clarabel - z*|_inf`, `z*` the exact solution on the active set
    /// ([`crate::qp::polish`]).
    pub clarabel_vs_exact_max_abs_diff: f64,
    /// max over QPs of `|z_IPM - z*|_inf`, our IPM forced (cold start).
    pub ipm_vs_exact_max_abs_diff: f64,
    /// max over QPs of `|z_as_run - z*|_inf`.
    pub as_run_vs_exact_max_abs_diff: f64,
    /// QPs where the polished reference could not be formed (active set not confirmed).
    pub exact_qp_unavailable: usize,
    /// max over QPs of `|z_as_run - du_solver|_inf`: this crate's copy of the QP step reproduces
    /// the step the RTI solver's `feedback` took.
    pub as_run_vs_feedback_step_max_abs_diff: f64,
    /// QPs Clarabel did not solve to its tolerances.
    pub clarabel_not_solved: usize,
    /// Position RMSE of the closed loop over the run, m (the reference closed loop's).
    pub rmse_pos_m: f64,
}

/// One horizon's results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HorizonReport {
    /// N.
    pub n: usize,
    /// Control steps per repetition.
    pub steps: usize,
    /// Timed repetitions.
    pub reps: usize,
    /// OpEn's tolerance on `|gamma FPR|_2`.
    pub open_tolerance: f64,
    /// OpEn's L-BFGS memory.
    pub open_lbfgs_memory: usize,
    /// OpEn's variable scaling.
    pub open_scaling: &'static str,
    /// OpEn's solves end with our KKT test.
    pub open_kkt_guard: bool,
    /// The largest eigenvalue of the condensed Hessian at the helix start (OpEn's `L` scale).
    pub hessian_lambda_max: f64,
    /// Per solver (and per phase of ours): times and iterations.
    pub solvers: Solvers,
    /// Work counts.
    pub counts: Counts,
    /// Ratios (other solver / nanompc).
    pub ratios: Ratios,
    /// Accuracy and agreement checks.
    pub agreement: Agreement,
}

/// Timings by solver.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Solvers {
    /// Our full SQP (`solve`, tolerance 1e-4, QP method Auto); iterations = SQP iterations.
    pub nanompc_sqp: Timing,
    /// OpEn PANOC on the single-shooting OCP; iterations = PANOC iterations.
    pub open_panoc: Timing,
    /// Our RTI step (prepare + feedback, QP method Auto): the controller.
    pub nanompc_rti_step: Timing,
    /// Its prepare phase.
    pub nanompc_rti_prepare: Timing,
    /// Its feedback phase.
    pub nanompc_rti_feedback: Timing,
    /// Prepare of the condensed RTI solver.
    pub nanompc_condensed_prepare: Timing,
    /// Feedback of the condensed RTI solver (gradient, QP, expansion); iterations = IPM.
    pub nanompc_condensed_feedback: Timing,
    /// Clarabel, setup (equilibration, KKT pattern, symbolic factorisation) and solve per QP.
    pub clarabel_setup_solve: Timing,
    /// Clarabel, data update (P, q, b) of one solver object and solve.
    pub clarabel_update_solve: Timing,
    /// Our QP step as the solver runs it: factor H, unconstrained minimiser, IPM only if needed.
    pub nanompc_qp_as_run: Timing,
    /// Our interior point forced on every QP, cold (centre of the box).
    pub nanompc_ipm_cold: Timing,
    /// Our interior point forced on every QP, warm from the clipped unconstrained minimiser
    /// (factor and solve included).
    pub nanompc_ipm_warm: Timing,
}

/// Work counts beside the iterations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Counts {
    /// Mean interior-point iterations per full SQP solve (summed over its SQP iterations).
    pub nanompc_sqp_qp_iterations_mean: f64,
    /// Mean gradient evaluations per OpEn solve (each a simulation with sensitivities and an
    /// adjoint sweep, the same work as one of our linearisations without condensing).
    pub open_gradient_evaluations_mean: f64,
    /// Mean cost evaluations per OpEn solve (simulation only).
    pub open_cost_evaluations_mean: f64,
    /// Mean PANOC rounds per OpEn solve (epsilon tightened by 10 between rounds).
    pub open_rounds_mean: f64,
}

/// Time ratios, other solver / nanompc, of medians unless stated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Ratios {
    /// OpEn / our full SQP.
    pub open_over_sqp: f64,
    /// Median over steps of the per-step ratio OpEn / our full SQP.
    pub open_over_sqp_per_step_median: f64,
    /// OpEn / our full SQP, of the medians of the per-step best of the repetitions.
    pub open_over_sqp_best_of_reps: f64,
    /// OpEn / our RTI step.
    pub open_over_rti_step: f64,
    /// Clarabel (setup + solve) / our QP step as run.
    pub clarabel_setup_solve_over_qp_as_run: f64,
    /// Clarabel (update + solve) / our QP step as run.
    pub clarabel_update_solve_over_qp_as_run: f64,
    /// The same, of the medians of the per-step best of the repetitions.
    pub clarabel_update_solve_over_qp_as_run_best_of_reps: f64,
    /// Clarabel (update + solve) / our IPM forced, cold, best of repetitions.
    pub clarabel_update_solve_over_ipm_cold_best_of_reps: f64,
    /// Clarabel (update + solve) / our IPM forced, cold.
    pub clarabel_update_solve_over_ipm_cold: f64,
    /// Clarabel (update + solve) / our IPM forced, warm.
    pub clarabel_update_solve_over_ipm_warm: f64,
    /// Clarabel (update + solve) / our whole condensed feedback phase.
    pub clarabel_update_solve_over_condensed_feedback: f64,
    /// Clarabel (setup + solve) / our IPM forced, cold.
    pub clarabel_setup_solve_over_ipm_cold: f64,
}

/// The KKT tolerance of the "exact" reference solution each instant is compared against.
pub const EXACT_TOL: f64 = 1e-9;

/// `(|a_T - b_T|, max_i |a_wi - b_wi|)`: thrust and body-rate differences of two inputs.
pub fn input_diff(a: &[f64], b: &[f64]) -> (f64, f64) {
    let r = (1..NU).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    ((a[0] - b[0]).abs(), r)
}

fn us(a: Instant, b: Instant) -> f64 {
    (b - a).as_secs_f64() * 1e6
}

/// OpEn's settings as the loop applies them.
struct OpenSetup {
    tolerance: f64,
    max_iter: usize,
    lbfgs_memory: usize,
    scale: Vec<f64>,
    kkt_guard: bool,
}

struct Loop<'a> {
    problem: &'a Reference,
    rti: Solver,
    cond: Solver,
    sqp: Solver,
    exact: Solver,
    open: OpenPanoc,
    obj: SingleShooting,
    ours: OurQp,
    clarabel: Option<DefaultSolver<f64>>,
    plant: RatePlant,
}

impl<'a> Loop<'a> {
    fn new(problem: &'a Reference, open: &OpenSetup) -> Self {
        let scenario = Scenario::helix();
        let x0 = scenario.initial.rate_state();
        let u = problem.u_ref();
        let mut solvers = [
            problem.solver(QpMethod::Auto),
            problem.solver(QpMethod::Condensed),
            problem.solver(QpMethod::Auto),
            problem.solver_with_tol(QpMethod::Auto, EXACT_TOL),
        ];
        for s in solvers.iter_mut() {
            s.initialize(&x0, &u);
        }
        let [rti, cond, sqp, exact] = solvers;
        let (lb, ub) = problem.stacked_bounds();
        let mut o = OpenPanoc::scaled(
            lb,
            ub,
            open.scale.clone(),
            open.tolerance,
            open.max_iter,
            open.lbfgs_memory,
        );
        if open.kkt_guard {
            o = o.with_kkt_target(SQP_TOL);
        }
        o.initialize(&u);
        Self {
            problem,
            rti,
            cond,
            sqp,
            exact,
            open: o,
            obj: SingleShooting::new(problem),
            ours: OurQp::new(problem.n() * NU),
            clarabel: None,
            plant: RatePlant::new(&problem.config.vehicle, scenario.initial, 10),
        }
    }

    /// Runs `steps` control steps; records into `rec` when given; returns the position RMSE.
    fn run(
        &mut self,
        steps: usize,
        mut rec: Option<(&mut Samples, &mut Agreement)>,
        trace: bool,
    ) -> f64 {
        let p = self.problem;
        let n = p.n();
        let dt = p.dt();
        let scenario = Scenario::helix();
        let traj = scenario.reference.as_ref();
        let mut xref = vec![[0.0; NX]; n + 1];
        let (lb, ub) = p.stacked_bounds();
        let mut sq = 0.0;
        for k in 0..steps {
            let t = k as f64 * dt;
            let st = self.plant.state();
            let x0 = st.rate_state();
            let pr = traj.sample(t).pos;
            sq += (0..3).map(|i| (st.pos[i] - pr[i]).powi(2)).sum::<f64>();
            p.state_refs(t, traj, &mut xref);
            p.set_references(&mut self.rti, &xref);
            p.set_references(&mut self.cond, &xref);
            p.set_references(&mut self.sqp, &xref);
            p.set_references(&mut self.exact, &xref);
            self.obj.set(&x0, &xref);

            // 1. The controller's RTI step.
            let t0 = Instant::now();
            let prep = self.rti.prepare();
            let t1 = Instant::now();
            let fb = prep.and_then(|_| self.rti.feedback(&x0));
            let t2 = Instant::now();
            let rti_iters = fb.map(|i| i.qp_iterations).unwrap_or(0);

            // 4. The condensed RTI solver and its QP.
            let t3 = Instant::now();
            self.cond.prepare().expect("condensed prepare");
            let t4 = Instant::now();
            let qp = OwnedQp::of(&self.cond.condensed_qp(&x0).expect("condensed QP"));
            let u_before: Vec<[f64; NU]> = (0..n).map(|j| self.cond.input(j).unwrap()).collect();
            let t5 = Instant::now();
            let fbc = self.cond.feedback(&x0).expect("condensed feedback");
            let t6 = Instant::now();
            let mut du_solver = vec![0.0; n * NU];
            for (j, ub) in u_before.iter().enumerate() {
                let u = self.cond.input(j).unwrap();
                for i in 0..NU {
                    du_solver[j * NU + i] = u[i] - ub[i];
                }
            }

            let data = ClarabelData::of(&qp);
            let c0 = Instant::now();
            let mut fresh = clarabel_setup(&data);
            fresh.solve();
            let c1 = Instant::now();
            let cr = clarabel_result(&fresh);
            let (c2, c3) = match self.clarabel.as_mut() {
                Some(s) => {
                    let c2 = Instant::now();
                    clarabel_update(s, &data);
                    s.solve();
                    (c2, Instant::now())
                }
                None => {
                    // The first QP builds the persistent solver (untimed); only its solve counts.
                    let s = self.clarabel.insert(clarabel_setup(&data));
                    let c2 = Instant::now();
                    s.solve();
                    (c2, Instant::now())
                }
            };
            let cu = clarabel_result(self.clarabel.as_ref().expect("built above"));
            let o0 = Instant::now();
            let oa = self.ours.as_run(&qp);
            let o1 = Instant::now();
            let z_as_run = self.ours.z().to_vec();
            let o2 = Instant::now();
            let ow = self.ours.ipm_warm(&qp);
            let o3 = Instant::now();
            let o4 = Instant::now();
            let oc = self.ours.ipm_cold(&qp);
            let o5 = Instant::now();
            let z_cold = self.ours.z().to_vec();

            // 2. Our full SQP.
            let s0 = Instant::now();
            let si = self.sqp.solve(&x0);
            let s1 = Instant::now();

            // 3. OpEn.
            let p0 = Instant::now();
            let oi = self.open.solve(&self.obj);
            let p1 = Instant::now();

            if let Some((rec, agr)) = rec.as_mut() {
                // The exact solution of this instant, untimed.
                let ex = self.exact.solve(&x0);
                agr.exact_not_converged +=
                    !matches!(ex, Ok(i) if i.status == Status::Converged) as usize;
                let u_ex = self.exact.input(0).unwrap();
                let u_sqp = self.sqp.input(0).unwrap();
                let u_open = if oi.converged {
                    &self.open.solution()[..NU]
                } else {
                    &u_ex[..]
                };
                let (t, r) = input_diff(u_open, &u_ex);
                agr.open_vs_exact_thrust_max_abs_diff_n =
                    agr.open_vs_exact_thrust_max_abs_diff_n.max(t);
                agr.open_vs_exact_rates_max_abs_diff_rad_s =
                    agr.open_vs_exact_rates_max_abs_diff_rad_s.max(r);
                let (t, r) = input_diff(&u_sqp, &u_ex);
                agr.sqp_vs_exact_thrust_max_abs_diff_n =
                    agr.sqp_vs_exact_thrust_max_abs_diff_n.max(t);
                agr.sqp_vs_exact_rates_max_abs_diff_rad_s =
                    agr.sqp_vs_exact_rates_max_abs_diff_rad_s.max(r);
                let (t, r) = input_diff(u_open, &u_sqp);
                agr.first_input_thrust_max_abs_diff_n =
                    agr.first_input_thrust_max_abs_diff_n.max(t);
                agr.first_input_rates_max_abs_diff_rad_s =
                    agr.first_input_rates_max_abs_diff_rad_s.max(r);
                rec.rti_step.push(us(t0, t2), rti_iters);
                rec.rti_prepare.push(us(t0, t1), 0);
                rec.rti_feedback.push(us(t1, t2), rti_iters);
                rec.cond_prepare.push(us(t3, t4), 0);
                rec.cond_feedback.push(us(t5, t6), fbc.qp_iterations);
                rec.clarabel_setup_solve
                    .push(us(c0, c1), cr.iterations as usize);
                rec.clarabel_update_solve
                    .push(us(c2, c3), cu.iterations as usize);
                rec.ours_as_run.push(us(o0, o1), oa.iterations);
                rec.ours_ipm_warm.push(us(o2, o3), ow.iterations);
                rec.ours_ipm_cold.push(us(o4, o5), oc.iterations);
                match si {
                    Ok(info) => {
                        rec.sqp.push(us(s0, s1), info.sqp_iterations);
                        rec.sqp_qp_iters.push(info.qp_iterations as f64);
                        agr.sqp_kkt_max = agr.sqp_kkt_max.max(info.kkt);
                        agr.sqp_not_converged += (info.status != Status::Converged) as usize;
                    }
                    Err(_) => {
                        rec.sqp.push(us(s0, s1), 0);
                        agr.sqp_not_converged += 1;
                    }
                }
                rec.open.push(us(p0, p1), oi.iterations);
                rec.open_gradients.push(oi.gradient_calls as f64);
                rec.open_rounds.push(oi.rounds as f64);
                rec.open_costs.push(oi.cost_calls as f64);
                agr.open_not_converged += (!oi.converged) as usize;
                agr.open_errors += oi.error as usize;
                if oi.converged {
                    let kkt = self.obj.kkt(self.open.solution(), &lb, &ub);
                    agr.open_kkt_max = agr.open_kkt_max.max(kkt);
                    agr.open_kkt_above_tol += (kkt > SQP_TOL) as usize;
                }
                agr.qps += 1;
                agr.qps_with_active_bounds += (qp.active_bounds(&cr.z, 1e-6) > 0) as usize;
                agr.qps_ipm_needed += (oa.iterations > 0) as usize;
                agr.clarabel_not_solved += (!cr.solved || !cu.solved) as usize;
                agr.clarabel_vs_ipm_max_abs_diff = agr
                    .clarabel_vs_ipm_max_abs_diff
                    .max(max_abs_diff(&cr.z, &z_cold))
                    .max(max_abs_diff(&cu.z, &z_cold));
                agr.clarabel_vs_as_run_max_abs_diff = agr
                    .clarabel_vs_as_run_max_abs_diff
                    .max(max_abs_diff(&cr.z, &z_as_run));
                match polish(&qp, &z_as_run).or_else(|| polish(&qp, &cr.z)) {
                    Some(zs) => {
                        agr.clarabel_vs_exact_max_abs_diff = agr
                            .clarabel_vs_exact_max_abs_diff
                            .max(max_abs_diff(&cr.z, &zs));
                        agr.ipm_vs_exact_max_abs_diff = agr
                            .ipm_vs_exact_max_abs_diff
                            .max(max_abs_diff(&z_cold, &zs));
                        agr.as_run_vs_exact_max_abs_diff = agr
                            .as_run_vs_exact_max_abs_diff
                            .max(max_abs_diff(&z_as_run, &zs));
                    }
                    None => agr.exact_qp_unavailable += 1,
                }
                agr.as_run_vs_feedback_step_max_abs_diff = agr
                    .as_run_vs_feedback_step_max_abs_diff
                    .max(max_abs_diff(&z_as_run, &du_solver));
            }

            if trace {
                eprintln!(
                    "step {k:4} t {t:6.2}: sqp {:8.1} us {:2} it | OpEn {:10.1} us {:6} it {:7} grads {} rounds kkt {:.1e} conv {} | qp ipm {}",
                    us(s0, s1),
                    si.map(|i| i.sqp_iterations).unwrap_or(0),
                    us(p0, p1),
                    oi.iterations,
                    oi.gradient_calls,
                    oi.rounds,
                    oi.kkt,
                    oi.converged,
                    oa.iterations
                );
            }
            let u = self.rti.command();
            let cmd = Command {
                thrust_n: u[0],
                rates_rad_s: [u[1], u[2], u[3]],
            };
            self.plant.advance(&cmd, dt);
        }
        (sq / steps.max(1) as f64).sqrt()
    }
}

/// Runs the comparison for one horizon.
pub fn run_horizon(cfg: &BenchConfig) -> HorizonReport {
    let problem = Reference::new(cfg.n);
    let start = helix_start_qp(&problem);
    let lambda_max = largest_eigenvalue(start.n, &start.h);
    let scale = cfg.open_scaling.of(&start);
    let open_tol = cfg
        .open_tolerance
        .unwrap_or_else(|| open_tolerance_of(&start, &scale));
    let setup = OpenSetup {
        tolerance: open_tol,
        max_iter: cfg.open_max_iter,
        lbfgs_memory: cfg.open_lbfgs_memory,
        scale,
        kkt_guard: cfg.open_kkt_guard,
    };
    let steps = cfg
        .steps
        .unwrap_or_else(|| (Scenario::helix().duration_s / problem.dt()).round() as usize);
    // Warm-up: the first steps of the loop, untimed, on throw-away solvers.
    Loop::new(&problem, &setup).run(cfg.warmup_steps.min(steps), None, false);
    let mut rec = Samples::default();
    let mut agr = Agreement::default();
    for _ in 0..cfg.reps.max(1) {
        let mut l = Loop::new(&problem, &setup);
        agr.rmse_pos_m = l.run(steps, Some((&mut rec, &mut agr)), cfg.trace);
    }
    // Per-step ratios are per repetition and step, paired.
    let mut per_step: Vec<f64> = rec
        .open
        .t
        .iter()
        .zip(&rec.sqp.t)
        .map(|(o, s)| o / s)
        .collect();
    per_step.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let solvers = Solvers {
        nanompc_sqp: rec.sqp.timing(steps),
        open_panoc: rec.open.timing(steps),
        nanompc_rti_step: rec.rti_step.timing(steps),
        nanompc_rti_prepare: rec.rti_prepare.timing(steps),
        nanompc_rti_feedback: rec.rti_feedback.timing(steps),
        nanompc_condensed_prepare: rec.cond_prepare.timing(steps),
        nanompc_condensed_feedback: rec.cond_feedback.timing(steps),
        clarabel_setup_solve: rec.clarabel_setup_solve.timing(steps),
        clarabel_update_solve: rec.clarabel_update_solve.timing(steps),
        nanompc_qp_as_run: rec.ours_as_run.timing(steps),
        nanompc_ipm_cold: rec.ours_ipm_cold.timing(steps),
        nanompc_ipm_warm: rec.ours_ipm_warm.timing(steps),
    };
    let counts = Counts {
        nanompc_sqp_qp_iterations_mean: mean(&rec.sqp_qp_iters),
        open_gradient_evaluations_mean: mean(&rec.open_gradients),
        open_cost_evaluations_mean: mean(&rec.open_costs),
        open_rounds_mean: mean(&rec.open_rounds),
    };
    let r = |a: &Timing, b: &Timing| a.median_us / b.median_us;
    let s = &solvers;
    let ratios = Ratios {
        open_over_sqp: r(&s.open_panoc, &s.nanompc_sqp),
        open_over_sqp_per_step_median: percentile_sorted(&per_step, 0.5),
        open_over_sqp_best_of_reps: s.open_panoc.median_best_of_reps_us
            / s.nanompc_sqp.median_best_of_reps_us,
        open_over_rti_step: r(&s.open_panoc, &s.nanompc_rti_step),
        clarabel_setup_solve_over_qp_as_run: r(&s.clarabel_setup_solve, &s.nanompc_qp_as_run),
        clarabel_update_solve_over_qp_as_run: r(&s.clarabel_update_solve, &s.nanompc_qp_as_run),
        clarabel_update_solve_over_qp_as_run_best_of_reps: s
            .clarabel_update_solve
            .median_best_of_reps_us
            / s.nanompc_qp_as_run.median_best_of_reps_us,
        clarabel_update_solve_over_ipm_cold_best_of_reps: s
            .clarabel_update_solve
            .median_best_of_reps_us
            / s.nanompc_ipm_cold.median_best_of_reps_us,
        clarabel_update_solve_over_ipm_cold: r(&s.clarabel_update_solve, &s.nanompc_ipm_cold),
        clarabel_update_solve_over_ipm_warm: r(&s.clarabel_update_solve, &s.nanompc_ipm_warm),
        clarabel_update_solve_over_condensed_feedback: r(
            &s.clarabel_update_solve,
            &s.nanompc_condensed_feedback,
        ),
        clarabel_setup_solve_over_ipm_cold: r(&s.clarabel_setup_solve, &s.nanompc_ipm_cold),
    };
    HorizonReport {
        n: cfg.n,
        steps,
        reps: cfg.reps.max(1),
        open_tolerance: open_tol,
        open_lbfgs_memory: cfg.open_lbfgs_memory,
        open_scaling: cfg.open_scaling.name(),
        open_kkt_guard: cfg.open_kkt_guard,
        hessian_lambda_max: lambda_max,
        solvers,
        counts,
        ratios,
        agreement: agr,
    }
}
