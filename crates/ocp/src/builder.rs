//! Building a solver: [`RtiSolver::builder`], then the parts that are not the defaults, then
//! [`RtiBuilder::buffer_len`] and [`RtiBuilder::build`].
//!
//! The builder holds everything that sizes the solver (horizon, QP method, constraint rows), so
//! the buffer length it reports and the solver it builds come from the same [`Dims`]: a buffer of
//! [`RtiBuilder::buffer_len`] numbers is always enough.
//!
//! ```
//! use nanompc_ocp::{Dims, Erk, LsqCost, Model, Ocp, QpMethod, RtiSolver, Scalar, SolverSettings};
//!
//! struct DoubleIntegrator;
//! impl Model<f32, 2, 1> for DoubleIntegrator {
//!     type Param = ();
//!     fn dynamics<S: Scalar<f32>>(&self, x: &[S; 2], u: &[S; 1], _: &(), dx: &mut [S; 2]) {
//!         dx[0] = x[1];
//!         dx[1] = u[0];
//!     }
//!     fn safe_input(&self, _: &()) -> [f32; 1] { [0.0] }
//! }
//!
//! let ocp = Ocp {
//!     n: 10,
//!     tf: 1.0,
//!     cost: LsqCost::diagonal([10.0, 1.0], [0.1], [10.0, 1.0]),
//!     u_min: [-1.0],
//!     u_max: [1.0],
//! };
//! let settings = SolverSettings { qp_method: QpMethod::Riccati, ..SolverSettings::default() };
//! let builder = RtiSolver::builder(DoubleIntegrator, ocp)
//!     .integrator(Erk::rk4(2))
//!     .settings(settings);
//! // On a microcontroller: a static array, sized by the const fn `Dims::buffer_len`.
//! const LEN: usize = Dims::new(2, 1, 10).with_method(QpMethod::Riccati).buffer_len();
//! let mut buf = [0.0f32; LEN];
//! assert_eq!(builder.buffer_len(), LEN);
//! let mut solver = builder.build(&mut buf[..]).unwrap();
//! solver.initialize(&[1.0, 0.0], &[0.0]);
//! solver.prepare().unwrap();
//! let info = solver.feedback(&[1.0, 0.0]).unwrap();
//! assert_eq!(info.status, nanompc_ocp::Status::Converged);
//! ```

use crate::constraints::{NoConstraints, PathConstraints};
use crate::integrator::{Erk, Integrator};
use crate::model::Model;
use crate::ocp::{LsqCost, Ocp};
use crate::qp::active_set::WarmSet;
use crate::qp::strategy::Fallbacks;
use crate::real::Real;
use crate::rti::QpMethod;
use crate::rti::{RtiSolver, SolverSettings};
use crate::status::Error;
use crate::workspace::Dims;
use crate::workspace::Layout;

/// Everything a solver is built from except its buffer (see [`RtiSolver::builder`]).
#[derive(Clone, Copy, Debug)]
#[must_use]
pub struct RtiBuilder<T, M, I, C, const NX: usize, const NU: usize>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    parts: Parts<T, M, I, C, NX, NU>,
}

/// The builder's fields, moved into the solver.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Parts<T, M, I, C, const NX: usize, const NU: usize>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    pub(crate) model: M,
    pub(crate) param: M::Param,
    pub(crate) ocp: Ocp<T, NX, NU>,
    pub(crate) integrator: I,
    pub(crate) constraints: C,
    pub(crate) settings: SolverSettings<T>,
}

impl<T, M, I, C, const NX: usize, const NU: usize> Parts<T, M, I, C, NX, NU>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    /// The same parts with the integrator and constraints `f` makes of the old ones.
    fn replace<I2, C2>(self, f: impl FnOnce(I, C) -> (I2, C2)) -> Parts<T, M, I2, C2, NX, NU> {
        let (integrator, constraints) = f(self.integrator, self.constraints);
        Parts {
            model: self.model,
            param: self.param,
            ocp: self.ocp,
            integrator,
            constraints,
            settings: self.settings,
        }
    }
}

/// The placeholder storage type of [`RtiSolver::builder`]'s `Self` (a builder has no buffer yet).
pub type NoBuffer = [(); 0];

