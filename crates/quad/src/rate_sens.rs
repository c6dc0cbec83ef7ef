//! A structure-exploiting explicit Runge-Kutta integrator for the [`RateModel`].
//!
//! The generic [`nanompc_ocp::Erk`] obtains `A = dF/dx` and `B = dF/du` by propagating dual
//! numbers with all 14 directions through every stage. For the rate model most of those
//! derivatives are known in advance:
//!
//! - nothing depends on the initial position: `dp/dp0 = I`, `dq/dp0 = dv/dp0 = 0`;
//! - the velocity enters only `p' = v`: `dv/dv0 = I`, `dp/dv0 = tau I` (tau the elapsed time),
//!   `dq/dv0 = 0`;
//! - the attitude does not depend on the thrust: `dq/dT = 0`.
//!
//! What remains are the derivatives of all ten states with respect to eight directions
//! `c = [q0 (4), T, w (3)]`, a `10 x 8` matrix `S`, and the stage derivatives follow from the
//! model's sparse Jacobian by hand:
//! ```text
//!   dp'/dc = S_v
//!   dq'/dc = 0.5 Omega(w) S_q + 0.5 Xi(q) E_w
//!   dv'/dc = (T / m) G(q) S_q + (R(q) e_z / m) E_T
//! ```
//! with `G = d(R(q) e_z)/dq`. The arithmetic is the same explicit Runge-Kutta scheme as the
//! generic integrator, so the results agree with it to rounding (tested), at about a third of the
//! work.

use crate::rate_model::{NU, NX, RateModel, RateParams};
use nanompc_ocp::{AnyErk, Integrator, Model, Real};

/// Number of tracked sensitivity directions: `[q0 (4), T, w (3)]`.
const NC: usize = 8;

/// Explicit Runge-Kutta (1 to 4 stages) for the rate model with structure-exploiting
/// sensitivities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateErk<T> {
    a: [[T; 4]; 4],
    b: [T; 4],
    stages: usize,
    steps: usize,
    /// Steps of the sensitivity integration (`steps` unless [`RateErk::with_sens_steps`]).
    sens_steps: usize,
}

impl<T: Real> RateErk<T> {
    /// The method with `stages` stages (1 Euler, 2 midpoint, 3 Kutta, 4 classic RK4) and `steps`
    /// steps per interval; `None` outside 1..=4 stages or for zero steps.
    pub fn with_stages(stages: usize, steps: usize) -> Option<Self> {
        let any = AnyErk::<T>::with_stages(stages, steps)?;
        let mut s = Self {
            a: [[T::ZERO; 4]; 4],
            b: [T::ZERO; 4],
            stages,
            steps,
            sens_steps: steps,
        };
        macro_rules! copy {
            ($e:expr) => {{
                for i in 0..stages {
                    s.b[i] = $e.tableau.b[i];
                    for j in 0..stages {
                        s.a[i][j] = $e.tableau.a[i][j];
                    }
                }
            }};
        }
        match any {
            AnyErk::Euler(e) => copy!(e),
            AnyErk::Midpoint(e) => copy!(e),
            AnyErk::Rk3(e) => copy!(e),
            AnyErk::Rk4(e) => copy!(e),
            _ => return None,
        }
        Some(s)
    }

    /// Number of stages.
    pub fn stages(&self) -> usize {
        self.stages
    }

    /// Steps per interval.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The Jacobians `A`, `B` from `sens_steps` steps of the same method, the state (and so the
    /// multiple-shooting gaps) still from [`RateErk::steps`]: an inexact-Jacobian RTI whose
    /// gaps are exact (its fixed points satisfy the dynamics exactly; the step direction, and
    /// so the optimality of the fixed point, carries the Jacobians' truncation error). `None`
    /// for zero steps or more than `steps`. The default is `steps`: exact sensitivities.
    pub fn with_sens_steps(mut self, sens_steps: usize) -> Option<Self> {
        if sens_steps == 0 || sens_steps > self.steps {
            return None;
        }
        self.sens_steps = sens_steps;
        Some(self)
    }

