//! From the rate loop's commands to four motor thrusts, as the firmware's stabilizer does it:
//! `powerDistributionLegacy` (power_distribution_quadrotor.c), the battery compensation with its
//! cut-off below `THRUST_MIN` (motors.c), and `powerDistributionCap`.
//!
//! - **Mixing** (legacy frame, int16 halves truncated as the firmware truncates them):
//!   `r = roll / 2`, `p = pitch / 2`; `m1 = T - r + p + yaw`, `m2 = T - r - p - yaw`,
//!   `m3 = T + r - p + yaw`, `m4 = T + r + p - yaw` (int32, may leave 0..65535).
//! - **Battery compensation**: a command is a force, `f = m / 65535 THRUST_MAX` per motor
//!   (`THRUST_MAX` = 0.12 N), which the firmware turns into the motor voltage that gives it; a
//!   force below `THRUST_MIN` (0.0128 N, a command below 7000) is **cut to zero**, so a motor is
//!   never driven below the range of its measured curve.
//! - **Cap**: when the highest motor asks for more than the motor can give, the excess is taken
//!   from all four (the differences, i.e. the torques, are kept; the collective thrust gives).
//!   The firmware caps its PWM ratio at 100 %; here the limit is the vehicle's thrust per motor
//!   (`thrust_max_n / 4`), the force a full PWM ratio gives.

use serde::{Deserialize, Serialize};

/// `THRUST_MAX` of the Crazyflie 2.1 platform defaults: the force of one motor command unit at
/// full scale (65535), N per motor.
pub const FW_THRUST_MAX_PER_MOTOR_N: f64 = 0.12;
/// `THRUST_MIN` of the Crazyflie 2.1 platform defaults: below it a motor is cut off, N.
pub const FW_THRUST_MIN_PER_MOTOR_N: f64 = 0.012_817_578_393_224_994;
/// Full scale of the legacy motor command.
pub const FW_COMMAND_FULL_SCALE: f64 = 65535.0;

/// The power stage's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PowerConfig {
    /// Force of the full-scale command per motor, N (the firmware's `THRUST_MAX`).
    pub thrust_max_per_motor_n: f64,
    /// Cut-off force per motor, N (the firmware's `THRUST_MIN`; 0: no cut-off).
    pub thrust_min_per_motor_n: f64,
}

impl Default for PowerConfig {
    /// The Crazyflie 2.1 platform defaults.
    fn default() -> Self {
        Self {
            thrust_max_per_motor_n: FW_THRUST_MAX_PER_MOTOR_N,
            thrust_min_per_motor_n: FW_THRUST_MIN_PER_MOTOR_N,
        }
    }
}

impl PowerConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), &'static str> {
        if !(self.thrust_max_per_motor_n > 0.0 && self.thrust_max_per_motor_n.is_finite()) {
            return Err("power.thrust_max_per_motor_n must be positive");
        }
        if !(self.thrust_min_per_motor_n >= 0.0
            && self.thrust_min_per_motor_n < self.thrust_max_per_motor_n)
        {
            return Err("power.thrust_min_per_motor_n must be in [0, thrust_max_per_motor_n)");
        }
        Ok(())
    }

    /// The legacy thrust command of a collective thrust in N (four motors).
    pub fn thrust_command(&self, thrust_n: f64) -> f32 {
        (thrust_n / (4.0 * self.thrust_max_per_motor_n) * FW_COMMAND_FULL_SCALE) as f32
    }

    /// The four motor forces in N for the rate loop's `cmd`, each motor able to give at most
    /// `motor_max_n` (mixing, cut-off and cap: module docs).
    pub fn motor_forces(
        &self,
        cmd: &crate::rate_loop::LegacyCommand,
        motor_max_n: f64,
    ) -> [f64; 4] {
        self.forces_of_commands(&legacy_mix(cmd), motor_max_n)
    }

    /// The four motor forces in N for the power distribution's uncapped commands `m` (0..65535
    /// scale): battery compensation with the cut-off, then the cap.
    pub fn forces_of_commands(&self, m: &[i32; 4], motor_max_n: f64) -> [f64; 4] {
        let unit = self.thrust_max_per_motor_n / FW_COMMAND_FULL_SCALE;
        let mut f = m.map(|mi| {
            let fi = mi as f64 * unit;
            if fi < self.thrust_min_per_motor_n {
                0.0
            } else {
                fi
            }
        });
        cap(&mut f, motor_max_n);
        f
    }
}

