//! Named closed-loop scenarios.

use crate::plant::State;
use nanompc_traj::{Helix, Hover, Trajectory};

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

/// The names [`Scenario::by_name`] knows.
pub const NAMES: [&str; 2] = ["hover", "helix"];

impl Scenario {
    /// The reference problem's hover: from rest on the ground at the origin to (0, 0, 1) m, 20 s.
    pub fn hover() -> Self {
        Self {
            name: "hover".into(),
            reference: Box::new(Hover {
                pos: [0.0, 0.0, 1.0],
                yaw: 0.0,
            }),
            initial: State::at_rest([0.0, 0.0, 0.0]),
            duration_s: 20.0,
            settled_from_s: 5.0,
        }
    }

    /// The reference problem's helix: radius 1 m, period 6 s, climbing 0.1 m/s from (1, 0, 1) m,
    /// starting at rest on the helix, 20 s.
    pub fn helix() -> Self {
        Self {
            name: "helix".into(),
            reference: Box::new(Helix::REFERENCE),
            initial: State::at_rest([1.0, 0.0, 1.0]),
            duration_s: 20.0,
            settled_from_s: 5.0,
        }
    }

    /// A scenario by name, or `None`.
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "hover" => Some(Self::hover()),
            "helix" => Some(Self::helix()),
            _ => None,
        }
    }
}