    /// Steps of the sensitivity integration per interval.
    pub fn sens_steps(&self) -> usize {
        self.sens_steps
    }
}

/// State derivative `f` and its derivative `fs` along the eight tracked directions, for a state
/// `x` with sensitivities `s` (rows: states, columns: `[q0, T, w]`). Out of line on
/// microcontrollers: one copy for the stages of both Runge-Kutta paths (flash).
#[cfg_attr(any(target_arch = "arm", target_arch = "riscv32"), inline(never))]
#[cfg_attr(not(any(target_arch = "arm", target_arch = "riscv32")), inline(always))]
fn eval<T: Real>(
    x: &[T; NX],
    s: &[[T; NC]; NX],
    u: &[T; NU],
    p: &RateParams<T>,
    f: &mut [T; NX],
    fs: &mut [[T; NC]; NX],
) {
    RateModel.dynamics(x, u, p, f);
    let half = T::of(0.5);
    let two = T::of(2.0);
    let (qw, qx, qy, qz) = (x[3], x[4], x[5], x[6]);
    let (wx, wy, wz) = (u[1], u[2], u[3]);
    let inv_m = T::ONE / p.mass_kg;
    let t_m = u[0] * inv_m;
    // p' = v.
    fs[0] = s[7];
    fs[1] = s[8];
    fs[2] = s[9];
    // q' = 0.5 Omega(w) q: rows of 0.5 Omega times S_q.
    let (hx, hy, hz) = (wx * half, wy * half, wz * half);
    let (s3, s4, s5, s6) = (&s[3], &s[4], &s[5], &s[6]);
    for c in 0..NC {
        fs[3][c] = (-hz).mul_add(s6[c], (-hy).mul_add(s5[c], -(hx * s4[c])));
        fs[4][c] = (-hy).mul_add(s6[c], hz.mul_add(s5[c], hx * s3[c]));
        fs[5][c] = hx.mul_add(s6[c], (-hz).mul_add(s4[c], hy * s3[c]));
        fs[6][c] = (-hx).mul_add(s5[c], hy.mul_add(s4[c], hz * s3[c]));
    }
    // + 0.5 Xi(q) on the rate directions (columns 5, 6, 7 = wx, wy, wz), added to the rows'
    // [T, w] halves as whole four-lane vectors.
    let (gw, gx, gy, gz) = (qw * half, qx * half, qy * half, qz * half);
    let z = T::ZERO;
    let xi = [
        [z, -gx, -gy, -gz],
        [z, gw, -gz, gy],
        [z, gz, gw, -gx],
        [z, -gy, gx, gw],
    ];
    for (r, xr) in xi.iter().enumerate() {
        for c in 0..4 {
            fs[3 + r][4 + c] += xr[c];
        }
    }
    // v' = (T/m) R(q) e_z - g e_z: (T/m) G(q) S_q, G = 2 [[qy, qz, qw, qx], [-qx, -qw, qz, qy],
    // [0, -2 qx, -2 qy, 0]].
    let k = t_m * two;
    let (a0, a1, a2, a3) = (qy * k, qz * k, qw * k, qx * k);
    let (b0, b1, b2, b3) = (-(qx * k), -(qw * k), qz * k, qy * k);
    let (c1, c2) = (-(qx * k) * two, -(qy * k) * two);
    for c in 0..NC {
        fs[7][c] = a3.mul_add(s6[c], a2.mul_add(s5[c], a1.mul_add(s4[c], a0 * s3[c])));
        fs[8][c] = b3.mul_add(s6[c], b2.mul_add(s5[c], b1.mul_add(s4[c], b0 * s3[c])));
        fs[9][c] = c2.mul_add(s5[c], c1 * s4[c]);
    }
    // + R(q) e_z / m on the thrust direction (column 4).
    let thrust = [
        (qw * qy + qx * qz) * two * inv_m,
        (qy * qz - qw * qx) * two * inv_m,
        (T::ONE - (qx * qx + qy * qy) * two) * inv_m,
    ];
    for (r, tr) in thrust.iter().enumerate() {
        let add = [*tr, z, z, z];
        for c in 0..4 {
            fs[7 + r][4 + c] += add[c];
        }
    }
}

