//! Why a trajectory could not be built.

use core::fmt;

/// Why a trajectory could not be built. Indices are 0-based (pieces, waypoints, steps).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum TrajError {
    /// No polynomial piece.
    NoPieces,
    /// More pieces than the fixed capacity.
    TooManyPieces {
        /// The capacity.
        max: usize,
    },
    /// A piece's duration is zero, negative or not finite.
    BadDuration {
        /// The piece.
        piece: usize,
    },
    /// A piece has a coefficient that is not finite.
    NonFiniteCoefficient {
        /// The piece.
        piece: usize,
    },
    /// Piece `piece` does not start where piece `piece - 1` ends.
    Discontinuous {
        /// The later piece of the two.
        piece: usize,
        /// The axis with the largest gap: 0 x, 1 y, 2 z, 3 yaw.
        axis: usize,
        /// The gap in m (rad for yaw).
        gap: f64,
    },
    /// Fewer than two waypoints.
    TooFewWaypoints,
    /// More waypoints than [`crate::MAX_WAYPOINTS`].
    TooManyWaypoints {
        /// The capacity.
        max: usize,
    },
    /// Waypoint `index` is not strictly later than the one before.
    TimesNotIncreasing {
        /// The waypoint.
        index: usize,
    },
    /// Waypoint `index` has a time, position or yaw that is not finite.
    NonFiniteWaypoint {
        /// The waypoint.
        index: usize,
    },
    /// The minimum-derivative linear system was singular or produced non-finite coefficients.
    Singular,
    /// A parameter is out of range (its field name).
    BadParameter {
        /// The parameter.
        name: &'static str,
    },
}

impl fmt::Display for TrajError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NoPieces => write!(f, "a piecewise polynomial needs at least one piece"),
            Self::TooManyPieces { max } => write!(f, "more than {max} polynomial pieces"),
            Self::BadDuration { piece } => {
                write!(f, "piece {piece}: duration must be positive and finite")
            }
            Self::NonFiniteCoefficient { piece } => {
                write!(f, "piece {piece}: a coefficient is not finite")
            }
            Self::Discontinuous { piece, axis, gap } => write!(
                f,
                "piece {piece} starts {gap:.3e} away from where piece {} ends (axis {})",
                piece.saturating_sub(1),
                ["x", "y", "z", "yaw"].get(axis).copied().unwrap_or("?")
            ),
            Self::TooFewWaypoints => write!(f, "at least two waypoints are needed"),
            Self::TooManyWaypoints { max } => write!(f, "more than {max} waypoints"),
            Self::TimesNotIncreasing { index } => {
                write!(
                    f,
                    "waypoint {index}: time must be later than the previous one"
                )
            }
            Self::NonFiniteWaypoint { index } => {
                write!(f, "waypoint {index}: a value is not finite")
            }
            Self::Singular => write!(f, "the minimum-derivative system could not be solved"),
            Self::BadParameter { name } => write!(f, "parameter `{name}` is out of range"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for TrajError {}
