//! The run-time parameters (the firmware's parameter group `nmpc`, seen by cfclient, cflib and
//! Crazyswarm2): their layout (`nmpc_params_t`), defaults, ranges and checks.
//!
//! Only what can change in flight is a parameter: the weights, the input bounds and the mass
//! (the horizon, the integrator and the QP settings size the controller's static memory or its
//! time budget, and are fixed at build time). A set of values is checked as a whole
//! ([`Params::check`]); a refused set changes nothing.
//!
//! | parameter | field | default | range |
//! |---|---|---|---|
//! | `enable` | `enable` | 1 | 0 (position setpoints go to the PID) or 1 (the NMPC flies them) |
//! | `wPosXY`, `wPosZ` | position weights (stage and terminal) | 100, 100 | [`WEIGHT_MIN`] to [`WEIGHT_MAX`] |
//! | `wAtt` | attitude (quaternion) weight | 1 | same |
//! | `wVelXY`, `wVelZ` | velocity weights | 10, 10 | same |
//! | `wThrust` | thrust weight | 10 | same |
//! | `wRateRP`, `wRateYaw` | body-rate weights | 0.1, 0.1 | same |
//! | `thrustMin` | lower thrust bound, N | 0 | 0 to [`THRUST_MIN_HOVER_FRACTION`] of `m g` |
//! | `thrustMax` | upper thrust bound, N | 0.48 | [`THRUST_MAX_HOVER_RATIO`] `m g` to the firmware's 4 x 0.12 N |
//! | `rateMax` | body-rate bound, deg/s | 720 | [`RATE_MAX_MIN_DPS`] to [`RATE_MAX_MAX_DPS`] |
//! | `mass` | mass, kg (add a deck's mass here) | 0.027 | [`MASS_MIN_KG`] to [`MASS_MAX_KG`] |

use crate::CONFIG;
use crate::convert::{THRUST_MAX_PER_MOTOR_N, rad};
use nanompc_onboard::OnboardConfig;

/// Smallest weight accepted.
pub const WEIGHT_MIN: f32 = 0.01;
/// Largest weight accepted.
pub const WEIGHT_MAX: f32 = 1000.0;
/// The lower thrust bound may be at most this fraction of the hover thrust `m g` (above it the
/// craft could not descend).
pub const THRUST_MIN_HOVER_FRACTION: f32 = 0.8;
/// The upper thrust bound must be at least this multiple of the hover thrust `m g` (a reserve to
/// climb and to reject disturbances).
pub const THRUST_MAX_HOVER_RATIO: f32 = 1.2;
/// The firmware's total thrust cap in N (4 x `THRUST_MAX`): more cannot be commanded.
pub const THRUST_CAP_N: f32 = 4.0 * THRUST_MAX_PER_MOTOR_N;
/// Smallest body-rate bound accepted, deg/s.
pub const RATE_MAX_MIN_DPS: f32 = 90.0;
/// Largest body-rate bound accepted, deg/s (the reference problem's 4 pi rad/s).
pub const RATE_MAX_MAX_DPS: f32 = 720.0;
/// Lightest mass accepted, kg.
pub const MASS_MIN_KG: f32 = 0.020;
/// Heaviest mass accepted, kg (a Crazyflie 2.1 with decks; the thrust check applies too).
pub const MASS_MAX_KG: f32 = 0.045;

/// `nmpc_params_t`: the parameters as the firmware's parameter table stores them.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Position weight of x and y.
    pub w_pos_xy: f32,
    /// Position weight of z.
    pub w_pos_z: f32,
    /// Weight of each quaternion component.
    pub w_att: f32,
    /// Velocity weight of x and y.
    pub w_vel_xy: f32,
    /// Velocity weight of z.
    pub w_vel_z: f32,
    /// Thrust weight.
    pub w_thrust: f32,
    /// Roll and pitch rate weight.
    pub w_rate_rp: f32,
    /// Yaw rate weight.
    pub w_rate_yaw: f32,
    /// Lower thrust bound in N.
    pub thrust_min_n: f32,
    /// Upper thrust bound in N.
    pub thrust_max_n: f32,
    /// Symmetric body-rate bound in deg/s.
    pub rate_max_dps: f32,
    /// Mass in kg.
    pub mass_kg: f32,
    /// 1: the NMPC flies position setpoints; 0: they go to the PID controller.
    pub enable: u8,
}

