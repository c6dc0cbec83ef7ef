//! What the controller sees: the state estimate with noise and latency, and the wrappers that
//! feed it to any [`Controller`].
//!
//! The realistic plant ([`crate::plant13::RealisticPlant`]) records its true state at its fine
//! rate in a ring buffer; at every control instant it publishes the state of `latency_ms` ago
//! with seeded Gaussian noise on position, velocity, attitude (a small rotation with a random
//! axis, angle `N(0, sigma)` per axis) and body rates, through a [`SensorLink`]. A
//! [`Measured`] controller reads the link instead of the state the runner hands it (the runner
//! gives every controller the plant's true state, which it also logs: the metrics stay on the
//! truth). [`Predicted`] compensates a known latency by integrating a model forward over it.

use crate::controller::{Command, Controller, StepStats};
use crate::disturbance::Rng;
use crate::plant::State;
use nanompc_quad::attitude::normalize;
use nanompc_traj::Trajectory;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// A time window `[from_s, to_s)` in s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// Start in s.
    pub from_s: f64,
    /// End in s.
    pub to_s: f64,
}

impl Window {
    /// Whether `t` lies in the window.
    pub fn contains(&self, t: f64) -> bool {
        t >= self.from_s && t < self.to_s
    }
}

/// The estimate's imperfections.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Whether the noise is on (latency applies either way).
    pub noise: bool,
    /// Position noise, standard deviation per axis in m.
    pub pos_std_m: f64,
    /// Velocity noise, standard deviation per axis in m/s.
    pub vel_std_m_s: f64,
    /// Attitude noise, standard deviation of the rotation angle per axis in rad.
    pub att_std_rad: f64,
    /// Body-rate noise of the estimate and of the rate loop's gyro, per axis in rad/s.
    pub gyro_std_rad_s: f64,
    /// Age of the estimate when the controller gets it, ms.
    pub latency_ms: f64,
    /// An optional window in which the estimate is NaN (a sensor fault).
    pub dropout: Option<Window>,
}

impl Default for SensorConfig {
    /// Motion-capture-like estimates: 2 mm, 1 cm/s, 0.3 deg, 0.3 deg/s (about the BMI088's noise
    /// density of 0.014 deg/s/sqrt(Hz) over its bandwidth), 10 ms old.
    fn default() -> Self {
        Self {
            noise: true,
            pos_std_m: 0.002,
            vel_std_m_s: 0.01,
            att_std_rad: 0.005,
            gyro_std_rad_s: 0.005,
            latency_ms: 10.0,
            dropout: None,
        }
    }
}

impl SensorConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), &'static str> {
        let v = [
            self.pos_std_m,
            self.vel_std_m_s,
            self.att_std_rad,
            self.gyro_std_rad_s,
            self.latency_ms,
        ];
        if v.iter().all(|x| x.is_finite() && *x >= 0.0) && self.latency_ms <= 10_000.0 {
            Ok(())
        } else {
            Err("sensors: noise levels and latency must be finite and non-negative")
        }
    }
}

/// Where the plant puts the estimate and a [`Measured`] controller takes it from.
#[derive(Clone, Debug)]
pub struct SensorLink(Arc<Mutex<State>>);

impl SensorLink {
    /// A link holding `s`.
    pub fn new(s: State) -> Self {
        Self(Arc::new(Mutex::new(s)))
    }

    /// The latest estimate.
    pub fn get(&self) -> State {
        match self.0.lock() {
            Ok(g) => *g,
            Err(p) => *p.into_inner(),
        }
    }

    /// Replaces the estimate.
    pub fn set(&self, s: State) {
        match self.0.lock() {
            Ok(mut g) => *g = s,
            Err(p) => *p.into_inner() = s,
        }
    }
}

/// The measurement model: a ring of true states at the fine rate, delay and noise.
#[derive(Clone, Debug)]
pub struct Sensors {
    cfg: SensorConfig,
    ring: VecDeque<State>,
    delay_steps: usize,
    rng: Rng,
}

