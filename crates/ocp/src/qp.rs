//! A dense primal-dual interior-point method for box-constrained convex QPs.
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
//! keeping `z` strictly inside the box, so primal feasibility holds at every iterate. Each
//! iteration factorises `H + diag(lam / s + nu / t)` once (Cholesky) and solves with it twice.

use crate::linalg::{cholesky_packed, cholesky_solve_packed, packed_len, symv_packed};
use crate::real::Real;

/// Interior-point options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IpmSettings<T> {
    /// Stop when the stationarity residual and every complementarity product are below this.
    pub tol: T,
    /// Iteration limit.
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
    /// Final KKT residual: max of `|H z + g - lam + nu|_inf` and the complementarity products.
    pub kkt: T,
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

/// Work space of the interior-point method; every slice at least `n` long, `l` at least
/// `packed_len(n)`. `z` holds the starting point on entry (when warm starting) and the solution on
/// exit; `lam` and `nu` the multipliers of the lower and upper bounds.
#[derive(Debug)]
pub struct IpmWork<'a, T> {
    /// Primal iterate / solution.
    pub z: &'a mut [T],
    /// Multipliers of `z >= lb`.
    pub lam: &'a mut [T],
    /// Multipliers of `z <= ub`.
    pub nu: &'a mut [T],
    /// Newton direction (primal).
    pub dz: &'a mut [T],
    /// Affine-scaling direction (primal).
    pub dz_aff: &'a mut [T],
    /// Stationarity residual.
    pub rd: &'a mut [T],
    /// Diagonal of the barrier term, then scratch.
    pub diag: &'a mut [T],
    /// Cholesky factor of the Newton matrix.
    pub l: &'a mut [T],
}

/// The number of `T`s [`IpmWork`] needs for `n` variables.
pub const fn ipm_work_len(n: usize) -> usize {
    7 * n + packed_len(n)
}

impl<'a, T> IpmWork<'a, T> {
    /// Carves the work space out of one buffer of at least [`ipm_work_len`]`(n)` numbers.
    pub fn from_slice(n: usize, buf: &'a mut [T]) -> Result<Self, QpError> {
        if buf.len() < ipm_work_len(n) {
            return Err(QpError::Dimension);
        }
        let (z, r) = buf.split_at_mut(n);
        let (lam, r) = r.split_at_mut(n);
        let (nu, r) = r.split_at_mut(n);
        let (dz, r) = r.split_at_mut(n);
        let (dz_aff, r) = r.split_at_mut(n);
        let (rd, r) = r.split_at_mut(n);
        let (diag, r) = r.split_at_mut(n);
        let (l, _) = r.split_at_mut(packed_len(n));
        Ok(Self {
            z,
            lam,
            nu,
            dz,
            dz_aff,
            rd,
            diag,
            l,
        })
    }
}

/// Largest `alpha` in `(0, 1]` with `v + alpha dv >= (1 - tau) v` for a positive `v`.
#[inline(always)]
fn max_step<T: Real>(alpha: T, v: T, dv: T) -> T {
    if dv < T::ZERO {
        let a = -v / dv;
        if a < alpha {
            return a;
        }
    }
    alpha
}

