//! The 13-state rigid body of a quadrotor: position, attitude quaternion, velocity, body rates.
//!
//! ```text
//!   p' = v
//!   q' = 0.5 q (x) [0, w]
//!   v' = (R(q) ([0, 0, T] + F_b) + F_w) / m - [0, 0, g]
//!   w' = J^-1 (tau - w x J w)
//! ```
//!
//! World frame z up, `q = [qw, qx, qy, qz]` rotating body vectors into the world, `J` diagonal
//! (principal axes = body axes). `T` and `tau` come from the four motor thrusts through the
//! [`Mixer`](crate::mixer::Mixer). `F_b` is the rotor drag, linear in the air-relative velocity in
//! body axes, `F_b = -D R^T (v - v_wind)` with `D = diag(d_x, d_y, d_z)` (N s/m); `F_w` is any
//! other world-frame force (N). Integration: classic RK4 on the 13 states, quaternion
//! re-normalised after each step ([`RigidBody::step_rk4`]).

use crate::Vehicle;
use crate::attitude::normalize;
use crate::mixer::Wrench;

/// Number of states `[p (3), q (4), v (3), w (3)]`.
pub const NX13: usize = 13;

/// Physical parameters of the rigid body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBodyParams {
    /// Mass in kg.
    pub mass_kg: f64,
    /// Principal moments of inertia (x, y, z) in kg m^2.
    pub inertia_kg_m2: [f64; 3],
    /// Gravitational acceleration in m/s^2.
    pub gravity_m_s2: f64,
    /// Linear rotor-drag coefficients along body x, y, z in N s/m (0: no drag).
    pub drag_n_s_m: [f64; 3],
}

impl RigidBodyParams {
    /// The parameters of `v`, without drag.
    pub fn of(v: &Vehicle) -> Self {
        Self {
            mass_kg: v.mass_kg,
            inertia_kg_m2: v.inertia_kg_m2,
            gravity_m_s2: v.gravity_m_s2,
            drag_n_s_m: [0.0; 3],
        }
    }
}

/// What acts on the body besides gravity, constant over one integration step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyInput {
    /// Collective thrust and body torques.
    pub wrench: Wrench,
    /// Wind velocity in the world frame in m/s (enters through the drag).
    pub wind_m_s: [f64; 3],
    /// Additional world-frame force in N.
    pub force_world_n: [f64; 3],
}

/// The rigid-body state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    /// Position in m.
    pub pos: [f64; 3],
    /// Attitude quaternion `[qw, qx, qy, qz]`, body to world.
    pub quat: [f64; 4],
    /// Velocity (world frame) in m/s.
    pub vel: [f64; 3],
    /// Body rates in rad/s.
    pub rates: [f64; 3],
}

impl RigidBody {
    /// At rest, level, at `pos`.
    pub fn at_rest(pos: [f64; 3]) -> Self {
        Self {
            pos,
            quat: [1.0, 0.0, 0.0, 0.0],
            vel: [0.0; 3],
            rates: [0.0; 3],
        }
    }

    /// The state vector `[p, q, v, w]`.
    pub fn to_array(&self) -> [f64; NX13] {
        let mut x = [0.0; NX13];
        x[..3].copy_from_slice(&self.pos);
        x[3..7].copy_from_slice(&self.quat);
        x[7..10].copy_from_slice(&self.vel);
        x[10..].copy_from_slice(&self.rates);
        x
    }

