//! The drone's inner body-rate loop as the firmware runs it: `controller_pid.c` in rate mode,
//! computed in `f32` exactly as `pid.c`, `attitude_pid_controller.c` and `filter.c` compute it,
//! and checked against the firmware's own code (the golden traces in crates/sim/tests/golden,
//! recorded with `nanompc firmware traces`; `tests/firmware_traces.rs`).
//!
//! ## One 500 Hz tick ([`FirmwareRateLoop::update`])
//! In: the rate setpoints in deg/s (pitch in the firmware's legacy frame, `-deg(wy)`), the thrust
//! on the legacy 0..65535 scale, the gyro in deg/s (body frame, after the sensor driver's
//! low-pass [`Lpf2p`]), the attitude estimate in deg (legacy frame). Out: the int16 roll, pitch
//! and yaw commands and the thrust that `powerDistribution` mixes ([`crate::power`]).
//! - **Roll and pitch**: a rate PID each (`pidUpdate`): error `e = sp - gyro` (pitch gyro negated
//!   into the legacy frame), `P = kp e`, the derivative **of the measurement**
//!   `D = kd (-(gyro - gyro_prev)) / dt` (since crazyflie-firmware d536c30f), `I = ki int e dt`
//!   clamped to the integral limit, output saturated to +-32767.
//! - **Yaw**: the firmware does not close a yaw-rate loop on the rate setpoint. It integrates the
//!   setpoint into a yaw angle (`yaw_d += sp dt`, wrapped to +-180 deg), closes the yaw attitude
//!   PID on it (kp 6, ki 1, kd 0.35, derivative of the measured yaw, wrapped), and the yaw rate PID
//!   on that output. Its command is negated (`control->yaw = -yaw`).
//! - **Resets** (`controllerPidReinitialize`): on the first tick and whenever the thrust is 0 the
//!   PIDs restart: integrals and derivatives zero, the rate PIDs' previous measurement 0 (so the
//!   first derivative is `-kd gyro / dt`), the yaw attitude PID's the measured yaw; the yaw setpoint
//!   is the measured yaw. Zero thrust gives zero commands.
//!
//! ## Units
//! One legacy motor unit on one motor is `THRUST_MAX / 65535 = 0.12 / 65535 = 1.8311e-6 N` with
//! battery compensation (on by default). A roll command `u` changes M3, M4 by `+u/2` units and
//! M1, M2 by `-u/2` (`powerDistributionLegacy`), so its torque is `2 l (u/2) c = l c u` per
//! motor pair: with `l` = 0.0325 m per axis, `kp` 250 units per deg/s is 1.7e-3 N m s/rad.
//!
//! The firmware's optional derivative filter (`ATTITUDE_RATE_LPF_ENABLE`, off by default) is
//! [`RateLoopConfig::d_filter_hz`]: the same `lpf2p` at the loop's rate on the derivative.

use serde::{Deserialize, Serialize};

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
    /// Rate at which the gyro is sampled into its low-pass, Hz (the firmware: 1000).
    pub gyro_hz: f64,
    /// Cut-off of the sensor driver's 2nd-order low-pass on the gyro, Hz (the firmware's
    /// `GYRO_LPF_CUTOFF_FREQ`: 80; 0: unfiltered).
    pub gyro_lpf_hz: f64,
    /// Roll axis gains.
    pub roll: FirmwarePid,
    /// Pitch axis gains.
    pub pitch: FirmwarePid,
    /// Yaw axis gains.
    pub yaw: FirmwarePid,
    /// The yaw attitude PID that the yaw-rate setpoint's integral is closed with (kp in deg/s
    /// per deg).
    pub yaw_attitude: FirmwarePid,
    /// Cut-off of the firmware's 2nd-order low-pass on the rate PIDs' derivative in Hz (0: none,
    /// as the firmware's default).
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
            gyro_hz: 1000.0,
            gyro_lpf_hz: 80.0,
            roll: rp,
            pitch: rp,
            yaw: FirmwarePid {
                kp: 120.0,
                ki: 16.7,
                kd: 0.0,
                i_limit_deg: 166.7,
            },
            yaw_attitude: FirmwarePid {
                kp: 6.0,
                ki: 1.0,
                kd: 0.35,
                i_limit_deg: 360.0,
            },
            d_filter_hz: 0.0,
        }
    }
}

