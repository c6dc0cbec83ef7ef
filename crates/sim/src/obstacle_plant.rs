//! A [`Plant`] among obstacles: any plant, a true [`World`] around it, the multi-ranger deck and
//! tracker (or the truth) feeding obstacle estimates to the controller, and collision checks.
//!
//! ## One call of `advance(cmd, dt)`
//! `dt` is cut at every due ranger reading (the instants `k / rate_hz` of the plant's own
//! clock, which starts at 0 and sums the `dt`s) and into pieces of at most [`CHECK_STEP_S`].
//! After each piece of the inner plant:
//! 1. the body's true clearance, `world.clearance(pos, t) - body_radius_m`, updates the
//!    minimum; below 0 is a collision: the plant stops there (the inner plant is no longer
//!    advanced) and [`ObstaclePlant::halted`] reports `(t, "collision")`;
//! 2. with [`ObstacleSource::Ranger`], a due reading is taken from the TRUE state, logged, given
//!    to the tracker with the inner plant's [`Plant::measured`] pose (what the vehicle believes),
//!    and the tracker's estimates are published to the [`ObstacleFeed`].
//!
//! With [`ObstacleSource::Truth`] the feed holds the world itself ([`Estimates::truth`]) at the
//! end of every `advance` (and at construction). Either way an estimate's `center` is its
//! centre at `Estimates::t_s`: a consumer at time `t` predicting `tau` ahead uses
//! `center_at(t + tau - t_s)`.
//!
//! The minimum clearance is sampled at the piece ends (at most 5 ms apart): passing a surface at
//! speed `v` with closest approach `d`, the sampled minimum overestimates it by at most
//! `(v * 2.5 ms)^2 / (2 d)` (3 um at 1 m/s and 1 m).

use crate::controller::Command;
use crate::disturbance::Rng;
use crate::plant::{Plant, State};
use crate::ranger::{MultiRanger, RANGER_STREAM, RangerConfig, RangerReading};
use crate::tracker::{Estimates, Tracker, TrackerConfig};
use crate::world::World;
use std::sync::{Arc, Mutex};

/// Longest piece of the inner plant between two clearance checks, s.
pub const CHECK_STEP_S: f64 = 0.005;

/// Default radius of the body in m: the Crazyflie 2.1 is 92 mm motor to motor, so its rotors
/// reach about 5 cm from the centre.
pub const BODY_RADIUS_M: f64 = 0.05;

/// Where the controller's obstacle estimates come from.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
// Settings, built once per run: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
pub enum ObstacleSource {
    /// The true obstacles and walls (for tests and as the best case).
    Truth,
    /// The multi-ranger deck and the tracker.
    Ranger(RangerConfig, TrackerConfig),
}

impl ObstacleSource {
    /// The deck and tracker with their default settings.
    pub fn ranger() -> Self {
        Self::Ranger(RangerConfig::default(), TrackerConfig::default())
    }

    /// `truth` or `ranger`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Ranger(..) => "ranger",
        }
    }
}

/// A cloneable handle on the latest obstacle estimates, shared between the plant (which
/// publishes) and the controller (which reads).
#[derive(Clone, Debug, Default)]
pub struct ObstacleFeed(Arc<Mutex<Estimates>>);

impl ObstacleFeed {
    /// A feed holding `e`.
    pub fn new(e: Estimates) -> Self {
        Self(Arc::new(Mutex::new(e)))
    }

    /// A copy of the latest estimates (a poisoned lock still gives its content).
    pub fn get(&self) -> Estimates {
        match self.0.lock() {
            Ok(g) => g.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }

    /// Publishes `e`.
    pub fn set(&self, e: Estimates) {
        match self.0.lock() {
            Ok(mut g) => *g = e,
            Err(p) => *p.into_inner() = e,
        }
    }
}

/// The deck and tracker of [`ObstacleSource::Ranger`].
#[derive(Clone, Debug)]
struct Perception {
    ranger: MultiRanger,
    tracker: Tracker,
}

/// A plant among obstacles (module docs).
#[derive(Debug)]
pub struct ObstaclePlant<P: Plant> {
    inner: P,
    world: World,
    source: ObstacleSource,
    perception: Option<Perception>,
    feed: ObstacleFeed,
    t: f64,
    body_radius_m: f64,
    min_clearance_m: f64,
    collision_t_s: Option<f64>,
    readings: Vec<RangerReading>,
}

impl<P: Plant> ObstaclePlant<P> {
    /// `inner` in `world`, the controller's estimates from `source` (the ranger noise drawn
    /// from `Rng::stream(seed, 0, RANGER_STREAM)`), body radius [`BODY_RADIUS_M`]. Errors name
    /// the bad field of the world or the source's settings. The first reading (with `Ranger`)
    /// is taken at t = 0, here.
    pub fn new(inner: P, world: World, source: ObstacleSource, seed: u64) -> Result<Self, String> {
        world.validate()?;
        let perception = match &source {
            ObstacleSource::Truth => None,
            ObstacleSource::Ranger(rc, tc) => Some(Perception {
                ranger: MultiRanger::new(rc.clone(), Rng::stream(seed, 0, RANGER_STREAM))?,
                tracker: Tracker::new(tc.clone())?,
            }),
        };
        let mut p = Self {
            inner,
            world,
            source,
            perception,
            feed: ObstacleFeed::default(),
            t: 0.0,
            body_radius_m: BODY_RADIUS_M,
            min_clearance_m: f64::INFINITY,
            collision_t_s: None,
            readings: Vec::new(),
        };
        p.check();
        p.perceive();
        p.publish_truth();
        Ok(p)
    }

