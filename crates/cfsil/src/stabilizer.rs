//! The firmware's stabilizer loop around its own code: the simulator's
//! [`nanompc_sim::plant13::Stabilizer`] with the Kalman estimator, a controller and the power
//! distribution from the user's checkout, run as `stabilizer.c` runs them at 1 kHz.
//!
//! One tick:
//! 1. the IMU sample (the plant's accelerometer, and its gyro after the sensor driver's 80 Hz
//!    low-pass, which `tests/firmware_traces.rs` checks against the firmware's filter) is queued
//!    to the estimator;
//! 2. the positioning system's measurement, when one is due: motion capture (external position)
//!    at 100 Hz with Gaussian noise;
//! 3. the Kalman estimator's tick (`kalman_core.c`, `mm_position.c`; the prediction at 100 Hz);
//! 4. the setpoint: the host's `[T, w]` as a rate-mode setpoint (the out-of-tree glue's
//!    `rate_setpoint`, as the firmware receives body-rate commands), or, for the firmware's own
//!    position controllers, the reference as the high-level commander's full-state setpoint
//!    (position, velocity, acceleration, jerk, yaw);
//! 5. the controller (`controllerPid`, `controllerMellinger`, `controllerBrescianini`,
//!    `controllerLee`) on the estimate;
//! 6. `powerDistribution`, then the battery compensation's cut-off below `THRUST_MIN` and the cap
//!    ([`nanompc_sim::power`]).
//!
//! The estimate the plant reports to the host's controller is the Kalman filter's.

use crate::{ControllerKind, Firmware, Measurements};
use nanompc_cf::convert::{FullState, RateCommand, full_state_setpoint, rate_setpoint};
use nanompc_cf::types::{Control, SensorData, Setpoint, State as FwState};
use nanompc_sim::disturbance::{Rng, streams};
use nanompc_sim::plant::State;
use nanompc_sim::plant13::{Stabilizer, StabilizerInput};
use nanompc_sim::power::PowerConfig;
use nanompc_traj::Trajectory;

/// Who gives the setpoints.
#[allow(clippy::large_enum_variant)]
pub enum Commander {
    /// The host's controller (the runner's `[T, w]`), into the firmware's PID in rate mode.
    HostRates,
    /// The firmware's own controller `kind`, following `reference` as the high-level commander
    /// would send it.
    Onboard {
        /// The controller.
        kind: ControllerKind,
        /// The reference (the scenario's, from the ground start).
        reference: Box<dyn Trajectory + Send + Sync>,
    },
    /// nanompc's out-of-tree controller (firmware/cf-oot, the flashed `f32` NMPC) called
    /// through its C ABI as the firmware calls it: selected with `stabilizer.controller`
    /// ([`select_out_of_tree`]), `controller()` of the firmware's dispatcher every tick with
    /// the reference as high-level-commander setpoints, `nmpc_task_step` every `period_ms`, and
    /// the firmware's own PID underneath. Its statics allow one such flight per process.
    OutOfTree {
        /// The reference (uploaded to the high-level commander by [`upload_reference`]).
        reference: Box<dyn Trajectory + Send + Sync>,
        /// The NMPC task's period, ms (the firmware's `NMPC_PERIOD_MS`).
        period_ms: u32,
    },
    /// A user's script through the firmware's high-level commander ([`crate::script`]): its
    /// commands issued at their times, the commander's setpoints flown by the firmware's
    /// controller `kind`, or (`None`) by nanompc's out-of-tree controller as in
    /// [`Commander::OutOfTree`] (selected by [`select_out_of_tree`] beforehand).
    Script {
        /// The firmware's controller, or `None` for the out-of-tree NMPC.
        kind: Option<ControllerKind>,
        /// The commands.
        script: crate::script::Script,
        /// The NMPC task's period, ms.
        period_ms: u32,
    },
}

