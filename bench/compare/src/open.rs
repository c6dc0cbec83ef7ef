//! OpEn's PANOC on the single-shooting OCP ([`SingleShooting`]), box constraints as OpEn's
//! [`Rectangle`], warm started from the previous solution.
//!
//! # Tolerance
//! PANOC stops when `|v - Pi(v - gamma grad J(v))|_2 < epsilon` (OpEn's "fixed-point residual"
//! times gamma), where `gamma = 0.95 / L` comes from OpEn's running estimate `L` of the Lipschitz
//! constant of `grad J`. Our full SQP stops when `|u - Pi(u - grad J(u))|_inf <= 1e-4` plus the
//! multiple-shooting gaps (zero in single shooting). For `gamma <= 1` every component satisfies
//! `|Pi(u - gamma g)_i - u_i| >= gamma |Pi(u - g)_i - u_i|`, so OpEn's test implies ours when
//! `epsilon <= 1e-4 gamma` (see [`crate::bench::open_tolerance_of`]). But `gamma` is internal to
//! OpEn's cache, it shrinks whenever the Lipschitz estimate is doubled, and OpEn returns the
//! projected half step, not the point the residual was measured at: a fixed `epsilon` does not
//! guarantee our accuracy. So by default ([`OpenPanoc::with_kkt_target`]) the solve ends with
//! *our* test: PANOC with `epsilon`, then our KKT residual (one gradient evaluation, timed with
//! the rest); while it exceeds the target, `epsilon` is divided by 10 and PANOC continues from
//! where it stopped. Both solvers then meet the same test at every control instant.
//!
//! # Scaling
//! PANOC may run on scaled variables `v = u / d` ([`Scaling`]): the objective `J(D v)`, its
//! gradient `D grad J(D v)` and the box `[lb / d, ub / d]`, all still one OCP.

use crate::qp::OwnedQp;
use crate::shooting::{SingleShooting, projected_gradient_residual};
use nanompc_ocp::linalg::row_start;
use optimization_engine::constraints::Rectangle;
use optimization_engine::core::ExitStatus;
use optimization_engine::panoc::{PANOCCache, PANOCOptimizer};
use optimization_engine::{Problem, SolverError};
use std::cell::RefCell;

/// How PANOC's variables are scaled, `u = D v`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scaling {
    /// `v = u`.
    None,
    /// Jacobi: `d_i = 1 / sqrt(H_ii)` of the condensed Hessian at the helix start, fixed for the
    /// run (so that `D H D` has a unit diagonal).
    Jacobi,
}

impl Scaling {
    /// The scale factors for a QP's Hessian.
    pub fn of(self, qp: &OwnedQp) -> Vec<f64> {
        match self {
            Scaling::None => vec![1.0; qp.n],
            Scaling::Jacobi => (0..qp.n)
                .map(|i| 1.0 / qp.h[row_start(i) + i].sqrt())
                .collect(),
        }
    }

    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Scaling::None => "none",
            Scaling::Jacobi => "jacobi",
        }
    }
}

/// The benchmark's L-BFGS memory: the fastest of 10 (OpEn's code generator's default), 20 and
/// 40 on the N = 10 helix loop (see docs/comparison.md).
pub const LBFGS_MEMORY: usize = 40;

/// What one solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenInfo {
    /// The solve reached its test (with a KKT target: ours). Otherwise the iterate was reset to
    /// the warm start, so that a failed solve does not poison the next one.
    pub converged: bool,
    /// OpEn returned an error (a non-finite cost or gradient at a line-search point outside the
    /// box); the iterate was reset to the warm start.
    pub error: bool,
    /// PANOC iterations over all rounds.
    pub iterations: usize,
    /// PANOC rounds (1 without a KKT target; more when `epsilon` had to be tightened).
    pub rounds: usize,
    /// The last round's `epsilon`.
    pub epsilon: f64,
    /// Final `|gamma FPR|_2` (OpEn's stopping quantity).
    pub fpr: f64,
    /// Our KKT residual at the solution (NaN without a KKT target).
    pub kkt: f64,
    /// Cost evaluations (simulation only).
    pub cost_calls: usize,
    /// Gradient evaluations (simulation with sensitivities and adjoint sweep).
    pub gradient_calls: usize,
}

/// OpEn's PANOC with its cache (allocated once) and the warm-start iterate.
#[derive(Debug)]
pub struct OpenPanoc {
    cache: PANOCCache<f64>,
    /// The iterate in scaled variables.
    v: Vec<f64>,
    /// The iterate in inputs, `D v`.
    u: Vec<f64>,
    d: Vec<f64>,
    /// The box in scaled variables.
    lb_v: Vec<f64>,
    ub_v: Vec<f64>,
    /// The box in inputs.
    lb: Vec<f64>,
    ub: Vec<f64>,
    tolerance: f64,
    max_iter: usize,
    kkt_target: Option<f64>,
    /// `u` and `grad J(u)` inside the callbacks.
    work: RefCell<(Vec<f64>, Vec<f64>)>,
    /// The warm start of the current solve.
    v_start: Vec<f64>,
}

impl OpenPanoc {
    /// PANOC on the inputs in the box `[lb, ub]`, stopping at `|gamma FPR|_2 < tolerance` or
    /// after `max_iter` iterations, with L-BFGS memory `lbfgs_memory`.
    pub fn new(
        lb: Vec<f64>,
        ub: Vec<f64>,
        tolerance: f64,
        max_iter: usize,
        lbfgs_memory: usize,
    ) -> Self {
        let d = vec![1.0; lb.len()];
        Self::scaled(lb, ub, d, tolerance, max_iter, lbfgs_memory)
    }

