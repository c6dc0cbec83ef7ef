//! The onboard controller's path constraints, in `f32`: up to [`MAX_OBSTACLES`] obstacle
//! keep-out rows, the altitude floor and the tilt limit, the rows of the host's
//! `nanompc_quad::QuadConstraints` (the same row functions: `obstacle_row`, `floor_row`,
//! `tilt_row`) without its speed limit, its four further obstacles and its walls, so that the
//! buffer holds at most [`ROWS`] rows per stage instead of 15.
//!
//! [`OnboardConstraints<R>`] has `R` rows per stage (1 to [`ROWS`]; the buffer is sized for
//! them), in this order: the first `min(R, 4)` are obstacles, then the floor (`R >= 5`), then
//! the tilt limit (`R = 6`). So `R = 6` is everything, and `R = 1` the nearest obstacle only,
//! the variant whose controller fits 16 KB at N = 10 (docs/onboard.md).
//!
//! | row (`R = 6`) | constraint | `h(x)` |
//! |---|---|---|
//! | 0 .. [`MAX_OBSTACLES`] | obstacle `i` | `radius + margin - distance(p, centre(t))` |
//! | 4 | altitude floor | `z_min - z` |
//! | 5 | tilt limit | `cos(tilt_max) - R_33(q)` |
//!
//! The obstacles are set at run time ([`OnboardConstraints::set_obstacles`]): a set is checked as
//! a whole (count, finite centres and velocities within [`MAX_COORD_M`], radii within
//! [`RADIUS_M`]) and a bad set is refused with the old one kept. As on the host, an obstacle
//! whose surface is farther than `reach_m` from the vehicle when the set is given has its row
//! switched off (it costs nothing in the QP).

use crate::config::OnboardConfig;
use nanompc_ocp::{NoConstraints, PathConstraints, Scalar};
use nanompc_quad::constraints::{floor_row, obstacle_row, tilt_row};
use nanompc_quad::{NU, NX, Obstacle};

/// Obstacle rows per stage.
pub const MAX_OBSTACLES: usize = 4;
/// Rows per stage at most: the obstacles, the floor and the tilt limit.
pub const ROWS: usize = MAX_OBSTACLES + 2;
/// Largest coordinate of an obstacle's centre (and speed component), m and m/s: a lab, as the
/// Crazyflie app's parameter group checks it.
pub const MAX_COORD_M: f32 = 100.0;
/// The range of an obstacle's radius, m.
pub const RADIUS_M: (f32, f32) = (0.01, 5.0);

/// The interior point's tolerance of the constrained controller in `f32`
/// ([`OnboardConfig::constrained`]). With the engine's `f32` default of 1e-5 the row weights of
/// the interior point's last iterations grow until the Riccati factorisation of its Newton
/// matrix fails in `f32` (7 of the 100 steps of the pillar scenario end in
/// `Error::Qp(QpError::Factorisation)`); at 1e-4 every step solves, and the closest approach is the exact
/// active-set solution's to 5e-5 m (`obstacle_loop`'s tests).
pub const CONSTRAINED_QP_TOL: f32 = 1e-4;

/// The interior point's iteration budget per RTI step of the constrained controller
/// ([`OnboardConfig::constrained`]). With the one iteration the bound-only controller gets, the
/// pillar scenario keeps 0.077 m of the 0.1 m clearance its row asks for (0.113 m with this
/// limit; measured with `obstacle_loop`'s pillar flight), so the constrained controller keeps
/// the engine's default limit, and with it a worst step that grows with the iterations.
pub const CONSTRAINED_QP_MAX_ITER: usize = 50;

impl OnboardConfig {
    /// The configuration of the constrained controller: `self` with the interior point's
    /// tolerance [`CONSTRAINED_QP_TOL`] and iteration budget [`CONSTRAINED_QP_MAX_ITER`].
    pub const fn constrained(mut self) -> Self {
        self.qp_tol = CONSTRAINED_QP_TOL;
        self.qp_max_iter = CONSTRAINED_QP_MAX_ITER;
        self
    }
}

