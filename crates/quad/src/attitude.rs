//! Quaternion helpers. `q = [qw, qx, qy, qz]` rotates body vectors into the world frame.

use nanompc_ocp::Real;

/// Scales `q` to unit norm (unchanged if its norm is zero or not finite).
pub fn normalize<T: Real>(q: [T; 4]) -> [T; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > T::ZERO && n.is_finite() {
        q.map(|v| v / n)
    } else {
        q
    }
}

/// Roll, pitch, yaw in rad (ZYX Tait-Bryan, aerospace convention) of a unit quaternion.
pub fn euler_zyx(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = libm_atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    let s = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0);
    let pitch = libm_asin(s);
    let yaw = libm_atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

fn libm_atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

fn libm_asin(x: f64) -> f64 {
    libm::asin(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_of_elementary_rotations() {
        let a: f64 = 0.3;
        let (c, s) = ((a / 2.0).cos(), (a / 2.0).sin());
        let r = euler_zyx([c, s, 0.0, 0.0]);
        assert!((r[0] - a).abs() < 1e-12 && r[1].abs() < 1e-12 && r[2].abs() < 1e-12);
        let r = euler_zyx([c, 0.0, s, 0.0]);
        assert!((r[1] - a).abs() < 1e-12 && r[0].abs() < 1e-12);
        let r = euler_zyx([c, 0.0, 0.0, s]);
        assert!((r[2] - a).abs() < 1e-12);
        let q = normalize([2.0f64, 0.0, 0.0, 0.0]);
        assert_eq!(q, [1.0, 0.0, 0.0, 0.0]);
    }
}
