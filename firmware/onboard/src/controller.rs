//! The onboard NMPC: the engine's RTI solver on the rate model, RK4, `f32`, over a buffer the
//! caller owns.
//!
//! On a microcontroller the buffer is a `static` array of [`OnboardNmpc::buffer_len`] numbers
//! (a `const fn`), handed over as `&'static mut [f32]`, so the controller's RAM is fixed at link
//! time and nothing is allocated.

use crate::config::OnboardConfig;
use crate::reference::{Reference, yaw_quaternion};
use nanompc_ocp::{Error, IpmSettings, LsqCost, Ocp, RtiSolver, SolveInfo, SolverSettings};
use nanompc_quad::{NU, NX, RateErk, RateModel, RateParams};

/// The solver type on the MCU: `f32`, the rate model, classic RK4 with the rate model's
/// structure-exploiting sensitivities ([`RateErk`], as the host simulator uses by default).
pub type RtiF32<B> = RtiSolver<f32, RateModel, RateErk<f32>, B, NX, NU>;

/// The NMPC controller.
#[derive(Debug)]
pub struct OnboardNmpc<B: AsMut<[f32]> + AsRef<[f32]>> {
    solver: RtiF32<B>,
    hover_n: f32,
    dt_s: f32,
    initialized: bool,
}

impl<B: AsMut<[f32]> + AsRef<[f32]>> OnboardNmpc<B> {
    /// Numbers of `f32` the buffer needs for horizon `n`.
    pub const fn buffer_len(n: usize) -> usize {
        nanompc_ocp::buffer_len(NX, NU, n)
    }

    /// Builds the controller for `cfg` over `buf` (at least [`Self::buffer_len`]`(cfg.horizon)`).
    pub fn new(cfg: &OnboardConfig, buf: B) -> Result<Self, Error> {
        let mut w_x = [0.0; NX];
        let mut w_u = [0.0; NU];
        w_x.copy_from_slice(&cfg.w_stage[..NX]);
        w_u.copy_from_slice(&cfg.w_stage[NX..]);
        let r = cfg.rate_max_rad_s;
        let ocp = Ocp {
            n: cfg.horizon,
            tf: cfg.tf_s,
            cost: LsqCost::diagonal(w_x, w_u, cfg.w_terminal),
            u_min: [cfg.thrust_min_n, -r, -r, -r],
            u_max: [cfg.thrust_max_n, r, r, r],
        };
        let settings = SolverSettings {
            qp: IpmSettings {
                tol: cfg.qp_tol,
                max_iter: cfg.qp_max_iter,
                ..IpmSettings::default()
            },
            qp_method: cfg.qp_method,
            // The targets are built without the active-set feature; the host's check run of the
            // same controller must solve the same way (bit-identical results).
            active_set_bounds: false,
            ..SolverSettings::default()
        };
        let integrator = RateErk::with_stages(4, cfg.rk_steps).ok_or(Error::InvalidSettings(
            "integrator: rk_steps must be at least 1",
        ))?;
        let param = RateParams {
            mass_kg: cfg.mass_kg,
            gravity_m_s2: cfg.gravity_m_s2,
        };
        let solver = RtiSolver::new(RateModel, integrator, param, ocp, settings, buf)?;
        Ok(Self {
            solver,
            hover_n: cfg.hover_thrust_n(),
            dt_s: cfg.dt_s(),
            initialized: false,
        })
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
    pub fn solver(&self) -> &RtiF32<B> {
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
