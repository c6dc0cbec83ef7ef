//! Outcomes of a solve: [`Status`] for how a successful call ended, [`Error`] for why it failed.

use crate::qp::QpError;
use crate::qp::active_set::ActiveSetError;

/// How a solve that produced a usable input ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The QP (RTI) or the NLP (full SQP) was solved to its tolerance.
    Converged,
    /// Full SQP stopped at its iteration limit; the iterate is the last one.
    MaxIterations,
    /// The QP stopped at its iteration limit; its (strictly feasible) last iterate was applied.
    QpNotConverged,
    /// Solved, but the path constraints could not all be met: the soft slacks are positive
    /// (`SolveInfo::slack_max` says by how much).
    Softened,
}

/// Why a call failed. After any error the solver's command is the model's safe input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// The measured state contains NaN or infinity.
    NonFiniteState,
    /// A reference contains NaN or infinity.
    NonFiniteReference,
    /// Integration, condensing or the QP produced NaN or infinity (the iterate is reset).
    NonFiniteResult,
    /// The condensed Hessian or a Newton matrix was not positive definite.
    Factorisation,
    /// The work buffer is shorter than [`crate::Dims::buffer_len`] asks for.
    BufferTooSmall,
    /// A stage index at or past the horizon.
    StageOutOfRange,
    /// A setting or problem field is out of range; the name says which.
    InvalidSettings(&'static str),
    /// `feedback` was called without a successful `prepare` since the last feedback.
    NotPrepared,
    /// A path constraint or its Jacobian is NaN or infinite at the iterate.
    NonFiniteConstraint,
    /// The QP solver failed; the [`QpError`] (also [`core::error::Error::source`]) says how.
    Qp(QpError),
}

/// What one RTI feedback or one full SQP solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo<T> {
    /// How it ended.
    pub status: Status,
    /// SQP iterations (1 for an RTI step).
    pub sqp_iterations: usize,
    /// Interior-point iterations, summed over SQP iterations (0 when the unconstrained minimiser
    /// was inside the bounds).
    pub qp_iterations: usize,
    /// Final KKT residual of the (last) QP.
    pub qp_kkt: T,
    /// NLP KKT residual: max of the gaps, the initial-state mismatch and the projected reduced
    /// gradient, evaluated at the last linearisation (full SQP only; NaN after an RTI step).
    /// With path constraints the reduced gradient is replaced by the last SQP step `|du|_inf`.
    pub kkt: T,
    /// The largest soft slack of the path constraints in the (last) QP: by how much the
    /// linearised constraints are violated (0 without constraints or when all are met).
    pub slack_max: T,
    /// Whether the path constraints shaped the (last) QP's solution: the unconstrained step
    /// violated one of them.
    pub constraints_active: bool,
    /// Why the dual active-set method last gave up on a QP of this call (the interior point
    /// solved that QP instead); `None` when it never did. Counted over the solver's life in
    /// [`crate::RtiSolver::active_set_fallbacks`].
    pub active_set_fallback: Option<ActiveSetError>,
}

impl core::error::Error for Error {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Error::Qp(e) => Some(e),
            _ => None,
        }
    }
}

impl core::error::Error for QpError {}

impl core::fmt::Display for QpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            QpError::NonFiniteData => "QP data not finite",
            QpError::EmptyBox => "QP bounds: a lower bound not below its upper bound",
            QpError::Factorisation => "QP Newton matrix not positive definite",
            QpError::Dimension => "QP work space too short",
            QpError::InvalidSettings => "QP settings: tol > 0, max_iter >= 1, 0 < tau < 1",
            #[allow(unreachable_patterns)]
            _ => "QP error",
        })
    }
}

impl From<QpError> for Error {
    fn from(e: QpError) -> Self {
        Error::Qp(e)
    }
}

impl Error {
    /// Whether the failure was numerical (non-finite numbers or a matrix not positive
    /// definite), after which the solver resets its iterate to the measured state.
    pub fn is_numerical(&self) -> bool {
        matches!(
            self,
            Error::NonFiniteResult
                | Error::Factorisation
                | Error::Qp(QpError::NonFiniteData | QpError::Factorisation)
        )
    }
}

impl Status {
    /// A short machine-readable name (`converged`, `max_iterations`, `qp_not_converged`,
    /// `softened`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "max_iterations",
            Status::QpNotConverged => "qp_not_converged",
            Status::Softened => "softened",
        }
    }
}

impl Error {
    /// A short machine-readable name (`non_finite_state`, ..., `qp_factorisation_failed`: a QP
    /// error's name starts with `qp_`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Error::NonFiniteState => "non_finite_state",
            Error::NonFiniteReference => "non_finite_reference",
            Error::NonFiniteResult => "non_finite_result",
            Error::Factorisation => "factorisation_failed",
            Error::BufferTooSmall => "buffer_too_small",
            Error::StageOutOfRange => "stage_out_of_range",
            Error::InvalidSettings(_) => "invalid_settings",
            Error::NotPrepared => "not_prepared",
            Error::NonFiniteConstraint => "non_finite_constraint",
            Error::Qp(e) => match e {
                QpError::NonFiniteData => "qp_non_finite_data",
                QpError::EmptyBox => "qp_empty_box",
                QpError::Factorisation => "qp_factorisation_failed",
                QpError::Dimension => "qp_work_space_too_short",
                QpError::InvalidSettings => "qp_invalid_settings",
                #[allow(unreachable_patterns)]
                _ => "qp_failed",
            },
        }
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::NonFiniteState => f.write_str("non-finite measured state"),
            Error::NonFiniteReference => f.write_str("non-finite reference"),
            Error::NonFiniteResult => f.write_str("non-finite result"),
            Error::Factorisation => {
                f.write_str("factorisation failed (matrix not positive definite)")
            }
            Error::BufferTooSmall => f.write_str("work buffer too small"),
            Error::StageOutOfRange => f.write_str("stage index out of range"),
            Error::InvalidSettings(what) => write!(f, "invalid setting: {what}"),
            Error::NotPrepared => f.write_str("feedback called before prepare"),
            Error::NonFiniteConstraint => f.write_str("non-finite path constraint"),
            Error::Qp(e) => write!(f, "QP solver failed: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::error::Error as _;

    extern crate std;
    use std::string::ToString;

    #[test]
    fn a_qp_error_is_kept_as_the_cause() {
        let e = Error::from(QpError::Factorisation);
        assert_eq!(e, Error::Qp(QpError::Factorisation));
        let cause = e.source().expect("a QP failure has a cause");
        assert_eq!(
            cause.downcast_ref::<QpError>(),
            Some(&QpError::Factorisation)
        );
        assert_eq!(
            e.to_string(),
            "QP solver failed: QP Newton matrix not positive definite"
        );
        assert_eq!(e.as_str(), "qp_factorisation_failed");
        assert!(e.is_numerical());
        assert!(!Error::Qp(QpError::Dimension).is_numerical());
        // The solver's own errors have no cause.
        assert!(Error::NonFiniteState.source().is_none());
        assert!(Error::NonFiniteResult.is_numerical() && !Error::NotPrepared.is_numerical());
    }
}