impl Sensors {
    /// Sensors of `cfg` for a plant stepping `dt_fine` seconds, starting at `initial`.
    pub fn new(cfg: &SensorConfig, dt_fine: f64, initial: State, rng: Rng) -> Self {
        let delay_steps = (cfg.latency_ms * 1e-3 / dt_fine).round() as usize;
        let mut ring = VecDeque::with_capacity(delay_steps + 1);
        ring.resize(delay_steps + 1, initial);
        Self {
            cfg: cfg.clone(),
            ring,
            delay_steps,
            rng,
        }
    }

    /// The latency in fine steps.
    pub fn delay_steps(&self) -> usize {
        self.delay_steps
    }

    /// Records the true state of the latest fine step.
    pub fn record(&mut self, s: State) {
        self.ring.pop_front();
        self.ring.push_back(s);
    }

    /// The estimate at time `t`: the state `delay_steps` fine steps ago, with noise (NaN in a
    /// dropout window).
    pub fn measure(&mut self, t: f64) -> State {
        let mut s = self
            .ring
            .front()
            .copied()
            .unwrap_or(State::at_rest([0.0; 3]));
        if let Some(w) = self.cfg.dropout
            && w.contains(t)
        {
            return State {
                pos: [f64::NAN; 3],
                quat: [f64::NAN; 4],
                vel: [f64::NAN; 3],
                rates: [f64::NAN; 3],
            };
        }
        if self.cfg.noise {
            let c = &self.cfg;
            for i in 0..3 {
                s.pos[i] += c.pos_std_m * self.rng.normal();
                s.vel[i] += c.vel_std_m_s * self.rng.normal();
                s.rates[i] += c.gyro_std_rad_s * self.rng.normal();
            }
            let d: [f64; 3] = core::array::from_fn(|_| c.att_std_rad * self.rng.normal());
            s.quat = perturb(&s.quat, &d);
        }
        s
    }
}

/// `q (x) exp(d / 2)`: `q` rotated by the small body-frame rotation vector `d`.
pub fn perturb(q: &[f64; 4], d: &[f64; 3]) -> [f64; 4] {
    let a = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let (s, c) = if a > 1e-12 {
        ((0.5 * a).sin() / a, (0.5 * a).cos())
    } else {
        (0.5, 1.0)
    };
    let e = [c, s * d[0], s * d[1], s * d[2]];
    normalize(quat_mul(q, &e))
}

/// Hamilton product `a (x) b`.
pub fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// A controller fed with the estimate of a [`SensorLink`] instead of the runner's state.
#[derive(Debug)]
pub struct Measured<C> {
    inner: C,
    link: SensorLink,
}

impl<C: Controller> Measured<C> {
    /// `inner` reading `link`.
    pub fn new(inner: C, link: SensorLink) -> Self {
        Self { inner, link }
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }
}

impl<C: Controller> Controller for Measured<C> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn period_s(&self) -> f64 {
        self.inner.period_s()
    }
    fn step(&mut self, t: f64, _truth: &State, reference: &dyn Trajectory) -> (Command, StepStats) {
        let m = self.link.get();
        self.inner.step(t, &m, reference)
    }
}

/// Latency compensation: the estimate, `latency_s` old, is integrated forward to now (and
/// `lead_s` beyond, for a known actuation delay) with the controller's own recent commands, and
/// the inner controller solves for `t + lead_s` from the predicted state.
///
/// The prediction model is the rate model with the inner loops' lags: thrust follows the command
/// through a first-order lag `motor_tau_s`, body rates follow it through `rate_tau_s` starting
/// from the measured rates (RK4, 1 ms steps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PredictorConfig {
    /// Age of the estimate in s.
    pub latency_s: f64,
    /// Extra prediction beyond now in s (actuation delay).
    pub lead_s: f64,
    /// Thrust lag time constant in s.
    pub motor_tau_s: f64,
    /// Body-rate response time constant in s.
    pub rate_tau_s: f64,
    /// Mass in kg.
    pub mass_kg: f64,
    /// Gravity in m/s^2.
    pub gravity_m_s2: f64,
}