/// Which parameter a check refused (the first one found).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refused {
    /// `enable` not 0 or 1.
    Enable,
    /// A weight outside [`WEIGHT_MIN`]..[`WEIGHT_MAX`] or not finite.
    Weight(&'static str),
    /// `thrustMin` negative, above its fraction of `m g`, or not finite.
    ThrustMin,
    /// `thrustMax` below its multiple of `m g`, above the firmware's cap, or not finite.
    ThrustMax,
    /// `rateMax` outside its range or not finite.
    RateMax,
    /// `mass` outside its range or not finite.
    Mass,
}

fn within(v: f32, lo: f32, hi: f32) -> bool {
    v >= lo && v <= hi
}

impl Params {
    /// The flashed controller's values ([`CONFIG`]), enabled.
    pub const DEFAULT: Self = Self {
        w_pos_xy: CONFIG.w_stage[0],
        w_pos_z: CONFIG.w_stage[2],
        w_att: CONFIG.w_stage[3],
        w_vel_xy: CONFIG.w_stage[7],
        w_vel_z: CONFIG.w_stage[9],
        w_thrust: CONFIG.w_stage[10],
        w_rate_rp: CONFIG.w_stage[11],
        w_rate_yaw: CONFIG.w_stage[13],
        thrust_min_n: CONFIG.thrust_min_n,
        thrust_max_n: CONFIG.thrust_max_n,
        rate_max_dps: CONFIG.rate_max_rad_s * (180.0 / core::f32::consts::PI),
        mass_kg: CONFIG.mass_kg,
        enable: 1,
    };

