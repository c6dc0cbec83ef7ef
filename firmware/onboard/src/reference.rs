//! What the onboard controller tracks, in `f32`.
//!
//! A [`Reference`] gives a [`StageRef`] (position, velocity, yaw) at any time. The stage
//! references of a solve at `t` are the samples at `t + j dt`, `j = 0..=N`, exactly as in
//! BENCHMARK.md: `yref = [p, q(yaw), v, m g, 0, 0, 0]`.
//!
//! - [`Hover`] and [`Helix`]: the reference problem's two scenarios (`Helix` is
//!   `nanompc_traj::Helix::REFERENCE` evaluated in `f32`).
//! - [`Extrapolated`]: a single setpoint (position, velocity, acceleration, yaw, as the firmware's
//!   commander sends them) extended over the horizon at constant acceleration.
//! - [`Piecewise`]: an uploaded trajectory of [`Poly4d`] pieces (the firmware's layout: four
//!   degree-7 polynomials in local time, x, y, z, yaw, then the duration).

/// One sample of a reference (world frame, z up).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageRef {
    /// Position in m.
    pub pos: [f32; 3],
    /// Velocity in m/s.
    pub vel: [f32; 3],
    /// Yaw in rad.
    pub yaw_rad: f32,
}

/// A time-parametrised reference in `f32`.
pub trait Reference {
    /// The reference at time `t_s`.
    fn sample(&self, t_s: f32) -> StageRef;
}

/// Holding a position and yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hover {
    /// Position in m.
    pub pos: [f32; 3],
    /// Yaw in rad.
    pub yaw_rad: f32,
}

impl Hover {
    /// The reference problem's hover point, (0, 0, 1) m.
    pub const REFERENCE: Hover = Hover {
        pos: [0.0, 0.0, 1.0],
        yaw_rad: 0.0,
    };
}

impl Reference for Hover {
    fn sample(&self, _t_s: f32) -> StageRef {
        StageRef {
            pos: self.pos,
            vel: [0.0; 3],
            yaw_rad: self.yaw_rad,
        }
    }
}

/// An ascending helix about the z axis, `p(t) = (cx + r cos wt, cy + r sin wt, z0 + climb t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Helix {
    /// Centre (x, y) in m.
    pub centre: [f32; 2],
    /// Radius in m.
    pub radius_m: f32,
    /// Angular rate `2 pi / period` in rad/s.
    pub omega_rad_s: f32,
    /// Height at t = 0 in m.
    pub z0_m: f32,
    /// Climb rate in m/s.
    pub climb_m_s: f32,
}

impl Helix {
    /// `nanompc_traj::Helix::REFERENCE` (radius 1 m, period 6 s, from 1 m at 0.1 m/s), with every
    /// constant folded to `f32` at compile time.
    pub const REFERENCE: Helix = {
        let h = nanompc_traj::Helix::REFERENCE;
        Helix {
            centre: [h.centre[0] as f32, h.centre[1] as f32],
            radius_m: h.radius_m as f32,
            omega_rad_s: (2.0 * core::f64::consts::PI / h.period_s) as f32,
            z0_m: h.z0_m as f32,
            climb_m_s: h.climb_m_s as f32,
        }
    };
}

impl Reference for Helix {
    fn sample(&self, t_s: f32) -> StageRef {
        let a = self.omega_rad_s * t_s;
        let (s, c) = (libm::sinf(a), libm::cosf(a));
        let (r, w) = (self.radius_m, self.omega_rad_s);
        StageRef {
            pos: [
                self.centre[0] + r * c,
                self.centre[1] + r * s,
                self.z0_m + self.climb_m_s * t_s,
            ],
            vel: [-r * w * s, r * w * c, self.climb_m_s],
            yaw_rad: 0.0,
        }
    }
}

/// A setpoint at time `t0_s` extended over the horizon at constant acceleration:
/// `p(t) = p0 + v0 tau + a0 tau^2 / 2`, `v(t) = v0 + a0 tau`, `tau = t - t0` (clamped at 0 and at
/// `horizon_s`, past which the reference holds).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Extrapolated {
    /// Time of the setpoint in s.
    pub t0_s: f32,
    /// Position in m.
    pub pos: [f32; 3],
    /// Velocity in m/s.
    pub vel: [f32; 3],
    /// Acceleration in m/s^2.
    pub acc: [f32; 3],
    /// Yaw in rad.
    pub yaw_rad: f32,
    /// Longest extrapolation in s.
    pub horizon_s: f32,
}