/// A controller with latency compensation ([`PredictorConfig`]).
#[derive(Debug)]
pub struct Predicted<C> {
    inner: C,
    cfg: PredictorConfig,
    /// Commands issued: (time, command, modelled thrust at that time).
    history: VecDeque<(f64, Command, f64)>,
    thrust_est: f64,
}

impl<C: Controller> Predicted<C> {
    /// `inner` with the compensation `cfg`, the thrust estimate starting at `thrust0_n`.
    pub fn new(inner: C, cfg: PredictorConfig, thrust0_n: f64) -> Self {
        Self {
            inner,
            cfg,
            history: VecDeque::new(),
            thrust_est: thrust0_n,
        }
    }

    /// The state `s` measured at `t_meas` integrated to `t_end` with the recorded commands.
    fn predict(&self, s: &State, t_meas: f64, t_end: f64) -> State {
        let c = &self.cfg;
        // Thrust and command in force at t_meas.
        let mut idx = None;
        for (i, h) in self.history.iter().enumerate() {
            if h.0 <= t_meas + 1e-12 {
                idx = Some(i);
            }
        }
        let (mut cmd, mut thrust) = match idx {
            Some(i) => {
                let (t0, cmd, th0) = self.history[i];
                let a = if c.motor_tau_s > 0.0 {
                    (-(t_meas - t0).max(0.0) / c.motor_tau_s).exp()
                } else {
                    0.0
                };
                (cmd, cmd.thrust_n + (th0 - cmd.thrust_n) * a)
            }
            None => (
                Command {
                    thrust_n: self.thrust_est,
                    rates_rad_s: s.rates,
                },
                self.thrust_est,
            ),
        };
        let mut x = *s;
        let mut t = t_meas;
        let mut next = idx.map_or(0, |i| i + 1);
        let h_max = 1e-3;
        while t < t_end - 1e-12 {
            let seg_end = self
                .history
                .get(next)
                .map_or(t_end, |h| h.0.min(t_end))
                .max(t);
            while t < seg_end - 1e-12 {
                let h = (seg_end - t).min(h_max);
                rk4(&mut x, &mut thrust, &cmd, c, h);
                t += h;
            }
            if let Some(hh) = self.history.get(next)
                && hh.0 <= t + 1e-12
            {
                cmd = hh.1;
                next += 1;
            }
        }
        x
    }
}

