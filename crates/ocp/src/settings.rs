//! The solver's options: [`SolverSettings`], with the QP method ([`QpMethod`]) and the warm start
//! ([`WarmStart`]).

use crate::qp::IpmSettings;
use crate::real::Real;
use crate::status::Error;

/// How the iterate is initialised at each new control instant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum WarmStart {
    /// Start from the previous solution as it is (acados' default).
    Keep,
    /// Shift the previous solution one stage forward, repeating the last stage.
    Shift,
}

impl WarmStart {
    /// The name used in logs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            WarmStart::Keep => "keep",
            WarmStart::Shift => "shift",
        }
    }
}

/// How the QP of each SQP iteration is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum QpMethod {
    /// [`QpMethod::Condensed`] up to [`AUTO_RICCATI_FROM_N`] - 1 intervals, [`QpMethod::Riccati`] from there on.
    Auto,
    /// Full condensing and a dense Cholesky factorisation: fastest for short horizons when
    /// bounds are active (each interior-point iteration costs one small dense factorisation).
    Condensed,
    /// A Riccati recursion on the multiple-shooting structure: cost and memory linear in N.
    Riccati,
}

/// Path-constraint rows whose value at the iterate is below minus this are not linearised at
/// all (in the rows' units: 0.5 m of distance, 0.5 m/s of speed margin). An RTI step moves the
/// iterate far less; a full SQP solve linearises again at every iteration.
pub const ROW_FAR: f64 = 0.5;

/// The horizon from which [`QpMethod::Auto`] uses the Riccati recursion.
pub const AUTO_RICCATI_FROM_N: usize = 8;

impl QpMethod {
    /// The concrete method for horizon `n` (`Auto` resolved).
    pub const fn resolve(self, n: usize) -> QpMethod {
        match self {
            QpMethod::Auto => {
                if n >= AUTO_RICCATI_FROM_N || !cfg!(feature = "condensed") {
                    QpMethod::Riccati
                } else {
                    QpMethod::Condensed
                }
            }
            m => m,
        }
    }

    /// The name used in logs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            QpMethod::Auto => "auto",
            QpMethod::Condensed => "condensed",
            QpMethod::Riccati => "riccati",
        }
    }
}

/// Solver options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings<T> {
    /// Interior-point options for the QP.
    pub qp: IpmSettings<T>,
    /// Full SQP iteration limit (the paper: 200).
    pub sqp_max_iter: usize,
    /// Full SQP stops when the KKT residual is below this (the paper: 1e-4).
    pub sqp_tol: T,
    /// Initialisation of each new RTI step.
    pub warm_start: WarmStart,
    /// QP solution method.
    pub qp_method: QpMethod,
    /// When the unconstrained minimiser is inside the bounds, also compute its KKT residual
    /// (one Hessian-vector product); otherwise `qp_kkt` is reported as 0 for those steps, which
    /// is exact up to the rounding of the factorisation.
    pub check_unconstrained_kkt: bool,
    /// QPs with input bounds only: solve them with the dual active-set method on the prepared
    /// factor (`true`, the default; needs the cargo feature `active-set`, without which this is
    /// ignored) or with the interior point (`false`). QPs with path constraints try the
    /// active-set method first (with the feature; without it they go to the interior point).
    pub active_set_bounds: bool,
    /// Whether the buffer holds the dual active-set method's scratch (`true`, the default).
    /// Without it every QP that would try the active-set method goes to the interior point
    /// (each counted in [`crate::qp::Fallbacks`] with `ActiveSetError::Dimension`), and the
    /// buffer is `active_set_len(N NU, (N + 1) nc)` numbers shorter: 6,736 plus 56 per row in
    /// `f32` at N = 10 with 4 inputs, what a microcontroller with path constraints cannot spare.
    pub active_set_scratch: bool,
}

impl<T: Real> Default for SolverSettings<T> {
    fn default() -> Self {
        Self {
            qp: IpmSettings::default(),
            sqp_max_iter: 200,
            sqp_tol: T::of(1e-4),
            warm_start: WarmStart::Keep,
            qp_method: QpMethod::Auto,
            check_unconstrained_kkt: false,
            active_set_bounds: true,
            active_set_scratch: true,
        }
    }
}

impl<T: Real> SolverSettings<T> {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.qp
            .validate()
            .map_err(|_| Error::InvalidSettings("qp: tol > 0, max_iter >= 1, 0 < tau < 1"))?;
        if self.sqp_max_iter == 0 {
            return Err(Error::InvalidSettings("sqp_max_iter: must be at least 1"));
        }
        if !(self.sqp_tol > T::ZERO && self.sqp_tol.is_finite()) {
            return Err(Error::InvalidSettings(
                "sqp_tol: must be positive and finite",
            ));
        }
        Ok(())
    }
}
