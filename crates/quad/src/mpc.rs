//! The quadrotor MPC: the engine's RTI solver on the rate model, built from a vehicle and
//! settings. The simulator, the onboard firmware, the comparison crate and the benchmarks all
//! build it here.
//!
//! The problem is BENCHMARK.md's: the rate model ([`RateModel`], `x = [p, q, v]`,
//! `u = [T, w]`), diagonal least-squares weights on `[x; u]` and `x_N`, the thrust bounds of the
//! vehicle and a symmetric body-rate bound, `N` intervals over `tf`, explicit Runge-Kutta with the
//! rate model's structured sensitivities ([`RateErk`]).
//!
//! ```
//! use nanompc_quad::mpc::{self, MpcSettings, MpcVehicle};
//! use nanompc_quad::Vehicle;
//!
//! let vehicle = MpcVehicle::<f64>::of(&Vehicle::REFERENCE);
//! let settings = MpcSettings::<f64>::reference(10);
//! let mut solver = mpc::builder(&vehicle, &settings).unwrap().build_owned().unwrap();
//! let x0 = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
//! solver.initialize(&x0, &vehicle.hover_input());
//! // Reference: hover 0.5 m higher.
//! let mut xref = x0;
//! xref[2] = 1.5;
//! for k in 0..10 {
//!     solver.set_reference(k, &xref, &vehicle.hover_input()).unwrap();
//! }
//! solver.set_terminal_reference(&xref);
//! solver.prepare().unwrap();
//! solver.feedback(&x0).unwrap();
//! // It climbs: more thrust than hover.
//! assert!(solver.command()[0] > vehicle.hover_thrust_n());
//! ```
//!
//! On a microcontroller the buffer is a static array of [`buffer_len`] numbers (a `const fn`)
//! and the solver is built with [`nanompc_ocp::RtiBuilder::build`] over it; every number of
//! [`MpcVehicle`] and [`MpcSettings`] can be made in `const` context in `f32`, so no `f64`
//! conversion runs on the target.

use crate::params::Vehicle;
use crate::rate_model::{NU, NX, RateModel, RateParams};
use crate::rate_sens::RateErk;
use nanompc_ocp::ocp::validate_input_bounds;
use nanompc_ocp::{
    AnyErk, Dims, Error, Integrator, IpmSettings, LsqCost, Model, NoConstraints, Ocp, QpMethod,
    Real, RtiBuilder, RtiSolver, SolverSettings, WarmStart,
};

/// The reference problem's stage weight `W` on `[p, q, v, T, w]` (BENCHMARK.md).
pub const W_REFERENCE: [f64; NX + NU] = [
    100.0, 100.0, 100.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 10.0, 0.1, 0.1, 0.1,
];

/// What the MPC needs of a vehicle, in the solver's scalar: mass and gravity for the model, the
/// input bounds for the QP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcVehicle<T> {
    /// Mass in kg.
    pub mass_kg: T,
    /// Gravitational acceleration in m/s^2.
    pub gravity_m_s2: T,
    /// Lower bound of the total thrust in N.
    pub thrust_min_n: T,
    /// Upper bound of the total thrust in N.
    pub thrust_max_n: T,
    /// Symmetric bound of each body rate in rad/s.
    pub rate_max_rad_s: T,
}

impl MpcVehicle<f64> {
    /// The values of `v`.
    pub const fn of(v: &Vehicle) -> Self {
        Self {
            mass_kg: v.mass_kg,
            gravity_m_s2: v.gravity_m_s2,
            thrust_min_n: v.thrust_min_n,
            thrust_max_n: v.thrust_max_n,
            rate_max_rad_s: v.rate_max_rad_s,
        }
    }
}

impl MpcVehicle<f32> {
    /// The values of `v`, rounded to `f32` (in `const` context: folded at compile time).
    pub const fn of(v: &Vehicle) -> Self {
        Self {
            mass_kg: v.mass_kg as f32,
            gravity_m_s2: v.gravity_m_s2 as f32,
            thrust_min_n: v.thrust_min_n as f32,
            thrust_max_n: v.thrust_max_n as f32,
            rate_max_rad_s: v.rate_max_rad_s as f32,
        }
    }
}

