//! Path constraints of the rate model (`x = [p, q, v]`): an altitude floor, a speed limit, a
//! tilt limit from the quaternion, keep-out distances from obstacles and walls.
//!
//! Every row is `h(x) <= 0` in metres, metres per second or cosine units, softened by the
//! solver's slacks (see `nanompc_ocp::constraints`). The rows, in order:
//!
//! | row | constraint | `h(x)` |
//! |---|---|---|
//! | 0 | altitude floor | `z_min - z` |
//! | 1 | speed limit | `(|v|^2 - v_max^2) / (2 v_max)` |
//! | 2 | tilt limit | `cos(tilt_max) - R_33(q)` |
//! | 3 .. 3 + [`MAX_OBSTACLES`] | obstacle `i` | `radius + margin - distance(p, centre(t))` |
//! | then [`MAX_WALLS`] | wall `i` | `margin - n . (p - point)` |
//!
//! A moving obstacle's centre is predicted at constant velocity to each stage's time. Rows of
//! disabled limits, absent obstacles, and obstacles farther than [`QuadConstraints::reach_m`]
//! from the vehicle when they were set are inactive and cost nothing.

use crate::obstacles::{Obstacle, Shape, Wall};
use crate::rate_model::{NU, NX};
use nanompc_ocp::{PathConstraints, Real, Scalar};

/// Obstacle rows per stage.
pub const MAX_OBSTACLES: usize = 8;
/// Wall rows per stage.
pub const MAX_WALLS: usize = 4;
/// Rows per stage: three limits, the obstacles and the walls.
pub const ROWS: usize = 3 + MAX_OBSTACLES + MAX_WALLS;

/// The limits and keep-out set of the rate model; plain data, no heap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadConstraints<T> {
    /// Lowest allowed altitude in m (`None`: no floor).
    pub z_min: Option<T>,
    /// Highest allowed speed in m/s (`None`: no limit).
    pub v_max: Option<T>,
    /// Largest tilt of the body z axis from vertical, as its cosine (`None`: no limit).
    pub cos_tilt_max: Option<T>,
    /// Distance kept from every obstacle surface and wall in m (vehicle size plus safety).
    pub margin_m: T,
    /// Obstacles farther than this from the vehicle when set are left out.
    pub reach_m: T,
    /// Linear slack penalty of every row.
    pub l1: T,
    /// Quadratic slack penalty of every row.
    pub l2: T,
    /// Whether the rows exist at all (`false`: zero rows, the unconstrained solver).
    pub enabled: bool,
    obstacles: [Obstacle<T>; MAX_OBSTACLES],
    n_obstacles: usize,
    near: [bool; MAX_OBSTACLES],
    walls: [Wall<T>; MAX_WALLS],
    n_walls: usize,
}

impl<T: Real> QuadConstraints<T> {
    /// No rows at all.
    pub fn none() -> Self {
        let o = Obstacle::sphere([T::ZERO; 3], T::ONE);
        let w = Wall {
            point: [T::ZERO; 3],
            normal: [T::ZERO, T::ZERO, T::ONE],
        };
        Self {
            z_min: None,
            v_max: None,
            cos_tilt_max: None,
            margin_m: T::of(0.15),
            reach_m: T::of(4.0),
            l1: T::of(100.0),
            l2: T::of(100.0),
            enabled: false,
            obstacles: [o; MAX_OBSTACLES],
            n_obstacles: 0,
            near: [false; MAX_OBSTACLES],
            walls: [w; MAX_WALLS],
            n_walls: 0,
        }
    }

    /// The rows enabled, with no limit and no obstacle yet (defaults: margin 0.15 m, reach 4 m,
    /// penalties l1 = l2 = 100).
    pub fn new() -> Self {
        Self {
            enabled: true,
            ..Self::none()
        }
    }

    /// Tilt limit in degrees.
    pub fn with_tilt_max_deg(mut self, deg: T) -> Self {
        self.cos_tilt_max = Some((deg * T::of(core::f64::consts::PI / 180.0)).cos());
        self
    }

