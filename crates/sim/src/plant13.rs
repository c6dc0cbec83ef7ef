//! The realistic plant: the 13-state rigid body driven by four lagging motors through the
//! X mixer, the firmware's 500 Hz rate loop, ground contact with crash detection, and the
//! disturbances of [`crate::disturbance`] and [`crate::sensors`], each switchable.
//!
//! ## One fine step (`1 / physics_hz`, default 0.5 ms)
//! 1. The command `[T, w]` enters a ring buffer (actuation delay) and comes out
//!    `actuation_delay_ms` later.
//! 2. Every `physics_hz / gyro_hz` steps (1 kHz) the gyro (true rates plus noise) passes the
//!    sensor driver's 80 Hz 2nd-order low-pass; every `physics_hz / rate_hz` steps (500 Hz) the
//!    firmware's rate loop ([`crate::rate_loop`], `controller_pid.c` in rate mode, checked against
//!    the firmware's code) turns the delayed rate setpoint, the filtered gyro and the yaw into
//!    int16 commands, and the firmware's power distribution ([`crate::power`]) mixes them into
//!    four motor forces: cut off below `THRUST_MIN`, the excess over the motors' maximum taken
//!    from all four.
//! 3. Each motor follows its setpoint through a first-order lag (exact discretisation); the thrust
//!    it gives is that times the thrust mismatch and the battery factor.
//! 4. The rigid body takes one RK4 step with the motors' mean thrust over the step, drag of the
//!    air-relative velocity, and the wind of that step.
//! 5. Ground contact, crash checks, then the true state goes into the sensors' ring.
//!
//! ## Ground
//! The ground is the plane z = 0. The vehicle rests on it while the vertical thrust does not
//! exceed its weight: position held, velocity and rates zero, attitude levelled (its yaw kept),
//! rate-loop integrators reset (the firmware resets them at zero thrust). It cannot pass below
//! z = 0 and does not bounce: at touchdown the velocity is zeroed. Touching down faster than
//! `safe_touchdown_m_s` (vertical), or tilted beyond `max_tilt_deg`, is a crash; tilting beyond
//! `max_tilt_deg` in flight (a flip) is a crash, and so is a non-finite state. After a crash the
//! plant freezes: the state stays as it was, with zero velocity and rates, and [`RealisticPlant::crash`]
//! says when and why.

use crate::controller::Command;
use crate::disturbance::{BatteryConfig, Mismatch, Rng, Wind, WindConfig, streams};
use crate::plant::{Plant, State};
use crate::power::PowerConfig;
use crate::rate_loop::{FirmwareRateLoop, Lpf2p, RateLoopConfig};
use crate::sensors::{SensorConfig, SensorLink, Sensors};
use nanompc_quad::attitude::euler_zyx;
use nanompc_quad::rigid_body::tilt_rad;
use nanompc_quad::{BodyInput, Mixer, RigidBody, RigidBodyParams, Vehicle};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Motor model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorConfig {
    /// Whether the motors lag (off: thrust follows the setpoint at once).
    pub lag: bool,
    /// First-order time constant of the thrust in s.
    pub time_constant_s: f64,
}

impl Default for MotorConfig {
    /// 25 ms: within the 12-30 ms simulators use for the Crazyflie's motors.
    fn default() -> Self {
        Self {
            lag: true,
            time_constant_s: 0.025,
        }
    }
}

/// Rotor drag, linear in the air-relative velocity (body axes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DragConfig {
    /// Whether drag acts.
    pub enabled: bool,
    /// Coefficients along body x, y, z in N s/m.
    pub coeff_n_s_m: [f64; 3],
}

impl Default for DragConfig {
    /// Foerster (2015): `K = diag(9.1785, 9.1785, 10.311) 1e-7 kg/rad` times the sum of the four
    /// rotor speeds at hover. A 27 g Crazyflie 2.1 hovers at about 1,516 rad/s per rotor (from the
    /// thrust coefficient 2.88e-8 N s^2: `sqrt(m g / (4 k_f))`; Bitcraze's rpm-to-thrust fit gives
    /// about 1,744): 4 x 1,516 rad/s gives 5.57e-3, 5.57e-3, 6.25e-3 N s/m.
    fn default() -> Self {
        Self {
            enabled: false,
            coeff_n_s_m: [5.57e-3, 5.57e-3, 6.25e-3],
        }
    }
}