/// Makes `fw` an out-of-tree build with nanompc's controller, booted and switched to it as a
/// user does: the controller bound as the library's `controllerOutOfTree*` (the firmware's own
/// PID underneath), `stabilizer.c`'s start (auto-selection), then the parameter
/// `stabilizer.controller` set to `ControllerTypeOot` through the parameter port, as cflib sets it;
/// the dispatcher switches at the next tick. Fails if the firmware does not take the value.
pub fn select_out_of_tree(fw: &mut Firmware) -> Result<(), crate::Error> {
    nanompc_cf::ffi::firmware::set_host_pid(Some(fw.host_pid()));
    nanompc_cf::ffi::firmware::set_host_trajectory_reader(Some(fw.host_trajectory_reader()));
    fw.bind_out_of_tree()?;
    fw.stabilizer_init();
    let oot = fw.controller_type_oot();
    fw.param_set("stabilizer", "controller", f64::from(oot))
        .map_err(|e| crate::Error::Interface {
            what: format!("selecting the out-of-tree controller: {e}"),
        })?;
    match fw.param_get("stabilizer", "controller") {
        Ok(v) if v == f64::from(oot) => Ok(()),
        other => Err(crate::Error::Interface {
            what: format!("stabilizer.controller reads {other:?} after setting it to {oot}"),
        }),
    }
}

/// The trajectory id [`upload_reference`] defines.
pub const TRAJECTORY_ID: u8 = 1;

/// Uploads `reference` over `[0, duration_s]` to the firmware's high-level commander as a
/// user's script does it with cflib (`upload_trajectory`, `define_trajectory`), in
/// [`crate::hlc::MAX_PIECES`] `poly4d` pieces, and starts it at time 0 (`start_trajectory`,
/// absolute, time scale 1). The stabilizer then takes its setpoints from the commander.
pub fn upload_reference(
    fw: &mut Firmware,
    reference: &dyn Trajectory,
    duration_s: f64,
) -> Result<(), crate::Error> {
    let pieces = crate::hlc::pieces_of(reference, duration_s, crate::hlc::MAX_PIECES);
    let refused = |e: crate::hlc::Refused| crate::Error::Interface {
        what: e.to_string(),
    };
    fw.hlc_init();
    fw.set_time_us(0);
    fw.hlc_upload(TRAJECTORY_ID, &pieces).map_err(refused)?;
    fw.hlc_start(TRAJECTORY_ID, 1.0, false, false)
        .map_err(refused)
}

/// Whether this process has flown the out-of-tree controller (its statics keep their state).
static OOT_USED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Claims the out-of-tree controller for one flight: false if this process already flew it.
pub fn claim_out_of_tree() -> bool {
    !OOT_USED.swap(true, std::sync::atomic::Ordering::AcqRel)
}

impl std::fmt::Debug for Commander {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Commander::HostRates => write!(f, "HostRates"),
            Commander::Onboard { kind, .. } => write!(f, "Onboard({kind:?})"),
            Commander::OutOfTree { period_ms, .. } => write!(f, "OutOfTree({period_ms} ms)"),
            Commander::Script { kind, .. } => write!(f, "Script({kind:?})"),
        }
    }
}

/// How the vehicle knows where it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Positioning {
    /// Motion capture: external position at `rate_hz` with noise `std_m` per axis.
    MotionCapture {
        /// Rate, Hz.
        rate_hz: f64,
        /// Standard deviation per axis, m.
        std_m: f64,
    },
    /// The paper's Flow deck: the PMW3901 optical flow (accumulated pixel counts every 10 ms,
    /// integers, noise 2 counts as the deck driver states it) and the VL53L1x downward range
    /// (every 25 ms up to 4 m, noise `0.0025 (1 + exp(k (d - 2.5)))` m with
    /// `k = ln(0.2 / 0.0025) / 1.5`, the driver's model). The flow's counts are made from the
    /// true body velocity, height and rates with the flow measurement model of `mm_flow.c`
    /// (35 pixels over 0.71674 rad, 10 counts per pixel). No absolute x, y: the position drifts
    /// with the integrated velocity error.
    FlowDeck,
}

/// The VL53L1x's noise model (zranger2.c): standard deviation at range `d`, m.
pub fn tof_std_m(d: f64) -> f64 {
    let k = (0.2f64 / 0.0025).ln() / (4.0 - 2.5);
    0.0025 * (1.0 + (k * (d - 2.5)).exp())
}

