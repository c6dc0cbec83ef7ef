//! The QP ladder of one SQP iteration: which QP solver runs, in which order, on what.
//!
//! 1. **Unconstrained shortcut.** `z = -H^{-1} g` with the factor `prepare` made. Inside the
//!    input bounds and satisfying every linearised path constraint, it is the QP's exact solution.
//! 2. **Row screening.** Rows whose value at `z` is below `-ROW_SCREEN` are left out of the QP.
//! 3. **Dual active set** on the factor of `H` (path constraints, or bounds with
//!    `active_set_bounds`), started from the previous QP's active set.
//! 4. **Interior point** when the active-set method gives up (recorded in [`Fallbacks`]); it
//!    factorises `H + D + G' W G` over the factor of `H`, so later rounds use it too. All its
//!    solves of one ladder share one budget of `IpmSettings::max_iter` iterations: a bounded
//!    work per RTI step. A solve stopped by it ends strictly inside the bounds (clipped into
//!    them), and the ladder reports `QpNotConverged`; the next RTI step starts from there.
//! 5. **Re-solve** when a screened-out row is violated at the solution: it joins and the QP is
//!    solved again; on the third round every row is in.
//!
//! The caller expands the input steps into state steps (the forward sweep of the stage QP).

use super::active_set::{ActiveSetError, Rows, WarmSet, solve_soft_active_set};
use super::riccati::{RiccatiKkt, RiccatiWork};
use crate::constraints::PathConstraints;
use crate::integrator::Integrator;
use crate::model::Model;
#[cfg(feature = "condensed")]
use crate::qp::DenseKkt;
use crate::qp::{IpmSettings, IpmVectors, KktSystem, QpStatus, SoftRows, solve_ipm};
use crate::real::Real;
use crate::rti::QpMethod;
use crate::rti::RtiSolver;
use crate::stage_qp::StageQp;
use crate::status::{Error, Status};
use crate::workspace::{row_views, views};

/// Path-constraint rows whose linearised value at the unconstrained QP step is below minus this
/// are left out of the QP (and checked at its solution: a violated one joins the QP, which is
/// solved again). In the rows' own units (metres for distances).
pub const ROW_SCREEN: f64 = 0.1;

/// Rounds of the ladder (the last one with every row in).
const ROUNDS: usize = 3;

/// What one QP solve of the ladder reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpReport<T> {
    /// How it ended (`Converged`, `QpNotConverged` or `Softened`).
    pub status: Status,
    /// QP iterations: active-set steps plus interior-point iterations, over every round.
    pub iterations: usize,
    /// The QP's KKT residual (interior point; 0 for the exact active-set and unconstrained
    /// solutions unless `check_unconstrained_kkt`).
    pub kkt: T,
    /// The largest soft slack of the path constraints.
    pub slack_max: T,
    /// Whether the unconstrained step violated a path constraint.
    pub constraints_active: bool,
    /// Why the dual active-set method gave up on this QP (the interior point solved it), the
    /// last reason over the rounds; `None` when it did not give up or did not run.
    pub fallback: Option<ActiveSetError>,
}

/// The interior-point fallbacks of the dual active-set method: how many QPs it gave up on
/// (they were solved by the interior point), and why it gave up last.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fallbacks {
    /// QPs solved by the interior point after the active-set method gave up.
    pub count: usize,
    /// The reason of the last one.
    pub last: Option<ActiveSetError>,
}

/// The blocks of the Riccati factors.
pub(crate) type RiccatiParts<'a, T, const NX: usize, const NU: usize> = RiccatiWork<'a, T, NX, NU>;

/// Everything either KKT system of the stage QP is made of (borrowed from the solver's buffer).
// Without the `condensed` feature the dense system's parts are carried but never read.
#[cfg_attr(not(feature = "condensed"), allow(dead_code))]
pub(crate) struct KktParts<'a, T, const NX: usize, const NU: usize> {
    /// The Riccati path (else the dense, condensed one).
    pub(crate) riccati: bool,
    pub(crate) ric: RiccatiParts<'a, T, NX, NU>,
    pub(crate) hess: &'a [T],
    pub(crate) factor: &'a mut [T],
    pub(crate) a: &'a [[[T; NX]; NX]],
    pub(crate) b: &'a [[[T; NU]; NX]],
    pub(crate) q: &'a [[T; NX]; NX],
    pub(crate) s: &'a [[T; NX]; NU],
    pub(crate) r: &'a [[T; NU]; NU],
    pub(crate) q_n: &'a [[T; NX]; NX],
    /// The QP's gradient (empty while only factorising).
    pub(crate) g: &'a [T],
    /// Rows: `C`, `D` per stage row, `nc` per stage; dense path: `G` and the scratch `H + G' W G`.
    pub(crate) rx: &'a [[T; NX]],
    pub(crate) ru: &'a [[T; NU]],
    pub(crate) nc: usize,
    pub(crate) g_dense: &'a [T],
    pub(crate) hw: &'a mut [T],
}

