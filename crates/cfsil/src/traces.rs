//! Golden traces: the firmware's own code on fixed input sequences, written as CSV.
//!
//! CI has no firmware checkout, so the simulator's tests check its models of the firmware against
//! these recorded outputs (crates/sim/tests/golden/). Each file starts with `#` lines naming the
//! firmware commit and the command that regenerates it; then a header row and one row per tick.
//! Inputs are deterministic (steps, chirps and a fixed pseudo-random sequence), so a trace
//! changes only when the firmware's code does.
//!
//! - `gyro_lpf.csv`: the 2nd-order low-pass of the sensor drivers (`lpf2pInit(1000, 80)`) on a
//!   step, a chirp and noise.
//! - `rate_loop.csv`: `controllerPid` in rate mode (roll, pitch, yaw rates as setpoints, thrust
//!   on the legacy scale, as the NMPC's commands reach the firmware), then `powerDistribution`
//!   and `powerDistributionCap`: one row per 1 kHz stabilizer tick.
//! - `constants.csv`: the platform's thrust limits, motor curve and rates.

use crate::{ControllerKind, Firmware};
use nanompc_cf::convert::{RateCommand, rate_setpoint};
use nanompc_cf::types::{Control, SensorData, Setpoint, State, control_mode};
use std::fmt::Write as _;

/// The command that regenerates the traces.
pub const REGENERATE: &str = "cargo run --release -- firmware traces --cf-firmware DIR";

/// One trace: a file name and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// File name.
    pub name: &'static str,
    /// CSV text.
    pub text: String,
}

/// A fixed pseudo-random sequence in [-1, 1) (a 32-bit LCG: the same numbers everywhere).
#[derive(Clone, Debug)]
pub struct Lcg(u32);

impl Lcg {
    /// The sequence from `seed`.
    pub fn new(seed: u32) -> Self {
        Self(seed)
    }

    /// The next number.
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (self.0 >> 8) as f32 / (1u32 << 23) as f32 - 1.0
    }
}

fn header(fw: &Firmware, name: &str, what: &str, columns: &[&str]) -> String {
    let t = fw.tree();
    format!(
        "# nanompc golden trace {name}: {what}\n\
         # crazyflie-firmware {} ({})\n\
         # regenerate: {REGENERATE}\n{}\n",
        t.commit_label(),
        t.commit.as_deref().unwrap_or("not a git checkout"),
        columns.join(",")
    )
}

/// A chirp from `f0` to `f1` Hz over `span` s, at time `t`.
fn chirp(t: f32, f0: f32, f1: f32, span: f32) -> f32 {
    let k = (f1 - f0) / span;
    (2.0 * core::f32::consts::PI * (f0 * t + 0.5 * k * t * t)).sin()
}

/// The gyro filter's trace.
pub fn gyro_lpf(fw: &Firmware) -> Trace {
    let mut f = fw.lpf2p(1000.0, 80.0);
    let mut noise = Lcg::new(7);
    let mut s = header(
        fw,
        "gyro_lpf",
        "lpf2pApply after lpf2pInit(1000 Hz, 80 Hz) on a step, a chirp and noise",
        &["tick", "x", "y"],
    );
    for k in 0..2000u32 {
        let t = k as f32 / 1000.0;
        let step = if k >= 100 { 100.0 } else { 0.0 };
        let x = step + 50.0 * chirp(t, 1.0, 200.0, 2.0) + 5.0 * noise.next_f32();
        let y = f.apply(x);
        let _ = writeln!(s, "{k},{x:?},{y:?}");
    }
    Trace {
        name: "gyro_lpf.csv",
        text: s,
    }
}

/// The rate setpoints of the rate-loop trace at tick `k` (deg/s, the firmware's frames:
/// pitch rate in the legacy frame), and the thrust on the legacy scale.
fn rate_inputs(k: u32) -> ([f32; 3], f32) {
    let t = k as f32 / 1000.0;
    let roll = if (k / 250).is_multiple_of(2) {
        60.0
    } else {
        -60.0
    };
    let pitch = 40.0 * chirp(t, 0.5, 20.0, 3.0);
    let yaw = match (k / 400) % 3 {
        0 => 90.0,
        1 => -90.0,
        _ => 0.0,
    };
    // Hover-like thrust, a spell near full scale (the cap), then zero (the reset).
    let thrust = match k {
        0..1500 => 30000.0,
        1500..2000 => 62000.0,
        2000..2500 => 30000.0,
        _ => 0.0,
    };
    ([roll, pitch, yaw], thrust)
}

