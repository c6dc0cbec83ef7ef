//! Soft path constraints: exact Jacobians, the interior-point method with general rows against
//! analytic solutions and an independent optimality test, the two QP paths against each other,
//! and infeasible constraint sets.

mod common;
use common::{Di, assert_close};

use nanompc_ocp::constraints::{PathConstraints, linearize_row};
use nanompc_ocp::linalg::cholesky_packed;
use nanompc_ocp::linalg::packed_len;
use nanompc_ocp::qp::KktSystem;
use nanompc_ocp::qp::active_set::{Rows, WarmSet, active_set_len, solve_soft_active_set};
use nanompc_ocp::qp::{
    DenseKkt, IpmSettings, IpmVectors, QpStatus, SoftRows, ipm_vectors_len, soft_rows_len,
    solve_ipm,
};
use nanompc_ocp::{Dims, Erk, LsqCost, Ocp, QpMethod, RtiSolver, Scalar, SolverSettings, Status};

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
}

/// A dense QP with soft rows: solves it with `solve_ipm` and returns (z, sigma, info).
#[allow(clippy::too_many_arguments)]
fn solve_dense(
    n: usize,
    hp: &[f64],
    g: &[f64],
    lb: &[f64],
    ub: &[f64],
    gm: &[f64],
    c: &[f64],
    l1: &[f64],
    l2: &[f64],
) -> (Vec<f64>, Vec<f64>, nanompc_ocp::QpInfo<f64>) {
    let m = c.len();
    let mut l = vec![0.0; packed_len(n)];
    let mut hw = vec![0.0; packed_len(n)];
    let mut sys = DenseKkt::new(n, hp, g, &mut l);
    sys.g_rows = gm;
    sys.m = m;
    sys.hw = &mut hw;
    let on = vec![1.0; m];
    let mut rbuf = vec![0.0; soft_rows_len(m)];
    let mut rows = SoftRows::from_slice(m, c, l1, l2, &on, &mut rbuf).unwrap();
    let mut vbuf = vec![0.0; ipm_vectors_len(n)];
    let mut w = IpmVectors::from_slice(n, &mut vbuf).unwrap();
    let gs = 1.0 + g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let info = solve_ipm(
        &mut sys,
        lb,
        ub,
        Some(&mut rows),
        gs,
        &mut w,
        &IpmSettings::default(),
        false,
    )
    .unwrap();
    (w.z.to_vec(), rows.sig.to_vec(), info)
}

#[test]
fn one_variable_analytic() {
    // min 0.5 z^2 - 2 z, soft z <= 1.
    let inf = f64::INFINITY;
    let cases = [
        // (l1, l2, z*, slack*)
        (10.0, 0.0, 1.0, 0.0), // exact penalty: multiplier 1 < 10
        (0.5, 0.0, 1.5, 0.5),  // z - 2 + 0.5 = 0
        (0.0, 1.0, 1.5, 0.5),  // z - 2 + (z - 1) = 0
        (0.5, 1.0, 1.25, 0.25),
    ];
    for (l1, l2, zs, ss) in cases {
        let (z, sig, info) = solve_dense(
            1,
            &[1.0],
            &[-2.0],
            &[-inf],
            &[inf],
            &[1.0],
            &[-1.0],
            &[l1],
            &[l2],
        );
        assert_eq!(info.status, QpStatus::Solved, "{l1} {l2}: {info:?}");
        assert_close(z[0], zs, 1e-7, &format!("l1={l1} l2={l2}: z"));
        assert_close(sig[0], ss, 1e-7, &format!("l1={l1} l2={l2}: s"));
        assert_close(info.slack_max, ss, 1e-7, "slack_max");
    }
}

/// The exact-penalty objective of the soft QP.
#[allow(clippy::too_many_arguments)]
fn objective(
    n: usize,
    h: &[f64],
    g: &[f64],
    gm: &[f64],
    c: &[f64],
    l1: &[f64],
    l2: &[f64],
    z: &[f64],
) -> f64 {
    let mut f = 0.0;
    for i in 0..n {
        f += g[i] * z[i];
        for j in 0..n {
            f += 0.5 * z[i] * h[i * n + j] * z[j];
        }
    }
    for r in 0..c.len() {
        let v = c[r] + (0..n).map(|i| gm[r * n + i] * z[i]).sum::<f64>();
        let v = v.max(0.0);
        f += l1[r] * v + 0.5 * l2[r] * v * v;
    }
    f
}

