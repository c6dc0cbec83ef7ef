//! Altitude steps (the paper's step-response experiment).

use crate::smoothstep::move_1d;
use crate::{Piece, PiecewisePoly, Sample, TrajError, Trajectory};

/// Capacity of [`Steps`] in steps.
pub const MAX_STEPS: usize = 16;

/// One altitude change: from `at_s` the reference moves to `to_m` in `transition_s`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Step {
    /// When the move starts, s.
    pub at_s: f64,
    /// The new altitude, m.
    pub to_m: f64,
    /// Length of the move in s (0: a sharp step, discontinuous).
    pub transition_s: f64,
}

/// Altitude steps above a fixed `(x, y)` at a fixed yaw.
///
/// Each move is the minimum-snap rest-to-rest polynomial (crate docs) starting at its step's time:
/// continuous up to jerk, with peak vertical speed `2.1875 dz / T` and acceleration
/// `7.5132 dz / T^2` for a change `dz` in `T` s. `transition_s = 0` gives sharp steps.
///
/// [`Steps::paper`], the paper's schedule (x = y = 0, yaw 0):
///
/// | t (s) | z reference |
/// |---|---|
/// | before 1 | 0.3 m |
/// | 1 to 2 | smooth rise 0.3 -> 1.0 m (peak 1.53 m/s, 5.26 m/s^2) |
/// | 2 to 3 | 1.0 m |
/// | 3 to 4 | smooth rise 1.0 -> 1.5 m (1.09 m/s, 3.76 m/s^2) |
/// | 4 to 5 | 1.5 m |
/// | 5 to 6 | smooth rise 1.5 -> 2.0 m (1.09 m/s, 3.76 m/s^2) |
/// | 6 to 8 | 2.0 m |
/// | 8 to 10 | smooth descent 2.0 -> 0.2 m (1.97 m/s, 3.38 m/s^2 downward, thrust stays above 0.65 m g) |
/// | from 10 | 0.2 m (the run lasts 20 s) |
///
/// So each level is commanded for the paper's time (0.3 m for 1 s, 1.0 m for 2 s, 1.5 m for 2 s,
/// 2.0 m for 3 s, then 0.2 m), the first second of each (two for the long descent) spent moving.
/// [`Steps::paper_sharp`] is the same schedule with sharp steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steps {
    xy: [f64; 2],
    yaw: f64,
    initial_m: f64,
    steps: [Step; MAX_STEPS],
    len: usize,
}

impl Steps {
    /// Steps above `xy` (m) starting at `initial_m`, at yaw 0.
    ///
    /// Errors ([`TrajError::BadParameter`]): more than [`MAX_STEPS`] steps (`steps`), a value not
    /// finite or a negative transition (`steps`), a move starting before the previous one has
    /// ended (`at_s`).
    pub fn new(xy: [f64; 2], initial_m: f64, steps: &[Step]) -> Result<Self, TrajError> {
        if steps.len() > MAX_STEPS {
            return Err(TrajError::BadParameter { name: "steps" });
        }
        if !(xy[0].is_finite() && xy[1].is_finite() && initial_m.is_finite()) {
            return Err(TrajError::BadParameter { name: "initial_m" });
        }
        let mut free_from = f64::NEG_INFINITY;
        for s in steps {
            if !(s.at_s.is_finite()
                && s.to_m.is_finite()
                && s.transition_s.is_finite()
                && s.transition_s >= 0.0)
            {
                return Err(TrajError::BadParameter { name: "steps" });
            }
            if s.at_s < free_from {
                return Err(TrajError::BadParameter { name: "at_s" });
            }
            free_from = s.at_s + s.transition_s;
        }
        let mut all = [Step::default(); MAX_STEPS];
        all[..steps.len()].copy_from_slice(steps);
        Ok(Self {
            xy,
            yaw: 0.0,
            initial_m,
            steps: all,
            len: steps.len(),
        })
    }

    /// The paper's schedule with smooth moves (table in the type's docs).
    pub fn paper() -> Self {
        let steps = [
            Step {
                at_s: 1.0,
                to_m: 1.0,
                transition_s: 1.0,
            },
            Step {
                at_s: 3.0,
                to_m: 1.5,
                transition_s: 1.0,
            },
            Step {
                at_s: 5.0,
                to_m: 2.0,
                transition_s: 1.0,
            },
            Step {
                at_s: 8.0,
                to_m: 0.2,
                transition_s: 2.0,
            },
        ];
        let mut all = [Step::default(); MAX_STEPS];
        all[..4].copy_from_slice(&steps);
        Self {
            xy: [0.0, 0.0],
            yaw: 0.0,
            initial_m: 0.3,
            steps: all,
            len: 4,
        }
    }

    /// The paper's schedule with sharp steps at 1, 3, 5 and 8 s (discontinuous reference).
    pub fn paper_sharp() -> Self {
        let mut s = Self::paper();
        for step in &mut s.steps[..s.len] {
            step.transition_s = 0.0;
        }
        s
    }

    /// The same steps at heading `yaw` (rad).
    #[must_use]
    pub fn with_yaw(mut self, yaw: f64) -> Self {
        self.yaw = yaw;
        self
    }

    /// The steps.
    pub fn steps(&self) -> &[Step] {
        &self.steps[..self.len]
    }

    /// Altitude before the first step, m.
    pub fn initial_m(&self) -> f64 {
        self.initial_m
    }

    /// The same reference as piecewise polynomials (holds and moves; the reference holds after
    /// the last move). Error [`TrajError::BadParameter`] (`transition_s`) for sharp steps, which
    /// no polynomial can represent.
    pub fn to_piecewise(&self) -> Result<PiecewisePoly, TrajError> {
        let mut pieces = [Piece::hold([0.0; 3], 0.0, 0.0); 2 * MAX_STEPS];
        let mut n = 0;
        let start = self.steps().first().map_or(0.0, |s| s.at_s.min(0.0));
        let (mut t, mut z) = (start, self.initial_m);
        let at = |z: f64| [self.xy[0], self.xy[1], z];
        for s in self.steps() {
            if !(s.transition_s > 0.0) {
                return Err(TrajError::BadParameter {
                    name: "transition_s",
                });
            }
            if s.at_s > t {
                pieces[n] = Piece::hold(at(z), self.yaw, s.at_s - t);
                n += 1;
            }
            let (from, to) = (at(z), at(s.to_m));
            pieces[n] = Piece::rest_to_rest(from, self.yaw, to, self.yaw, s.transition_s);
            n += 1;
            t = s.at_s + s.transition_s;
            z = s.to_m;
        }
        if n == 0 {
            pieces[0] = Piece::hold(at(z), self.yaw, 1.0);
            n = 1;
        }
        Ok(PiecewisePoly::from_pieces(&pieces[..n])?.with_start(start))
    }
}

impl Trajectory for Steps {
    fn sample(&self, t: f64) -> Sample {
        let mut s = Sample::at_rest([self.xy[0], self.xy[1], self.initial_m], self.yaw);
        let mut from = self.initial_m;
        for step in self.steps() {
            if t < step.at_s {
                break;
            }
            let z = move_1d(from, step.to_m, step.transition_s, t - step.at_s);
            s.pos[2] = z[0];
            s.vel[2] = z[1];
            s.acc[2] = z[2];
            s.jerk[2] = z[3];
            s.snap[2] = z[4];
            from = step.to_m;
        }
        s
    }

    fn duration_s(&self) -> Option<f64> {
        Some(self.steps().last().map_or(0.0, |s| s.at_s + s.transition_s))
    }
}
