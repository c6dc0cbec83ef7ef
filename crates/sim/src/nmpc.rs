//! The NMPC controller: the `nanompc-ocp` RTI solver on the rate model, with per-phase timing.
//!
//! ## References
//! At every control instant `t` the stages `j = 0..N` of the horizon get `yref_j` from the
//! trajectory at `t + j dt` (`dt = tf / N`, the horizon's own grid, whatever the control period):
//!
//! - [`ReferenceMode::Plain`] (the paper's and BENCHMARK.md's): position and velocity from the
//!   trajectory, hover attitude `[1, 0, 0, 0]`, thrust `m g`, zero body rates.
//! - [`ReferenceMode::Flat`]: the differential-flatness reference of `nanompc_quad::flatness`:
//!   attitude quaternion, velocity, thrust and body rates consistent with the trajectory's
//!   acceleration, jerk and yaw. Each stage's quaternion takes the sign continuous with the stage
//!   before it (`full_state_reference_after`), stage 0 continuous with the previous step's
//!   stage 0, and the very first one with the measured attitude, so the cost never sees the
//!   `q` / `-q` ambiguity.

use crate::controller::{Command, Controller, StepStats, StepStatus};
use crate::obstacle_plant::ObstacleFeed;
use crate::plant::State;
use nanompc_ocp::{Error, QpMethod, RtiSolver, WarmStart};
use nanompc_quad::flatness::full_state_reference_after;
use nanompc_quad::mpc::{self, MpcSettings, MpcVehicle};
pub use nanompc_quad::mpc::{RateIntegrator, Sensitivities, W_REFERENCE};
use nanompc_quad::{FlatRef, NU, NX, QuadConstraints, RateModel, Vehicle};
use nanompc_traj::Trajectory;
use std::time::Instant;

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
    /// What the attitude, thrust and rate parts of the stage references are.
    pub reference: ReferenceMode,
    /// Control period in s; `None`: one shooting interval `tf / N`. A different period runs the
    /// controller at that rate while the horizon keeps its own grid of `N` intervals of `tf / N`.
    pub control_period_s: Option<f64>,
    /// Soft path constraints (limits and obstacle keep-out); `None`: unconstrained.
    pub constraints: Option<ConstraintConfig>,
}

/// The NMPC's soft path constraints (rows of [`QuadConstraints`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintConfig {
    /// Altitude floor in m.
    pub z_min_m: Option<f64>,
    /// Speed limit in m/s.
    pub v_max_m_s: Option<f64>,
    /// Tilt limit in degrees.
    pub tilt_max_deg: Option<f64>,
    /// Distance kept from obstacle surfaces and walls, m (the vehicle's radius plus safety).
    pub margin_m: f64,
    /// Obstacles farther than this (from their surface) are left out, m.
    pub reach_m: f64,
    /// Linear slack penalty.
    pub l1: f64,
    /// Quadratic slack penalty.
    pub l2: f64,
}

impl ConstraintConfig {
    /// The obstacle scenarios' set: floor at 0 m, 2 m/s, 45 deg, 0.15 m margin (0.05 m body
    /// radius + 0.10 m), obstacles within 3 m, penalties 200 (linear) and 500 (quadratic).
    pub fn obstacles() -> Self {
        Self {
            z_min_m: Some(0.0),
            v_max_m_s: Some(2.0),
            tilt_max_deg: Some(45.0),
            margin_m: 0.15,
            reach_m: 3.0,
            l1: 200.0,
            l2: 500.0,
        }
    }

    /// Checks the values (finite, positive where they must be).
    pub fn validate(&self) -> Result<(), Error> {
        let pos = |v: f64| v > 0.0 && v.is_finite();
        if self.z_min_m.is_some_and(|v| !v.is_finite()) {
            return Err(Error::InvalidSettings(
                "constraints.z_min_m: must be finite",
            ));
        }
        if self.v_max_m_s.is_some_and(|v| !pos(v)) {
            return Err(Error::InvalidSettings(
                "constraints.v_max_m_s: must be positive",
            ));
        }
        if self.tilt_max_deg.is_some_and(|v| !(v > 0.0 && v < 180.0)) {
            return Err(Error::InvalidSettings(
                "constraints.tilt_max_deg: in (0, 180)",
            ));
        }
        let margin_ok = self.margin_m >= 0.0 && self.margin_m.is_finite();
        if !margin_ok || !pos(self.reach_m) {
            return Err(Error::InvalidSettings(
                "constraints: margin_m >= 0 and reach_m > 0, finite",
            ));
        }
        let weights_ok = self.l1 >= 0.0
            && self.l2 >= 0.0
            && self.l1 + self.l2 > 0.0
            && (self.l1 + self.l2).is_finite();
        if !weights_ok {
            return Err(Error::InvalidSettings(
                "constraints: l1, l2 >= 0, finite, not both 0",
            ));
        }
        Ok(())
    }

