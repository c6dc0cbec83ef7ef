//! Integration tests of the box-QP interior-point method (`nanompc_ocp::qp`).
//!
//! The solutions are checked against an independent method (brute-force active-set enumeration
//! with a dense Gaussian elimination written here), against a KKT residual recomputed here, and
//! the error paths are exercised one by one.

mod common;
use common::assert_close;

use nanompc_ocp::linalg::{packed_len, row_start};
use nanompc_ocp::qp::{
    BoxQp, IpmSettings, IpmWork, QpError, QpInfo, QpStatus, ipm_work_len, solve_box_qp,
};

// ---------------------------------------------------------------------------------------------
// Deterministic pseudo-random numbers (splitmix64).
// ---------------------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
}

// ---------------------------------------------------------------------------------------------
// Problem generation and dense helpers (full row-major matrices, f64).
// ---------------------------------------------------------------------------------------------

/// A random problem in f64: full `H` (row-major), its packed lower triangle, `g`, `lb`, `ub`.
#[derive(Clone, Debug)]
struct Problem {
    n: usize,
    h_full: Vec<f64>,
    h: Vec<f64>,
    g: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

impl Problem {
    fn qp(&self) -> BoxQp<'_, f64> {
        BoxQp {
            n: self.n,
            h: &self.h,
            g: &self.g,
            lb: &self.lb,
            ub: &self.ub,
        }
    }

    /// `H z + g`, computed from the full matrix (independently of the library's packed symv).
    fn grad(&self, z: &[f64]) -> Vec<f64> {
        let n = self.n;
        (0..n)
            .map(|i| self.g[i] + (0..n).map(|j| self.h_full[i * n + j] * z[j]).sum::<f64>())
            .collect()
    }

    /// Rounds the data to f32 (infinite bounds stay infinite) and back: the f64 reference of the
    /// f32 solve is computed on exactly the data the f32 solver sees.
    fn rounded_to_f32(&self) -> Problem {
        let r = |v: &Vec<f64>| v.iter().map(|x| *x as f32 as f64).collect::<Vec<_>>();
        Problem {
            n: self.n,
            h_full: r(&self.h_full),
            h: r(&self.h),
            g: r(&self.g),
            lb: r(&self.lb),
            ub: r(&self.ub),
        }
    }
}

/// `H = M M' + c I` with `M` entries uniform in [-1, 1) and `c` uniform in [0.5, 1.5): strictly
/// convex with smallest eigenvalue at least 0.5 (so `|H^-1| <= 2`).
fn random_h(rng: &mut Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
    let m: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
    let c = rng.range(0.5, 1.5);
    let mut full = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let mut acc = if i == j { c } else { 0.0 };
            for k in 0..n {
                acc += m[i * n + k] * m[j * n + k];
            }
            // (i, j) and (j, i) run the same sum, so `full` is exactly symmetric.
            full[i * n + j] = acc;
        }
    }
    let mut packed = vec![0.0; packed_len(n)];
    for i in 0..n {
        for j in 0..=i {
            packed[row_start(i) + j] = full[i * n + j];
        }
    }
    (full, packed)
}

/// A random problem; with `allow_inf`, each bound is infinite with probability 1/4.
fn random_problem(rng: &mut Rng, n: usize, allow_inf: bool) -> Problem {
    let (h_full, h) = random_h(rng, n);
    // g large enough compared with the box that a good share of the bounds is active.
    let g = (0..n).map(|_| rng.range(-3.0, 3.0)).collect();
    let mut lb = Vec::with_capacity(n);
    let mut ub = Vec::with_capacity(n);
    for _ in 0..n {
        let a = rng.range(-1.5, 0.5);
        let w = rng.range(0.2, 2.0);
        let mut l = a;
        let mut u = a + w;
        if allow_inf && rng.unit() < 0.25 {
            l = f64::NEG_INFINITY;
        }
        if allow_inf && rng.unit() < 0.25 {
            u = f64::INFINITY;
        }
        lb.push(l);
        ub.push(u);
    }
    Problem {
        n,
        h_full,
        h,
        g,
        lb,
        ub,
    }
}

/// Solves the dense `m x m` system `a x = b` (row-major `a`) by Gaussian elimination with partial
/// pivoting. Returns `None` for a (numerically) singular matrix.
fn dense_solve(m: usize, mut a: Vec<f64>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    for k in 0..m {
        let p = (k..m).max_by(|&i, &j| a[i * m + k].abs().total_cmp(&a[j * m + k].abs()))?;
        if a[p * m + k].abs() < 1e-300 {
            return None;
        }
        if p != k {
            for j in 0..m {
                a.swap(k * m + j, p * m + j);
            }
            b.swap(k, p);
        }
        for i in k + 1..m {
            let f = a[i * m + k] / a[k * m + k];
            for j in k..m {
                a[i * m + j] -= f * a[k * m + j];
            }
            b[i] -= f * b[k];
        }
    }
    for k in (0..m).rev() {
        let mut s = b[k];
        for j in k + 1..m {
            s -= a[k * m + j] * b[j];
        }
        b[k] = s / a[k * m + k];
    }
    Some(b)
}