#[test]
fn random_soft_qps_are_optimal() {
    // No feasible perturbation of the solution lowers the exact-penalty objective, and the
    // reported slacks are the rows' violations.
    let mut rng = Rng(7);
    for trial in 0..200 {
        let n = 2 + trial % 5;
        let m = 1 + trial % 4;
        // H = M M' + I.
        let mm: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..n).map(|k| mm[i * n + k] * mm[j * n + k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let mut hp = vec![0.0; packed_len(n)];
        let mut p = 0;
        for i in 0..n {
            for j in 0..=i {
                hp[p] = h[i * n + j];
                p += 1;
            }
        }
        let g: Vec<f64> = (0..n).map(|_| rng.range(-3.0, 3.0)).collect();
        let lb: Vec<f64> = (0..n).map(|_| rng.range(-2.0, -0.5)).collect();
        let ub: Vec<f64> = (0..n).map(|_| rng.range(0.5, 2.0)).collect();
        let gm: Vec<f64> = (0..m * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let c: Vec<f64> = (0..m).map(|_| rng.range(-1.0, 0.5)).collect();
        let l1: Vec<f64> = (0..m).map(|_| rng.range(0.0, 5.0)).collect();
        let l2: Vec<f64> = (0..m).map(|_| rng.range(0.0, 2.0) + 0.01).collect();
        let (z, sig, info) = solve_dense(n, &hp, &g, &lb, &ub, &gm, &c, &l1, &l2);
        assert_eq!(info.status, QpStatus::Solved, "trial {trial}: {info:?}");
        let f0 = objective(n, &h, &g, &gm, &c, &l1, &l2, &z);
        for _ in 0..60 {
            let eps = [1e-4, 1e-2, 0.3][rng.unit() as usize % 3];
            let zp: Vec<f64> = (0..n)
                .map(|i| (z[i] + eps * rng.range(-1.0, 1.0)).clamp(lb[i], ub[i]))
                .collect();
            let f1 = objective(n, &h, &g, &gm, &c, &l1, &l2, &zp);
            assert!(f1 >= f0 - 1e-7, "trial {trial}: {f1} < {f0}");
        }
        for r in 0..m {
            let v = c[r] + (0..n).map(|i| gm[r * n + i] * z[i]).sum::<f64>();
            assert_close(
                sig[r],
                v.max(0.0),
                1e-6,
                &format!("trial {trial} row {r}: slack"),
            );
        }
    }
}

/// `p <= p_max` (row 0) and `v^2 <= v_max^2` (row 1, nonlinear).
#[derive(Clone, Copy)]
struct Limits {
    p_max: f64,
    v_max: f64,
    l1: f64,
}
impl PathConstraints<f64, 2, 1> for Limits {
    fn rows(&self) -> usize {
        2
    }
    fn eval<S: Scalar<f64>>(&self, i: usize, _: usize, _: f64, x: &[S; 2], u: &[S; 1]) -> S {
        match i {
            0 => x[0] - self.p_max + u[0] * 0.0,
            _ => x[1] * x[1] - self.v_max * self.v_max,
        }
    }
    fn penalty(&self, _: usize) -> (f64, f64) {
        (self.l1, 1.0)
    }
}

#[test]
fn jacobians_match_finite_differences() {
    /// A nonlinear row in x and u: an obstacle-like distance.
    struct Ring;
    impl PathConstraints<f64, 2, 1> for Ring {
        fn rows(&self) -> usize {
            1
        }
        fn eval<S: Scalar<f64>>(&self, _: usize, k: usize, t: f64, x: &[S; 2], u: &[S; 1]) -> S {
            let dx = x[0] - (0.3 + 0.1 * t + k as f64 * 0.01);
            let d = (dx * dx + x[1] * x[1] * 0.5 + u[0] * u[0] * 0.2).sqrt();
            S::cst(0.4) - d + (x[1] * u[0]).sin() * 0.1
        }
        fn penalty(&self, _: usize) -> (f64, f64) {
            (1.0, 0.0)
        }
    }
    let mut rng = Rng(3);
    for _ in 0..50 {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let u = [rng.range(-1.0, 1.0)];
        let (h, cx, cu) = linearize_row(&Ring, 0, 2, 0.2, &x, &u);
        let f = |x: [f64; 2], u: [f64; 1]| Ring.eval::<f64>(0, 2, 0.2, &x, &u);
        assert_close(h, f(x, u), 1e-15, "h");
        let e = 1e-6;
        for i in 0..2 {
            let (mut xp, mut xm) = (x, x);
            xp[i] += e;
            xm[i] -= e;
            let fd = (f(xp, u) - f(xm, u)) / (2.0 * e);
            assert_close(cx[i], fd, 1e-7, &format!("dh/dx{i}"));
        }
        let fd = (f(x, [u[0] + e]) - f(x, [u[0] - e])) / (2.0 * e);
        assert_close(cu[0], fd, 1e-7, "dh/du");
    }
}

fn di_solver(
    method: QpMethod,
    lim: Limits,
) -> RtiSolver<f64, Di, Erk<f64, 4>, Vec<f64>, 2, 1, Limits> {
    let ocp = Ocp {
        n: 20,
        tf: 2.0,
        cost: LsqCost::diagonal([10.0, 1.0], [0.01], [10.0, 1.0]),
        u_min: [-2.0],
        u_max: [2.0],
    };
    let settings = SolverSettings {
        qp_method: method,
        ..SolverSettings::default()
    };
    RtiSolver::builder(Di, ocp)
        .integrator(Erk::rk4(1))
        .settings(settings)
        .constraints(lim)
        .build_owned()
        .unwrap()
}

#[test]
fn state_and_speed_limits_hold_on_both_qp_paths() {
    // Reference at p = 1 behind a wall at p = 0.6 and a speed limit of 0.5 m/s: the full SQP
    // stops at the wall, never faster than the limit, and both QP paths agree.
    let lim = Limits {
        p_max: 0.6,
        v_max: 0.5,
        l1: 100.0,
    };
    let mut sols = Vec::new();
    for method in [QpMethod::Condensed, QpMethod::Riccati] {
        let mut s = di_solver(method, lim);
        for k in 0..20 {
            s.set_reference(k, &[1.0, 0.0], &[0.0]).unwrap();
        }
        s.set_terminal_reference(&[1.0, 0.0]);
        let x0 = [0.0, 0.0];
        s.initialize(&x0, &[0.0]);
        let info = s.solve(&x0).unwrap();
        assert_eq!(info.status, Status::Converged, "{method:?}: {info:?}");
        assert!(info.slack_max < 1e-6, "{info:?}");
        let xs: Vec<[f64; 2]> = (0..=20).map(|k| s.state(k).unwrap()).collect();
        for x in &xs {
            assert!(x[0] <= 0.6 + 1e-6, "{method:?}: p = {}", x[0]);
            assert!(x[1].abs() <= 0.5 + 1e-6, "{method:?}: v = {}", x[1]);
        }
        // The wall is reached: the last state sits on it.
        assert_close(xs[20][0], 0.6, 2e-3, &format!("{method:?}: p_20"));
        assert!(s.constraint_max() <= 1e-6);
        sols.push(xs);
    }
    for k in 0..=20 {
        for i in 0..2 {
            assert_close(
                sols[1][k][i],
                sols[0][k][i],
                1e-7,
                &format!("stage {k} x{i}"),
            );
        }
    }
}

#[test]
fn rti_steps_agree_between_qp_paths() {
    let lim = Limits {
        p_max: 0.6,
        v_max: 0.5,
        l1: 100.0,
    };
    let (mut a, mut b) = (
        di_solver(QpMethod::Condensed, lim),
        di_solver(QpMethod::Riccati, lim),
    );
    for s in [&mut a, &mut b] {
        for k in 0..20 {
            s.set_reference(k, &[1.0, 0.0], &[0.0]).unwrap();
        }
        s.set_terminal_reference(&[1.0, 0.0]);
        s.initialize(&[0.0, 0.0], &[0.0]);
    }
    let mut x = [0.0, 0.0];
    let mut iters = 0;
    for _ in 0..30 {
        a.prepare().unwrap();
        b.prepare().unwrap();
        let ia = a.feedback(&x).unwrap();
        let ib = b.feedback(&x).unwrap();
        assert_eq!(ia.status, ib.status);
        assert_eq!(ia.qp_iterations, ib.qp_iterations);
        iters += ia.qp_iterations;
        let (ua, ub) = (a.command()[0], b.command()[0]);
        assert_close(ub, ua, 1e-7, "u");
        // Plant: the model itself over one interval.
        let dt = 0.1;
        x = [x[0] + dt * x[1] + 0.5 * dt * dt * ua, x[1] + dt * ua];
    }
    // The constraints were active (the QP ran) and the closed loop respects them.
    assert!(iters > 0);
    assert!(x[0] <= 0.6 + 5e-3 && x[0] > 0.55, "{x:?}");
}

#[test]
fn infeasible_constraints_give_positive_slacks_and_say_so() {
    // p <= -0.5 while the vehicle is at p = 0: the first stages cannot satisfy it.
    let lim = Limits {
        p_max: -0.5,
        v_max: 10.0,
        l1: 10.0,
    };
    for method in [QpMethod::Condensed, QpMethod::Riccati] {
        let mut s = di_solver(method, lim);
        let x0 = [0.0, 0.0];
        s.initialize(&x0, &[0.0]);
        s.prepare().unwrap();
        let info = s.feedback(&x0).unwrap();
        assert_eq!(info.status, Status::Softened, "{method:?}: {info:?}");
        // Stage 0 is the measured state: its row is violated by exactly 0.5.
        assert_close(info.slack_max, 0.5, 1e-6, &format!("{method:?}: slack_max"));
        assert!(s.command()[0].is_finite());
        // The vehicle is driven towards the allowed side at full braking.
        assert_close(s.command()[0], -2.0, 1e-6, "u");
    }
}

#[test]
fn bad_penalties_and_non_finite_rows_are_errors() {
    let ocp = Ocp {
        n: 5,
        tf: 1.0,
        cost: LsqCost::diagonal([1.0, 1.0], [0.1], [1.0, 1.0]),
        u_min: [-1.0],
        u_max: [1.0],
    };
    let bad = Limits {
        p_max: 0.0,
        v_max: 1.0,
        l1: -1.0,
    };
    let r = RtiSolver::builder(Di, ocp).constraints(bad).build_owned();
    assert!(matches!(r, Err(nanompc_ocp::Error::InvalidSettings(_))));
    // Too small a buffer for the rows.
    let small = vec![0.0; Dims::new(2, 1, 5).buffer_len()];
    let ok = Limits {
        p_max: 0.0,
        v_max: 1.0,
        l1: 1.0,
    };
    let r = RtiSolver::builder(Di, ocp).constraints(ok).build(small);
    assert!(matches!(r, Err(nanompc_ocp::Error::BufferTooSmall)));
    // More rows than the set's compile-time bound.
    struct Capped(Limits);
    impl PathConstraints<f64, 2, 1> for Capped {
        const MAX_ROWS: usize = 1;
        fn rows(&self) -> usize {
            self.0.rows()
        }
        fn eval<S: Scalar<f64>>(&self, i: usize, k: usize, t: f64, x: &[S; 2], u: &[S; 1]) -> S {
            self.0.eval(i, k, t, x, u)
        }
        fn penalty(&self, i: usize) -> (f64, f64) {
            self.0.penalty(i)
        }
    }
    let r = RtiSolver::builder(Di, ocp)
        .constraints(Capped(ok))
        .build(vec![0.0; Dims::new(2, 1, 5).with_rows(2).buffer_len()]);
    assert!(
        matches!(r, Err(nanompc_ocp::Error::InvalidSettings(m)) if m.contains("MAX_ROWS")),
        "rows beyond MAX_ROWS"
    );
    // A NaN limit: the preparation fails with the constraint error and the safe command.
    let nan = Limits {
        p_max: f64::NAN,
        v_max: 1.0,
        l1: 1.0,
    };
    let mut s = RtiSolver::builder(Di, ocp)
        .constraints(nan)
        .build_owned()
        .unwrap();
    assert_eq!(
        s.prepare().unwrap_err(),
        nanompc_ocp::Error::NonFiniteConstraint
    );
    assert_eq!(s.command(), [0.0]);
    // Fixed: the solver recovers.
    s.constraints_mut().p_max = 0.5;
    s.prepare().unwrap();
    assert!(s.feedback(&[0.0, 0.0]).is_ok());
}

#[test]
fn dual_active_set_equals_the_interior_point() {
    // The same random soft QPs (quadratic slack weights positive): the active-set solution
    // (exact) and the interior point's (to 1e-8) agree, and every constraint holds.
    let mut rng = Rng(11);
    let mut solved = 0;
    let mut ipm_failed = 0;
    for trial in 0..300 {
        let n = 2 + trial % 6;
        let m = 1 + trial % 5;
        let mm: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut hp = vec![0.0; packed_len(n)];
        let mut p = 0;
        for i in 0..n {
            for j in 0..=i {
                hp[p] = (0..n).map(|k| mm[i * n + k] * mm[j * n + k]).sum::<f64>()
                    + if i == j { 0.5 } else { 0.0 };
                p += 1;
            }
        }
        let g: Vec<f64> = (0..n).map(|_| rng.range(-3.0, 3.0)).collect();
        let lb: Vec<f64> = (0..n).map(|_| rng.range(-2.0, -0.2)).collect();
        let ub: Vec<f64> = (0..n).map(|_| rng.range(0.2, 2.0)).collect();
        let gm: Vec<f64> = (0..m * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let c: Vec<f64> = (0..m).map(|_| rng.range(-1.0, 0.8)).collect();
        let l1: Vec<f64> = (0..m).map(|_| rng.range(0.0, 5.0)).collect();
        let l2: Vec<f64> = (0..m).map(|_| rng.range(0.05, 3.0)).collect();
        let (zi, si, info) = solve_dense(n, &hp, &g, &lb, &ub, &gm, &c, &l1, &l2);
        let ipm_ok = info.status == QpStatus::Solved;
        ipm_failed += !ipm_ok as usize;
        // Active set on the factor of H.
        let mut l = vec![0.0; packed_len(n)];
        assert!(cholesky_packed(n, &hp, &[], &mut l));
        let mut hw = vec![0.0; packed_len(n)];
        let mut sys = DenseKkt::new(n, &hp, &g, &mut l);
        sys.g_rows = &gm;
        sys.m = m;
        sys.hw = &mut hw;
        let mut z: Vec<f64> = g.iter().map(|v| -v).collect();
        sys.solve(&mut z);
        let on = vec![1.0; m];
        let mut sig = vec![0.0; m];
        let mut buf = vec![0.0; active_set_len(n, m)];
        let rows = Rows {
            c: &c,
            l1: &l1,
            l2: &l2,
            on: &on,
        };
        let mut warm = WarmSet::default();
        let r = solve_soft_active_set(
            &mut sys, &lb, &ub, rows, &mut z, &mut sig, &mut buf, 1e-10, &mut warm,
        );
        let a = r.unwrap_or_else(|e| panic!("trial {trial}: {e:?}"));
        solved += 1;
        // Started again from the active set it found: the same solution, in no more steps.
        let mut z2: Vec<f64> = g.iter().map(|v| -v).collect();
        sys.solve(&mut z2);
        let mut sig2 = vec![0.0; m];
        let b = solve_soft_active_set(
            &mut sys, &lb, &ub, rows, &mut z2, &mut sig2, &mut buf, 1e-10, &mut warm,
        )
        .unwrap_or_else(|e| panic!("trial {trial} warm: {e:?}"));
        assert!(
            b.steps <= a.steps,
            "trial {trial}: {} > {}",
            b.steps,
            a.steps
        );
        for i in 0..n {
            assert_close(z2[i], z[i], 1e-9, &format!("trial {trial}: warm z{i}"));
        }
        for i in 0..n {
            assert!(z[i] >= lb[i] - 1e-9 && z[i] <= ub[i] + 1e-9);
        }
        for j in 0..m {
            let v = c[j] + (0..n).map(|i| gm[j * n + i] * z[i]).sum::<f64>();
            assert!(v <= sig[j] + 1e-9, "trial {trial}: row {j}");
            assert!(sig[j] >= 0.0);
        }
        // Optimal: no feasible perturbation lowers the objective (with the slacks at their
        // optimal values for the perturbed z).
        let mut h = vec![0.0; n * n];
        let mut p = 0;
        for i in 0..n {
            for j in 0..=i {
                h[i * n + j] = hp[p];
                h[j * n + i] = hp[p];
                p += 1;
            }
        }
        let f = |z: &[f64]| -> f64 {
            let mut f = 0.0;
            for i in 0..n {
                f += g[i] * z[i] + 0.5 * z[i] * (0..n).map(|j| h[i * n + j] * z[j]).sum::<f64>();
            }
            for j in 0..m {
                let v = (c[j] + (0..n).map(|i| gm[j * n + i] * z[i]).sum::<f64>()).max(0.0);
                f += l1[j] * v + 0.5 * l2[j] * v * v;
            }
            f
        };
        let f0 = f(&z);
        for _ in 0..40 {
            let eps = [1e-4, 1e-2, 0.3][rng.unit() as usize % 3];
            let zp: Vec<f64> = (0..n)
                .map(|i| (z[i] + eps * rng.range(-1.0, 1.0)).clamp(lb[i], ub[i]))
                .collect();
            assert!(f(&zp) >= f0 - 1e-9, "trial {trial}: {} < {f0}", f(&zp));
        }
        if ipm_ok {
            // The interior point stops at a KKT residual of 1e-8; with cond(H) up to ~1e4 here
            // its solution is good to ~1e-4.
            for i in 0..n {
                assert_close(z[i], zi[i], 1e-4, &format!("trial {trial}: z{i}"));
            }
            for j in 0..m {
                assert_close(sig[j], si[j], 1e-4, &format!("trial {trial}: s{j}"));
            }
            assert_close(a.slack_max, info.slack_max, 1e-4, "slack_max");
        }
    }
    assert_eq!(solved, 300);
    // The interior point (the fallback) stalls on a few of these random QPs.
    assert!(ipm_failed <= 3, "{ipm_failed}");
    eprintln!("interior point not converged on {ipm_failed} of 300");
}