    /// The rows for the solver.
    pub fn rows(&self) -> QuadConstraints<f64> {
        let mut c = QuadConstraints::new();
        c.z_min = self.z_min_m;
        c.v_max = self.v_max_m_s;
        if let Some(t) = self.tilt_max_deg {
            c = c.with_tilt_max_deg(t);
        }
        c.margin_m = self.margin_m;
        c.reach_m = self.reach_m;
        c.l1 = self.l1;
        c.l2 = self.l2;
        c
    }
}

/// What the controller is asked to track besides position and velocity (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ReferenceMode {
    /// Hover attitude, hover thrust `m g`, zero rates: the paper's and BENCHMARK.md's.
    #[default]
    Plain,
    /// Attitude, thrust and body rates by differential flatness.
    Flat,
}

impl ReferenceMode {
    /// The name used in summaries and configuration files.
    pub fn name(self) -> &'static str {
        match self {
            ReferenceMode::Plain => "plain",
            ReferenceMode::Flat => "flat",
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
            reference: ReferenceMode::Plain,
            control_period_s: None,
            constraints: None,
        }
    }

    /// The shooting interval `tf / N` in s.
    pub fn dt(&self) -> f64 {
        self.tf_s / self.horizon as f64
    }

    /// The MPC's settings (everything but the vehicle, the sensitivities and the constraints).
    pub fn mpc_settings(&self) -> MpcSettings<f64> {
        MpcSettings {
            horizon: self.horizon,
            tf_s: self.tf_s,
            w_stage: self.w_stage,
            w_terminal: self.w_terminal,
            rk_stages: self.rk_stages,
            rk_steps: self.rk_steps,
            qp_tol: self.qp_tol,
            qp_max_iter: self.qp_max_iter,
            qp_method: self.qp_method,
            warm_start: self.warm_start,
            ..MpcSettings::reference(self.horizon)
        }
    }

    /// The control period in s: [`NmpcConfig::control_period_s`], or one shooting interval.
    pub fn period_s(&self) -> f64 {
        self.control_period_s.unwrap_or_else(|| self.dt())
    }
}

/// The NMPC controller.
#[derive(Debug)]
pub struct NmpcController {
    solver: Solver,
    /// Obstacle estimates, read at every step (constraints only).
    feed: Option<ObstacleFeed>,
    config: NmpcConfig,
    initialized: bool,
    /// Stage 0 of the previous step's flatness reference (quaternion sign continuity).
    last_flat: Option<FlatRef>,
}

