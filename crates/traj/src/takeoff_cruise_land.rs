//! Take off at A, cruise to B at a fixed altitude, land softly at B.

use crate::smoothstep::move_1d;
use crate::{Piece, PiecewisePoly, Sample, TrajError, Trajectory};

/// Take off vertically from ground point `a` to `cruise_m`, hover, fly straight to above `b`,
/// hover, land vertically at `b`, stay on the ground.
///
/// Every move is the minimum-snap rest-to-rest polynomial (crate docs), so the reference is
/// continuous up to jerk and touches down with zero velocity, acceleration and jerk.
///
/// The default (the paper's scenario, 20 s):
///
/// | t (s) | phase | peak speed, acceleration |
/// |---|---|---|
/// | 0 to 3 | take off from A = (0, 0, 0) to (0, 0, 1) m | 0.73 m/s, 0.83 m/s^2 |
/// | 3 to 5 | hover | |
/// | 5 to 12 | cruise to (2, 1, 1) m (2.24 m) | 0.70 m/s, 0.34 m/s^2 |
/// | 12 to 14 | hover | |
/// | 14 to 18 | land at B = (2, 1, 0) m | 0.55 m/s, 0.47 m/s^2 |
/// | 18 to 20 | on the ground at B | |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TakeoffCruiseLand {
    /// Take-off point A on the ground, m.
    pub a: [f64; 3],
    /// Landing point B on the ground, m.
    pub b: [f64; 3],
    /// Cruise altitude, m (above both `a` and `b`).
    pub cruise_m: f64,
    /// Climb time, s.
    pub takeoff_s: f64,
    /// Hover after the climb and before the descent, s each.
    pub hover_s: f64,
    /// Time from above A to above B, s.
    pub cruise_s: f64,
    /// Descent time, s.
    pub land_s: f64,
    /// Time on the ground at B after touchdown, s (counted in [`TakeoffCruiseLand::total_s`]).
    pub ground_s: f64,
    /// Heading throughout, rad.
    pub yaw: f64,
}

impl Default for TakeoffCruiseLand {
    fn default() -> Self {
        Self {
            a: [0.0, 0.0, 0.0],
            b: [2.0, 1.0, 0.0],
            cruise_m: 1.0,
            takeoff_s: 3.0,
            hover_s: 2.0,
            cruise_s: 7.0,
            land_s: 4.0,
            ground_s: 2.0,
            yaw: 0.0,
        }
    }
}

impl TakeoffCruiseLand {
    /// Checks the parameters: finite, moves with positive durations, holds non-negative, cruise
    /// altitude above both ground points. Error [`TrajError::BadParameter`] naming the field.
    pub fn validate(&self) -> Result<(), TrajError> {
        let bad = |name| Err(TrajError::BadParameter { name });
        if !self.a.iter().all(|v| v.is_finite()) {
            return bad("a");
        }
        if !self.b.iter().all(|v| v.is_finite()) {
            return bad("b");
        }
        if !(self.cruise_m.is_finite() && self.cruise_m > self.a[2] && self.cruise_m > self.b[2]) {
            return bad("cruise_m");
        }
        for (name, v, strict) in [
            ("takeoff_s", self.takeoff_s, true),
            ("cruise_s", self.cruise_s, true),
            ("land_s", self.land_s, true),
            ("hover_s", self.hover_s, false),
            ("ground_s", self.ground_s, false),
        ] {
            let ok = v.is_finite() && if strict { v > 0.0 } else { v >= 0.0 };
            if !ok {
                return bad(name);
            }
        }
        if !self.yaw.is_finite() {
            return bad("yaw");
        }
        Ok(())
    }

    /// Length of the run in s: the moves, both hovers and the time on the ground.
    pub fn total_s(&self) -> f64 {
        self.touchdown_s() + self.ground_s
    }

    /// Time of touchdown at B in s.
    pub fn touchdown_s(&self) -> f64 {
        self.takeoff_s + 2.0 * self.hover_s + self.cruise_s + self.land_s
    }

    /// `(start_s, from, to, duration_s)` of the five phases.
    fn phases(&self) -> [(f64, [f64; 3], [f64; 3], f64); 5] {
        let up_a = [self.a[0], self.a[1], self.cruise_m];
        let up_b = [self.b[0], self.b[1], self.cruise_m];
        let t1 = self.takeoff_s;
        let t2 = t1 + self.hover_s;
        let t3 = t2 + self.cruise_s;
        let t4 = t3 + self.hover_s;
        [
            (0.0, self.a, up_a, self.takeoff_s),
            (t1, up_a, up_a, self.hover_s),
            (t2, up_a, up_b, self.cruise_s),
            (t3, up_b, up_b, self.hover_s),
            (t4, up_b, self.b, self.land_s),
        ]
    }

    /// The same reference as piecewise polynomials (holds after touchdown).
    pub fn to_piecewise(&self) -> Result<PiecewisePoly, TrajError> {
        self.validate()?;
        let mut pieces = [Piece::hold([0.0; 3], 0.0, 0.0); 5];
        let mut n = 0;
        for (_, from, to, d) in self.phases() {
            if d > 0.0 {
                pieces[n] = Piece::rest_to_rest(from, self.yaw, to, self.yaw, d);
                n += 1;
            }
        }
        PiecewisePoly::from_pieces(&pieces[..n])
    }
}

impl Trajectory for TakeoffCruiseLand {
    fn sample(&self, t: f64) -> Sample {
        let phases = self.phases();
        let (start, from, to, d) = phases
            .iter()
            .rev()
            .find(|p| p.0 <= t)
            .copied()
            .unwrap_or((0.0, self.a, self.a, 0.0));
        let mut s = Sample::at_rest(from, self.yaw);
        for k in 0..3 {
            let m = move_1d(from[k], to[k], d, t - start);
            s.pos[k] = m[0];
            s.vel[k] = m[1];
            s.acc[k] = m[2];
            s.jerk[k] = m[3];
            s.snap[k] = m[4];
        }
        s
    }

    fn duration_s(&self) -> Option<f64> {
        Some(self.touchdown_s())
    }
}