impl Reference for Extrapolated {
    fn sample(&self, t_s: f32) -> StageRef {
        let tau = (t_s - self.t0_s).max(0.0).min(self.horizon_s);
        let mut r = StageRef {
            yaw_rad: self.yaw_rad,
            ..StageRef::default()
        };
        for i in 0..3 {
            r.pos[i] = self.pos[i] + (self.vel[i] + 0.5 * self.acc[i] * tau) * tau;
            r.vel[i] = self.vel[i] + self.acc[i] * tau;
        }
        r
    }
}

/// One piece of a trajectory in the firmware's layout (`struct poly4d`: `float p[4][8]` with
/// coefficients in ascending order for x, y, z, yaw in local time, then `float duration`;
/// 132 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Poly4d {
    /// Coefficients: `p[axis][k]` multiplies `tau^k`; axes x, y, z [m] and yaw [rad].
    pub p: [[f32; 8]; 4],
    /// Length of the piece in s.
    pub duration: f32,
}

impl Poly4d {
    /// Value and first derivative of axis `axis` at local time `tau` (Horner).
    pub fn eval(&self, axis: usize, tau: f32) -> (f32, f32) {
        let c = &self.p[axis];
        let mut v = c[7];
        let mut d = 0.0;
        for k in (0..7).rev() {
            d = d * tau + v;
            v = v * tau + c[k];
        }
        (v, d)
    }
}

/// A trajectory of consecutive pieces starting at `t_start_s`; before the start it holds the
/// first point, after the end the last point at rest.
#[derive(Clone, Copy, Debug)]
pub struct Piecewise<'a> {
    /// The pieces, in order.
    pub pieces: &'a [Poly4d],
    /// Start time in s.
    pub t_start_s: f32,
}

impl Piecewise<'_> {
    /// Total duration in s.
    pub fn duration_s(&self) -> f32 {
        self.pieces.iter().map(|p| p.duration).sum()
    }
}

impl Reference for Piecewise<'_> {
    fn sample(&self, t_s: f32) -> StageRef {
        let Some(last) = self.pieces.last() else {
            return StageRef::default();
        };
        let mut tau = (t_s - self.t_start_s).max(0.0);
        let mut piece = last;
        let mut hold = true;
        for p in self.pieces {
            if tau <= p.duration {
                piece = p;
                hold = false;
                break;
            }
            tau -= p.duration;
        }
        if hold {
            tau = last.duration;
        }
        let mut r = StageRef::default();
        for i in 0..3 {
            let (v, d) = piece.eval(i, tau);
            r.pos[i] = v;
            r.vel[i] = if hold { 0.0 } else { d };
        }
        r.yaw_rad = piece.eval(3, tau).0;
        r
    }
}

/// The attitude part of a stage reference: yaw about z, `q = [cos(yaw/2), 0, 0, sin(yaw/2)]`.
/// Yaw zero (the reference problem) is exact and costs nothing; otherwise [`sin_cos_f32`] (no
/// libm, no `f64`).
#[inline]
pub fn yaw_quaternion(yaw_rad: f32) -> [f32; 4] {
    if yaw_rad == 0.0 {
        [1.0, 0.0, 0.0, 0.0]
    } else {
        let (s, c) = sin_cos_f32(0.5 * yaw_rad);
        [c, 0.0, 0.0, s]
    }
}

