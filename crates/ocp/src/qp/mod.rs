//! The QP of one SQP iteration and its three solvers.
//!
//! The QP is in the input steps `du` (the state steps eliminated through the linearised
//! dynamics), with box bounds and, with path constraints, soft general rows:
//! ```text
//!   min 0.5 du' H du + g' du + sum_j (l1_j s_j + 0.5 l2_j s_j^2)
//!   s.t. lb <= du <= ub,  c_j + (G du)_j <= s_j,  s_j >= 0.
//! ```
//! Every solver sees it through [`KktSystem`]: products with `H` and `G`, and factorisations of
//! `H + diag(d) + G' diag(w) G`. Two systems implement it:
//!
//! - [`dense`]: full condensing (the packed `H`, its Cholesky factor and the condensed rows `G`);
//! - [`riccati`]: a Riccati recursion on the multiple-shooting structure, linear in the horizon.
//!
//! The solvers:
//!
//! - [`active_set`]: a dual active-set method on the factor of `H`, one solve per constraint
//!   added;
//! - [`ipm`]: a primal-dual interior-point method (Mehrotra), the fallback;
//! - [`strategy`]: the ladder deciding which runs, with [`QpReport`] and [`Fallbacks`].

pub mod active_set;
pub mod dense;
pub mod ipm;
pub mod riccati;
pub mod strategy;

pub use active_set::ActiveSetError;
pub use dense::DenseKkt;
pub use ipm::{
    BoxQp, IpmSettings, IpmVectors, IpmWork, QpError, QpInfo, QpStatus, SoftRows, ipm_vectors_len,
    ipm_work_len, soft_rows_len, solve_box_ipm, solve_box_qp, solve_ipm,
};
pub use strategy::{Fallbacks, QpReport};

use crate::real::Real;

/// The operations the interior-point method needs on the QP's Hessian `H` and gradient `g`.
pub trait KktSystem<T: Real> {
    /// Number of variables.
    fn dim(&self) -> usize;
    /// `out = H z + g`.
    fn grad(&mut self, z: &[T], out: &mut [T]);
    /// Factorises `H + diag(d)` (`d` empty: `H` itself); `false` if it is not positive definite.
    fn factor(&mut self, d: &[T]) -> bool;
    /// Overwrites `x` with `(H + diag(d))^{-1} x` for the `d` of the last successful `factor`
    /// (with rows: `(H + diag(d) + G' diag(w) G)^{-1} x` after [`KktSystem::factor_rows`]).
    fn solve(&mut self, x: &mut [T]);
    /// Number of general rows `G` the system holds (0 for none).
    fn rows(&self) -> usize;
    /// Factorises `H + diag(d) + G' diag(w) G` (without rows: `H + diag(d)`).
    fn factor_rows(&mut self, d: &[T], w: &[T]) -> bool;
    /// `out = G z` (`out` has [`KktSystem::rows`] entries).
    fn rows_mul(&mut self, z: &[T], out: &mut [T]);
    /// `out += G' v`.
    fn rows_tmul_add(&mut self, v: &[T], out: &mut [T]);
    /// `out = G z` for the `z` the last [`KktSystem::solve`] returned (nothing else may have
    /// run on the system since); a Riccati system reuses that solve's state steps.
    fn rows_of_last_solve(&mut self, z: &[T], out: &mut [T]) {
        self.rows_mul(z, out);
    }
}
