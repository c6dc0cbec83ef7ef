//! Differential flatness of the [`RateModel`](crate::RateModel): the full-state reference
//! (attitude, velocity, thrust, body rates) of a trajectory's position derivatives and yaw.
//!
//! ## Math
//! The rate model's translational dynamics `v' = R(q) [0, 0, T/m] - g e_z` fix the body z axis
//! and the collective thrust from the acceleration:
//!
//! ```text
//!   f = a + g e_z,   c = |f|,   z_b = f / c,   T = m c.
//! ```
//!
//! **Yaw (ZYX convention).** With `x_c = [cos psi, sin psi, 0]` and `y_c = [-sin psi, cos psi, 0]`,
//! `x_b = (y_c x z_b) / |y_c x z_b|` and `y_b = z_b x x_b` (Faessler et al. 2018). `x_b` is
//! orthogonal to `y_c`, so its horizontal projection points along `psi`: `psi` is exactly the
//! ZYX (aerospace) yaw of the attitude, [`crate::attitude::euler_zyx`]`(q)[2]`.
//!
//! **Body rates.** `R' = R [w]x` gives `z_b' = w_y x_b - w_x y_b`, and differentiating
//! `c z_b = f` gives `j = c' z_b + c (w_y x_b - w_x y_b)` for the jerk `j`, so
//!
//! ```text
//!   w_x = -(y_b . j) / c,   w_y = (x_b . j) / c        (h_w = (j - (z_b . j) z_b) / c)
//! ```
//!
//! Differentiating the yaw constraint `x_b . y_c = 0` with `x_b' = w_z y_b - w_y z_b` and
//! `y_c' = -psi' x_c` gives
//!
//! ```text
//!   w_z = (psi' (x_c . x_b) + w_y (y_c . z_b)) / (y_b . y_c),   y_b . y_c = |y_c x z_b|.
//! ```
//!
//! With these, `q' = 0.5 q (x) [0, w]` holds along the trajectory (the tests check it against
//! finite differences of `q` on a helix, the fast figure-8 and a minimum-snap trajectory).
//!
//! **Quaternion sign.** `q` is the rotation `[x_b y_b z_b]` with the sign that puts it in the
//! hemisphere of the yaw-only quaternion `[cos(psi/2), 0, 0, sin(psi/2)]` (equivalently
//! `q = q_yaw(psi) (x) q_tilt` with a non-negative scalar part of `q_tilt`). Since the trajectory's
//! `psi` is continuous (not wrapped), `q` is continuous along it: after a full turn of yaw it
//! arrives at `-q`, the same attitude. [`full_state_reference_after`] instead keeps the sign
//! continuous with a previous reference.
//!
//! **Limits.** Body z must point upward (`c > 0`, tilt below 90 degrees) for the construction
//! above; near free fall (`c <` [`FREE_FALL_M_S2`]) the thrust direction is undefined and the
//! guard keeps the yaw-only (level) attitude, or the previous one, with zero roll and pitch rates.

use crate::Vehicle;
use crate::rate_model::{NU, NX};
use nanompc_traj::Sample;

/// Specific thrust `|a + g e_z|` (m/s^2) below which the reference counts as free fall and the
/// attitude is held instead of derived (1e-4 g: the body rates `|j| / c` would be meaningless).
pub const FREE_FALL_M_S2: f64 = 1e-3;

/// The full-state reference of the rate model at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatRef {
    /// Position in m.
    pub pos: [f64; 3],
    /// Attitude quaternion `[qw, qx, qy, qz]` (body to world, unit norm).
    pub quat: [f64; 4],
    /// Velocity in m/s (world frame).
    pub vel: [f64; 3],
    /// Collective thrust in N.
    pub thrust_n: f64,
    /// Body rates `[wx, wy, wz]` in rad/s (body frame).
    pub rates_rad_s: [f64; 3],
    /// True when the free-fall guard held the attitude (module docs).
    pub free_fall: bool,
}

impl FlatRef {
    /// The full-state reference of `s` for vehicle `v` (its mass and gravity).
    pub fn of(v: &Vehicle, s: &Sample) -> Self {
        full_state_reference(s, v.mass_kg, v.gravity_m_s2)
    }

    /// The rate model's state `[p, q, v]`.
    pub fn state(&self) -> [f64; NX] {
        let (p, q, v) = (self.pos, self.quat, self.vel);
        [p[0], p[1], p[2], q[0], q[1], q[2], q[3], v[0], v[1], v[2]]
    }

    /// The rate model's input `[T, wx, wy, wz]`.
    pub fn input(&self) -> [f64; NU] {
        let w = self.rates_rad_s;
        [self.thrust_n, w[0], w[1], w[2]]
    }
}

