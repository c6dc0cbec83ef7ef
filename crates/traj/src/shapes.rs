//! Analytic shapes: hover point, helix, circle, figure-8. Yaw is held (zero for the moving shapes).

use crate::{RampIn, Sample, Trajectory};
use core::f64::consts::PI;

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
        Sample::at_rest(self.pos, self.yaw)
    }

    fn duration_s(&self) -> Option<f64> {
        Some(0.0)
    }
}

/// Seconds of the smooth start ([`RampIn`]) of [`Helix::fast`] and [`Figure8::fast`].
pub const FAST_RAMP_S: f64 = 4.0;

/// An ascending helix around the z axis:
/// `p(t) = (cx + r cos(w t), cy + r sin(w t), z0 + climb t)`, `w = 2 pi / period`.
///
/// Peak lateral (horizontal) acceleration `r w^2`, speed `sqrt((r w)^2 + climb^2)`.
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

impl Default for Helix {
    fn default() -> Self {
        Self::REFERENCE
    }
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

    /// The fast helix: radius 1 m, period 2.1 s, from 1 m at 0.1 m/s. Peak lateral acceleration
    /// `(2 pi / 2.1)^2 = 8.952 m/s^2` (0.91 g), speed 2.99 m/s; the total specific force
    /// `sqrt(8.952^2 + 9.81^2) = 13.28 m/s^2` needs 0.359 N on the 27 g vehicle (0.6 N maximum).
    pub const FAST: Helix = Helix {
        centre: [0.0, 0.0],
        radius_m: 1.0,
        period_s: 2.1,
        z0_m: 1.0,
        climb_m_s: 0.1,
    };

    /// Peak lateral acceleration of [`Helix::FAST`] in m/s^2 (its steady value, never exceeded
    /// during the ramp of [`Helix::fast`]).
    pub const FAST_PEAK_LATERAL_ACC_M_S2: f64 = 8.952;

    /// [`Helix::FAST`] started from rest at `(1, 0, 1)` m: its phase speed rises smoothly over
    /// [`FAST_RAMP_S`] = 4 s ([`RampIn`]), then it runs at full speed (2 s behind `FAST`).
    pub fn fast() -> RampIn<Helix> {
        RampIn::new(Self::FAST, FAST_RAMP_S)
    }

    /// Angular rate in rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        2.0 * PI / self.period_s
    }

    /// Peak horizontal acceleration `r w^2` in m/s^2.
    pub fn peak_lateral_acc_m_s2(&self) -> f64 {
        self.radius_m * self.omega_rad_s() * self.omega_rad_s()
    }
}

impl Trajectory for Helix {
    fn sample(&self, t: f64) -> Sample {
        let w = 2.0 * PI / self.period_s;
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

/// A horizontal circle at a fixed height:
/// `p(t) = (cx + r cos(w t), cy + r sin(w t), height)`, `w = 2 pi / period`, counter-clockwise.
/// Peak lateral acceleration `r w^2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre (x, y) in m.
    pub centre: [f64; 2],
    /// Radius in m.
    pub radius_m: f64,
    /// Time per revolution in s.
    pub period_s: f64,
    /// Height in m.
    pub height_m: f64,
}

impl Default for Circle {
    /// Radius 1 m about the origin at 1 m, period 6 s (the reference helix without the climb).
    fn default() -> Self {
        Self {
            centre: [0.0, 0.0],
            radius_m: 1.0,
            period_s: 6.0,
            height_m: 1.0,
        }
    }
}

impl Circle {
    fn helix(&self) -> Helix {
        Helix {
            centre: self.centre,
            radius_m: self.radius_m,
            period_s: self.period_s,
            z0_m: self.height_m,
            climb_m_s: 0.0,
        }
    }

    /// Peak horizontal acceleration `r w^2` in m/s^2.
    pub fn peak_lateral_acc_m_s2(&self) -> f64 {
        self.helix().peak_lateral_acc_m_s2()
    }
}

impl Trajectory for Circle {
    fn sample(&self, t: f64) -> Sample {
        self.helix().sample(t)
    }
}

/// A horizontal figure-8 at a fixed height:
/// `p(t) = (cx + ax sin(w t), cy + ay sin(2 w t), height)`, `w = 2 pi / period`
/// (`ay = ax / 2` is the classic shape `x = a sin(w t), y = a sin(2 w t) / 2`).
///
/// Lateral acceleration squared: `w^4 (ax^2 s + 64 ay^2 s (1 - s))` with `s = sin^2(w t)`;
/// [`Figure8::peak_lateral_acc_m_s2`] maximises it in closed form
/// (for `ay = ax / 2`: `2.125 ax w^2`, at `s = 17/32`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figure8 {
    /// Centre (x, y) in m (the crossing point, where the figure starts).
    pub centre: [f64; 2],
    /// Half-width along x in m.
    pub amp_x_m: f64,
    /// Half-height along y in m.
    pub amp_y_m: f64,
    /// Time per figure in s.
    pub period_s: f64,
    /// Height in m.
    pub height_m: f64,
}