/// The unique minimiser of a strictly convex box QP by enumerating every assignment of each
/// variable to {free, at lower, at upper} (never "at" an infinite bound) and keeping the one whose
/// KKT violation (bound violation of the free variables, wrong-signed multipliers of the fixed
/// ones) is smallest. Returns the point and its violation.
fn brute_force(p: &Problem) -> (Vec<f64>, f64) {
    let n = p.n;
    let mut best: Option<(Vec<f64>, f64)> = None;
    let total = 3usize.pow(n as u32);
    'assign: for code in 0..total {
        // state[i]: 0 free, 1 at lower, 2 at upper.
        let mut state = vec![0u8; n];
        let mut c = code;
        for s in state.iter_mut() {
            *s = (c % 3) as u8;
            c /= 3;
        }
        let mut z = vec![0.0; n];
        for i in 0..n {
            match state[i] {
                1 if p.lb[i].is_finite() => z[i] = p.lb[i],
                2 if p.ub[i].is_finite() => z[i] = p.ub[i],
                0 => {}
                _ => continue 'assign,
            }
        }
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
        let m = free.len();
        if m > 0 {
            // H_FF z_F = -(g_F + H_FB z_B).
            let mut a = vec![0.0; m * m];
            let mut b = vec![0.0; m];
            for (r, &i) in free.iter().enumerate() {
                for (cc, &j) in free.iter().enumerate() {
                    a[r * m + cc] = p.h_full[i * n + j];
                }
                let mut rhs = -p.g[i];
                for j in 0..n {
                    if state[j] != 0 {
                        rhs -= p.h_full[i * n + j] * z[j];
                    }
                }
                b[r] = rhs;
            }
            let zf = dense_solve(m, a, b).expect("H_FF is positive definite");
            for (r, &i) in free.iter().enumerate() {
                z[i] = zf[r];
            }
        }
        let grad = p.grad(&z);
        let mut viol = 0.0f64;
        for i in 0..n {
            match state[i] {
                0 => {
                    viol = viol.max(p.lb[i] - z[i]).max(z[i] - p.ub[i]);
                }
                // lam_i = grad_i >= 0 at a lower bound, nu_i = -grad_i >= 0 at an upper one.
                1 => viol = viol.max(-grad[i]),
                _ => viol = viol.max(grad[i]),
            }
        }
        if best.as_ref().is_none_or(|(_, v)| viol < *v) {
            best = Some((z, viol));
        }
    }
    best.expect("at least the all-free assignment exists")
}

/// Strict-complementarity margin of the exact solution `z` (from [`brute_force`]): the smallest
/// multiplier of an active bound and the smallest distance to an inactive finite bound. The
/// interior-point iterate stops at a complementarity level `tol`, which leaves a slack of about
/// `tol / m` on an active bound with multiplier `m` and a multiplier of about `tol / d` on an
/// inactive bound at distance `d`; so the distance to the exact solution scales like
/// `tol / margin` (infinite if no bound is finite).
fn margin(p: &Problem, z: &[f64]) -> f64 {
    let grad = p.grad(z);
    let mut m = f64::INFINITY;
    for i in 0..p.n {
        if z[i] == p.lb[i] {
            m = m.min(grad[i]);
        } else if z[i] == p.ub[i] {
            m = m.min(-grad[i]);
        } else {
            m = m.min(z[i] - p.lb[i]).min(p.ub[i] - z[i]);
        }
    }
    m
}

/// The error bound `|z_ipm - z_ref|_inf <= 4 tol / margin + 8 tol + floor` used by the agreement
/// tests. First order: the slacks of active bounds are `<= tol / margin`; the multipliers of
/// inactive bounds (`<= tol / margin`) and the stationarity residual (`<= tol (1 + |g|_inf) <=
/// 4 tol`) perturb the free variables by `|H^-1| <= 2` times that: in all `3 tol / margin + 8 tol`.
/// The factor 4 instead of 3 covers the second-order terms (measured: the error never exceeded
/// `1.3 tol / margin` on 3600 problems in either precision). `floor` is the rounding level.
fn agreement_bound(tol: f64, margin: f64, floor: f64) -> f64 {
    4.0 * tol / margin + 8.0 * tol + floor
}

/// `H z = -g` for the full matrix.
fn unconstrained_minimiser(p: &Problem) -> Vec<f64> {
    dense_solve(p.n, p.h_full.clone(), p.g.iter().map(|v| -v).collect()).expect("H is SPD")
}

/// Solves in f64 with a fresh work space; returns the result and (z, lam, nu).
#[allow(clippy::type_complexity)]
fn solve_f64(
    p: &Problem,
    settings: &IpmSettings<f64>,
    warm_z: Option<&[f64]>,
) -> (Result<QpInfo<f64>, QpError>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = p.n;
    let mut buf = vec![0.0f64; ipm_work_len(n)];
    let mut w = IpmWork::from_slice(n, &mut buf).expect("buffer long enough");
    if let Some(z0) = warm_z {
        w.z[..n].copy_from_slice(z0);
    }
    let r = solve_box_qp(&p.qp(), &mut w, settings, warm_z.is_some());
    (r, w.z.to_vec(), w.lam.to_vec(), w.nu.to_vec())
}