impl RateLoopConfig {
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
        if !(self.gyro_hz > 0.0 && self.gyro_hz.is_finite()) {
            return Err("rate_loop.gyro_hz must be positive");
        }
        if !(self.gyro_lpf_hz >= 0.0 && self.gyro_lpf_hz < 0.5 * self.gyro_hz) {
            return Err("rate_loop.gyro_lpf_hz must be in [0, gyro_hz / 2)");
        }
        if !(ok(&self.roll) && ok(&self.pitch) && ok(&self.yaw) && ok(&self.yaw_attitude)) {
            return Err("rate_loop gains must be finite and non-negative");
        }
        if !(self.d_filter_hz >= 0.0 && self.d_filter_hz < 0.5 * self.rate_hz) {
            return Err("rate_loop.d_filter_hz must be in [0, rate_hz / 2)");
        }
        Ok(())
    }
}

/// The firmware's 2nd-order low-pass (`lpf2pData`, `filter.c`): a Butterworth biquad in
/// direct form II, coefficients and arithmetic in `f32` as the firmware computes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lpf2p {
    b0: f32,
    b1: f32,
    b2: f32,
    a1: f32,
    a2: f32,
    d1: f32,
    d2: f32,
}

impl Lpf2p {
    /// `lpf2pInit(sample_hz, cutoff_hz)`.
    pub fn new(sample_hz: f32, cutoff_hz: f32) -> Self {
        let fr = sample_hz / cutoff_hz;
        let ohm = (core::f32::consts::PI / fr).tan();
        let k = 2.0 * (core::f32::consts::PI / 4.0).cos();
        let c = 1.0 + k * ohm + ohm * ohm;
        let b0 = ohm * ohm / c;
        Self {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (ohm * ohm - 1.0) / c,
            a2: (1.0 - k * ohm + ohm * ohm) / c,
            d1: 0.0,
            d2: 0.0,
        }
    }

    /// `lpf2pApply`: one sample in, one out (a non-finite state restarts from the sample).
    pub fn apply(&mut self, x: f32) -> f32 {
        let mut d0 = x - self.d1 * self.a1 - self.d2 * self.a2;
        if !d0.is_finite() {
            d0 = x;
        }
        let y = d0 * self.b0 + self.d1 * self.b1 + self.d2 * self.b2;
        self.d2 = self.d1;
        self.d1 = d0;
        y
    }
}

/// One `PidObject` of `pid.c` (no feed-forward, no output limit: as the rate and attitude
/// loops use it), in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FwPid {
    kp: f32,
    ki: f32,
    kd: f32,
    i_limit: f32,
    dt: f32,
    prev_measured: f32,
    integ: f32,
    d_filter: Option<Lpf2p>,
}

/// `a` wrapped into [-180, 180] deg by one turn, as `pidUpdate` wraps yaw errors.
fn wrap_once(a: f32) -> f32 {
    if a > 180.0 {
        a - 360.0
    } else if a < -180.0 {
        a + 360.0
    } else {
        a
    }
}

impl FwPid {
    /// `pidInit` with `p`'s gains at period `dt`, then `pidSetIntegralLimit`.
    pub fn new(p: &FirmwarePid, dt: f32, d_filter: Option<Lpf2p>) -> Self {
        Self {
            kp: p.kp as f32,
            ki: p.ki as f32,
            kd: p.kd as f32,
            i_limit: p.i_limit_deg as f32,
            dt,
            prev_measured: 0.0,
            integ: 0.0,
            d_filter,
        }
    }

    /// `pidReset(actual)`.
    pub fn reset(&mut self, actual: f32) {
        self.prev_measured = actual;
        self.integ = 0.0;
    }