fn rk4(x: &mut State, thrust: &mut f64, cmd: &Command, c: &PredictorConfig, h: f64) {
    // State z = [p, q, v, w, T].
    let f = |z: &[f64; 14]| -> [f64; 14] {
        let (qw, qx, qy, qz) = (z[3], z[4], z[5], z[6]);
        let (wx, wy, wz) = (z[10], z[11], z[12]);
        let t_m = z[13] / c.mass_kg;
        let mut d = [0.0; 14];
        d[0] = z[7];
        d[1] = z[8];
        d[2] = z[9];
        d[3] = 0.5 * (-wx * qx - wy * qy - wz * qz);
        d[4] = 0.5 * (wx * qw + wz * qy - wy * qz);
        d[5] = 0.5 * (wy * qw - wz * qx + wx * qz);
        d[6] = 0.5 * (wz * qw + wy * qx - wx * qy);
        d[7] = 2.0 * (qw * qy + qx * qz) * t_m;
        d[8] = 2.0 * (qy * qz - qw * qx) * t_m;
        d[9] = (1.0 - 2.0 * (qx * qx + qy * qy)) * t_m - c.gravity_m_s2;
        for i in 0..3 {
            d[10 + i] = if c.rate_tau_s > 0.0 {
                (cmd.rates_rad_s[i] - z[10 + i]) / c.rate_tau_s
            } else {
                0.0
            };
        }
        d[13] = if c.motor_tau_s > 0.0 {
            (cmd.thrust_n - z[13]) / c.motor_tau_s
        } else {
            0.0
        };
        d
    };
    let mut z = [0.0; 14];
    z[..3].copy_from_slice(&x.pos);
    z[3..7].copy_from_slice(&x.quat);
    z[7..10].copy_from_slice(&x.vel);
    z[10..13].copy_from_slice(&x.rates);
    z[13] = *thrust;
    if c.rate_tau_s <= 0.0 {
        z[10..13].copy_from_slice(&cmd.rates_rad_s);
    }
    if c.motor_tau_s <= 0.0 {
        z[13] = cmd.thrust_n;
    }
    let add = |a: &[f64; 14], s: f64, b: &[f64; 14]| -> [f64; 14] {
        core::array::from_fn(|i| a[i] + s * b[i])
    };
    let k1 = f(&z);
    let k2 = f(&add(&z, 0.5 * h, &k1));
    let k3 = f(&add(&z, 0.5 * h, &k2));
    let k4 = f(&add(&z, h, &k3));
    for i in 0..14 {
        z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    x.pos = [z[0], z[1], z[2]];
    x.quat = normalize([z[3], z[4], z[5], z[6]]);
    x.vel = [z[7], z[8], z[9]];
    x.rates = [z[10], z[11], z[12]];
    *thrust = z[13];
}

impl<C: Controller> Controller for Predicted<C> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn period_s(&self) -> f64 {
        self.inner.period_s()
    }
    fn step(&mut self, t: f64, state: &State, reference: &dyn Trajectory) -> (Command, StepStats) {
        let c = self.cfg;
        let finite = state
            .pos
            .iter()
            .chain(&state.quat)
            .chain(&state.vel)
            .chain(&state.rates)
            .all(|v| v.is_finite());
        let predicted = if finite {
            self.predict(state, t - c.latency_s, t + c.lead_s)
        } else {
            *state
        };
        let (cmd, stats) = self.inner.step(t + c.lead_s, &predicted, reference);
        // The modelled thrust at t, then the new command from t on.
        if let Some(&(t0, prev, th0)) = self.history.back() {
            let a = if c.motor_tau_s > 0.0 {
                (-(t - t0).max(0.0) / c.motor_tau_s).exp()
            } else {
                0.0
            };
            self.thrust_est = prev.thrust_n + (th0 - prev.thrust_n) * a;
        }
        if cmd.thrust_n.is_finite() && cmd.rates_rad_s.iter().all(|v| v.is_finite()) {
            self.history.push_back((t, cmd, self.thrust_est));
        }
        let keep_from = t - c.latency_s - 2.0 * self.period_s();
        while self.history.len() > 1 && self.history[1].0 < keep_from {
            self.history.pop_front();
        }
        (cmd, stats)
    }
}

/// Settings of [`ThrustEstimator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustEstimatorConfig {
    /// Nominal mass in kg (the controller's).
    pub mass_kg: f64,
    /// Gravity in m/s^2.
    pub gravity_m_s2: f64,
    /// Motor lag the estimator models, s.
    pub motor_tau_s: f64,
    /// Age of the estimates it receives, s.
    pub latency_s: f64,
    /// Length of the window over which velocity change and thrust impulse are compared, s.
    pub window_s: f64,
    /// Forgetting time constant of the least-squares fit, s.
    pub time_constant_s: f64,
    /// Time constant of the low-pass on the disturbance acceleration, s.
    pub disturbance_time_constant_s: f64,
}