/// The full-state reference of `s` for a vehicle of `mass_kg` under gravity `g` (m/s^2): attitude
/// with the sign convention of the module docs, thrust `m |a + g e_z|`, body rates from the jerk
/// and the yaw rate. In free fall: the yaw-only attitude, rates `[0, 0, yaw rate]`.
pub fn full_state_reference(s: &Sample, mass_kg: f64, g: f64) -> FlatRef {
    derive(s, mass_kg, g, None)
}

/// As [`full_state_reference`], but with the quaternion's sign continuous with `prev` (the
/// reference of the previous instant), and in free fall `prev`'s attitude held with zero rates.
pub fn full_state_reference_after(prev: &FlatRef, s: &Sample, mass_kg: f64, g: f64) -> FlatRef {
    let mut r = derive(s, mass_kg, g, Some(prev.quat));
    if dot4(&r.quat, &prev.quat) < 0.0 {
        r.quat = r.quat.map(|v| -v);
    }
    r
}

fn derive(s: &Sample, mass_kg: f64, g: f64, prev: Option<[f64; 4]>) -> FlatRef {
    let f = [s.acc[0], s.acc[1], s.acc[2] + g];
    let c = norm3(&f);
    let psi = s.yaw;
    let (sp, cp) = (libm::sin(psi), libm::cos(psi));
    let (sh, ch) = (libm::sin(0.5 * psi), libm::cos(0.5 * psi));
    let q_yaw = [ch, 0.0, 0.0, sh];
    let mut out = FlatRef {
        pos: s.pos,
        quat: q_yaw,
        vel: s.vel,
        thrust_n: mass_kg * c,
        rates_rad_s: [0.0, 0.0, s.yaw_rate],
        free_fall: false,
    };
    if !(c >= FREE_FALL_M_S2) {
        out.free_fall = true;
        if let Some(q) = prev {
            out.quat = q;
            out.rates_rad_s = [0.0; 3];
        }
        return out;
    }
    let z_b = f.map(|v| v / c);
    let x_c = [cp, sp, 0.0];
    let y_c = [-sp, cp, 0.0];
    let xb_raw = cross(&y_c, &z_b);
    let n = norm3(&xb_raw);
    let (x_b, y_b) = if n > 1e-9 {
        let x_b = xb_raw.map(|v| v / n);
        (x_b, cross(&z_b, &x_b))
    } else {
        // Body z along y_c (90 degrees of roll): ZYX yaw is undefined; use x_c instead.
        let yb_raw = cross(&z_b, &x_c);
        let m = norm3(&yb_raw);
        let y_b = yb_raw.map(|v| v / m);
        (cross(&y_b, &z_b), y_b)
    };
    let q = quat_from_axes(&x_b, &y_b, &z_b);
    out.quat = if dot4(&q, &q_yaw) < 0.0 {
        q.map(|v| -v)
    } else {
        q
    };
    let j = s.jerk;
    let wx = -dot3(&y_b, &j) / c;
    let wy = dot3(&x_b, &j) / c;
    let wz = if n > 1e-9 {
        (s.yaw_rate * dot3(&x_c, &x_b) + wy * dot3(&y_c, &z_b)) / n
    } else {
        s.yaw_rate
    };
    out.rates_rad_s = [wx, wy, wz];
    out
}

