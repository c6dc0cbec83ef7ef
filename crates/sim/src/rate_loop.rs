//! The drone's inner body-rate loop: the firmware's rate PID, converted to SI torques.
//!
//! ## The firmware's units
//! On the Crazyflie the rate PIDs take deg/s and return int16 "motor units" that the legacy mixer
//! adds to the per-motor thrust command (0..65535): `m1 = T - r/2 + p/2 + y`,
//! `m2 = T - r/2 - p/2 - y`, `m3 = T + r/2 - p/2 + y`, `m4 = T + r/2 + p/2 - y` (roll `r`, pitch
//! `p` in the legacy frame with inverted pitch, `y = -` the yaw PID's output: `controller_pid.c`
//! negates it). With battery compensation the command is linear in force: one unit is
//! `c = THRUST_MAX / 65535 = 0.12 / 65535 = 1.8311e-6 N` on one motor.
//!
//! ## Conversion to SI
//! Through the mixer of [`nanompc_quad::mixer`] (`tau_x = l (-f1 - f2 + f3 + f4)`, ...), a roll
//! output `u` changes M3, M4 by `+u c / 2` and M1, M2 by `-u c / 2`: `tau_x = 2 l c u`. The
//! pitch output goes the same way with both of the legacy frame's sign inversions (setpoint and
//! gyro in, output into the mixer) cancelling: `tau_y = 2 l c u` for the PID run on the SI pitch
//! rate. A yaw output moves M2, M4 by `+u c` and M1, M3 by `-u c`: `tau_z = 4 k c u`. The error
//! enters in deg/s, `e_deg = (180 / pi) e_rad`. So each SI gain is the firmware gain times
//!
//! ```text
//!   G_xy = 2 l c (180 / pi) = 2 x 0.032527 x 1.8311e-6 x 57.296 = 6.8250e-6 N m per rad/s per unit gain
//!   G_z  = 4 k c (180 / pi) = 4 x 0.006993 x 1.8311e-6 x 57.296 = 2.9347e-6
//! ```
//!
//! giving for the firmware defaults (roll/pitch kp 250, ki 500, kd 2.5; yaw kp 120, ki 16.7):
//!
//! | axis | kp (N m s/rad) | ki (N m/rad) | kd (N m s^2/rad) | integral limit | output limit |
//! |---|---|---|---|---|---|
//! | roll, pitch | 1.7063e-3 | 3.4125e-3 | 1.7063e-5 | 33.3 deg = 0.5812 rad | 32767 u = 3.903e-3 N m |
//! | yaw | 3.5216e-4 | 4.9009e-5 | 0 | 166.7 deg = 2.909 rad | 32767 u = 1.678e-3 N m |
//!
//! On the bare Crazyflie (Jx = 1.66e-5 kg m^2) the roll kp alone gives `kp / Jx = 103 1/s`, and
//! `kd / Jx = 1.03`: the derivative of a step in the rate setpoint, `kd (delta e) / dt` over one
//! 2 ms tick, is almost exactly the torque that reaches the new rate in that tick.
//!
//! The PID is the firmware's `pidUpdate`: error `e = setpoint - gyro`, derivative of the error
//! (not of the measurement) over the loop period, integral of the error clamped to the integral
//! limit, output clamped to the int16 range. The firmware's optional derivative low-pass
//! (`d_filter_hz`, off by default there too) is a first-order filter here.
//!
//! Deviation from the firmware: in rate mode the firmware integrates a yaw-rate setpoint into a
//! yaw-angle setpoint and closes the yaw attitude PID around it; here all three axes are plain
//! rate loops, as the NMPC's model assumes.

use nanompc_quad::Mixer;
use serde::{Deserialize, Serialize};

/// The firmware's force per motor command unit at full scale, N (`THRUST_MAX`, 65535 units).
pub const FW_THRUST_MAX_PER_MOTOR_N: f64 = 0.12;
/// Full scale of the firmware's motor command.
pub const FW_COMMAND_FULL_SCALE: f64 = 65535.0;
/// The rate PIDs' output limit (int16).
pub const FW_OUTPUT_LIMIT: f64 = 32767.0;

/// One PID axis in the firmware's units (deg/s in, motor units out).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FirmwarePid {
    /// Proportional gain (units per deg/s).
    pub kp: f64,
    /// Integral gain (units per deg).
    pub ki: f64,
    /// Derivative gain (units per deg/s^2).
    pub kd: f64,
    /// Limit of the error integral in deg.
    pub i_limit_deg: f64,
}

