//! General nonlinear path constraints `h(x, u) <= 0`, softened by slacks.
//!
//! A [`PathConstraints`] implementation gives a fixed number of rows per stage; each row `i` at
//! stage `k` (`k = N` the terminal stage) is a function `h_i(x_k, u_k)` written once for any
//! [`Scalar`], so the solver evaluates it with dual numbers and gets the exact Jacobians
//! `C = dh/dx`, `D = dh/du` at every linearisation. The QP of each SQP iteration then holds the
//! linearised rows softened by a slack `s_i >= 0`:
//! ```text
//!   h_i + C_i dx_k + D_i du_k <= s_i,   s_i >= 0,   cost  l1_i s_i + 0.5 l2_i s_i^2,
//! ```
//! so it is always feasible. With `l1` larger than the row's multiplier (an exact penalty) the
//! slack is zero whenever the constraint can be met; otherwise the slack says by how much it is
//! violated (`SolveInfo::slack_max`, status [`crate::Status::Softened`]).
//!
//! At the terminal stage the input is the last stage's and its derivatives are discarded: a
//! terminal row should depend on the state only.

use crate::dual::Dual;
use crate::real::{Real, Scalar};

/// Path constraints of an OCP: `rows()` rows per stage, each `h_i(x, u) <= 0`.
pub trait PathConstraints<T: Real, const NX: usize, const NU: usize> {
    /// An upper bound on [`Self::rows`] known at compile time. `0` (as for [`NoConstraints`])
    /// lets the compiler remove every row computation from the solver, which matters for flash
    /// and stack on a microcontroller. Default: no bound.
    const MAX_ROWS: usize = usize::MAX;
    /// Rows per stage (fixed for a solver's lifetime: its buffer is sized for it).
    fn rows(&self) -> usize;
    /// Whether row `i` applies at stage `k` (`k = N`: the terminal stage). Default: every row
    /// at every stage. An inactive row costs nothing in the QP.
    fn active(&self, i: usize, k: usize) -> bool {
        let _ = (i, k);
        true
    }
    /// `h_i(x, u)` at stage `k`, `t` seconds after the current instant (`t = k dt`).
    fn eval<S: Scalar<T>>(&self, i: usize, k: usize, t: T, x: &[S; NX], u: &[S; NU]) -> S;
    /// The slack penalty `(l1, l2)` of row `i`: linear and quadratic weights, both `>= 0`, not
    /// both zero.
    fn penalty(&self, i: usize) -> (T, T);
}

/// No path constraints (the default of a solver).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoConstraints;

impl<T: Real, const NX: usize, const NU: usize> PathConstraints<T, NX, NU> for NoConstraints {
    const MAX_ROWS: usize = 0;
    fn rows(&self) -> usize {
        0
    }
    fn eval<S: Scalar<T>>(&self, _: usize, _: usize, _: T, _: &[S; NX], _: &[S; NU]) -> S {
        S::cst(T::ZERO)
    }
    fn penalty(&self, _: usize) -> (T, T) {
        (T::ONE, T::ZERO)
    }
}

/// Value and exact Jacobians `(h, dh/dx, dh/du)` of row `i` at stage `k` by dual numbers.
pub fn linearize_row<T, C, const NX: usize, const NU: usize>(
    c: &C,
    i: usize,
    k: usize,
    t: T,
    x: &[T; NX],
    u: &[T; NU],
) -> (T, [T; NX], [T; NU])
where
    T: Real,
    C: PathConstraints<T, NX, NU>,
{
    let xd: [Dual<T, NX, NU>; NX] = core::array::from_fn(|j| Dual::var_a(x[j], j));
    let ud: [Dual<T, NX, NU>; NU] = core::array::from_fn(|j| Dual::var_b(u[j], j));
    let h = c.eval(i, k, t, &xd, &ud);
    (h.re, h.da, h.db)
}
