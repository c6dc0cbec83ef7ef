//! Obstacles as the controller sees them: spheres and vertical cylinders moving at constant
//! velocity, and walls (vertical or horizontal planes). Plain data, no heap, any [`Real`].
//!
//! Distances are to the surface, signed: positive outside, negative inside. A cylinder is
//! vertical and unbounded in height (a pillar); a wall is a plane whose normal points into free
//! space.

use nanompc_ocp::Real;

/// The shape of an [`Obstacle`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A ball of `radius` around `center`.
    Sphere,
    /// A vertical cylinder of `radius` through `center` (unbounded in z).
    Cylinder,
}

impl Shape {
    /// The name used in files and logs (`sphere`, `cylinder`).
    pub fn name(self) -> &'static str {
        match self {
            Shape::Sphere => "sphere",
            Shape::Cylinder => "cylinder",
        }
    }
}

/// A sphere or vertical cylinder at `center` (at time 0), moving at `velocity`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle<T> {
    /// Sphere or cylinder.
    pub shape: Shape,
    /// Centre in m at time 0 (for a cylinder only x and y matter).
    pub center: [T; 3],
    /// Velocity in m/s (constant).
    pub velocity: [T; 3],
    /// Radius in m.
    pub radius: T,
}

impl<T: Real> Obstacle<T> {
    /// A resting sphere.
    pub fn sphere(center: [T; 3], radius: T) -> Self {
        Self {
            shape: Shape::Sphere,
            center,
            velocity: [T::ZERO; 3],
            radius,
        }
    }

    /// A resting vertical cylinder through `(x, y)`.
    pub fn cylinder(x: T, y: T, radius: T) -> Self {
        Self {
            shape: Shape::Cylinder,
            center: [x, y, T::ZERO],
            velocity: [T::ZERO; 3],
            radius,
        }
    }

    /// The same obstacle moving at `velocity`.
    pub fn moving(mut self, velocity: [T; 3]) -> Self {
        self.velocity = velocity;
        self
    }

    /// The centre at time `t` (constant-velocity prediction).
    pub fn center_at(&self, t: T) -> [T; 3] {
        core::array::from_fn(|i| self.center[i] + self.velocity[i] * t)
    }

    /// The obstacle as predicted `t` seconds on.
    pub fn predicted(&self, t: T) -> Self {
        Self {
            center: self.center_at(t),
            ..*self
        }
    }

    /// Signed distance in m from `p` to the surface at time `t`.
    pub fn distance(&self, p: &[T; 3], t: T) -> T {
        let c = self.center_at(t);
        let (dx, dy, dz) = (p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        let d2 = match self.shape {
            Shape::Sphere => dx * dx + dy * dy + dz * dz,
            Shape::Cylinder => dx * dx + dy * dy,
        };
        d2.sqrt() - self.radius
    }

    /// Whether every field is finite and the radius positive.
    pub fn is_valid(&self) -> bool {
        self.center
            .iter()
            .chain(self.velocity.iter())
            .all(|v| v.is_finite())
            && self.radius > T::ZERO
            && self.radius.is_finite()
    }
}

/// A plane through `point` with unit `normal` pointing into free space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall<T> {
    /// A point of the plane, m.
    pub point: [T; 3],
    /// Unit normal towards free space.
    pub normal: [T; 3],
}

impl<T: Real> Wall<T> {
    /// The plane through `point` with normal `normal` (normalised here; `None` if it is zero or
    /// not finite).
    pub fn new(point: [T; 3], normal: [T; 3]) -> Option<Self> {
        let n2 = normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2];
        let n = n2.sqrt();
        if !(n > T::ZERO) || !n.is_finite() || point.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Self {
            point,
            normal: core::array::from_fn(|i| normal[i] / n),
        })
    }

    /// Signed distance in m from `p` to the plane (positive on the free side).
    pub fn distance(&self, p: &[T; 3]) -> T {
        (0..3).fold(T::ZERO, |acc, i| {
            acc + (p[i] - self.point[i]) * self.normal[i]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        let s = Obstacle::sphere([1.0, 0.0, 1.0], 0.5).moving([0.0, 1.0, 0.0]);
        assert!((s.distance(&[1.0, 2.0, 1.0], 1.0) - 0.5).abs() < 1e-12);
        assert!((s.distance(&[1.0, 1.0, 1.0], 1.0) + 0.5).abs() < 1e-12);
        let c = Obstacle::cylinder(0.0, 0.0, 0.2);
        // Height does not matter for a cylinder.
        assert!((c.distance(&[0.3, 0.4, 7.0], 0.0) - 0.3).abs() < 1e-12);
        let w = Wall::new([0.0, 1.0, 0.0], [0.0, -2.0, 0.0]).unwrap();
        assert!((w.distance(&[5.0, 0.25, 3.0]) - 0.75).abs() < 1e-12);
        assert!(Wall::new([0.0; 3], [0.0; 3]).is_none());
        assert!(!Obstacle::sphere([0.0; 3], -1.0).is_valid());
    }
}
