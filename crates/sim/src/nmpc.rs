//! The NMPC controller: the `nanompc-ocp` RTI solver on the rate model, with per-phase timing.

use crate::controller::{Command, Controller, StepStats};
use crate::plant::State;
use nanompc_ocp::{
    AnyErk, Error, Integrator, IpmSettings, LsqCost, Model, Ocp, QpMethod, RtiSolver,
    SolverSettings, WarmStart,
};
use nanompc_quad::{NU, NX, RateErk, RateModel, RateParams, Vehicle};
use nanompc_traj::Trajectory;
use std::time::Instant;

/// The reference problem's stage weight `W` on `[p, q, v, T, w]`.
pub const W_REFERENCE: [f64; 14] = [
    100.0, 100.0, 100.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 10.0, 0.1, 0.1, 0.1,
];

/// Everything that defines the controller.
#[derive(Clone, Debug, PartialEq)]
pub struct NmpcConfig {
    /// Vehicle parameters (mass, gravity, input bounds).
    pub vehicle: Vehicle,
    /// Shooting intervals N.
    pub horizon: usize,
    /// Horizon length in s.
    pub tf_s: f64,
    /// Stage weights on `[x; u]` (diagonal).
    pub w_stage: [f64; NX + NU],
    /// Terminal weights on `x` (diagonal).
    pub w_terminal: [f64; NX],
    /// Runge-Kutta stages (1 to 4).
    pub rk_stages: usize,
    /// Runge-Kutta steps per shooting interval.
    pub rk_steps: usize,
    /// Initialisation of each new step from the previous solution.
    pub warm_start: WarmStart,
    /// QP tolerance.
    pub qp_tol: f64,
    /// QP iteration limit.
    pub qp_max_iter: usize,
    /// QP method (condensed, Riccati, or chosen by horizon).
    pub qp_method: QpMethod,
    /// How the integrator's sensitivities are computed.
    pub sensitivities: Sensitivities,
}

/// How the shooting intervals' Jacobians are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sensitivities {
    /// The rate model's structure-exploiting integrator ([`RateErk`]), the default.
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

/// The integrator of the NMPC: either path, one type (static dispatch by `match`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateIntegrator {
    /// Structure-exploiting.
    Structured(RateErk<f64>),
    /// Generic dual numbers.
    Dual(AnyErk<f64>),
}

impl Integrator<f64, RateModel, NX, NU> for RateIntegrator {
    fn simulate(
        &self,
        m: &RateModel,
        p: &<RateModel as Model<f64, NX, NU>>::Param,
        x: &[f64; NX],
        u: &[f64; NU],
        h: f64,
    ) -> [f64; NX] {
        match self {
            RateIntegrator::Structured(i) => i.simulate(m, p, x, u, h),
            RateIntegrator::Dual(i) => i.simulate(m, p, x, u, h),
        }
    }
    fn simulate_sens(
        &self,
        m: &RateModel,
        p: &<RateModel as Model<f64, NX, NU>>::Param,
        x: &[f64; NX],
        u: &[f64; NU],
        h: f64,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        match self {
            RateIntegrator::Structured(i) => i.simulate_sens(m, p, x, u, h, a, b),
            RateIntegrator::Dual(i) => i.simulate_sens(m, p, x, u, h, a, b),
        }
    }
}

impl NmpcConfig {
    /// The reference problem of BENCHMARK.md with `n` intervals over 1 s.
    pub fn reference(n: usize) -> Self {
        let mut w_terminal = [0.0; NX];
        w_terminal.copy_from_slice(&W_REFERENCE[..NX]);
        Self {
            vehicle: Vehicle::REFERENCE,
            horizon: n,
            tf_s: 1.0,
            w_stage: W_REFERENCE,
            w_terminal,
            rk_stages: 4,
            rk_steps: 3,
            warm_start: WarmStart::Keep,
            qp_tol: 1e-8,
            qp_max_iter: 50,
            qp_method: QpMethod::Auto,
            sensitivities: Sensitivities::Structured,
        }
    }

    /// The control period: one shooting interval.
    pub fn dt(&self) -> f64 {
        self.tf_s / self.horizon as f64
    }
}

/// The NMPC controller.
#[derive(Debug)]
pub struct NmpcController {
    solver: RtiSolver<f64, RateModel, RateIntegrator, Vec<f64>, NX, NU>,
    config: NmpcConfig,
    initialized: bool,
}