impl NmpcController {
    /// Builds the solver for `config`.
    pub fn new(config: NmpcConfig) -> Result<Self, Error> {
        let v = &config.vehicle;
        if let Some(p) = config.control_period_s
            && !(p > 0.0 && p.is_finite())
        {
            return Err(Error::InvalidSettings(
                "control period: must be positive and finite",
            ));
        }
        let rows = match &config.constraints {
            Some(c) => {
                c.validate()?;
                c.rows()
            }
            None => QuadConstraints::none(),
        };
        let settings = config.mpc_settings();
        let solver = mpc::builder(&MpcVehicle::<f64>::of(v), &settings)?
            .integrator(RateIntegrator::of(&settings, config.sensitivities)?)
            .constraints(rows)
            .build_owned()?;
        Ok(Self {
            solver,
            feed: None,
            config,
            initialized: false,
            last_flat: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NmpcConfig {
        &self.config
    }

    /// The underlying solver.
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// The underlying solver, to set references, weights or bounds directly (the Python
    /// package's array references).
    pub fn solver_mut(&mut self) -> &mut Solver {
        &mut self.solver
    }

    /// Reads obstacle estimates from `feed` at every step (they become keep-out rows when the
    /// configuration has constraints).
    pub fn with_obstacle_feed(mut self, feed: ObstacleFeed) -> Self {
        self.feed = Some(feed);
        self
    }

    /// Replaces the obstacles and walls (centres at time `t_est_s`, predicted to `t_s`, the
    /// current instant) around the vehicle at `pos`; no effect without constraints.
    pub fn set_obstacles(
        &mut self,
        t_s: f64,
        pos: &[f64; 3],
        t_est_s: f64,
        obstacles: &[nanompc_quad::Obstacle<f64>],
        walls: &[nanompc_quad::Wall<f64>],
    ) {
        if self.config.constraints.is_none() {
            return;
        }
        let age = t_s - t_est_s;
        let mut now = [nanompc_quad::Obstacle::sphere([0.0; 3], 1.0);
            nanompc_quad::constraints::MAX_OBSTACLES * 4];
        let k = obstacles.len().min(now.len());
        for (d, o) in now.iter_mut().zip(obstacles) {
            *d = o.predicted(age);
        }
        self.solver
            .constraints_mut()
            .set_obstacles(pos, &now[..k], walls);
    }

    /// Writes the stage references for a solve at time `t` (module docs); `state` is the
    /// measured state, whose attitude fixes the quaternion sign of the very first flat reference.
    fn set_references(&mut self, t: f64, state: &State, reference: &dyn Trajectory) {
        let dt = self.config.dt();
        let n = self.config.horizon;
        let v = self.config.vehicle;
        let hover = v.hover_thrust_n();
        match self.config.reference {
            ReferenceMode::Plain => {
                let xref = |s: nanompc_traj::Sample| {
                    [
                        s.pos[0], s.pos[1], s.pos[2], 1.0, 0.0, 0.0, 0.0, s.vel[0], s.vel[1],
                        s.vel[2],
                    ]
                };
                for j in 0..n {
                    let x = xref(reference.sample(t + j as f64 * dt));
                    // j < n always: no error possible.
                    let _ = self.solver.set_reference(j, &x, &[hover, 0.0, 0.0, 0.0]);
                }
                self.solver
                    .set_terminal_reference(&xref(reference.sample(t + n as f64 * dt)));
            }
            ReferenceMode::Flat => {
                let (m, g) = (v.mass_kg, v.gravity_m_s2);
                let seed = self.last_flat.unwrap_or(FlatRef {
                    pos: state.pos,
                    quat: state.quat,
                    vel: state.vel,
                    thrust_n: hover,
                    rates_rad_s: [0.0; 3],
                    free_fall: false,
                });
                let mut prev = full_state_reference_after(&seed, &reference.sample(t), m, g);
                self.last_flat = Some(prev);
                let _ = self.solver.set_reference(0, &prev.state(), &prev.input());
                for j in 1..=n {
                    let r = full_state_reference_after(
                        &prev,
                        &reference.sample(t + j as f64 * dt),
                        m,
                        g,
                    );
                    if j < n {
                        let _ = self.solver.set_reference(j, &r.state(), &r.input());
                    } else {
                        self.solver.set_terminal_reference(&r.state());
                    }
                    prev = r;
                }
            }
        }
    }
}

impl Controller for NmpcController {
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn period_s(&self) -> f64 {
        self.config.period_s()
    }

    fn step(&mut self, t: f64, state: &State, reference: &dyn Trajectory) -> (Command, StepStats) {
        let x0 = state.rate_state();
        self.initialize_at(&x0);
        self.set_references(t, state, reference);
        if let Some(feed) = &self.feed {
            let est = feed.get();
            self.set_obstacles(t, &state.pos, est.t_s, &est.obstacles, &est.walls);
        }
        self.solve_step(&x0)
    }
}

impl NmpcController {
    /// On the first finite state, starts the iterate there at hover input.
    fn initialize_at(&mut self, x0: &[f64; NX]) {
        if !self.initialized && x0.iter().all(|v| v.is_finite()) {
            let hover = self.config.vehicle.hover_thrust_n();
            self.solver.initialize(x0, &[hover, 0.0, 0.0, 0.0]);
            self.initialized = true;
        }
    }

    /// One step with the stage references already in the solver (set through
    /// [`NmpcController::solver_mut`]): prepare, feedback on `x0`, the command and the timings.
    pub fn step_with_references(&mut self, x0: &[f64; NX]) -> (Command, StepStats) {
        self.initialize_at(x0);
        self.solve_step(x0)
    }

    fn solve_step(&mut self, x0: &[f64; NX]) -> (Command, StepStats) {
        let t0 = Instant::now();
        let prep = self.solver.prepare();
        let t1 = Instant::now();
        let fb = match prep {
            Ok(()) => self.solver.feedback(x0),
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
                stats.status = StepStatus::Solved(info.status);
                stats.slack_max = info.slack_max;
                stats.constrained = info.constraints_active;
                stats.qp_fallback = info.active_set_fallback;
            }
            Err(e) => {
                stats.status = StepStatus::Failed(e);
                stats.failed = true;
            }
        }
        if self.config.constraints.is_some() {
            let h = self.solver.constraints().violation(x0, 0.0);
            stats.constraint_violation = h.max(0.0);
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

/// The NMPC's solver type.
pub type Solver =
    RtiSolver<f64, RateModel, RateIntegrator<f64>, Vec<f64>, NX, NU, QuadConstraints<f64>>;