/// One estimate in the window of [`ThrustEstimator`].
#[derive(Clone, Copy, Debug)]
struct WindowSample {
    /// The time it describes, s.
    t: f64,
    /// Velocity, m/s.
    vel: [f64; 3],
    /// Body z axis.
    z_b: [f64; 3],
    /// Modelled motor thrust, N.
    motor_n: f64,
    /// Off the ground with the motors running.
    airborne: bool,
}

/// Online estimate of the thrust efficiency `theta`: the specific force the vehicle really gets
/// per unit of `T / m_nominal`, i.e. `thrust_scale x battery x m_nominal / m_true`.
///
/// Over a sliding window `[tau - W, tau]` of the (delayed) estimates, the measured specific-force
/// impulse `y = v(tau) - v(tau - W) + g e_z W` is compared with the model's
/// `x = integral (T_motor / m) z_b dt`, where `T_motor` is the commanded thrust passed through
/// the motor lag and `z_b` the estimated body z axis; `theta = sum y.x / sum x.x` with
/// exponential forgetting (recursive least squares of a scalar). Windows in which the vehicle is
/// on the ground (z < 5 cm) or the thrust is below 30 % of hover are skipped. Drag and wind enter
/// `y` mostly across the thrust axis and bias `theta` little.
///
/// What `theta` does not explain is the disturbance acceleration
/// `d = (y - theta x) / W` (world frame: drag, wind, model errors), low-passed with
/// `disturbance_time_constant_s`. It is an observer of the external force, not of the tracking
/// error: it uses the commanded thrust and the *estimated* attitude, so the rate loop's lag
/// does not enter it.
#[derive(Clone, Debug)]
pub struct ThrustEstimator {
    cfg: ThrustEstimatorConfig,
    /// Commands: (time, thrust, modelled motor thrust at that time).
    cmds: VecDeque<(f64, f64, f64)>,
    /// Measurements of the window.
    meas: VecDeque<WindowSample>,
    sxy: f64,
    sxx: f64,
    theta: f64,
    initial_thrust_n: f64,
    disturbance: [f64; 3],
}

impl ThrustEstimator {
    /// An estimator starting at `theta = 1` with the motors at `initial_thrust_n`.
    pub fn new(cfg: ThrustEstimatorConfig, initial_thrust_n: f64) -> Self {
        Self {
            cfg,
            cmds: VecDeque::new(),
            meas: VecDeque::new(),
            sxy: 0.0,
            sxx: 0.0,
            theta: 1.0,
            initial_thrust_n,
            disturbance: [0.0; 3],
        }
    }

    /// The disturbance acceleration estimate (world frame, m/s^2; zero until there is evidence).
    pub fn disturbance_m_s2(&self) -> [f64; 3] {
        self.disturbance
    }

    /// The estimate of `theta` (1 until there is evidence).
    pub fn theta(&self) -> f64 {
        self.theta
    }

    fn motor_at(&self, tau: f64) -> f64 {
        let mut m = self.initial_thrust_n;
        for &(t0, cmd, m0) in self.cmds.iter().rev() {
            if t0 <= tau {
                let a = if self.cfg.motor_tau_s > 0.0 {
                    (-(tau - t0) / self.cfg.motor_tau_s).exp()
                } else {
                    0.0
                };
                return cmd + (m0 - cmd) * a;
            }
            m = m0;
        }
        m
    }

    /// Records the thrust command (N, as sent to the motors) issued at `t`.
    pub fn command(&mut self, t: f64, thrust_n: f64) {
        if !(thrust_n.is_finite() && t.is_finite()) {
            return;
        }
        let m = self.motor_at(t);
        self.cmds.push_back((t, thrust_n, m));
        let keep = t - self.cfg.latency_s - self.cfg.window_s - 0.1;
        while self.cmds.len() > 2 && self.cmds[1].0 < keep {
            self.cmds.pop_front();
        }
    }