/// [`eval`] returning the derivatives by value.
#[cfg(not(any(target_arch = "arm", target_arch = "riscv32")))]
#[inline(always)]
fn eval_val<T: Real>(
    x: &[T; NX],
    s: &[[T; NC]; NX],
    u: &[T; NU],
    p: &RateParams<T>,
) -> ([T; NX], [[T; NC]; NX]) {
    let mut f = [T::ZERO; NX];
    let mut fs = [[T::ZERO; NC]; NX];
    eval(x, s, u, p, &mut f, &mut fs);
    (f, fs)
}

/// `x + h k` and `S + h K` in one pass, for a stage input: [`eval`] never reads the position
/// rows of `S`, so they are left zero.
#[inline(always)]
fn axpy_state<T: Real>(
    x: &[T; NX],
    s: &[[T; NC]; NX],
    h: T,
    k: &[T; NX],
    ks: &[[T; NC]; NX],
) -> ([T; NX], [[T; NC]; NX]) {
    (
        core::array::from_fn(|r| h.mul_add(k[r], x[r])),
        core::array::from_fn(|r| {
            if r < 3 {
                [T::ZERO; NC]
            } else {
                core::array::from_fn(|c| h.mul_add(ks[r][c], s[r][c]))
            }
        }),
    )
}

/// `acc += w k`, `accs += w ks`.
#[cfg(any(target_arch = "arm", target_arch = "riscv32"))]
#[inline(always)]
fn accumulate<T: Real>(
    acc: &mut [T; NX],
    accs: &mut [[T; NC]; NX],
    w: T,
    k: &[T; NX],
    ks: &[[T; NC]; NX],
) {
    for r in 0..NX {
        acc[r] = w.mul_add(k[r], acc[r]);
        for c in 0..NC {
            accs[r][c] = w.mul_add(ks[r][c], accs[r][c]);
        }
    }
}

impl<T: Real> RateErk<T> {
    /// Whether the tableau is the classic RK4 (then a fused, allocation-free step is used).
    fn is_classic_rk4(&self) -> bool {
        let rk4 = nanompc_ocp::ButcherTableau::<T, 4>::rk4();
        self.stages == 4 && self.a == rk4.a && self.b == rk4.b
    }

    /// One classic RK4 step on the state and its sensitivities, keeping a running weighted sum
    /// of the stage derivatives in two alternating stage buffers, so that at most two stages'
    /// derivatives are live (this bounds the stack on microcontrollers). Same arithmetic, in the
    /// same order, as the host variant below: the results are bit-identical.
    #[cfg(any(target_arch = "arm", target_arch = "riscv32"))]
    #[inline(always)]
    fn rk4_step(xs: &mut [T; NX], ss: &mut [[T; NC]; NX], u: &[T; NU], p: &RateParams<T>, h: T) {
        let half = h * T::of(0.5);
        let (h6, h3) = (h * T::of(1.0 / 6.0), h * T::of(1.0 / 3.0));
        // Two stage buffers used in turn: stage i reads stage i-1's derivatives and writes its own.
        let mut kb = [[T::ZERO; NX]; 2];
        let mut ksb = [[[T::ZERO; NC]; NX]; 2];
        {
            let (k0, ks0) = (&mut kb[0], &mut ksb[0]);
            eval(xs, ss, u, p, k0, ks0);
        }
        let mut acc: [T; NX] = core::array::from_fn(|r| h6 * kb[0][r]);
        let mut accs: [[T; NC]; NX] =
            core::array::from_fn(|r| core::array::from_fn(|c| h6 * ksb[0][r][c]));
        let mut cur = 0;
        // Stages 2 to 4: input x + c_i h k_{i-1}, weight b_i h.
        for (ci, wi) in [(half, h3), (half, h3), (h, h6)] {
            let (xi, si) = axpy_state(xs, ss, ci, &kb[cur], &ksb[cur]);
            let nxt = 1 - cur;
            let (kn, ksn) = (&mut kb[nxt], &mut ksb[nxt]);
            eval(&xi, &si, u, p, kn, ksn);
            accumulate(&mut acc, &mut accs, wi, &kb[nxt], &ksb[nxt]);
            cur = nxt;
        }
        for r in 0..NX {
            xs[r] += acc[r];
            for c in 0..NC {
                ss[r][c] += accs[r][c];
            }
        }
    }