/// The rate loop's trace (module docs). The gyro follows the setpoint through a 20 ms lag, plus
/// noise, and the attitude integrates the gyro.
pub fn rate_loop(fw: &mut Firmware) -> Trace {
    fw.controller_init(ControllerKind::Pid);
    let mut s = header(
        fw,
        "rate_loop",
        "controllerPid in rate mode (mode.roll = mode.pitch = mode.yaw = modeVelocity, mode.z = \
         modeDisable), powerDistribution, powerDistributionCap; one row per 1 kHz tick",
        &[
            "tick",
            "sp_roll_rate_deg_s",
            "sp_pitch_rate_deg_s",
            "sp_yaw_rate_deg_s",
            "sp_thrust",
            "gyro_x_deg_s",
            "gyro_y_deg_s",
            "gyro_z_deg_s",
            "att_roll_deg",
            "att_pitch_deg",
            "att_yaw_deg",
            "out_roll",
            "out_pitch",
            "out_yaw",
            "out_thrust",
            "m1",
            "m2",
            "m3",
            "m4",
            "pwm1",
            "pwm2",
            "pwm3",
            "pwm4",
            "capped",
        ],
    );
    let mut noise = Lcg::new(11);
    let mut rate = [0.0f32; 3]; // body rates in the legacy frame (pitch inverted), deg/s
    let mut att = [0.0f32; 3];
    let mut control = Control::default();
    let alpha = 1.0 - (-1.0f32 / 20.0).exp(); // 20 ms lag at 1 kHz
    for k in 0..3000u32 {
        let (sp, thrust) = rate_inputs(k);
        let cmd = RateCommand {
            thrust_cmd: thrust,
            roll_dps: sp[0],
            pitch_dps: sp[1],
            yaw_dps: sp[2],
        };
        let mut setpoint = rate_setpoint(&Setpoint::default(), &cmd);
        setpoint.timestamp = k;
        for i in 0..3 {
            rate[i] += alpha * (sp[i] - rate[i]);
            att[i] += rate[i] / 1000.0;
        }
        att[2] = (att[2] + 180.0).rem_euclid(360.0) - 180.0;
        // The gyro is in the body frame; the legacy frame's pitch rate is its negative.
        let gyro = [
            rate[0] + 2.0 * noise.next_f32(),
            -rate[1] + 2.0 * noise.next_f32(),
            rate[2] + 2.0 * noise.next_f32(),
        ];
        let mut sensors = SensorData::default();
        sensors.gyro.x = gyro[0];
        sensors.gyro.y = gyro[1];
        sensors.gyro.z = gyro[2];
        sensors.acc.z = 1.0;
        let mut state = State::default();
        state.attitude.roll = att[0];
        state.attitude.pitch = att[1];
        state.attitude.yaw = att[2];
        state.attitude_quaternion.w = 1.0;
        fw.controller(
            ControllerKind::Pid,
            &mut control,
            &setpoint,
            &sensors,
            &state,
            k,
        );
        debug_assert_eq!(control.control_mode, control_mode::LEGACY);
        // SAFETY: controllerPid writes the legacy member (control_mode LEGACY).
        let l = unsafe { control.u.legacy };
        let m = fw.power_distribution(&control);
        let (pwm, capped) = fw.power_cap(&m);
        let _ = writeln!(
            s,
            "{k},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{},{:?},{},{},{},{},{},{},{},{},{}",
            sp[0],
            sp[1],
            sp[2],
            thrust,
            gyro[0],
            gyro[1],
            gyro[2],
            att[0],
            att[1],
            att[2],
            l.roll,
            l.pitch,
            l.yaw,
            l.thrust,
            m[0],
            m[1],
            m[2],
            m[3],
            pwm[0],
            pwm[1],
            pwm[2],
            pwm[3],
            u8::from(capped)
        );
    }
    Trace {
        name: "rate_loop.csv",
        text: s,
    }
}

/// The platform constants' trace.
pub fn constants(fw: &Firmware) -> Trace {
    let c = fw.constants();
    let mut s = header(
        fw,
        "constants",
        "the platform's constants (platform_defaults*.h, stabilizer_types.h)",
        &["name", "value"],
    );
    for (k, v) in [
        ("thrust_min_n", c.thrust_min_n),
        ("thrust_max_n", c.thrust_max_n),
        ("thrust_to_torque_m", c.thrust_to_torque_m),
        ("arm_length_m", c.arm_length_m),
        ("mass_kg", c.mass_kg),
        ("vmotor_to_thrust_0", c.vmotor_to_thrust[0]),
        ("vmotor_to_thrust_1", c.vmotor_to_thrust[1]),
        ("vmotor_to_thrust_2", c.vmotor_to_thrust[2]),
        ("vmotor_to_thrust_3", c.vmotor_to_thrust[3]),
        ("main_loop_hz", c.main_loop_hz),
        ("attitude_hz", c.attitude_hz),
        ("position_hz", c.position_hz),
    ] {
        let _ = writeln!(s, "{k},{v:?}");
    }
    Trace {
        name: "constants.csv",
        text: s,
    }
}

/// Every trace.
pub fn record(fw: &mut Firmware) -> Vec<Trace> {
    vec![gyro_lpf(fw), rate_loop(fw), constants(fw)]
}
