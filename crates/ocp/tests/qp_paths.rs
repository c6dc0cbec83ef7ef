//! The two QP paths (condensed + dense Cholesky, and the Riccati recursion) are the same QP:
//! their KKT operations agree on linearisations of the crate's planar quadrotor (two inputs, a
//! cross weight, general rows), and their closed loops give the same commands, statuses and QP
//! iteration counts.

mod common;
use common::{G, Planar, PlanarParams, assert_close};

use nanompc_ocp::linalg::{cholesky_packed, cholesky_solve_packed, packed_len, symv_packed};
use nanompc_ocp::qp::KktSystem;
use nanompc_ocp::qp::riccati::{RiccatiKkt, RiccatiWork};
use nanompc_ocp::{AnyErk, Erk, Integrator, LsqCost, Ocp, QpMethod, RtiSolver, SolverSettings};

const NX: usize = 5;
const NU: usize = 2;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(1.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn riccati_operations_equal_the_dense_condensed_ones() {
    let n = 12;
    let dt = 1.0 / n as f64;
    let p = PlanarParams::<f64>::default();
    let rk = AnyErk::<f64>::with_stages(4, 3).unwrap();
    let mut seed = 11;
    let mut a = vec![[[0.0; NX]; NX]; n];
    let mut b = vec![[[0.0; NU]; NX]; n];
    for k in 0..n {
        // Linearisations at varied attitudes, velocities and inputs.
        let x: [f64; NX] = core::array::from_fn(|_| 0.5 * lcg(&mut seed));
        let u = [p.mass_kg * G * (1.0 + 0.2 * lcg(&mut seed)), lcg(&mut seed)];
        rk.simulate_sens(&Planar, &p, &x, &u, dt, &mut a[k], &mut b[k]);
    }
    let wq = [100.0, 100.0, 1.0, 10.0, 10.0];
    let q: [[f64; NX]; NX] =
        core::array::from_fn(|i| core::array::from_fn(|j| if i == j { wq[i] * dt } else { 0.0 }));
    let q_n: [[f64; NX]; NX] =
        core::array::from_fn(|i| core::array::from_fn(|j| if i == j { wq[i] } else { 0.0 }));
    // A non-zero cross term exercises S in both paths.
    let s: [[f64; NX]; NU] =
        core::array::from_fn(|i| core::array::from_fn(|j| if j == 3 + i { 0.3 * dt } else { 0.0 }));
    let r: [[f64; NU]; NU] = core::array::from_fn(|i| {
        core::array::from_fn(|j| if i == j { [1.0, 0.1][i] * dt } else { 0.0 })
    });
    let nv = n * NU;
    let mut h = vec![0.0; packed_len(nv)];
    nanompc_ocp::qp::dense::condense_hessian::<f64, NX, NU>(n, &a, &b, &q, &s, &r, &q_n, &mut h);
    let g: Vec<f64> = (0..nv).map(|_| lcg(&mut seed)).collect();
    let d: Vec<f64> = (0..nv).map(|_| 2.0 * (1.0 + lcg(&mut seed))).collect();
    let (mut ys, mut ls, mut vs, mut dxs) = (
        vec![[[0.0; NX]; NU]; n],
        vec![[[0.0; NU]; NU]; n],
        vec![[0.0; NU]; n],
        vec![[0.0; NX]; n + 1],
    );
    let work = RiccatiWork {
        y: &mut ys,
        l: &mut ls,
        v: &mut vs,
        dx: &mut dxs,
    };
    let mut ric = RiccatiKkt::new(&a, &b, &q, &s, &r, &q_n, work).with_gradient(&g);
    let z: Vec<f64> = (0..nv).map(|_| lcg(&mut seed)).collect();
    // grad: H z + g.
    let mut gd = vec![0.0; nv];
    symv_packed(nv, &h, &z, &mut gd);
    for i in 0..nv {
        gd[i] += g[i];
    }
    let mut gr = vec![0.0; nv];
    ric.grad(&z, &mut gr);
    let scale = max_abs(&gd);
    for i in 0..nv {
        // Two summation orders of the same products: agreement to ~1e-13 relative.
        assert_close(gr[i], gd[i], 1e-12 * scale, &format!("grad[{i}]"));
    }
    // factor + solve, with and without a diagonal shift.
    for shift in [&[][..], &d[..]] {
        let mut l = vec![0.0; packed_len(nv)];
        assert!(cholesky_packed(nv, &h, shift, &mut l));
        assert!(ric.factor(shift));
        let mut xd = z.clone();
        cholesky_solve_packed(nv, &l, &mut xd);
        let mut xr = z.clone();
        ric.solve(&mut xr);
        let scale = max_abs(&xd);
        for i in 0..nv {
            // Both factorisations are backward stable on this moderately conditioned H: 1e-9
            // relative is ample.
            let what = format!("solve[{i}] (shift {})", !shift.is_empty());
            assert_close(xr[i], xd[i], 1e-9 * scale, &what);
        }
    }

    // General rows: Riccati's G z, G' v and the factor of H + D + G' W G against a dense G
    // built column by column and a dense Cholesky factor.
    let nc = 3;
    let m = (n + 1) * nc;
    let row_x: Vec<[f64; NX]> = (0..m)
        .map(|_| core::array::from_fn(|_| lcg(&mut seed)))
        .collect();
    let row_u: Vec<[f64; NU]> = (0..m)
        .map(|j| core::array::from_fn(|_| if j >= n * nc { 0.0 } else { lcg(&mut seed) }))
        .collect();
    let mut ric = ric.with_rows(&row_x, &row_u, nc);
    assert_eq!(ric.rows(), m);
    let mut gm = vec![0.0; m * nv];
    for c in 0..nv {
        let mut e = vec![0.0; nv];
        e[c] = 1.0;
        let mut col = vec![0.0; m];
        ric.rows_mul(&e, &mut col);
        for j in 0..m {
            gm[j * nv + c] = col[j];
        }
    }
    let v: Vec<f64> = (0..m).map(|_| lcg(&mut seed)).collect();
    let mut gtv = vec![0.0; nv];
    ric.rows_tmul_add(&v, &mut gtv);
    for c in 0..nv {
        let dense: f64 = (0..m).map(|j| gm[j * nv + c] * v[j]).sum();
        assert_close(gtv[c], dense, 1e-10, &format!("G'v[{c}]"));
    }
    let w: Vec<f64> = (0..m).map(|_| 50.0 * (1.0 + lcg(&mut seed))).collect();
    let mut hw = h.clone();
    let mut pk = 0;
    for i in 0..nv {
        for k in 0..=i {
            hw[pk] += (0..m)
                .map(|j| w[j] * gm[j * nv + i] * gm[j * nv + k])
                .sum::<f64>();
            pk += 1;
        }
    }
    let mut l = vec![0.0; packed_len(nv)];
    assert!(cholesky_packed(nv, &hw, &d, &mut l));
    assert!(ric.factor_rows(&d, &w));
    let mut xd = z.clone();
    cholesky_solve_packed(nv, &l, &mut xd);
    let mut xr = z.clone();
    ric.solve(&mut xr);
    // The rows of the solve's own state steps equal G x by a fresh sweep.
    let (mut g_last, mut g_sweep) = (vec![0.0; m], vec![0.0; m]);
    ric.rows_of_last_solve(&xr, &mut g_last);
    ric.rows_mul(&xr, &mut g_sweep);
    for j in 0..m {
        let tol = 1e-12 * (1.0 + g_sweep[j].abs());
        assert_close(g_last[j], g_sweep[j], tol, &format!("row {j}"));
    }
    let scale = max_abs(&xd);
    for i in 0..nv {
        assert_close(xr[i], xd[i], 1e-8 * scale, &format!("rows solve[{i}]"));
    }
}

/// One closed-loop step's outcome: the command, the status and the QP iterations.
type Step = ([f64; NU], &'static str, usize);

/// Flies the planar quadrotor from hover at 1 m to `target` for 60 steps of 20 ms, the plant
/// the model itself (RK4, 4 steps per control step).
fn fly(method: QpMethod, n: usize, target: [f64; NX]) -> Vec<Step> {
    let p = PlanarParams::<f64>::default();
    let hover = [p.mass_kg * G, 0.0];
    let w = [100.0, 100.0, 1.0, 10.0, 10.0];
    let ocp = Ocp {
        n,
        tf: 0.02 * n as f64,
        cost: LsqCost::diagonal(w, [1.0, 0.1], w),
        // Tight enough that the first steps saturate: the QP solvers run.
        u_min: [0.5 * hover[0], -3.0],
        u_max: [1.5 * hover[0], 3.0],
    };
    let settings = SolverSettings {
        qp_method: method,
        ..SolverSettings::default()
    };
    let mut s = RtiSolver::builder(Planar, ocp)
        .integrator(AnyErk::with_stages(4, 1).unwrap())
        .settings(settings)
        .build_owned()
        .unwrap();
    assert_eq!(s.qp_method(), method);
    let mut x = [0.0, 1.0, 0.0, 0.0, 0.0];
    s.initialize(&x, &hover);
    for k in 0..n {
        s.set_reference(k, &target, &hover).unwrap();
    }
    s.set_terminal_reference(&target);
    let plant = Erk::<f64, 4>::rk4(4);
    let mut steps = Vec::new();
    for _ in 0..60 {
        s.prepare().unwrap();
        let info = s.feedback(&x).unwrap();
        let u = s.command();
        steps.push((u, info.status.as_str(), info.qp_iterations));
        x = plant.simulate(&Planar, &p, &x, &u, 0.02);
    }
    steps
}

#[test]
fn both_paths_fly_identically() {
    let climb = [0.5, 1.5, 0.0, 0.0, 0.0];
    let hold = [0.0, 1.0, 0.0, 0.0, 0.0];
    for (n, target) in [(10, climb), (10, hold), (20, climb)] {
        let c = fly(QpMethod::Condensed, n, target);
        let r = fly(QpMethod::Riccati, n, target);
        let iterations: usize = c.iter().map(|s| s.2).sum();
        if target == climb {
            assert!(iterations > 0, "N={n}: the bounds never bound");
        }
        for (k, (sc, sr)) in c.iter().zip(&r).enumerate() {
            assert_eq!(sc.1, sr.1, "N={n} step {k}: statuses differ");
            assert_eq!(sc.2, sr.2, "N={n} step {k}: QP iteration counts differ");
            for i in 0..NU {
                // Both paths solve the same QPs with the same iteration counts, so they follow
                // the same iterates up to rounding: measured 5e-14 at most; 1e-10 leaves a
                // margin of 2,000 and is 100 times below the QP tolerance (1e-8).
                assert_close(sr.0[i], sc.0[i], 1e-10, &format!("N={n} step {k}: u[{i}]"));
            }
        }
    }
}
