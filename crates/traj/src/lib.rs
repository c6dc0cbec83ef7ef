//! # nanompc-traj: reference trajectories
//!
//! A [`Trajectory`] gives, at any time `t`, the reference position and its derivatives up to snap,
//! and yaw with its rate and acceleration ([`Sample`]): what differential flatness needs to build
//! a full-state reference. World frame, z up, SI units.
//!
//! | reference | type | smoothness |
//! |---|---|---|
//! | hold a point | [`Hover`] | constant |
//! | the paper's altitude steps | [`Steps`] | C3 (snap jumps where a transition meets a hold) |
//! | take off, cruise, land | [`TakeoffCruiseLand`] | C3 (same) |
//! | helix, circle, figure-8 | [`Helix`], [`Circle`], [`Figure8`] | analytic, C-infinity |
//! | the fast variants, started from rest | [`Helix::fast`], [`Figure8::fast`] ([`RampIn`]) | C4 |
//! | piecewise polynomials (Crazyswarm) | [`PiecewisePoly`] | as given |
//! | minimum snap / jerk through waypoints | [`min_snap`], [`min_jerk`] | C6 / C4 inside, C3 / C2 at the ends |
//!
//! The core is `#![no_std]` and never allocates: polynomial trajectories live in fixed-capacity
//! arrays ([`MAX_PIECES`], [`MAX_WAYPOINTS`], [`MAX_STEPS`]). The `std` feature adds the
//! trajectory files (module `file`): the Crazyswarm `uav_trajectories` CSV and a plain waypoint
//! CSV, of any length (`PiecewisePolyVec`, `min_snap_vec`), checked on load against what a
//! Crazyflie can fly ([`MAX_DURATION_S`], [`MAX_POSITION_M`], [`MAX_SPEED_M_S`],
//! [`MAX_ACCELERATION_M_S2`]).
//!
//! ## Rest-to-rest segments
//! [`Steps`] and [`TakeoffCruiseLand`] move between points along the minimum-snap rest-to-rest
//! polynomial `s(u) = 35 u^4 - 84 u^5 + 70 u^6 - 20 u^7`, `u = (t - t0) / T`: velocity,
//! acceleration and jerk are zero at both ends, so the reference is continuous up to jerk
//! everywhere (snap, which no state of the rate model depends on, jumps at segment ends).
//! Its peaks per metre of travel: speed `2.1875 / T`, acceleration `7.5132 / T^2`.

#![no_std]
#![warn(missing_docs)]

#[cfg(any(feature = "std", test))]
extern crate std;

mod cruise;
mod error;
#[cfg(feature = "std")]
pub mod file;
mod horner;
mod limits;
mod min_snap;
mod poly;
#[cfg(feature = "std")]
mod poly_vec;
mod ramp;
mod readable;
mod shapes;
mod smoothstep;
mod steps;
mod takeoff_cruise_land;

pub use cruise::cruise;
pub use error::TrajError;
#[cfg(feature = "std")]
pub use file::{FileError, FileErrorKind, FileFormat, Floor, Limits, Quantity};
pub use limits::{
    FIRMWARE_MAX_PIECES, FLOOR_TOL_M, MAX_ACCELERATION_M_S2, MAX_DURATION_S, MAX_POSITION_M,
    MAX_SPEED_M_S, MAX_YAW_RAD, MIN_INTERVAL_S, SAMPLES_PER_PIECE,
};
#[cfg(feature = "std")]
pub use min_snap::min_snap_vec;
pub use min_snap::{MAX_WAYPOINTS, Smoothness, Waypoint, min_jerk, min_snap, smooth_through};
pub use poly::{CONTINUITY_TOL, MAX_PIECES, Piece, PiecewisePoly};
#[cfg(feature = "std")]
pub use poly_vec::PiecewisePolyVec;
pub use ramp::RampIn;
pub use readable::Readable;
pub use shapes::{Circle, FAST_RAMP_S, Figure8, Helix, Hover};
pub use steps::{MAX_STEPS, Step, Steps};
pub use takeoff_cruise_land::TakeoffCruiseLand;

/// Position derivatives and yaw of a reference at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position in m.
    pub pos: [f64; 3],
    /// Velocity in m/s.
    pub vel: [f64; 3],
    /// Acceleration in m/s^2.
    pub acc: [f64; 3],
    /// Jerk in m/s^3.
    pub jerk: [f64; 3],
    /// Snap in m/s^4.
    pub snap: [f64; 3],
    /// Yaw in rad.
    pub yaw: f64,
    /// Yaw rate in rad/s.
    pub yaw_rate: f64,
    /// Yaw acceleration in rad/s^2.
    pub yaw_acc: f64,
}

impl Sample {
    /// At rest at `pos` with heading `yaw` (all derivatives zero).
    pub const fn at_rest(pos: [f64; 3], yaw: f64) -> Self {
        Self {
            pos,
            vel: [0.0; 3],
            acc: [0.0; 3],
            jerk: [0.0; 3],
            snap: [0.0; 3],
            yaw,
            yaw_rate: 0.0,
            yaw_acc: 0.0,
        }
    }
}

/// A time-parametrised reference.
pub trait Trajectory {
    /// The reference at time `t` in s (any `t`: before the start and after the end it holds).
    fn sample(&self, t: f64) -> Sample;

    /// The time in s after which the reference holds still, or `None` for an endless shape
    /// (a helix keeps climbing). A scenario may use it to choose the length of a run.
    fn duration_s(&self) -> Option<f64> {
        None
    }
}