/// Why a set of obstacles was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObstacleError {
    /// More than [`MAX_OBSTACLES`].
    Count(usize),
    /// Obstacle `i`'s centre or velocity is not finite or beyond [`MAX_COORD_M`].
    Centre(usize),
    /// Obstacle `i`'s radius is outside [`RADIUS_M`].
    Radius(usize),
    /// The vehicle's position is not finite.
    Position,
}

impl core::fmt::Display for ObstacleError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ObstacleError::Count(n) => write!(f, "{n} obstacles: at most {MAX_OBSTACLES}"),
            ObstacleError::Centre(i) => write!(
                f,
                "obstacle {i}: centre and velocity finite, within {MAX_COORD_M}"
            ),
            ObstacleError::Radius(i) => write!(
                f,
                "obstacle {i}: radius in [{}, {}] m",
                RADIUS_M.0, RADIUS_M.1
            ),
            ObstacleError::Position => f.write_str("vehicle position: not finite"),
        }
    }
}

/// The limits of the onboard rows (the host's obstacle scenarios' values by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnboardLimits {
    /// Lowest allowed altitude in m (`None`: row off).
    pub z_min_m: Option<f32>,
    /// Cosine of the largest tilt of the body z axis (`None`: row off).
    pub cos_tilt_max: Option<f32>,
    /// Distance kept from every obstacle surface, m (body radius plus safety).
    pub margin_m: f32,
    /// Obstacles whose surface is farther than this when set are left out, m.
    pub reach_m: f32,
    /// Linear slack penalty of every row.
    pub l1: f32,
    /// Quadratic slack penalty of every row.
    pub l2: f32,
}

impl OnboardLimits {
    /// The host's obstacle scenarios' set (`nanompc_sim::nmpc::ConstraintConfig::obstacles`)
    /// without the speed limit: floor 0 m, tilt 45 deg, margin 0.15 m, reach 3 m, penalties 200
    /// and 500. Folded at compile time.
    pub const OBSTACLES: OnboardLimits = OnboardLimits {
        z_min_m: Some(0.0),
        cos_tilt_max: Some(core::f64::consts::FRAC_1_SQRT_2 as f32),
        margin_m: 0.15,
        reach_m: 3.0,
        l1: 200.0,
        l2: 500.0,
    };

    /// Checks the values: a finite floor, a tilt cosine in (-1, 1), margin >= 0 and reach > 0
    /// finite, penalties >= 0, finite and not both 0.
    pub fn validate(&self) -> Result<(), &'static str> {
        if self.z_min_m.is_some_and(|z| !z.is_finite()) {
            return Err("constraints: z_min_m must be finite");
        }
        if self.cos_tilt_max.is_some_and(|c| !(c > -1.0 && c < 1.0)) {
            return Err("constraints: cos_tilt_max in (-1, 1)");
        }
        let margin_ok = self.margin_m >= 0.0 && self.margin_m.is_finite();
        let reach_ok = self.reach_m > 0.0 && self.reach_m.is_finite();
        if !(margin_ok && reach_ok) {
            return Err("constraints: margin_m >= 0 and reach_m > 0, finite");
        }
        let (l1, l2) = (self.l1, self.l2);
        if !(l1 >= 0.0 && l2 >= 0.0 && l1 + l2 > 0.0 && (l1 + l2).is_finite()) {
            return Err("constraints: l1, l2 >= 0, finite, not both 0");
        }
        Ok(())
    }
}

/// What the onboard controller's rows are: none ([`NoConstraints`]) or
/// [`OnboardConstraints<R>`]. Sizes the buffer and builds the rows.
pub trait OnboardRows: PathConstraints<f32, NX, NU> + Sized {
    /// Rows per stage.
    const ROWS: usize;
    /// Obstacles there are rows for.
    const OBSTACLES: usize;
    /// The rows with `limits` and no obstacle.
    fn with_limits(limits: &OnboardLimits) -> Self;
    /// Replaces the obstacles (see [`OnboardConstraints::set_obstacles`]).
    fn set_obstacles(
        &mut self,
        pos: &[f32; 3],
        obstacles: &[Obstacle<f32>],
    ) -> Result<usize, ObstacleError>;
}

