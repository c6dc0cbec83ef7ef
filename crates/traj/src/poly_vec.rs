//! Piecewise polynomials of any length, on the heap (feature `std`): what trajectory files load
//! into on the host.

use crate::poly::{check_pieces, fill_knots, sample_pieces};
use crate::{Piece, PiecewisePoly, Sample, TrajError, Trajectory};
use std::vec::Vec;

/// [`PiecewisePoly`] without a capacity: the same pieces, knots and holds, in `Vec`s.
#[derive(Clone, Debug, PartialEq)]
pub struct PiecewisePolyVec {
    pieces: Vec<Piece>,
    /// `knots[i]` is the start time of piece `i` in s.
    knots: Vec<f64>,
    end_s: f64,
}

impl PiecewisePolyVec {
    /// The trajectory of `pieces`, starting at t = 0; errors as [`PiecewisePoly::from_pieces`]
    /// except [`TrajError::TooManyPieces`].
    pub fn from_pieces(pieces: Vec<Piece>) -> Result<Self, TrajError> {
        check_pieces(&pieces)?;
        let mut out = Self {
            knots: std::vec![0.0; pieces.len()],
            pieces,
            end_s: 0.0,
        };
        out.end_s = fill_knots(&out.pieces, &mut out.knots, 0.0);
        Ok(out)
    }

    /// The same trajectory shifted to start at `start_s` (s).
    #[must_use]
    pub fn with_start(mut self, start_s: f64) -> Self {
        self.end_s = fill_knots(&self.pieces, &mut self.knots, start_s);
        self
    }

    /// The pieces.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Number of pieces (at least 1).
    pub fn len(&self) -> usize {
        self.pieces.len()
    }

    /// Always false: a trajectory has at least one piece.
    pub fn is_empty(&self) -> bool {
        self.pieces.is_empty()
    }

    /// Start time in s.
    pub fn start_s(&self) -> f64 {
        self.knots.first().copied().unwrap_or(self.end_s)
    }

    /// End time in s.
    pub fn end_s(&self) -> f64 {
        self.end_s
    }

    /// The start time of every piece, then the end time.
    pub fn knots(&self) -> impl Iterator<Item = f64> + '_ {
        self.knots
            .iter()
            .copied()
            .chain(core::iter::once(self.end_s))
    }
}

impl<const N: usize> From<&PiecewisePoly<N>> for PiecewisePolyVec {
    fn from(p: &PiecewisePoly<N>) -> Self {
        Self {
            pieces: p.pieces().to_vec(),
            knots: p.knots().take(p.len()).collect(),
            end_s: p.end_s(),
        }
    }
}

/// The same pieces at the same times.
impl<const N: usize> PartialEq<PiecewisePoly<N>> for PiecewisePolyVec {
    fn eq(&self, other: &PiecewisePoly<N>) -> bool {
        self.pieces() == other.pieces()
            && self.end_s == other.end_s()
            && self
                .knots
                .iter()
                .copied()
                .eq(other.knots().take(other.len()))
    }
}

impl Trajectory for PiecewisePolyVec {
    fn sample(&self, t: f64) -> Sample {
        sample_pieces(&self.pieces, &self.knots, self.end_s, t)
    }

    fn duration_s(&self) -> Option<f64> {
        Some(self.end_s)
    }
}
