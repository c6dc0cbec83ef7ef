//! The surroundings of a flight as plain data: spheres and vertical cylinders moving at constant
//! velocity, walls (planes), the body radius and the controller's keep-out margin; read from and
//! written to `world.json` beside `log.csv`.
//!
//! Times are the log's: `center_m` is the centre at `t = 0` of `log.csv` (a run that starts with a
//! take-off before the scenario's reference has its world shifted to that timeline by whoever
//! writes the file), so the centre at the log's time `t` is `center_m + t velocity_m_s`.
//!
//! ```json
//! {
//!   "body_radius_m": 0.05,
//!   "margin_m": 0.15,
//!   "obstacles": [
//!     { "shape": "cylinder", "center_m": [2.0, 0.05, 0.0], "velocity_m_s": [0.0, 0.0, 0.0],
//!       "radius_m": 0.15 }
//!   ],
//!   "walls": [ { "point_m": [0.0, 0.5, 0.0], "normal": [0.0, -1.0, 0.0] } ]
//! }
//! ```

use crate::error::PlotError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// File name of the world description in an output folder.
pub const WORLD_FILE: &str = "world.json";

/// The shape of an [`ObstacleData`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum ObstacleShape {
    /// A ball of `radius_m` around `center_m`.
    Sphere,
    /// A vertical cylinder of `radius_m` through `center_m` (unbounded in z).
    Cylinder,
}

/// A sphere or vertical cylinder, `center_m` at the log's `t = 0`, moving at `velocity_m_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleData {
    /// Sphere or cylinder.
    pub shape: ObstacleShape,
    /// Centre in m at the log's `t = 0` (for a cylinder only x and y matter).
    pub center_m: [f64; 3],
    /// Constant velocity in m/s (zero when absent from the file).
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    /// Radius in m.
    pub radius_m: f64,
}

impl ObstacleData {
    /// A resting sphere.
    pub fn sphere(center_m: [f64; 3], radius_m: f64) -> Self {
        Self {
            shape: ObstacleShape::Sphere,
            center_m,
            velocity_m_s: [0.0; 3],
            radius_m,
        }
    }

    /// A resting vertical cylinder through `(x_m, y_m)`.
    pub fn cylinder(x_m: f64, y_m: f64, radius_m: f64) -> Self {
        Self {
            shape: ObstacleShape::Cylinder,
            center_m: [x_m, y_m, 0.0],
            velocity_m_s: [0.0; 3],
            radius_m,
        }
    }

    /// The same obstacle moving at `velocity_m_s`.
    #[must_use]
    pub fn moving(mut self, velocity_m_s: [f64; 3]) -> Self {
        self.velocity_m_s = velocity_m_s;
        self
    }

    /// The centre at the log's time `t_s`.
    pub fn center_at(&self, t_s: f64) -> [f64; 3] {
        std::array::from_fn(|i| self.center_m[i] + self.velocity_m_s[i] * t_s)
    }

    /// Whether it moves.
    pub fn is_moving(&self) -> bool {
        self.velocity_m_s.iter().any(|v| *v != 0.0)
    }

    /// Signed distance in m from `p` to the surface at the log's time `t_s`.
    pub fn distance_m(&self, p: [f64; 3], t_s: f64) -> f64 {
        let c = self.center_at(t_s);
        let (dx, dy, dz) = (p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        let d2 = match self.shape {
            ObstacleShape::Sphere => dx * dx + dy * dy + dz * dz,
            ObstacleShape::Cylinder => dx * dx + dy * dy,
        };
        d2.sqrt() - self.radius_m
    }
}

/// A plane through `point_m` with unit `normal` pointing into free space.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WallData {
    /// A point of the plane, m.
    pub point_m: [f64; 3],
    /// Unit normal towards free space.
    pub normal: [f64; 3],
}

/// The obstacles and walls of a flight in its log's timeline (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldData {
    /// Radius of the vehicle's body in m: it collides when its centre comes this close to a
    /// surface.
    pub body_radius_m: f64,
    /// The controller's keep-out margin in m: the distance from a surface its centre is kept
    /// beyond (body radius included); drawn dashed when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin_m: Option<f64>,
    /// Spheres and vertical cylinders.
    #[serde(default)]
    pub obstacles: Vec<ObstacleData>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<WallData>,
}

impl Default for WorldData {
    /// Nothing in it; the Crazyflie's body radius of 0.05 m.
    fn default() -> Self {
        Self {
            body_radius_m: 0.05,
            margin_m: None,
            obstacles: Vec::new(),
            walls: Vec::new(),
        }
    }
}

impl WorldData {
    /// An empty world with the body radius `body_radius_m`.
    pub fn new(body_radius_m: f64) -> Self {
        Self {
            body_radius_m,
            ..Self::default()
        }
    }

    /// The same world with the keep-out margin `margin_m`.
    #[must_use]
    pub fn with_margin_m(mut self, margin_m: f64) -> Self {
        self.margin_m = Some(margin_m);
        self
    }

    /// The same world with `o` added.
    #[must_use]
    pub fn with_obstacle(mut self, o: ObstacleData) -> Self {
        self.obstacles.push(o);
        self
    }

