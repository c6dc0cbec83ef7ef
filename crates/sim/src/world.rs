//! The true surroundings of a simulated flight: spheres and vertical cylinders (possibly moving
//! at constant velocity) and walls, with exact clearances and ray casts for the rangers of
//! [`crate::ranger`].
//!
//! The floor `z = 0` is the plant's business (ground contact, crashes), so it is no obstacle here
//! and [`World::clearance`] ignores it; rays do stop at it ([`World::ray`]), so that a ranger
//! tilted downwards measures the floor instead of seeing through it.
//!
//! ## Ray casts
//! All intersections are closed-form, for a ray `o + s d` with unit `d` and `s >= 0`, the
//! obstacles frozen at the instant `t` of the cast (a ranger's light is fast):
//! - sphere (centre `c`, radius `r`): the smaller root of `|o + s d - c|^2 = r^2`,
//!   `s = -b - sqrt(b^2 - k)` with `b = (o - c) . d`, `k = |o - c|^2 - r^2`;
//! - vertical cylinder: the same in the horizontal plane, `a s^2 + 2 b s + k = 0` with
//!   `a = dx^2 + dy^2`, `s = (-b - sqrt(b^2 - a k)) / a` (a vertical ray misses unless it starts
//!   inside);
//! - plane (walls and the floor, normal `n` into free space): `s = ((o - p) . n) / (-d . n)` when
//!   the ray points into the plane (`d . n < 0`).
//!
//! A ray starting inside an obstacle or behind a wall hits at distance 0. The floor stops only
//! rays pointing down (at `z / -d_z`, 0 from on or below it), so that a drone resting on the
//! ground still looks level.

use nanompc_quad::{Obstacle, Shape, Wall};

/// What a ray or a clearance query met.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// `World::obstacles[i]`.
    Obstacle(usize),
    /// `World::walls[i]`.
    Wall(usize),
    /// The floor `z = 0` (rays only).
    Floor,
}

/// The true obstacles and walls of a flight (not including the floor, module docs).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct World {
    /// Spheres and vertical cylinders; `center` is the centre at time 0.
    pub obstacles: Vec<Obstacle<f64>>,
    /// Walls (planes, normals into free space).
    pub walls: Vec<Wall<f64>>,
}

/// Dot product.
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// First intersection of the ray `o + s d` (unit `d`, `s >= 0`) with the sphere of `center` and
/// `radius`; `Some(0.0)` if `o` is inside or on it.
pub fn ray_sphere(o: &[f64; 3], d: &[f64; 3], center: &[f64; 3], radius: f64) -> Option<f64> {
    let oc = [o[0] - center[0], o[1] - center[1], o[2] - center[2]];
    let k = dot(&oc, &oc) - radius * radius;
    if k <= 0.0 {
        return Some(0.0);
    }
    let b = dot(&oc, d);
    if b >= 0.0 {
        return None; // outside and pointing away
    }
    let disc = b * b - k;
    if disc < 0.0 {
        return None;
    }
    // Both roots are positive (outside, pointing towards the centre); the smaller one, written
    // as k / (-b + sqrt(disc)) to avoid cancellation at grazing incidence.
    Some(k / (-b + disc.sqrt()))
}

/// First intersection of the ray `o + s d` (unit `d`, `s >= 0`) with the vertical cylinder
/// through `(cx, cy)` of `radius` (unbounded in z); `Some(0.0)` if `o` is inside or on it.
pub fn ray_cylinder(o: &[f64; 3], d: &[f64; 3], cx: f64, cy: f64, radius: f64) -> Option<f64> {
    let (ox, oy) = (o[0] - cx, o[1] - cy);
    let k = ox * ox + oy * oy - radius * radius;
    if k <= 0.0 {
        return Some(0.0);
    }
    let a = d[0] * d[0] + d[1] * d[1];
    let b = ox * d[0] + oy * d[1];
    if !(a > 0.0) || b >= 0.0 {
        return None; // vertical, or pointing away in the horizontal plane
    }
    let disc = b * b - a * k;
    if disc < 0.0 {
        return None;
    }
    Some(k / (-b + disc.sqrt()))
}

/// First intersection of the ray `o + s d` (unit `d`, `s >= 0`) with the plane through `point`
/// with unit `normal` towards free space; `Some(0.0)` if `o` is on or behind it.
pub fn ray_plane(o: &[f64; 3], d: &[f64; 3], point: &[f64; 3], normal: &[f64; 3]) -> Option<f64> {
    let h = (0..3).map(|i| (o[i] - point[i]) * normal[i]).sum::<f64>();
    if h <= 0.0 {
        return Some(0.0);
    }
    let dn = dot(d, normal);
    if !(dn < 0.0) {
        return None;
    }
    Some(h / -dn)
}

impl World {
    /// A world without obstacles or walls.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same world with `o` added.
    #[must_use]
    pub fn with_obstacle(mut self, o: Obstacle<f64>) -> Self {
        self.obstacles.push(o);
        self
    }

    /// The same world with `w` added.
    #[must_use]
    pub fn with_wall(mut self, w: Wall<f64>) -> Self {
        self.walls.push(w);
        self
    }