    /// The state of a vector `[p, q, v, w]`.
    pub fn from_array(x: &[f64; NX13]) -> Self {
        Self {
            pos: [x[0], x[1], x[2]],
            quat: [x[3], x[4], x[5], x[6]],
            vel: [x[7], x[8], x[9]],
            rates: [x[10], x[11], x[12]],
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Angular momentum in body axes `J w` (kg m^2/s).
    pub fn angular_momentum_body(&self, p: &RigidBodyParams) -> [f64; 3] {
        core::array::from_fn(|i| p.inertia_kg_m2[i] * self.rates[i])
    }

    /// Rotational kinetic energy `0.5 w' J w` in J.
    pub fn rotational_energy_j(&self, p: &RigidBodyParams) -> f64 {
        (0..3)
            .map(|i| 0.5 * p.inertia_kg_m2[i] * self.rates[i] * self.rates[i])
            .sum()
    }

    /// Tilt of body z from world z in rad (0 level, pi upside down).
    pub fn tilt_rad(&self) -> f64 {
        tilt_rad(&self.quat)
    }

    /// One RK4 step of `h` seconds with `u` held; the quaternion is re-normalised afterwards.
    pub fn step_rk4(&mut self, p: &RigidBodyParams, u: &BodyInput, h: f64) {
        let x = self.to_array();
        let k1 = derivative(p, &x, u);
        let k2 = derivative(p, &axpy(&x, 0.5 * h, &k1), u);
        let k3 = derivative(p, &axpy(&x, 0.5 * h, &k2), u);
        let k4 = derivative(p, &axpy(&x, h, &k3), u);
        let mut y = x;
        for i in 0..NX13 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let q = normalize([y[3], y[4], y[5], y[6]]);
        y[3..7].copy_from_slice(&q);
        *self = Self::from_array(&y);
    }
}

fn axpy(x: &[f64; NX13], a: f64, d: &[f64; NX13]) -> [f64; NX13] {
    core::array::from_fn(|i| x[i] + a * d[i])
}

/// The rotation matrix of a unit quaternion (body to world), rows of `R`.
pub fn rotation(q: &[f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Tilt angle of body z from world z of a unit quaternion in rad.
pub fn tilt_rad(q: &[f64; 4]) -> f64 {
    let c = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
    libm::acos(c.clamp(-1.0, 1.0))
}

/// `x' = f(x, u)` of the module docs.
pub fn derivative(p: &RigidBodyParams, x: &[f64; NX13], u: &BodyInput) -> [f64; NX13] {
    let q = [x[3], x[4], x[5], x[6]];
    let v = [x[7], x[8], x[9]];
    let w = [x[10], x[11], x[12]];
    let r = rotation(&q);
    // Air-relative velocity in body axes: R^T (v - v_wind).
    let va = [
        v[0] - u.wind_m_s[0],
        v[1] - u.wind_m_s[1],
        v[2] - u.wind_m_s[2],
    ];
    let vb: [f64; 3] =
        core::array::from_fn(|j| r[0][j] * va[0] + r[1][j] * va[1] + r[2][j] * va[2]);
    let fb = [
        -p.drag_n_s_m[0] * vb[0],
        -p.drag_n_s_m[1] * vb[1],
        u.wrench.thrust_n - p.drag_n_s_m[2] * vb[2],
    ];
    let mut dx = [0.0; NX13];
    dx[0] = v[0];
    dx[1] = v[1];
    dx[2] = v[2];
    let (qw, qx, qy, qz) = (q[0], q[1], q[2], q[3]);
    let (wx, wy, wz) = (w[0], w[1], w[2]);
    dx[3] = 0.5 * (-wx * qx - wy * qy - wz * qz);
    dx[4] = 0.5 * (wx * qw + wz * qy - wy * qz);
    dx[5] = 0.5 * (wy * qw - wz * qx + wx * qz);
    dx[6] = 0.5 * (wz * qw + wy * qx - wx * qy);
    for i in 0..3 {
        let f = r[i][0] * fb[0] + r[i][1] * fb[1] + r[i][2] * fb[2] + u.force_world_n[i];
        dx[7 + i] = f / p.mass_kg;
    }
    dx[9] -= p.gravity_m_s2;
    let j = p.inertia_kg_m2;
    let jw = [j[0] * wx, j[1] * wy, j[2] * wz];
    let gyro = [
        wy * jw[2] - wz * jw[1],
        wz * jw[0] - wx * jw[2],
        wx * jw[1] - wy * jw[0],
    ];
    for i in 0..3 {
        dx[10 + i] = (u.wrench.torque_n_m[i] - gyro[i]) / j[i];
    }
    dx
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixer::Mixer;

    fn params() -> RigidBodyParams {
        RigidBodyParams::of(&Vehicle::CF21_BARE)
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let p = params();
        let m = Mixer::of(&Vehicle::CF21_BARE);
        let f = [0.25 * p.mass_kg * p.gravity_m_s2; 4];
        let u = BodyInput {
            wrench: m.wrench(&f),
            ..BodyInput::default()
        };
        let x = RigidBody::at_rest([0.0, 0.0, 1.0]).to_array();
        let dx = derivative(&p, &x, &u);
        // Equal thrusts: torques cancel exactly up to rounding of ~0.07 N x 0.03 m; the vertical
        // balance m g / m - g rounds at ~1e-15.
        assert!(dx.iter().all(|v| v.abs() < 1e-12), "{dx:?}");
        let mut b = RigidBody::at_rest([0.0, 0.0, 1.0]);
        for _ in 0..1000 {
            b.step_rk4(&p, &u, 1e-3);
        }
        assert!((b.pos[2] - 1.0).abs() < 1e-12 && b.rates.iter().all(|w| w.abs() < 1e-9));
    }

    #[test]
    fn pure_torques_give_the_expected_angular_accelerations() {
        let p = params();
        let x = RigidBody::at_rest([0.0; 3]).to_array();
        for axis in 0..3 {
            let mut u = BodyInput::default();
            u.wrench.torque_n_m[axis] = 1e-4;
            let dx = derivative(&p, &x, &u);
            for k in 0..3 {
                let want = if k == axis {
                    1e-4 / p.inertia_kg_m2[axis]
                } else {
                    0.0
                };
                // At rest there is no gyroscopic term: exact division.
                assert!((dx[10 + k] - want).abs() < 1e-12, "axis {axis}: {dx:?}");
            }
        }
        // Through the mixer: more thrust on the left motors (M3, M4) rolls positively, on the
        // front motors (M1, M4) pitches negatively, on the CW motors (M2, M4) yaws positively.
        let m = Mixer::of(&Vehicle::CF21_BARE);
        let base = 0.25 * p.mass_kg * p.gravity_m_s2;
        let d = 0.01;
        let cases = [
            (
                [base, base, base + d, base + d],
                0,
                2.0 * d * m.arm_per_axis_m,
            ),
            (
                [base + d, base, base, base + d],
                1,
                -2.0 * d * m.arm_per_axis_m,
            ),
            (
                [base, base + d, base, base + d],
                2,
                2.0 * d * m.thrust_to_torque_m,
            ),
        ];
        for (f, axis, tau) in cases {
            let u = BodyInput {
                wrench: m.wrench(&f),
                ..BodyInput::default()
            };
            let dx = derivative(&p, &x, &u);
            let want = tau / p.inertia_kg_m2[axis];
            assert!(
                (dx[10 + axis] - want).abs() < 1e-9 * want.abs(),
                "axis {axis}"
            );
        }
    }

    #[test]
    fn torque_free_tumbling_conserves_momentum_and_energy() {
        // Free fall with no torque: |J w| (in body axes, equal to the world-frame momentum's
        // norm) and 0.5 w' J w are conserved; |q| stays 1. An asymmetric body spinning near its
        // intermediate axis tumbles (Dzhanibekov): a hard case for the integrator.
        let p = params();
        let mut b = RigidBody::at_rest([0.0; 3]);
        b.rates = [0.3, 20.0, 0.5];
        let l0 = b.angular_momentum_body(&p);
        let n0 = (l0[0] * l0[0] + l0[1] * l0[1] + l0[2] * l0[2]).sqrt();
        let e0 = b.rotational_energy_j(&p);
        let u = BodyInput::default();
        let h = 5e-4;
        let mut max_q_err = 0.0f64;
        for _ in 0..4000 {
            // 2 s at 2 kHz.
            b.step_rk4(&p, &u, h);
            let qn = b.quat.iter().map(|v| v * v).sum::<f64>().sqrt();
            max_q_err = max_q_err.max((qn - 1.0).abs());
        }
        let l = b.angular_momentum_body(&p);
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        let e = b.rotational_energy_j(&p);
        // RK4's local error ~ (w h)^5 / 120 ~ (0.01)^5 / 120 per step, times 4000 steps: ~1e-10
        // relative; 1e-7 leaves margin for the tumbling's sensitivity.
        assert!((n - n0).abs() < 1e-7 * n0, "|L| {n0} -> {n}");
        assert!((e - e0).abs() < 1e-7 * e0, "E {e0} -> {e}");
        assert!(max_q_err < 1e-14, "|q| - 1 = {max_q_err}");
        // The world-frame momentum R J w is conserved as a vector too.
        let r0 = [l0[0], l0[1], l0[2]];
        let rq = rotation(&b.quat);
        let lw: [f64; 3] =
            core::array::from_fn(|i| rq[i][0] * l[0] + rq[i][1] * l[1] + rq[i][2] * l[2]);
        for i in 0..3 {
            assert!((lw[i] - r0[i]).abs() < 1e-6 * n0, "L_world[{i}]");
        }
        // And it fell freely: z = -g t^2 / 2.
        assert!((b.pos[2] + 0.5 * 9.81 * 4.0).abs() < 1e-9);
    }

    #[test]
    fn drag_opposes_the_air_relative_velocity() {
        let mut p = params();
        p.drag_n_s_m = [0.01, 0.01, 0.02];
        let mut x = RigidBody::at_rest([0.0; 3]).to_array();
        x[7] = 2.0;
        let u = BodyInput {
            wind_m_s: [0.5, 0.0, 0.0],
            ..BodyInput::default()
        };
        let dx = derivative(&p, &x, &u);
        assert!((dx[7] + 0.01 * 1.5 / p.mass_kg).abs() < 1e-12);
        assert!((tilt_rad(&[0.0, 1.0, 0.0, 0.0]) - core::f64::consts::PI).abs() < 1e-12);
    }
}
