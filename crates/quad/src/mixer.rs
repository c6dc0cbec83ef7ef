//! The Crazyflie's X-configuration mixer: four motor thrusts to collective thrust and body
//! torques ([`Mixer::wrench`]) and back ([`Mixer::allocate`], and with motor limits
//! [`Mixer::allocate_saturated`]).
//!
//! ## Geometry and signs
//! Body frame x forward, y left, z up. The motors sit on the diagonals at `arm = 0.046 m` from
//! the centre, so each is `l = arm cos 45 deg = 0.03253 m` from both the x and the y axis:
//!
//! | motor | position (x, y) | spin (seen from above) | yaw torque on the body |
//! |---|---|---|---|
//! | M1 front-right | (+l, -l) | CCW | `-k f1` |
//! | M2 rear-right | (-l, -l) | CW | `+k f2` |
//! | M3 rear-left | (-l, +l) | CCW | `-k f3` |
//! | M4 front-left | (+l, +l) | CW | `+k f4` |
//!
//! A thrust `f` along body z at `r = (x, y, 0)` gives the torque `r x (0, 0, f) = (y f, -x f, 0)`.
//! A propeller spinning counter-clockwise seen from above (angular velocity along +z) is driven
//! by a motor torque along +z; its reaction on the airframe is along -z, and in steady rotation
//! it equals the aerodynamic drag torque `k f` (`k` = thrust-to-torque ratio, 0.006993 m for the
//! 2.1+ propellers). Hence
//!
//! ```text
//!   T     =      f1 + f2 + f3 + f4
//!   tau_x = l (-f1 - f2 + f3 + f4)      (left side up: positive roll)
//!   tau_y = l (-f1 + f2 + f3 - f4)      (nose up: negative pitch about +y)
//!   tau_z = k (-f1 + f2 - f3 + f4)      (CW props M2, M4 turn the body CCW)
//! ```
//!
//! which is exactly the force-torque mixer of the firmware (`power_distribution_quadrotor.c`:
//! `m1 = T/4 - roll - pitch - yaw`, `m2 = T/4 - roll + pitch + yaw`, `m3 = T/4 + roll + pitch -
//! yaw`, `m4 = T/4 + roll - pitch + yaw` with `roll = tau_x / (4 l)`, `pitch = tau_y / (4 l)`,
//! `yaw = tau_z / (4 k)`), and agrees with the legacy mixer where `controller_pid.c` negates the
//! yaw output before adding it to M1 and M3.
//!
//! ## Saturation priority
//! [`Mixer::allocate_saturated`] keeps, in this order:
//! 1. **roll and pitch torque**: if their motor differences alone do not fit into
//!    `[f_min, f_max]`, both are scaled down by the same factor (the direction of the tilt
//!    torque is kept);
//! 2. **yaw torque**: scaled by the largest factor in `[0, 1]` for which the differences still fit;
//! 3. **collective thrust**: shifted (all motors by the same amount) into the range that is left,
//!    as the firmware does when it lowers all motors to keep the attitude.

use crate::Vehicle;

/// `cos(45 deg)`.
const COS_45: f64 = core::f64::consts::FRAC_1_SQRT_2;

/// Collective thrust and body torques.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Collective thrust along body z in N.
    pub thrust_n: f64,
    /// Body torques (x, y, z) in N m.
    pub torque_n_m: [f64; 3],
}

/// The result of a saturated allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation {
    /// Motor thrusts M1..M4 in N, each in `[thrust_min_n, thrust_max_n]`.
    pub thrusts_n: [f64; 4],
    /// Factor applied to the roll and pitch torques (1 when they fit).
    pub tilt_scale: f64,
    /// Factor applied to the yaw torque (1 when it fits).
    pub yaw_scale: f64,
    /// Whether any limit changed the requested wrench.
    pub saturated: bool,
}

/// The X-configuration mixer with per-motor thrust limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mixer {
    /// Distance of each motor from the x and from the y axis in m (`arm cos 45 deg`).
    pub arm_per_axis_m: f64,
    /// Yaw torque per unit thrust of one propeller in m.
    pub thrust_to_torque_m: f64,
    /// Lowest thrust of one motor in N.
    pub thrust_min_n: f64,
    /// Highest thrust of one motor in N.
    pub thrust_max_n: f64,
}

/// Yaw sign of each motor: -1 for the CCW propellers M1 and M3, +1 for the CW M2 and M4.
pub const YAW_SIGN: [f64; 4] = [-1.0, 1.0, -1.0, 1.0];
/// Roll sign of each motor (sign of its y position).
pub const ROLL_SIGN: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];
/// Pitch sign of each motor (minus the sign of its x position).
pub const PITCH_SIGN: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];