impl<T: Real, const NX: usize, const NU: usize> KktParts<'_, T, NX, NU> {
    /// The KKT system with the rows whose mask is `on` (a bundle of borrows, made for free).
    #[inline(always)]
    pub(crate) fn system<'s>(&'s mut self, on: &'s [T]) -> AnyKkt<'s, T, NX, NU> {
        #[cfg(feature = "condensed")]
        if !self.riccati {
            let n = self.a.len();
            let mut k = DenseKkt::new(n * NU, self.hess, self.g, &mut *self.factor);
            k.g_rows = self.g_dense;
            k.m = (n + 1) * self.nc;
            k.hw = &mut *self.hw;
            k.row_on = on;
            return AnyKkt::Dense(k);
        }
        // Every per-stage block sliced to the horizon (equal lengths: no bounds checks).
        let n = self.a.len();
        let work = RiccatiWork {
            y: &mut self.ric.y[..n],
            l: &mut self.ric.l[..n],
            v: &mut self.ric.v[..n],
            dx: &mut self.ric.dx[..n + 1],
        };
        let (q, s, r, q_n) = (self.q, self.s, self.r, self.q_n);
        let kkt = RiccatiKkt::new(self.a, &self.b[..n], q, s, r, q_n, work);
        AnyKkt::Riccati(
            kkt.with_gradient(self.g)
                .with_rows(self.rx, self.ru, self.nc)
                .with_row_mask(on),
        )
    }
}

/// The path-constraint data of the QP.
pub(crate) struct RowData<'a, T> {
    /// Constants of the rows (value at the free response).
    pub(crate) c: &'a [T],
    pub(crate) l1: &'a [T],
    pub(crate) l2: &'a [T],
    /// The rows that are linearised.
    pub(crate) on: &'a [T],
    /// The rows of the QP being solved.
    pub(crate) qp_on: &'a mut [T],
    /// Scratch: row values.
    pub(crate) val: &'a mut [T],
    /// The interior point's row vectors (the soft slacks of the active set inside).
    pub(crate) soft: &'a mut [T],
    /// The active-set method's scratch.
    pub(crate) aset: &'a mut [T],
}

/// The QP of one SQP iteration.
pub(crate) struct QpProblem<'a, T, const NX: usize, const NU: usize> {
    pub(crate) kkt: KktParts<'a, T, NX, NU>,
    pub(crate) lb: &'a [T],
    pub(crate) ub: &'a [T],
    pub(crate) rows: RowData<'a, T>,
}

/// The ladder's state kept between QPs.
pub(crate) struct Memory<'a> {
    pub(crate) warm_set: &'a mut WarmSet,
    pub(crate) fallbacks: &'a mut Fallbacks,
}

/// The QP solver of a round.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Method {
    /// The dual active set on the factor of `H`.
    ActiveSet,
    /// The interior point (it overwrites the factor of `H`).
    InteriorPoint,
}

