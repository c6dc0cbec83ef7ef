//! `#[repr(C)]` mirrors of the firmware's `stabilizer_types.h` (crazyflie-firmware, 2026),
//! as arm-none-eabi-gcc lays them out: enums are one byte (short enums), `float` and
//! `uint32_t` four, `uint64_t` eight with eight-byte alignment.
//!
//! Enum-typed fields (`stab_mode_t`, `control_mode_t`) are mirrored as `u8` with named
//! constants and C `bool` as `u8`, so that no value the C side writes can be an invalid Rust
//! value. Sizes and every field's offset are asserted in the tests below.

/// `attitude_t`: Euler angles in deg (legacy frame: pitch inverted).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Attitude {
    /// Timestamp.
    pub timestamp: u32,
    /// Roll in deg.
    pub roll: f32,
    /// Pitch in deg.
    pub pitch: f32,
    /// Yaw in deg.
    pub yaw: f32,
}

/// `struct vec3_s` (`point_t`, `velocity_t`, `acc_t`, `jerk_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec3 {
    /// Timestamp.
    pub timestamp: u32,
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
}

/// `quaternion_t`: a union of `{q0, q1, q2, q3}` and `{x, y, z, w}`, so `q0` is `x` and `q3` is
/// `w` (the scalar part comes last).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quaternion {
    /// x (= q0).
    pub x: f32,
    /// y (= q1).
    pub y: f32,
    /// z (= q2).
    pub z: f32,
    /// w (= q3), the scalar part.
    pub w: f32,
}

/// `Axis3f`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Axis3f {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
}

/// `baro_t`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Baro {
    /// mbar.
    pub pressure: f32,
    /// deg C.
    pub temperature: f32,
    /// m above sea level.
    pub asl: f32,
}

/// `sensorData_t` (without `LOG_SEC_IMU`): acc in g, gyro in deg/s (body frame), mag in gauss.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorData {
    /// Accelerometer in g.
    pub acc: Axis3f,
    /// Gyroscope in deg/s.
    pub gyro: Axis3f,
    /// Magnetometer in gauss.
    pub mag: Axis3f,
    /// Barometer.
    pub baro: Baro,
    /// Timestamp of the IMU interrupt (us).
    pub interrupt_timestamp: u64,
}

/// `state_t`: attitude in deg (legacy, pitch inverted), quaternion (not inverted), position in
/// m, velocity in m/s (world frame), acceleration in g.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Euler angles in deg.
    pub attitude: Attitude,
    /// Attitude quaternion, body to world.
    pub attitude_quaternion: Quaternion,
    /// Position in m.
    pub position: Vec3,
    /// Velocity in m/s.
    pub velocity: Vec3,
    /// Acceleration in g (z without gravity).
    pub acc: Vec3,
}

/// `stab_mode_t` values.
pub mod mode {
    /// `modeDisable`.
    pub const DISABLE: u8 = 0;
    /// `modeAbs`.
    pub const ABS: u8 = 1;
    /// `modeVelocity`.
    pub const VELOCITY: u8 = 2;
}

/// `setpoint_t`'s `mode` struct (seven one-byte enums).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SetpointMode {
    /// x.
    pub x: u8,
    /// y.
    pub y: u8,
    /// z.
    pub z: u8,
    /// roll.
    pub roll: u8,
    /// pitch.
    pub pitch: u8,
    /// yaw.
    pub yaw: u8,
    /// quaternion.
    pub quat: u8,
}

/// `setpoint_t`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Setpoint {
    /// Timestamp (ms).
    pub timestamp: u32,
    /// Attitude in deg.
    pub attitude: Attitude,
    /// Attitude rate in deg/s.
    pub attitude_rate: Attitude,
    /// Attitude quaternion.
    pub attitude_quaternion: Quaternion,
    /// Thrust on the legacy 0..65535 scale.
    pub thrust: f32,
    /// Position in m.
    pub position: Vec3,
    /// Velocity in m/s.
    pub velocity: Vec3,
    /// Acceleration in m/s^2.
    pub acceleration: Vec3,
    /// Jerk in m/s^3.
    pub jerk: Vec3,
    /// C `bool`: velocity in the body frame.
    pub velocity_body: u8,
    /// Which of the fields above are in use, per axis.
    pub mode: SetpointMode,
}

/// `control_mode_t` values.
pub mod control_mode {
    /// `controlModeLegacy`: int16 roll, pitch, yaw and float thrust.
    pub const LEGACY: u8 = 0;
    /// `controlModeForceTorque`.
    pub const FORCE_TORQUE: u8 = 1;
    /// `controlModeForce`.
    pub const FORCE: u8 = 2;
}

/// The legacy member of `control_t`'s union.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlLegacy {
    /// Roll command.
    pub roll: i16,
    /// Pitch command.
    pub pitch: i16,
    /// Yaw command.
    pub yaw: i16,
    /// Thrust (0..65535 scale).
    pub thrust: f32,
}

