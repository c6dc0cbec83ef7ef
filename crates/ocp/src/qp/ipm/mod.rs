//! A primal-dual interior-point method for box-constrained convex QPs.
//!
//! Solves
//! ```text
//!   minimise  0.5 z' H z + g' z   subject to  lb <= z <= ub
//! ```
//! with `H` symmetric positive definite (packed lower triangle, see [`crate::linalg`]) and bounds
//! that may be infinite. The method is Mehrotra's predictor-corrector on the KKT conditions
//! ```text
//!   H z + g - lam + nu = 0,   lam_i (z_i - lb_i) = 0,   nu_i (ub_i - z_i) = 0,   lam, nu >= 0,
//! ```
//! with explicit slacks `s = z - lb`, `t = ub - z`. Each iteration factorises
//! `H + diag(lam / s + nu / t)` once and solves with it twice (predictor and corrector).
//!
//! The method only needs three operations on `H`, behind [`KktSystem`]: the gradient `H z + g`,
//! a factorisation of `H + diag(d)` and a solve with it. [`DenseKkt`] does them with a dense
//! packed Cholesky factor (the condensed QP); [`crate::qp::riccati::RiccatiKkt`] does them by a
//! Riccati recursion on the uncondensed multiple-shooting structure, in time linear in the horizon.

mod step;
mod vectors;

pub use vectors::{IpmVectors, IpmWork, SoftRows, ipm_vectors_len, ipm_work_len, soft_rows_len};

use super::KktSystem;
use super::dense::DenseKkt;
use crate::linalg::packed_len;
use crate::real::Real;
use step::Ipm;

/// Interior-point options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IpmSettings<T> {
    /// Stop when the scaled KKT residual (see [`solve_box_qp`]) is below this.
    pub tol: T,
    /// Iteration limit. In the RTI solver's QP ladder ([`crate::qp::strategy`]) it is one
    /// budget for all interior-point solves of an SQP iteration together, so that it bounds the
    /// work of an RTI step; the iterate is strictly inside the bounds after every iteration, so
    /// a solve stopped by it still gives a valid command.
    pub max_iter: usize,
    /// Fraction of the distance to the boundary a step may cover (0 < tau < 1).
    pub tau: T,
}

impl<T: Real> Default for IpmSettings<T> {
    fn default() -> Self {
        // 1e-8 in f64 (the reference problem's QP tolerance); in f32 about 100 ulps of 1.
        let tol = if T::EPSILON < T::of(1e-10) {
            T::of(1e-8)
        } else {
            T::of(1e-5)
        };
        Self {
            tol,
            max_iter: 50,
            tau: T::of(0.995),
        }
    }
}

impl<T: Real> IpmSettings<T> {
    /// Checks the options: a positive finite tolerance, at least one iteration, `0 < tau < 1`.
    pub fn validate(&self) -> Result<(), QpError> {
        if !(self.tol > T::ZERO && self.tol.is_finite()) || self.max_iter == 0 {
            return Err(QpError::InvalidSettings);
        }
        if !(self.tau > T::ZERO && self.tau < T::ONE) {
            return Err(QpError::InvalidSettings);
        }
        Ok(())
    }
}

/// How a QP solve ended (a solve that ends at all returns Ok with one of these).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum QpStatus {
    /// The KKT residual is below the tolerance.
    Solved,
    /// The iteration limit was reached; the iterate is strictly feasible but not optimal.
    MaxIterations,
}

/// Why a QP solve failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum QpError {
    /// The data contain NaN or infinity (bounds may be infinite, not NaN).
    NonFiniteData,
    /// Some `lb_i >= ub_i`: the box has no interior.
    EmptyBox,
    /// The Newton matrix was not positive definite.
    Factorisation,
    /// A buffer is shorter than the problem needs.
    Dimension,
    /// Settings out of range.
    InvalidSettings,
}

/// What a solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpInfo<T> {
    /// How it ended.
    pub status: QpStatus,
    /// Interior-point iterations (each one factorisation).
    pub iterations: usize,
    /// Final KKT residual: the largest of `|H z + g - lam + nu|_inf / (1 + |g|_inf)`, the
    /// complementarity products and the slack residuals.
    pub kkt: T,
    /// The largest soft slack of the general rows (0 without rows).
    pub slack_max: T,
}

/// A box QP; slices of length at least `n` (`h`: `packed_len(n)`).
#[derive(Clone, Copy, Debug)]
pub struct BoxQp<'a, T> {
    /// Number of variables.
    pub n: usize,
    /// Packed lower triangle of `H`.
    pub h: &'a [T],
    /// Linear term.
    pub g: &'a [T],
    /// Lower bounds (`-inf` for none).
    pub lb: &'a [T],
    /// Upper bounds (`+inf` for none).
    pub ub: &'a [T],
}

