//! Units, signs and frames between the NMPC (SI, z up, `[qw, qx, qy, qz]`) and the firmware.
//!
//! - Thrust: the rate PID takes the legacy 0..65535 scale; with battery compensation on (the
//!   default) per-motor force is `cmd / 65535 * THRUST_MAX`, so `cmd = T * 65535 / (4 * 0.12)`,
//!   clamped to 0..65535 (NaN gives 0).
//! - Body rates: deg/s, and the legacy pitch inversion: `attitudeRate.pitch = -deg(wy)`
//!   (the PID feeds `-gyro.y` to its pitch loop). Roll and yaw keep their signs.
//! - State: `state_t.attitudeQuaternion` is not inverted and its union puts `q0 = x` first and
//!   `q3 = w` last; the NMPC's state is `[p, qw, qx, qy, qz, v]`.

use crate::types::{Setpoint, State, mode};

/// The firmware's per-motor thrust cap, N (`THRUST_MAX`).
pub const THRUST_MAX_PER_MOTOR_N: f32 = 0.12;
/// Legacy thrust units per newton of total thrust.
pub const CMD_PER_NEWTON: f32 = 65535.0 / (4.0 * THRUST_MAX_PER_MOTOR_N);

const DEG_PER_RAD: f32 = 180.0 / core::f32::consts::PI;

/// Total thrust in N to the legacy 0..65535 command.
pub fn thrust_to_cmd(thrust_n: f32) -> f32 {
    let c = thrust_n * CMD_PER_NEWTON;
    if c > 0.0 { c.min(65535.0) } else { 0.0 }
}

/// rad to deg.
pub fn deg(rad: f32) -> f32 {
    rad * DEG_PER_RAD
}

/// deg to rad.
pub fn rad(deg: f32) -> f32 {
    deg / DEG_PER_RAD
}

/// A body-rate command for the firmware's rate PID.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateCommand {
    /// Thrust on the 0..65535 scale.
    pub thrust_cmd: f32,
    /// Roll rate in deg/s.
    pub roll_dps: f32,
    /// Pitch rate in deg/s, legacy sign (`-deg(wy)`).
    pub pitch_dps: f32,
    /// Yaw rate in deg/s.
    pub yaw_dps: f32,
}

impl RateCommand {
    /// From the NMPC's input `[T (N), wx, wy, wz (rad/s)]`.
    pub fn from_input(u: &[f32; 4]) -> Self {
        Self {
            thrust_cmd: thrust_to_cmd(u[0]),
            roll_dps: deg(u[1]),
            pitch_dps: -deg(u[2]),
            yaw_dps: deg(u[3]),
        }
    }
}

/// A setpoint that makes the PID controller a pure rate loop: roll, pitch and yaw in
/// velocity mode with `cmd`'s rates, x, y, z disabled, thrust passed through.
pub fn rate_setpoint(base: &Setpoint, cmd: &RateCommand) -> Setpoint {
    let mut sp = *base;
    sp.mode.x = mode::DISABLE;
    sp.mode.y = mode::DISABLE;
    sp.mode.z = mode::DISABLE;
    sp.mode.roll = mode::VELOCITY;
    sp.mode.pitch = mode::VELOCITY;
    sp.mode.yaw = mode::VELOCITY;
    sp.mode.quat = mode::DISABLE;
    sp.attitude_rate.roll = cmd.roll_dps;
    sp.attitude_rate.pitch = cmd.pitch_dps;
    sp.attitude_rate.yaw = cmd.yaw_dps;
    sp.thrust = cmd.thrust_cmd;
    sp
}

/// One sample of a reference as the high-level commander sends it (`crtp_commander_high_level.c`):
/// position, velocity, acceleration (m, m/s, m/s^2) and jerk, the yaw and yaw rate in deg and
/// deg/s; x, y, z and yaw in absolute mode, roll and pitch disabled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullState {
    /// Position, velocity, acceleration, jerk (world frame).
    pub pva_j: [[f32; 3]; 4],
    /// Yaw in deg.
    pub yaw_deg: f32,
    /// Yaw rate in deg/s.
    pub yaw_rate_deg_s: f32,
}