impl Default for Figure8 {
    /// 2 m by 1 m about the origin at 1 m, period 8 s (peak lateral acceleration 1.31 m/s^2).
    fn default() -> Self {
        Self {
            centre: [0.0, 0.0],
            amp_x_m: 1.0,
            amp_y_m: 0.5,
            period_s: 8.0,
            height_m: 1.0,
        }
    }
}

impl Figure8 {
    /// The fast figure-8: 2 m by 1 m (ax = 1 m, ay = 0.5 m) at 1 m, period 3.05 s. Peak lateral
    /// acceleration `2.125 (2 pi / 3.05)^2 = 9.018 m/s^2` (0.92 g), peak speed 2.91 m/s; the total
    /// specific force 13.33 m/s^2 needs 0.36 N on the 27 g vehicle (0.6 N maximum).
    pub const FAST: Figure8 = Figure8 {
        centre: [0.0, 0.0],
        amp_x_m: 1.0,
        amp_y_m: 0.5,
        period_s: 3.05,
        height_m: 1.0,
    };

    /// Peak lateral acceleration of [`Figure8::FAST`] in m/s^2 (its steady value, never exceeded
    /// during the ramp of [`Figure8::fast`]).
    pub const FAST_PEAK_LATERAL_ACC_M_S2: f64 = 9.018;

    /// [`Figure8::FAST`] started from rest at `(0, 0, 1)` m: its phase speed rises smoothly over
    /// [`FAST_RAMP_S`] = 4 s ([`RampIn`]), then it runs at full speed (2 s behind `FAST`).
    pub fn fast() -> RampIn<Figure8> {
        RampIn::new(Self::FAST, FAST_RAMP_S)
    }

    /// Angular rate in rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        2.0 * PI / self.period_s
    }

    /// Peak horizontal acceleration in m/s^2 (closed form, see the type's docs).
    pub fn peak_lateral_acc_m_s2(&self) -> f64 {
        let (ax2, ay2) = (self.amp_x_m * self.amp_x_m, self.amp_y_m * self.amp_y_m);
        let f = |s: f64| ax2 * s + 64.0 * ay2 * s * (1.0 - s);
        let s_star = if ay2 > 0.0 {
            ((ax2 + 64.0 * ay2) / (128.0 * ay2)).min(1.0)
        } else {
            1.0
        };
        let w2 = self.omega_rad_s() * self.omega_rad_s();
        w2 * libm::sqrt(f(s_star))
    }
}

impl Trajectory for Figure8 {
    fn sample(&self, t: f64) -> Sample {
        let w = self.omega_rad_s();
        let (s1, c1) = (libm::sin(w * t), libm::cos(w * t));
        let (s2, c2) = (libm::sin(2.0 * w * t), libm::cos(2.0 * w * t));
        let (ax, ay) = (self.amp_x_m, self.amp_y_m);
        let v = 2.0 * w;
        let (w2, w3, w4) = (w * w, w * w * w, w * w * w * w);
        let (v2, v3, v4) = (v * v, v * v * v, v * v * v * v);
        Sample {
            pos: [
                self.centre[0] + ax * s1,
                self.centre[1] + ay * s2,
                self.height_m,
            ],
            vel: [ax * w * c1, ay * v * c2, 0.0],
            acc: [-ax * w2 * s1, -ay * v2 * s2, 0.0],
            jerk: [-ax * w3 * c1, -ay * v3 * c2, 0.0],
            snap: [ax * w4 * s1, ay * v4 * s2, 0.0],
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

    #[test]
    fn closed_form_peaks_match_the_documented_constants() {
        let h = Helix::FAST.peak_lateral_acc_m_s2();
        assert!((h - Helix::FAST_PEAK_LATERAL_ACC_M_S2).abs() < 5e-4, "{h}");
        let f = Figure8::FAST.peak_lateral_acc_m_s2();
        assert!(
            (f - Figure8::FAST_PEAK_LATERAL_ACC_M_S2).abs() < 5e-4,
            "{f}"
        );
        // The closed form against a dense search over one period (grid 1e-5 of the period:
        // the peak is flat, so the grid costs < 1e-6 relative).
        let fig = Figure8::FAST;
        let n = 100_000;
        let dense = (0..n)
            .map(|i| {
                let a = fig.sample(fig.period_s * i as f64 / n as f64).acc;
                libm::hypot(a[0], a[1])
            })
            .fold(0.0f64, f64::max);
        assert!((dense - f).abs() < 1e-5 * f, "{dense} vs {f}");
    }
}