/// Flow counts per (m/s over m) and per (rad/s), for one 10 ms accumulation: `10 dt 35 / 0.71674`.
fn flow_gain(dt: f64) -> f64 {
    10.0 * dt * 35.0 / 0.71674
}

/// The Flow deck's measurements at stabilizer tick `tick` (1 kHz) of a vehicle with attitude
/// `r` (body to world), position, world velocity and body rates: the downward range (m, and its
/// standard deviation) every 25 ms below 4 m while the vehicle is less than 60 deg tilted, and
/// the flow (pixel counts over 10 ms, rounded, and the standard deviation 2) every 10 ms, as
/// [`Positioning::FlowDeck`] describes; `normal` draws the noise (the range's first).
pub fn flow_deck_measurement(
    tick: u64,
    r: &[[f64; 3]; 3],
    pos: [f64; 3],
    vel: [f64; 3],
    rates: [f64; 3],
    normal: &mut dyn FnMut() -> f64,
) -> Measurements {
    let r22 = r[2][2];
    let mut m = Measurements::default();
    if tick.is_multiple_of(25) && r22 > 0.5 {
        let d = pos[2].max(0.0) / r22;
        if d < 4.0 {
            let std = tof_std_m(d);
            m.tof = Some(((d + std * normal()) as f32, std as f32));
        }
    }
    if tick.is_multiple_of(10) {
        let dt = 0.01;
        let vb: [f64; 3] = core::array::from_fn(|j| (0..3).map(|k| r[k][j] * vel[k]).sum::<f64>());
        let z = pos[2].max(0.1);
        let g = flow_gain(dt);
        let px = g * (vb[0] * r22 / z - rates[1]) + FLOW_STD_COUNTS * normal();
        let py = g * (vb[1] * r22 / z + rates[0]) + FLOW_STD_COUNTS * normal();
        m.flow = Some((
            [px.round() as f32, py.round() as f32],
            dt as f32,
            FLOW_STD_COUNTS as f32,
        ));
    }
    m
}

/// The flow sensor's noise, counts per axis per 10 ms sample: the Flow deck driver's assumed
/// standard deviation (`flowdeck_v1v2.c`, `flowStdFixed = 2.0f`, the parameter
/// `motion.flowStdFixed`), used here as the true noise.
pub const FLOW_STD_COUNTS: f64 = 2.0;

impl Default for Positioning {
    /// 100 Hz, 1 mm: a lab's motion-capture system streaming `extpos`.
    fn default() -> Self {
        Positioning::MotionCapture {
            rate_hz: 100.0,
            std_m: 0.001,
        }
    }
}

/// The firmware's stabilizer loop (module docs).
#[derive(Debug)]
pub struct FirmwareStabilizer {
    fw: Firmware,
    commander: Commander,
    positioning: Positioning,
    power: PowerConfig,
    acc_std_g: f32,
    rng: Rng,
    started: bool,
    control: Control,
    state: FwState,
    estimate: Option<State>,
    forces: [f64; 4],
    /// The high-level commander's setpoint, held between its 100 Hz updates (the commander's
    /// setpoint queue).
    hl_setpoint: Setpoint,
    /// A script's next command, and what the flight recorded ([`Commander::Script`]).
    script_next: usize,
    script_log: crate::script::ScriptLog,
}

impl FirmwareStabilizer {
    /// The loop with the firmware of `fw` (a library of its own: [`Firmware::load_instance`]),
    /// `commander`'s setpoints and `positioning`; noise from the streams of `seed`.
    pub fn new(
        mut fw: Firmware,
        commander: Commander,
        positioning: Positioning,
        power: PowerConfig,
        seed: u64,
    ) -> Self {
        match &commander {
            Commander::HostRates => fw.controller_init(ControllerKind::Pid),
            Commander::Onboard { kind, .. } => fw.controller_init(*kind),
            Commander::OutOfTree { .. } | Commander::Script { kind: None, .. } => {
                // The app task's start (appMain); the controller itself was selected by
                // select_out_of_tree.
                nanompc_cf::ffi::nmpc_task_init();
            }
            Commander::Script {
                kind: Some(kind), ..
            } => fw.controller_init(*kind),
        }
        Self {
            fw,
            commander,
            positioning,
            power,
            acc_std_g: 0.002,
            rng: Rng::stream(seed, 0, streams::FIRMWARE_SENSORS),
            started: false,
            control: Control::default(),
            state: FwState::default(),
            estimate: None,
            forces: [0.0; 4],
            hl_setpoint: Setpoint::default(),
            script_next: 0,
            script_log: crate::script::ScriptLog::default(),
        }
    }