/// Ground contact and crash rules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundConfig {
    /// Whether the ground exists (off: free space, only flips and divergence crash).
    pub enabled: bool,
    /// Highest vertical touchdown speed that is not a crash, m/s.
    pub safe_touchdown_m_s: f64,
    /// Tilt beyond which the vehicle counts as flipped, deg.
    pub max_tilt_deg: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            safe_touchdown_m_s: 1.0,
            max_tilt_deg: 80.0,
        }
    }
}

/// Everything about the realistic plant. `Default` is the issue's "realistic plant without
/// wind": motor lag, the firmware's rate loop, estimate noise, 10 ms latency; no drag, wind,
/// mismatch, actuation delay or battery sag.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Nominal vehicle (a [`Vehicle`] name: `reference`, `cf21`, `paper`); the controllers get
    /// this one, the plant this one with the mismatch applied.
    pub vehicle: String,
    /// Rigid-body integration rate in Hz (RK4).
    pub physics_hz: f64,
    /// Motors.
    pub motor: MotorConfig,
    /// Rate loop.
    pub rate_loop: RateLoopConfig,
    /// From the rate loop's commands to motor forces (the firmware's power distribution).
    pub power: PowerConfig,
    /// Rotor drag.
    pub drag: DragConfig,
    /// Wind.
    pub wind: WindConfig,
    /// Model mismatch.
    pub mismatch: Mismatch,
    /// Estimate noise and latency.
    pub sensors: SensorConfig,
    /// Delay between the controller's command and the rate loop seeing it, ms.
    pub actuation_delay_ms: f64,
    /// Battery sag.
    pub battery: BatteryConfig,
    /// Ground and crash rules.
    pub ground: GroundConfig,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            vehicle: Vehicle::CF21_BARE.name.to_string(),
            physics_hz: 2000.0,
            motor: MotorConfig::default(),
            rate_loop: RateLoopConfig::default(),
            power: PowerConfig::default(),
            drag: DragConfig::default(),
            wind: WindConfig::default(),
            mismatch: Mismatch::default(),
            sensors: SensorConfig::default(),
            actuation_delay_ms: 0.0,
            battery: BatteryConfig::default(),
            ground: GroundConfig::default(),
        }
    }
}

/// A configuration the plant cannot run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlantError(pub String);

impl core::fmt::Display for PlantError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlantError {}

impl PlantConfig {
    /// Everything off: the rigid body with ideal rate tracking, no lag, no noise, no latency (the
    /// ground stays). Close to the controller's own model.
    pub fn ideal() -> Self {
        let mut c = Self::default();
        c.motor.lag = false;
        c.rate_loop.enabled = false;
        c.sensors.noise = false;
        c.sensors.latency_ms = 0.0;
        c
    }

    /// The nominal vehicle.
    pub fn nominal_vehicle(&self) -> Result<Vehicle, PlantError> {
        Vehicle::by_name(&self.vehicle)
            .ok_or_else(|| PlantError(format!("unknown vehicle '{}'", self.vehicle)))
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlantError> {
        let e = |s: &str| Err(PlantError(s.to_string()));
        self.nominal_vehicle()?;
        if !(self.physics_hz >= 100.0 && self.physics_hz <= 1e6) {
            return e("physics_hz must be in [100, 1e6]");
        }
        if !(self.motor.time_constant_s >= 0.0 && self.motor.time_constant_s.is_finite()) {
            return e("motor.time_constant_s must be finite and non-negative");
        }
        self.rate_loop
            .validate()
            .map_err(|s| PlantError(s.into()))?;
        if self.rate_loop.rate_hz > self.physics_hz || self.rate_loop.gyro_hz > self.physics_hz {
            return e("rate_loop.rate_hz and gyro_hz must not exceed physics_hz");
        }
        self.power.validate().map_err(|s| PlantError(s.into()))?;
        self.sensors.validate().map_err(|s| PlantError(s.into()))?;
        let m = &self.mismatch;
        let scales = [
            m.mass_scale,
            m.thrust_scale,
            m.inertia_scale[0],
            m.inertia_scale[1],
            m.inertia_scale[2],
        ];
        if !scales.iter().all(|s| s.is_finite() && *s > 0.0) {
            return e("mismatch scales must be positive");
        }
        if !(self.actuation_delay_ms >= 0.0 && self.actuation_delay_ms <= 10_000.0) {
            return e("actuation_delay_ms must be in [0, 10000]");
        }
        let w = &self.wind;
        if !(w
            .mean_m_s
            .iter()
            .chain(&w.gust_std_m_s)
            .all(|v| v.is_finite())
            && w.gust_std_m_s.iter().all(|v| *v >= 0.0)
            && w.gust_time_constant_s > 0.0)
        {
            return e("wind: finite mean, non-negative gusts, positive time constant");
        }
        if !self
            .drag
            .coeff_n_s_m
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return e("drag coefficients must be finite and non-negative");
        }
        let g = &self.ground;
        if !(g.safe_touchdown_m_s > 0.0 && g.max_tilt_deg > 0.0 && g.max_tilt_deg <= 180.0) {
            return e("ground: positive touchdown speed, tilt limit in (0, 180] deg");
        }
        let b = &self.battery;
        if !(b.sag_pct_per_min.is_finite() && b.floor >= 0.0 && b.floor <= 1.0) {
            return e("battery: finite sag, floor in [0, 1]");
        }
        Ok(())
    }
}