/// Solves a box QP. With `warm`, `work.z` is the starting point (moved strictly inside the box
/// if needed); otherwise the start is the centre of the box (or 0 for free variables).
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
    if w.z.len() < n || w.l.len() < packed_len(n) || w.lam.len() < n || w.diag.len() < n {
        return Err(QpError::Dimension);
    }
    settings.validate()?;
    let (lb, ub, g) = (&qp.lb[..n], &qp.ub[..n], &qp.g[..n]);
    let mut n_bounds = 0usize;
    for i in 0..n {
        if lb[i].is_nan() || ub[i].is_nan() || !g[i].is_finite() {
            return Err(QpError::NonFiniteData);
        }
        if !(lb[i] < ub[i]) {
            return Err(QpError::EmptyBox);
        }
        n_bounds += lb[i].is_finite() as usize + ub[i].is_finite() as usize;
    }
    if qp.h[..packed_len(n)].iter().any(|v| !v.is_finite()) {
        return Err(QpError::NonFiniteData);
    }

    // Starting point strictly inside the box.
    for i in 0..n {
        let (lo, hi) = (lb[i], ub[i]);
        let z0 = if warm { w.z[i] } else { T::ZERO };
        w.z[i] = match (lo.is_finite(), hi.is_finite()) {
            (true, true) => {
                let margin = T::of(0.05) * (hi - lo);
                if warm {
                    z0.max(lo + margin).min(hi - margin)
                } else {
                    T::of(0.5) * (lo + hi)
                }
            }
            (true, false) => z0.max(lo + T::of(0.05) * (T::ONE + lo.abs())),
            (false, true) => z0.min(hi - T::of(0.05) * (T::ONE + hi.abs())),
            (false, false) => z0,
        };
    }
    // Multipliers: balance the initial gradient, floored so every product starts positive.
    symv_packed(n, qp.h, w.z, w.rd);
    let mut rmax = T::ZERO;
    for i in 0..n {
        rmax = rmax.max((w.rd[i] + g[i]).abs());
    }
    let floor = T::of(1e-2) * (T::ONE + rmax);
    for i in 0..n {
        let r = w.rd[i] + g[i];
        w.lam[i] = if lb[i].is_finite() {
            r.max(T::ZERO) + floor
        } else {
            T::ZERO
        };
        w.nu[i] = if ub[i].is_finite() {
            (-r).max(T::ZERO) + floor
        } else {
            T::ZERO
        };
    }

    let mut iterations = 0;
    loop {
        // Residuals at the current iterate.
        symv_packed(n, qp.h, w.z, w.rd);
        let mut rd_max = T::ZERO;
        let mut comp_sum = T::ZERO;
        let mut comp_max = T::ZERO;
        for i in 0..n {
            w.rd[i] += g[i] - w.lam[i] + w.nu[i];
            rd_max = rd_max.max(w.rd[i].abs());
            if lb[i].is_finite() {
                let c = w.lam[i] * (w.z[i] - lb[i]);
                comp_sum += c;
                comp_max = comp_max.max(c);
            }
            if ub[i].is_finite() {
                let c = w.nu[i] * (ub[i] - w.z[i]);
                comp_sum += c;
                comp_max = comp_max.max(c);
            }
        }
        let kkt = rd_max.max(comp_max);
        if !kkt.is_finite() {
            return Err(QpError::NonFiniteData);
        }
        if kkt <= settings.tol {
            return Ok(QpInfo {
                status: QpStatus::Solved,
                iterations,
                kkt,
            });
        }
        if iterations >= settings.max_iter {
            return Ok(QpInfo {
                status: QpStatus::MaxIterations,
                iterations,
                kkt,
            });
        }
        iterations += 1;
        let mu = if n_bounds > 0 {
            comp_sum / T::of(n_bounds as f64)
        } else {
            T::ZERO
        };

        // Newton matrix H + diag(lam/s + nu/t).
        for i in 0..n {
            let mut d = T::ZERO;
            if lb[i].is_finite() {
                d += w.lam[i] / (w.z[i] - lb[i]);
            }
            if ub[i].is_finite() {
                d += w.nu[i] / (ub[i] - w.z[i]);
            }
            w.diag[i] = d;
        }
        if !cholesky_packed(n, qp.h, w.diag, w.l) {
            return Err(QpError::Factorisation);
        }

        // Predictor (affine scaling): complementarity targets -lam s and -nu t.
        for i in 0..n {
            // rhs = -rd + cl/s - cu/t with cl = -lam s, cu = -nu t: -rd - lam + nu.
            w.dz_aff[i] = -w.rd[i] - w.lam[i] + w.nu[i];
        }
        cholesky_solve_packed(n, w.l, w.dz_aff);
        let mut alpha = T::ONE;
        for i in 0..n {
            let dz = w.dz_aff[i];
            if lb[i].is_finite() {
                let s = w.z[i] - lb[i];
                let dlam = -w.lam[i] - w.lam[i] * dz / s;
                alpha = max_step(max_step(alpha, s, dz), w.lam[i], dlam);
            }
            if ub[i].is_finite() {
                let t = ub[i] - w.z[i];
                let dnu = -w.nu[i] + w.nu[i] * dz / t;
                alpha = max_step(max_step(alpha, t, -dz), w.nu[i], dnu);
            }
        }
        let mut mu_aff = T::ZERO;
        for i in 0..n {
            let dz = w.dz_aff[i];
            if lb[i].is_finite() {
                let s = w.z[i] - lb[i];
                let dlam = -w.lam[i] - w.lam[i] * dz / s;
                mu_aff += (w.lam[i] + alpha * dlam) * (s + alpha * dz);
            }
            if ub[i].is_finite() {
                let t = ub[i] - w.z[i];
                let dnu = -w.nu[i] + w.nu[i] * dz / t;
                mu_aff += (w.nu[i] + alpha * dnu) * (t - alpha * dz);
            }
        }
        let sigma = if n_bounds > 0 && mu > T::ZERO {
            (mu_aff / T::of(n_bounds as f64) / mu).cube().min(T::ONE)
        } else {
            T::ZERO
        };
        let smu = sigma * mu;

        // Corrector: targets sigma mu - lam s - ds_aff dlam_aff (and the same for the upper side).
        for i in 0..n {
            let dza = w.dz_aff[i];
            let mut rhs = -w.rd[i];
            if lb[i].is_finite() {
                let s = w.z[i] - lb[i];
                let dlam_a = -w.lam[i] - w.lam[i] * dza / s;
                let cl = smu - w.lam[i] * s - dza * dlam_a;
                rhs += cl / s;
            }
            if ub[i].is_finite() {
                let t = ub[i] - w.z[i];
                let dnu_a = -w.nu[i] + w.nu[i] * dza / t;
                let cu = smu - w.nu[i] * t + dza * dnu_a;
                rhs -= cu / t;
            }
            w.dz[i] = rhs;
        }
        cholesky_solve_packed(n, w.l, w.dz);

        // Multiplier directions and one common step length with fraction-to-boundary.
        let mut alpha = T::INFINITY;
        for i in 0..n {
            let (dza, dz) = (w.dz_aff[i], w.dz[i]);
            if lb[i].is_finite() {
                let s = w.z[i] - lb[i];
                let dlam_a = -w.lam[i] - w.lam[i] * dza / s;
                let cl = smu - w.lam[i] * s - dza * dlam_a;
                let dlam = (cl - w.lam[i] * dz) / s;
                w.diag[i] = dlam;
                alpha = max_step(max_step(alpha, s, dz), w.lam[i], dlam);
            } else {
                w.diag[i] = T::ZERO;
            }
            if ub[i].is_finite() {
                let t = ub[i] - w.z[i];
                let dnu_a = -w.nu[i] + w.nu[i] * dza / t;
                let cu = smu - w.nu[i] * t + dza * dnu_a;
                let dnu = (cu + w.nu[i] * dz) / t;
                // dz_aff is no longer needed: it now holds dnu.
                w.dz_aff[i] = dnu;
                alpha = max_step(max_step(alpha, t, -dz), w.nu[i], dnu);
            } else {
                w.dz_aff[i] = T::ZERO;
            }
        }
        let step = (settings.tau * alpha).min(T::ONE);
        for i in 0..n {
            w.z[i] += step * w.dz[i];
            w.lam[i] += step * w.diag[i];
            w.nu[i] += step * w.dz_aff[i];
        }
    }
}

trait IsNan {
    fn is_nan(self) -> bool;
}

impl<T: Real> IsNan for T {
    #[inline(always)]
    fn is_nan(self) -> bool {
        self != self
    }
}