    /// `pidSetDesired(desired)` then `pidUpdate(measured, is_yaw_angle)`.
    pub fn update(&mut self, desired: f32, measured: f32, is_yaw_angle: bool) -> f32 {
        let mut error = desired - measured;
        if is_yaw_angle {
            error = wrap_once(error);
        }
        let mut output = 0.0f32;
        output += self.kp * error;
        let mut delta = -(measured - self.prev_measured);
        if is_yaw_angle {
            delta = wrap_once(delta);
        }
        let mut deriv = match &mut self.d_filter {
            Some(f) => f.apply(delta / self.dt),
            None => delta / self.dt,
        };
        if deriv.is_nan() {
            deriv = 0.0;
        }
        output += self.kd * deriv;
        self.integ += error * self.dt;
        if self.i_limit != 0.0 {
            self.integ = self.integ.clamp(-self.i_limit, self.i_limit);
        }
        output += self.ki * self.integ;
        self.prev_measured = measured;
        output
    }
}

/// `saturateSignedInt16`: +-32767, truncated toward zero.
pub fn saturate_i16(v: f32) -> i16 {
    if v > 32767.0 {
        32767
    } else if v < -32767.0 {
        -32767
    } else {
        v as i16
    }
}

/// What one tick of the firmware's rate loop gives to `powerDistribution`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegacyCommand {
    /// Roll command (motor units).
    pub roll: i16,
    /// Pitch command (motor units, legacy frame).
    pub pitch: i16,
    /// Yaw command (motor units, already negated as `controller_pid.c` does).
    pub yaw: i16,
    /// Thrust on the legacy 0..65535 scale.
    pub thrust: f32,
}

/// The firmware's PID controller in rate mode (module docs).
#[derive(Clone, Debug)]
pub struct FirmwareRateLoop {
    rate: [FwPid; 3],
    yaw_att: FwPid,
    yaw_desired_deg: f32,
    dt: f32,
    started: bool,
}

impl FirmwareRateLoop {
    /// The loop of `cfg` (its rate sets the PIDs' period).
    pub fn new(cfg: &RateLoopConfig) -> Self {
        let dt = 1.0 / cfg.rate_hz as f32;
        let filt =
            (cfg.d_filter_hz > 0.0).then(|| Lpf2p::new(cfg.rate_hz as f32, cfg.d_filter_hz as f32));
        Self {
            rate: [cfg.roll, cfg.pitch, cfg.yaw].map(|p| FwPid::new(&p, dt, filt)),
            yaw_att: FwPid::new(&cfg.yaw_attitude, dt, None),
            yaw_desired_deg: 0.0,
            dt,
            started: false,
        }
    }

    /// `controllerPidReinitialize` for the rate path: the PIDs restart at the measured yaw.
    pub fn reset(&mut self, yaw_deg: f32) {
        for p in &mut self.rate {
            p.reset(0.0);
        }
        self.yaw_att.reset(yaw_deg);
        self.started = false;
    }

