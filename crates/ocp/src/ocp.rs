//! The optimal control problem: horizon, linear least-squares tracking cost and input bounds.
//!
//! ```text
//!   min  sum_{k=0}^{N-1} dt * 0.5 * |[x_k; u_k] - yref_k|^2_W  +  0.5 * |x_N - xref_N|^2_{W_N}
//!   s.t. x_0 = measured state,  x_{k+1} = F(x_k, u_k),  u_min <= u_k <= u_max
//! ```
//! with `W = [[Q, S'], [S, R]]`, `dt = tf / N` and `F` one shooting interval of the integrator.
//! The stage terms are scaled by `dt` and the terminal one is not (acados' convention).

use crate::real::Real;
use crate::status::Error;

/// Weights of the linear least-squares cost on `y = [x; u]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LsqCost<T, const NX: usize, const NU: usize> {
    /// State block `Q` of the stage weight.
    pub q: [[T; NX]; NX],
    /// Cross block `S` (rows: inputs, columns: states).
    pub s: [[T; NX]; NU],
    /// Input block `R`.
    pub r: [[T; NU]; NU],
    /// Terminal weight `W_N` on `x_N`.
    pub q_n: [[T; NX]; NX],
}

impl<T: Real, const NX: usize, const NU: usize> LsqCost<T, NX, NU> {
    /// Diagonal weights `W = diag(w_x, w_u)`, `W_N = diag(w_n)`.
    pub fn diagonal(w_x: [T; NX], w_u: [T; NU], w_n: [T; NX]) -> Self {
        let mut c = Self {
            q: [[T::ZERO; NX]; NX],
            s: [[T::ZERO; NX]; NU],
            r: [[T::ZERO; NU]; NU],
            q_n: [[T::ZERO; NX]; NX],
        };
        for i in 0..NX {
            c.q[i][i] = w_x[i];
            c.q_n[i][i] = w_n[i];
        }
        for i in 0..NU {
            c.r[i][i] = w_u[i];
        }
        c
    }

    /// Checks that the weights are finite and symmetric, and that `R` has a positive diagonal
    /// (which with `Q`, `W_N` positive semidefinite keeps the condensed Hessian definite).
    pub fn validate(&self) -> Result<(), Error> {
        let sym = |a: T, b: T| (a - b).abs() <= T::of(1e-9) * (T::ONE + a.abs());
        for i in 0..NX {
            for j in 0..NX {
                if !self.q[i][j].is_finite() || !self.q_n[i][j].is_finite() {
                    return Err(Error::InvalidSettings("cost weights: not finite"));
                }
                if !sym(self.q[i][j], self.q[j][i]) || !sym(self.q_n[i][j], self.q_n[j][i]) {
                    return Err(Error::InvalidSettings(
                        "cost weights: Q or W_N not symmetric",
                    ));
                }
            }
            if self.q[i][i] < T::ZERO || self.q_n[i][i] < T::ZERO {
                return Err(Error::InvalidSettings(
                    "cost weights: negative state weight",
                ));
            }
        }
        for i in 0..NU {
            for j in 0..NU {
                if !self.r[i][j].is_finite() || !sym(self.r[i][j], self.r[j][i]) {
                    return Err(Error::InvalidSettings(
                        "cost weights: R not finite and symmetric",
                    ));
                }
            }
            if self.s[i].iter().any(|v| !v.is_finite()) {
                return Err(Error::InvalidSettings("cost weights: S not finite"));
            }
            if !(self.r[i][i] > T::ZERO) {
                return Err(Error::InvalidSettings(
                    "cost weights: input weight must be > 0",
                ));
            }
        }
        Ok(())
    }
}

/// The problem: horizon, cost and input bounds (the same on every stage).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ocp<T, const NX: usize, const NU: usize> {
    /// Number of shooting intervals `N`.
    pub n: usize,
    /// Horizon length `tf` in seconds (uniform grid, `dt = tf / N`).
    pub tf: T,
    /// Tracking cost.
    pub cost: LsqCost<T, NX, NU>,
    /// Lower input bounds (`-inf` for none).
    pub u_min: [T; NU],
    /// Upper input bounds (`+inf` for none).
    pub u_max: [T; NU],
}

impl<T: Real, const NX: usize, const NU: usize> Ocp<T, NX, NU> {
    /// The shooting interval `tf / N`.
    pub fn dt(&self) -> T {
        self.tf / T::from_usize(self.n)
    }

    /// Checks horizon, bounds and weights.
    pub fn validate(&self) -> Result<(), Error> {
        if self.n == 0 {
            return Err(Error::InvalidSettings("horizon N: must be at least 1"));
        }
        if !(self.tf > T::ZERO && self.tf.is_finite()) {
            return Err(Error::InvalidSettings(
                "horizon tf: must be positive and finite",
            ));
        }
        validate_input_bounds(&self.u_min, &self.u_max)?;
        self.cost.validate()
    }
}

/// Checks input bounds: `u_min < u_max` in every component, no NaN (infinities allowed: no bound).
pub fn validate_input_bounds<T: Real, const NU: usize>(
    u_min: &[T; NU],
    u_max: &[T; NU],
) -> Result<(), Error> {
    for (&lo, &hi) in u_min.iter().zip(u_max) {
        if lo.is_nan() || hi.is_nan() || !(lo < hi) {
            return Err(Error::InvalidSettings(
                "input bounds: need u_min < u_max, no NaN",
            ));
        }
    }
    Ok(())
}