impl OnboardRows for NoConstraints {
    const ROWS: usize = 0;
    const OBSTACLES: usize = 0;
    fn with_limits(_: &OnboardLimits) -> Self {
        NoConstraints
    }
    /// Only the empty set: there are no rows for obstacles.
    fn set_obstacles(&mut self, _: &[f32; 3], o: &[Obstacle<f32>]) -> Result<usize, ObstacleError> {
        if o.is_empty() {
            Ok(0)
        } else {
            Err(ObstacleError::Count(o.len()))
        }
    }
}

impl<const R: usize> OnboardRows for OnboardConstraints<R> {
    const ROWS: usize = R;
    const OBSTACLES: usize = Self::OBSTACLE_ROWS;
    fn with_limits(limits: &OnboardLimits) -> Self {
        Self::new(*limits)
    }
    fn set_obstacles(
        &mut self,
        pos: &[f32; 3],
        obstacles: &[Obstacle<f32>],
    ) -> Result<usize, ObstacleError> {
        OnboardConstraints::set_obstacles(self, pos, obstacles)
    }
}

/// The rows of the onboard controller, `R` per stage (module docs); plain data, no heap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnboardConstraints<const R: usize = ROWS> {
    limits: OnboardLimits,
    obstacles: [Obstacle<f32>; MAX_OBSTACLES],
    n: usize,
    near: [bool; MAX_OBSTACLES],
}

impl<const R: usize> OnboardConstraints<R> {
    /// Obstacles this variant has rows for.
    pub const OBSTACLE_ROWS: usize = if R < MAX_OBSTACLES { R } else { MAX_OBSTACLES };

    /// The rows with `limits` and no obstacle (`R` from 1 to [`ROWS`], checked at compile
    /// time).
    pub fn new(limits: OnboardLimits) -> Self {
        const { assert!(R >= 1 && R <= ROWS, "1 to ROWS rows per stage") };
        Self {
            limits,
            obstacles: [Obstacle::sphere([0.0; 3], 1.0); MAX_OBSTACLES],
            n: 0,
            near: [false; MAX_OBSTACLES],
        }
    }

    /// The limits.
    pub fn limits(&self) -> &OnboardLimits {
        &self.limits
    }

    /// The obstacles in force (centres at the instant they were set).
    pub fn obstacles(&self) -> &[Obstacle<f32>] {
        &self.obstacles[..self.n]
    }

    /// Obstacle rows switched on (within reach when set).
    pub fn active_obstacles(&self) -> usize {
        self.near[..self.n].iter().filter(|&&b| b).count()
    }

    /// Checks a set of obstacles as a whole (module docs): at most [`Self::OBSTACLE_ROWS`].
    pub fn check(pos: &[f32; 3], obstacles: &[Obstacle<f32>]) -> Result<(), ObstacleError> {
        if obstacles.len() > Self::OBSTACLE_ROWS {
            return Err(ObstacleError::Count(obstacles.len()));
        }
        if !pos.iter().all(|v| v.is_finite()) {
            return Err(ObstacleError::Position);
        }
        for (i, o) in obstacles.iter().enumerate() {
            let ok = |v: &f32| v.is_finite() && v.abs() <= MAX_COORD_M;
            if !(o.center.iter().all(ok) && o.velocity.iter().all(ok)) {
                return Err(ObstacleError::Centre(i));
            }
            if !(o.radius >= RADIUS_M.0 && o.radius <= RADIUS_M.1) {
                return Err(ObstacleError::Radius(i));
            }
        }
        Ok(())
    }

    /// Replaces the obstacles (centres at the current instant, stage 0) for a vehicle at `pos`:
    /// checked first ([`Self::check`]); on an error nothing changes. Returns the rows switched
    /// on.
    pub fn set_obstacles(
        &mut self,
        pos: &[f32; 3],
        obstacles: &[Obstacle<f32>],
    ) -> Result<usize, ObstacleError> {
        Self::check(pos, obstacles)?;
        self.n = obstacles.len();
        self.obstacles[..self.n].copy_from_slice(obstacles);
        for i in 0..MAX_OBSTACLES {
            self.near[i] = i < self.n && self.obstacles[i].distance(pos, 0.0) < self.limits.reach_m;
        }
        Ok(self.active_obstacles())
    }