    /// Processes the estimate `s` received at `t` (describing `t - latency_s`).
    pub fn measure(&mut self, t: f64, s: &State) {
        let ok = s
            .vel
            .iter()
            .chain(&s.quat)
            .chain(&s.pos)
            .all(|v| v.is_finite());
        if !ok {
            return;
        }
        let tau = t - self.cfg.latency_s;
        let q = s.quat;
        let z_b = [
            2.0 * (q[1] * q[3] + q[0] * q[2]),
            2.0 * (q[2] * q[3] - q[0] * q[1]),
            1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]),
        ];
        let m = self.motor_at(tau);
        let hover = self.cfg.mass_kg * self.cfg.gravity_m_s2;
        let airborne = s.pos[2] > 0.05 && m > 0.3 * hover;
        self.meas.push_back(WindowSample {
            t: tau,
            vel: s.vel,
            z_b,
            motor_n: m,
            airborne,
        });
        while self.meas.len() > 2 && self.meas[1].t <= tau - self.cfg.window_s + 1e-9 {
            self.meas.pop_front();
        }
        let (t_old, v_old) = (self.meas[0].t, self.meas[0].vel);
        let w = tau - t_old;
        if w < 0.5 * self.cfg.window_s || !self.meas.iter().all(|e| e.airborne) {
            return;
        }
        let g = self.cfg.gravity_m_s2;
        let y = [
            s.vel[0] - v_old[0],
            s.vel[1] - v_old[1],
            s.vel[2] - v_old[2] + g * w,
        ];
        let mut x = [0.0; 3];
        for k in 1..self.meas.len() {
            let (a, b) = (self.meas[k - 1], self.meas[k]);
            let h = 0.5 * (b.t - a.t) / self.cfg.mass_kg;
            for i in 0..3 {
                x[i] += h * (a.motor_n * a.z_b[i] + b.motor_n * b.z_b[i]);
            }
        }
        let dt = self.meas.back().map_or(0.0, |b| b.t) - self.meas[self.meas.len() - 2].t;
        let lambda = (-dt.max(0.0) / self.cfg.time_constant_s).exp();
        let xy = x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
        let xx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        self.sxy = lambda * self.sxy + xy;
        self.sxx = lambda * self.sxx + xx;
        if self.sxx > 0.0 {
            self.theta = (self.sxy / self.sxx).clamp(0.5, 1.5);
        }
        let a = if self.cfg.disturbance_time_constant_s > 0.0 {
            1.0 - (-dt.max(0.0) / self.cfg.disturbance_time_constant_s).exp()
        } else {
            1.0
        };
        for i in 0..3 {
            let d = ((y[i] - self.theta * x[i]) / w).clamp(-5.0, 5.0);
            self.disturbance[i] += a * (d - self.disturbance[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_and_noise() {
        let cfg = SensorConfig {
            noise: false,
            latency_ms: 2.0,
            ..SensorConfig::default()
        };
        let mut s = Sensors::new(&cfg, 5e-4, State::at_rest([0.0; 3]), Rng::new(1));
        assert_eq!(s.delay_steps(), 4);
        for k in 1..=10 {
            s.record(State::at_rest([k as f64, 0.0, 0.0]));
        }
        // The state of 4 fine steps before the latest (10): 6.
        assert_eq!(s.measure(0.0).pos[0], 6.0);
        let q = perturb(&[1.0, 0.0, 0.0, 0.0], &[0.2, 0.0, 0.0]);
        assert!((q[0] - 0.1f64.cos()).abs() < 1e-15 && (q[1] - 0.1f64.sin()).abs() < 1e-15);
        let cfg = SensorConfig {
            dropout: Some(Window {
                from_s: 1.0,
                to_s: 2.0,
            }),
            ..SensorConfig::default()
        };
        let mut s = Sensors::new(&cfg, 5e-4, State::at_rest([0.0; 3]), Rng::new(1));
        assert!(s.measure(1.5).pos[0].is_nan());
        let m = s.measure(2.5);
        assert!(m.pos[0].is_finite() && m.pos[0] != 0.0);
    }
}
