//! Named closed-loop scenarios and trajectory files.
//!
//! Every scenario starts at rest, level, at the reference's position at t = 0, except `hover`
//! and `takeoff-cruise-land`, which start on the ground (z = 0) below it.
//!
//! ## Obstacle scenarios
//! `pillar`, `crossing` and `corridor` ([`OBSTACLE_NAMES`]) come with a true [`World`]
//! ([`world_of`]) that their reference runs into: a drone following the reference exactly would
//! collide, so flying them without a collision takes a controller that avoids obstacles. Each
//! flies along x at 1 m height on a cruise profile ([`cruise`]: a quintic-smoothstep speed ramp
//! of [`CRUISE_RAMP_S`], constant speed, the mirrored ramp, then a hold), from rest to rest.

use crate::plant::State;
use crate::world::World;
use nanompc_quad::{Obstacle, Wall};
use nanompc_traj::{
    Circle, Figure8, FileError, Helix, Hover, Limits, PiecewisePoly, Sample, Steps,
    TakeoffCruiseLand, Trajectory, cruise,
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
    /// The true obstacles and walls of an obstacle scenario ([`world_of`]; times as the
    /// reference's), `None` for every other scenario.
    pub world: Option<World>,
}

impl core::fmt::Debug for Scenario {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Scenario")
            .field("name", &self.name)
            .field("duration_s", &self.duration_s)
            .field("world", &self.world)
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

/// The obstacle scenarios [`Scenario::by_name`] also knows (not in [`NAMES`]); their worlds are
/// [`world_of`].
pub const OBSTACLE_NAMES: [&str; 3] = ["pillar", "crossing", "corridor"];

/// Length in s of the speed ramps of the obstacle scenarios' [`cruise`] profiles.
pub const CRUISE_RAMP_S: f64 = 1.5;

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
        "pillar" => {
            "(0, 0, 1) -> (4, 0, 1) m, cruise 0.9 m/s, through a pillar of radius 0.15 m at \
             (2, 0.05), 10 s"
        }
        "crossing" => {
            "(0, 0, 1) -> (4, 0, 1) m, cruise 0.6 m/s; a ball of radius 0.2 m comes the other \
             way at 0.5 m/s and crosses the path at 0.12 m/s, on it at (2, 0, 1) m at t = 4 s, 11 s"
        }
        "corridor" => {
            "along a corridor between walls at y = +-0.5 m, x 0.5 -> 4.5 m at 0.5 m/s, weaving \
             +-0.6 m (wavelength 2 m, grown in over the first metre) through the walls, 12 s"
        }
        _ => return None,
    })
}

/// A path along x with a lateral sine of the distance flown: `x(t)` and `z(t)` from `along`,
/// `y = y0 + amplitude s((x - x0) / envelope) sin(2 pi (x - x0) / wavelength)` with the septic
/// smoothstep `s` (0 before `x0`, 1 after `x0 + envelope`, C3), so that the weave grows in
/// smoothly. At rest wherever `along` is; derivatives by the Leibniz and chain rules up to snap.
#[derive(Clone, Debug)]
struct Weave {
    along: PiecewisePoly,
    x0: f64,
    y0: f64,
    amplitude_m: f64,
    wavelength_m: f64,
    envelope_m: f64,
}

/// The septic smoothstep `35 u^4 - 84 u^5 + 70 u^6 - 20 u^7` and its first four derivatives at
/// `u` (0 and 1 outside `[0, 1]`, derivatives 0).
fn septic(u: f64) -> [f64; 5] {
    if !(u > 0.0) {
        return [0.0; 5];
    }
    if u >= 1.0 {
        return [1.0, 0.0, 0.0, 0.0, 0.0];
    }
    const C: [f64; 8] = [0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0];
    core::array::from_fn(|j| {
        (j..8)
            .map(|k| {
                let falling: f64 = ((k - j + 1)..=k).map(|m| m as f64).product();
                C[k] * falling * u.powi((k - j) as i32)
            })
            .sum()
    })
}