/// The high-level commander's full-state setpoint of `r`, stamped `timestamp`.
pub fn full_state_setpoint(timestamp: u32, r: &FullState) -> Setpoint {
    let v3 = |a: [f32; 3]| crate::types::Vec3 {
        timestamp,
        x: a[0],
        y: a[1],
        z: a[2],
    };
    let mut sp = Setpoint {
        timestamp,
        position: v3(r.pva_j[0]),
        velocity: v3(r.pva_j[1]),
        acceleration: v3(r.pva_j[2]),
        jerk: v3(r.pva_j[3]),
        ..Setpoint::default()
    };
    sp.attitude.yaw = r.yaw_deg;
    sp.attitude_rate.yaw = r.yaw_rate_deg_s;
    sp.mode.x = mode::ABS;
    sp.mode.y = mode::ABS;
    sp.mode.z = mode::ABS;
    sp.mode.roll = mode::DISABLE;
    sp.mode.pitch = mode::DISABLE;
    sp.mode.yaw = mode::ABS;
    sp.mode.quat = mode::DISABLE;
    sp
}

/// The fallback setpoint: level attitude (roll = pitch = 0 in absolute mode), zero yaw rate, x, y,
/// z disabled and the given thrust (hover, or 0 for motors off). The same shape as the
/// supervisor's level-out setpoint.
pub fn level_setpoint(base: &Setpoint, thrust_cmd: f32) -> Setpoint {
    let mut sp = *base;
    sp.mode.x = mode::DISABLE;
    sp.mode.y = mode::DISABLE;
    sp.mode.z = mode::DISABLE;
    sp.mode.roll = mode::ABS;
    sp.mode.pitch = mode::ABS;
    sp.mode.yaw = mode::VELOCITY;
    sp.mode.quat = mode::DISABLE;
    sp.attitude.roll = 0.0;
    sp.attitude.pitch = 0.0;
    sp.attitude_rate.roll = 0.0;
    sp.attitude_rate.pitch = 0.0;
    sp.attitude_rate.yaw = 0.0;
    sp.thrust = thrust_cmd;
    sp
}

/// The NMPC's state `[px, py, pz, qw, qx, qy, qz, vx, vy, vz]` from the estimator's state
/// (quaternion re-normalised; identity if it is degenerate).
pub fn state_to_x0(s: &State) -> [f32; 10] {
    let q = &s.attitude_quaternion;
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    let n2 = w * w + x * x + y * y + z * z;
    let (w, x, y, z) = if n2 > 1e-12 && n2.is_finite() {
        let inv = 1.0 / nanompc_ocp::Scalar::sqrt(n2);
        (w * inv, x * inv, y * inv, z * inv)
    } else {
        (1.0, 0.0, 0.0, 0.0)
    };
    [
        s.position.x,
        s.position.y,
        s.position.z,
        w,
        x,
        y,
        z,
        s.velocity.x,
        s.velocity.y,
        s.velocity.z,
    ]
}