impl<T, M, const NX: usize, const NU: usize> RtiSolver<T, M, Erk<T, 4>, NoBuffer, NX, NU>
where
    T: Real,
    M: Model<T, NX, NU>,
{
    /// A builder for a solver of `ocp` on `model` with the defaults: the model's
    /// `Param::default()`, classic RK4 with one step per interval, no path constraints,
    /// [`SolverSettings::default`]. (For a parameter type without a default:
    /// [`Self::builder_with_param`].)
    pub fn builder(
        model: M,
        ocp: Ocp<T, NX, NU>,
    ) -> RtiBuilder<T, M, Erk<T, 4>, NoConstraints, NX, NU>
    where
        M::Param: Default,
    {
        Self::builder_with_param(model, M::Param::default(), ocp)
    }

    /// [`Self::builder`] with the model's parameters `param`.
    pub fn builder_with_param(
        model: M,
        param: M::Param,
        ocp: Ocp<T, NX, NU>,
    ) -> RtiBuilder<T, M, Erk<T, 4>, NoConstraints, NX, NU> {
        RtiBuilder {
            parts: Parts {
                model,
                param,
                ocp,
                integrator: Erk::rk4(1),
                constraints: NoConstraints,
                settings: SolverSettings::default(),
            },
        }
    }
}

impl<T, M, I, C, const NX: usize, const NU: usize> RtiBuilder<T, M, I, C, NX, NU>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
    C: PathConstraints<T, NX, NU>,
{
    /// The integrator of the shooting intervals.
    pub fn integrator<I2: Integrator<T, M, NX, NU>>(
        self,
        integrator: I2,
    ) -> RtiBuilder<T, M, I2, C, NX, NU> {
        RtiBuilder {
            parts: self.parts.replace(|_, c| (integrator, c)),
        }
    }

    /// Soft path constraints (see [`crate::constraints`]); their `rows()` size the buffer.
    pub fn constraints<C2: PathConstraints<T, NX, NU>>(
        self,
        constraints: C2,
    ) -> RtiBuilder<T, M, I, C2, NX, NU> {
        RtiBuilder {
            parts: self.parts.replace(|i, _| (i, constraints)),
        }
    }

    /// Solver settings (the QP method among them sizes the buffer).
    pub fn settings(mut self, settings: SolverSettings<T>) -> Self {
        self.parts.settings = settings;
        self
    }

    /// The model's parameters.
    pub fn param(mut self, param: M::Param) -> Self {
        self.parts.param = param;
        self
    }

    /// The sizes of the solver this builds.
    pub fn dims(&self) -> Dims {
        dims_of::<T, C, NX, NU>(
            &self.parts.ocp,
            &self.parts.settings,
            &self.parts.constraints,
        )
    }

    /// The number of `T`s [`Self::build`]'s buffer needs.
    pub fn buffer_len(&self) -> usize {
        self.dims().buffer_len()
    }

    /// The solver over `buf` (any `AsMut<[T]>`: a `&'static mut [f32]` on a microcontroller, a
    /// `Vec` on a host), at least [`Self::buffer_len`] long. Checks the problem, the settings and
    /// the constraints' penalties; [`Error::BufferTooSmall`] for a short buffer.
    pub fn build<B: AsMut<[T]> + AsRef<[T]>>(
        self,
        buf: B,
    ) -> Result<RtiSolver<T, M, I, B, NX, NU, C>, Error> {
        RtiSolver::from_parts(self.parts, buf)
    }

    /// The solver over a buffer of its own on the heap, of exactly [`Self::buffer_len`] numbers.
    #[cfg(feature = "alloc")]
    pub fn build_owned(self) -> Result<RtiSolver<T, M, I, alloc::vec::Vec<T>, NX, NU, C>, Error> {
        let len = self.buffer_len();
        self.build(alloc::vec![T::ZERO; len])
    }
}