/// Configuration of the rate loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RateLoopConfig {
    /// Whether the rate loop runs. Off: the body rates follow the command exactly (the NMPC's own
    /// assumption) and the motors only carry the collective thrust.
    pub enabled: bool,
    /// Loop rate in Hz (the firmware: 500).
    pub rate_hz: f64,
    /// Roll axis gains.
    pub roll: FirmwarePid,
    /// Pitch axis gains.
    pub pitch: FirmwarePid,
    /// Yaw axis gains.
    pub yaw: FirmwarePid,
    /// Output limit in motor units (the firmware: int16).
    pub output_limit_units: f64,
    /// Cut-off of a first-order low-pass on the derivative in Hz (0: none, as the firmware's
    /// default).
    pub d_filter_hz: f64,
}

impl Default for RateLoopConfig {
    /// The firmware's defaults.
    fn default() -> Self {
        let rp = FirmwarePid {
            kp: 250.0,
            ki: 500.0,
            kd: 2.5,
            i_limit_deg: 33.3,
        };
        Self {
            enabled: true,
            rate_hz: 500.0,
            roll: rp,
            pitch: rp,
            yaw: FirmwarePid {
                kp: 120.0,
                ki: 16.7,
                kd: 0.0,
                i_limit_deg: 166.7,
            },
            output_limit_units: FW_OUTPUT_LIMIT,
            d_filter_hz: 0.0,
        }
    }
}

/// One PID axis in SI units (rad/s in, N m out).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SiPid {
    /// N m per rad/s.
    pub kp: f64,
    /// N m per rad.
    pub ki: f64,
    /// N m per rad/s^2.
    pub kd: f64,
    /// Limit of the error integral in rad.
    pub i_limit_rad: f64,
    /// Output limit in N m.
    pub output_limit_n_m: f64,
}

/// Torque per motor unit for roll/pitch (`2 l c`) and yaw (`4 k c`), N m (module docs).
pub fn torque_per_unit(mixer: &Mixer) -> [f64; 3] {
    let c = FW_THRUST_MAX_PER_MOTOR_N / FW_COMMAND_FULL_SCALE;
    let xy = 2.0 * mixer.arm_per_axis_m * c;
    [xy, xy, 4.0 * mixer.thrust_to_torque_m * c]
}

impl RateLoopConfig {
    /// The SI gains of the three axes on a vehicle with `mixer`'s geometry (module docs).
    pub fn si_gains(&self, mixer: &Mixer) -> [SiPid; 3] {
        let g = torque_per_unit(mixer);
        let deg = 180.0 / core::f64::consts::PI;
        let axes = [self.roll, self.pitch, self.yaw];
        core::array::from_fn(|i| SiPid {
            kp: g[i] * deg * axes[i].kp,
            ki: g[i] * deg * axes[i].ki,
            kd: g[i] * deg * axes[i].kd,
            i_limit_rad: axes[i].i_limit_deg / deg,
            output_limit_n_m: g[i] * self.output_limit_units,
        })
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), &'static str> {
        let ok = |p: &FirmwarePid| {
            [p.kp, p.ki, p.kd, p.i_limit_deg]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
        };
        if !(self.rate_hz > 0.0 && self.rate_hz.is_finite()) {
            return Err("rate_loop.rate_hz must be positive");
        }
        if !(ok(&self.roll) && ok(&self.pitch) && ok(&self.yaw)) {
            return Err("rate_loop gains must be finite and non-negative");
        }
        if !(self.output_limit_units > 0.0) || !(self.d_filter_hz >= 0.0) {
            return Err("rate_loop.output_limit_units > 0 and d_filter_hz >= 0 required");
        }
        Ok(())
    }
}

/// The rate PID of the three axes.
#[derive(Clone, Debug)]
pub struct RatePid {
    gains: [SiPid; 3],
    dt: f64,
    d_alpha: f64,
    integ: [f64; 3],
    prev_err: [f64; 3],
    deriv: [f64; 3],
    fresh: bool,
}

impl RatePid {
    /// The loop of `cfg` on a vehicle with `mixer`'s geometry.
    pub fn new(cfg: &RateLoopConfig, mixer: &Mixer) -> Self {
        let dt = 1.0 / cfg.rate_hz;
        let d_alpha = if cfg.d_filter_hz > 0.0 {
            let rc = 1.0 / (2.0 * core::f64::consts::PI * cfg.d_filter_hz);
            dt / (rc + dt)
        } else {
            1.0
        };
        Self {
            gains: cfg.si_gains(mixer),
            dt,
            d_alpha,
            integ: [0.0; 3],
            prev_err: [0.0; 3],
            deriv: [0.0; 3],
            fresh: true,
        }
    }