/// Whether a setpoint asks for position control on all three axes (the only setpoints the NMPC
/// flies; everything else, including the supervisor's level-out and null setpoints, goes to the
/// PID controller unchanged).
pub fn is_position_setpoint(sp: &Setpoint) -> bool {
    sp.mode.x == mode::ABS && sp.mode.y == mode::ABS && sp.mode.z == mode::ABS
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::types::Quaternion;

    #[test]
    fn thrust_scale_and_clamp() {
        // 4 x 0.12 N is full scale.
        assert_eq!(thrust_to_cmd(0.48), 65535.0);
        assert!((thrust_to_cmd(0.24) - 32767.5).abs() < 0.01);
        // Hover of the 27 g reference vehicle: 0.26487 N -> 36163.
        assert!((thrust_to_cmd(0.027 * 9.81) - 36_163.0).abs() < 1.0);
        assert_eq!(thrust_to_cmd(0.6), 65535.0);
        assert_eq!(thrust_to_cmd(-0.1), 0.0);
        assert_eq!(thrust_to_cmd(f32::NAN), 0.0);
    }

    #[test]
    fn rates_in_deg_per_s_with_legacy_pitch_inversion() {
        let c = RateCommand::from_input(&[0.3, 1.0, 1.0, -0.5]);
        assert!((c.roll_dps - 57.29578).abs() < 1e-3);
        assert!(
            (c.pitch_dps + 57.29578).abs() < 1e-3,
            "pitch must be inverted"
        );
        assert!((c.yaw_dps + 28.64789).abs() < 1e-3);
        assert!((rad(deg(0.7)) - 0.7).abs() < 1e-6);
    }

    #[test]
    fn rate_setpoint_drives_the_rate_loop_only() {
        let base = Setpoint {
            thrust: 123.0,
            mode: crate::types::SetpointMode {
                x: mode::ABS,
                y: mode::ABS,
                z: mode::ABS,
                roll: mode::DISABLE,
                pitch: mode::DISABLE,
                yaw: mode::ABS,
                quat: mode::ABS,
            },
            ..Setpoint::default()
        };
        let cmd = RateCommand::from_input(&[0.24, 0.1, 0.2, 0.3]);
        let sp = rate_setpoint(&base, &cmd);
        assert_eq!(sp.mode.x, mode::DISABLE);
        assert_eq!(sp.mode.z, mode::DISABLE);
        assert_eq!(sp.mode.roll, mode::VELOCITY);
        assert_eq!(sp.mode.pitch, mode::VELOCITY);
        assert_eq!(sp.mode.yaw, mode::VELOCITY);
        assert_eq!(sp.mode.quat, mode::DISABLE);
        assert_eq!(sp.attitude_rate.pitch, -deg(0.2));
        assert_eq!(sp.thrust, thrust_to_cmd(0.24));
        let lv = level_setpoint(&base, 0.0);
        assert_eq!(
            (lv.mode.roll, lv.mode.pitch, lv.mode.yaw),
            (mode::ABS, mode::ABS, mode::VELOCITY)
        );
        assert_eq!(
            (lv.attitude.roll, lv.attitude.pitch, lv.thrust),
            (0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn quaternion_union_order_and_state_vector() {
        // A 90 deg yaw: w = cos 45, z = sin 45, written in the union's x, y, z, w order.
        let h = core::f32::consts::FRAC_1_SQRT_2;
        let mut s = State::default();
        s.attitude_quaternion = Quaternion {
            x: 0.0,
            y: 0.0,
            z: h,
            w: h,
        };
        s.position.x = 1.0;
        s.position.z = 2.0;
        s.velocity.y = -0.5;
        let x0 = state_to_x0(&s);
        assert_eq!(x0[0], 1.0);
        assert_eq!(x0[2], 2.0);
        assert!(
            (x0[3] - h).abs() < 1e-6,
            "qw comes from the union's last member"
        );
        assert!((x0[6] - h).abs() < 1e-6, "qz from its third");
        assert_eq!(x0[8], -0.5);
        // Degenerate quaternion: identity.
        let x0 = state_to_x0(&State::default());
        assert_eq!(&x0[3..7], &[1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn position_setpoints_only() {
        let mut sp = Setpoint::default();
        assert!(!is_position_setpoint(&sp));
        sp.mode.x = mode::ABS;
        sp.mode.y = mode::ABS;
        sp.mode.z = mode::ABS;
        assert!(is_position_setpoint(&sp));
        sp.mode.x = mode::DISABLE; // the supervisor's level-out
        assert!(!is_position_setpoint(&sp));
    }
}