    /// What a script's flight recorded ([`Commander::Script`]; empty otherwise).
    pub fn script_log(&self) -> &crate::script::ScriptLog {
        &self.script_log
    }

    /// Issues the script's commands due at `t_s` (the firmware's clock already set).
    fn issue_due(&mut self, t_s: f64) {
        let Commander::Script { script, .. } = &self.commander else {
            return;
        };
        while let Some((at, cmd)) = script.commands.get(self.script_next) {
            if *at > t_s + 1e-9 {
                break;
            }
            if let Err(e) = cmd.issue(&mut self.fw) {
                self.script_log.refused.get_or_insert(e);
            }
            self.script_log.issued.push(t_s);
            self.script_next += 1;
        }
    }

    /// The firmware library.
    pub fn firmware(&self) -> &Firmware {
        &self.fw
    }

    fn setpoint(&self, i: &StabilizerInput<'_>) -> Setpoint {
        match &self.commander {
            Commander::HostRates => {
                let c = i.command;
                let u = [
                    c.thrust_n as f32,
                    c.rates_rad_s[0] as f32,
                    c.rates_rad_s[1] as f32,
                    c.rates_rad_s[2] as f32,
                ];
                // The plant hands on a finite command (non-finite parts zeroed).
                let mut sp = rate_setpoint(&Setpoint::default(), &RateCommand::from_input(&u));
                sp.timestamp = i.tick as u32;
                sp
            }
            // The high-level commander's last setpoint (FirmwareStabilizer::tick updates it).
            Commander::OutOfTree { .. } | Commander::Script { .. } => self.hl_setpoint,
            Commander::Onboard { reference, .. } => {
                let r = reference.sample(i.t_s);
                let f = |a: [f64; 3]| a.map(|v| v as f32);
                full_state_setpoint(
                    i.tick as u32,
                    &FullState {
                        pva_j: [f(r.pos), f(r.vel), f(r.acc), f(r.jerk)],
                        yaw_deg: r.yaw.to_degrees() as f32,
                        yaw_rate_deg_s: r.yaw_rate.to_degrees() as f32,
                    },
                )
            }
        }
    }
}