/// `(sin x, cos x)` in `f32` arithmetic only: `x` reduced to `[-pi, pi]`, then by symmetry to
/// `[-pi/2, pi/2]`, where Taylor polynomials of degree 11 (sin) and 12 (cos) are accurate to
/// 4e-8 and 7e-9, below `f32` rounding. About 40 instructions on a Cortex-M4F, where libm's
/// `sinf`/`cosf` compute in `f64` (software) with a large-argument reduction (8 KB of flash).
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    use core::f32::consts::{FRAC_PI_2, PI, TAU};
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    // Round-to-nearest multiple of 2 pi without libm.
    let k = x / TAU;
    let k = if k >= 0.0 {
        (k + 0.5) as i32 as f32
    } else {
        (k - 0.5) as i32 as f32
    };
    let mut r = x - k * TAU;
    r = r.clamp(-PI, PI);
    // sin(pi - r) = sin r, cos(pi - r) = -cos r.
    let (r, flip) = if r > FRAC_PI_2 {
        (PI - r, true)
    } else if r < -FRAC_PI_2 {
        (-PI - r, true)
    } else {
        (r, false)
    };
    let r2 = r * r;
    let s = r
        * (1.0
            + r2 * (-1.0 / 6.0
                + r2 * (1.0 / 120.0
                    + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0 + r2 * (-1.0 / 39_916_800.0))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0 + r2 * (1.0 / 479_001_600.0))))));
    (s, if flip { -c } else { c })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helix_f32_matches_the_traj_crate_f64() {
        use nanompc_traj::Trajectory;
        for k in 0..=210 {
            let t = k as f32 * 0.1;
            let a = Helix::REFERENCE.sample(t);
            let b = nanompc_traj::Helix::REFERENCE.sample(t as f64);
            for i in 0..3 {
                // f32 rounding of w t (up to 22 rad) and of the products: a few 1e-6.
                assert!((a.pos[i] as f64 - b.pos[i]).abs() < 1e-5, "t {t} pos {i}");
                assert!((a.vel[i] as f64 - b.vel[i]).abs() < 1e-5, "t {t} vel {i}");
            }
        }
    }

    #[test]
    fn extrapolated_setpoint_is_constant_acceleration() {
        let e = Extrapolated {
            t0_s: 2.0,
            pos: [1.0, 2.0, 3.0],
            vel: [0.5, 0.0, -1.0],
            acc: [0.0, 2.0, 0.0],
            yaw_rad: 0.3,
            horizon_s: 1.0,
        };
        let r = e.sample(2.5);
        assert_eq!(r.pos, [1.25, 2.25, 2.5]);
        assert_eq!(r.vel, [0.5, 1.0, -1.0]);
        assert_eq!(r.yaw_rad, 0.3);
        // Before the setpoint's time: the setpoint itself; past the horizon: held.
        assert_eq!(e.sample(1.0).pos, e.pos);
        assert_eq!(e.sample(10.0), e.sample(3.0));
    }

    #[test]
    fn piecewise_polynomial_value_derivative_and_hold() {
        // x = 1 + 2 tau + 3 tau^2 over 1 s, then x = 6 + 8 tau over 0.5 s (continuous at 1 s).
        let mut a = Poly4d::default();
        a.p[0][..3].copy_from_slice(&[1.0, 2.0, 3.0]);
        a.p[2][0] = 1.0;
        a.duration = 1.0;
        let mut b = Poly4d::default();
        b.p[0][..2].copy_from_slice(&[6.0, 8.0]);
        b.p[2][0] = 1.0;
        b.p[3][0] = 0.5;
        b.duration = 0.5;
        let pieces = [a, b];
        let tr = Piecewise {
            pieces: &pieces,
            t_start_s: 10.0,
        };
        assert_eq!(tr.duration_s(), 1.5);
        let s = tr.sample(10.5);
        assert_eq!(s.pos, [1.0 + 1.0 + 0.75, 0.0, 1.0]);
        assert_eq!(s.vel[0], 2.0 + 3.0);
        let s = tr.sample(11.25);
        assert_eq!(s.pos[0], 8.0);
        assert_eq!(s.vel[0], 8.0);
        assert_eq!(s.yaw_rad, 0.5);
        // Before the start: the first point; after the end: the last point at rest.
        assert_eq!(tr.sample(0.0).pos[0], 1.0);
        let end = tr.sample(20.0);
        assert_eq!(end.pos[0], 10.0);
        assert_eq!(end.vel, [0.0; 3]);
        assert_eq!(core::mem::size_of::<Poly4d>(), 132);
    }

    #[test]
    fn sin_cos_f32_matches_f64_over_many_turns() {
        let mut worst = 0.0f64;
        for k in -4000..=4000 {
            let x = k as f32 * 0.00731; // about -29 .. 29 rad
            let (s, c) = sin_cos_f32(x);
            let (sx, cx) = ((x as f64).sin(), (x as f64).cos());
            worst = worst.max((s as f64 - sx).abs()).max((c as f64 - cx).abs());
        }
        // Argument reduction in f32 (x up to 29 rad: ulp 2e-6) dominates.
        assert!(worst < 4e-6, "{worst}");
        assert!(sin_cos_f32(f32::NAN).0.is_nan());
    }

    #[test]
    fn yaw_quaternion_is_unit_and_exact_at_zero() {
        assert_eq!(yaw_quaternion(0.0), [1.0, 0.0, 0.0, 0.0]);
        let q = yaw_quaternion(core::f32::consts::FRAC_PI_2);
        assert!((q[0] - core::f32::consts::FRAC_1_SQRT_2).abs() < 1e-7);
        assert!((q[3] - core::f32::consts::FRAC_1_SQRT_2).abs() < 1e-7);
    }
}