/// Solves the QP (the factor of `H` ready from the preparation phase) by the ladder (module
/// docs); the input steps are in `w.z` on return. `m` is the number of rows (a constant 0
/// without path constraints, so that their code is compiled out).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn solve<T: Real, const NX: usize, const NU: usize>(
    m: usize,
    p: &mut QpProblem<'_, T, NX, NU>,
    w: &mut IpmVectors<'_, T>,
    ipm: &IpmSettings<T>,
    active_set_bounds: bool,
    check_unconstrained_kkt: bool,
    mem: Memory<'_>,
) -> Result<QpReport<T>, Error> {
    let nv = p.lb.len();
    let g = p.kkt.g;
    // 1. The unconstrained minimiser -H^{-1} g.
    unconstrained_step(&mut p.kkt, g, w.z);
    let mut inside = (0..nv).all(|i| w.z[i] >= p.lb[i] && w.z[i] <= p.ub[i]);
    // 2. Rows at the unconstrained step (its state steps are still in the system).
    let mut rows_violated = false;
    if m > 0 {
        let r = &mut p.rows;
        p.kkt.system(r.on).rows_of_last_solve(w.z, r.val);
        for j in 0..m {
            let on = r.on[j] != T::ZERO;
            let val = r.c[j] + r.val[j];
            rows_violated |= on && val > T::ZERO;
            r.qp_on[j] = if on && val >= -T::of(ROW_SCREEN) {
                T::ONE
            } else {
                T::ZERO
            };
        }
        inside &= !rows_violated;
    }
    if inside {
        // All multipliers zero: the KKT residual is that of H z + g.
        let mut kkt = T::ZERO;
        if check_unconstrained_kkt {
            p.kkt.system(&[]).grad(w.z, w.rd);
            for i in 0..nv {
                kkt = kkt.max(w.rd[i].abs());
            }
        }
        return Ok(QpReport {
            status: Status::Converged,
            iterations: 0,
            kkt,
            slack_max: T::ZERO,
            constraints_active: false,
            fallback: None,
        });
    }
    let mut g_max = T::ZERO;
    for gi in g.iter() {
        g_max = g_max.max(gi.abs());
    }
    // 3.-5. Active set, interior point, re-solve.
    // Without the `active-set` feature the method is not built: every QP goes to the interior
    // point (with rows too).
    let mut method = if cfg!(feature = "active-set") && (m > 0 || active_set_bounds) {
        Method::ActiveSet
    } else {
        Method::InteriorPoint
    };
    let mut iterations = 0;
    // Interior-point iterations so far, and the last solve's KKT residual and largest slack.
    let mut ipm_iterations = 0;
    let mut last_ipm = (T::ZERO, T::ZERO);
    let mut fallback = None;
    for round in 0..ROUNDS {
        let mut outcome = None;
        if method == Method::ActiveSet {
            // From the unconstrained minimiser: in the first round `w.z` still holds it.
            if round > 0 {
                unconstrained_step(&mut p.kkt, g, w.z);
            }
            match active_set(m, p, w, ipm.tol, mem.warm_set) {
                Ok((steps, slack_max)) => {
                    iterations += steps;
                    outcome = Some((true, T::ZERO, slack_max));
                }
                Err(e) => {
                    mem.fallbacks.count += 1;
                    mem.fallbacks.last = Some(e);
                    fallback = Some(e);
                    unconstrained_step(&mut p.kkt, g, w.z);
                }
            }
        }
        let (solved, kkt, slack_max) = match outcome {
            Some(o) => o,
            None if ipm_iterations >= ipm.max_iter => {
                // The step's interior-point budget is spent: the last solution (or the
                // unconstrained step), clipped into the box, is a valid command.
                for i in 0..nv {
                    w.z[i] = w.z[i].max(p.lb[i]).min(p.ub[i]);
                }
                (false, last_ipm.0, last_ipm.1)
            }
            None => {
                method = Method::InteriorPoint;
                // One budget of `max_iter` interior-point iterations for the whole ladder.
                let budget = IpmSettings {
                    max_iter: ipm.max_iter - ipm_iterations,
                    ..*ipm
                };
                let (it, o) = interior_point(m, p, w, T::ONE + g_max, &budget)?;
                iterations += it;
                ipm_iterations += it;
                last_ipm = (o.1, o.2);
                o
            }
        };
        // 5. A row left out but violated by the solution joins the QP.
        if round + 1 < ROUNDS && m > 0 && join_violated_rows(m, p, w.z) {
            if round + 2 == ROUNDS {
                p.rows.qp_on.copy_from_slice(p.rows.on);
            }
            continue;
        }
        let status = if !solved {
            Status::QpNotConverged
        } else if slack_max > T::of(100.0) * ipm.tol {
            Status::Softened
        } else {
            Status::Converged
        };
        return Ok(QpReport {
            status,
            iterations,
            kkt,
            slack_max,
            constraints_active: rows_violated,
            fallback,
        });
    }
    // The last round always returns.
    Err(Error::NonFiniteResult)
}

/// `z = -H^{-1} g` with the factor in the system.
#[inline(always)]
fn unconstrained_step<T: Real, const NX: usize, const NU: usize>(
    kkt: &mut KktParts<'_, T, NX, NU>,
    g: &[T],
    z: &mut [T],
) {
    for (zi, gi) in z.iter_mut().zip(g) {
        *zi = -*gi;
    }
    kkt.system(&[]).solve(z);
}