/// Solves a dense box QP. With `warm`, `work.z` is the starting point (moved strictly inside the
/// box where it has two finite sides); otherwise the start is the centre of the box (or 0).
///
/// Stopping test: `|H z + g - lam + nu|_inf <= tol (1 + |g|_inf)`, every complementarity product
/// `<= tol` and the slacks consistent with `z` to `tol`; the reported `kkt` is the largest of those
/// three (the first one divided by `1 + |g|_inf`). On exit `z` is clipped into the box (a change of
/// the order of the rounding error).
pub fn solve_box_qp<T: Real>(
    qp: &BoxQp<'_, T>,
    w: &mut IpmWork<'_, T>,
    settings: &IpmSettings<T>,
    warm: bool,
) -> Result<QpInfo<T>, QpError> {
    let n = qp.n;
    if qp.h.len() < packed_len(n) || qp.g.len() < n || qp.lb.len() < n || qp.ub.len() < n {
        return Err(QpError::Dimension);
    }
    if w.z.len() < n || w.l.len() < packed_len(n) || w.t.len() < n || w.diag.len() < n {
        return Err(QpError::Dimension);
    }
    if qp.h[..packed_len(n)].iter().any(|v| !v.is_finite()) {
        return Err(QpError::NonFiniteData);
    }
    let mut g_max = T::ZERO;
    for gi in &qp.g[..n] {
        if !gi.is_finite() {
            return Err(QpError::NonFiniteData);
        }
        g_max = g_max.max(gi.abs());
    }
    let mut sys = DenseKkt::new(n, qp.h, qp.g, &mut *w.l);
    solve_box_ipm(
        &mut sys,
        qp.lb,
        qp.ub,
        T::ONE + g_max,
        &mut w.vectors,
        settings,
        warm,
    )
}

/// The interior-point method on any [`KktSystem`] (see [`solve_box_qp`] for the stopping test);
/// `g_scale` is `1 + |g|_inf` of the QP's linear term.
pub fn solve_box_ipm<T: Real, K: KktSystem<T>>(
    sys: &mut K,
    lb: &[T],
    ub: &[T],
    g_scale: T,
    w: &mut IpmVectors<'_, T>,
    settings: &IpmSettings<T>,
    warm: bool,
) -> Result<QpInfo<T>, QpError> {
    solve_ipm(sys, lb, ub, None, g_scale, w, settings, warm)
}

/// The interior-point method on any [`KktSystem`] with box bounds and, optionally, soft general
/// rows (see [`SoftRows`]). Without rows it is exactly [`solve_box_ipm`]. With rows the Newton
/// matrix is `H + diag(d) + G' diag(omega) G`, factorised by [`KktSystem::factor_rows`], and the
/// reported `kkt` also covers the rows' residuals and complementarity.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn solve_ipm<T: Real, K: KktSystem<T>>(
    sys: &mut K,
    lb: &[T],
    ub: &[T],
    rows: Option<&mut SoftRows<'_, T>>,
    g_scale: T,
    w: &mut IpmVectors<'_, T>,
    settings: &IpmSettings<T>,
    warm: bool,
) -> Result<QpInfo<T>, QpError> {
    // Two instances, so that a caller that never passes rows links none of their code.
    match rows {
        None => solve_ipm_impl::<T, K, false>(sys, lb, ub, None, g_scale, w, settings, warm),
        Some(r) => solve_ipm_impl::<T, K, true>(sys, lb, ub, Some(r), g_scale, w, settings, warm),
    }
}

/// [`solve_ipm`]; `ROWS = false` is called with `rows = None` and has the row code compiled out.
/// The phases of one iteration are the methods of [`Ipm`].
#[allow(clippy::too_many_arguments)]
fn solve_ipm_impl<T: Real, K: KktSystem<T>, const ROWS: bool>(
    sys: &mut K,
    lb: &[T],
    ub: &[T],
    rows: Option<&mut SoftRows<'_, T>>,
    g_scale: T,
    w: &mut IpmVectors<'_, T>,
    settings: &IpmSettings<T>,
    warm: bool,
) -> Result<QpInfo<T>, QpError> {
    let rows = if ROWS { rows } else { None };
    let n = sys.dim();
    if lb.len() < n || ub.len() < n || w.z.len() < n || w.diag.len() < n || w.t.len() < n {
        return Err(QpError::Dimension);
    }
    settings.validate()?;
    let mut ipm = Ipm {
        sys,
        lb: &lb[..n],
        ub: &ub[..n],
        rows,
        w,
        n,
    };
    let (n_bounds, s_scale) = ipm.check(g_scale)?;
    ipm.start(warm);
    let mut iterations = 0;
    let mut plain = false;
    let mut kkt_hist = [T::INFINITY; 4];
    loop {
        let (kkt, comp_sum) = ipm.residuals(g_scale, s_scale);
        if !kkt.is_finite() {
            return Err(QpError::NonFiniteData);
        }
        if kkt <= settings.tol || iterations >= settings.max_iter {
            return Ok(ipm.finish(kkt, iterations, settings.tol));
        }
        // Stagnation guard: Mehrotra's second-order corrector can cycle on degenerate problems
        // (many nearly dependent active rows); after the KKT residual has failed to halve over
        // four iterations, the rest of the solve uses the plain centred direction.
        if iterations >= 4 && !(kkt < T::of(0.5) * kkt_hist[iterations % 4]) {
            plain = true;
        }
        kkt_hist[iterations % 4] = kkt;
        iterations += 1;
        let mu = if n_bounds > 0 {
            comp_sum / T::from_usize(n_bounds)
        } else {
            T::ZERO
        };
        if !ipm.factor_newton() {
            return Err(QpError::Factorisation);
        }
        let (alpha_aff, mu_aff) = ipm.predictor();
        let sigma = if n_bounds > 0 && mu > T::ZERO {
            (mu_aff / T::from_usize(n_bounds) / mu).cube().min(T::ONE)
        } else {
            T::ZERO
        };
        let smu = sigma * mu;
        let (alpha, so) = ipm.corrector(smu, alpha_aff, if plain { T::ZERO } else { T::ONE });
        ipm.update((settings.tau * alpha).min(T::ONE), smu, so);
    }
}