    /// The largest row value `h(x)` over the rows switched on at time `t` (`<= 0`: all met;
    /// `-inf` without any).
    pub fn violation(&self, x: &[f32; NX], t: f32) -> f32 {
        let u = [0.0; NU];
        (0..R)
            .filter(|&i| self.row_on(i))
            .map(|i| self.row(i, t, x, &u))
            .fold(f32::NEG_INFINITY, f32::max)
    }

    fn row_on(&self, i: usize) -> bool {
        match i {
            i if i < Self::OBSTACLE_ROWS => i < self.n && self.near[i],
            i if i == Self::OBSTACLE_ROWS => self.limits.z_min_m.is_some(),
            _ => self.limits.cos_tilt_max.is_some(),
        }
    }

    #[inline]
    fn row<S: Scalar<f32>>(&self, i: usize, t: f32, x: &[S; NX], _u: &[S; NU]) -> S {
        let l = &self.limits;
        match i {
            i if i < Self::OBSTACLE_ROWS => {
                obstacle_row(&self.obstacles[i.min(MAX_OBSTACLES - 1)], l.margin_m, t, x)
            }
            i if i == Self::OBSTACLE_ROWS => floor_row(l.z_min_m.unwrap_or(0.0), x),
            _ => tilt_row(l.cos_tilt_max.unwrap_or(-1.0), x),
        }
    }
}

