//! Explicit Runge-Kutta integration over one shooting interval, with exact forward sensitivities.
//!
//! An [`Erk`] integrator is defined by a Butcher tableau with `S` stages and a number of equal steps
//! per shooting interval. [`Integrator::simulate_sens`] propagates [`Dual`] numbers through the
//! very same arithmetic as [`Integrator::simulate`], so the returned `A = dx_next/dx` and
//! `B = dx_next/du` are the exact derivatives of the discrete map (not of the continuous flow).

use crate::dual::Dual;
use crate::model::Model;
use crate::real::{Real, Scalar};

/// A Butcher tableau of an explicit Runge-Kutta method with `S` stages
/// (`a` strictly lower triangular).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ButcherTableau<T, const S: usize> {
    /// Stage coefficients `a[i][j]`, `j < i`.
    pub a: [[T; S]; S],
    /// Weights.
    pub b: [T; S],
    /// Nodes (unused by autonomous models; kept for completeness and checks).
    pub c: [T; S],
}

impl<T: Real> ButcherTableau<T, 1> {
    /// Explicit Euler (order 1).
    pub fn euler() -> Self {
        Self {
            a: [[T::ZERO]],
            b: [T::ONE],
            c: [T::ZERO],
        }
    }
}

impl<T: Real> ButcherTableau<T, 2> {
    /// Explicit midpoint rule (order 2).
    pub fn midpoint() -> Self {
        let h = T::of(0.5);
        Self {
            a: [[T::ZERO, T::ZERO], [h, T::ZERO]],
            b: [T::ZERO, T::ONE],
            c: [T::ZERO, h],
        }
    }
}

impl<T: Real> ButcherTableau<T, 3> {
    /// Kutta's third-order method.
    pub fn rk3() -> Self {
        let z = T::ZERO;
        Self {
            a: [[z, z, z], [T::of(0.5), z, z], [-T::ONE, T::of(2.0), z]],
            b: [T::of(1.0 / 6.0), T::of(2.0 / 3.0), T::of(1.0 / 6.0)],
            c: [z, T::of(0.5), T::ONE],
        }
    }
}

impl<T: Real> ButcherTableau<T, 4> {
    /// The classic fourth-order Runge-Kutta method (the default, as in the paper).
    pub fn rk4() -> Self {
        let z = T::ZERO;
        let h = T::of(0.5);
        Self {
            a: [[z, z, z, z], [h, z, z, z], [z, h, z, z], [z, z, T::ONE, z]],
            b: [
                T::of(1.0 / 6.0),
                T::of(1.0 / 3.0),
                T::of(1.0 / 3.0),
                T::of(1.0 / 6.0),
            ],
            c: [z, h, h, T::ONE],
        }
    }
}

impl<T: Real, const S: usize> ButcherTableau<T, S> {
    /// Checks that the method is explicit and consistent (`sum b = 1`, `c_i = sum_j a_ij`).
    pub fn is_valid(&self) -> bool {
        let tol = T::of(64.0) * T::EPSILON;
        let mut sb = T::ZERO;
        for i in 0..S {
            sb += self.b[i];
            let mut sa = T::ZERO;
            for j in 0..S {
                if j >= i && self.a[i][j] != T::ZERO {
                    return false;
                }
                sa += self.a[i][j];
            }
            if (sa - self.c[i]).abs() > tol {
                return false;
            }
        }
        S > 0 && (sb - T::ONE).abs() <= tol
    }
}

/// One-interval integrator of a model: the discrete map `x_next = F(x, u)` and its Jacobians.
pub trait Integrator<T: Real, M: Model<T, NX, NU>, const NX: usize, const NU: usize> {
    /// `x_next = F(x, u)` over an interval of length `h`.
    fn simulate(&self, m: &M, p: &M::Param, x: &[T; NX], u: &[T; NU], h: T) -> [T; NX];

    /// `x_next` with `a = dF/dx` (row `i`: derivatives of `x_next[i]`) and `b = dF/du`.
    fn simulate_sens(
        &self,
        m: &M,
        p: &M::Param,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
        a: &mut [[T; NX]; NX],
        b: &mut [[T; NU]; NX],
    ) -> [T; NX];
}

/// Explicit Runge-Kutta with `steps` equal steps per interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Erk<T, const S: usize> {
    /// The method.
    pub tableau: ButcherTableau<T, S>,
    /// Steps per shooting interval (at least 1).
    pub steps: usize,
}

impl<T: Real> Erk<T, 4> {
    /// Classic RK4 with `steps` steps per interval (the paper: 3).
    pub fn rk4(steps: usize) -> Self {
        Self {
            tableau: ButcherTableau::rk4(),
            steps,
        }
    }
}

impl<T: Real, const S: usize> Erk<T, S> {
    /// Number of stages.
    pub const STAGES: usize = S;