    /// One tick (module docs): `sp_deg_s` roll, pitch (legacy), yaw rates; `thrust` on the legacy
    /// scale; `gyro_deg_s` body rates; `att_deg` roll, pitch (legacy), yaw.
    pub fn update(
        &mut self,
        sp_deg_s: [f32; 3],
        thrust: f32,
        gyro_deg_s: [f32; 3],
        att_deg: [f32; 3],
    ) -> LegacyCommand {
        if !self.started {
            // The first tick in rate mode is a setpoint mode change.
            self.reset(att_deg[2]);
            self.started = true;
        }
        let cap = |mut a: f32| {
            while a > 180.0 {
                a -= 360.0;
            }
            while a < -180.0 {
                a += 360.0;
            }
            a
        };
        self.yaw_desired_deg = cap(cap(self.yaw_desired_deg + sp_deg_s[2] * self.dt));
        let yaw_rate_d = self.yaw_att.update(self.yaw_desired_deg, att_deg[2], true);
        let roll = saturate_i16(self.rate[0].update(sp_deg_s[0], gyro_deg_s[0], false));
        let pitch = saturate_i16(self.rate[1].update(sp_deg_s[1], -gyro_deg_s[1], false));
        let yaw = saturate_i16(self.rate[2].update(yaw_rate_d, gyro_deg_s[2], false));
        if thrust == 0.0 {
            // Zero thrust: zero commands, the PIDs restart, the yaw setpoint is the measured yaw.
            for p in &mut self.rate {
                p.reset(0.0);
            }
            self.yaw_att.reset(att_deg[2]);
            self.yaw_desired_deg = att_deg[2];
            return LegacyCommand::default();
        }
        LegacyCommand {
            roll,
            pitch,
            yaw: -yaw,
            thrust,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pid_differentiates_the_measurement_and_clamps_the_integral() {
        let g = FirmwarePid {
            kp: 250.0,
            ki: 500.0,
            kd: 2.5,
            i_limit_deg: 33.3,
        };
        let mut p = FwPid::new(&g, 0.002, None);
        // From a reset to 0: the derivative of a measurement of 10 deg/s is -10 / dt.
        let u = p.update(60.0, 10.0, false);
        let want = 250.0 * 50.0 + 2.5 * (-10.0 / 0.002) + 500.0 * (50.0 * 0.002);
        assert!((u - want).abs() < 1e-2, "{u} vs {want}");
        // A setpoint step with the measurement held: no derivative kick.
        let u2 = p.update(120.0, 10.0, false);
        let want2 = 250.0 * 110.0 + 500.0 * (50.0 * 0.002 + 110.0 * 0.002);
        assert!((u2 - want2).abs() < 1e-2, "{u2} vs {want2}");
        // A huge error: the integral stops at its limit.
        for _ in 0..1000 {
            p.update(1.0e4, 10.0, false);
        }
        let u3 = p.update(1.0e4, 10.0, false);
        assert!((u3 - (250.0 * 9990.0 + 500.0 * 33.3)).abs() < 1.0, "{u3}");
        assert_eq!(saturate_i16(u3), 32767);
        assert_eq!(saturate_i16(-1.0e9), -32767);
        assert_eq!(saturate_i16(-12.9), -12);
    }

    #[test]
    fn yaw_errors_wrap_and_zero_thrust_resets() {
        let mut l = FirmwareRateLoop::new(&RateLoopConfig::default());
        // On the ground (zero thrust) the yaw setpoint follows the measured yaw, 179 deg.
        let c = l.update([0.0; 3], 0.0, [0.0; 3], [0.0, 0.0, 179.0]);
        assert_eq!(c, LegacyCommand::default());
        let c = l.update([0.0; 3], 30000.0, [0.0; 3], [0.0, 0.0, 179.0]);
        assert_eq!((c.roll, c.pitch, c.yaw), (0, 0, 0));
        // Measured -179 deg against the setpoint 179: the error is -2 deg across +-180, not
        // +358, so the yaw rate demanded is negative (-362 deg/s with the kd term) and the
        // negated yaw command saturates positive.
        let c = l.update([0.0; 3], 30000.0, [0.0; 3], [0.0, 0.0, -179.0]);
        assert_eq!(c.yaw, 32767, "{c:?}");
        let z = l.update([50.0, 50.0, 50.0], 0.0, [5.0; 3], [0.0; 3]);
        assert_eq!(z, LegacyCommand::default());
        assert!(RateLoopConfig::default().validate().is_ok());
        let bad = RateLoopConfig {
            d_filter_hz: 300.0,
            ..RateLoopConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_low_pass_passes_dc_and_cuts_above_its_corner() {
        let mut f = Lpf2p::new(1000.0, 80.0);
        let mut y = 0.0;
        for _ in 0..500 {
            y = f.apply(1.0);
        }
        assert!((y - 1.0).abs() < 1e-5, "{y}");
        // 400 Hz, far above the 80 Hz corner: attenuated to under 5 % (2nd order: (80/400)^2).
        let mut f = Lpf2p::new(1000.0, 80.0);
        let mut peak = 0.0f32;
        for k in 0..1000 {
            let x = (2.0 * core::f32::consts::PI * 400.0 * k as f32 / 1000.0).sin();
            let v = f.apply(x);
            if k > 100 {
                peak = peak.max(v.abs());
            }
        }
        assert!(peak < 0.05, "{peak}");
    }
}