    /// One classic RK4 step on the state and its sensitivities, all four stages' derivatives
    /// live and summed in one pass (fastest where stack is plentiful).
    #[cfg(not(any(target_arch = "arm", target_arch = "riscv32")))]
    #[inline(always)]
    fn rk4_step(xs: &mut [T; NX], ss: &mut [[T; NC]; NX], u: &[T; NU], p: &RateParams<T>, h: T) {
        let half = h * T::of(0.5);
        let (h6, h3) = (h * T::of(1.0 / 6.0), h * T::of(1.0 / 3.0));
        let (k1, s1) = eval_val(xs, ss, u, p);
        let (x2, t2) = axpy_state(xs, ss, half, &k1, &s1);
        let (k2, s2) = eval_val(&x2, &t2, u, p);
        let (x3, t3) = axpy_state(xs, ss, half, &k2, &s2);
        let (k3, s3) = eval_val(&x3, &t3, u, p);
        let (x4, t4) = axpy_state(xs, ss, h, &k3, &s3);
        let (k4, s4) = eval_val(&x4, &t4, u, p);
        // ((h6 k1 + h3 k2) + h3 k3) + h6 k4, the order of the microcontroller's running sum.
        let sum = |a: T, b: T, c: T, d: T| h6.mul_add(d, h3.mul_add(c, h3.mul_add(b, h6 * a)));
        for r in 0..NX {
            xs[r] += sum(k1[r], k2[r], k3[r], k4[r]);
            for c in 0..NC {
                ss[r][c] += sum(s1[r][c], s2[r][c], s3[r][c], s4[r][c]);
            }
        }
    }
}

impl<T: Real> Integrator<T, RateModel, NX, NU> for RateErk<T> {
    fn simulate(
        &self,
        m: &RateModel,
        p: &RateParams<T>,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
    ) -> [T; NX] {
        let hs = h / T::from_usize(self.steps.max(1));
        let mut xs = *x;
        for _ in 0..self.steps.max(1) {
            let mut k = [[T::ZERO; NX]; 4];
            for i in 0..self.stages {
                let mut xi = xs;
                for j in 0..i {
                    let ha = hs * self.a[i][j];
                    if ha != T::ZERO {
                        for r in 0..NX {
                            xi[r] += ha * k[j][r];
                        }
                    }
                }
                m.dynamics(&xi, u, p, &mut k[i]);
            }
            for i in 0..self.stages {
                let hb = hs * self.b[i];
                for r in 0..NX {
                    xs[r] += hb * k[i][r];
                }
            }
        }
        xs
    }

