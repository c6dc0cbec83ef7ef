//! The onboard NMPC: the engine's RTI solver on the rate model, RK4, `f32`, over a buffer the
//! caller owns.
//!
//! On a microcontroller the buffer is a `static` array of [`OnboardNmpc::buffer_len`] numbers
//! (a `const fn`), handed over as `&'static mut [f32]`, so the controller's RAM is fixed at link
//! time and nothing is allocated.

use crate::config::OnboardConfig;
#[cfg(doc)]
use crate::constraints::OnboardConstraints;
use crate::constraints::{ObstacleError, OnboardLimits, OnboardRows};
use crate::reference::{Reference, yaw_quaternion};
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;
use nanompc_ocp::ocp::validate_input_bounds;
use nanompc_ocp::{
    Dims, Error, NoConstraints, PathConstraints, QpMethod, RtiSolver, SolveInfo, SolverSettings,
    WarmStart,
};
use nanompc_quad::mpc::{self, MpcSettings, MpcVehicle};
use nanompc_quad::{NU, NX, Obstacle, RateErk, RateModel};

/// The solver type on the MCU: `f32`, the rate model, classic RK4 with the rate model's
/// structure-exploiting sensitivities ([`RateErk`], as the host simulator uses by default), and
/// path constraints `C` (none by default; [`OnboardConstraints`] for the floor, the tilt and the
/// obstacles).
pub type RtiF32<B, C = NoConstraints> = RtiSolver<f32, RateModel, RateErk<f32>, B, NX, NU, C>;

/// The NMPC controller, without path constraints (`C = NoConstraints`) or with the onboard rows
/// (`C = OnboardConstraints`: [`OnboardNmpc::with_constraints`]).
#[derive(Debug)]
pub struct OnboardNmpc<B: AsMut<[f32]> + AsRef<[f32]>, C = NoConstraints> {
    solver: RtiF32<B, C>,
    hover_n: f32,
    dt_s: f32,
    rk_steps: usize,
    rk_sens_steps: usize,
    initialized: bool,
}

/// Construction, for either kind of rows (`C`: [`NoConstraints`] or
/// [`OnboardConstraints<R>`]). With rows, every QP with a row switched on is solved by the
/// interior point: the buffer leaves the active-set method's scratch out
/// ([`SolverSettings::active_set_scratch`]), and the configuration should carry
/// [`OnboardConfig::constrained`]'s tolerance.
impl<B: AsMut<[f32]> + AsRef<[f32]>, C: OnboardRows> OnboardNmpc<B, C> {
    /// Numbers of `f32` the buffer needs for horizon `n` (with `qp_method` `Auto`).
    pub const fn buffer_len(n: usize) -> usize {
        if C::ROWS == 0 {
            mpc::buffer_len(n, QpMethod::Auto)
        } else {
            Dims::new(NX, NU, n)
                .with_method(QpMethod::Auto)
                .with_rows(C::ROWS)
                .without_active_set()
                .buffer_len()
        }
    }

    /// Builds the controller for `cfg` over `buf` (at least [`Self::buffer_len`]`(cfg.horizon)`),
    /// with rows of [`OnboardLimits::OBSTACLES`] (if `C` has rows) and no obstacle yet.
    pub fn new(cfg: &OnboardConfig, buf: B) -> Result<Self, Error> {
        Self::with_constraints(cfg, &OnboardLimits::OBSTACLES, buf)
    }

    /// Builds the controller for `cfg` with rows of `limits` (checked if `C` has rows, unused
    /// otherwise) over `buf`, with no obstacle yet.
    pub fn with_constraints(
        cfg: &OnboardConfig,
        limits: &OnboardLimits,
        buf: B,
    ) -> Result<Self, Error> {
        let builder = mpc::builder(&cfg.vehicle(), &cfg.mpc_settings())?;
        let solver = if C::ROWS == 0 {
            builder.constraints(C::with_limits(limits)).build(buf)?
        } else {
            limits.validate().map_err(Error::InvalidSettings)?;
            let mut settings = cfg.mpc_settings().solver_settings();
            settings.active_set_scratch = false;
            builder
                .settings(settings)
                .constraints(C::with_limits(limits))
                .build(buf)?
        };
        Ok(Self::of_solver(solver, cfg))
    }