impl Mixer {
    /// The mixer of `v`: arm at 45 degrees, per-motor limits a quarter of the collective ones.
    pub fn of(v: &Vehicle) -> Self {
        Self {
            arm_per_axis_m: v.arm_m * COS_45,
            thrust_to_torque_m: v.thrust_to_torque_m,
            thrust_min_n: 0.25 * v.thrust_min_n,
            thrust_max_n: 0.25 * v.thrust_max_n,
        }
    }

    /// Collective thrust and torques of the motor thrusts `f` (M1..M4, N).
    pub fn wrench(&self, f: &[f64; 4]) -> Wrench {
        let (l, k) = (self.arm_per_axis_m, self.thrust_to_torque_m);
        let mut w = Wrench::default();
        for i in 0..4 {
            w.thrust_n += f[i];
            w.torque_n_m[0] += l * ROLL_SIGN[i] * f[i];
            w.torque_n_m[1] += l * PITCH_SIGN[i] * f[i];
            w.torque_n_m[2] += k * YAW_SIGN[i] * f[i];
        }
        w
    }

    /// The exact inverse of [`Mixer::wrench`], without limits.
    pub fn allocate(&self, w: &Wrench) -> [f64; 4] {
        let d = self.differences(w, 1.0, 1.0);
        d.map(|di| 0.25 * w.thrust_n + di)
    }

    /// Motor differences (deviations from `T / 4`) for scaled tilt and yaw torques.
    fn differences(&self, w: &Wrench, tilt: f64, yaw: f64) -> [f64; 4] {
        let r = 0.25 * tilt * w.torque_n_m[0] / self.arm_per_axis_m;
        let p = 0.25 * tilt * w.torque_n_m[1] / self.arm_per_axis_m;
        let y = 0.25 * yaw * w.torque_n_m[2] / self.thrust_to_torque_m;
        core::array::from_fn(|i| ROLL_SIGN[i] * r + PITCH_SIGN[i] * p + YAW_SIGN[i] * y)
    }