impl NmpcController {
    /// Builds the solver for `config`.
    pub fn new(config: NmpcConfig) -> Result<Self, Error> {
        let v = &config.vehicle;
        let bad = Error::InvalidSettings("integrator: stages 1..=4 and steps >= 1");
        let integrator = match config.sensitivities {
            Sensitivities::Structured => RateIntegrator::Structured(
                RateErk::with_stages(config.rk_stages, config.rk_steps).ok_or(bad)?,
            ),
            Sensitivities::Dual => RateIntegrator::Dual(
                AnyErk::with_stages(config.rk_stages, config.rk_steps).ok_or(bad)?,
            ),
        };
        let mut w_x = [0.0; NX];
        let mut w_u = [0.0; NU];
        w_x.copy_from_slice(&config.w_stage[..NX]);
        w_u.copy_from_slice(&config.w_stage[NX..]);
        let r = v.rate_max_rad_s;
        let ocp = Ocp {
            n: config.horizon,
            tf: config.tf_s,
            cost: LsqCost::diagonal(w_x, w_u, config.w_terminal),
            u_min: [v.thrust_min_n, -r, -r, -r],
            u_max: [v.thrust_max_n, r, r, r],
        };
        let settings = SolverSettings {
            qp: IpmSettings {
                tol: config.qp_tol,
                max_iter: config.qp_max_iter,
                ..IpmSettings::default()
            },
            warm_start: config.warm_start,
            qp_method: config.qp_method,
            ..SolverSettings::default()
        };
        let buf =
            vec![0.0; nanompc_ocp::buffer_len_for(NX, NU, config.horizon.max(1), config.qp_method)];
        let solver = RtiSolver::new(RateModel, integrator, RateParams::of(v), ocp, settings, buf)?;
        Ok(Self {
            solver,
            config,
            initialized: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NmpcConfig {
        &self.config
    }

    /// The underlying solver.
    pub fn solver(&self) -> &RtiSolver<f64, RateModel, RateIntegrator, Vec<f64>, NX, NU> {
        &self.solver
    }

    /// Writes the stage references for a solve at time `t`: position and velocity from the
    /// trajectory, hover attitude and hover thrust (the reference problem's plain reference).
    fn set_references(&mut self, t: f64, reference: &dyn Trajectory) {
        let dt = self.config.dt();
        let hover = self.config.vehicle.hover_thrust_n();
        let xref = |s: nanompc_traj::Sample| {
            [
                s.pos[0], s.pos[1], s.pos[2], 1.0, 0.0, 0.0, 0.0, s.vel[0], s.vel[1], s.vel[2],
            ]
        };
        let n = self.config.horizon;
        for j in 0..n {
            let x = xref(reference.sample(t + j as f64 * dt));
            // j < n always: no error possible.
            let _ = self.solver.set_reference(j, &x, &[hover, 0.0, 0.0, 0.0]);
        }
        self.solver
            .set_terminal_reference(&xref(reference.sample(t + n as f64 * dt)));
    }
}

impl Controller for NmpcController {
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn period_s(&self) -> f64 {
        self.config.dt()
    }

    fn step(&mut self, t: f64, state: &State, reference: &dyn Trajectory) -> (Command, StepStats) {
        let x0 = state.rate_state();
        if !self.initialized && x0.iter().all(|v| v.is_finite()) {
            let hover = self.config.vehicle.hover_thrust_n();
            self.solver.initialize(&x0, &[hover, 0.0, 0.0, 0.0]);
            self.initialized = true;
        }
        self.set_references(t, reference);
        let t0 = Instant::now();
        let prep = self.solver.prepare();
        let t1 = Instant::now();
        let fb = match prep {
            Ok(()) => self.solver.feedback(&x0),
            Err(e) => Err(e),
        };
        let t2 = Instant::now();
        let u = self.solver.command();
        let mut stats = StepStats {
            solve_us: (t2 - t0).as_secs_f64() * 1e6,
            prepare_us: (t1 - t0).as_secs_f64() * 1e6,
            feedback_us: (t2 - t1).as_secs_f64() * 1e6,
            ..StepStats::default()
        };
        match fb {
            Ok(info) => {
                stats.qp_iters = info.qp_iterations;
                stats.status = info.status.as_str();
            }
            Err(e) => {
                stats.status = e.as_str();
                stats.failed = true;
            }
        }
        (
            Command {
                thrust_n: u[0],
                rates_rad_s: [u[1], u[2], u[3]],
            },
            stats,
        )
    }
}