/// Why a run crashed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum CrashReason {
    /// Touched down faster than the safe speed.
    HardLanding,
    /// Tilted beyond the limit (in flight or at touchdown).
    Flipped,
    /// The state became non-finite.
    Diverged,
    /// The body touched an obstacle or wall (`obstacle_plant`).
    Collision,
}

impl CrashReason {
    /// The name used in logs and CSV files.
    pub fn as_str(self) -> &'static str {
        match self {
            CrashReason::HardLanding => "hard_landing",
            CrashReason::Flipped => "flipped",
            CrashReason::Diverged => "diverged",
            CrashReason::Collision => "collision",
        }
    }

    /// The reason of a name written by [`CrashReason::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "hard_landing" => Some(CrashReason::HardLanding),
            "flipped" => Some(CrashReason::Flipped),
            "diverged" => Some(CrashReason::Diverged),
            "collision" => Some(CrashReason::Collision),
            _ => None,
        }
    }
}

/// A crash: when and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crash {
    /// Time in s.
    pub t_s: f64,
    /// Reason.
    pub reason: CrashReason,
    /// Vertical speed at the crash in m/s (negative: descending).
    pub vz_m_s: f64,
    /// Tilt at the crash in deg.
    pub tilt_deg: f64,
}

/// What the vehicle's firmware sees at one 1 kHz stabilizer tick.
#[derive(Clone, Copy, Debug)]
pub struct StabilizerInput<'a> {
    /// Stabilizer tick (1 kHz: the tick is the time in ms).
    pub tick: u64,
    /// Time in s.
    pub t_s: f64,
    /// The runner's command `[T, w]`, after the actuation delay (non-finite parts replaced by
    /// zero).
    pub command: &'a Command,
    /// Gyro in deg/s, body frame, after the sensor driver's low-pass.
    pub gyro_deg_s: [f32; 3],
    /// Accelerometer (specific force) in g, body frame.
    pub acc_g: [f32; 3],
    /// The true state (for the stabilizer's own sensor models: motion capture, flow, ranges).
    pub truth: &'a State,
    /// Whether the vehicle rests on the ground.
    pub on_ground: bool,
    /// The most force one motor gives, N.
    pub motor_max_n: f64,
}