fn inf_norm_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The KKT quantities recomputed here from `z`, `lam`, `nu` alone (not from the solver's internal
/// slacks).
#[derive(Debug)]
struct Kkt {
    /// `|H z + g - lam + nu|_inf`.
    stat: f64,
    /// Largest complementarity product `lam_i (z_i - lb_i)`, `nu_i (ub_i - z_i)` (finite bounds).
    comp: f64,
    /// Largest multiplier.
    mult_max: f64,
}

/// Recomputes the KKT quantities and asserts the sign conditions: primal feasibility
/// `lb <= z <= ub`, `lam, nu >= 0`, and zero multipliers for infinite bounds.
fn check_kkt(p: &Problem, z: &[f64], lam: &[f64], nu: &[f64], ctx: &str) -> Kkt {
    let n = p.n;
    let grad = p.grad(z);
    let mut k = Kkt {
        stat: 0.0,
        comp: 0.0,
        mult_max: 0.0,
    };
    for i in 0..n {
        k.stat = k.stat.max((grad[i] - lam[i] + nu[i]).abs());
        assert!(
            p.lb[i] <= z[i] && z[i] <= p.ub[i],
            "{ctx}: z[{i}] = {} outside [{}, {}]",
            z[i],
            p.lb[i],
            p.ub[i]
        );
        if p.lb[i].is_finite() {
            assert!(lam[i] >= 0.0, "{ctx}: lam[{i}] = {}", lam[i]);
            k.comp = k.comp.max(lam[i] * (z[i] - p.lb[i]));
        } else {
            assert_eq!(lam[i], 0.0, "{ctx}: multiplier of an infinite lower bound");
        }
        if p.ub[i].is_finite() {
            assert!(nu[i] >= 0.0, "{ctx}: nu[{i}] = {}", nu[i]);
            k.comp = k.comp.max(nu[i] * (p.ub[i] - z[i]));
        } else {
            assert_eq!(nu[i], 0.0, "{ctx}: multiplier of an infinite upper bound");
        }
        k.mult_max = k.mult_max.max(lam[i]).max(nu[i]);
    }
    k
}

/// Asserts the KKT bounds implied by a `Solved` exit with tolerance `tol`. The solver stops when
/// `|H z + g - lam + nu|_inf <= tol (1 + |g|_inf)`, every product of a multiplier and its internal
/// slack is `<= tol` and each slack matches `z` to `tol`; then it clips `z` into the box, a move of
/// at most `tol` per component. Hence, recomputed from `z`, `lam`, `nu`:
/// - stationarity `<= tol (1 + |g|_inf) + |H|_inf tol` (the clip changes `H z` by `|H|_inf tol`),
/// - complementarity `lam (z - lb) <= lam s + lam tol <= tol (1 + max multiplier)`,
///
/// each plus 1e-11 for the different summation order here (full instead of packed product:
/// `n eps |H|_inf |z|_inf <= 40 * 2.2e-16 * 100 * 3 ~ 3e-12` for the largest problems).
fn assert_kkt_solved(p: &Problem, k: &Kkt, tol: f64, ctx: &str) {
    let g_max = p.g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let h_norm = (0..p.n)
        .map(|i| (0..p.n).map(|j| p.h_full[i * p.n + j].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let stat_bound = tol * (1.0 + g_max + h_norm) + 1e-11;
    assert!(
        k.stat <= stat_bound,
        "{ctx}: stationarity {k:?} > {stat_bound:e}"
    );
    let comp_bound = tol * (1.0 + k.mult_max) + 1e-11;
    assert!(
        k.comp <= comp_bound,
        "{ctx}: complementarity {k:?} > {comp_bound:e}"
    );
}

/// The natural (projected-gradient) residual `|z - clamp(z - (H z + g), lb, ub)|_inf`: zero exactly
/// at the minimiser, and independent of the multipliers the solver reports.
fn natural_residual(p: &Problem, z: &[f64]) -> f64 {
    let grad = p.grad(z);
    (0..p.n)
        .map(|i| (z[i] - (z[i] - grad[i]).max(p.lb[i]).min(p.ub[i])).abs())
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// 1. Agreement with brute-force active-set enumeration.
// ---------------------------------------------------------------------------------------------

#[test]
fn matches_brute_force_active_set_f64() {
    let mut rng = Rng(0x5EED_0001);
    let settings = IpmSettings {
        tol: 1e-10,
        ..IpmSettings::default()
    };
    let mut n_active = 0usize;
    let mut n_bounds_inf = 0usize;
    let mut worst = 0.0f64;
    let mut min_margin = f64::INFINITY;
    for n in 1..=6 {
        for trial in 0..40 {
            // Half of the problems with some infinite bounds.
            let p = random_problem(&mut rng, n, trial % 2 == 1);
            n_bounds_inf += p.lb.iter().chain(&p.ub).filter(|v| !v.is_finite()).count();
            let (z_ref, viol) = brute_force(&p);
            // The reference is exact up to the rounding of a <= 6x6 elimination (~1e-14).
            assert!(
                viol <= 1e-12,
                "n={n} trial={trial}: reference violation {viol}"
            );
            n_active += (0..n)
                .filter(|&i| z_ref[i] == p.lb[i] || z_ref[i] == p.ub[i])
                .count();

            let (r, z, _, _) = solve_f64(&p, &settings, None);
            let info = r.unwrap_or_else(|e| panic!("n={n} trial={trial}: {e:?}"));
            assert_eq!(info.status, QpStatus::Solved, "n={n} trial={trial}");
            assert!(info.kkt <= settings.tol);
            let err = inf_norm_diff(&z, &z_ref);
            worst = worst.max(err);
            // Fixed bound: the margins of these problems are >= 1e-3 (asserted below), so
            // `agreement_bound` is <= 4e-7 + 1e-9; 1e-6 is the brief's round figure above it. An
            // IPM failure (a wrong active set, a stall) would be O(0.1).
            assert!(
                err <= 1e-6,
                "n={n} trial={trial}: |z_ipm - z_ref| = {err:e}\n z = {z:?}\n ref = {z_ref:?}\n {p:?}"
            );
            // Margin-aware bound (see `agreement_bound`); floor 1e-12: cond(H) * n * eps * |z|
            // with |H^-1| <= 2, |H| <= n^2 + 1.5 <= 37.5 and |z| <= 3: 75 * 6 * 2.2e-16 * 3.
            let m = margin(&p, &z_ref);
            min_margin = min_margin.min(m);
            let bound = agreement_bound(settings.tol, m, 1e-12);
            assert!(
                err <= bound,
                "n={n} trial={trial}: |z_ipm - z_ref| = {err:e} > {bound:e} (margin {m:e})"
            );
        }
    }
    // The test is only meaningful if bounds are active and some are infinite.
    assert!(n_active > 100, "only {n_active} active bounds");
    assert!(n_bounds_inf > 50, "only {n_bounds_inf} infinite bounds");
    // Justifies the fixed 1e-6 above for this (fixed) set of problems.
    assert!(min_margin >= 1e-3, "smallest margin {min_margin:e}");
    println!(
        "f64: worst |z_ipm - z_ref|_inf = {worst:e}, {n_active} active bounds, smallest margin \
         {min_margin:e}"
    );
}

#[test]
fn matches_brute_force_active_set_f32() {
    let mut rng = Rng(0x5EED_0002);
    let settings = IpmSettings::<f32>::default(); // tol 1e-5
    let mut worst = 0.0f64;
    for n in 1..=6 {
        for trial in 0..20 {
            let p = random_problem(&mut rng, n, trial % 2 == 1).rounded_to_f32();
            let (z_ref, viol) = brute_force(&p);
            assert!(
                viol <= 1e-12,
                "n={n} trial={trial}: reference violation {viol}"
            );

            let to32 = |v: &Vec<f64>| v.iter().map(|x| *x as f32).collect::<Vec<f32>>();
            let (h, g, lb, ub) = (to32(&p.h), to32(&p.g), to32(&p.lb), to32(&p.ub));
            let qp = BoxQp {
                n,
                h: &h,
                g: &g,
                lb: &lb,
                ub: &ub,
            };
            let mut buf = vec![0.0f32; ipm_work_len(n)];
            let mut w = IpmWork::from_slice(n, &mut buf).unwrap();
            let info = solve_box_qp(&qp, &mut w, &settings, false)
                .unwrap_or_else(|e| panic!("n={n} trial={trial}: {e:?}"));
            assert_eq!(info.status, QpStatus::Solved, "n={n} trial={trial}");
            let z: Vec<f64> = w.z.iter().map(|v| *v as f64).collect();
            let err = inf_norm_diff(&z, &z_ref);
            worst = worst.max(err);
            // tol = 1e-5 and margins down to ~1e-3 allow errors of several 1e-3 (the bound
            // below); floor 2e-4 is the worst-case f32 rounding level, cond(H) * n * eps32 * |z|
            // ~ 75 * 6 * 1.2e-7 * 3. Also a fixed cap: a wrong active set would be O(0.1).
            let m = margin(&p, &z_ref);
            let bound = agreement_bound(settings.tol as f64, m, 2e-4);
            assert!(
                err <= bound && err <= 1e-2,
                "n={n} trial={trial}: |z_ipm - z_ref| = {err:e} > {bound:e} (margin {m:e})\n z = {z:?}\n ref = {z_ref:?}"
            );
        }
    }
    println!("f32: worst |z_ipm - z_ref|_inf = {worst:e}");
}

#[test]
fn unconstrained_equals_newton_solution() {
    let mut rng = Rng(0x5EED_0003);
    for n in [1usize, 3, 8, 20] {
        let mut p = random_problem(&mut rng, n, false);
        p.lb = vec![f64::NEG_INFINITY; n];
        p.ub = vec![f64::INFINITY; n];
        let z_ref = unconstrained_minimiser(&p);
        let (r, z, lam, nu) = solve_f64(&p, &IpmSettings::default(), None);
        let info = r.unwrap();
        assert_eq!(info.status, QpStatus::Solved);
        // Without bounds the method is Newton's on a quadratic: one exact step.
        assert_eq!(info.iterations, 1, "n={n}");
        assert!(lam.iter().chain(&nu).all(|v| *v == 0.0));
        // Two backward-stable solves of an SPD system with |H^-1| <= 2 and |H| <= n + 1.5 agree to
        // about cond * n * eps * |z| <= 1e-12 for these sizes.
        let scale = 1.0 + z_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = inf_norm_diff(&z, &z_ref);
        assert!(err <= 1e-12 * scale, "n={n}: {err:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 2. KKT residual on larger problems.
// ---------------------------------------------------------------------------------------------

#[test]
fn kkt_residual_below_tolerance_on_larger_problems() {
    let mut rng = Rng(0x5EED_0004);
    let settings = IpmSettings::<f64>::default(); // tol 1e-8
    for &(n, count) in &[(40usize, 6usize), (8, 30)] {
        for trial in 0..count {
            let p = random_problem(&mut rng, n, trial % 3 == 2);
            let (r, z, lam, nu) = solve_f64(&p, &settings, None);
            let ctx = format!("n={n} trial={trial}");
            let info = r.unwrap_or_else(|e| panic!("{ctx}: {e:?}"));
            assert_eq!(info.status, QpStatus::Solved, "{ctx}");
            assert!(info.kkt <= settings.tol, "{ctx}: kkt {}", info.kkt);
            assert!(info.iterations <= settings.max_iter);
            let k = check_kkt(&p, &z, &lam, &nu, &ctx);
            assert_kkt_solved(&p, &k, settings.tol, &ctx);
            // Independent of the multipliers' accuracy: with grad = lam - nu + r, a component of
            // the natural residual is at most min(z - lb, lam) + |r| (or the same on the upper
            // side), and lam (z - lb) <= tol (1 + lam) makes the minimum <= sqrt(2 tol).
            let nat = natural_residual(&p, &z);
            let nat_bound = (2.0 * settings.tol).sqrt() + k.stat + 1e-12;
            assert!(nat <= nat_bound, "{ctx}: natural residual {nat:e}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Warm starting.
// ---------------------------------------------------------------------------------------------

#[test]
fn warm_start_from_nearby_solution() {
    let mut rng = Rng(0x5EED_0005);
    let settings = IpmSettings::<f64>::default();
    let (mut cold_total, mut warm_total) = (0usize, 0usize);
    let mut worst_diff = 0.0f64;
    for &n in &[8usize, 40] {
        for trial in 0..6 {
            let p = random_problem(&mut rng, n, trial % 2 == 1);
            let (r, z_prev, _, _) = solve_f64(&p, &settings, None);
            assert_eq!(r.unwrap().status, QpStatus::Solved);
            // A nearby problem: g perturbed by 1 % of its range.
            let mut q = p.clone();
            for v in q.g.iter_mut() {
                *v += rng.range(-0.03, 0.03);
            }
            let (rc, zc, lc, nc) = solve_f64(&q, &settings, None);
            let (rw, zw, lw, nw) = solve_f64(&q, &settings, Some(&z_prev));
            let (cold, warm) = (rc.unwrap(), rw.unwrap());
            let ctx = format!("n={n} trial={trial}");
            println!(
                "{ctx}: cold {} iterations (kkt {:e}), warm {} iterations (kkt {:e})",
                cold.iterations, cold.kkt, warm.iterations, warm.kkt
            );
            assert_eq!(cold.status, QpStatus::Solved, "{ctx}");
            assert_eq!(warm.status, QpStatus::Solved, "{ctx}");
            assert!(cold.kkt <= settings.tol && warm.kkt <= settings.tol);
            assert_kkt_solved(&q, &check_kkt(&q, &zc, &lc, &nc, &ctx), settings.tol, &ctx);
            assert_kkt_solved(&q, &check_kkt(&q, &zw, &lw, &nw, &ctx), settings.tol, &ctx);
            // The warm start only sets z (the multipliers are re-initialised from the gradient
            // and z is pushed 5 % of the box width inside), so it is not guaranteed to save
            // iterations on every problem: allow a margin of 2 here, and require a saving on
            // aggregate below.
            assert!(
                warm.iterations <= cold.iterations + 2,
                "{ctx}: warm {} vs cold {}",
                warm.iterations,
                cold.iterations
            );
            // Same unique minimiser: each solve is within ~agreement_bound(1e-8, margin) of it, so
            // two solves differ by <= 2 * 4e-8 / margin + 2e-7: 1e-5 holds for margins down to
            // ~1e-2 (measured difference ~2e-7; a wrong active set would be O(0.1)).
            let diff = inf_norm_diff(&zc, &zw);
            worst_diff = worst_diff.max(diff);
            assert!(diff <= 1e-5, "{ctx}: |z_cold - z_warm| = {diff:e}");
            cold_total += cold.iterations;
            warm_total += warm.iterations;
        }
    }
    println!(
        "total iterations: cold {cold_total}, warm {warm_total}; |z_cold - z_warm| <= {worst_diff:e}"
    );
    assert!(
        warm_total < cold_total,
        "warm {warm_total} vs cold {cold_total}"
    );
}

#[test]
fn warm_start_at_interior_unconstrained_optimum() {
    let mut rng = Rng(0x5EED_0006);
    let settings = IpmSettings::<f64>::default();
    for &n in &[1usize, 5, 40] {
        let mut p = random_problem(&mut rng, n, false);
        let z_star = unconstrained_minimiser(&p);
        // A box with the unconstrained optimum well inside: [z* - 2 - r, z* + 1 + r]; some
        // bounds one-sided.
        for i in 0..n {
            p.lb[i] = z_star[i] - 2.0 - rng.unit();
            p.ub[i] = z_star[i] + 1.0 + rng.unit();
        }
        if n > 1 {
            p.lb[0] = f64::NEG_INFINITY;
            p.ub[1] = f64::INFINITY;
        }
        let (rc, _, _, _) = solve_f64(&p, &settings, None);
        let (rw, zw, lw, nw) = solve_f64(&p, &settings, Some(&z_star));
        let (cold, warm) = (rc.unwrap(), rw.unwrap());
        println!(
            "n={n}: cold {} iterations, warm {} iterations (kkt {:e})",
            cold.iterations, warm.iterations, warm.kkt
        );
        assert_eq!(warm.status, QpStatus::Solved, "n={n}");
        assert!(warm.kkt <= settings.tol);
        let k = check_kkt(&p, &zw, &lw, &nw, "warm interior");
        assert_kkt_solved(&p, &k, settings.tol, "warm interior");
        // The start is the solution, so the warm start may not need more than the cold one.
        assert!(warm.iterations <= cold.iterations, "n={n}");
        // Inactive bounds at distance >= 1 with products <= 1e-8: multipliers <= 1e-8, so z moves
        // at most |H^-1| * 2e-8 = 4e-8 from z*.
        let err = inf_norm_diff(&zw, &z_star);
        assert!(err <= 1e-7, "n={n}: |z - z*| = {err:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Error paths.
// ---------------------------------------------------------------------------------------------

fn small_problem() -> Problem {
    // H = [[2, 0.5], [0.5, 1]], g = [-4, 1], box [-1, 1]^2: the unconstrained minimiser
    // (2.571..., -2.285...) is outside the box, so both bounds end up active.
    let h_full = vec![2.0, 0.5, 0.5, 1.0];
    Problem {
        n: 2,
        h: vec![2.0, 0.5, 1.0],
        h_full,
        g: vec![-4.0, 1.0],
        lb: vec![-1.0, -1.0],
        ub: vec![1.0, 1.0],
    }
}

#[test]
fn small_problem_solution_is_the_corner() {
    // Sanity check of `small_problem` itself against the enumeration: z = (1, -1).
    let p = small_problem();
    let (z_ref, viol) = brute_force(&p);
    assert_eq!(z_ref, vec![1.0, -1.0]);
    assert!(viol <= 0.0);
    let (r, z, _, _) = solve_f64(&p, &IpmSettings::default(), None);
    assert_eq!(r.unwrap().status, QpStatus::Solved);
    // Multipliers at the corner: lam/nu = |H z + g| = (2.5, 0.5); slacks <= 1e-8 / 0.5.
    assert!(inf_norm_diff(&z, &z_ref) <= 1e-7, "{z:?}");
}

#[test]
fn non_finite_data_is_rejected() {
    let base = small_problem();
    let settings = IpmSettings::default();
    let mut p = base.clone();
    p.g[1] = f64::NAN;
    assert_eq!(
        solve_f64(&p, &settings, None).0,
        Err(QpError::NonFiniteData)
    );
    let mut p = base.clone();
    p.g[0] = f64::INFINITY;
    assert_eq!(
        solve_f64(&p, &settings, None).0,
        Err(QpError::NonFiniteData)
    );
    let mut p = base.clone();
    p.lb[0] = f64::NAN;
    assert_eq!(
        solve_f64(&p, &settings, None).0,
        Err(QpError::NonFiniteData)
    );
    let mut p = base.clone();
    p.ub[1] = f64::NAN;
    assert_eq!(
        solve_f64(&p, &settings, None).0,
        Err(QpError::NonFiniteData)
    );
    let mut p = base.clone();
    p.h[1] = f64::NAN;
    assert_eq!(
        solve_f64(&p, &settings, None).0,
        Err(QpError::NonFiniteData)
    );
    // Infinite bounds are not an error.
    let mut p = base;
    p.lb[0] = f64::NEG_INFINITY;
    p.ub[1] = f64::INFINITY;
    assert!(solve_f64(&p, &settings, None).0.is_ok());
}

#[test]
fn empty_box_is_rejected() {
    let settings = IpmSettings::default();
    let mut p = small_problem();
    p.lb[1] = 1.0; // lb == ub
    assert_eq!(solve_f64(&p, &settings, None).0, Err(QpError::EmptyBox));
    let mut p = small_problem();
    p.lb[0] = 2.0; // lb > ub
    assert_eq!(solve_f64(&p, &settings, None).0, Err(QpError::EmptyBox));
    let mut p = small_problem();
    p.lb[0] = f64::INFINITY; // +inf lower bound: no interior either
    assert_eq!(solve_f64(&p, &settings, None).0, Err(QpError::EmptyBox));
}

#[test]
fn short_buffers_are_rejected() {
    let p = small_problem();
    let settings = IpmSettings::default();
    // One number short of ipm_work_len(2).
    let mut short = vec![0.0f64; ipm_work_len(2) - 1];
    assert_eq!(
        IpmWork::from_slice(2, &mut short).err(),
        Some(QpError::Dimension)
    );
    // A work space for fewer variables than the problem has.
    let mut buf = vec![0.0f64; ipm_work_len(1)];
    let mut w = IpmWork::from_slice(1, &mut buf).unwrap();
    assert_eq!(
        solve_box_qp(&p.qp(), &mut w, &settings, false),
        Err(QpError::Dimension)
    );
    // Problem slices shorter than n.
    let mut buf = vec![0.0f64; ipm_work_len(2)];
    let mut w = IpmWork::from_slice(2, &mut buf).unwrap();
    let short_h = BoxQp {
        h: &p.h[..2],
        ..p.qp()
    };
    assert_eq!(
        solve_box_qp(&short_h, &mut w, &settings, false),
        Err(QpError::Dimension)
    );
    let short_g = BoxQp {
        g: &p.g[..1],
        ..p.qp()
    };
    assert_eq!(
        solve_box_qp(&short_g, &mut w, &settings, false),
        Err(QpError::Dimension)
    );
    let short_ub = BoxQp {
        ub: &p.ub[..1],
        ..p.qp()
    };
    assert_eq!(
        solve_box_qp(&short_ub, &mut w, &settings, false),
        Err(QpError::Dimension)
    );
    // A longer buffer is fine.
    let mut long = vec![0.0f64; ipm_work_len(2) + 5];
    let mut w = IpmWork::from_slice(2, &mut long).unwrap();
    assert!(solve_box_qp(&p.qp(), &mut w, &settings, false).is_ok());
}

#[test]
fn indefinite_hessian_fails_to_factorise() {
    // [[1, 2], [2, 1]] has eigenvalues 3 and -1; with the box [-100, 100]^2 the barrier diagonal
    // (~1e-4) cannot make it definite.
    let p = Problem {
        n: 2,
        h_full: vec![1.0, 2.0, 2.0, 1.0],
        h: vec![1.0, 2.0, 1.0],
        g: vec![0.5, -0.25],
        lb: vec![-100.0; 2],
        ub: vec![100.0; 2],
    };
    assert_eq!(
        solve_f64(&p, &IpmSettings::default(), None).0,
        Err(QpError::Factorisation)
    );
    // Same without bounds (no barrier at all).
    let p = Problem {
        lb: vec![f64::NEG_INFINITY; 2],
        ub: vec![f64::INFINITY; 2],
        ..p
    };
    assert_eq!(
        solve_f64(&p, &IpmSettings::default(), None).0,
        Err(QpError::Factorisation)
    );
}

#[test]
fn invalid_settings_are_rejected() {
    let p = small_problem();
    let d = IpmSettings::<f64>::default();
    assert_eq!(d.validate(), Ok(()));
    let bad = [
        IpmSettings { tol: 0.0, ..d },
        IpmSettings { tol: -1e-8, ..d },
        IpmSettings { tol: f64::NAN, ..d },
        IpmSettings {
            tol: f64::INFINITY,
            ..d
        },
        IpmSettings { max_iter: 0, ..d },
        IpmSettings { tau: 0.0, ..d },
        IpmSettings { tau: 1.0, ..d },
    ];
    for s in &bad {
        assert_eq!(s.validate(), Err(QpError::InvalidSettings), "{s:?}");
        assert_eq!(
            solve_f64(&p, s, None).0,
            Err(QpError::InvalidSettings),
            "{s:?}"
        );
    }
}

#[test]
fn iteration_limit_returns_strictly_feasible_iterate() {
    let p = small_problem();
    let full = solve_f64(&p, &IpmSettings::default(), None).0.unwrap();
    // The corner solution needs several iterations from the centre of the box.
    assert!(full.iterations > 1, "{full:?}");
    let settings = IpmSettings {
        max_iter: 1,
        ..IpmSettings::default()
    };
    let (r, z, lam, nu) = solve_f64(&p, &settings, None);
    let info = r.unwrap();
    assert_eq!(info.status, QpStatus::MaxIterations);
    assert_eq!(info.iterations, 1);
    assert!(info.kkt > settings.tol);
    for i in 0..p.n {
        assert!(p.lb[i] < z[i] && z[i] < p.ub[i], "z = {z:?}");
        assert!(lam[i] > 0.0 && nu[i] > 0.0);
    }
    // The reported residual is the documented one of the returned iterate,
    // max(|H z + g - lam + nu|_inf / (1 + |g|_inf), products, slack residuals): the internal
    // slacks equal z - lb, ub - z to rounding (~1e-16 on O(1) numbers), so recomputing it from z
    // agrees to 1e-14.
    let k = check_kkt(&p, &z, &lam, &nu, "max_iter 1");
    let g_max = p.g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let res = (k.stat / (1.0 + g_max)).max(k.comp);
    assert_close(info.kkt, res, 1e-14, "the reported KKT residual");
}

// ---------------------------------------------------------------------------------------------
// Known failure: a Mehrotra cycle.
// ---------------------------------------------------------------------------------------------

/// H = [[0.7, -0.2], [-0.2, 1]], g = (2, -2), z0 <= -0.1 (no lower bound), 0.5 <= z1 <= 2.5. The
/// unconstrained minimiser z* = -H^-1 g = (-1.6, 1) / 0.66 = (-2.4242..., 1.5151...) is inside the
/// box (margin ~0.98), so it is the solution.
fn cycling_problem(lb0: f64) -> (Problem, [f64; 2]) {
    let p = Problem {
        n: 2,
        h_full: vec![0.7, -0.2, -0.2, 1.0],
        h: vec![0.7, -0.2, 1.0],
        g: vec![2.0, -2.0],
        lb: vec![lb0, 0.5],
        ub: vec![-0.1, 2.5],
    };
    (p, [-1.6 / 0.66, 1.0 / 0.66])
}

#[test]
fn interior_solution_with_two_sided_bounds_converges() {
    // Control for the ignored test below: the same problem with a finite (inactive) lower bound
    // on z0 converges in a few iterations.
    let (p, z_star) = cycling_problem(-100.0);
    let (r, z, _, _) = solve_f64(&p, &IpmSettings::default(), None);
    let info = r.unwrap();
    assert_eq!(info.status, QpStatus::Solved, "{info:?}");
    // Margin >= 0.98 (distance of z1 to its upper bound): agreement_bound(1e-8, 0.98, 1e-14).
    let err = inf_norm_diff(&z, &z_star);
    assert!(err <= agreement_bound(1e-8, 0.98, 1e-14), "{err:e}");
}

// BUG (library, qp.rs): the unsafeguarded Mehrotra corrector enters a 4-cycle on this problem.
// With default settings (f64 and f32) the solve returns Ok(MaxIterations) after 50 iterations with
// kkt ~1.74 and z ~ (-2.244, 2.440) instead of z* = (-2.4242, 1.5152): mu alternates between about
// 0.56 and 1.7 forever (sigma ~0.77, 0.08, 0.69, 0.04; steps ~0.27, 0.65, 0.43, 0.70). Dropping
// the second-order term ds_aff * dlam_aff from the corrector targets makes it converge in 7
// iterations; giving z0 a finite lower bound (-100) makes it converge in 8. Random problems with
// some infinite bounds hit this about once in 400 to 1000 (n = 2..6, f64 and f32).
#[test]

fn interior_solution_with_one_sided_bound_converges() {
    let (p, z_star) = cycling_problem(f64::NEG_INFINITY);
    let (r, z, _, _) = solve_f64(&p, &IpmSettings::default(), None);
    let info = r.unwrap();
    assert_eq!(info.status, QpStatus::Solved, "f64: {info:?}, z = {z:?}");
    let err = inf_norm_diff(&z, &z_star);
    assert!(err <= agreement_bound(1e-8, 0.98, 1e-14), "f64: {err:e}");

    let to32 = |v: &Vec<f64>| v.iter().map(|x| *x as f32).collect::<Vec<f32>>();
    let (h, g, lb, ub) = (to32(&p.h), to32(&p.g), to32(&p.lb), to32(&p.ub));
    let qp = BoxQp {
        n: 2,
        h: &h,
        g: &g,
        lb: &lb,
        ub: &ub,
    };
    let mut buf = vec![0.0f32; ipm_work_len(2)];
    let mut w = IpmWork::from_slice(2, &mut buf).unwrap();
    let info = solve_box_qp(&qp, &mut w, &IpmSettings::default(), false).unwrap();
    assert_eq!(
        info.status,
        QpStatus::Solved,
        "f32: {info:?}, z = {:?}",
        w.z
    );
    let z: Vec<f64> = w.z.iter().map(|v| *v as f64).collect();
    // f32: tol 1e-5 and the f32 rounding floor (see the f32 agreement test).
    let err = inf_norm_diff(&z, &z_star);
    assert!(err <= agreement_bound(1e-5, 0.98, 2e-4), "f32: {err:e}");
}

#[test]
fn many_random_problems_with_one_sided_bounds_all_solve() {
    // A stress run over the class of the cycling problem above (some bounds infinite): every
    // problem must be solved to tolerance, and the iteration count stays small.
    let mut rng = Rng(0x5EED_0042);
    let settings = IpmSettings {
        tol: 1e-9,
        ..IpmSettings::default()
    };
    let mut worst_iters = 0;
    for trial in 0..3000 {
        let n = 2 + trial % 5;
        let p = random_problem(&mut rng, n, true);
        let (r, z, _, _) = solve_f64(&p, &settings, None);
        let info = r.unwrap_or_else(|e| panic!("trial {trial}: {e:?}"));
        assert_eq!(
            info.status,
            QpStatus::Solved,
            "trial {trial}: {info:?}\n{p:?}\n z = {z:?}"
        );
        worst_iters = worst_iters.max(info.iterations);
    }
    // Mehrotra's method needs O(10) iterations on such small problems; 30 would mean a stall.
    assert!(worst_iters <= 30, "worst iteration count {worst_iters}");
}