impl Weave {
    /// `f(x) = y - y0` and its first four derivatives in x.
    fn lateral(&self, x: f64) -> [f64; 5] {
        let k = 2.0 * core::f64::consts::PI / self.wavelength_m;
        let ph = k * (x - self.x0);
        // g_j = a k^j sin(ph + j pi / 2); e_j = s^(j) / envelope^j.
        let g: [f64; 5] = core::array::from_fn(|j| {
            let (sn, cs) = ph.sin_cos();
            let v = [sn, cs, -sn, -cs][j % 4];
            self.amplitude_m * k.powi(j as i32) * v
        });
        let sv = septic((x - self.x0) / self.envelope_m);
        let e: [f64; 5] = core::array::from_fn(|j| sv[j] / self.envelope_m.powi(j as i32));
        const BINOM: [[f64; 5]; 5] = [
            [1.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0, 0.0],
            [1.0, 2.0, 1.0, 0.0, 0.0],
            [1.0, 3.0, 3.0, 1.0, 0.0],
            [1.0, 4.0, 6.0, 4.0, 1.0],
        ];
        core::array::from_fn(|n| (0..=n).map(|j| BINOM[n][j] * e[j] * g[n - j]).sum())
    }
}

impl Trajectory for Weave {
    fn sample(&self, t: f64) -> Sample {
        let mut s = self.along.sample(t);
        let f = self.lateral(s.pos[0]);
        let (x1, x2, x3, x4) = (s.vel[0], s.acc[0], s.jerk[0], s.snap[0]);
        // Faa di Bruno up to the fourth derivative of f(x(t)).
        s.pos[1] = self.y0 + f[0];
        s.vel[1] = f[1] * x1;
        s.acc[1] = f[2] * x1 * x1 + f[1] * x2;
        s.jerk[1] = f[3] * x1.powi(3) + 3.0 * f[2] * x1 * x2 + f[1] * x3;
        s.snap[1] = f[4] * x1.powi(4)
            + 6.0 * f[3] * x1 * x1 * x2
            + f[2] * (3.0 * x2 * x2 + 4.0 * x1 * x3)
            + f[1] * x4;
        s
    }

    fn duration_s(&self) -> Option<f64> {
        self.along.duration_s()
    }
}

