//! What a reference may ask of a quadrotor, and the longest run.
//!
//! Generous bounds that every trajectory file is checked against on load (module `file`), so
//! that a typo (`1e300`, a coefficient off by twelve orders of magnitude, a time in ms) is
//! refused where it is written instead of flying an absurd run. They are not the vehicle's own
//! limits: a 27 g Crazyflie with 0.6 N of thrust reaches at most about 20 m/s^2 horizontally
//! (2.3 g of thrust against 1 g of weight) and a few m/s in a room; its rate and thrust bounds
//! are the controller's business.

/// Longest run, and latest time a trajectory file may reach, in s (one hour).
pub const MAX_DURATION_S: f64 = 3600.0;

/// Largest `|x|`, `|y|`, `|z|` of a reference in m.
pub const MAX_POSITION_M: f64 = 1000.0;

/// Largest speed `|v|` of a reference in m/s (agile quadrotors; a Crazyflie in a room flies a
/// few m/s).
pub const MAX_SPEED_M_S: f64 = 20.0;

/// Largest acceleration `|a|` of a reference in m/s^2 (about 5 g, what agile quadrotors reach;
/// a Crazyflie's thrust gives about 2 g sideways, the controller's bounds hold it there).
pub const MAX_ACCELERATION_M_S2: f64 = 50.0;

/// Largest `|yaw|` of a reference in rad (about 160 turns).
pub const MAX_YAW_RAD: f64 = 1000.0;

/// Shortest polynomial piece or interval between waypoints in s (1 ms).
pub const MIN_INTERVAL_S: f64 = 1e-3;

/// How far a polynomial may dip below a floor between its sample points, m (1 cm): the
/// waypoints themselves must be on or above it.
pub const FLOOR_TOL_M: f64 = 0.01;

/// Points per polynomial piece at which positions, speeds and accelerations are checked
/// (besides both ends).
pub const SAMPLES_PER_PIECE: usize = 64;

/// The Crazyflie firmware's trajectory memory (4096 bytes) holds this many `poly4d` pieces of
/// 132 bytes: the limit of a trajectory uploaded to the firmware (docs/firmware.md). On the host
/// a trajectory file may have any number of pieces.
pub const FIRMWARE_MAX_PIECES: usize = 31;