/// The dual active-set method on the factor of `H`: (steps, largest slack).
#[inline(always)]
fn active_set<T: Real, const NX: usize, const NU: usize>(
    m: usize,
    p: &mut QpProblem<'_, T, NX, NU>,
    w: &mut IpmVectors<'_, T>,
    tol: T,
    warm: &mut WarmSet,
) -> Result<(usize, T), ActiveSetError> {
    let r = &mut p.rows;
    let mut sys = p.kkt.system(&*r.qp_on);
    let rows = Rows {
        c: r.c,
        l1: r.l1,
        l2: r.l2,
        on: &*r.qp_on,
    };
    let info = solve_soft_active_set(
        &mut sys,
        p.lb,
        p.ub,
        rows,
        w.z,
        &mut r.soft[2 * m..3 * m],
        r.aset,
        tol,
        warm,
    )?;
    Ok((info.steps, info.slack_max))
}

/// The interior point: (iterations, (solved, KKT residual, largest slack)).
#[inline(always)]
fn interior_point<T: Real, const NX: usize, const NU: usize>(
    m: usize,
    p: &mut QpProblem<'_, T, NX, NU>,
    w: &mut IpmVectors<'_, T>,
    g_scale: T,
    settings: &IpmSettings<T>,
) -> Result<(usize, (bool, T, T)), Error> {
    let r = &mut p.rows;
    let mut sys = p.kkt.system(&*r.qp_on);
    let mut rows = if m > 0 {
        Some(SoftRows::from_slice(
            m,
            r.c,
            r.l1,
            r.l2,
            &*r.qp_on,
            &mut *r.soft,
        )?)
    } else {
        None
    };
    let info = solve_ipm(
        &mut sys,
        p.lb,
        p.ub,
        rows.as_mut(),
        g_scale,
        w,
        settings,
        true,
    )?;
    Ok((
        info.iterations,
        (info.status == QpStatus::Solved, info.kkt, info.slack_max),
    ))
}

/// Rows left out of the QP but violated at `z` join it; whether any did.
fn join_violated_rows<T: Real, const NX: usize, const NU: usize>(
    m: usize,
    p: &mut QpProblem<'_, T, NX, NU>,
    z: &[T],
) -> bool {
    let r = &mut p.rows;
    p.kkt.system(r.on).rows_mul(z, r.val);
    let mut joined = false;
    for j in 0..m {
        if r.on[j] != T::ZERO && r.qp_on[j] == T::ZERO && r.c[j] + r.val[j] > T::ZERO {
            r.qp_on[j] = T::ONE;
            joined = true;
        }
    }
    joined
}

/// The QP path of a solver: static dispatch between the two KKT systems (the dense one only with
/// the `condensed` feature: without it the dense row code is not linked).
pub(crate) enum AnyKkt<'a, T, const NX: usize, const NU: usize> {
    #[cfg(feature = "condensed")]
    Dense(DenseKkt<'a, T>),
    Riccati(RiccatiKkt<'a, T, NX, NU>),
}

macro_rules! dispatch {
    ($self:ident, $k:ident => $e:expr) => {
        match $self {
            #[cfg(feature = "condensed")]
            AnyKkt::Dense($k) => $e,
            AnyKkt::Riccati($k) => $e,
        }
    };
}

impl<T: Real, const NX: usize, const NU: usize> KktSystem<T> for AnyKkt<'_, T, NX, NU> {
    fn dim(&self) -> usize {
        dispatch!(self, k => k.dim())
    }
    fn grad(&mut self, z: &[T], out: &mut [T]) {
        dispatch!(self, k => k.grad(z, out))
    }
    fn factor(&mut self, d: &[T]) -> bool {
        dispatch!(self, k => k.factor(d))
    }
    fn solve(&mut self, x: &mut [T]) {
        dispatch!(self, k => k.solve(x))
    }
    fn rows(&self) -> usize {
        dispatch!(self, k => k.rows())
    }
    fn factor_rows(&mut self, d: &[T], w: &[T]) -> bool {
        dispatch!(self, k => k.factor_rows(d, w))
    }
    fn rows_mul(&mut self, z: &[T], out: &mut [T]) {
        dispatch!(self, k => k.rows_mul(z, out))
    }
    fn rows_tmul_add(&mut self, v: &[T], out: &mut [T]) {
        dispatch!(self, k => k.rows_tmul_add(v, out))
    }
    fn rows_of_last_solve(&mut self, z: &[T], out: &mut [T]) {
        dispatch!(self, k => k.rows_of_last_solve(z, out))
    }
}