/// The true world of an obstacle scenario ([`OBSTACLE_NAMES`]), `None` for any other name.
/// Times are the scenario's own (t = 0 at the reference's start): a run that starts earlier
/// (a take-off first) shifts it with [`World::delayed`].
///
/// - `pillar`: a vertical cylinder of radius 0.15 m through (2.0, 0.05).
/// - `crossing`: a ball of radius 0.2 m, centre (4.0, -0.48, 1.0) m at t = 0, moving at
///   (-0.5, 0.12, 0) m/s: it comes towards the vehicle and crosses the path at a shallow
///   angle, on it at (2, 0, 1) at t = 4 s. (A ball crossing at right angles is seen by none of
///   the deck's rangers before it is beside the vehicle: the deck looks along the body axes
///   only.)
/// - `corridor`: walls y = 0.5 m (normal -y) and y = -0.5 m (normal +y).
pub fn world_of(name: &str) -> Option<World> {
    Some(match name {
        "pillar" => World::new().with_obstacle(Obstacle::cylinder(2.0, 0.05, 0.15)),
        "crossing" => World::new()
            .with_obstacle(Obstacle::sphere([4.0, -0.48, 1.0], 0.2).moving([-0.5, 0.12, 0.0])),
        "corridor" => {
            let left = Wall::new([0.0, 0.5, 0.0], [0.0, -1.0, 0.0])?;
            let right = Wall::new([0.0, -0.5, 0.0], [0.0, 1.0, 0.0])?;
            World::new().with_wall(left).with_wall(right)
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
            world: None,
        }
    }

    /// The same scenario starting at rest, level, at `pos` (m).
    #[must_use]
    pub fn starting_at(mut self, pos: [f64; 3]) -> Self {
        self.initial = State::at_rest(pos);
        self
    }

    /// The same scenario among the obstacles and walls of `world`.
    #[must_use]
    pub fn with_world(mut self, world: World) -> Self {
        self.world = Some(world);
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

    /// `pillar`: (0, 0, 1) -> (4, 0, 1) m on a [`cruise`] at 0.9 m/s (ramps of
    /// [`CRUISE_RAMP_S`]; at rest at B from 5.94 s, passing x = 2 at 2.97 s), held until 10 s;
    /// settled from 6 s. Its world ([`world_of`]) has a pillar on the way.
    pub fn pillar() -> Self {
        Self::obstacle_cruise("pillar", 0.9, 10.0, 6.0)
    }

    /// `crossing`: (0, 0, 1) -> (4, 0, 1) m on a [`cruise`] at 0.6 m/s (at rest at B from
    /// 8.17 s; at x = 1.95 at t = 4 s), held until 11 s; settled from 8.5 s. Its world has a
    /// ball crossing the path.
    pub fn crossing() -> Self {
        Self::obstacle_cruise("crossing", 0.6, 11.0, 8.5)
    }

    /// `corridor`: x from 0.5 to 4.5 m at y = 0, z = 1 m on a [`cruise`] at 0.5 m/s (at rest
    /// from 9.5 s), with `y = 0.6 s((x - 0.5) / 1) sin(2 pi (x - 0.5) / 2)` m on top (`s` the
    /// septic smoothstep: the weave grows in over the first metre; crests at x = 1.0 (+0.3 m),
    /// 2.0 (-0.6 m), 3.0 (+0.6 m), 4.0 (-0.6 m); 1.48 m/s^2 lateral at cruise), held until
    /// 12 s; settled from 9.5 s. Its world has walls at y = +-0.5 m: the reference leaves the
    /// corridor by 0.1 m at the last three crests, the first after about 1.3 m of flight, so the
    /// side rangers have seen both walls by then.
    pub fn corridor() -> Self {
        let (a, b) = ([0.5, 0.0, 1.0], [4.5, 0.0, 1.0]);
        let reference: Box<dyn Trajectory + Send + Sync> =
            match cruise(a, b, 0.5, CRUISE_RAMP_S, 0.0) {
                Ok(along) => Box::new(Weave {
                    along,
                    x0: 0.5,
                    y0: 0.0,
                    amplitude_m: 0.6,
                    wavelength_m: 2.0,
                    envelope_m: 1.0,
                }),
                // Never taken (constant, valid arguments): hold the start.
                Err(_) => Box::new(Hover { pos: a, yaw: 0.0 }),
            };
        let s = Self::new("corridor", reference, 12.0).settled_from(9.5);
        match world_of("corridor") {
            Some(w) => s.with_world(w),
            None => s,
        }
    }

    /// A cruise from (0, 0, 1) to (4, 0, 1) m at `speed`, `duration_s` in all.
    fn obstacle_cruise(name: &str, speed: f64, duration_s: f64, settled_s: f64) -> Self {
        let (a, b) = ([0.0, 0.0, 1.0], [4.0, 0.0, 1.0]);
        let reference: Box<dyn Trajectory + Send + Sync> =
            match cruise(a, b, speed, CRUISE_RAMP_S, 0.0) {
                Ok(p) => Box::new(p),
                // Never taken (constant, valid arguments): hold the start.
                Err(_) => Box::new(Hover { pos: a, yaw: 0.0 }),
            };
        let s = Self::new(name, reference, duration_s).settled_from(settled_s);
        match world_of(name) {
            Some(w) => s.with_world(w),
            None => s,
        }
    }

    /// A scenario by name ([`NAMES`], [`OBSTACLE_NAMES`]), or `None`.
    pub fn by_name(name: &str) -> Option<Self> {
        Some(match name {
            "pillar" => Self::pillar(),
            "crossing" => Self::crossing(),
            "corridor" => Self::corridor(),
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
    /// [`FILE_HOLD_S`] after its end (at most [`nanompc_traj::MAX_DURATION_S`] in all), starting
    /// at rest at its position at t = 0. The name is the file's stem. A bad file, or one beyond
    /// [`Limits::default`] (the longest run, what a quadrotor can fly), is a [`FileError`]
    /// naming the file, line and column.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        Self::from_file_with(path, &Limits::default())
    }

    /// [`Scenario::from_file`] checked against `limits` (e.g. with the floor the plant or the
    /// controller has).
    pub fn from_file_with(path: impl AsRef<Path>, limits: &Limits) -> Result<Self, FileError> {
        let path = path.as_ref();
        let traj = nanompc_traj::file::load_with(path, limits)?;
        let end = traj.duration_s().unwrap_or(0.0).max(0.0);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "file".into());
        let duration_s = (end + FILE_HOLD_S).min(nanompc_traj::MAX_DURATION_S);
        Ok(Self::new(name, Box::new(traj), duration_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn septic_derivatives() {
        // At u = 0.5: 35/16 - 84/32 + 70/64 - 20/128 = 0.5; s' = 140/8 - 420/16 + 420/32 -
        // 140/64 = 2.1875; s'' = 0 by symmetry.
        let s = septic(0.5);
        assert!((s[0] - 0.5).abs() < 1e-12);
        assert!((s[1] - 2.1875).abs() < 1e-12);
        assert!(s[2].abs() < 1e-12);
        assert_eq!(septic(-1.0), [0.0; 5]);
        assert_eq!(septic(2.0), [1.0, 0.0, 0.0, 0.0, 0.0]);
    }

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