/// The firmware between the sensors and the motors: one call per 1 kHz stabilizer tick gives
/// the four motor forces. [`ModelStabilizer`] is this crate's model of `controller_pid.c` in rate
/// mode; the firmware's own code runs through nanompc-cfsil.
pub trait Stabilizer: std::fmt::Debug + Send {
    /// One tick: the four motor forces in N.
    fn tick(&mut self, input: &StabilizerInput<'_>) -> [f64; 4];

    /// The vehicle's own state estimate, if it runs one (the plant then reports it to the
    /// controller, after the measurement latency, instead of the truth with noise).
    fn estimate(&self) -> Option<State> {
        None
    }
}

/// The firmware's rate loop and power distribution as [`crate::rate_loop`] and [`crate::power`]
/// model them: the rate loop on every second tick (500 Hz), the last forces held in between.
#[derive(Clone, Debug)]
pub struct ModelStabilizer {
    rate_loop: FirmwareRateLoop,
    power: PowerConfig,
    enabled: bool,
    div: u64,
    forces: [f64; 4],
}

impl ModelStabilizer {
    /// The model of `cfg`'s rate loop and power stage.
    pub fn new(cfg: &PlantConfig) -> Self {
        let div = ((cfg.rate_loop.gyro_hz / cfg.rate_loop.rate_hz).round() as u64).max(1);
        let mut rl = cfg.rate_loop.clone();
        rl.rate_hz = cfg.rate_loop.gyro_hz / div as f64;
        Self {
            rate_loop: FirmwareRateLoop::new(&rl),
            power: cfg.power.clone(),
            enabled: cfg.rate_loop.enabled,
            div,
            forces: [0.0; 4],
        }
    }
}

impl Stabilizer for ModelStabilizer {
    fn tick(&mut self, i: &StabilizerInput<'_>) -> [f64; 4] {
        if !i.tick.is_multiple_of(self.div) {
            return self.forces;
        }
        let (thrust_n, rates) = (i.command.thrust_n, i.command.rates_rad_s);
        let e = euler_zyx(i.truth.quat);
        let yaw_deg = e[2].to_degrees() as f32;
        let thrust_cmd = self.power.thrust_command(thrust_n);
        let cmd = if self.enabled && !i.on_ground {
            let sp = [
                rates[0].to_degrees() as f32,
                -rates[1].to_degrees() as f32,
                rates[2].to_degrees() as f32,
            ];
            let att = [e[0].to_degrees() as f32, -e[1].to_degrees() as f32, yaw_deg];
            self.rate_loop.update(sp, thrust_cmd, i.gyro_deg_s, att)
        } else {
            // On the ground (or without a rate loop) the motors carry the thrust alone.
            self.rate_loop.reset(yaw_deg);
            crate::rate_loop::LegacyCommand {
                thrust: thrust_cmd,
                ..Default::default()
            }
        };
        self.forces = self.power.motor_forces(&cmd, i.motor_max_n);
        self.forces
    }
}

/// The realistic plant (module docs), with the stabilizer `S` between its sensors and motors.
#[derive(Debug)]
pub struct RealisticPlant<S: Stabilizer = ModelStabilizer> {
    cfg: PlantConfig,
    body: RigidBody,
    params: RigidBodyParams,
    /// The plant's mixer (nominal geometry: the mismatch is in mass, inertia and thrust).
    mixer: Mixer,
    stabilizer: S,
    /// The sensor driver's gyro low-pass per axis, and its latest output (deg/s).
    gyro_lpf: [Lpf2p; 3],
    gyro_deg_s: [f32; 3],
    /// The accelerometer's latest reading (g, body) and the velocity it was differenced from.
    acc_g: [f32; 3],
    vel_prev: [f64; 3],
    /// Fine steps per stabilizer tick (1 kHz).
    gyro_div: usize,
    /// Motor states, in commanded newtons (before the thrust mismatch and battery factor).
    motors: [f64; 4],
    motor_sp: [f64; 4],
    cmd_ring: VecDeque<Command>,
    wind: Wind,
    sensors: Sensors,
    link: SensorLink,
    gyro_rng: Rng,
    dt: f64,
    tick: u64,
    t: f64,
    /// Carry of `advance` durations that are not whole fine steps, s.
    carry: f64,
    on_ground: bool,
    crash: Option<Crash>,
    max_tilt_rad: f64,
    hover_per_motor_n: f64,
}

/// Fine steps within `dt` seconds at `dt_fine`, with `carry` the remainder of earlier calls.
fn fine_steps(dt: f64, dt_fine: f64, carry: &mut f64) -> usize {
    let total = dt + *carry;
    let n = (total / dt_fine + 1e-9).floor().max(0.0);
    *carry = total - n * dt_fine;
    n as usize
}

impl RealisticPlant {
    /// The plant of `cfg` starting at `initial`, with the random streams of `seed` (wind, noise,
    /// gyro), and the model of the firmware's rate loop ([`ModelStabilizer`]). On the ground
    /// (`z <= 0`) the motors start off; in the air, at the plant's hover thrust.
    pub fn new(cfg: &PlantConfig, initial: State, seed: u64) -> Result<Self, PlantError> {
        cfg.validate()?;
        Self::with_stabilizer(cfg, initial, seed, ModelStabilizer::new(cfg))
    }
}

impl<S: Stabilizer> RealisticPlant<S> {
    /// As [`RealisticPlant::new`] with `stabilizer` between the sensors and the motors.
    pub fn with_stabilizer(
        cfg: &PlantConfig,
        initial: State,
        seed: u64,
        stabilizer: S,
    ) -> Result<Self, PlantError> {
        cfg.validate()?;
        let v = cfg.nominal_vehicle()?;
        let mut params = RigidBodyParams::of(&v);
        params.mass_kg *= cfg.mismatch.mass_scale;
        for i in 0..3 {
            params.inertia_kg_m2[i] *= cfg.mismatch.inertia_scale[i];
        }
        if cfg.drag.enabled {
            params.drag_n_s_m = cfg.drag.coeff_n_s_m;
        }
        let mixer = Mixer::of(&v);
        let dt = 1.0 / cfg.physics_hz;
        let gyro_div = ((cfg.physics_hz / cfg.rate_loop.gyro_hz).round() as usize).max(1);
        let gyro_hz = cfg.physics_hz / gyro_div as f64;
        let on_ground = cfg.ground.enabled && initial.pos[2] <= 1e-9;
        let mut body = RigidBody {
            pos: initial.pos,
            quat: initial.quat,
            vel: initial.vel,
            rates: initial.rates,
        };
        if on_ground {
            body.pos[2] = 0.0;
            body.vel = [0.0; 3];
            body.rates = [0.0; 3];
        }
        let gain = cfg.mismatch.thrust_scale * cfg.battery.factor(0.0);
        let hover_per_motor_n = 0.25 * params.mass_kg * params.gravity_m_s2 / gain;
        let m0 = if on_ground { 0.0 } else { hover_per_motor_n };
        let cmd0 = Command {
            thrust_n: if on_ground { 0.0 } else { v.hover_thrust_n() },
            rates_rad_s: if on_ground { [0.0; 3] } else { initial.rates },
        };
        let delay = (cfg.actuation_delay_ms * 1e-3 / dt).round() as usize;
        let mut cmd_ring = VecDeque::with_capacity(delay + 1);
        cmd_ring.resize(delay, cmd0);
        let start = to_state(&body);
        let mut sensors = Sensors::new(
            &cfg.sensors,
            dt,
            start,
            Rng::stream(seed, 0, streams::ESTIMATE),
        );
        let link = SensorLink::new(sensors.measure(0.0));
        Ok(Self {
            cfg: cfg.clone(),
            body,
            params,
            mixer,
            stabilizer,
            gyro_lpf: [Lpf2p::new(gyro_hz as f32, cfg.rate_loop.gyro_lpf_hz as f32); 3],
            gyro_deg_s: [0.0; 3],
            acc_g: [0.0, 0.0, 1.0],
            vel_prev: body.vel,
            gyro_div,
            motors: [m0; 4],
            motor_sp: [m0; 4],
            cmd_ring,
            wind: Wind::new(&cfg.wind, Rng::stream(seed, 0, streams::WIND)),
            sensors,
            link,
            gyro_rng: Rng::stream(seed, 0, streams::GYRO),
            dt,
            tick: 0,
            t: 0.0,
            carry: 0.0,
            on_ground,
            crash: None,
            max_tilt_rad: cfg.ground.max_tilt_deg.to_radians(),
            hover_per_motor_n,
        })
    }