    /// The parameter names (as the firmware's table registers them) and values of the weights.
    pub fn weights(&self) -> [(&'static str, f32); 8] {
        [
            ("wPosXY", self.w_pos_xy),
            ("wPosZ", self.w_pos_z),
            ("wAtt", self.w_att),
            ("wVelXY", self.w_vel_xy),
            ("wVelZ", self.w_vel_z),
            ("wThrust", self.w_thrust),
            ("wRateRP", self.w_rate_rp),
            ("wRateYaw", self.w_rate_yaw),
        ]
    }

    /// Checks every value and the thrust bounds against the mass (NaN and infinities fail).
    pub fn check(&self) -> Result<(), Refused> {
        if self.enable > 1 {
            return Err(Refused::Enable);
        }
        for (name, w) in self.weights() {
            if !within(w, WEIGHT_MIN, WEIGHT_MAX) {
                return Err(Refused::Weight(name));
            }
        }
        if !within(self.mass_kg, MASS_MIN_KG, MASS_MAX_KG) {
            return Err(Refused::Mass);
        }
        let hover = self.mass_kg * CONFIG.gravity_m_s2;
        if !within(self.thrust_min_n, 0.0, THRUST_MIN_HOVER_FRACTION * hover) {
            return Err(Refused::ThrustMin);
        }
        if !within(
            self.thrust_max_n,
            THRUST_MAX_HOVER_RATIO * hover,
            THRUST_CAP_N,
        ) {
            return Err(Refused::ThrustMax);
        }
        if !within(self.rate_max_dps, RATE_MAX_MIN_DPS, RATE_MAX_MAX_DPS) {
            return Err(Refused::RateMax);
        }
        Ok(())
    }

    /// The controller configuration these values make of [`CONFIG`] (the terminal weights are
    /// the stage weights of the state, as in the reference problem).
    pub fn config(&self) -> OnboardConfig {
        let (p, v) = (self.w_pos_xy, self.w_vel_xy);
        let (a, r) = (self.w_att, self.w_rate_rp);
        let w_stage = [
            p,
            p,
            self.w_pos_z,
            a,
            a,
            a,
            a,
            v,
            v,
            self.w_vel_z,
            self.w_thrust,
            r,
            r,
            self.w_rate_yaw,
        ];
        let mut w_terminal = [0.0; 10];
        w_terminal.copy_from_slice(&w_stage[..10]);
        OnboardConfig {
            w_stage,
            w_terminal,
            thrust_min_n: self.thrust_min_n,
            thrust_max_n: self.thrust_max_n,
            rate_max_rad_s: rad(self.rate_max_dps),
            mass_kg: self.mass_kg,
            ..CONFIG
        }
    }

    /// Hover thrust `m g` in N.
    pub fn hover_thrust_n(&self) -> f32 {
        self.mass_kg * CONFIG.gravity_m_s2
    }

    /// As 32-bit words (for the exchange between tasks).
    pub fn to_words(&self) -> [u32; PARAM_WORDS] {
        let f = [
            self.w_pos_xy,
            self.w_pos_z,
            self.w_att,
            self.w_vel_xy,
            self.w_vel_z,
            self.w_thrust,
            self.w_rate_rp,
            self.w_rate_yaw,
            self.thrust_min_n,
            self.thrust_max_n,
            self.rate_max_dps,
            self.mass_kg,
        ];
        let mut w = [0u32; PARAM_WORDS];
        for (o, v) in w.iter_mut().zip(f) {
            *o = v.to_bits();
        }
        w[12] = self.enable as u32;
        w
    }

    /// From [`Self::to_words`].
    pub fn from_words(w: &[u32; PARAM_WORDS]) -> Self {
        let f = |i: usize| f32::from_bits(w[i]);
        Self {
            w_pos_xy: f(0),
            w_pos_z: f(1),
            w_att: f(2),
            w_vel_xy: f(3),
            w_vel_z: f(4),
            w_thrust: f(5),
            w_rate_rp: f(6),
            w_rate_yaw: f(7),
            thrust_min_n: f(8),
            thrust_max_n: f(9),
            rate_max_dps: f(10),
            mass_kg: f(11),
            enable: w[12] as u8,
        }
    }
}

/// Words of [`Params::to_words`].
pub const PARAM_WORDS: usize = 13;

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};

    #[test]
    fn defaults_are_the_flashed_controller_and_pass() {
        let d = Params::DEFAULT;
        assert_eq!(d.check(), Ok(()));
        assert_eq!(d.config(), CONFIG);
        assert_eq!(
            (d.w_pos_xy, d.w_att, d.w_vel_z, d.w_thrust, d.w_rate_yaw),
            (100.0, 1.0, 10.0, 10.0, 0.1)
        );
        assert!((d.rate_max_dps - 720.0).abs() < 1e-3, "{}", d.rate_max_dps);
        assert_eq!(
            (d.thrust_min_n, d.thrust_max_n, d.mass_kg),
            (0.0, 0.48, 0.027)
        );
        assert!((d.hover_thrust_n() - 0.027 * 9.81).abs() < 1e-7);
    }

    #[test]
    fn layout_of_nmpc_params_t() {
        assert_eq!(size_of::<Params>(), 52);
        assert_eq!(offset_of!(Params, w_pos_xy), 0);
        assert_eq!(offset_of!(Params, w_rate_yaw), 28);
        assert_eq!(offset_of!(Params, thrust_min_n), 32);
        assert_eq!(offset_of!(Params, mass_kg), 44);
        assert_eq!(offset_of!(Params, enable), 48);
    }

    #[test]
    fn each_range_is_checked_at_its_edges() {
        let ok = |f: fn(&mut Params)| {
            let mut p = Params::DEFAULT;
            f(&mut p);
            p.check()
        };
        assert_eq!(ok(|p| p.enable = 0), Ok(()));
        assert_eq!(ok(|p| p.enable = 2), Err(Refused::Enable));
        assert_eq!(ok(|p| p.w_pos_xy = WEIGHT_MIN), Ok(()));
        assert_eq!(ok(|p| p.w_pos_xy = WEIGHT_MAX), Ok(()));
        assert_eq!(ok(|p| p.w_pos_z = 0.009), Err(Refused::Weight("wPosZ")));
        assert_eq!(
            ok(|p| p.w_rate_yaw = 1000.5),
            Err(Refused::Weight("wRateYaw"))
        );
        assert_eq!(ok(|p| p.w_thrust = 0.0), Err(Refused::Weight("wThrust")));
        assert_eq!(ok(|p| p.w_att = -1.0), Err(Refused::Weight("wAtt")));
        assert_eq!(
            ok(|p| p.w_vel_xy = f32::NAN),
            Err(Refused::Weight("wVelXY"))
        );
        assert_eq!(
            ok(|p| p.w_rate_rp = f32::INFINITY),
            Err(Refused::Weight("wRateRP"))
        );
        assert_eq!(ok(|p| p.mass_kg = MASS_MIN_KG), Ok(()));
        assert_eq!(ok(|p| p.mass_kg = 0.019), Err(Refused::Mass));
        assert_eq!(ok(|p| p.mass_kg = f32::NAN), Err(Refused::Mass));
        assert_eq!(ok(|p| p.rate_max_dps = RATE_MAX_MIN_DPS), Ok(()));
        assert_eq!(ok(|p| p.rate_max_dps = 89.9), Err(Refused::RateMax));
        assert_eq!(ok(|p| p.rate_max_dps = 721.0), Err(Refused::RateMax));
        assert_eq!(ok(|p| p.thrust_min_n = -1e-6), Err(Refused::ThrustMin));
        assert_eq!(ok(|p| p.thrust_max_n = 0.481), Err(Refused::ThrustMax));
        // The thrust bounds against the mass: 0.8 m g and 1.2 m g of 27 g are 0.21190 and 0.31784 N.
        assert_eq!(ok(|p| p.thrust_min_n = 0.21), Ok(()));
        assert_eq!(ok(|p| p.thrust_min_n = 0.213), Err(Refused::ThrustMin));
        assert_eq!(ok(|p| p.thrust_max_n = 0.3179), Ok(()));
        assert_eq!(ok(|p| p.thrust_max_n = 0.3178), Err(Refused::ThrustMax));
        // 45 g with the full 0.48 N is a thrust-to-weight ratio of 1.09: refused.
        assert_eq!(ok(|p| p.mass_kg = MASS_MAX_KG), Err(Refused::ThrustMax));
        assert_eq!(ok(|p| p.mass_kg = 0.040), Ok(()));
    }

    #[test]
    fn config_places_every_weight_and_bound() {
        let p = Params {
            w_pos_xy: 1.0,
            w_pos_z: 2.0,
            w_att: 3.0,
            w_vel_xy: 4.0,
            w_vel_z: 5.0,
            w_thrust: 6.0,
            w_rate_rp: 7.0,
            w_rate_yaw: 8.0,
            thrust_min_n: 0.05,
            thrust_max_n: 0.4,
            rate_max_dps: 180.0,
            mass_kg: 0.03,
            enable: 1,
        };
        let c = p.config();
        assert_eq!(
            c.w_stage,
            [
                1.0, 1.0, 2.0, 3.0, 3.0, 3.0, 3.0, 4.0, 4.0, 5.0, 6.0, 7.0, 7.0, 8.0
            ]
        );
        assert_eq!(
            c.w_terminal,
            [1.0, 1.0, 2.0, 3.0, 3.0, 3.0, 3.0, 4.0, 4.0, 5.0]
        );
        assert_eq!(
            (c.thrust_min_n, c.thrust_max_n, c.mass_kg),
            (0.05, 0.4, 0.03)
        );
        assert!((c.rate_max_rad_s - core::f32::consts::PI).abs() < 1e-6);
        assert_eq!((c.horizon, c.rk_steps, c.tf_s), (CONFIG.horizon, 3, 1.0));
        assert_eq!(Params::from_words(&p.to_words()), p);
    }
}
