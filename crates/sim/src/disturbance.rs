//! Disturbances of the realistic plant: a seeded random-number generator, wind (constant plus
//! gusts), battery sag and the parameter mismatch between the controller's model and the plant.
//!
//! ## Random numbers
//! [`Rng`] is xoshiro256++ seeded through SplitMix64, written out here rather than taken from a
//! crate so that a seed gives the same draws on every machine and with every dependency version
//! (a sweep's rows must be reproducible from `(seed, index)` alone). [`Rng::stream`] derives an
//! independent generator for `(seed, index, stream)`: draw `i` of a sweep depends only on the
//! seed and `i`, never on which shard or thread ran it.
//!
//! ## Gusts
//! Each world axis carries a first-order Gauss-Markov process (the Dryden model's along-wind
//! component is exactly such a filter, `H(s) = sigma sqrt(2 L / (pi V)) / (1 + L s / V)`):
//! `g' = -g / tau + sigma sqrt(2 / tau) eta`, with `eta` white noise, stationary standard deviation
//! `sigma` and correlation time `tau = L / V`. It is discretised exactly,
//! `g_{k+1} = a g_k + sigma sqrt(1 - a^2) n_k`, `a = exp(-dt / tau)`, `n_k ~ N(0, 1)`, and starts
//! from its stationary distribution. The wind the drag sees is `mean + g`.

use serde::{Deserialize, Serialize};

/// SplitMix64 step (Steele, Lea, Flood 2014), used to expand seeds.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Named streams of [`Rng::stream`], so that each consumer of randomness has its own sequence.
pub mod streams {
    /// The randomised parameters of a sweep draw.
    pub const DRAW: u64 = 1;
    /// Wind gusts.
    pub const WIND: u64 = 2;
    /// Estimate noise (position, velocity, attitude).
    pub const ESTIMATE: u64 = 3;
    /// Gyro noise of the rate loop.
    pub const GYRO: u64 = 4;
    /// The firmware-in-the-loop plant's own sensors (accelerometer, motion capture).
    pub const FIRMWARE_SENSORS: u64 = 5;
}

/// xoshiro256++ (Blackman and Vigna 2019).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator seeded from `seed` through SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut st = seed;
        let s = [
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
        ];
        Self { s }
    }

    /// The generator of `(seed, index, stream)`: the three are mixed through SplitMix64 so that
    /// neighbouring indices and streams give unrelated sequences.
    pub fn stream(seed: u64, index: u64, stream: u64) -> Self {
        let mut st = seed;
        let a = splitmix64(&mut st);
        let mut st = a ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let b = splitmix64(&mut st);
        let mut st = b ^ stream.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7);
        Self::new(splitmix64(&mut st))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Standard normal (Box-Muller; one value per call, the partner is discarded so that the
    /// sequence does not depend on how many values a consumer took before).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit(); // (0, 1]: ln is finite
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
    }

    /// A point uniformly distributed on the unit sphere.
    pub fn unit_vector(&mut self) -> [f64; 3] {
        let z = self.uniform(-1.0, 1.0);
        let phi = self.uniform(0.0, 2.0 * core::f64::consts::PI);
        let r = (1.0 - z * z).max(0.0).sqrt();
        [r * phi.cos(), r * phi.sin(), z]
    }
}

/// Constant wind plus gusts (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    /// Whether wind acts (it needs drag to have an effect: the air-relative velocity enters the
    /// rotor drag only).
    pub enabled: bool,
    /// Mean wind in the world frame in m/s.
    pub mean_m_s: [f64; 3],
    /// Stationary standard deviation of the gusts per world axis in m/s.
    pub gust_std_m_s: [f64; 3],
    /// Correlation time of the gusts in s (the Dryden `L / V`).
    pub gust_time_constant_s: f64,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            mean_m_s: [0.0; 3],
            gust_std_m_s: [0.0; 3],
            gust_time_constant_s: 1.0,
        }
    }
}

/// The wind process of one run.
#[derive(Clone, Debug)]
pub struct Wind {
    cfg: WindConfig,
    gust: [f64; 3],
    rng: Rng,
}

impl Wind {
    /// The wind of `cfg` with gusts drawn from `rng`, started in its stationary distribution.
    pub fn new(cfg: &WindConfig, mut rng: Rng) -> Self {
        let gust = if cfg.enabled {
            core::array::from_fn(|i| cfg.gust_std_m_s[i] * rng.normal())
        } else {
            [0.0; 3]
        };
        Self {
            cfg: cfg.clone(),
            gust,
            rng,
        }
    }

