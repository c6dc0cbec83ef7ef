//! Named closed-loop scenarios and trajectory files.
//!
//! Every scenario starts at rest, level, at the reference's position at t = 0, except `hover`
//! and `takeoff-cruise-land`, which start on the ground (z = 0) below it.

use crate::plant::State;
use nanompc_traj::{
    Circle, Figure8, FileError, Helix, Hover, Steps, TakeoffCruiseLand, Trajectory,
};
use std::path::Path;

/// Default start of the "settled" error window in s: after the start transient of every named
/// scenario (the climb of `hover`, the ramp of the fast shapes), as in BENCHMARK.md.
pub const SETTLED_FROM_S: f64 = 5.0;

/// Default length of every named scenario in s (the paper's runs are 20 s).
pub const DURATION_S: f64 = 20.0;

/// Seconds flown after a trajectory file's reference has come to rest.
pub const FILE_HOLD_S: f64 = 2.0;

/// A reference to fly, where the vehicle starts and for how long.
pub struct Scenario {
    /// Name (`hover`, `helix`, ...).
    pub name: String,
    /// The reference.
    pub reference: Box<dyn Trajectory + Send + Sync>,
    /// Initial state of the vehicle.
    pub initial: State,
    /// Length of the run in s.
    pub duration_s: f64,
    /// Errors from this time on count as "settled".
    pub settled_from_s: f64,
}

impl core::fmt::Debug for Scenario {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Scenario")
            .field("name", &self.name)
            .field("duration_s", &self.duration_s)
            .finish()
    }
}

/// The names [`Scenario::by_name`] knows, in listing order.
pub const NAMES: [&str; 8] = [
    "hover",
    "steps",
    "takeoff-cruise-land",
    "helix",
    "circle",
    "figure8",
    "helix-fast",
    "figure8-fast",
];

/// The paper's four experiments, in the paper's order.
pub const PAPER: [&str; 4] = ["hover", "steps", "takeoff-cruise-land", "helix"];

/// A one-line description of the named scenario (`None` for an unknown name).
pub fn describe(name: &str) -> Option<&'static str> {
    Some(match name {
        "hover" => "climb from the ground at the origin to (0, 0, 1) m and hold it, 20 s",
        "steps" => {
            "the paper's altitude steps 0.3 -> 1.0 -> 1.5 -> 2.0 -> 0.2 m (smooth 1 s moves at 1, 3, \
             5 s, 2 s descent at 8 s), 20 s"
        }
        "takeoff-cruise-land" => {
            "take off from (0, 0, 0) to 1 m, cruise to (2, 1, 1) m, land softly at (2, 1, 0), 20 s"
        }
        "helix" => {
            "the reference helix: radius 1 m, 6 s per turn, climbing 0.1 m/s from (1, 0, 1) m, 20 s"
        }
        "circle" => "horizontal circle, radius 1 m at 1 m height, 6 s per turn, 20 s",
        "figure8" => "horizontal figure-8, 2 m x 1 m at 1 m height, 8 s per figure, 20 s",
        "helix-fast" => {
            "fast helix: radius 1 m, 2.1 s per turn (0.91 g lateral), 4 s smooth start, 20 s"
        }
        "figure8-fast" => {
            "fast figure-8: 2 m x 1 m, 3.05 s per figure (0.92 g lateral), 4 s smooth start, 20 s"
        }
        _ => return None,
    })
}

impl Scenario {
    /// Flying `reference` for `duration_s`, starting at rest (level) at its position at t = 0,
    /// settled window from [`SETTLED_FROM_S`] (or half the run, if shorter).
    pub fn new(
        name: impl Into<String>,
        reference: Box<dyn Trajectory + Send + Sync>,
        duration_s: f64,
    ) -> Self {
        let start = reference.sample(0.0).pos;
        Self {
            name: name.into(),
            reference,
            initial: State::at_rest(start),
            duration_s,
            settled_from_s: SETTLED_FROM_S.min(0.5 * duration_s),
        }
    }

    /// The same scenario starting at rest, level, at `pos` (m).
    #[must_use]
    pub fn starting_at(mut self, pos: [f64; 3]) -> Self {
        self.initial = State::at_rest(pos);
        self
    }