/// The sizes of a solver of `ocp` with `settings` and `constraints` (the one place they are
/// derived: the builder's buffer length and the solver's layout both come from here).
pub(crate) fn dims_of<T, C, const NX: usize, const NU: usize>(
    ocp: &Ocp<T, NX, NU>,
    settings: &SolverSettings<T>,
    constraints: &C,
) -> Dims
where
    T: Real,
    C: PathConstraints<T, NX, NU>,
{
    let d = Dims::new(NX, NU, ocp.n)
        .with_method(settings.qp_method)
        .with_rows(constraints.rows());
    if settings.active_set_scratch {
        d
    } else {
        d.without_active_set()
    }
}

/// The stage weights `Q`, `S`, `R` of `cost` scaled by the interval `dt` (the stage terms of the
/// cost are), written into `q`, `s`, `r`.
pub(crate) fn scale_stage_weights<T: Real, const NX: usize, const NU: usize>(
    cost: &LsqCost<T, NX, NU>,
    dt: T,
    q: &mut [[T; NX]; NX],
    s: &mut [[T; NX]; NU],
    r: &mut [[T; NU]; NU],
) {
    for (o, v) in q.iter_mut().flatten().zip(cost.q.iter().flatten()) {
        *o = *v * dt;
    }
    for (o, v) in s.iter_mut().flatten().zip(cost.s.iter().flatten()) {
        *o = *v * dt;
    }
    for (o, v) in r.iter_mut().flatten().zip(cost.r.iter().flatten()) {
        *o = *v * dt;
    }
}

impl<T, M, I, B, C, const NX: usize, const NU: usize> RtiSolver<T, M, I, B, NX, NU, C>
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
    B: AsMut<[T]> + AsRef<[T]>,
    C: PathConstraints<T, NX, NU>,
{
    /// Builds the solver from the builder's parts (checked there: see [`RtiBuilder::build`]).
    pub(crate) fn from_parts(parts: Parts<T, M, I, C, NX, NU>, mut buf: B) -> Result<Self, Error> {
        let Parts {
            model,
            param,
            ocp,
            integrator,
            constraints,
            settings,
        } = parts;
        ocp.validate()?;
        settings.validate()?;
        if NX == 0 || NU == 0 {
            return Err(Error::InvalidSettings(
                "dimensions: NX and NU must be at least 1",
            ));
        }
        let nc = constraints.rows();
        let dims = dims_of::<T, C, NX, NU>(&ocp, &settings, &constraints);
        let method = dims.method;
        if method == QpMethod::Condensed && !cfg!(feature = "condensed") {
            return Err(Error::InvalidSettings(
                "qp_method: condensed is not built in (feature `condensed`)",
            ));
        }
        if nc > C::MAX_ROWS {
            return Err(Error::InvalidSettings(
                "constraints: rows() exceeds PathConstraints::MAX_ROWS",
            ));
        }
        let layout = Layout::of(&dims);
        if buf.as_mut().len() < layout.len() {
            return Err(Error::BufferTooSmall);
        }
        for i in 0..nc {
            let (l1, l2) = constraints.penalty(i);
            if !(l1 >= T::ZERO && l2 >= T::ZERO && l1 + l2 > T::ZERO && (l1 + l2).is_finite()) {
                return Err(Error::InvalidSettings(
                    "constraint penalty: l1 >= 0, l2 >= 0, finite, not both 0",
                ));
            }
        }
        let dt = ocp.dt();
        let (mut q_dt, mut s_dt, mut r_dt) = (
            [[T::ZERO; NX]; NX],
            [[T::ZERO; NX]; NU],
            [[T::ZERO; NU]; NU],
        );
        scale_stage_weights(&ocp.cost, dt, &mut q_dt, &mut s_dt, &mut r_dt);
        buf.as_mut().iter_mut().for_each(|v| *v = T::ZERO);
        let u_safe = model.safe_input(&param);
        let mut s = Self {
            constraints,
            dims,
            layout,
            last_step: T::INFINITY,
            fallbacks: Fallbacks::default(),
            warm_set: WarmSet::default(),
            model,
            integrator,
            param,
            ocp,
            settings,
            buf,
            method,
            dt,
            q_dt,
            s_dt,
            r_dt,
            prepared: false,
            fresh_solution: false,
            u0: u_safe,
        };
        s.initialize(&[T::ZERO; NX], &u_safe);
        Ok(s)
    }
}
