//! The SQP-RTI state machine: `prepare` / `feedback` (the real-time iteration), full SQP
//! (`solve`), warm start and reset.
//!
//! # Storage
//! The solver owns one buffer of `T` (any `B: AsMut<[T]>`: a `Vec` on a host, a static array on a
//! microcontroller) of [`Dims::buffer_len`] numbers, so the horizon `N` is a run-time value while
//! the state and input sizes stay compile-time constants. The buffer is carved into typed blocks
//! by one layout table ([`crate::workspace`]) at the start of each phase; nothing is allocated
//! after construction ([`RtiSolver::builder`]).
//!
//! # One iteration
//! *prepare* linearises at the iterate ([`crate::linearize`]: sensitivities `A_k`, `B_k`, gaps
//! `c_k`, path-constraint rows) and factorises the QP's Hessian (condensed and Cholesky, or the
//! Riccati recursion: [`crate::qp`]). *feedback* takes the measured state, forms the QP's
//! gradient by a forward and an adjoint sweep of the stage QP ([`crate::stage_qp`]), solves the QP
//! by the ladder of [`crate::qp::strategy`], expands the state steps (the forward sweep again)
//! and updates the iterate.

use crate::builder::scale_stage_weights;
use crate::constraints::{NoConstraints, PathConstraints};
use crate::integrator::Integrator;
use crate::model::Model;
use crate::ocp::{LsqCost, Ocp, validate_input_bounds};
use crate::qp::active_set::WarmSet;
use crate::qp::strategy::Fallbacks;
use crate::real::Real;
pub use crate::settings::{AUTO_RICCATI_FROM_N, QpMethod, ROW_FAR, SolverSettings, WarmStart};
pub use crate::status::SolveInfo;
use crate::status::{Error, Status};
use crate::workspace::{Block, Dims, Layout, views};

/// Gauss-Newton SQP solver for one [`Ocp`] with model `M` and integrator `I`, storage `B`, and
/// path constraints `C` (none by default). Built by [`RtiSolver::builder`].
#[derive(Debug)]
pub struct RtiSolver<T, M, I, B, const NX: usize, const NU: usize, C = NoConstraints>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    pub(crate) constraints: C,
    /// The sizes, and where each block of `buf` is (one table: [`crate::workspace`]).
    pub(crate) dims: Dims,
    pub(crate) layout: Layout,
    /// `|du|_inf` of the last QP step of a full SQP solve (its stopping test with constraints).
    pub(crate) last_step: T,
    /// QPs the dual active-set method gave up on (solved by the interior point instead), and
    /// the last reason.
    pub(crate) fallbacks: Fallbacks,
    /// The last constrained QP's active set (the next one starts from it).
    pub(crate) warm_set: WarmSet,
    pub(crate) model: M,
    pub(crate) integrator: I,
    pub(crate) param: M::Param,
    pub(crate) ocp: Ocp<T, NX, NU>,
    pub(crate) settings: SolverSettings<T>,
    pub(crate) buf: B,
    /// The resolved QP method (never `Auto`).
    pub(crate) method: QpMethod,
    pub(crate) dt: T,
    /// The stage weights scaled by dt.
    pub(crate) q_dt: [[T; NX]; NX],
    pub(crate) s_dt: [[T; NX]; NU],
    pub(crate) r_dt: [[T; NU]; NU],
    /// `buf`'s IPM factor holds the Cholesky factor of the condensed Hessian.
    pub(crate) prepared: bool,
    /// A feedback has updated the iterate since the last prepare (a shift is due).
    pub(crate) fresh_solution: bool,
    pub(crate) u0: [T; NU],
}