impl<T, M, I, B, C, const NX: usize, const NU: usize> RtiSolver<T, M, I, B, NX, NU, C>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
    B: AsMut<[T]> + AsRef<[T]>,
    C: PathConstraints<T, NX, NU>,
{
    /// Solves the QP of the current linearisation by the ladder ([`crate::qp::strategy`]), expands
    /// the step and updates the iterate; sets the command.
    pub(crate) fn qp_step(&mut self, x0: &[T; NX]) -> Result<QpReport<T>, Error> {
        let n = self.ocp.n;
        let nv = n * NU;
        let nc = self.nc();
        let m = (n + 1) * nc;
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut()).fit(self.ocp.n);
        let mut w = IpmVectors::from_slice(nv, v.ipm)?;
        let rv = row_views::<T, NX, NU>(v.rows);
        let mut qp = QpProblem {
            kkt: KktParts {
                riccati: self.method == QpMethod::Riccati || !cfg!(feature = "condensed"),
                ric: v.ric,
                hess: v.hess,
                factor: v.factor,
                a: v.a,
                b: v.b,
                q: &self.q_dt,
                s: &self.s_dt,
                r: &self.r_dt,
                q_n: &self.ocp.cost.q_n,
                g: v.g,
                rx: rv.rx,
                ru: rv.ru,
                nc,
                g_dense: rv.g_dense,
                hw: rv.hw,
            },
            lb: v.lb,
            ub: v.ub,
            rows: RowData {
                c: rv.c,
                l1: rv.l1,
                l2: rv.l2,
                on: rv.on,
                qp_on: rv.qp_on,
                val: rv.val,
                soft: rv.soft,
                aset: rv.aset,
            },
        };
        let memory = Memory {
            warm_set: &mut self.warm_set,
            fallbacks: &mut self.fallbacks,
        };
        let s = &self.settings;
        let report = solve(
            m,
            &mut qp,
            &mut w,
            &s.qp,
            s.active_set_bounds,
            s.check_unconstrained_kkt,
            memory,
        )?;
        // Expand (the forward sweep with the input steps) and update.
        let stage = StageQp {
            a: qp.kkt.a,
            b: qp.kkt.b,
            c: v.c,
            q: qp.kkt.q,
            s: qp.kkt.s,
            r: qp.kkt.r,
            q_n: qp.kkt.q_n,
        };
        let du = &w.z[..nv];
        for i in 0..NX {
            v.dx[0][i] = x0[i] - v.x[0][i];
        }
        stage.forward(v.dx, Some(du));
        let mut ok = true;
        for k in 0..n {
            for i in 0..NX {
                v.x[k][i] += v.dx[k][i];
            }
            for j in 0..NU {
                v.u[k][j] += du[k * NU + j];
                ok &= v.u[k][j].is_finite();
            }
        }
        for i in 0..NX {
            v.x[0][i] = x0[i];
            v.x[n][i] += v.dx[n][i];
            ok &= v.x[n][i].is_finite();
        }
        if !ok || !report.kkt.is_finite() {
            return Err(Error::NonFiniteResult);
        }
        let mut step = T::ZERO;
        for d in du {
            step = step.max(d.abs());
        }
        self.last_step = step;
        self.u0 = v.u[0];
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Erk, LsqCost, Model, Ocp, Scalar};

    extern crate std;

    struct Di;
    impl Model<f64, 2, 1> for Di {
        type Param = ();
        fn dynamics<S: Scalar<f64>>(&self, x: &[S; 2], u: &[S; 1], _: &(), dx: &mut [S; 2]) {
            dx[0] = x[1];
            dx[1] = u[0];
        }
        fn safe_input(&self, _: &()) -> [f64; 1] {
            [0.0]
        }
    }

    /// `v <= v_max` with penalty `(l1, l2)`.
    struct SpeedLimit(f64, f64);
    impl PathConstraints<f64, 2, 1> for SpeedLimit {
        const MAX_ROWS: usize = 1;
        fn rows(&self) -> usize {
            1
        }
        fn eval<S: Scalar<f64>>(&self, _: usize, _: usize, _: f64, x: &[S; 2], _: &[S; 1]) -> S {
            x[1] - S::cst(0.5)
        }
        fn penalty(&self, _: usize) -> (f64, f64) {
            (self.0, self.1)
        }
    }

    fn ocp(u_max: f64) -> Ocp<f64, 2, 1> {
        Ocp {
            n: 10,
            tf: 1.0,
            cost: LsqCost::diagonal([10.0, 0.1], [0.01], [10.0, 0.1]),
            u_min: [-u_max],
            u_max: [u_max],
        }
    }

    /// One RTI step towards `p = 2` from rest.
    fn step<C: PathConstraints<f64, 2, 1>>(
        s: &mut RtiSolver<f64, Di, Erk<f64, 4>, std::vec::Vec<f64>, 2, 1, C>,
    ) -> crate::SolveInfo<f64> {
        for k in 0..10 {
            s.set_reference(k, &[2.0, 0.0], &[0.0]).unwrap();
        }
        s.set_terminal_reference(&[2.0, 0.0]);
        s.initialize(&[0.0, 0.0], &[0.0]);
        s.prepare().unwrap();
        s.feedback(&[0.0, 0.0]).unwrap()
    }

    #[test]
    fn inside_the_bounds_the_unconstrained_step_is_the_solution() {
        let mut s = RtiSolver::builder(Di, ocp(1e3)).build_owned().unwrap();
        let info = step(&mut s);
        assert_eq!((info.status, info.qp_iterations), (Status::Converged, 0));
        assert!(!info.constraints_active);
    }

    #[test]
    fn the_interior_point_budget_bounds_the_work_and_the_command_stays_in_the_bounds() {
        let capped = |max_iter: usize| {
            let d = crate::SolverSettings::default();
            let settings = crate::SolverSettings {
                active_set_bounds: false,
                qp: IpmSettings { max_iter, ..d.qp },
                ..d
            };
            let mut s = RtiSolver::builder(Di, ocp(1.0))
                .settings(settings)
                .build_owned()
                .unwrap();
            let info = step(&mut s);
            (info, s.command()[0])
        };
        let (full, u_full) = capped(50);
        assert_eq!(full.status, Status::Converged);
        assert!(full.qp_iterations > 2, "{full:?}");
        // The bound is active: the exact command is at it.
        assert!((u_full - 1.0).abs() < 1e-6, "{u_full}");
        let (one, u_one) = capped(1);
        assert_eq!((one.status, one.qp_iterations), (Status::QpNotConverged, 1));
        // One Newton step from inside the box stays inside it, towards the bound.
        assert!(u_one > 0.5 && u_one <= 1.0, "{u_one}");
    }

    #[test]
    fn active_bounds_go_to_the_active_set_and_rows_without_l2_to_the_interior_point() {
        let mut s = RtiSolver::builder(Di, ocp(1.0)).build_owned().unwrap();
        let info = step(&mut s);
        assert_eq!(info.status, Status::Converged);
        assert!(info.qp_iterations > 0, "the bound is active");
        let fb = s.active_set_fallbacks();
        if cfg!(feature = "active-set") {
            assert_eq!(fb, Fallbacks::default(), "solved by the active set");
            assert_eq!(info.active_set_fallback, None);
        }
        // An exact penalty without a quadratic term: the active set refuses, the interior point
        // solves, and the statistics say why.
        let mut s = RtiSolver::builder(Di, ocp(1.0))
            .constraints(SpeedLimit(100.0, 0.0))
            .build_owned()
            .unwrap();
        let info = step(&mut s);
        assert!(
            info.constraints_active,
            "the unconstrained step is too fast"
        );
        assert_eq!(info.status, Status::Converged);
        let fb = s.active_set_fallbacks();
        assert_eq!(fb.count, 1);
        assert_eq!(fb.last, Some(ActiveSetError::NotStrictlyConvex));
        // The step's own report carries the reason too.
        assert_eq!(
            info.active_set_fallback,
            Some(ActiveSetError::NotStrictlyConvex)
        );
        // The next step without a fallback reports none, while the count stays.
        let mut s2 = RtiSolver::builder(Di, ocp(1e3)).build_owned().unwrap();
        assert_eq!(step(&mut s2).active_set_fallback, None);
        // A full SQP solve reports the reason of its QPs as well.
        s.initialize(&[0.0, 0.0], &[0.0]);
        let info = s.solve(&[0.0, 0.0]).unwrap();
        assert_eq!(
            info.active_set_fallback,
            Some(ActiveSetError::NotStrictlyConvex)
        );
        assert!(s.active_set_fallbacks().count > 1);
        // The limit holds along the predicted trajectory (to the QP tolerance).
        for k in 0..=10 {
            assert!(s.state(k).unwrap()[1] < 0.5 + 1e-6, "stage {k}");
        }
    }
}