impl<T: Real> MpcVehicle<T> {
    /// Hover thrust `m g` in N.
    pub fn hover_thrust_n(&self) -> T {
        self.mass_kg * self.gravity_m_s2
    }

    /// The hover input `[m g, 0, 0, 0]` (the input reference and first guess).
    pub fn hover_input(&self) -> [T; NU] {
        [self.hover_thrust_n(), T::ZERO, T::ZERO, T::ZERO]
    }

    /// The input bounds: thrust, and the symmetric body-rate bound.
    pub fn input_bounds(&self) -> ([T; NU], [T; NU]) {
        let r = self.rate_max_rad_s;
        (
            [self.thrust_min_n, -r, -r, -r],
            [self.thrust_max_n, r, r, r],
        )
    }

    /// The rate model's parameters; the mass must be positive and finite.
    pub fn params(&self) -> Result<RateParams<T>, Error> {
        if !(self.mass_kg > T::ZERO && self.mass_kg.is_finite()) {
            return Err(Error::InvalidSettings("mass: must be positive and finite"));
        }
        Ok(RateParams {
            mass_kg: self.mass_kg,
            gravity_m_s2: self.gravity_m_s2,
        })
    }
}

/// Everything about the MPC that is not the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcSettings<T> {
    /// Shooting intervals `N`.
    pub horizon: usize,
    /// Horizon length in s (`dt = tf / N`).
    pub tf_s: T,
    /// Stage weights (diagonal of `W`) on `[x; u]`.
    pub w_stage: [T; NX + NU],
    /// Terminal weights (diagonal of `W_N`) on `x`.
    pub w_terminal: [T; NX],
    /// Runge-Kutta stages (1 to 4).
    pub rk_stages: usize,
    /// Runge-Kutta steps per shooting interval.
    pub rk_steps: usize,
    /// Runge-Kutta steps of the sensitivities (the Jacobians `A`, `B`), at most `rk_steps`;
    /// `None`: `rk_steps` (exact Jacobians). The gaps always use `rk_steps`
    /// ([`RateErk::with_sens_steps`]).
    pub rk_sens_steps: Option<usize>,
    /// QP tolerance.
    pub qp_tol: T,
    /// QP iteration limit.
    pub qp_max_iter: usize,
    /// How the QP is solved (`Auto`: by horizon).
    pub qp_method: QpMethod,
    /// Initialisation of each new RTI step.
    pub warm_start: WarmStart,
    /// Full SQP (`solve`) stops at this KKT residual.
    pub sqp_tol: T,
    /// QPs with input bounds only by the dual active-set method (see
    /// [`SolverSettings::active_set_bounds`]).
    pub active_set_bounds: bool,
}

impl<T: Real> MpcSettings<T> {
    /// The reference problem of BENCHMARK.md with `n` intervals over 1 s: [`W_REFERENCE`],
    /// RK4 with 3 steps, the engine's default QP tolerance (1e-8 in `f64`, 1e-5 in `f32`) and 50
    /// iterations, QP method by horizon, warm start `Keep`.
    pub fn reference(n: usize) -> Self {
        let w = W_REFERENCE.map(T::of);
        let mut w_terminal = [T::ZERO; NX];
        w_terminal.copy_from_slice(&w[..NX]);
        let d = SolverSettings::<T>::default();
        Self {
            horizon: n,
            tf_s: T::ONE,
            w_stage: w,
            w_terminal,
            rk_stages: 4,
            rk_steps: 3,
            rk_sens_steps: None,
            qp_tol: d.qp.tol,
            qp_max_iter: d.qp.max_iter,
            qp_method: QpMethod::Auto,
            warm_start: WarmStart::Keep,
            sqp_tol: d.sqp_tol,
            active_set_bounds: d.active_set_bounds,
        }
    }

