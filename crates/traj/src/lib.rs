//! # nanompc-traj: reference trajectories
//!
//! A [`Trajectory`] gives, at any time `t`, the reference position and its derivatives up to snap,
//! and yaw with its rate and acceleration ([`Sample`]): what differential flatness needs to build
//! a full-state reference. World frame, z up, SI units.

#![no_std]
#![warn(missing_docs)]

/// Position derivatives and yaw of a reference at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position in m.
    pub pos: [f64; 3],
    /// Velocity in m/s.
    pub vel: [f64; 3],
    /// Acceleration in m/s^2.
    pub acc: [f64; 3],
    /// Jerk in m/s^3.
    pub jerk: [f64; 3],
    /// Snap in m/s^4.
    pub snap: [f64; 3],
    /// Yaw in rad.
    pub yaw: f64,
    /// Yaw rate in rad/s.
    pub yaw_rate: f64,
    /// Yaw acceleration in rad/s^2.
    pub yaw_acc: f64,
}

/// A time-parametrised reference.
pub trait Trajectory {
    /// The reference at time `t` in s (any `t`: before the start and after the end it holds).
    fn sample(&self, t: f64) -> Sample;
}

/// Holding a fixed position and yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hover {
    /// The position in m.
    pub pos: [f64; 3],
    /// The yaw in rad.
    pub yaw: f64,
}

impl Trajectory for Hover {
    fn sample(&self, _t: f64) -> Sample {
        Sample {
            pos: self.pos,
            yaw: self.yaw,
            ..Sample::default()
        }
    }
}

/// An ascending helix around the z axis:
/// `p(t) = (cx + r cos(w t), cy + r sin(w t), z0 + climb t)`, `w = 2 pi / period`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Helix {
    /// Centre (x, y) in m.
    pub centre: [f64; 2],
    /// Radius in m.
    pub radius_m: f64,
    /// Time per revolution in s.
    pub period_s: f64,
    /// Height at t = 0 in m.
    pub z0_m: f64,
    /// Climb rate in m/s.
    pub climb_m_s: f64,
}

impl Helix {
    /// The reference problem's helix: radius 1 m about the origin, period 6 s, from 1 m at 0.1 m/s.
    pub const REFERENCE: Helix = Helix {
        centre: [0.0, 0.0],
        radius_m: 1.0,
        period_s: 6.0,
        z0_m: 1.0,
        climb_m_s: 0.1,
    };
}

impl Trajectory for Helix {
    fn sample(&self, t: f64) -> Sample {
        let w = 2.0 * core::f64::consts::PI / self.period_s;
        let (s, c) = (libm::sin(w * t), libm::cos(w * t));
        let r = self.radius_m;
        let (w2, w3, w4) = (w * w, w * w * w, w * w * w * w);
        Sample {
            pos: [
                self.centre[0] + r * c,
                self.centre[1] + r * s,
                self.z0_m + self.climb_m_s * t,
            ],
            vel: [-r * w * s, r * w * c, self.climb_m_s],
            acc: [-r * w2 * c, -r * w2 * s, 0.0],
            jerk: [r * w3 * s, -r * w3 * c, 0.0],
            snap: [r * w4 * c, r * w4 * s, 0.0],
            yaw: 0.0,
            yaw_rate: 0.0,
            yaw_acc: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helix_derivatives_match_finite_differences() {
        let h = Helix::REFERENCE;
        let dt = 1e-5;
        for &t in &[0.0, 1.3, 4.7] {
            let (a, b) = (h.sample(t - dt), h.sample(t + dt));
            let s = h.sample(t);
            for i in 0..3 {
                let pairs = [
                    (a.pos[i], b.pos[i], s.vel[i]),
                    (a.vel[i], b.vel[i], s.acc[i]),
                    (a.acc[i], b.acc[i], s.jerk[i]),
                    (a.jerk[i], b.jerk[i], s.snap[i]),
                ];
                for (lo, hi, d) in pairs {
                    // Central difference error ~ dt^2 |f'''| / 6 + eps/dt: below 1e-9 here.
                    assert!(((hi - lo) / (2.0 * dt) - d).abs() < 1e-8);
                }
            }
        }
        assert_eq!(h.sample(0.0).pos, [1.0, 0.0, 1.0]);
    }
}
