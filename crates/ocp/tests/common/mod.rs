//! What the integration tests share: [`assert_close`], and the test models: the double
//! integrator, the cart-pole and its track limits, and a planar quadrotor with a mass parameter.

#![allow(dead_code)]

use nanompc_ocp::{Model, PathConstraints, Real, Scalar};

/// Asserts `|got - want| <= tol`, naming the quantity and the tolerance when it fails (a NaN
/// fails too).
#[track_caller]
pub fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    let diff = (got - want).abs();
    assert!(
        diff <= tol,
        "{what}: {got} vs {want} (|difference| {diff:e} > tolerance {tol:e})"
    );
}

/// The double integrator `[p, v]`, `u = [a]`: `p' = v, v' = a`.
pub struct Di;

impl Model<f64, 2, 1> for Di {
    type Param = ();
    fn dynamics<S: Scalar<f64>>(&self, x: &[S; 2], u: &[S; 1], _: &(), dx: &mut [S; 2]) {
        dx[0] = x[1];
        dx[1] = u[0];
    }
    fn safe_input(&self, _: &()) -> [f64; 1] {
        [0.0]
    }
}

/// A cart-pole, `x = [p, theta, v, omega]` (theta = 0 upright), `u = [force in N]`: cart
/// 1 kg, pole 0.1 kg at 0.5 m; in any scalar.
pub struct CartPole;

impl<T: Real> Model<T, 4, 1> for CartPole {
    type Param = ();
    fn dynamics<S: Scalar<T>>(&self, x: &[S; 4], u: &[S; 1], _: &(), dx: &mut [S; 4]) {
        let c = |v: f64| S::cst(T::of(v));
        let (mc, mp, l, g) = (c(1.0), c(0.1), c(0.5), c(9.81));
        let (s, co) = (x[1].sin(), x[1].cos());
        let den = mc + mp * s * s;
        dx[0] = x[2];
        dx[1] = x[3];
        dx[2] = (u[0] + mp * s * (l * x[3] * x[3] - g * co)) / den;
        dx[3] = (g * (mc + mp) * s - co * (u[0] + mp * l * x[3] * x[3] * s)) / (l * den);
    }
    fn safe_input(&self, _: &()) -> [T; 1] {
        [T::ZERO]
    }
}

/// The cart stays within `|p| <= p_max` (two soft rows per stage).
pub struct Track {
    /// Half the track length in m.
    pub p_max: f64,
}

impl<T: Real> PathConstraints<T, 4, 1> for Track {
    const MAX_ROWS: usize = 2;
    fn rows(&self) -> usize {
        2
    }
    fn eval<S: Scalar<T>>(&self, i: usize, _: usize, _: T, x: &[S; 4], _: &[S; 1]) -> S {
        let p = if i == 0 { x[0] } else { -x[0] };
        p - S::cst(T::of(self.p_max))
    }
    fn penalty(&self, _: usize) -> (T, T) {
        (T::of(100.0), T::of(10.0))
    }
}

/// The parameter of [`Planar`]: its mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarParams<T> {
    /// Mass in kg.
    pub mass_kg: T,
}

impl<T: Real> Default for PlanarParams<T> {
    fn default() -> Self {
        Self {
            mass_kg: T::of(0.5),
        }
    }
}

/// Gravity in m/s^2.
pub const G: f64 = 9.81;

/// A quadrotor in the vertical plane, driven like the rate model: `x = [y, z, phi, vy, vz]`
/// (m, rad, m/s), `u = [thrust in N, roll rate in rad/s]`; `phi' = u_1`,
/// `vy' = -T sin(phi) / m`, `vz' = T cos(phi) / m - g`. Its safe input is the hover thrust of its
/// mass parameter, so a test sees which parameter the safe command was computed with.
pub struct Planar;

impl<T: Real> Model<T, 5, 2> for Planar {
    type Param = PlanarParams<T>;
    fn dynamics<S: Scalar<T>>(&self, x: &[S; 5], u: &[S; 2], p: &Self::Param, dx: &mut [S; 5]) {
        let a = u[0] / S::cst(p.mass_kg);
        dx[0] = x[3];
        dx[1] = x[4];
        dx[2] = u[1];
        dx[3] = -a * x[2].sin();
        dx[4] = a * x[2].cos() - S::cst(T::of(G));
    }
    fn safe_input(&self, p: &Self::Param) -> [T; 2] {
        [p.mass_kg * T::of(G), T::ZERO]
    }
}