    /// The link a [`crate::sensors::Measured`] controller reads the estimate from.
    pub fn sensor_link(&self) -> SensorLink {
        self.link.clone()
    }

    /// The latest estimate (what the link holds).
    pub fn measured(&self) -> State {
        self.link.get()
    }

    /// The crash, if one happened.
    pub fn crash(&self) -> Option<Crash> {
        self.crash
    }

    /// Whether the vehicle rests on the ground.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }

    /// Simulated time in s.
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// The motor thrusts now (N, after mismatch and battery).
    pub fn motor_thrusts_n(&self) -> [f64; 4] {
        let g = self.thrust_gain(self.t);
        self.motors.map(|f| f * g)
    }

    /// The plant's rigid-body parameters (with the mismatch applied).
    pub fn params(&self) -> &RigidBodyParams {
        &self.params
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    fn thrust_gain(&self, t: f64) -> f64 {
        self.cfg.mismatch.thrust_scale * self.cfg.battery.factor(t)
    }

    fn set_crash(&mut self, reason: CrashReason) {
        let vz = self.body.vel[2];
        let tilt = self.body.tilt_rad().to_degrees();
        self.crash = Some(Crash {
            t_s: self.t,
            reason,
            vz_m_s: vz,
            tilt_deg: tilt,
        });
        self.body.vel = [0.0; 3];
        self.body.rates = [0.0; 3];
        if self.cfg.ground.enabled && self.body.pos[2] < 0.0 {
            self.body.pos[2] = 0.0;
        }
    }

    fn fine_step(&mut self, cmd: &Command) {
        // 1. Actuation delay.
        self.cmd_ring.push_back(*cmd);
        let c = self.cmd_ring.pop_front().unwrap_or(*cmd);
        let thrust_sp = if c.thrust_n.is_finite() {
            c.thrust_n
        } else {
            0.0
        };
        let rates_sp = if c.rates_rad_s.iter().all(|v| v.is_finite()) {
            c.rates_rad_s
        } else {
            [0.0; 3]
        };
        // 2. At each 1 kHz stabilizer tick: the gyro through the sensor driver's low-pass, the
        //    accelerometer, and the stabilizer's motor forces.
        if self.tick.is_multiple_of(self.gyro_div as u64) {
            let s = self.cfg.sensors.gyro_std_rad_s;
            let noisy = self.cfg.sensors.noise && s > 0.0;
            for i in 0..3 {
                let w = self.body.rates[i]
                    + if noisy {
                        s * self.gyro_rng.normal()
                    } else {
                        0.0
                    };
                let d = w.to_degrees() as f32;
                self.gyro_deg_s[i] = if self.cfg.rate_loop.gyro_lpf_hz > 0.0 {
                    self.gyro_lpf[i].apply(d)
                } else {
                    d
                };
            }
            let dt_tick = self.dt * self.gyro_div as f64;
            let g = self.params.gravity_m_s2;
            let f_world: [f64; 3] = core::array::from_fn(|i| {
                (self.body.vel[i] - self.vel_prev[i]) / dt_tick + if i == 2 { g } else { 0.0 }
            });
            let r = nanompc_quad::rigid_body::rotation(&self.body.quat);
            let f_body: [f64; 3] =
                core::array::from_fn(|j| (0..3).map(|i| r[i][j] * f_world[i]).sum::<f64>());
            self.acc_g = f_body.map(|v| (v / 9.81) as f32);
            self.vel_prev = self.body.vel;
            let truth = to_state(&self.body);
            let delayed = Command {
                thrust_n: thrust_sp,
                rates_rad_s: rates_sp,
            };
            self.motor_sp = self.stabilizer.tick(&StabilizerInput {
                tick: self.tick / self.gyro_div as u64,
                t_s: self.t,
                command: &delayed,
                gyro_deg_s: self.gyro_deg_s,
                acc_g: self.acc_g,
                truth: &truth,
                on_ground: self.on_ground,
                motor_max_n: self.mixer.thrust_max_n,
            });
        }
        self.tick += 1;
        // 3. Motors.
        let before = self.motors;
        if self.cfg.motor.lag && self.cfg.motor.time_constant_s > 0.0 {
            let a = 1.0 - (-self.dt / self.cfg.motor.time_constant_s).exp();
            for i in 0..4 {
                self.motors[i] += a * (self.motor_sp[i] - self.motors[i]);
            }
        } else {
            self.motors = self.motor_sp;
        }
        let g = self.thrust_gain(self.t + 0.5 * self.dt);
        let mean: [f64; 4] = core::array::from_fn(|i| 0.5 * (before[i] + self.motors[i]) * g);
        let mut wrench = self.mixer.wrench(&mean);
        if !self.cfg.rate_loop.enabled {
            // Ideal rate tracking: the body rates are the command, the motors carry the thrust.
            wrench.torque_n_m = [0.0; 3];
            if !self.on_ground {
                self.body.rates = rates_sp;
            }
        }
        // 4. Rigid body.
        let u = BodyInput {
            wrench,
            wind_m_s: self.wind.velocity_m_s(),
            force_world_n: [0.0; 3],
        };
        self.wind.advance(self.dt);
        let m = self.params.mass_kg;
        let lift = rotation_zz(&self.body.quat) * wrench.thrust_n - m * self.params.gravity_m_s2;
        if self.on_ground && lift <= 0.0 {
            // Resting: held in place, levelled (yaw kept).
            self.body.vel = [0.0; 3];
            self.body.rates = [0.0; 3];
            self.body.quat = level(&self.body.quat);
        } else {
            self.on_ground = false;
            let vz_before = self.body.vel[2];
            self.body.step_rk4(&self.params, &u, self.dt);
            if !self.cfg.rate_loop.enabled {
                self.body.rates = rates_sp;
            }
            // 5. Ground contact and crashes.
            if !self.body.is_finite() {
                self.set_crash(CrashReason::Diverged);
            } else if self.cfg.ground.enabled && self.body.pos[2] <= 0.0 {
                let vz = self.body.vel[2].min(vz_before);
                let tilt = self.body.tilt_rad();
                self.body.pos[2] = 0.0;
                if -vz > self.cfg.ground.safe_touchdown_m_s {
                    self.body.vel[2] = vz;
                    self.set_crash(CrashReason::HardLanding);
                } else if tilt > self.max_tilt_rad {
                    self.set_crash(CrashReason::Flipped);
                } else {
                    self.on_ground = true;
                    self.body.vel = [0.0; 3];
                    self.body.rates = [0.0; 3];
                    self.body.quat = level(&self.body.quat);
                }
            } else if self.body.tilt_rad() > self.max_tilt_rad {
                self.set_crash(CrashReason::Flipped);
            }
        }
        self.t += self.dt;
        let measured = self
            .stabilizer
            .estimate()
            .unwrap_or_else(|| to_state(&self.body));
        self.sensors.record(measured);
    }
}

/// `R[2][2]` of a unit quaternion: the vertical component of body z.
fn rotation_zz(q: &[f64; 4]) -> f64 {
    1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
}

/// The level attitude with `q`'s heading (yaw-only quaternion).
fn level(q: &[f64; 4]) -> [f64; 4] {
    let yaw = nanompc_quad::attitude::euler_zyx(*q)[2];
    if !yaw.is_finite() {
        return [1.0, 0.0, 0.0, 0.0];
    }
    [(0.5 * yaw).cos(), 0.0, 0.0, (0.5 * yaw).sin()]
}

fn to_state(b: &RigidBody) -> State {
    State {
        pos: b.pos,
        quat: b.quat,
        vel: b.vel,
        rates: b.rates,
    }
}

impl<S: Stabilizer> Plant for RealisticPlant<S> {
    fn state(&self) -> State {
        to_state(&self.body)
    }

