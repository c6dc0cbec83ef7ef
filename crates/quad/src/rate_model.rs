//! The paper's 10-state quaternion model with collective thrust and body rates as inputs.
//!
//! ```text
//!   p' = v
//!   q' = 0.5 q (x) [0, w]
//!   v' = R(q) [0, 0, T/m] - [0, 0, g]
//! ```
//! written out component-wise exactly as in the reference problem.

use nanompc_ocp::{Model, Real, Scalar};

/// Number of states `[px, py, pz, qw, qx, qy, qz, vx, vy, vz]`.
pub const NX: usize = 10;
/// Number of inputs `[T, wx, wy, wz]`.
pub const NU: usize = 4;

/// The model's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateParams<T> {
    /// Mass in kg.
    pub mass_kg: T,
    /// Gravitational acceleration in m/s^2.
    pub gravity_m_s2: T,
}

impl<T: Real> RateParams<T> {
    /// The parameters of a vehicle.
    pub fn of(v: &crate::Vehicle) -> Self {
        Self {
            mass_kg: T::of(v.mass_kg),
            gravity_m_s2: T::of(v.gravity_m_s2),
        }
    }
}

/// The quadrotor rate model (thrust in N, body rates in rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateModel;

impl<T: Real> Model<T, NX, NU> for RateModel {
    type Param = RateParams<T>;

    #[inline(always)]
    fn dynamics<S: Scalar<T>>(
        &self,
        x: &[S; NX],
        u: &[S; NU],
        p: &RateParams<T>,
        dx: &mut [S; NX],
    ) {
        let half = T::of(0.5);
        let two = T::of(2.0);
        let (qw, qx, qy, qz) = (x[3], x[4], x[5], x[6]);
        let (wx, wy, wz) = (u[1], u[2], u[3]);
        let t_m = u[0] / p.mass_kg;
        dx[0] = x[7];
        dx[1] = x[8];
        dx[2] = x[9];
        dx[3] = (-(wx * qx) - wy * qy - wz * qz) * half;
        dx[4] = (wx * qw + wz * qy - wy * qz) * half;
        dx[5] = (wy * qw - wz * qx + wx * qz) * half;
        dx[6] = (wz * qw + wy * qx - wx * qy) * half;
        dx[7] = (qw * qy + qx * qz) * t_m * two;
        dx[8] = (qy * qz - qw * qx) * t_m * two;
        dx[9] = (S::cst(T::ONE) - (qx * qx + qy * qy) * two) * t_m - p.gravity_m_s2;
    }

    fn safe_input(&self, p: &RateParams<T>) -> [T; NU] {
        [p.mass_kg * p.gravity_m_s2, T::ZERO, T::ZERO, T::ZERO]
    }
}

/// The hover state at position `p` (identity attitude, at rest).
pub fn hover_state<T: Real>(p: [T; 3]) -> [T; NX] {
    let mut x = [T::ZERO; NX];
    x[..3].copy_from_slice(&p);
    x[3] = T::ONE;
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanompc_ocp::Dual;

    fn jacobians<T: Real>(
        x: &[T; NX],
        u: &[T; NU],
        p: &RateParams<T>,
    ) -> ([[T; NX]; NX], [[T; NU]; NX]) {
        let xd: [Dual<T, NX, NU>; NX] = core::array::from_fn(|i| Dual::var_a(x[i], i));
        let ud: [Dual<T, NX, NU>; NU] = core::array::from_fn(|j| Dual::var_b(u[j], j));
        let mut f = [Dual::constant(T::ZERO); NX];
        RateModel.dynamics(&xd, &ud, p, &mut f);
        (
            core::array::from_fn(|i| f[i].da),
            core::array::from_fn(|i| f[i].db),
        )
    }

    fn f_plain<T: Real>(x: &[T; NX], u: &[T; NU], p: &RateParams<T>) -> [T; NX] {
        let mut f = [T::ZERO; NX];
        RateModel.dynamics(x, u, p, &mut f);
        f
    }

    /// Checks dual Jacobians against central differences with step `h`; `tol` is absolute on
    /// entries of size O(10) (T/m ~ 10 m/s^2).
    fn check<T: Real>(h: f64, tol: f64) {
        let p = RateParams::<T>::of(&crate::Vehicle::REFERENCE);
        let xs = [0.3, -0.2, 1.1, 0.9, 0.1, -0.3, 0.2, 0.5, -0.4, 0.2].map(T::of);
        let us = [0.31, 1.2, -0.7, 0.4].map(T::of);
        let (a, b) = jacobians(&xs, &us, &p);
        let ht = T::of(h);
        for j in 0..NX + NU {
            let (mut xp, mut xm, mut up, mut um) = (xs, xs, us, us);
            if j < NX {
                xp[j] += ht;
                xm[j] -= ht;
            } else {
                up[j - NX] += ht;
                um[j - NX] -= ht;
            }
            let (fp, fm) = (f_plain(&xp, &up, &p), f_plain(&xm, &um, &p));
            for i in 0..NX {
                let fd = ((fp[i] - fm[i]) / (ht + ht)).to_f64();
                let ad = if j < NX { a[i][j] } else { b[i][j - NX] }.to_f64();
                assert!(
                    (fd - ad).abs() <= tol,
                    "d f{i} / d z{j}: dual {ad}, fd {fd}"
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences_f64() {
        // The model is quadratic in (q, T): central differences are exact up to rounding,
        // eps * |f| / h ~ 2e-16 * 20 / 1e-6 ~ 4e-9.
        check::<f64>(1e-6, 1e-7);
    }

    #[test]
    fn jacobian_matches_finite_differences_f32() {
        // f32: rounding eps * |f| / h ~ 1.2e-7 * 20 / 1e-2 ~ 2.4e-4, plus the exact quadratic
        // truncation term (zero for a quadratic). 2e-3 leaves margin.
        check::<f32>(1e-2, 2e-3);
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let p = RateParams::<f64>::of(&crate::Vehicle::REFERENCE);
        let f = f_plain(&hover_state([0.0, 0.0, 1.0]), &RateModel.safe_input(&p), &p);
        assert!(f.iter().all(|v| v.abs() < 1e-15), "{f:?}");
    }
}