    /// The SI gains in use.
    pub fn gains(&self) -> &[SiPid; 3] {
        &self.gains
    }

    /// The loop period in s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Clears the integrators and the derivative memory (the firmware does so while the thrust
    /// is zero, e.g. on the ground).
    pub fn reset(&mut self) {
        self.integ = [0.0; 3];
        self.prev_err = [0.0; 3];
        self.deriv = [0.0; 3];
        self.fresh = true;
    }

    /// One loop tick: the body torques (N m) for the rate `setpoint` and the `gyro` reading
    /// (rad/s). Non-finite inputs give zero torque and leave the memory unchanged.
    pub fn update(&mut self, setpoint: &[f64; 3], gyro: &[f64; 3]) -> [f64; 3] {
        if !setpoint.iter().chain(gyro).all(|v| v.is_finite()) {
            return [0.0; 3];
        }
        let mut out = [0.0; 3];
        for i in 0..3 {
            let g = &self.gains[i];
            let e = setpoint[i] - gyro[i];
            // The first tick after a reset has no previous error: no derivative kick from zero.
            let raw = if self.fresh {
                0.0
            } else {
                (e - self.prev_err[i]) / self.dt
            };
            self.deriv[i] += self.d_alpha * (raw - self.deriv[i]);
            self.integ[i] = (self.integ[i] + e * self.dt).clamp(-g.i_limit_rad, g.i_limit_rad);
            let u = g.kp * e + g.ki * self.integ[i] + g.kd * self.deriv[i];
            out[i] = u.clamp(-g.output_limit_n_m, g.output_limit_n_m);
            self.prev_err[i] = e;
        }
        self.fresh = false;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanompc_quad::Vehicle;

    #[test]
    fn si_gains_of_the_firmware_defaults() {
        let m = Mixer::of(&Vehicle::CF21_BARE);
        let g = RateLoopConfig::default().si_gains(&m);
        // The table of the module docs, to its 4-5 significant digits.
        let close = |a: f64, b: f64| (a - b).abs() <= 2e-4 * b.abs();
        assert!(close(g[0].kp, 1.7063e-3), "{}", g[0].kp);
        assert!(close(g[0].ki, 3.4125e-3), "{}", g[0].ki);
        assert!(close(g[0].kd, 1.7063e-5), "{}", g[0].kd);
        assert!(close(g[0].i_limit_rad, 0.5812));
        assert!(close(g[0].output_limit_n_m, 3.903e-3));
        assert_eq!(g[0], g[1]);
        assert!(close(g[2].kp, 3.5216e-4), "{}", g[2].kp);
        assert!(close(g[2].ki, 4.9009e-5), "{}", g[2].ki);
        assert!(close(g[2].output_limit_n_m, 1.678e-3));
    }

    #[test]
    fn pid_terms_and_limits() {
        let m = Mixer::of(&Vehicle::CF21_BARE);
        let mut pid = RatePid::new(&RateLoopConfig::default(), &m);
        let g = *pid.gains();
        // First tick: P and I (no derivative kick after a reset).
        let t = pid.update(&[0.5, 0.0, 0.0], &[0.0; 3]);
        let want = g[0].kp * 0.5 + g[0].ki * 0.5 * pid.dt();
        assert!((t[0] - want).abs() < 1e-15);
        // A step of the setpoint: the derivative adds kd * delta / dt.
        let t2 = pid.update(&[1.0, 0.0, 0.0], &[0.0; 3]);
        let want2 = g[0].kp + g[0].ki * 1.5 * pid.dt() + g[0].kd * 0.5 / pid.dt();
        assert!((t2[0] - want2.min(g[0].output_limit_n_m)).abs() < 1e-15);
        // A huge error saturates at the int16 limit.
        let t3 = pid.update(&[100.0, -100.0, 100.0], &[0.0; 3]);
        assert_eq!(t3[0], g[0].output_limit_n_m);
        assert_eq!(t3[1], -g[1].output_limit_n_m);
        assert_eq!(t3[2], g[2].output_limit_n_m);
        // NaN in: zero torque, no panic.
        assert_eq!(pid.update(&[f64::NAN, 0.0, 0.0], &[0.0; 3]), [0.0; 3]);
        assert!(RateLoopConfig::default().validate().is_ok());
    }
}