    /// Replaces the obstacles (centres at the current instant) for the vehicle at `pos`: checked
    /// as a set, and on an error the set in force is kept (see
    /// [`OnboardConstraints::set_obstacles`]; without rows only an empty set is taken). Returns
    /// the obstacle rows switched on; takes effect at the next [`Self::prepare`].
    pub fn set_obstacles(
        &mut self,
        pos: &[f32; 3],
        obstacles: &[Obstacle<f32>],
    ) -> Result<usize, ObstacleError> {
        self.solver.constraints_mut().set_obstacles(pos, obstacles)
    }

    /// The rows and the obstacles in force.
    pub fn constraints(&self) -> &C {
        self.solver.constraints()
    }
}

impl<B: AsMut<[f32]> + AsRef<[f32]>, C: PathConstraints<f32, NX, NU>> OnboardNmpc<B, C> {
    fn of_solver(solver: RtiF32<B, C>, cfg: &OnboardConfig) -> Self {
        Self {
            solver,
            hover_n: cfg.hover_thrust_n(),
            dt_s: cfg.dt_s(),
            rk_steps: cfg.rk_steps,
            rk_sens_steps: cfg.rk_sens_steps,
            initialized: false,
        }
    }

    /// [`Self::new`] built directly in `slot` (a `static` on a microcontroller), so that the
    /// controller is not moved through the caller's stack frames (the engine's
    /// `RtiBuilder::build_in`). On an error `slot` stays uninitialised.
    pub fn new_in<'s>(
        slot: &'s mut MaybeUninit<Self>,
        cfg: &OnboardConfig,
        buf: B,
    ) -> Result<&'s mut Self, Error> {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` points to `slot`, valid for writes, and `MaybeUninit<T>` has `T`'s layout;
        // the solver is built into its field (or the error returned before anything else is
        // written), then every other field is written once, so the value is initialised when
        // `assume_init_mut` is called.
        unsafe {
            let solver = &mut *addr_of_mut!((*p).solver).cast::<MaybeUninit<RtiF32<B>>>();
            mpc::builder(&cfg.vehicle(), &cfg.mpc_settings())?.build_in(solver, buf)?;
            addr_of_mut!((*p).hover_n).write(cfg.hover_thrust_n());
            addr_of_mut!((*p).dt_s).write(cfg.dt_s());
            addr_of_mut!((*p).rk_steps).write(cfg.rk_steps);
            addr_of_mut!((*p).initialized).write(false);
            Ok(slot.assume_init_mut())
        }
    }

    /// Changes the weights (`w_stage`, `w_terminal`), the input bounds (`thrust_min_n`,
    /// `thrust_max_n`, `rate_max_rad_s`) and the mass of a running controller to `cfg`'s: checked
    /// as [`Self::new`] checks them, and on an error nothing changes. Everything else in `cfg`
    /// (horizon, integrator, QP settings, gravity) must be what the controller was built with.
    /// The iterate is kept; the change takes effect at the next [`Self::prepare`].
    pub fn retune(&mut self, cfg: &OnboardConfig) -> Result<(), Error> {
        let s = self.solver.settings();
        let fixed = cfg.horizon == self.solver.horizon()
            && cfg.tf_s == self.solver.ocp().tf
            && cfg.gravity_m_s2 == self.solver.param().gravity_m_s2
            && cfg.qp_tol == s.qp.tol
            && cfg.qp_max_iter == s.qp.max_iter
            && cfg.qp_method == s.qp_method
            && cfg.rk_steps == self.rk_steps
            && cfg.rk_sens_steps == self.rk_sens_steps;
        if !fixed {
            return Err(Error::InvalidSettings(
                "retune: only the weights, the input bounds and the mass change at run time",
            ));
        }
        let vehicle = cfg.vehicle();
        let cost = cfg.mpc_settings().cost();
        let (u_min, u_max) = vehicle.input_bounds();
        cost.validate()?;
        validate_input_bounds(&u_min, &u_max)?;
        let param = vehicle.params()?;
        // All checked: neither can fail now.
        self.solver.set_cost(&cost)?;
        self.solver.set_input_bounds(u_min, u_max)?;
        self.solver.set_param(param);
        self.hover_n = cfg.hover_thrust_n();
        Ok(())
    }

    /// The shooting interval in s.
    pub fn dt_s(&self) -> f32 {
        self.dt_s
    }

    /// Hover thrust in N.
    pub fn hover_thrust_n(&self) -> f32 {
        self.hover_n
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.solver.horizon()
    }

    /// The engine's solver.
    pub fn solver(&self) -> &RtiF32<B, C> {
        &self.solver
    }

    /// Whether the iterate has been initialised from a measured state.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// Cold start from `x0`: every state `x0`, every input hover (BENCHMARK.md's first guess).
    pub fn initialize(&mut self, x0: &[f32; NX]) {
        self.solver.initialize(x0, &[self.hover_n, 0.0, 0.0, 0.0]);
        self.initialized = true;
    }

    /// Writes the stage references of a solve at `t_s`: samples of `r` at `t_s + j dt`,
    /// `j = 0..=N`, with the yaw's attitude and hover thrust.
    pub fn set_references<R: Reference + ?Sized>(&mut self, t_s: f32, r: &R) {
        let n = self.solver.horizon();
        let u_ref = [self.hover_n, 0.0, 0.0, 0.0];
        let mut yaw_cached = 0.0f32;
        let mut q_cached = [1.0, 0.0, 0.0, 0.0];
        for j in 0..=n {
            let s = r.sample(t_s + j as f32 * self.dt_s);
            if s.yaw_rad != yaw_cached {
                yaw_cached = s.yaw_rad;
                q_cached = yaw_quaternion(s.yaw_rad);
            }
            let x = [
                s.pos[0],
                s.pos[1],
                s.pos[2],
                q_cached[0],
                q_cached[1],
                q_cached[2],
                q_cached[3],
                s.vel[0],
                s.vel[1],
                s.vel[2],
            ];
            if j < n {
                // j < N: cannot fail.
                let _ = self.solver.set_reference(j, &x, &u_ref);
            } else {
                self.solver.set_terminal_reference(&x);
            }
        }
    }

    /// Sets stage `j`'s state and input references directly (`j = N`: the terminal state
    /// reference, `u_ref` unused; `j > N` is ignored), for references that carry more than
    /// position, velocity and yaw, such as a flatness attitude, thrust and body rates.
    pub fn set_stage_reference(&mut self, j: usize, x_ref: &[f32; NX], u_ref: &[f32; NU]) {
        let n = self.solver.horizon();
        if j < n {
            // j < N: cannot fail.
            let _ = self.solver.set_reference(j, x_ref, u_ref);
        } else if j == n {
            self.solver.set_terminal_reference(x_ref);
        }
    }

    /// RTI preparation (before the measurement).
    pub fn prepare(&mut self) -> Result<(), Error> {
        self.solver.prepare()
    }

    /// RTI feedback with the measured state `x0` (initialises the iterate on the first call).
    pub fn feedback(&mut self, x0: &[f32; NX]) -> Result<SolveInfo<f32>, Error> {
        self.solver.feedback(x0)
    }

    /// The input to apply, `[T (N), wx, wy, wz (rad/s)]`; hover after an error.
    pub fn command(&self) -> [f32; NU] {
        self.solver.command()
    }
}