    // Out of line on microcontrollers: inlined, its 3 KB frame adds to `prepare`'s own and to
    // the Riccati factorisation's below it on the app task's deepest path (`cargo xtask
    // firmware`'s stack check).
    #[cfg_attr(any(target_arch = "arm", target_arch = "riscv32"), inline(never))]
    fn simulate_sens(
        &self,
        m: &RateModel,
        p: &RateParams<T>,
        x: &[T; NX],
        u: &[T; NU],
        h: T,
        a: &mut [[T; NX]; NX],
        b: &mut [[T; NU]; NX],
    ) -> [T; NX] {
        // Fewer steps for the Jacobians (`with_sens_steps`): the state from every step.
        let fine = (self.sens_steps < self.steps).then(|| self.simulate(m, p, x, u, h));
        let steps = self.sens_steps.max(1);
        let hs = h / T::from_usize(steps);
        let mut xs = *x;
        let mut ss = [[T::ZERO; NC]; NX];
        for i in 0..4 {
            ss[3 + i][i] = T::ONE;
        }
        if self.is_classic_rk4() {
            for _ in 0..steps {
                Self::rk4_step(&mut xs, &mut ss, u, p, hs);
            }
            return fine.unwrap_or(assemble(xs, &ss, h, a, b));
        }
        let mut k = [[T::ZERO; NX]; 4];
        let mut ks = [[[T::ZERO; NC]; NX]; 4];
        for _ in 0..steps {
            for i in 0..self.stages {
                // Stage input x + h sum_j a_ij k_j (and the same for S), formed in one pass from
                // the first non-zero coefficient, without copying x and S first.
                let first = (0..i).find(|&j| self.a[i][j] != T::ZERO);
                match first {
                    None => eval(&xs, &ss, u, p, &mut k[i], &mut ks[i]),
                    Some(j0) => {
                        let ha0 = hs * self.a[i][j0];
                        let mut xi: [T; NX] = core::array::from_fn(|r| xs[r] + ha0 * k[j0][r]);
                        let mut si: [[T; NC]; NX] = core::array::from_fn(|r| {
                            core::array::from_fn(|c| ss[r][c] + ha0 * ks[j0][r][c])
                        });
                        for j in j0 + 1..i {
                            let ha = hs * self.a[i][j];
                            if ha != T::ZERO {
                                for r in 0..NX {
                                    xi[r] += ha * k[j][r];
                                    for c in 0..NC {
                                        si[r][c] += ha * ks[j][r][c];
                                    }
                                }
                            }
                        }
                        let (kf, kfs) = (&mut k[i], &mut ks[i]);
                        eval(&xi, &si, u, p, kf, kfs);
                    }
                }
            }
            // x += h sum_i b_i k_i in one pass over the stages' derivatives.
            if self.stages == 4 {
                let hb = [
                    hs * self.b[0],
                    hs * self.b[1],
                    hs * self.b[2],
                    hs * self.b[3],
                ];
                for r in 0..NX {
                    xs[r] += hb[0] * k[0][r] + hb[1] * k[1][r] + hb[2] * k[2][r] + hb[3] * k[3][r];
                    for c in 0..NC {
                        ss[r][c] += hb[0] * ks[0][r][c]
                            + hb[1] * ks[1][r][c]
                            + hb[2] * ks[2][r][c]
                            + hb[3] * ks[3][r][c];
                    }
                }
            } else {
                for i in 0..self.stages {
                    let hb = hs * self.b[i];
                    for r in 0..NX {
                        xs[r] += hb * k[i][r];
                        for c in 0..NC {
                            ss[r][c] += hb * ks[i][r][c];
                        }
                    }
                }
            }
        }
        fine.unwrap_or(assemble(xs, &ss, h, a, b))
    }
}

/// A and B from the tracked sensitivities and the known blocks; returns `x`.
#[inline(always)]
fn assemble<T: Real>(
    xs: [T; NX],
    ss: &[[T; NC]; NX],
    h: T,
    a: &mut [[T; NX]; NX],
    b: &mut [[T; NU]; NX],
) -> [T; NX] {
    for r in 0..NX {
        a[r] = [T::ZERO; NX];
        a[r][3..7].copy_from_slice(&ss[r][0..4]);
        b[r][0] = ss[r][4];
        b[r][1..4].copy_from_slice(&ss[r][5..8]);
    }
    for i in 0..3 {
        a[i][i] = T::ONE; // dp/dp0
        a[i][7 + i] = h; // dp/dv0 = tau I at tau = h
        a[7 + i][7 + i] = T::ONE; // dv/dv0
    }
    xs
}

#[cfg(test)]
mod tests {
    use super::*;
    use nanompc_ocp::Erk;