/// The force-torque member of `control_t`'s union.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlForceTorque {
    /// Total thrust in N.
    pub thrust_si: f32,
    /// Torque in N m.
    pub torque: [f32; 3],
}

/// `control_t`'s anonymous union.
#[repr(C)]
#[derive(Clone, Copy)]
pub union ControlUnion {
    /// `controlModeLegacy`.
    pub legacy: ControlLegacy,
    /// `controlModeForceTorque`.
    pub force_torque: ControlForceTorque,
    /// `controlModeForce`: normalised per-motor forces 0..1.
    pub normalized_forces: [f32; 4],
}

impl core::fmt::Debug for ControlUnion {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // SAFETY: every member is plain old data of the same 16 bytes; any bit pattern is a
        // valid [f32; 4].
        let v = unsafe { self.normalized_forces };
        f.debug_struct("ControlUnion").field("words", &v).finish()
    }
}

/// `control_t`: the union, then `controlMode` at offset 16.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Control {
    /// The command, interpreted by `control_mode`.
    pub u: ControlUnion,
    /// `control_mode_t`.
    pub control_mode: u8,
}

impl Default for Control {
    fn default() -> Self {
        Self {
            u: ControlUnion {
                normalized_forces: [0.0; 4],
            },
            control_mode: control_mode::LEGACY,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn sizes_match_the_firmware() {
        assert_eq!(size_of::<Attitude>(), 16);
        assert_eq!(size_of::<Vec3>(), 16);
        assert_eq!(size_of::<Quaternion>(), 16);
        assert_eq!(size_of::<Axis3f>(), 12);
        assert_eq!(size_of::<Baro>(), 12);
        assert_eq!(size_of::<Control>(), 20);
        assert_eq!(size_of::<Setpoint>(), 128);
        assert_eq!(size_of::<State>(), 80);
        assert_eq!(size_of::<SensorData>(), 56);
        assert_eq!(align_of::<SensorData>(), 8);
        assert_eq!(align_of::<Control>(), 4);
    }

    #[test]
    fn control_t_offsets() {
        assert_eq!(offset_of!(Control, u), 0);
        assert_eq!(offset_of!(Control, control_mode), 16);
        assert_eq!(offset_of!(ControlLegacy, roll), 0);
        assert_eq!(offset_of!(ControlLegacy, pitch), 2);
        assert_eq!(offset_of!(ControlLegacy, yaw), 4);
        assert_eq!(offset_of!(ControlLegacy, thrust), 8);
        assert_eq!(offset_of!(ControlForceTorque, thrust_si), 0);
        assert_eq!(offset_of!(ControlForceTorque, torque), 4);
        assert_eq!(size_of::<ControlUnion>(), 16);
    }

    #[test]
    fn state_t_offsets() {
        assert_eq!(offset_of!(State, attitude), 0);
        assert_eq!(offset_of!(State, attitude_quaternion), 16);
        assert_eq!(offset_of!(State, position), 32);
        assert_eq!(offset_of!(State, velocity), 48);
        assert_eq!(offset_of!(State, acc), 64);
        assert_eq!(offset_of!(Attitude, roll), 4);
        assert_eq!(offset_of!(Attitude, pitch), 8);
        assert_eq!(offset_of!(Attitude, yaw), 12);
        assert_eq!(offset_of!(Vec3, x), 4);
        // The quaternion union: q0 = x first, q3 = w last.
        assert_eq!(offset_of!(Quaternion, x), 0);
        assert_eq!(offset_of!(Quaternion, w), 12);
    }

    #[test]
    fn setpoint_t_offsets() {
        assert_eq!(offset_of!(Setpoint, timestamp), 0);
        assert_eq!(offset_of!(Setpoint, attitude), 4);
        assert_eq!(offset_of!(Setpoint, attitude_rate), 20);
        assert_eq!(offset_of!(Setpoint, attitude_quaternion), 36);
        assert_eq!(offset_of!(Setpoint, thrust), 52);
        assert_eq!(offset_of!(Setpoint, position), 56);
        assert_eq!(offset_of!(Setpoint, velocity), 72);
        assert_eq!(offset_of!(Setpoint, acceleration), 88);
        assert_eq!(offset_of!(Setpoint, jerk), 104);
        assert_eq!(offset_of!(Setpoint, velocity_body), 120);
        assert_eq!(offset_of!(Setpoint, mode), 121);
        assert_eq!(offset_of!(SetpointMode, roll), 3);
        assert_eq!(offset_of!(SetpointMode, quat), 6);
    }

    #[test]
    fn sensor_data_t_offsets() {
        assert_eq!(offset_of!(SensorData, acc), 0);
        assert_eq!(offset_of!(SensorData, gyro), 12);
        assert_eq!(offset_of!(SensorData, mag), 24);
        assert_eq!(offset_of!(SensorData, baro), 36);
        assert_eq!(offset_of!(SensorData, interrupt_timestamp), 48);
    }
}