    /// The motor thrusts closest to `w` within the per-motor limits, with the priority of the
    /// module docs (roll/pitch torque, then yaw torque, then collective thrust). A non-finite
    /// request gives all motors at `thrust_min_n` (motors off), marked saturated.
    pub fn allocate_saturated(&self, w: &Wrench) -> Allocation {
        let (lo, hi) = (self.thrust_min_n, self.thrust_max_n);
        let room = (hi - lo).max(0.0);
        let finite = w.thrust_n.is_finite() && w.torque_n_m.iter().all(|v| v.is_finite());
        if !finite {
            return Allocation {
                thrusts_n: [lo; 4],
                tilt_scale: 0.0,
                yaw_scale: 0.0,
                saturated: true,
            };
        }
        let span = |d: &[f64; 4]| {
            let mx = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mn = d.iter().copied().fold(f64::INFINITY, f64::min);
            mx - mn
        };
        // 1. Roll and pitch alone.
        let tilt_only = self.differences(w, 1.0, 0.0);
        let s_tilt = span(&tilt_only);
        let tilt_scale = if s_tilt > room { room / s_tilt } else { 1.0 };
        // 2. The largest yaw factor that fits: the span is convex in the factor, and fits at 0,
        // so the feasible factors are an interval [0, s*]; bisection finds s* to 2^-40.
        let yaw_scale = if span(&self.differences(w, tilt_scale, 1.0)) <= room {
            1.0
        } else {
            let (mut a, mut b) = (0.0, 1.0);
            for _ in 0..40 {
                let m = 0.5 * (a + b);
                if span(&self.differences(w, tilt_scale, m)) <= room {
                    a = m;
                } else {
                    b = m;
                }
            }
            a
        };
        // 3. Collective thrust into the room left.
        let d = self.differences(w, tilt_scale, yaw_scale);
        let dmax = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let want = 0.25 * w.thrust_n;
        let c_lo = lo - dmin;
        let c_hi = hi - dmax;
        let c = if c_lo > c_hi {
            0.5 * (c_lo + c_hi)
        } else {
            want.clamp(c_lo, c_hi)
        };
        let thrusts_n = d.map(|di| (c + di).clamp(lo, hi));
        Allocation {
            thrusts_n,
            tilt_scale,
            yaw_scale,
            saturated: tilt_scale < 1.0 || yaw_scale < 1.0 || c != want,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cf() -> Mixer {
        Mixer::of(&Vehicle::CF21_BARE)
    }

    #[test]
    fn geometry_of_the_cf21() {
        let m = cf();
        // 0.046 cos 45 = 0.0325269 m (CRAZYFLIE.md: 0.0325 m per axis).
        assert!((m.arm_per_axis_m - 0.032527).abs() < 1e-6);
        assert!((m.thrust_max_n - 0.12).abs() < 1e-15);
    }

    #[test]
    fn single_motor_signs() {
        let m = cf();
        let e = |i: usize| {
            let mut f = [0.0; 4];
            f[i] = 1.0;
            m.wrench(&f)
        };
        // M1 front-right: right side up (negative roll), nose up (negative pitch), CCW prop:
        // negative yaw torque.
        let w1 = e(0);
        assert!(w1.torque_n_m[0] < 0.0 && w1.torque_n_m[1] < 0.0 && w1.torque_n_m[2] < 0.0);
        // M2 rear-right: negative roll, nose down (positive pitch), CW prop: positive yaw.
        let w2 = e(1);
        assert!(w2.torque_n_m[0] < 0.0 && w2.torque_n_m[1] > 0.0 && w2.torque_n_m[2] > 0.0);
        let w3 = e(2);
        assert!(w3.torque_n_m[0] > 0.0 && w3.torque_n_m[1] > 0.0 && w3.torque_n_m[2] < 0.0);
        let w4 = e(3);
        assert!(w4.torque_n_m[0] > 0.0 && w4.torque_n_m[1] < 0.0 && w4.torque_n_m[2] > 0.0);
        assert_eq!(w1.thrust_n, 1.0);
    }

    #[test]
    fn inverse_round_trip() {
        let m = cf();
        let w = Wrench {
            thrust_n: 0.3,
            torque_n_m: [1.2e-3, -0.8e-3, 2.0e-4],
        };
        let f = m.allocate(&w);
        let back = m.wrench(&f);
        // Linear maps of values ~0.3 and ~1e-3: rounding ~1e-17.
        assert!((back.thrust_n - w.thrust_n).abs() < 1e-15);
        for i in 0..3 {
            assert!((back.torque_n_m[i] - w.torque_n_m[i]).abs() < 1e-17);
        }
        let f2 = [0.05, 0.07, 0.09, 0.06];
        let f3 = m.allocate(&m.wrench(&f2));
        for i in 0..4 {
            assert!((f3[i] - f2[i]).abs() < 1e-15);
        }
        // Within limits the saturated allocation is the exact one.
        let a = m.allocate_saturated(&w);
        assert!(!a.saturated);
        for i in 0..4 {
            assert!((a.thrusts_n[i] - f[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn saturation_keeps_tilt_then_yaw_then_thrust() {
        let m = cf();
        // Full thrust and a roll torque: thrust gives way, roll is kept exactly.
        let w = Wrench {
            thrust_n: 0.48,
            torque_n_m: [2.0e-3, 0.0, 0.0],
        };
        let a = m.allocate_saturated(&w);
        let got = m.wrench(&a.thrusts_n);
        assert!(a.saturated && a.tilt_scale == 1.0 && a.yaw_scale == 1.0);
        assert!((got.torque_n_m[0] - 2.0e-3).abs() < 1e-15);
        assert!(got.thrust_n < 0.48);
        assert!(a.thrusts_n.iter().all(|f| (0.0..=0.12).contains(f)));
        // Roll plus a large yaw torque: roll kept, yaw reduced until it fits.
        let w = Wrench {
            thrust_n: 0.24,
            torque_n_m: [6.0e-3, 0.0, 1.0e-3],
        };
        let a = m.allocate_saturated(&w);
        let got = m.wrench(&a.thrusts_n);
        assert!(a.tilt_scale == 1.0 && a.yaw_scale < 1.0 && a.yaw_scale > 0.0);
        assert!((got.torque_n_m[0] - 6.0e-3).abs() < 1e-12);
        assert!((got.torque_n_m[2] - a.yaw_scale * 1.0e-3).abs() < 1e-12);
        // An impossible roll torque: scaled, direction kept; yaw only as far as it fits (here
        // it moves M1 and M3, the pair that sets the span, together, so part of it stays).
        let w = Wrench {
            thrust_n: 0.24,
            torque_n_m: [2.0e-2, 1.0e-2, 1.0e-3],
        };
        let a = m.allocate_saturated(&w);
        let got = m.wrench(&a.thrusts_n);
        assert!(a.tilt_scale < 1.0 && (0.0..=1.0).contains(&a.yaw_scale));
        assert!((got.torque_n_m[0] / got.torque_n_m[1] - 2.0).abs() < 1e-9);
        assert!(a.thrusts_n.iter().all(|f| (0.0..=0.12).contains(f)));
        // Not finite: motors off.
        let a = m.allocate_saturated(&Wrench {
            thrust_n: f64::NAN,
            torque_n_m: [0.0; 3],
        });
        assert_eq!(a.thrusts_n, [0.0; 4]);
    }
}
