//! The controller's configuration in `f32`, built in `const` context so every number is folded at
//! compile time (no `f64` conversion runs on the target).

use nanompc_ocp::QpMethod;
use nanompc_quad::Vehicle;

/// The reference problem's stage weight `W` on `[p, q, v, T, w]` (BENCHMARK.md).
pub const W_STAGE: [f32; 14] = [
    100.0, 100.0, 100.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 10.0, 0.1, 0.1, 0.1,
];

/// The reference problem's terminal weight `W_N` (the first ten of `W`).
pub const W_TERMINAL: [f32; 10] = [100.0, 100.0, 100.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 10.0];

/// Everything that defines the onboard controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnboardConfig {
    /// Shooting intervals `N`.
    pub horizon: usize,
    /// Horizon length in s (`dt = tf / N`).
    pub tf_s: f32,
    /// Mass in kg.
    pub mass_kg: f32,
    /// Gravitational acceleration in m/s^2.
    pub gravity_m_s2: f32,
    /// Lower bound of the total thrust in N.
    pub thrust_min_n: f32,
    /// Upper bound of the total thrust in N.
    pub thrust_max_n: f32,
    /// Symmetric bound of each body rate in rad/s.
    pub rate_max_rad_s: f32,
    /// Stage weights (diagonal of `W`) on `[x; u]`.
    pub w_stage: [f32; 14],
    /// Terminal weights (diagonal of `W_N`).
    pub w_terminal: [f32; 10],
    /// RK4 steps per shooting interval.
    pub rk_steps: usize,
    /// RK4 steps of the Jacobians `A`, `B` (1 to `rk_steps`); the gaps always use `rk_steps`
    /// (`RateErk::with_sens_steps`).
    pub rk_sens_steps: usize,
    /// QP tolerance (`f32`: 1e-5, the engine's default for `f32`).
    pub qp_tol: f32,
    /// Interior-point iterations per RTI step (the engine's `IpmSettings::max_iter`, one budget
    /// for the step's QP): 1 on board, which bounds the worst step (the hover start's QP with
    /// the thrust bound active took 7) at the price of a QP solved inexactly in that step
    /// (docs/onboard.md).
    pub qp_max_iter: usize,
    /// How the QP is solved (`Auto`: the engine's choice for the horizon, as on the host).
    pub qp_method: QpMethod,
}

impl OnboardConfig {
    /// The reference problem of BENCHMARK.md with `n` intervals over 1 s: 27 g, `0 <= T <= 0.6 N`,
    /// `|w| <= 4 pi rad/s`, RK4 with 3 steps.
    pub const fn reference(n: usize) -> Self {
        Self::of_vehicle(&Vehicle::REFERENCE, n)
    }

    /// The Crazyflie 2.1 as the firmware drives it: 27 g, thrust capped at the firmware's
    /// 4 x 0.12 N, otherwise the reference problem.
    pub const fn crazyflie(n: usize) -> Self {
        Self::of_vehicle(&Vehicle::CF21_BARE, n)
    }

    /// The reference problem's weights and integrator for a vehicle.
    pub const fn of_vehicle(v: &Vehicle, n: usize) -> Self {
        Self {
            horizon: n,
            tf_s: 1.0,
            mass_kg: v.mass_kg as f32,
            gravity_m_s2: v.gravity_m_s2 as f32,
            thrust_min_n: v.thrust_min_n as f32,
            thrust_max_n: v.thrust_max_n as f32,
            rate_max_rad_s: v.rate_max_rad_s as f32,
            w_stage: W_STAGE,
            w_terminal: W_TERMINAL,
            rk_steps: 3,
            rk_sens_steps: 1,
            qp_tol: 1e-5,
            qp_max_iter: 1,
            qp_method: QpMethod::Auto,
        }
    }

    /// Hover thrust `m g` in N.
    pub fn hover_thrust_n(&self) -> f32 {
        self.mass_kg * self.gravity_m_s2
    }

    /// The shooting interval in s.
    pub fn dt_s(&self) -> f32 {
        self.tf_s / self.horizon as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_constants_match_the_benchmark() {
        let c = OnboardConfig::reference(10);
        assert_eq!(c.mass_kg, 0.027);
        assert_eq!(c.gravity_m_s2, 9.81);
        assert_eq!(c.thrust_max_n, 0.6);
        assert!((c.rate_max_rad_s - 4.0 * core::f32::consts::PI).abs() < 1e-6);
        assert!((c.dt_s() - 0.1).abs() < 1e-7);
        assert_eq!(OnboardConfig::crazyflie(10).thrust_max_n, 0.48);
    }
}