    /// The same scenario with the settled window from `t_s`.
    #[must_use]
    pub fn settled_from(mut self, t_s: f64) -> Self {
        self.settled_from_s = t_s;
        self
    }

    /// The reference problem's hover: from rest on the ground at the origin to (0, 0, 1) m, 20 s.
    pub fn hover() -> Self {
        Self::hover_at([0.0, 0.0, 1.0])
    }

    /// Climb from the ground below `pos` and hold `pos`, 20 s.
    pub fn hover_at(pos: [f64; 3]) -> Self {
        Self::new("hover", Box::new(Hover { pos, yaw: 0.0 }), DURATION_S)
            .starting_at([pos[0], pos[1], 0.0])
    }

    /// The reference problem's helix: radius 1 m, period 6 s, climbing 0.1 m/s from (1, 0, 1) m,
    /// starting at rest on the helix, 20 s.
    pub fn helix() -> Self {
        Self::new("helix", Box::new(Helix::REFERENCE), DURATION_S)
    }

    /// The paper's altitude steps ([`Steps::paper`]), from rest at 0.3 m, 20 s.
    pub fn steps() -> Self {
        Self::new("steps", Box::new(Steps::paper()), DURATION_S)
    }

    /// Take off, cruise, land ([`TakeoffCruiseLand::default`]), from the ground at A, 20 s.
    pub fn takeoff_cruise_land() -> Self {
        let tcl = TakeoffCruiseLand::default();
        Self::new("takeoff-cruise-land", Box::new(tcl), tcl.total_s())
    }

    /// The horizontal circle ([`Circle::default`]), 20 s.
    pub fn circle() -> Self {
        Self::new("circle", Box::new(Circle::default()), DURATION_S)
    }

    /// The figure-8 ([`Figure8::default`]), 20 s.
    pub fn figure8() -> Self {
        Self::new("figure8", Box::new(Figure8::default()), DURATION_S)
    }

    /// The fast helix ([`Helix::fast`]), 20 s.
    pub fn helix_fast() -> Self {
        Self::new("helix-fast", Box::new(Helix::fast()), DURATION_S)
    }

    /// The fast figure-8 ([`Figure8::fast`]), 20 s.
    pub fn figure8_fast() -> Self {
        Self::new("figure8-fast", Box::new(Figure8::fast()), DURATION_S)
    }

    /// A scenario by name ([`NAMES`]), or `None`.
    pub fn by_name(name: &str) -> Option<Self> {
        Some(match name {
            "hover" => Self::hover(),
            "steps" => Self::steps(),
            "takeoff-cruise-land" => Self::takeoff_cruise_land(),
            "helix" => Self::helix(),
            "circle" => Self::circle(),
            "figure8" => Self::figure8(),
            "helix-fast" => Self::helix_fast(),
            "figure8-fast" => Self::figure8_fast(),
            _ => return None,
        })
    }

    /// Flying a trajectory file (uav_trajectories or waypoint CSV, told by its header) until
    /// [`FILE_HOLD_S`] after its end, starting at rest at its position at t = 0. The name is the
    /// file's stem. A bad file is a [`FileError`] naming the file, line and column.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let path = path.as_ref();
        let traj = nanompc_traj::file::load(path)?;
        let end = traj.duration_s().unwrap_or(0.0).max(0.0);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "file".into());
        Ok(Self::new(name, Box::new(traj), end + FILE_HOLD_S))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_builds_and_is_described() {
        for n in NAMES {
            let s = Scenario::by_name(n).expect(n);
            assert_eq!(s.name, n);
            assert!(describe(n).is_some());
            assert!(s.duration_s >= 20.0 - 1e-12, "{n}");
            // At rest at the reference's start, except the two that start on the ground.
            let p0 = s.reference.sample(0.0).pos;
            let ground = matches!(n, "hover" | "takeoff-cruise-land");
            assert_eq!(s.initial.pos[2], if ground { 0.0 } else { p0[2] }, "{n}");
            assert_eq!(s.initial.vel, [0.0; 3]);
        }
        assert!(Scenario::by_name("nope").is_none());
        assert_eq!(Scenario::steps().initial.pos, [0.0, 0.0, 0.3]);
    }
}