/// The unit quaternion of the rotation with columns `x`, `y`, `z` (Shepperd's method: the
/// largest of the four candidate pivots, so no division by a small number).
fn quat_from_axes(x: &[f64; 3], y: &[f64; 3], z: &[f64; 3]) -> [f64; 4] {
    // r[i][j]: row i, column j.
    let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
    let tr = r[0][0] + r[1][1] + r[2][2];
    let q = if tr > 0.0 {
        let s = 2.0 * sqrt(1.0 + tr);
        [
            0.25 * s,
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = 2.0 * sqrt(1.0 + r[0][0] - r[1][1] - r[2][2]);
        [
            (r[2][1] - r[1][2]) / s,
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = 2.0 * sqrt(1.0 + r[1][1] - r[0][0] - r[2][2]);
        [
            (r[0][2] - r[2][0]) / s,
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
        ]
    } else {
        let s = 2.0 * sqrt(1.0 + r[2][2] - r[0][0] - r[1][1]);
        [
            (r[1][0] - r[0][1]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = sqrt(dot4(&q, &q));
    q.map(|v| v / n)
}

/// The engine's square root (the hardware instruction where there is one).
fn sqrt(v: f64) -> f64 {
    nanompc_ocp::Scalar::sqrt(v)
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn dot4(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

fn norm3(a: &[f64; 3]) -> f64 {
    sqrt(dot3(a, a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::euler_zyx;
    use crate::{RateModel, RateParams};
    use nanompc_ocp::Model;
    use nanompc_traj::{Figure8, Helix, Trajectory, Waypoint, min_snap};

    const M: f64 = 0.027;
    const G: f64 = 9.81;

    fn close(what: core::fmt::Arguments<'_>, a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
    }

    fn wrap(a: f64) -> f64 {
        libm::remainder(a, 2.0 * core::f64::consts::PI)
    }

    /// A minimum-snap trajectory with yaw winding through 6 rad (past pi and 2 pi) and
    /// accelerations of several m/s^2.
    fn winding() -> impl Trajectory {
        let w = |t_s, x, y, z, yaw| Waypoint {
            t_s,
            pos: [x, y, z],
            yaw,
        };
        min_snap(&[
            w(0.0, 0.0, 0.0, 1.0, 0.0),
            w(1.0, 1.0, 0.5, 1.3, 1.5),
            w(2.0, 1.5, 1.5, 1.6, 3.0),
            w(3.0, 0.0, 2.0, 1.0, 4.5),
            w(4.0, -0.5, 1.0, 0.8, 6.0),
            w(5.0, 0.0, 0.0, 1.0, 6.0),
        ])
        .unwrap()
    }

    #[test]
    fn hover_and_pure_yaw() {
        let r = full_state_reference(&Sample::at_rest([1.0, 2.0, 3.0], 0.0), M, G);
        assert_eq!(r.quat, [1.0, 0.0, 0.0, 0.0]);
        close(format_args!("hover thrust"), r.thrust_n, M * G, 1e-15);
        assert_eq!(r.rates_rad_s, [0.0; 3]);
        assert_eq!(r.state()[..3], [1.0, 2.0, 3.0]);
        let mut s = Sample::at_rest([0.0; 3], 2.5);
        s.yaw_rate = 0.7;
        let r = full_state_reference(&s, M, G);
        let half = 1.25f64;
        for (a, b) in r.quat.iter().zip([half.cos(), 0.0, 0.0, half.sin()]) {
            close(format_args!("yaw quaternion"), *a, b, 1e-15);
        }
        close(format_args!("yaw rate"), r.rates_rad_s[2], 0.7, 1e-15);
        assert_eq!(r.input()[0], r.thrust_n);
    }

    #[test]
    fn tilt_follows_the_acceleration() {
        // Accelerating along +x at g: body z tilts 45 degrees toward +x (pitch +45 degrees in
        // ZYX), thrust m g sqrt(2).
        let mut s = Sample::at_rest([0.0; 3], 0.0);
        s.acc = [G, 0.0, 0.0];
        let r = full_state_reference(&s, M, G);
        close(
            format_args!("thrust"),
            r.thrust_n,
            M * G * core::f64::consts::SQRT_2,
            1e-15,
        );
        let e = euler_zyx(r.quat);
        close(format_args!("roll"), e[0], 0.0, 1e-12);
        close(
            format_args!("pitch"),
            e[1],
            core::f64::consts::FRAC_PI_4,
            1e-12,
        );
        close(format_args!("yaw"), e[2], 0.0, 1e-12);
    }

    /// Checks the flatness reference against the rate model along `traj` at `times`:
    /// - `R(q) [0, 0, T/m] - g e_z` equals the trajectory's acceleration and `p' = v` (1e-9:
    ///   exact formulas, rounding of values ~10);
    /// - `q' = 0.5 q (x) [0, w]` equals central differences of `q` with h = 1e-5. The
    ///   truncation error `h^2 |q'''| / 6` is below 2e-9 for `|q'''|` up to 100 (rates of a few
    ///   rad/s, their derivatives from snap / c up to ~10 rad/s^2 here), rounding `eps / h`
    ///   ~ 1e-11: tolerance 1e-7;
    /// - the ZYX yaw of `q` is the trajectory's yaw, and `|q| = 1`.
    fn check_rate_model(name: &str, traj: &dyn Trajectory, times: &[f64]) -> f64 {
        let p = RateParams::<f64>::of(&Vehicle::REFERENCE);
        let h = 1e-5;
        let mut worst = 0.0f64;
        for &t in times {
            let s = traj.sample(t);
            let r = full_state_reference(&s, p.mass_kg, p.gravity_m_s2);
            assert!(!r.free_fall);
            let mut dx = [0.0; NX];
            RateModel.dynamics(&r.state(), &r.input(), &p, &mut dx);
            for i in 0..3 {
                close(format_args!("{name} t={t} p'"), dx[i], s.vel[i], 1e-12);
                close(format_args!("{name} t={t} v'"), dx[7 + i], s.acc[i], 1e-9);
            }
            let qa = full_state_reference(&traj.sample(t - h), p.mass_kg, p.gravity_m_s2).quat;
            let qb = full_state_reference(&traj.sample(t + h), p.mass_kg, p.gravity_m_s2).quat;
            for k in 0..4 {
                let fd = (qb[k] - qa[k]) / (2.0 * h);
                let err = (fd - dx[3 + k]).abs();
                worst = worst.max(err);
                assert!(
                    err <= 1e-7,
                    "{name} t={t} q{k}': model {}, fd {fd}",
                    dx[3 + k]
                );
            }
            close(
                format_args!("{name} |q|"),
                dot4(&r.quat, &r.quat),
                1.0,
                1e-14,
            );
            close(
                format_args!("{name} t={t} yaw"),
                wrap(euler_zyx(r.quat)[2] - s.yaw),
                0.0,
                1e-9,
            );
        }
        worst
    }

    /// `N` times in `[t0, t1)`, offset to avoid whole seconds (the min-snap knots).
    fn grid<const N: usize>(t0: f64, t1: f64) -> [f64; N] {
        core::array::from_fn(|i| t0 + (t1 - t0) * (i as f64 + 0.311) / N as f64)
    }

    #[test]
    fn flatness_is_consistent_with_the_rate_model() {
        let helix = Helix::REFERENCE;
        let fast = Figure8::fast();
        let fast_helix = Helix::fast();
        let ms = winding();
        let times: [f64; 64] = grid(0.0, 12.0);
        check_rate_model("helix", &helix, &times);
        check_rate_model("figure8-fast", &fast, &times);
        check_rate_model("helix-fast", &fast_helix, &times);
        // Min-snap: away from the knots at whole seconds, where snap (so w') may jump at the ends.
        let times: [f64; 50] = grid(0.0, 5.0);
        check_rate_model("min-snap", &ms, &times);
    }

    #[test]
    fn quaternion_is_continuous_along_a_winding_yaw() {
        // Dense walk over the whole trajectory: each 1 ms step moves q by at most dt |q'| with
        // |q'| = |w| / 2 (a few rad/s here), far below the 2 of a sign flip.
        let ms = winding();
        let dt = 1e-3;
        let mut prev = full_state_reference(&ms.sample(-0.5), M, G);
        let mut chained = prev;
        for i in 1..6000 {
            let t = -0.5 + i as f64 * dt;
            let r = full_state_reference(&ms.sample(t), M, G);
            let w = sqrt(r.rates_rad_s.iter().map(|v| v * v).sum::<f64>());
            let step = sqrt((0..4).map(|k| (r.quat[k] - prev.quat[k]).powi(2)).sum());
            assert!(step <= dt * (0.5 * w + 1.0), "t={t}: step {step}");
            chained = full_state_reference_after(&chained, &ms.sample(t), M, G);
            assert!(dot4(&chained.quat, &r.quat).abs() > 1.0 - 1e-12);
            prev = r;
        }
        // Yaw went from 0 to 6 rad: the stateless convention arrives near -identity-yaw(6),
        // the chained one agrees with it (same continuous path).
        assert!(dot4(&prev.quat, &chained.quat) > 1.0 - 1e-12);
    }

    #[test]
    fn sign_follows_the_previous_reference() {
        let s = Sample::at_rest([0.0; 3], 0.3);
        let r = full_state_reference(&s, M, G);
        let flipped = FlatRef {
            quat: r.quat.map(|v| -v),
            ..r
        };
        let next = full_state_reference_after(&flipped, &s, M, G);
        assert_eq!(next.quat, flipped.quat);
    }

    #[test]
    fn free_fall_guard() {
        let mut s = Sample::at_rest([0.0, 0.0, 5.0], 1.0);
        s.acc = [0.0, 0.0, -G];
        s.jerk = [1.0, 0.0, 0.0];
        s.yaw_rate = 0.2;
        let r = full_state_reference(&s, M, G);
        assert!(r.free_fall);
        close(format_args!("no thrust"), r.thrust_n, 0.0, 1e-15);
        let (sh, ch) = libm::sincos(0.5);
        assert_eq!(r.quat, [ch, 0.0, 0.0, sh]);
        assert_eq!(r.rates_rad_s, [0.0, 0.0, 0.2]);
        assert!(r.quat.iter().chain(&r.rates_rad_s).all(|v| v.is_finite()));
        // With a previous reference: its attitude is held, no rates.
        let mut tilted = Sample::at_rest([0.0; 3], 0.0);
        tilted.acc = [3.0, -2.0, 1.0];
        let prev = full_state_reference(&tilted, M, G);
        let held = full_state_reference_after(&prev, &s, M, G);
        assert!(held.free_fall);
        assert_eq!(held.quat, prev.quat);
        assert_eq!(held.rates_rad_s, [0.0; 3]);
    }
}