impl<T, M, I, B, C, const NX: usize, const NU: usize> RtiSolver<T, M, I, B, NX, NU, C>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
    B: AsMut<[T]> + AsRef<[T]>,
    C: PathConstraints<T, NX, NU>,
{
    /// Rows per stage, bounded by the compile-time `C::MAX_ROWS` so that without constraints
    /// every row computation is compiled out.
    #[inline(always)]
    pub(crate) fn nc(&self) -> usize {
        self.dims.nc.min(C::MAX_ROWS)
    }

    /// The QP method in use (resolved from the settings for this horizon).
    pub fn qp_method(&self) -> QpMethod {
        self.method
    }

    /// The solver's sizes (what its buffer was sized for).
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Sets every state of the iterate to `x` and every input to `u` (the cold start).
    pub fn initialize(&mut self, x: &[T; NX], u: &[T; NU]) {
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
        v.x.iter_mut().for_each(|r| *r = *x);
        v.u.iter_mut().for_each(|r| *r = *u);
        self.prepared = false;
        self.fresh_solution = false;
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.ocp.n
    }

    /// The shooting interval `dt`.
    pub fn dt(&self) -> T {
        self.dt
    }

    /// The problem being solved.
    pub fn ocp(&self) -> &Ocp<T, NX, NU> {
        &self.ocp
    }

    /// The settings in use.
    pub fn settings(&self) -> &SolverSettings<T> {
        &self.settings
    }

    /// The model parameters.
    pub fn param(&self) -> &M::Param {
        &self.param
    }

    /// Replaces the model parameters (takes effect at the next prepare).
    pub fn set_param(&mut self, p: M::Param) {
        self.param = p;
        self.prepared = false;
    }

    /// Replaces the cost weights (checked as [`LsqCost::validate`] does; on an error nothing
    /// changes). They take effect at the next [`Self::prepare`], which must come before the next
    /// feedback; the iterate is kept.
    pub fn set_cost(&mut self, cost: &LsqCost<T, NX, NU>) -> Result<(), Error> {
        cost.validate()?;
        scale_stage_weights(
            cost,
            self.dt,
            &mut self.q_dt,
            &mut self.s_dt,
            &mut self.r_dt,
        );
        self.ocp.cost = *cost;
        self.prepared = false;
        Ok(())
    }

    /// Replaces the input bounds (`u_min < u_max` in every component, no NaN; on an error nothing
    /// changes). They take effect at the next [`Self::prepare`], which must come before the next
    /// feedback; an iterate outside the new bounds is brought inside by the next QP.
    pub fn set_input_bounds(&mut self, u_min: [T; NU], u_max: [T; NU]) -> Result<(), Error> {
        validate_input_bounds(&u_min, &u_max)?;
        self.ocp.u_min = u_min;
        self.ocp.u_max = u_max;
        self.warm_set = WarmSet::default();
        self.prepared = false;
        Ok(())
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The path constraints.
    pub fn constraints(&self) -> &C {
        &self.constraints
    }

    /// The path constraints, to change their data (obstacles, limits); changes take effect at
    /// the next [`Self::prepare`] (the rows are linearised there). The number of rows is fixed.
    pub fn constraints_mut(&mut self) -> &mut C {
        &mut self.constraints
    }

    /// Path-constraint rows per stage.
    pub fn constraint_rows(&self) -> usize {
        self.nc()
    }

    /// The QPs the dual active-set method gave up on (they were solved by the interior point),
    /// and why the last one was.
    pub fn active_set_fallbacks(&self) -> Fallbacks {
        self.fallbacks
    }

    /// Sets the reference of stage `k < N`: `x` for the state part, `u` for the input part of `yref_k`.
    /// A non-finite value is stored and reported as [`Error::NonFiniteReference`] by the next feedback.
    pub fn set_reference(&mut self, k: usize, x: &[T; NX], u: &[T; NU]) -> Result<(), Error> {
        if k >= self.ocp.n {
            return Err(Error::StageOutOfRange);
        }
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
        v.xref[k] = *x;
        v.uref[k] = *u;
        Ok(())
    }

    /// Sets the terminal reference `xref_N`.
    pub fn set_terminal_reference(&mut self, x: &[T; NX]) {
        let n = self.ocp.n;
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
        v.xref[n] = *x;
    }

    /// The command to apply: the first input of the last solution, or the model's safe input
    /// after an error.
    pub fn command(&self) -> [T; NU] {
        self.u0
    }

    /// State `k <= N` of the current iterate.
    pub fn state(&self, k: usize) -> Option<[T; NX]> {
        let n = self.ocp.n;
        let off = self.layout.start(Block::X) + k * NX;
        (k <= n).then(|| {
            let s = &self.buf.as_ref()[off..off + NX];
            core::array::from_fn(|i| s[i])
        })
    }

    /// Input `k < N` of the current iterate.
    pub fn input(&self, k: usize) -> Option<[T; NU]> {
        let n = self.ocp.n;
        let off = self.layout.start(Block::U) + k * NU;
        (k < n).then(|| {
            let s = &self.buf.as_ref()[off..off + NU];
            core::array::from_fn(|i| s[i])
        })
    }

    /// RTI preparation phase, run before the next measurement arrives: (shift,) integrate with
    /// sensitivities, condense the Hessian and factorise it.
    #[inline(never)]
    pub fn prepare(&mut self) -> Result<(), Error> {
        if self.fresh_solution && self.settings.warm_start == WarmStart::Shift {
            let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
            v.x.copy_within(1.., 0);
            let n = v.u.len();
            v.u.copy_within(1.., 0);
            v.u[n - 1] = v.u[n.saturating_sub(2)];
        }
        self.fresh_solution = false;
        let r = self.linearize();
        if r.is_err() {
            self.fail();
        }
        r
    }

    /// RTI feedback phase: with the measured state `x0`, solve the QP, update the iterate and
    /// return what happened; the input to apply is [`Self::command`].
    #[inline(never)]
    pub fn feedback(&mut self, x0: &[T; NX]) -> Result<SolveInfo<T>, Error> {
        if x0.iter().any(|v| !v.is_finite()) {
            self.fail();
            return Err(Error::NonFiniteState);
        }
        if !self.prepared {
            self.fail();
            return Err(Error::NotPrepared);
        }
        self.prepared = false;
        let r = self.gradient(x0).and_then(|_| self.qp_step(x0));
        match r {
            Ok(q) => {
                self.fresh_solution = true;
                Ok(SolveInfo {
                    status: q.status,
                    sqp_iterations: 1,
                    qp_iterations: q.iterations,
                    qp_kkt: q.kkt,
                    kkt: T::of(f64::NAN),
                    slack_max: q.slack_max,
                    constraints_active: q.constraints_active,
                    active_set_fallback: q.fallback,
                })
            }
            Err(e) => {
                self.fail_reset(x0, e);
                Err(e)
            }
        }
    }

    /// Full SQP from the current iterate with the measured state `x0`: Gauss-Newton steps until the
    /// KKT residual is below `sqp_tol` or `sqp_max_iter` iterations.
    pub fn solve(&mut self, x0: &[T; NX]) -> Result<SolveInfo<T>, Error> {
        if x0.iter().any(|v| !v.is_finite()) {
            self.fail();
            return Err(Error::NonFiniteState);
        }
        let mut qp_iterations = 0;
        let mut qp_kkt = T::ZERO;
        let mut slack_max = T::ZERO;
        let mut qp_status = Status::Converged;
        let mut constraints_active = false;
        let mut active_set_fallback = None;
        self.last_step = T::INFINITY;
        for it in 0..=self.settings.sqp_max_iter {
            let kkt = match self.linearize().and_then(|_| self.gradient(x0)) {
                Ok(()) => self.nlp_kkt(x0),
                Err(e) => {
                    self.fail_reset(x0, e);
                    return Err(e);
                }
            };
            if kkt <= self.settings.sqp_tol || it == self.settings.sqp_max_iter {
                self.prepared = false;
                self.fresh_solution = true;
                let status = if kkt > self.settings.sqp_tol {
                    Status::MaxIterations
                } else if qp_status == Status::Softened {
                    Status::Softened
                } else {
                    Status::Converged
                };
                self.u0 = self.input(0).unwrap_or(self.u0);
                return Ok(SolveInfo {
                    status,
                    sqp_iterations: it,
                    qp_iterations,
                    qp_kkt,
                    kkt,
                    slack_max,
                    constraints_active,
                    active_set_fallback,
                });
            }
            match self.qp_step(x0) {
                Ok(q) => {
                    qp_iterations += q.iterations;
                    qp_kkt = q.kkt;
                    slack_max = q.slack_max;
                    qp_status = q.status;
                    constraints_active = q.constraints_active;
                    active_set_fallback = q.fallback.or(active_set_fallback);
                }
                Err(e) => {
                    self.fail_reset(x0, e);
                    return Err(e);
                }
            }
        }
        unreachable_ok()
    }

    pub(crate) fn fail(&mut self) {
        self.u0 = self.model.safe_input(&self.param);
        self.prepared = false;
    }

    /// After a failure inside the solver: safe command, and an iterate the next call can start from.
    fn fail_reset(&mut self, x0: &[T; NX], e: Error) {
        self.fail();
        if e.is_numerical() {
            let u = self.u0;
            self.initialize(x0, &u);
        }
    }

    /// The NLP's KKT residual at the current linearisation (after `gradient`).
    fn nlp_kkt(&mut self, x0: &[T; NX]) -> T {
        let n = self.ocp.n;
        let nc = self.nc();
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
        let mut r = T::ZERO;
        for i in 0..NX {
            r = r.max((x0[i] - v.x[0][i]).abs());
        }
        for c in v.c.iter() {
            for ci in c {
                r = r.max(ci.abs());
            }
        }
        if nc > 0 {
            // The reduced gradient ignores the constraints' multipliers: the step instead.
            return r.max(self.last_step);
        }
        for i in 0..n * NU {
            // Projected gradient step of the reduced problem: 0 iff first-order optimal.
            let p = (-v.g[i]).max(v.lb[i]).min(v.ub[i]);
            r = r.max(p.abs());
        }
        r
    }
}

#[inline(always)]
fn unreachable_ok<T>() -> Result<T, Error> {
    // The loop above returns at `it == sqp_max_iter` at the latest.
    Err(Error::InvalidSettings("sqp_max_iter"))
}