    /// The shooting interval `tf / N` in s.
    pub fn dt_s(&self) -> T {
        self.tf_s / T::from_usize(self.horizon)
    }

    /// The diagonal weights.
    pub fn cost(&self) -> LsqCost<T, NX, NU> {
        let mut w_x = [T::ZERO; NX];
        let mut w_u = [T::ZERO; NU];
        w_x.copy_from_slice(&self.w_stage[..NX]);
        w_u.copy_from_slice(&self.w_stage[NX..]);
        LsqCost::diagonal(w_x, w_u, self.w_terminal)
    }

    /// The engine's settings.
    pub fn solver_settings(&self) -> SolverSettings<T> {
        SolverSettings {
            qp: IpmSettings {
                tol: self.qp_tol,
                max_iter: self.qp_max_iter,
                ..IpmSettings::default()
            },
            warm_start: self.warm_start,
            qp_method: self.qp_method,
            sqp_tol: self.sqp_tol,
            active_set_bounds: self.active_set_bounds,
            ..SolverSettings::default()
        }
    }
}

/// The problem: horizon, the diagonal weights, the vehicle's input bounds.
pub fn ocp<T: Real>(v: &MpcVehicle<T>, s: &MpcSettings<T>) -> Ocp<T, NX, NU> {
    let (u_min, u_max) = v.input_bounds();
    Ocp {
        n: s.horizon,
        tf: s.tf_s,
        cost: s.cost(),
        u_min,
        u_max,
    }
}

/// The builder of the quadrotor MPC: the rate model with `v`'s parameters, [`ocp`], `s`'s
/// engine settings and the structured Runge-Kutta integrator, no path constraints (add them with
/// `.constraints(QuadConstraints)`, swap the integrator with `.integrator(..)`). Checks the mass,
/// the input bounds and the integrator here; the rest is checked by `build`.
pub fn builder<T: Real>(
    v: &MpcVehicle<T>,
    s: &MpcSettings<T>,
) -> Result<RtiBuilder<T, RateModel, RateErk<T>, NoConstraints, NX, NU>, Error> {
    let param = v.params()?;
    let (u_min, u_max) = v.input_bounds();
    validate_input_bounds(&u_min, &u_max)?;
    let integrator = rate_erk(s)?;
    Ok(RtiSolver::builder_with_param(RateModel, param, ocp(v, s))
        .integrator(integrator)
        .settings(s.solver_settings()))
}

/// `s`'s Runge-Kutta method with the rate model's structured sensitivities.
fn rate_erk<T: Real>(s: &MpcSettings<T>) -> Result<RateErk<T>, Error> {
    RateErk::with_stages(s.rk_stages, s.rk_steps)
        .and_then(|e| e.with_sens_steps(s.rk_sens_steps.unwrap_or(s.rk_steps)))
        .ok_or(BAD_INTEGRATOR)
}

const BAD_INTEGRATOR: Error =
    Error::InvalidSettings("integrator: stages 1..=4, steps >= 1, 1 <= sensitivity steps <= steps");

/// The buffer length of an MPC without path constraints at horizon `n` with QP method `method`
/// (a `const fn`: the size of a static buffer).
pub const fn buffer_len(n: usize, method: QpMethod) -> usize {
    Dims::new(NX, NU, n).with_method(method).buffer_len()
}

/// How the shooting intervals' Jacobians are computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sensitivities {
    /// The rate model's structure-exploiting integrator ([`RateErk`]), the default.
    #[default]
    Structured,
    /// The generic integrator with dual numbers ([`AnyErk`]), as for any user model.
    Dual,
}

impl Sensitivities {
    /// The name used in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Sensitivities::Structured => "structured",
            Sensitivities::Dual => "dual",
        }
    }
}

/// The MPC's integrator with either kind of sensitivities, one type (static dispatch by `match`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateIntegrator<T> {
    /// Structure-exploiting.
    Structured(RateErk<T>),
    /// Generic dual numbers.
    Dual(AnyErk<T>),
}

