//! The interior point's variables: the iterate of the bounds ([`IpmVectors`], [`IpmWork`]) and
//! of the soft rows ([`SoftRows`]), carved out of caller-owned buffers.

use super::QpError;
use crate::linalg::{packed_len, split_equal};
use crate::real::Real;

/// The interior-point vectors, every slice at least `n` long (see [`IpmWork`], which adds a
/// dense factor).
#[derive(Debug)]
pub struct IpmVectors<'a, T> {
    /// Primal iterate / solution.
    pub z: &'a mut [T],
    /// Multipliers of `z >= lb`.
    pub lam: &'a mut [T],
    /// Multipliers of `z <= ub`.
    pub nu: &'a mut [T],
    /// Slacks of the lower bounds, `z - lb`.
    pub s: &'a mut [T],
    /// Slacks of the upper bounds, `ub - z`.
    pub t: &'a mut [T],
    /// Newton direction (primal).
    pub dz: &'a mut [T],
    /// Affine-scaling direction (primal).
    pub dz_aff: &'a mut [T],
    /// Stationarity residual.
    pub rd: &'a mut [T],
    /// Diagonal of the barrier term.
    pub diag: &'a mut [T],
}

/// The number of `T`s [`IpmVectors`] needs for `n` variables.
pub const fn ipm_vectors_len(n: usize) -> usize {
    9 * n
}

impl<'a, T> IpmVectors<'a, T> {
    /// Carves the vectors out of one buffer of at least [`ipm_vectors_len`]`(n)` numbers.
    pub fn from_slice(n: usize, buf: &'a mut [T]) -> Result<Self, QpError> {
        if buf.len() < ipm_vectors_len(n) {
            return Err(QpError::Dimension);
        }
        let [z, lam, nu, s, t, dz, dz_aff, rd, diag] = split_equal(buf, n);
        Ok(Self {
            z,
            lam,
            nu,
            s,
            t,
            dz,
            dz_aff,
            rd,
            diag,
        })
    }
}

/// Work space of the dense interior-point method ([`crate::qp::solve_box_qp`]): the
/// [`IpmVectors`] (reached directly through `Deref`: `w.z`, `w.lam`, ...) and the dense factor.
/// `z` holds the starting point on entry (when warm starting) and the solution on exit; `lam`
/// and `nu` the multipliers of the lower and upper bounds.
#[derive(Debug)]
pub struct IpmWork<'a, T> {
    /// The iterate, directions and residual vectors.
    pub vectors: IpmVectors<'a, T>,
    /// Cholesky factor of the Newton matrix (see [`crate::linalg::cholesky_packed`]), at least
    /// `packed_len(n)` long.
    pub l: &'a mut [T],
}

/// The number of `T`s [`IpmWork`] needs for `n` variables.
pub const fn ipm_work_len(n: usize) -> usize {
    ipm_vectors_len(n) + packed_len(n)
}

impl<'a, T> IpmWork<'a, T> {
    /// Carves the work space out of one buffer of at least [`ipm_work_len`]`(n)` numbers.
    pub fn from_slice(n: usize, buf: &'a mut [T]) -> Result<Self, QpError> {
        if buf.len() < ipm_work_len(n) {
            return Err(QpError::Dimension);
        }
        let (vectors, rest) = buf.split_at_mut(ipm_vectors_len(n));
        let vectors = IpmVectors::from_slice(n, vectors)?;
        let (l, _) = rest.split_at_mut(packed_len(n));
        Ok(Self { vectors, l })
    }
}

impl<'a, T> core::ops::Deref for IpmWork<'a, T> {
    type Target = IpmVectors<'a, T>;
    fn deref(&self) -> &Self::Target {
        &self.vectors
    }
}

impl<T> core::ops::DerefMut for IpmWork<'_, T> {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.vectors
    }
}

/// Soft general inequality rows of a QP, `c_j + (G z)_j <= s_j`, `s_j >= 0`, with the slack cost
/// `l1_j s_j + 0.5 l2_j s_j^2`; `G` is applied through [`KktSystem::rows_mul`] and
/// [`KktSystem::rows_tmul_add`]. Rows with `on_j == 0` are ignored. Every slice is at least
/// `m` long.
#[derive(Debug)]
pub struct SoftRows<'a, T> {
    /// Number of rows.
    pub m: usize,
    /// Constant part `c` of each row.
    pub c: &'a [T],
    /// Linear slack weights.
    pub l1: &'a [T],
    /// Quadratic slack weights.
    pub l2: &'a [T],
    /// 1 for a row that applies, 0 for one that does not.
    pub on: &'a [T],
    /// Multipliers of the rows.
    pub mu: &'a mut [T],
    /// Row slacks `s_j - c_j - (G z)_j >= 0`.
    pub t: &'a mut [T],
    /// Soft slacks `s_j >= 0` (the violation the solution allows).
    pub sig: &'a mut [T],
    /// Multipliers of `s_j >= 0`.
    pub pi: &'a mut [T],
    /// Newton weights of the rows (`G' diag(omega) G` is added to the Newton matrix).
    pub omega: &'a mut [T],
    /// `G z` of the current iterate.
    pub gz: &'a mut [T],
    /// `G dz_aff` of the affine direction.
    pub gz_aff: &'a mut [T],
    /// Scratch: `G dz` and right-hand-side weights.
    pub tmp: &'a mut [T],
}

/// The number of `T`s the iterate vectors of [`SoftRows`] take for `m` rows.
pub const fn soft_rows_len(m: usize) -> usize {
    8 * m
}

impl<'a, T> SoftRows<'a, T> {
    /// The rows `c`, `l1`, `l2`, `on` with their iterate vectors carved out of `buf` (at least
    /// [`soft_rows_len`]`(m)` numbers).
    pub fn from_slice(
        m: usize,
        c: &'a [T],
        l1: &'a [T],
        l2: &'a [T],
        on: &'a [T],
        buf: &'a mut [T],
    ) -> Result<Self, QpError> {
        if buf.len() < soft_rows_len(m)
            || c.len() < m
            || l1.len() < m
            || l2.len() < m
            || on.len() < m
        {
            return Err(QpError::Dimension);
        }
        let [mu, t, sig, pi, omega, gz, gz_aff, tmp] = split_equal(buf, m);
        Ok(Self {
            m,
            c,
            l1,
            l2,
            on,
            mu,
            t,
            sig,
            pi,
            omega,
            gz,
            gz_aff,
            tmp,
        })
    }

    /// The largest soft slack of the rows that apply (0 without rows).
    pub fn slack_max(&self) -> T
    where
        T: Real,
    {
        let mut s = T::ZERO;
        for j in 0..self.m {
            if self.on[j] != T::ZERO {
                s = s.max(self.sig[j]);
            }
        }
        s
    }
}