    /// One explicit RK step of length `h` in any scalar: the single code path for values and
    /// derivatives.
    #[inline(always)]
    fn step<Sc, M, const NX: usize, const NU: usize>(
        &self,
        m: &M,
        p: &M::Param,
        x: &mut [Sc; NX],
        u: &[Sc; NU],
        h: T,
    ) where
        Sc: Scalar<T>,
        M: Model<T, NX, NU>,
    {
        let zero = Sc::cst(T::ZERO);
        let mut k = [[zero; NX]; S];
        for i in 0..S {
            let mut xs = *x;
            for j in 0..i {
                let aij = self.tableau.a[i][j];
                if aij != T::ZERO {
                    let haij = h * aij;
                    for r in 0..NX {
                        xs[r] = xs[r] + k[j][r] * haij;
                    }
                }
            }
            m.dynamics(&xs, u, p, &mut k[i]);
        }
        for i in 0..S {
            let hb = h * self.tableau.b[i];
            if hb != T::ZERO {
                for r in 0..NX {
                    x[r] = x[r] + k[i][r] * hb;
                }
            }
        }
    }
}

impl<T, M, const S: usize, const NX: usize, const NU: usize> Integrator<T, M, NX, NU> for Erk<T, S>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    fn simulate(&self, m: &M, p: &M::Param, x: &[T; NX], u: &[T; NU], h: T) -> [T; NX] {
        let steps = self.steps.max(1);
        let hs = h / T::from_usize(steps);
        let mut xs = *x;
        for _ in 0..steps {
            self.step(m, p, &mut xs, u, hs);
        }
        xs
    }

    fn simulate_sens(
        &self,
        m: &M,
        p: &M::Param,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
        a: &mut [[T; NX]; NX],
        b: &mut [[T; NU]; NX],
    ) -> [T; NX] {
        let steps = self.steps.max(1);
        let hs = h / T::from_usize(steps);
        let mut xd: [Dual<T, NX, NU>; NX] = core::array::from_fn(|i| Dual::var_a(x[i], i));
        let ud: [Dual<T, NX, NU>; NU] = core::array::from_fn(|j| Dual::var_b(u[j], j));
        for _ in 0..steps {
            self.step(m, p, &mut xd, &ud, hs);
        }
        let mut out = [T::ZERO; NX];
        for i in 0..NX {
            out[i] = xd[i].re;
            a[i] = xd[i].da;
            b[i] = xd[i].db;
        }
        out
    }
}

/// An explicit Runge-Kutta method chosen at run time (1 to 4 stages: Euler, midpoint, Kutta's
/// RK3, classic RK4), dispatched statically by a `match` per interval.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum AnyErk<T> {
    /// Explicit Euler.
    Euler(Erk<T, 1>),
    /// Explicit midpoint.
    Midpoint(Erk<T, 2>),
    /// Kutta's third-order method.
    Rk3(Erk<T, 3>),
    /// Classic RK4.
    Rk4(Erk<T, 4>),
}

impl<T: Real> AnyErk<T> {
    /// The method with `stages` stages (1 to 4) and `steps` steps per interval, or `None`.
    pub fn with_stages(stages: usize, steps: usize) -> Option<Self> {
        if steps == 0 {
            return None;
        }
        Some(match stages {
            1 => AnyErk::Euler(Erk {
                tableau: ButcherTableau::euler(),
                steps,
            }),
            2 => AnyErk::Midpoint(Erk {
                tableau: ButcherTableau::midpoint(),
                steps,
            }),
            3 => AnyErk::Rk3(Erk {
                tableau: ButcherTableau::rk3(),
                steps,
            }),
            4 => AnyErk::Rk4(Erk {
                tableau: ButcherTableau::rk4(),
                steps,
            }),
            _ => return None,
        })
    }

    /// Number of stages.
    pub fn stages(&self) -> usize {
        match self {
            AnyErk::Euler(_) => 1,
            AnyErk::Midpoint(_) => 2,
            AnyErk::Rk3(_) => 3,
            AnyErk::Rk4(_) => 4,
        }
    }

    /// Steps per interval.
    pub fn steps(&self) -> usize {
        match self {
            AnyErk::Euler(e) => e.steps,
            AnyErk::Midpoint(e) => e.steps,
            AnyErk::Rk3(e) => e.steps,
            AnyErk::Rk4(e) => e.steps,
        }
    }
}

impl<T, M, const NX: usize, const NU: usize> Integrator<T, M, NX, NU> for AnyErk<T>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    fn simulate(&self, m: &M, p: &M::Param, x: &[T; NX], u: &[T; NU], h: T) -> [T; NX] {
        match self {
            AnyErk::Euler(e) => e.simulate(m, p, x, u, h),
            AnyErk::Midpoint(e) => e.simulate(m, p, x, u, h),
            AnyErk::Rk3(e) => e.simulate(m, p, x, u, h),
            AnyErk::Rk4(e) => e.simulate(m, p, x, u, h),
        }
    }

    fn simulate_sens(
        &self,
        m: &M,
        p: &M::Param,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
        a: &mut [[T; NX]; NX],
        b: &mut [[T; NU]; NX],
    ) -> [T; NX] {
        match self {
            AnyErk::Euler(e) => e.simulate_sens(m, p, x, u, h, a, b),
            AnyErk::Midpoint(e) => e.simulate_sens(m, p, x, u, h, a, b),
            AnyErk::Rk3(e) => e.simulate_sens(m, p, x, u, h, a, b),
            AnyErk::Rk4(e) => e.simulate_sens(m, p, x, u, h, a, b),
        }
    }
}
