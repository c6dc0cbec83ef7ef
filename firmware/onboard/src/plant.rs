//! The reference problem's plant in `f32`: the rate model itself, RK4 with 10 steps per control
//! period, quaternion re-normalised after each period (BENCHMARK.md, "Closed loop").

use nanompc_ocp::{Erk, Integrator};
use nanompc_quad::attitude::normalize;
use nanompc_quad::{NU, NX, RateModel, RateParams};

/// The simulated vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RatePlantF32 {
    x: [f32; NX],
    param: RateParams<f32>,
    rk: Erk<f32, 4>,
}

impl RatePlantF32 {
    /// A plant of mass `mass_kg` under gravity `gravity_m_s2` starting at `x0`, integrated with
    /// `substeps` RK4 steps per period (the reference problem: 10).
    pub fn new(x0: [f32; NX], mass_kg: f32, gravity_m_s2: f32, substeps: usize) -> Self {
        Self {
            x: x0,
            param: RateParams {
                mass_kg,
                gravity_m_s2,
            },
            rk: Erk::rk4(substeps.max(1)),
        }
    }

    /// The state `[p, q, v]`.
    pub fn state(&self) -> [f32; NX] {
        self.x
    }

    /// Applies `u = [T, wx, wy, wz]` for `dt_s`.
    pub fn advance(&mut self, u: &[f32; NU], dt_s: f32) {
        let mut x = self.rk.simulate(&RateModel, &self.param, &self.x, u, dt_s);
        let q = normalize([x[3], x[4], x[5], x[6]]);
        x[3..7].copy_from_slice(&q);
        self.x = x;
    }
}