    /// PANOC on the scaled variables `v = u / d`.
    pub fn scaled(
        lb: Vec<f64>,
        ub: Vec<f64>,
        d: Vec<f64>,
        tolerance: f64,
        max_iter: usize,
        lbfgs_memory: usize,
    ) -> Self {
        let dim = lb.len();
        assert_eq!(d.len(), dim, "one scale factor per variable");
        assert!(
            d.iter().all(|x| *x > 0.0 && x.is_finite()),
            "positive scales"
        );
        Self {
            cache: PANOCCache::new(dim, tolerance, lbfgs_memory),
            v: vec![0.0; dim],
            u: vec![0.0; dim],
            lb_v: lb.iter().zip(&d).map(|(l, s)| l / s).collect(),
            ub_v: ub.iter().zip(&d).map(|(u, s)| u / s).collect(),
            lb,
            ub,
            d,
            tolerance,
            max_iter,
            kkt_target: None,
            work: RefCell::new((vec![0.0; dim], vec![0.0; dim])),
            v_start: vec![0.0; dim],
        }
    }

    /// Ends every solve with our KKT test `|u - Pi(u - grad J)|_inf <= target`, tightening
    /// `epsilon` tenfold and continuing while it fails (see the module docs).
    #[must_use]
    pub fn with_kkt_target(mut self, target: f64) -> Self {
        self.kkt_target = Some(target);
        self
    }

    /// The starting `epsilon` of every solve.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Sets the iterate (the cold start: every stage `u`).
    pub fn initialize(&mut self, u: &[f64]) {
        let nu = u.len();
        for i in 0..self.u.len() {
            self.u[i] = u[i % nu];
            self.v[i] = self.u[i] / self.d[i];
        }
    }

    /// The current solution in inputs (`N NU`).
    pub fn solution(&self) -> &[f64] {
        &self.u
    }

    /// Solves from the current iterate (the previous solution, unshifted). A solve that fails
    /// (OpEn's error, or not converged) leaves the iterate at its warm start.
    pub fn solve(&mut self, obj: &SingleShooting) -> OpenInfo {
        self.v_start.copy_from_slice(&self.v);
        let r = self.solve_inner(obj);
        let failed = match &r {
            Ok(i) => !i.converged,
            Err(_) => true,
        };
        if failed {
            self.v.copy_from_slice(&self.v_start);
            for i in 0..self.v.len() {
                self.u[i] = self.d[i] * self.v[i];
            }
        }
        let (cost_calls, gradient_calls) = obj.counters();
        match r {
            Ok(i) => i,
            Err(_) => OpenInfo {
                converged: false,
                error: true,
                iterations: 0,
                rounds: 0,
                epsilon: self.tolerance,
                fpr: f64::NAN,
                kkt: f64::NAN,
                cost_calls,
                gradient_calls,
            },
        }
    }

    fn solve_inner(&mut self, obj: &SingleShooting) -> Result<OpenInfo, SolverError> {
        obj.reset_counters();
        let Self {
            cache,
            v,
            u,
            d,
            lb_v,
            ub_v,
            lb,
            ub,
            tolerance,
            max_iter,
            kkt_target,
            work,
            ..
        } = self;
        let rect = Rectangle::new(Some(&lb_v[..]), Some(&ub_v[..]));
        let d = &d[..];
        let df = |v: &[f64], g: &mut [f64]| -> Result<(), SolverError> {
            let mut w = work.borrow_mut();
            let (u, gu) = &mut *w;
            for i in 0..v.len() {
                u[i] = d[i] * v[i];
            }
            obj.gradient(u, gu);
            for i in 0..v.len() {
                g[i] = d[i] * gu[i];
            }
            Ok(())
        };
        let f = |v: &[f64], c: &mut f64| -> Result<(), SolverError> {
            let mut w = work.borrow_mut();
            let u = &mut w.0;
            for i in 0..v.len() {
                u[i] = d[i] * v[i];
            }
            *c = obj.cost(u);
            Ok(())
        };
        let mut info = OpenInfo {
            converged: true,
            error: false,
            iterations: 0,
            rounds: 0,
            epsilon: *tolerance,
            fpr: f64::NAN,
            kkt: f64::NAN,
            cost_calls: 0,
            gradient_calls: 0,
        };
        let mut eps = *tolerance;
        loop {
            let problem = Problem::new(&rect, &df, &f);
            let left = max_iter.saturating_sub(info.iterations).max(1);
            let mut panoc = PANOCOptimizer::new(problem, cache)
                .with_tolerance(eps)
                .with_max_iter(left);
            let st = panoc.solve(v)?;
            info.rounds += 1;
            info.iterations += st.iterations();
            info.epsilon = eps;
            info.fpr = st.norm_fpr();
            info.converged = st.exit_status() == ExitStatus::Converged;
            for i in 0..v.len() {
                u[i] = d[i] * v[i];
            }
            let Some(target) = *kkt_target else { break };
            let mut w = work.borrow_mut();
            let g = &mut w.1;
            obj.gradient(u, g);
            info.kkt = projected_gradient_residual(u, g, lb, ub);
            if info.kkt <= target {
                // Our test holds: converged in our sense, whatever OpEn's own exit status.
                info.converged = true;
                break;
            }
            if !info.converged || info.iterations >= *max_iter || eps < 1e-15 {
                info.converged = false;
                break;
            }
            eps *= 0.1;
        }
        let (cost_calls, gradient_calls) = obj.counters();
        info.cost_calls = cost_calls;
        info.gradient_calls = gradient_calls;
        Ok(info)
    }
}