impl<const R: usize> PathConstraints<f32, NX, NU> for OnboardConstraints<R> {
    const MAX_ROWS: usize = R;
    fn rows(&self) -> usize {
        R
    }
    fn active(&self, i: usize, _k: usize) -> bool {
        self.row_on(i)
    }
    fn eval<S: Scalar<f32>>(&self, i: usize, _k: usize, t: f32, x: &[S; NX], u: &[S; NU]) -> S {
        self.row(i, t, x, u)
    }
    fn penalty(&self, _i: usize) -> (f32, f32) {
        (self.limits.l1, self.limits.l2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanompc_quad::QuadConstraints;

    fn state() -> [f32; NX] {
        let q = [0.98f32, 0.1, -0.15, 0.05];
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        [
            0.3,
            -0.2,
            0.9,
            q[0] / n,
            q[1] / n,
            q[2] / n,
            q[3] / n,
            0.7,
            -0.4,
            0.2,
        ]
    }

    #[test]
    fn rows_are_the_hosts() {
        let obs = [
            Obstacle::cylinder(1.0, 0.0, 0.15),
            Obstacle::sphere([0.5, 0.5, 1.0], 0.2).moving([0.0, -0.5, 0.0]),
        ];
        let mut c = OnboardConstraints::<ROWS>::new(OnboardLimits::OBSTACLES);
        assert_eq!(c.set_obstacles(&[0.0, 0.0, 1.0], &obs), Ok(2));
        let mut host = QuadConstraints::<f32>::new();
        host.z_min = Some(0.0);
        host.cos_tilt_max = OnboardLimits::OBSTACLES.cos_tilt_max;
        host.margin_m = 0.15;
        host.reach_m = 3.0;
        host.set_obstacles(&[0.0, 0.0, 1.0], &obs, &[]);
        let x = state();
        let u = [0.0; NU];
        // The two obstacles (host rows 3 and 4), floor and tilt (host rows 0 and 2): equal bits.
        for (mine, theirs) in [(0, 3), (1, 4), (4, 0), (5, 2)] {
            let a = c.eval::<f32>(mine, 0, 0.4, &x, &u);
            let b = host.eval::<f32>(theirs, 0, 0.4, &x, &u);
            assert_eq!(a.to_bits(), b.to_bits(), "row {mine}");
            assert!(c.active(mine, 0));
        }
        assert!(!c.active(2, 0) && !c.active(3, 0));
        assert_eq!(c.rows(), ROWS);
        // One row: the first obstacle only.
        let mut one = OnboardConstraints::<1>::new(OnboardLimits::OBSTACLES);
        assert_eq!(
            one.set_obstacles(&[0.0, 0.0, 1.0], &obs),
            Err(ObstacleError::Count(2))
        );
        assert_eq!(one.set_obstacles(&[0.0, 0.0, 1.0], &obs[..1]), Ok(1));
        assert_eq!(one.rows(), 1);
        let a = one.eval::<f32>(0, 0, 0.4, &x, &u);
        assert_eq!(a.to_bits(), host.eval::<f32>(3, 0, 0.4, &x, &u).to_bits());
        assert!((c.violation(&x, 0.4) - host.violation(&x, 0.4)).abs() < 1e-7);
    }

    #[test]
    fn bad_sets_are_refused_and_the_old_one_kept() {
        let mut c = OnboardConstraints::<ROWS>::new(OnboardLimits::OBSTACLES);
        let good = [Obstacle::cylinder(2.0, 0.05, 0.15)];
        c.set_obstacles(&[0.0, 0.0, 1.0], &good).unwrap();
        let p = [0.0, 0.0, 1.0];
        let five = [Obstacle::cylinder(2.0, 0.0, 0.1); 5];
        assert_eq!(c.set_obstacles(&p, &five), Err(ObstacleError::Count(5)));
        for (bad, e) in [
            (
                Obstacle::cylinder(f32::NAN, 0.0, 0.1),
                ObstacleError::Centre(0),
            ),
            (
                Obstacle::cylinder(101.0, 0.0, 0.1),
                ObstacleError::Centre(0),
            ),
            (
                Obstacle::cylinder(1.0, 0.0, 0.1).moving([f32::INFINITY, 0.0, 0.0]),
                ObstacleError::Centre(0),
            ),
            (Obstacle::cylinder(1.0, 0.0, 0.0), ObstacleError::Radius(0)),
            (Obstacle::cylinder(1.0, 0.0, 6.0), ObstacleError::Radius(0)),
            (
                Obstacle::cylinder(1.0, 0.0, f32::NAN),
                ObstacleError::Radius(0),
            ),
        ] {
            assert_eq!(c.set_obstacles(&p, &[good[0], bad]), Err(shift(e)));
        }
        assert_eq!(
            c.set_obstacles(&[f32::NAN, 0.0, 0.0], &good),
            Err(ObstacleError::Position)
        );
        assert_eq!(c.obstacles(), &good, "the set in force stays");
        // Out of reach (3 m from the surface): kept but switched off.
        assert_eq!(
            c.set_obstacles(&p, &[Obstacle::cylinder(9.0, 0.0, 0.1)]),
            Ok(0)
        );
        assert_eq!(c.obstacles().len(), 1);
        assert!(!c.active(0, 0));
        assert_eq!(c.set_obstacles(&p, &[]), Ok(0));
    }

    /// The error of the second obstacle of a pair.
    fn shift(e: ObstacleError) -> ObstacleError {
        match e {
            ObstacleError::Centre(i) => ObstacleError::Centre(i + 1),
            ObstacleError::Radius(i) => ObstacleError::Radius(i + 1),
            e => e,
        }
    }

    #[test]
    fn limits_are_checked() {
        assert_eq!(OnboardLimits::OBSTACLES.validate(), Ok(()));
        let l = OnboardLimits::OBSTACLES;
        for bad in [
            OnboardLimits {
                z_min_m: Some(f32::NAN),
                ..l
            },
            OnboardLimits {
                cos_tilt_max: Some(1.0),
                ..l
            },
            OnboardLimits {
                margin_m: -0.1,
                ..l
            },
            OnboardLimits { reach_m: 0.0, ..l },
            OnboardLimits {
                l1: 0.0,
                l2: 0.0,
                ..l
            },
            OnboardLimits {
                l2: f32::INFINITY,
                ..l
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
