//! The reference OCP in single-shooting form, for first-order solvers (OpEn's PANOC).
//!
//! The decision variables are the `N NU` inputs `u = [u_0; ...; u_{N-1}]`; the states are
//! simulated from the measured `x_0` with the OCP's own integrator, `x_{k+1} = F(x_k, u_k)`, and
//! ```text
//!   J(u) = sum_{k<N} dt/2 (|x_k - xref_k|^2_Q + |u_k - uref|^2_R) + 1/2 |x_N - xref_N|^2_{W_N}
//! ```
//! (`Q`, `R`, `W_N` diagonal, as in the reference problem). Its gradient is exact, by one forward
//! sweep with the interval Jacobians `A_k = dF/dx`, `B_k = dF/du` ([`Integrator::simulate_sens`])
//! and one adjoint sweep:
//! ```text
//!   lam_N = W_N (x_N - xref_N)
//!   dJ/du_k = dt R (u_k - uref) + B_k' lam_{k+1}
//!   lam_k   = dt Q (x_k - xref_k) + A_k' lam_{k+1}
//! ```

use crate::problem::Reference;
use nanompc_ocp::Integrator;
use nanompc_quad::{NU, NX, RateErk, RateModel, RateParams};
use std::cell::{Cell, RefCell};

/// Forward-sweep storage, allocated once.
#[derive(Debug)]
struct Sweep {
    x: Vec<[f64; NX]>,
    a: Vec<[[f64; NX]; NX]>,
    b: Vec<[[f64; NU]; NX]>,
}

/// The single-shooting objective of one solve (measured state and references set per solve).
#[derive(Debug)]
pub struct SingleShooting {
    n: usize,
    dt: f64,
    integrator: RateErk<f64>,
    param: RateParams<f64>,
    q: [f64; NX],
    r: [f64; NU],
    q_n: [f64; NX],
    x0: [f64; NX],
    xref: Vec<[f64; NX]>,
    uref: [f64; NU],
    sweep: RefCell<Sweep>,
    cost_calls: Cell<usize>,
    gradient_calls: Cell<usize>,
}

impl SingleShooting {
    /// The objective of `problem`, with `x_0 = 0` and zero references until set.
    pub fn new(problem: &Reference) -> Self {
        let n = problem.n();
        let mut q = [0.0; NX];
        let mut r = [0.0; NU];
        q.copy_from_slice(&problem.w_stage[..NX]);
        r.copy_from_slice(&problem.w_stage[NX..]);
        Self {
            n,
            dt: problem.dt(),
            integrator: problem.integrator(),
            param: problem.param,
            q,
            r,
            q_n: problem.w_terminal,
            x0: [0.0; NX],
            xref: vec![[0.0; NX]; n + 1],
            uref: problem.u_ref(),
            sweep: RefCell::new(Sweep {
                x: vec![[0.0; NX]; n + 1],
                a: vec![[[0.0; NX]; NX]; n],
                b: vec![[[0.0; NU]; NX]; n],
            }),
            cost_calls: Cell::new(0),
            gradient_calls: Cell::new(0),
        }
    }

    /// Number of decision variables `N NU`.
    pub fn dim(&self) -> usize {
        self.n * NU
    }

    /// Sets the measured state and the `N + 1` state references of the next solve.
    pub fn set(&mut self, x0: &[f64; NX], xref: &[[f64; NX]]) {
        self.x0 = *x0;
        self.xref.copy_from_slice(&xref[..self.n + 1]);
    }

    /// Cost and gradient evaluations since the last [`Self::reset_counters`].
    pub fn counters(&self) -> (usize, usize) {
        (self.cost_calls.get(), self.gradient_calls.get())
    }

    /// Zeroes the evaluation counters.
    pub fn reset_counters(&self) {
        self.cost_calls.set(0);
        self.gradient_calls.set(0);
    }

    fn stage(&self, k: usize, x: &[f64; NX], u: &[f64]) -> f64 {
        let mut j = 0.0;
        for i in 0..NX {
            let e = x[i] - self.xref[k][i];
            j += self.q[i] * e * e;
        }
        for i in 0..NU {
            let e = u[i] - self.uref[i];
            j += self.r[i] * e * e;
        }
        0.5 * self.dt * j
    }