    fn compare<T: Real>(stages: usize, steps: usize, tol: f64) {
        let p = RateParams::<T>::of(&crate::Vehicle::REFERENCE);
        let x = [0.3, -0.2, 1.1, 0.9, 0.1, -0.3, 0.2, 0.5, -0.4, 0.2].map(T::of);
        let u = [0.31, 1.2, -0.7, 0.4].map(T::of);
        let h = T::of(0.1);
        let generic = AnyErk::<T>::with_stages(stages, steps).unwrap();
        let fast = RateErk::<T>::with_stages(stages, steps).unwrap();
        let (mut a1, mut b1) = ([[T::ZERO; NX]; NX], [[T::ZERO; NU]; NX]);
        let (mut a2, mut b2) = ([[T::ZERO; NX]; NX], [[T::ZERO; NU]; NX]);
        let x1 = generic.simulate_sens(&RateModel, &p, &x, &u, h, &mut a1, &mut b1);
        let x2 = fast.simulate_sens(&RateModel, &p, &x, &u, h, &mut a2, &mut b2);
        let x3 = fast.simulate(&RateModel, &p, &x, &u, h);
        for i in 0..NX {
            assert!((x1[i] - x2[i]).abs().to_f64() <= tol, "x[{i}]");
            assert!((x3[i] - x2[i]).abs().to_f64() <= tol, "x[{i}] simulate");
            for j in 0..NX {
                assert!(
                    (a1[i][j] - a2[i][j]).abs().to_f64() <= tol,
                    "A[{i}][{j}]: {:?} vs {:?}",
                    a1[i][j],
                    a2[i][j]
                );
            }
            for j in 0..NU {
                assert!((b1[i][j] - b2[i][j]).abs().to_f64() <= tol, "B[{i}][{j}]");
            }
        }
    }

    #[test]
    fn structured_sensitivities_equal_dual_numbers_f64() {
        // Same scheme, different order of summation: agreement to a few ulps of O(1) entries.
        for stages in 1..=4 {
            for steps in [1, 3] {
                compare::<f64>(stages, steps, 1e-14);
            }
        }
    }

    #[test]
    fn structured_sensitivities_equal_dual_numbers_f32() {
        compare::<f32>(4, 3, 2e-6);
    }

    #[test]
    fn fewer_sensitivity_steps_keep_the_state_and_take_the_coarse_jacobians() {
        let p = RateParams::<f64>::of(&crate::Vehicle::REFERENCE);
        let x = [0.3, -0.2, 1.1, 0.9, 0.1, -0.3, 0.2, 0.5, -0.4, 0.2];
        let u = [0.31, 1.2, -0.7, 0.4];
        let fine = RateErk::<f64>::with_stages(4, 3).unwrap();
        let coarse = RateErk::<f64>::with_stages(4, 1).unwrap();
        let mixed = fine.with_sens_steps(1).unwrap();
        assert_eq!(mixed.sens_steps(), 1);
        let sens = |e: &RateErk<f64>| {
            let (mut a, mut b) = ([[0.0; NX]; NX], [[0.0; NU]; NX]);
            let x1 = e.simulate_sens(&RateModel, &p, &x, &u, 0.1, &mut a, &mut b);
            (x1, a, b)
        };
        let (xf, af, _) = sens(&fine);
        let (xc, ac, bc) = sens(&coarse);
        let (xm, am, bm) = sens(&mixed);
        // The state is the fine integrator's (`simulate`, to the bit; the sensitivity pass sums
        // in another order: rounding); the Jacobians are the coarse ones to the bit.
        assert_eq!(xm, fine.simulate(&RateModel, &p, &x, &u, 0.1));
        for i in 0..NX {
            assert!((xm[i] - xf[i]).abs() < 1e-14, "x[{i}]");
        }
        assert_eq!((am, bm), (ac, bc));
        // And the coarse Jacobian differs from the fine one (else the test shows nothing):
        // RK4's truncation error at h = 0.1 against h = 0.1 / 3.
        let d = (0..NX)
            .flat_map(|i| (0..NX).map(move |j| (i, j)))
            .map(|(i, j)| (am[i][j] - af[i][j]).abs())
            .fold(0.0, f64::max);
        assert!(d > 1e-9 && d < 1e-3, "{d}");
        assert_ne!(xc, xf);
        assert!(fine.with_sens_steps(0).is_none());
        assert!(fine.with_sens_steps(4).is_none());
    }

    #[test]
    fn rejects_unknown_methods() {
        assert!(RateErk::<f64>::with_stages(5, 1).is_none());
        assert!(RateErk::<f64>::with_stages(4, 0).is_none());
        let _ = Erk::<f64, 4>::rk4(1);
    }
}