impl Stabilizer for FirmwareStabilizer {
    fn tick(&mut self, i: &StabilizerInput<'_>) -> [f64; 4] {
        let now_ms = i.tick as u32;
        if !self.started {
            let p = i.truth.pos.map(|v| v as f32);
            let yaw = nanompc_quad::attitude::euler_zyx(i.truth.quat)[2] as f32;
            self.fw.kalman_init(p, yaw, now_ms);
            self.started = true;
        }
        // 1. IMU.
        let acc: [f32; 3] =
            core::array::from_fn(|k| i.acc_g[k] + self.acc_std_g * self.rng.normal() as f32);
        self.fw.kalman_imu(acc, i.gyro_deg_s);
        // 2. Positioning.
        let mut m = Measurements::default();
        match self.positioning {
            Positioning::FlowDeck => {
                let r = nanompc_quad::rigid_body::rotation(&i.truth.quat);
                let rng = &mut self.rng;
                m = flow_deck_measurement(
                    i.tick,
                    &r,
                    i.truth.pos,
                    i.truth.vel,
                    i.truth.rates,
                    &mut || rng.normal(),
                );
            }
            Positioning::MotionCapture { rate_hz, std_m } => {
                let every = (1000.0 / rate_hz).round().max(1.0) as u64;
                if i.tick.is_multiple_of(every) {
                    let p: [f32; 3] = core::array::from_fn(|k| {
                        (i.truth.pos[k] + std_m * self.rng.normal()) as f32
                    });
                    m.position = Some((p, std_m.max(1e-4) as f32));
                }
            }
        }
        // 3. The estimate.
        self.state = self.fw.kalman_step(now_ms, !i.on_ground, &m);
        let q = self.state.attitude_quaternion;
        self.estimate = Some(State {
            pos: [
                self.state.position.x,
                self.state.position.y,
                self.state.position.z,
            ]
            .map(f64::from),
            quat: [q.w, q.x, q.y, q.z].map(f64::from),
            vel: [
                self.state.velocity.x,
                self.state.velocity.y,
                self.state.velocity.z,
            ]
            .map(f64::from),
            rates: i.gyro_deg_s.map(|w| f64::from(w).to_radians()),
        });
        // 4.-5. Setpoint and controller.
        let script = matches!(self.commander, Commander::Script { .. });
        if script || matches!(self.commander, Commander::OutOfTree { .. }) {
            // stabilizer.c: the high-level commander's setpoint when it gives one, stamped as
            // commanderSetSetpoint stamps it.
            self.fw.set_time_us(i.tick * 1000);
            let mut hl = self.hl_setpoint;
            if self.fw.hlc_setpoint(&mut hl, &self.state, now_ms) {
                hl.timestamp = now_ms;
                self.hl_setpoint = hl;
                // A position setpoint (not the stop the commander gives once a landing ends).
                if script && nanompc_cf::convert::is_position_setpoint(&hl) {
                    let p = hl.position;
                    self.script_log.samples.push(crate::script::Sample {
                        t_s: i.t_s,
                        setpoint_m: [p.x, p.y, p.z].map(f64::from),
                        truth_m: i.truth.pos,
                        traj: if matches!(self.commander, Commander::Script { kind: None, .. }) {
                            nanompc_cf::ffi::nmpc_log
                                .traj
                                .load(std::sync::atomic::Ordering::Relaxed)
                        } else {
                            0
                        },
                    });
                }
            }
            // The script's commands due now: after the commander was told this tick's state
            // (its takeoff and go-to plan from it), as its task takes them between ticks.
            self.issue_due(i.t_s);
        }
        let sp = self.setpoint(i);
        let mut sensors = SensorData::default();
        sensors.acc.x = acc[0];
        sensors.acc.y = acc[1];
        sensors.acc.z = acc[2];
        sensors.gyro.x = i.gyro_deg_s[0];
        sensors.gyro.y = i.gyro_deg_s[1];
        sensors.gyro.z = i.gyro_deg_s[2];
        let state = self.state;
        match &self.commander {
            Commander::HostRates => self.fw.controller(
                ControllerKind::Pid,
                &mut self.control,
                &sp,
                &sensors,
                &state,
                now_ms,
            ),
            Commander::Onboard { kind, .. } => {
                self.fw
                    .controller(*kind, &mut self.control, &sp, &sensors, &state, now_ms)
            }
            Commander::Script {
                kind: Some(kind), ..
            } => self
                .fw
                .controller(*kind, &mut self.control, &sp, &sensors, &state, now_ms),
            Commander::OutOfTree { period_ms, .. }
            | Commander::Script {
                kind: None,
                period_ms,
                ..
            } => {
                if now_ms.is_multiple_of((*period_ms).max(1)) {
                    // The app task's step, as if it had just finished before this tick.
                    nanompc_cf::ffi::nmpc_task_step();
                }
                // stabilizer.c's controller path: the selection by stabilizer.controller, then
                // controller.c's dispatch to controllerOutOfTree.
                self.fw
                    .stabilizer_controller(&mut self.control, &sp, &sensors, &state, now_ms);
            }
        }
        // 6. Power distribution, cut-off, cap.
        let m = self.fw.power_distribution(&self.control);
        self.forces = self.power.forces_of_commands(&m, i.motor_max_n);
        self.forces
    }

    fn estimate(&self) -> Option<State> {
        self.estimate
    }
}

impl Drop for FirmwareStabilizer {
    fn drop(&mut self) {
        if matches!(
            self.commander,
            Commander::OutOfTree { .. } | Commander::Script { kind: None, .. }
        ) {
            // The library that holds the PID is about to go.
            nanompc_cf::ffi::firmware::set_host_pid(None);
            nanompc_cf::ffi::firmware::set_host_trajectory_reader(None);
        }
    }
}