    /// Whether there is nothing in it.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty() && self.walls.is_empty()
    }

    /// Checks every obstacle ([`Obstacle::is_valid`]) and wall (finite point, unit normal).
    pub fn validate(&self) -> Result<(), String> {
        for (i, o) in self.obstacles.iter().enumerate() {
            if !o.is_valid() {
                return Err(format!(
                    "world.obstacles[{i}]: centre and velocity must be finite and the radius \
                     positive and finite (got {o:?})"
                ));
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            let n = dot(&w.normal, &w.normal).sqrt();
            if !(w.point.iter().all(|v| v.is_finite()) && (n - 1.0).abs() <= 1e-9) {
                return Err(format!(
                    "world.walls[{i}]: the point must be finite and the normal of unit length \
                     (got {w:?}; build walls with Wall::new)"
                ));
            }
        }
        Ok(())
    }

    /// The same world `delay_s` later in its own timeline: every moving obstacle is where it
    /// would have been `delay_s` earlier, so that `shifted.obstacles[i].center_at(t + delay_s)`
    /// is `self.obstacles[i].center_at(t)`. For a run that starts with a take-off of
    /// `delay_s` before the scenario's reference (as `campaign::ground_start` does).
    #[must_use]
    pub fn delayed(&self, delay_s: f64) -> Self {
        let mut w = self.clone();
        for o in &mut w.obstacles {
            o.center = o.center_at(-delay_s);
        }
        w
    }

    /// The nearest obstacle or wall to `p` at time `t` and its signed distance in m (negative:
    /// inside); `None` for an empty world. The floor is not included.
    pub fn nearest(&self, p: &[f64; 3], t: f64) -> Option<(Surface, f64)> {
        let obstacles = self
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| (Surface::Obstacle(i), o.distance(p, t)));
        let walls = self
            .walls
            .iter()
            .enumerate()
            .map(|(i, w)| (Surface::Wall(i), w.distance(p)));
        obstacles
            .chain(walls)
            .fold(None, |best: Option<(Surface, f64)>, (s, d)| match best {
                Some((_, b)) if !(d < b) => best,
                _ => Some((s, d)),
            })
    }

    /// The smallest signed distance in m from `p` to any obstacle surface (at time `t`) or wall;
    /// `+inf` for an empty world. The floor is not included.
    pub fn clearance(&self, p: &[f64; 3], t: f64) -> f64 {
        self.nearest(p, t).map_or(f64::INFINITY, |(_, d)| d)
    }

    /// The first surface (obstacle at time `t`, wall or floor) the ray from `origin` along `dir`
    /// meets within `max_range` m, and the distance to it (0 if `origin` is inside). `dir` need
    /// not be unit (it is normalised); a zero or non-finite `dir`, a non-finite origin or a
    /// non-positive `max_range` gives `None`.
    pub fn ray_hit(
        &self,
        origin: &[f64; 3],
        dir: &[f64; 3],
        t: f64,
        max_range: f64,
    ) -> Option<(Surface, f64)> {
        let n = dot(dir, dir).sqrt();
        if !(n > 0.0 && n.is_finite() && origin.iter().all(|v| v.is_finite())) {
            return None;
        }
        if !(max_range > 0.0) {
            return None;
        }
        let d = [dir[0] / n, dir[1] / n, dir[2] / n];
        let mut best: Option<(Surface, f64)> = None;
        let mut consider = |s: Surface, hit: Option<f64>| {
            if let Some(r) = hit
                && r <= max_range
                && best.is_none_or(|(_, b)| r < b)
            {
                best = Some((s, r));
            }
        };
        for (i, o) in self.obstacles.iter().enumerate() {
            let c = o.center_at(t);
            let hit = match o.shape {
                Shape::Sphere => ray_sphere(origin, &d, &c, o.radius),
                Shape::Cylinder => ray_cylinder(origin, &d, c[0], c[1], o.radius),
            };
            consider(Surface::Obstacle(i), hit);
        }
        for (i, w) in self.walls.iter().enumerate() {
            consider(Surface::Wall(i), ray_plane(origin, &d, &w.point, &w.normal));
        }
        // The floor only stops rays going down (a drone resting on it sees level).
        if d[2] < 0.0 {
            consider(Surface::Floor, Some(origin[2].max(0.0) / -d[2]));
        }
        best
    }

    /// The distance in m along the ray from `origin` in direction `dir` (unit) to the first
    /// obstacle (at time `t`), wall or the floor, or `None` if nothing is within `max_range`
    /// ([`World::ray_hit`]).
    pub fn ray(&self, origin: &[f64; 3], dir: &[f64; 3], t: f64, max_range: f64) -> Option<f64> {
        self.ray_hit(origin, dir, t, max_range).map(|(_, r)| r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_picks_the_closest() {
        let w = World::new()
            .with_obstacle(Obstacle::sphere([2.0, 0.0, 1.0], 0.5))
            .with_wall(Wall::new([0.0, 1.0, 0.0], [0.0, -1.0, 0.0]).unwrap());
        let (s, d) = w.nearest(&[0.0, 0.0, 1.0], 0.0).unwrap();
        assert_eq!(s, Surface::Wall(0));
        assert!((d - 1.0).abs() < 1e-12);
        assert_eq!(World::new().clearance(&[0.0; 3], 0.0), f64::INFINITY);
        assert!(w.validate().is_ok());
    }

    #[test]
    fn delayed_shifts_moving_obstacles() {
        let w = World::new()
            .with_obstacle(Obstacle::sphere([0.0, 0.0, 1.0], 0.2).moving([0.5, 0.0, 0.0]));
        let s = w.delayed(3.0);
        let a = w.obstacles[0].center_at(1.0);
        let b = s.obstacles[0].center_at(4.0);
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12));
    }
}