    /// The same world with the wall through `point_m` with normal `normal` (normalised here)
    /// added.
    #[must_use]
    pub fn with_wall(mut self, point_m: [f64; 3], normal: [f64; 3]) -> Self {
        let n = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
        let normal = if n > 0.0 {
            normal.map(|v| v / n)
        } else {
            normal
        };
        self.walls.push(WallData { point_m, normal });
        self
    }

    /// Whether there is nothing in it.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty() && self.walls.is_empty()
    }

    /// Checks every value: finite numbers, body radius and margin `>= 0`, radii `> 0`, normals of
    /// unit length (within 1e-6). `name` names the source in the message.
    pub fn validate(&self, name: &str) -> Result<(), PlotError> {
        let bad = |message: String| {
            Err(PlotError::InvalidWorld {
                file: name.to_string(),
                message,
            })
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(self.body_radius_m.is_finite() && self.body_radius_m >= 0.0) {
            return bad(format!(
                "body_radius_m {}: must be finite and >= 0",
                self.body_radius_m
            ));
        }
        if let Some(m) = self.margin_m
            && !(m.is_finite() && m >= 0.0)
        {
            return bad(format!("margin_m {m}: must be finite and >= 0"));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if !(finite(&o.center_m) && finite(&o.velocity_m_s)) {
                return bad(format!(
                    "obstacles[{i}]: center_m and velocity_m_s must be finite"
                ));
            }
            if !(o.radius_m.is_finite() && o.radius_m > 0.0) {
                return bad(format!(
                    "obstacles[{i}]: radius_m {} must be finite and > 0",
                    o.radius_m
                ));
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            let n = w.normal.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(finite(&w.point_m) && (n - 1.0).abs() <= 1e-6) {
                return bad(format!(
                    "walls[{i}]: point_m must be finite and normal of unit length (|normal| = {n})"
                ));
            }
        }
        Ok(())
    }

    /// Parses and checks ([`WorldData::validate`]) JSON text; `name` names the source in errors
    /// (syntax errors give its line and column).
    pub fn from_json_str(text: &str, name: &str) -> Result<Self, PlotError> {
        let w: Self = serde_json::from_str(text).map_err(|e| PlotError::Parse {
            file: name.to_string(),
            line: e.line(),
            column: e.column().to_string(),
            message: e.to_string(),
        })?;
        w.validate(name)?;
        Ok(w)
    }

    /// Reads and checks a `world.json` file; messages name the file by its path.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Self, PlotError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, &path.display().to_string())
    }

    /// Pretty-printed JSON, with a final newline.
    pub fn to_json_string(&self) -> String {
        // Serialising plain numbers, strings and vectors cannot fail; non-finite numbers become
        // `null` (and are refused when read back).
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Writes [`WorldData::to_json_string`] to `path`.
    pub fn write_json_file(&self, path: impl AsRef<Path>) -> Result<(), PlotError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_json_string()).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The times in `[t0, t1]` (s) at which moving obstacles are drawn: the whole multiples of
    /// 1 s, or of 2, 5, 10, ... s when 1 s would give more than `max_snapshots` intervals.
    pub(crate) fn snapshot_times(t0: f64, t1: f64, max_snapshots: usize) -> Vec<f64> {
        if !(t0.is_finite() && t1.is_finite()) || t1 < t0 {
            return Vec::new();
        }
        let span = t1 - t0;
        let mut step = 1.0;
        for s in [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0] {
            step = s;
            if span / s <= max_snapshots as f64 {
                break;
            }
        }
        let first = (t0 / step - 1e-9).ceil() as i64;
        let last = (t1 / step + 1e-9).floor() as i64;
        (first..=last).map(|k| k as f64 * step).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_centre_and_distance() {
        let o = ObstacleData::sphere([2.0, -2.0, 1.0], 0.2).moving([0.0, 0.5, 0.0]);
        assert!(o.is_moving());
        assert_eq!(o.center_at(4.0), [2.0, 0.0, 1.0]);
        assert!((o.distance_m([2.0, 0.0, 1.5], 4.0) - 0.3).abs() < 1e-12);
        let c = ObstacleData::cylinder(0.0, 0.0, 0.1);
        assert!((c.distance_m([0.3, 0.4, 9.0], 0.0) - 0.4).abs() < 1e-12);
    }

    #[test]
    fn snapshot_times_are_whole_steps() {
        assert_eq!(
            WorldData::snapshot_times(0.0, 3.5, 16),
            vec![0.0, 1.0, 2.0, 3.0]
        );
        let t = WorldData::snapshot_times(0.0, 60.0, 16);
        assert_eq!(t[1] - t[0], 5.0);
        assert!(WorldData::snapshot_times(1.0, 0.0, 16).is_empty());
    }

    #[test]
    fn validation_names_the_field() {
        let w = WorldData::new(0.05).with_obstacle(ObstacleData::cylinder(0.0, 0.0, -1.0));
        let e = w.validate("w.json").unwrap_err().to_string();
        assert!(e.contains("w.json") && e.contains("obstacles[0]"), "{e}");
        let w = WorldData::new(0.05).with_wall([0.0; 3], [0.0, 0.0, 0.0]);
        assert!(w.validate("w").is_err());
        let w = WorldData::new(0.05).with_wall([0.0; 3], [0.0, 2.0, 0.0]);
        assert!(w.validate("w").is_ok());
        assert_eq!(w.walls[0].normal, [0.0, 1.0, 0.0]);
    }
}