    /// The wind velocity now (world frame, m/s).
    pub fn velocity_m_s(&self) -> [f64; 3] {
        if !self.cfg.enabled {
            return [0.0; 3];
        }
        core::array::from_fn(|i| self.cfg.mean_m_s[i] + self.gust[i])
    }

    /// Advances the gusts by `dt` seconds.
    pub fn advance(&mut self, dt: f64) {
        if !self.cfg.enabled {
            return;
        }
        let tau = self.cfg.gust_time_constant_s.max(1e-6);
        let a = (-dt / tau).exp();
        let b = (1.0 - a * a).max(0.0).sqrt();
        for i in 0..3 {
            let n = self.rng.normal();
            self.gust[i] = a * self.gust[i] + self.cfg.gust_std_m_s[i] * b * n;
        }
    }
}

/// Battery sag: the thrust the motors give for the same command falls linearly over the flight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatteryConfig {
    /// Whether the thrust sags.
    pub enabled: bool,
    /// Thrust lost per minute of flight in percent of the initial thrust.
    pub sag_pct_per_min: f64,
    /// Lowest remaining fraction of the thrust (the sag stops there).
    pub floor: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            sag_pct_per_min: 3.0,
            floor: 0.5,
        }
    }
}

impl BatteryConfig {
    /// The fraction of the initial thrust left at `t_s`.
    pub fn factor(&self, t_s: f64) -> f64 {
        if !self.enabled {
            return 1.0;
        }
        (1.0 - self.sag_pct_per_min / 100.0 * t_s.max(0.0) / 60.0).max(self.floor)
    }
}

/// How the plant differs from the model the controllers are given (the nominal vehicle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mismatch {
    /// Plant mass over nominal mass.
    pub mass_scale: f64,
    /// Plant inertia over nominal inertia, per axis.
    pub inertia_scale: [f64; 3],
    /// Actual motor thrust over the thrust the controller commands (thrust-coefficient error).
    pub thrust_scale: f64,
}

impl Default for Mismatch {
    fn default() -> Self {
        Self {
            mass_scale: 1.0,
            inertia_scale: [1.0; 3],
            thrust_scale: 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Rng::stream(7, 3, 1).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut x = Rng::stream(7, 3, 1);
        let mut y = Rng::stream(7, 4, 1);
        let mut z = Rng::stream(7, 3, 2);
        let (vx, vy, vz) = (x.next_u64(), y.next_u64(), z.next_u64());
        assert!(vx != vy && vx != vz && vy != vz);
    }

    #[test]
    fn normal_moments() {
        // 20,000 draws: the standard error of the mean is 0.007, of the variance 0.01; 5 sigma.
        let mut r = Rng::new(42);
        let n = 20_000;
        let v: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.035, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
        let u: Vec<f64> = (0..n).map(|_| r.unit()).collect();
        assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
    }

    #[test]
    fn gusts_have_the_configured_spread() {
        let cfg = WindConfig {
            enabled: true,
            mean_m_s: [1.0, 0.0, 0.0],
            gust_std_m_s: [0.5, 0.5, 0.0],
            gust_time_constant_s: 0.2,
        };
        let mut w = Wind::new(&cfg, Rng::new(1));
        let (mut s, mut s2, mut n) = (0.0, 0.0, 0.0);
        // 400 s at 100 Hz: 2000 correlation times, so the sample std is within ~3 % (5 sigma
        // of sqrt(1 / 2000) relative, with the correlation's factor of about 2).
        for _ in 0..40_000 {
            w.advance(0.01);
            let v = w.velocity_m_s()[0];
            s += v;
            s2 += v * v;
            n += 1.0;
        }
        let mean = s / n;
        let std = (s2 / n - mean * mean).sqrt();
        assert!((mean - 1.0).abs() < 0.08, "{mean}");
        assert!((std - 0.5).abs() < 0.05, "{std}");
        assert_eq!(w.velocity_m_s()[2], 0.0);
        let b = BatteryConfig {
            enabled: true,
            ..BatteryConfig::default()
        };
        assert!((b.factor(60.0) - 0.97).abs() < 1e-12);
    }
}
