//! Test models shared by the integration tests.

use nanompc_ocp::{Model, Scalar};

/// The double integrator `[p, v]`, `u = [a]`: `p' = v, v' = a`.
pub struct Di;

impl Model<f64, 2, 1> for Di {
    type Param = ();
    fn dynamics<S: Scalar<f64>>(&self, x: &[S; 2], u: &[S; 1], _: &(), dx: &mut [S; 2]) {
        dx[0] = x[1];
        dx[1] = u[0];
    }
    fn safe_input(&self, _: &()) -> [f64; 1] {
        [0.0]
    }
}