    fn advance(&mut self, cmd: &Command, dt: f64) {
        let n = fine_steps(dt, self.dt, &mut self.carry);
        for _ in 0..n {
            if self.crash.is_some() {
                self.t += self.dt;
                continue;
            }
            self.fine_step(cmd);
        }
        let m = self.sensors.measure(self.t);
        self.link.set(m);
    }
}

impl<S: Stabilizer> RealisticPlant<S> {
    /// The stabilizer.
    pub fn stabilizer(&self) -> &S {
        &self.stabilizer
    }

    /// Thrust per motor (in commanded newtons) that holds the plant's weight at t = 0.
    pub fn hover_per_motor_n(&self) -> f64 {
        self.hover_per_motor_n
    }

    /// The tilt now, deg.
    pub fn tilt_deg(&self) -> f64 {
        tilt_rad(&self.body.quat).to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fine_steps_carry_the_remainder() {
        let mut c = 0.0;
        let n: usize = (0..3).map(|_| fine_steps(0.01, 0.003, &mut c)).sum();
        assert_eq!(n, 10);
        assert!((c - 0.0).abs() < 1e-12);
    }

    #[test]
    fn config_round_trips_through_json_and_rejects_unknown_fields() {
        let c = PlantConfig::default();
        let s = serde_json::to_string(&c).unwrap();
        let back: PlantConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        let partial: PlantConfig =
            serde_json::from_str(r#"{"wind": {"enabled": true, "mean_m_s": [1, 0, 0]}}"#).unwrap();
        assert!(partial.wind.enabled && partial.motor.lag);
        assert!(serde_json::from_str::<PlantConfig>(r#"{"windd": {}}"#).is_err());
        let mut bad = PlantConfig::default();
        bad.mismatch.mass_scale = -1.0;
        assert!(bad.validate().is_err());
    }
}