    fn terminal(&self, x: &[f64; NX]) -> f64 {
        let mut j = 0.0;
        for i in 0..NX {
            let e = x[i] - self.xref[self.n][i];
            j += self.q_n[i] * e * e;
        }
        0.5 * j
    }

    fn input(u: &[f64], k: usize) -> [f64; NU] {
        core::array::from_fn(|i| u[k * NU + i])
    }

    /// `J(u)` by one simulation (no sensitivities).
    pub fn cost(&self, u: &[f64]) -> f64 {
        self.cost_calls.set(self.cost_calls.get() + 1);
        let mut x = self.x0;
        let mut j = 0.0;
        for k in 0..self.n {
            let uk = Self::input(u, k);
            j += self.stage(k, &x, &uk);
            x = self
                .integrator
                .simulate(&RateModel, &self.param, &x, &uk, self.dt);
        }
        j + self.terminal(&x)
    }

    /// Writes `dJ/du` into `grad` (length `N NU`) and returns `J(u)`: forward sweep with
    /// sensitivities, adjoint sweep.
    pub fn gradient(&self, u: &[f64], grad: &mut [f64]) -> f64 {
        self.gradient_calls.set(self.gradient_calls.get() + 1);
        let mut s = self.sweep.borrow_mut();
        let Sweep { x, a, b } = &mut *s;
        x[0] = self.x0;
        for k in 0..self.n {
            let uk = Self::input(u, k);
            x[k + 1] = self.integrator.simulate_sens(
                &RateModel,
                &self.param,
                &x[k],
                &uk,
                self.dt,
                &mut a[k],
                &mut b[k],
            );
        }
        let n = self.n;
        let mut j = self.terminal(&x[n]);
        let mut lam = [0.0; NX];
        for i in 0..NX {
            lam[i] = self.q_n[i] * (x[n][i] - self.xref[n][i]);
        }
        for k in (0..n).rev() {
            let uk = Self::input(u, k);
            j += self.stage(k, &x[k], &uk);
            for c in 0..NU {
                let mut g = self.dt * self.r[c] * (uk[c] - self.uref[c]);
                for i in 0..NX {
                    g += b[k][i][c] * lam[i];
                }
                grad[k * NU + c] = g;
            }
            let mut next = [0.0; NX];
            for c in 0..NX {
                next[c] = self.dt * self.q[c] * (x[k][c] - self.xref[k][c]);
            }
            for i in 0..NX {
                let li = lam[i];
                for c in 0..NX {
                    next[c] += a[k][i][c] * li;
                }
            }
            lam = next;
        }
        j
    }

    /// The first-order optimality residual of `u` in the measure our full SQP stops on:
    /// `|u - clip(u - dJ/du, lb, ub)|_inf`, the projected reduced gradient (the multiple-shooting
    /// gaps, the other part of our test, are zero in single shooting by construction).
    pub fn kkt(&self, u: &[f64], lb: &[f64], ub: &[f64]) -> f64 {
        let mut g = vec![0.0; self.dim()];
        self.gradient(u, &mut g);
        projected_gradient_residual(u, &g, lb, ub)
    }

    /// The simulated states of `u` (`N + 1`, from the measured state).
    pub fn states(&self, u: &[f64]) -> Vec<[f64; NX]> {
        let mut xs = vec![self.x0];
        for k in 0..self.n {
            let uk = Self::input(u, k);
            let x = self
                .integrator
                .simulate(&RateModel, &self.param, &xs[k], &uk, self.dt);
            xs.push(x);
        }
        xs
    }
}

/// `|u - clip(u - g, lb, ub)|_inf`.
pub fn projected_gradient_residual(u: &[f64], g: &[f64], lb: &[f64], ub: &[f64]) -> f64 {
    let mut r = 0.0f64;
    for i in 0..u.len() {
        let p = (u[i] - g[i]).max(lb[i]).min(ub[i]);
        r = r.max((u[i] - p).abs());
    }
    r
}