impl<T: Real> RateIntegrator<T> {
    /// `s`'s Runge-Kutta method with sensitivities `sens`.
    pub fn of(s: &MpcSettings<T>, sens: Sensitivities) -> Result<Self, Error> {
        Ok(match sens {
            Sensitivities::Structured => RateIntegrator::Structured(rate_erk(s)?),
            Sensitivities::Dual => RateIntegrator::Dual(
                AnyErk::with_stages(s.rk_stages, s.rk_steps).ok_or(BAD_INTEGRATOR)?,
            ),
        })
    }
}

impl<T: Real> Integrator<T, RateModel, NX, NU> for RateIntegrator<T> {
    fn simulate(
        &self,
        m: &RateModel,
        p: &<RateModel as Model<T, NX, NU>>::Param,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
    ) -> [T; NX] {
        match self {
            RateIntegrator::Structured(i) => i.simulate(m, p, x, u, h),
            RateIntegrator::Dual(i) => i.simulate(m, p, x, u, h),
        }
    }
    fn simulate_sens(
        &self,
        m: &RateModel,
        p: &<RateModel as Model<T, NX, NU>>::Param,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
        a: &mut [[T; NX]; NX],
        b: &mut [[T; NU]; NX],
    ) -> [T; NX] {
        match self {
            RateIntegrator::Structured(i) => i.simulate_sens(m, p, x, u, h, a, b),
            RateIntegrator::Dual(i) => i.simulate_sens(m, p, x, u, h, a, b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_problem_as_benchmark_md_states_it() {
        let v = MpcVehicle::<f64>::of(&Vehicle::REFERENCE);
        let s = MpcSettings::<f64>::reference(10);
        let p = ocp(&v, &s);
        assert_eq!(p.n, 10);
        assert_eq!(p.dt(), 0.1);
        assert_eq!(p.u_max, [0.6, RATE_MAX, RATE_MAX, RATE_MAX]);
        assert_eq!(p.u_min, [0.0, -RATE_MAX, -RATE_MAX, -RATE_MAX]);
        assert_eq!(p.cost.q[0][0], 100.0);
        assert_eq!(p.cost.r[0][0], 10.0);
        assert_eq!(p.cost.r[3][3], 0.1);
        assert_eq!(p.cost.q_n[7][7], 10.0);
        assert_eq!(s.qp_tol, 1e-8);
        assert_eq!(MpcSettings::<f32>::reference(10).qp_tol, 1e-5);
        assert!((v.hover_thrust_n() - 0.027 * 9.81).abs() < 1e-15);
    }

    const RATE_MAX: f64 = crate::params::RATE_MAX_PAPER;

    #[test]
    fn bad_vehicles_and_integrators_are_refused() {
        let s = MpcSettings::<f64>::reference(10);
        let mut v = MpcVehicle::<f64>::of(&Vehicle::REFERENCE);
        v.mass_kg = 0.0;
        assert!(matches!(builder(&v, &s), Err(Error::InvalidSettings(m)) if m.contains("mass")));
        let mut v = MpcVehicle::<f64>::of(&Vehicle::REFERENCE);
        v.thrust_max_n = v.thrust_min_n;
        assert!(matches!(builder(&v, &s), Err(Error::InvalidSettings(m)) if m.contains("bounds")));
        let v = MpcVehicle::<f64>::of(&Vehicle::REFERENCE);
        let mut bad = s;
        bad.rk_stages = 5;
        assert!(
            matches!(builder(&v, &bad), Err(Error::InvalidSettings(m)) if m.contains("integrator"))
        );
        assert!(RateIntegrator::of(&bad, Sensitivities::Dual).is_err());
    }

    #[test]
    fn the_static_length_is_the_builders() {
        let v = MpcVehicle::<f32>::of(&Vehicle::CF21_BARE);
        for n in [5, 10, 20] {
            let mut s = MpcSettings::<f32>::reference(n);
            for m in [QpMethod::Auto, QpMethod::Riccati] {
                s.qp_method = m;
                assert_eq!(builder(&v, &s).unwrap().buffer_len(), buffer_len(n, m));
            }
        }
    }
}