impl OnboardConfig {
    /// The vehicle part of the MPC.
    pub fn vehicle(&self) -> MpcVehicle<f32> {
        MpcVehicle {
            mass_kg: self.mass_kg,
            gravity_m_s2: self.gravity_m_s2,
            thrust_min_n: self.thrust_min_n,
            thrust_max_n: self.thrust_max_n,
            rate_max_rad_s: self.rate_max_rad_s,
        }
    }

    /// The rest of the MPC: RK4 with `rk_steps` (the Jacobians with `rk_sens_steps`), and the
    /// interior point for bound-only QPs.
    pub fn mpc_settings(&self) -> MpcSettings<f32> {
        MpcSettings {
            horizon: self.horizon,
            tf_s: self.tf_s,
            w_stage: self.w_stage,
            w_terminal: self.w_terminal,
            rk_stages: 4,
            rk_steps: self.rk_steps,
            rk_sens_steps: Some(self.rk_sens_steps),
            qp_tol: self.qp_tol,
            qp_max_iter: self.qp_max_iter,
            qp_method: self.qp_method,
            // The targets are built without the active-set feature; the host's check run of the
            // same controller must solve the same way (bit-identical results).
            active_set_bounds: false,
            warm_start: WarmStart::Keep,
            sqp_tol: SolverSettings::<f32>::default().sqp_tol,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::{LoopResult, NoProbe, Scenario, run};

    extern crate std;
    use std::vec;
    use std::vec::Vec;

    fn build(cfg: &OnboardConfig) -> OnboardNmpc<Vec<f32>> {
        OnboardNmpc::new(
            cfg,
            vec![0.0; OnboardNmpc::<Vec<f32>>::buffer_len(cfg.horizon)],
        )
        .unwrap()
    }

    fn fly(ctrl: &mut OnboardNmpc<Vec<f32>>, cfg: &OnboardConfig) -> LoopResult {
        run(ctrl, cfg, Scenario::Hover, 60, &mut NoProbe, 0, |_, _| {})
    }

    /// A heavier craft (33 g, e.g. with a deck), other weights, tighter bounds.
    fn retuned() -> OnboardConfig {
        let mut c = OnboardConfig::crazyflie(10);
        c.mass_kg = 0.033;
        c.w_stage[0] = 50.0;
        c.w_stage[2] = 200.0;
        c.w_stage[10] = 2.0;
        c.w_terminal[2] = 300.0;
        c.thrust_max_n = 0.45;
        c.rate_max_rad_s = 6.0;
        c
    }

    #[test]
    fn retuned_controller_flies_as_one_built_with_the_values() {
        let new = retuned();
        let mut a = build(&OnboardConfig::crazyflie(10));
        a.retune(&new).unwrap();
        assert!((a.hover_thrust_n() - 0.033 * 9.81).abs() < 1e-6);
        let ra = fly(&mut a, &new);
        let rb = fly(&mut build(&new), &new);
        assert_eq!(ra, rb);
        assert_eq!(ra.failures, 0);
        assert!(ra.final_err_m < 1e-4, "{ra:?}");
        // The same weights with the 27 g model leave the 33 g craft below its setpoint: the
        // mass was applied.
        let mut light = new;
        light.mass_kg = 0.027;
        let stale = fly(&mut build(&light), &new);
        assert!(stale.final_err_m > 0.03, "{stale:?}");
    }

    #[test]
    fn built_in_place_flies_as_built_by_value() {
        let cfg = retuned();
        let mut slot = MaybeUninit::<OnboardNmpc<Vec<f32>>>::uninit();
        let buf = vec![0.0; OnboardNmpc::<Vec<f32>>::buffer_len(cfg.horizon)];
        let a = OnboardNmpc::new_in(&mut slot, &cfg, buf).unwrap();
        assert!((a.hover_thrust_n() - 0.033 * 9.81).abs() < 1e-6);
        let ra = fly(a, &cfg);
        assert_eq!(ra, fly(&mut build(&cfg), &cfg));
        assert_eq!(ra.failures, 0);
        // SAFETY: new_in initialised the slot; dropped once.
        unsafe { slot.assume_init_drop() };
        // A bad configuration leaves the slot empty and says why.
        let mut bad = cfg;
        bad.mass_kg = -1.0;
        let mut slot = MaybeUninit::<OnboardNmpc<Vec<f32>>>::uninit();
        let buf = vec![0.0; OnboardNmpc::<Vec<f32>>::buffer_len(bad.horizon)];
        assert!(OnboardNmpc::new_in(&mut slot, &bad, buf).is_err());
        let short = vec![0.0; 10];
        assert!(matches!(
            OnboardNmpc::new_in(&mut slot, &cfg, short),
            Err(Error::BufferTooSmall)
        ));
    }

    #[test]
    fn retune_refuses_what_cannot_change_and_bad_values() {
        let base = OnboardConfig::crazyflie(10);
        let mut a = build(&base);
        let mut bad = Vec::new();
        for f in [
            |c: &mut OnboardConfig| c.horizon = 20,
            |c: &mut OnboardConfig| c.tf_s = 2.0,
            |c: &mut OnboardConfig| c.rk_steps = 2,
            |c: &mut OnboardConfig| c.rk_sens_steps = 2,
            |c: &mut OnboardConfig| c.qp_max_iter = 10,
            |c: &mut OnboardConfig| c.gravity_m_s2 = 9.8,
            |c: &mut OnboardConfig| c.mass_kg = 0.0,
            |c: &mut OnboardConfig| c.mass_kg = f32::NAN,
            |c: &mut OnboardConfig| c.w_stage[11] = 0.0,
            |c: &mut OnboardConfig| c.w_terminal[0] = -1.0,
            |c: &mut OnboardConfig| c.thrust_max_n = c.thrust_min_n,
            |c: &mut OnboardConfig| c.rate_max_rad_s = f32::NAN,
        ] {
            let mut c = base;
            f(&mut c);
            bad.push(c);
        }
        for c in &bad {
            assert!(
                matches!(a.retune(c), Err(Error::InvalidSettings(_))),
                "{c:?}"
            );
        }
        // Nothing changed: the run is the unchanged controller's.
        assert_eq!(fly(&mut a, &base), fly(&mut build(&base), &base));
    }
}