/// `powerDistributionLegacy`.
pub fn legacy_mix(c: &crate::rate_loop::LegacyCommand) -> [i32; 4] {
    // `int16_t r = control->roll / 2.0f`: the half is truncated toward zero.
    let r = (c.roll as f32 / 2.0) as i16 as f32;
    let p = (c.pitch as f32 / 2.0) as i16 as f32;
    let y = c.yaw as f32;
    let t = c.thrust;
    // The sums are float, stored into int32 (truncated toward zero, as C's conversion).
    [t - r + p + y, t - r - p - y, t + r - p + y, t + r + p - y].map(|v| v as i32)
}

/// `powerDistributionCap` in force: if the highest of `f` exceeds `max`, the excess is taken
/// from all four, then each is at least 0 (the idle thrust without arming). Returns whether it
/// capped.
pub fn cap(f: &mut [f64; 4], max: f64) -> bool {
    let highest = f.iter().fold(0.0f64, |a, &b| a.max(b));
    let reduction = if highest > max { highest - max } else { 0.0 };
    for v in f.iter_mut() {
        *v = (*v - reduction).max(0.0);
    }
    reduction > 0.0
}

/// `powerDistributionCap` on the firmware's integer commands (`cap` at 65535, floor `idle`),
/// for the checks against the firmware's code.
pub fn cap_units(m: &[i32; 4], idle: i32) -> ([u16; 4], bool) {
    let highest = m.iter().fold(0i32, |a, &b| a.max(b));
    let reduction = if highest > 65535 { highest - 65535 } else { 0 };
    let out = m.map(|v| (v - reduction).max(idle).min(65535) as u16);
    (out, reduction > 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rate_loop::LegacyCommand;

    #[test]
    fn commands_below_thrust_min_are_cut_and_the_excess_is_shared() {
        let p = PowerConfig::default();
        let hover = LegacyCommand {
            roll: 0,
            pitch: 0,
            yaw: 0,
            thrust: 30000.0,
        };
        let f = p.motor_forces(&hover, 0.15);
        assert!(
            f.iter()
                .all(|&v| (v - 30000.0 * 0.12 / 65535.0).abs() < 1e-12)
        );
        // 6999 units is 0.012816 N < THRUST_MIN: off. 7001 is above: on.
        for (t, on) in [(6999.0, false), (7001.0, true)] {
            let c = LegacyCommand { thrust: t, ..hover };
            assert_eq!(p.motor_forces(&c, 0.15)[0] > 0.0, on, "{t}");
        }
        // A roll command that asks 0.13 N of M3 and M4 with a 0.12 N motor: 0.01 N off all four.
        let roll = LegacyCommand {
            roll: 20000,
            thrust: 61000.0,
            ..hover
        };
        let f = p.motor_forces(&roll, 0.12);
        let unit = 0.12 / 65535.0;
        assert!((f[2] - 0.12).abs() < 1e-12 && (f[3] - 0.12).abs() < 1e-12);
        let want12 = (61000.0 - 10000.0) * unit - ((61000.0 + 10000.0) * unit - 0.12);
        assert!((f[0] - want12).abs() < 1e-12, "{f:?}");
        assert_eq!(
            legacy_mix(&LegacyCommand {
                roll: -3,
                pitch: 5,
                yaw: 1,
                thrust: 100.0
            }),
            [
                100 + 1 + 2 + 1,
                100 + 1 - 2 - 1,
                100 - 1 - 2 + 1,
                100 - 1 + 2 - 1
            ]
        );
        assert_eq!(
            cap_units(&[70000, 60000, 10, -5], 0),
            ([65535, 55535, 0, 0], true)
        );
        assert!(p.validate().is_ok());
    }
}
