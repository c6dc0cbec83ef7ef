//! Linearisation at the iterate: integration with sensitivities (`A_k`, `B_k`), the gaps `c_k`,
//! and the path constraints' values and exact Jacobians (`h`, `C`, `D`) into the stage QP's
//! blocks.

use crate::constraints::{PathConstraints, linearize_row};
use crate::integrator::Integrator;
use crate::model::Model;
use crate::qp::KktSystem;
use crate::qp::dense::{DenseKkt, condense_hessian, condense_rows};
use crate::qp::riccati::{RiccatiKkt, RiccatiWork};
use crate::real::Real;
use crate::rti::{QpMethod, RtiSolver};
use crate::settings::ROW_FAR;
use crate::status::Error;
use crate::workspace::RowViews;
use crate::workspace::{row_views, views};

/// Integrates every shooting interval from `(x_k, u_k)` with sensitivities into `a`, `b`, and the
/// gaps `c_k = F(x_k, u_k) - x_{k+1}`; [`Error::NonFiniteResult`] for a non-finite one.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn integrate<T, M, I, const NX: usize, const NU: usize>(
    integrator: &I,
    model: &M,
    param: &M::Param,
    dt: T,
    x: &[[T; NX]],
    u: &[[T; NU]],
    a: &mut [[[T; NX]; NX]],
    b: &mut [[[T; NU]; NX]],
    c: &mut [[T; NX]],
) -> Result<(), Error>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
{
    for k in 0..u.len() {
        let xn = integrator.simulate_sens(model, param, &x[k], &u[k], dt, &mut a[k], &mut b[k]);
        let mut ok = true;
        for i in 0..NX {
            c[k][i] = xn[i] - x[k + 1][i];
            ok &= c[k][i].is_finite();
            ok &= a[k][i].iter().chain(b[k][i].iter()).all(|x| x.is_finite());
        }
        if !ok {
            return Err(Error::NonFiniteResult);
        }
    }
    Ok(())
}

/// Values and exact Jacobians of the path constraints at the iterate (`nc` rows per stage,
/// stages `0..=N`) into `r`; rows that do not apply or are farther inside than [`ROW_FAR`] are
/// marked off. [`Error::NonFiniteConstraint`] for a non-finite row.
pub(crate) fn linearize_rows<T, C, const NX: usize, const NU: usize>(
    constraints: &C,
    nc: usize,
    dt: T,
    x: &[[T; NX]],
    u: &[[T; NU]],
    r: &mut RowViews<'_, T, NX, NU>,
) -> Result<(), Error>
where
    T: Real,
    C: PathConstraints<T, NX, NU>,
{
    let n = u.len();
    for k in 0..=n {
        let t = dt * T::from_usize(k);
        let uk = if k < n { &u[k] } else { &u[n - 1] };
        for i in 0..nc {
            let j = k * nc + i;
            // Rows that do not apply, and rows so far inside (below -ROW_FAR) that one SQP
            // step cannot reach them, are not linearised (a plain evaluation first).
            let far = || {
                let h = constraints.eval::<T>(i, k, t, &x[k], uk);
                h.is_finite() && h < -T::of(ROW_FAR)
            };
            if !constraints.active(i, k) || far() {
                // Every consumer of C, D skips rows that are off.
                r.on[j] = T::ZERO;
                r.h[j] = T::ZERO;
                continue;
            }
            let (h, cx, mut cu) = linearize_row(constraints, i, k, t, &x[k], uk);
            if k == n {
                cu = [T::ZERO; NU];
            }
            if !(h.is_finite() && cx.iter().chain(cu.iter()).all(|x| x.is_finite())) {
                return Err(Error::NonFiniteConstraint);
            }
            let (l1, l2) = constraints.penalty(i);
            r.on[j] = T::ONE;
            r.h[j] = h;
            r.rx[j] = cx;
            r.ru[j] = cu;
            r.l1[j] = l1;
            r.l2[j] = l2;
        }
    }
    Ok(())
}

impl<T, M, I, B, C, const NX: usize, const NU: usize> RtiSolver<T, M, I, B, NX, NU, C>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
    B: AsMut<[T]> + AsRef<[T]>,
    C: PathConstraints<T, NX, NU>,
{
    /// Linearisation ([`crate::linearize`]), the condensed rows on the dense path, and the
    /// factor of `H` (condensed and factorised, or the Riccati recursion).
    pub(crate) fn linearize(&mut self) -> Result<(), Error> {
        let n = self.ocp.n;
        let nc = self.nc();
        let v = views::<T, NX, NU>(&self.layout, n, self.buf.as_mut()).fit(self.ocp.n);
        let dense = self.method != QpMethod::Riccati && cfg!(feature = "condensed");
        integrate(
            &self.integrator,
            &self.model,
            &self.param,
            self.dt,
            v.x,
            v.u,
            v.a,
            v.b,
            v.c,
        )?;
        if nc > 0 {
            let mut r = row_views::<T, NX, NU>(v.rows);
            linearize_rows(&self.constraints, nc, self.dt, v.x, v.u, &mut r)?;
            if dense {
                condense_rows(nc, v.a, v.b, r.rx, r.ru, r.on, r.gamma, r.g_dense);
            }
        }
        // Without the `condensed` feature the dense branch is dead code and not linked.
        let ok = if !dense {
            // Every per-stage block sliced to the horizon: the compiler sees equal lengths
            // and drops the bounds checks of the recursion.
            let work = RiccatiWork {
                y: &mut v.ric.y[..n],
                l: &mut v.ric.l[..n],
                v: &mut v.ric.v[..n],
                dx: &mut v.ric.dx[..n + 1],
            };
            let (q, s, r, q_n) = (&self.q_dt, &self.s_dt, &self.r_dt, &self.ocp.cost.q_n);
            let mut sys = RiccatiKkt::new(&v.a[..n], &v.b[..n], q, s, r, q_n, work);
            sys.factor(&[])
        } else {
            let (h, l) = (v.hess, v.factor);
            let (q, s, r, q_n) = (&self.q_dt, &self.s_dt, &self.r_dt, &self.ocp.cost.q_n);
            condense_hessian::<T, NX, NU>(n, v.a, v.b, q, s, r, q_n, h);
            DenseKkt::new(n * NU, h, &[], l).factor(&[])
        };
        if !ok {
            return Err(Error::Factorisation);
        }
        self.prepared = true;
        Ok(())
    }

    /// The largest value of the path constraints `h_i(x_k, u_k)` (stages `0..=N`, active rows)
    /// at the current iterate, as of the last linearisation: `<= 0` when all are met
    /// (`-inf` without constraints).
    pub fn constraint_max(&mut self) -> T {
        let n = self.ocp.n;
        let nc = self.nc();
        let v = views::<T, NX, NU>(&self.layout, self.ocp.n, self.buf.as_mut());
        let r = row_views::<T, NX, NU>(v.rows);
        let mut h = -T::INFINITY;
        for j in 0..(n + 1) * nc {
            if r.on[j] != T::ZERO {
                h = h.max(r.h[j]);
            }
        }
        h
    }
}
