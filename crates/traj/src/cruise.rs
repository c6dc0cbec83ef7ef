//! The rest-to-rest cruise along a straight line: quintic-smoothstep speed ramps around a
//! constant speed (the obstacle scenarios' reference, on the host and on board).

use crate::{Piece, PiecewisePoly, TrajError};

/// The rest-to-rest cruise along the straight line from `a` to `b` (m): the speed rises from 0
/// to `speed_m_s` over `ramp_s` along the quintic smoothstep `10 u^3 - 15 u^4 + 6 u^5`
/// (acceleration and jerk zero at both ends of the ramp, peak acceleration
/// `1.875 speed / ramp`), holds, falls back to 0 the same way and arrives at `b` at rest; then
/// `b` is held for `hold_s` (0: no hold piece; a [`PiecewisePoly`] holds its end anyway, and
/// its `duration_s` is then the end of the motion). Yaw 0. Each ramp covers
/// `speed_m_s * ramp_s / 2`; the motion lasts `|b - a| / speed_m_s + ramp_s`. Errors: a
/// non-finite or non-positive speed or ramp, a negative or non-finite hold, or a distance
/// shorter than `speed_m_s * ramp_s` ([`TrajError::BadDuration`]).
pub fn cruise(
    a: [f64; 3],
    b: [f64; 3],
    speed_m_s: f64,
    ramp_s: f64,
    hold_s: f64,
) -> Result<PiecewisePoly, TrajError> {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    let (v, tr) = (speed_m_s, ramp_s);
    let cruise_s = (len - v * tr) / v;
    let ok = |x: f64| x > 0.0 && x.is_finite();
    if !(ok(v) && ok(tr) && (hold_s == 0.0 || ok(hold_s)) && ok(len) && ok(cruise_s)) {
        return Err(TrajError::BadDuration { piece: 0 });
    }
    let e = d.map(|x| x / len);
    // no_std: the ramp's powers as products.
    let (t3, t4, t5) = (tr * tr * tr, tr * tr * tr * tr, tr * tr * tr * tr * tr);
    // Distance along the line as a polynomial in the piece's local time, per piece.
    let ramp_up = [0.0, 0.0, 0.0, 0.0, 2.5 * v / t3, -3.0 * v / t4, v / t5, 0.0];
    let flat = [0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let ramp_down = [0.0, v, 0.0, 0.0, -2.5 * v / t3, 3.0 * v / t4, -v / t5, 0.0];
    let starts = [0.0, 0.5 * v * tr, len - 0.5 * v * tr];
    let piece = |s0: f64, c: &[f64; 8], duration_s: f64| {
        let mut coeffs = [[0.0; 8]; 4];
        for ax in 0..3 {
            for k in 0..8 {
                coeffs[ax][k] = e[ax] * c[k];
            }
            coeffs[ax][0] += a[ax] + e[ax] * s0;
        }
        Piece { duration_s, coeffs }
    };
    let pieces = [
        piece(starts[0], &ramp_up, tr),
        piece(starts[1], &flat, cruise_s),
        piece(starts[2], &ramp_down, tr),
        Piece::hold(b, 0.0, hold_s),
    ];
    PiecewisePoly::from_pieces(if hold_s > 0.0 { &pieces } else { &pieces[..3] })
}
