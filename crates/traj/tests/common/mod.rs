//! Checks shared by the integration tests.
#![allow(dead_code)]

use nanompc_traj::{Sample, Trajectory};

/// The derivative chains of a sample: (value, derivative) pairs, per axis and for yaw.
fn chains(a: &Sample) -> [(&'static str, [f64; 6]); 4] {
    let axis = |i: usize| [a.pos[i], a.vel[i], a.acc[i], a.jerk[i], a.snap[i], f64::NAN];
    [
        ("x", axis(0)),
        ("y", axis(1)),
        ("z", axis(2)),
        (
            "yaw",
            [a.yaw, a.yaw_rate, a.yaw_acc, f64::NAN, f64::NAN, f64::NAN],
        ),
    ]
}

/// Central differences of each quantity against its analytic derivative at `t`.
///
/// Tolerance `1e-6 (1 + |d|)` with `h = 1e-5`: the truncation error `h^2 |f'''| / 6` stays below
/// 2e-8 for derivatives up to ~1e3 (the fast shapes' 6th derivative of position is
/// `r w^6 ~ 720`), the rounding error `eps |f| / h` below 3e-9 for values up to ~100.
pub fn check_derivatives(name: &str, traj: &dyn Trajectory, t: f64) {
    let h = 1e-5;
    let (lo, mid, hi) = (traj.sample(t - h), traj.sample(t), traj.sample(t + h));
    let (cl, cm, ch) = (chains(&lo), chains(&mid), chains(&hi));
    for a in 0..4 {
        for k in 0..5 {
            let d = cm[a].1[k + 1];
            if d.is_nan() {
                continue;
            }
            let fd = (ch[a].1[k] - cl[a].1[k]) / (2.0 * h);
            assert!(
                (fd - d).abs() <= 1e-6 * (1.0 + d.abs()),
                "{name} t = {t}: d/dt of {}^({k}): analytic {d}, finite difference {fd}",
                cm[a].0
            );
        }
    }
}

/// Value jumps across `t`: every quantity up to order `top` (0 position .. 4 snap; yaw up to
/// yaw acceleration) differs by at most 1e-6 between `t - 1e-9` and `t + 1e-9`. A continuous
/// quantity changes there by `2e-9 |q'|`, below 1e-6 for `|q'|` up to 500.
pub fn check_continuous(name: &str, traj: &dyn Trajectory, t: f64, top: usize) {
    let d = 1e-9;
    let (l, r) = (chains(&traj.sample(t - d)), chains(&traj.sample(t + d)));
    for a in 0..4 {
        for k in 0..=top.min(if a == 3 { 2 } else { 4 }) {
            let (x, y) = (l[a].1[k], r[a].1[k]);
            assert!(
                (x - y).abs() <= 1e-6,
                "{name} t = {t}: {}^({k}) jumps from {x} to {y}",
                l[a].0
            );
        }
    }
}

/// Times in `[t0, t1]` on a grid of `n` (offset so that they avoid round numbers), dropping those
/// within 1e-4 s of a break (a point where snap may jump).
pub fn smooth_times(t0: f64, t1: f64, n: usize, breaks: &[f64]) -> Vec<f64> {
    (0..n)
        .map(|i| t0 + (t1 - t0) * (i as f64 + 0.137) / n as f64)
        .filter(|t| breaks.iter().all(|b| (t - b).abs() > 1e-4))
        .collect()
}

pub fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}