    /// The same plant with a body radius of `r` m (`>= 0`, finite); the clearance is re-checked.
    pub fn with_body_radius_m(mut self, r: f64) -> Result<Self, String> {
        if !(r >= 0.0 && r.is_finite()) {
            return Err(format!(
                "obstacles.body_radius_m must be >= 0 and finite (got {r})"
            ));
        }
        self.body_radius_m = r;
        self.min_clearance_m = f64::INFINITY;
        self.collision_t_s = None;
        self.check();
        Ok(self)
    }

    /// The handle the controller reads the estimates from.
    pub fn feed(&self) -> ObstacleFeed {
        self.feed.clone()
    }

    /// The true world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Where the estimates come from.
    pub fn source(&self) -> &ObstacleSource {
        &self.source
    }

    /// The inner plant.
    pub fn inner(&self) -> &P {
        &self.inner
    }

    /// The tracker (with [`ObstacleSource::Ranger`]).
    pub fn tracker(&self) -> Option<&Tracker> {
        self.perception.as_ref().map(|p| &p.tracker)
    }

    /// The plant's clock in s (the sum of the `dt`s flown).
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// The body radius in m.
    pub fn body_radius_m(&self) -> f64 {
        self.body_radius_m
    }

    /// The smallest true clearance of the body so far, m (`+inf` in an empty world).
    pub fn min_clearance_m(&self) -> f64 {
        self.min_clearance_m
    }

    /// The time of the collision in s, if there was one.
    pub fn collided(&self) -> Option<f64> {
        self.collision_t_s
    }

    /// Every ranger reading so far, in time order (empty with [`ObstacleSource::Truth`]).
    pub fn readings(&self) -> &[RangerReading] {
        &self.readings
    }

    /// Updates the minimum clearance at the current instant; records a collision.
    fn check(&mut self) {
        let s = self.inner.state();
        let c = self.world.clearance(&s.pos, self.t) - self.body_radius_m;
        if c < self.min_clearance_m || c.is_nan() {
            self.min_clearance_m = c;
        }
        if self.collision_t_s.is_none() && c < 0.0 {
            self.collision_t_s = Some(self.t);
        }
    }

    /// Takes a reading if one is due, feeds the tracker and publishes its estimates.
    fn perceive(&mut self) {
        let Some(p) = self.perception.as_mut() else {
            return;
        };
        let truth = self.inner.state();
        if let Some(r) = p.ranger.poll(self.t, &truth, &self.world) {
            let pose = self.inner.measured();
            p.tracker.update(&r, &pose);
            self.feed.set(p.tracker.estimates(self.t));
            self.readings.push(r);
        }
    }

    fn publish_truth(&mut self) {
        if matches!(self.source, ObstacleSource::Truth) {
            self.feed.set(Estimates::truth(&self.world, self.t));
        }
    }
}

impl<P: Plant> Plant for ObstaclePlant<P> {
    fn state(&self) -> State {
        self.inner.state()
    }

    fn measured(&self) -> State {
        self.inner.measured()
    }

    fn halted(&self) -> Option<(f64, &'static str)> {
        self.inner
            .halted()
            .or(self.collision_t_s.map(|t| (t, "collision")))
    }

    fn advance(&mut self, cmd: &Command, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) || self.halted().is_some() {
            return;
        }
        let t_end = self.t + dt;
        while self.t < t_end - 1e-12 {
            let mut t_next = (self.t + CHECK_STEP_S).min(t_end);
            if let Some(p) = &self.perception {
                let due = p.ranger.next_due_s();
                if due > self.t + 1e-9 && due < t_next {
                    t_next = due;
                }
            }
            self.inner.advance(cmd, t_next - self.t);
            self.t = t_next;
            self.check();
            if self.collision_t_s.is_some() {
                break;
            }
            self.perceive();
            if self.inner.halted().is_some() {
                break;
            }
        }
        self.publish_truth();
    }
}