    /// Replaces the obstacles (at most [`MAX_OBSTACLES`]: the nearest ones to `pos` are kept)
    /// and the walls (at most [`MAX_WALLS`], the nearest). Centres are at the current instant
    /// (stage 0); invalid obstacles are skipped. Returns how many obstacles were dropped.
    pub fn set_obstacles(
        &mut self,
        pos: &[T; 3],
        obstacles: &[Obstacle<T>],
        walls: &[Wall<T>],
    ) -> usize {
        self.n_obstacles = 0;
        let mut dropped = 0;
        for o in obstacles.iter().filter(|o| o.is_valid()) {
            let d = o.distance(pos, T::ZERO);
            if self.n_obstacles < MAX_OBSTACLES {
                self.obstacles[self.n_obstacles] = *o;
                self.n_obstacles += 1;
                continue;
            }
            // Full: replace the farthest if this one is nearer.
            let (far, dfar) = (0..MAX_OBSTACLES)
                .map(|i| (i, self.obstacles[i].distance(pos, T::ZERO)))
                .fold((0, -T::INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            dropped += 1;
            if d < dfar {
                self.obstacles[far] = *o;
            }
        }
        for i in 0..self.n_obstacles {
            self.near[i] = self.obstacles[i].distance(pos, T::ZERO) < self.reach_m;
        }
        self.n_walls = 0;
        for w in walls {
            let ok = w.point.iter().chain(w.normal.iter()).all(|v| v.is_finite());
            if !ok {
                continue;
            }
            if self.n_walls < MAX_WALLS {
                self.walls[self.n_walls] = *w;
                self.n_walls += 1;
            } else {
                dropped += 1;
                let (far, dfar) = (0..MAX_WALLS)
                    .map(|i| (i, self.walls[i].distance(pos).abs()))
                    .fold((0, -T::INFINITY), |a, b| if b.1 > a.1 { b } else { a });
                if w.distance(pos).abs() < dfar {
                    self.walls[far] = *w;
                }
            }
        }
        dropped
    }

    /// The obstacles in use.
    pub fn obstacles(&self) -> &[Obstacle<T>] {
        &self.obstacles[..self.n_obstacles]
    }

    /// The walls in use.
    pub fn walls(&self) -> &[Wall<T>] {
        &self.walls[..self.n_walls]
    }

    /// The largest row value `h(x)` at time `t` over the active rows (`<= 0`: all met;
    /// `-inf` without rows): what the state `x` violates.
    pub fn violation(&self, x: &[T; NX], t: T) -> T {
        let u = [T::ZERO; NU];
        let mut h = -T::INFINITY;
        if !self.enabled {
            return h;
        }
        for i in 0..ROWS {
            if self.row_active(i) {
                h = h.max(self.eval_row::<T>(i, t, x, &u));
            }
        }
        h
    }

    fn row_active(&self, i: usize) -> bool {
        match i {
            0 => self.z_min.is_some(),
            1 => self.v_max.is_some(),
            2 => self.cos_tilt_max.is_some(),
            i if i < 3 + MAX_OBSTACLES => {
                let j = i - 3;
                j < self.n_obstacles && self.near[j]
            }
            i => i - 3 - MAX_OBSTACLES < self.n_walls,
        }
    }

    fn eval_row<S: Scalar<T>>(&self, i: usize, t: T, x: &[S; NX], _u: &[S; NU]) -> S {
        match i {
            0 => floor_row(self.z_min.unwrap_or(T::ZERO), x),
            1 => {
                let vm = self.v_max.unwrap_or(T::ONE);
                let v2 = x[7] * x[7] + x[8] * x[8] + x[9] * x[9];
                (v2 - vm * vm) / (T::of(2.0) * vm)
            }
            2 => tilt_row(self.cos_tilt_max.unwrap_or(-T::ONE), x),
            i if i < 3 + MAX_OBSTACLES => obstacle_row(&self.obstacles[i - 3], self.margin_m, t, x),
            i => {
                let w = &self.walls[i - 3 - MAX_OBSTACLES];
                let mut d = S::cst(T::ZERO);
                for k in 0..3 {
                    d = d + (x[k] - w.point[k]) * w.normal[k];
                }
                S::cst(self.margin_m) - d
            }
        }
    }
}

/// The altitude floor's row `z_min - z` (row 0 of [`QuadConstraints`]; also the onboard
/// controller's).
#[inline]
pub fn floor_row<T: Real, S: Scalar<T>>(z_min: T, x: &[S; NX]) -> S {
    S::cst(z_min) - x[2]
}

/// The tilt limit's row `cos(tilt_max) - R_33(q)`, with the quaternion normalised inside.
#[inline]
pub fn tilt_row<T: Real, S: Scalar<T>>(cos_tilt_max: T, x: &[S; NX]) -> S {
    let (qw, qx, qy, qz) = (x[3], x[4], x[5], x[6]);
    let n2 = qw * qw + qx * qx + qy * qy + qz * qz;
    let r33 = (qw * qw - qx * qx - qy * qy + qz * qz) / n2;
    S::cst(cos_tilt_max) - r33
}

/// The keep-out row of obstacle `o`, `radius + margin - distance(p, centre(t))`: the distance in
/// the horizontal plane for a cylinder, in space for a sphere, `t` s after the obstacle's time.
#[inline]
pub fn obstacle_row<T: Real, S: Scalar<T>>(o: &Obstacle<T>, margin_m: T, t: T, x: &[S; NX]) -> S {
    let c = o.center_at(t);
    let dx = x[0] - c[0];
    let dy = x[1] - c[1];
    let mut d2 = dx * dx + dy * dy;
    if o.shape == Shape::Sphere {
        let dz = x[2] - c[2];
        d2 = d2 + dz * dz;
    }
    // A tiny floor keeps the gradient finite at the centre.
    let d = (d2 + T::of(1e-8)).sqrt();
    S::cst(o.radius + margin_m) - d
}

impl<T: Real> Default for QuadConstraints<T> {
    fn default() -> Self {
        Self::none()
    }
}

impl<T: Real> PathConstraints<T, NX, NU> for QuadConstraints<T> {
    fn rows(&self) -> usize {
        if self.enabled { ROWS } else { 0 }
    }
    fn active(&self, i: usize, _k: usize) -> bool {
        self.row_active(i)
    }
    fn eval<S: Scalar<T>>(&self, i: usize, _k: usize, t: T, x: &[S; NX], u: &[S; NU]) -> S {
        self.eval_row(i, t, x, u)
    }
    fn penalty(&self, _i: usize) -> (T, T) {
        (self.l1, self.l2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanompc_ocp::constraints::linearize_row;

    fn state() -> [f64; NX] {
        let q = [0.98, 0.1, -0.15, 0.05];
        let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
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

    fn full() -> QuadConstraints<f64> {
        let mut c = QuadConstraints::new().with_tilt_max_deg(30.0);
        c.z_min = Some(0.2);
        c.v_max = Some(1.5);
        let obs = [
            Obstacle::cylinder(1.0, 0.0, 0.15),
            Obstacle::sphere([0.5, 0.5, 1.0], 0.2).moving([0.0, -0.5, 0.0]),
        ];
        let walls = [Wall::new([0.0, -0.6, 0.0], [0.0, 1.0, 0.0]).unwrap()];
        c.set_obstacles(&[0.0, 0.0, 1.0], &obs, &walls);
        c
    }

    #[test]
    fn rows_have_the_documented_values() {
        let c = full();
        let x = state();
        let u = [0.0; NU];
        let h = |i| c.eval_row::<f64>(i, 0.4, &x, &u);
        assert!((h(0) - (0.2 - 0.9)).abs() < 1e-12);
        let v2 = 0.49 + 0.16 + 0.04;
        assert!((h(1) - (v2 - 2.25) / 3.0).abs() < 1e-12);
        let (qx, qy) = (x[4], x[5]);
        let r33 = 1.0 - 2.0 * (qx * qx + qy * qy);
        assert!((h(2) - (30f64.to_radians().cos() - r33)).abs() < 1e-12);
        // Cylinder at (1, 0): horizontal distance only.
        let d = ((0.3f64 - 1.0).powi(2) + 0.04).sqrt();
        assert!((h(3) - (0.15 + 0.15 - d)).abs() < 1e-7);
        // Sphere predicted 0.4 s on: centre (0.5, 0.3, 1.0).
        let d = ((0.3f64 - 0.5).powi(2) + (0.5f64).powi(2) + 0.01).sqrt();
        assert!((h(4) - (0.2 + 0.15 - d)).abs() < 1e-7);
        // Wall y = -0.6, free side y > -0.6: distance 0.4.
        assert!((h(3 + MAX_OBSTACLES) - (0.15 - 0.4)).abs() < 1e-12);
        // Rows without data are inactive.
        assert!(!c.active(5, 0) && !c.active(3 + MAX_OBSTACLES + 1, 0));
        assert_eq!(c.rows(), ROWS);
        assert_eq!(QuadConstraints::<f64>::none().rows(), 0);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let c = full();
        let x = state();
        let u = [0.3, 0.1, -0.2, 0.05];
        for i in (0..ROWS).filter(|&i| c.active(i, 0)) {
            let (h, cx, cu) = linearize_row(&c, i, 3, 0.25, &x, &u);
            assert!((h - c.eval_row::<f64>(i, 0.25, &x, &u)).abs() < 1e-14);
            for j in 0..NX {
                let e = 1e-6;
                let (mut xp, mut xm) = (x, x);
                xp[j] += e;
                xm[j] -= e;
                let fd = (c.eval_row::<f64>(i, 0.25, &xp, &u)
                    - c.eval_row::<f64>(i, 0.25, &xm, &u))
                    / (2.0 * e);
                assert!((cx[j] - fd).abs() < 1e-7, "row {i} x{j}: {} vs {fd}", cx[j]);
            }
            assert!(cu.iter().all(|v| *v == 0.0));
        }
    }

    #[test]
    fn nearest_obstacles_are_kept() {
        let mut c = QuadConstraints::<f64>::new();
        let obs: [Obstacle<f64>; 10] =
            core::array::from_fn(|i| Obstacle::cylinder(i as f64 + 1.0, 0.0, 0.1));
        let dropped = c.set_obstacles(&[0.0; 3], &obs, &[]);
        assert_eq!(dropped, 2);
        let mut xs: [f64; MAX_OBSTACLES] = core::array::from_fn(|i| c.obstacles()[i].center[0]);
        xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(xs, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        // Beyond reach (4 m from the surface): inactive.
        let far = (0..MAX_OBSTACLES).filter(|&i| c.active(3 + i, 0)).count();
        assert_eq!(far, 4, "obstacles within 4 m of the surface: x = 1..4");
    }
}
