//! The dynamic model interface: continuous-time `x' = f(x, u, p)` with const dimensions.

use crate::real::{Real, Scalar};

/// A continuous-time model `x' = f(x, u, p)` with `NX` states and `NU` inputs.
///
/// The dynamics are written once, generic over the scalar `S`; the engine calls them with plain
/// reals to simulate and with [`crate::dual::Dual`] numbers to obtain exact Jacobians.
pub trait Model<T: Real, const NX: usize, const NU: usize> {
    /// Parameters `p` of the dynamics (mass, gravity, ...), held by the solver and settable
    /// between solves.
    type Param: Copy + core::fmt::Debug;

    /// Writes `f(x, u, p)` into `dx`.
    fn dynamics<S: Scalar<T>>(&self, x: &[S; NX], u: &[S; NU], p: &Self::Param, dx: &mut [S; NX]);

    /// The input the controller falls back to when it has no valid solution (for a quadrotor:
    /// hover thrust and zero rates).
    fn safe_input(&self, p: &Self::Param) -> [T; NU];
}
