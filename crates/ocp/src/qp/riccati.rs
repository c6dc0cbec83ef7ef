//! The structure-exploiting QP path: a Riccati recursion on the multiple-shooting QP.
//!
//! The QP in the input steps `du` (states eliminated through the linearised dynamics, as in
//! [`crate::qp::dense`]) has the Hessian `H` of the linear-quadratic problem
//! ```text
//!   min sum_k 0.5 [dx; du]' [[Q, S'], [S, R + D_k]] [dx; du] + 0.5 dx_N' W_N dx_N
//!   s.t. dx_0 = 0,  dx_{k+1} = A_k dx_k + B_k du_k
//! ```
//! (`D_k` the interior point's barrier diagonal). [`RiccatiKkt`] performs the three operations
//! the interior-point method needs without forming `H`:
//!
//! - `factor(d)`: the backward Riccati recursion
//!   `Re_k = R + D_k + B' P B`, `Se_k = S + B' P A`, `Re_k = L_k L_k'`, `Y_k = L_k^{-1} Se_k`,
//!   `P_k = Q + A' P A - Y_k' Y_k`, with `P_N = W_N`, storing only `L_k` and `Y_k`;
//! - `solve(x)`: `(H + D)^{-1} x` by one backward vector sweep and one forward sweep;
//! - `grad(z)`: `H z + g` by a forward and an adjoint sweep.
//!
//! Every operation is linear in the horizon: `O(N (NX^3 + NX^2 NU))` for the factorisation and
//! `O(N NX (NX + NU))` for the sweeps, against `O(N^2 NU NX^2 + N^3 NU^3)` for condensing and a
//! dense Cholesky factorisation.

use crate::qp::KktSystem;
use crate::real::Real;

/// Riccati factorisation data and scratch of one horizon, borrowed from the solver's buffer.
#[derive(Debug)]
pub struct RiccatiKkt<'a, T, const NX: usize, const NU: usize> {
    /// Dynamics Jacobians `A_k`.
    a: &'a [[[T; NX]; NX]],
    /// Input Jacobians `B_k`.
    b: &'a [[[T; NU]; NX]],
    /// Stage weights (already scaled by dt) and terminal weight.
    q: &'a [[T; NX]; NX],
    /// Cross weight `S` (rows: inputs).
    s: &'a [[T; NX]; NU],
    /// Input weight `R`.
    r: &'a [[T; NU]; NU],
    /// Terminal weight `W_N`.
    q_n: &'a [[T; NX]; NX],
    /// The QP's linear term `g` (the gradient at `du = 0`); may be empty while only factorising.
    g: &'a [T],
    /// `Y_k = L_k^{-1} Se_k` per stage.
    y: &'a mut [[[T; NX]; NU]],
    /// `L_k`, lower triangular with the *inverse* of its diagonal stored on the diagonal.
    l: &'a mut [[[T; NU]; NU]],
    /// Scratch: one vector per stage.
    v: &'a mut [[T; NU]],
    /// Scratch: one state vector per stage boundary (`N + 1`).
    dx: &'a mut [[T; NX]],
    /// General rows: `nc` per stage boundary `k = 0..=N`, row `j` of stage `k` at `k nc + j`,
    /// `C = d row / d dx_k` here and `D = d row / d du_k` in `row_u` (unused at `k = N`).
    /// Empty for none.
    row_x: &'a [[T; NX]],
    /// See `row_x`.
    row_u: &'a [[T; NU]],
    /// Rows per stage.
    nc: usize,
    /// Row mask (1 in, 0 out) for [`KktSystem::rows_mul`] and [`KktSystem::rows_tmul_add`];
    /// empty: every row.
    row_on: &'a [T],
}

/// Storage [`RiccatiKkt`] needs for horizon `n`, in `T`s: `Y`, `L`, one input and one state
/// vector per stage.
pub const fn riccati_len(nx: usize, nu: usize, n: usize) -> usize {
    n * (nu * nx + nu * nu + nu) + (n + 1) * nx
}

/// The storage the recursion writes ([`riccati_len`] `T`s in all), one block per stage (`N`
/// of `Y_k`, `L_k` and `v`) and per stage boundary (`N + 1` of `dx`).
#[derive(Debug)]
pub struct RiccatiWork<'a, T, const NX: usize, const NU: usize> {
    /// `Y_k = L_k^{-1} Se_k`.
    pub y: &'a mut [[[T; NX]; NU]],
    /// `L_k`, with the inverse of its diagonal on the diagonal.
    pub l: &'a mut [[[T; NU]; NU]],
    /// One input vector per stage.
    pub v: &'a mut [[T; NU]],
    /// One state vector per stage boundary.
    pub dx: &'a mut [[T; NX]],
}

impl<'a, T: Real, const NX: usize, const NU: usize> RiccatiKkt<'a, T, NX, NU> {
    /// The KKT system of the stage QP with the Jacobians `A_k`, `B_k` (one per stage: their
    /// length is the horizon), the stage weights `Q`, `S`, `R` (already scaled by dt) and the
    /// terminal weight `W_N`, writing into `work`; without a linear term and without rows
    /// ([`Self::with_gradient`], [`Self::with_rows`]).
    #[inline(always)]
    pub fn new(
        a: &'a [[[T; NX]; NX]],
        b: &'a [[[T; NU]; NX]],
        q: &'a [[T; NX]; NX],
        s: &'a [[T; NX]; NU],
        r: &'a [[T; NU]; NU],
        q_n: &'a [[T; NX]; NX],
        work: RiccatiWork<'a, T, NX, NU>,
    ) -> Self {
        Self {
            a,
            b,
            q,
            s,
            r,
            q_n,
            g: &[],
            y: work.y,
            l: work.l,
            v: work.v,
            dx: work.dx,
            row_x: &[],
            row_u: &[],
            nc: 0,
            row_on: &[],
        }
    }

    /// With the QP's linear term `g` (the gradient at `du = 0`; `N NU` numbers).
    #[inline(always)]
    #[must_use]
    pub fn with_gradient(mut self, g: &'a [T]) -> Self {
        self.g = g;
        self
    }

    /// With `nc` general rows per stage boundary `k = 0..=N`: row `j` of stage `k` at
    /// `k nc + j`, `C = d row / d dx_k` in `row_x` and `D = d row / d du_k` in `row_u` (unused
    /// at `k = N`).
    #[inline(always)]
    #[must_use]
    pub fn with_rows(mut self, row_x: &'a [[T; NX]], row_u: &'a [[T; NU]], nc: usize) -> Self {
        self.row_x = row_x;
        self.row_u = row_u;
        self.nc = nc;
        self
    }

    /// With the row mask (1 in, 0 out) of [`KktSystem::rows_mul`] and
    /// [`KktSystem::rows_tmul_add`]; empty (the default): every row.
    #[inline(always)]
    #[must_use]
    pub fn with_row_mask(mut self, on: &'a [T]) -> Self {
        self.row_on = on;
        self
    }
}

impl<T: Real, const NX: usize, const NU: usize> RiccatiKkt<'_, T, NX, NU> {
    fn n(&self) -> usize {
        self.a.len()
    }

    /// `y = L^{-1} y` for stage `k`'s factor.
    #[inline(always)]
    fn forward_sub(l: &[[T; NU]; NU], y: &mut [T; NU]) {
        for i in 0..NU {
            let mut acc = y[i];
            for j in 0..i {
                acc -= l[i][j] * y[j];
            }
            y[i] = acc * l[i][i];
        }
    }

    /// `y = L'^{-1} y`.
    #[inline(always)]
    fn backward_sub(l: &[[T; NU]; NU], y: &mut [T; NU]) {
        for i in (0..NU).rev() {
            let mut acc = y[i];
            for j in i + 1..NU {
                acc -= l[j][i] * y[j];
            }
            y[i] = acc * l[i][i];
        }
    }
}

impl<T: Real, const NX: usize, const NU: usize> KktSystem<T> for RiccatiKkt<'_, T, NX, NU> {
    fn dim(&self) -> usize {
        self.n() * NU
    }

    fn grad(&mut self, z: &[T], out: &mut [T]) {
        let n = self.n();
        // Forward: dx_{k+1} = A dx_k + B z_k, dx_0 = 0.
        self.dx[0] = [T::ZERO; NX];
        for k in 0..n {
            let zk = &z[k * NU..(k + 1) * NU];
            let (a, b) = (&self.a[k], &self.b[k]);
            let mut next = [T::ZERO; NX];
            for i in 0..NX {
                let mut acc = T::ZERO;
                for j in 0..NX {
                    acc += a[i][j] * self.dx[k][j];
                }
                for j in 0..NU {
                    acc += b[i][j] * zk[j];
                }
                next[i] = acc;
            }
            self.dx[k + 1] = next;
        }
        // Adjoint: lam_N = W_N dx_N; (H z)_k = S dx_k + R z_k + B' lam_{k+1};
        // lam_k = Q dx_k + S' z_k + A' lam_{k+1}.
        let mut lam = [T::ZERO; NX];
        for i in 0..NX {
            let mut acc = T::ZERO;
            for j in 0..NX {
                acc += self.q_n[i][j] * self.dx[n][j];
            }
            lam[i] = acc;
        }
        for k in (0..n).rev() {
            let zk = &z[k * NU..(k + 1) * NU];
            let (a, b, dx) = (&self.a[k], &self.b[k], &self.dx[k]);
            for j in 0..NU {
                let mut acc = if self.g.is_empty() {
                    T::ZERO
                } else {
                    self.g[k * NU + j]
                };
                for i in 0..NX {
                    acc += self.s[j][i] * dx[i] + b[i][j] * lam[i];
                }
                for i in 0..NU {
                    acc += self.r[j][i] * zk[i];
                }
                out[k * NU + j] = acc;
            }
            let mut nl = [T::ZERO; NX];
            for i in 0..NX {
                let mut acc = T::ZERO;
                for j in 0..NX {
                    acc += self.q[i][j] * dx[j];
                }
                for j in 0..NU {
                    acc += self.s[j][i] * zk[j];
                }
                nl[i] = acc;
            }
            for r in 0..NX {
                let lr = lam[r];
                for i in 0..NX {
                    nl[i] += a[r][i] * lr;
                }
            }
            lam = nl;
        }
    }

    fn factor(&mut self, d: &[T]) -> bool {
        self.factor_impl::<false>(d, &[])
    }

    fn rows(&self) -> usize {
        if self.row_x.is_empty() {
            0
        } else {
            (self.n() + 1) * self.nc
        }
    }

    fn factor_rows(&mut self, d: &[T], w: &[T]) -> bool {
        if w.is_empty() || self.row_x.is_empty() {
            self.factor_impl::<false>(d, &[])
        } else {
            self.factor_impl::<true>(d, w)
        }
    }

    fn rows_mul(&mut self, z: &[T], out: &mut [T]) {
        let (n, nc) = (self.n(), self.nc);
        if nc == 0 || self.row_x.is_empty() {
            return;
        }
        let mut dx = [T::ZERO; NX];
        for k in 0..=n {
            self.stage_rows(k, &dx, z, out);
            if k < n {
                let (a, b) = (&self.a[k], &self.b[k]);
                let mut next = [T::ZERO; NX];
                for i in 0..NX {
                    let mut acc = T::ZERO;
                    for c in 0..NX {
                        acc += a[i][c] * dx[c];
                    }
                    for c in 0..NU {
                        acc += b[i][c] * z[k * NU + c];
                    }
                    next[i] = acc;
                }
                dx = next;
            }
        }
    }

    fn rows_tmul_add(&mut self, v: &[T], out: &mut [T]) {
        let (n, nc) = (self.n(), self.nc);
        if nc == 0 || self.row_x.is_empty() {
            return;
        }
        let mut lam = [T::ZERO; NX];
        for j in n * nc..(n + 1) * nc {
            if !self.row_on.is_empty() && self.row_on[j] == T::ZERO {
                continue;
            }
            for i in 0..NX {
                lam[i] += v[j] * self.row_x[j][i];
            }
        }
        for k in (0..n).rev() {
            let (a, b) = (&self.a[k], &self.b[k]);
            for c in 0..NU {
                let mut acc = T::ZERO;
                for i in 0..NX {
                    acc += b[i][c] * lam[i];
                }
                out[k * NU + c] += acc;
            }
            let mut nl = [T::ZERO; NX];
            for r in 0..NX {
                let lr = lam[r];
                for i in 0..NX {
                    nl[i] += a[r][i] * lr;
                }
            }
            for j in k * nc..(k + 1) * nc {
                let vj = v[j];
                if vj == T::ZERO || (!self.row_on.is_empty() && self.row_on[j] == T::ZERO) {
                    continue;
                }
                for i in 0..NX {
                    nl[i] += vj * self.row_x[j][i];
                }
                for c in 0..NU {
                    out[k * NU + c] += vj * self.row_u[j][c];
                }
            }
            lam = nl;
        }
    }
    fn solve(&mut self, x: &mut [T]) {
        let n = self.n();
        // Minimise 0.5 du' (H + D) du - x' du: backward sweep with linear term -x.
        let mut pv = [T::ZERO; NX];
        for k in (0..n).rev() {
            let (a, b) = (&self.a[k], &self.b[k]);
            let mut re = [T::ZERO; NU];
            for j in 0..NU {
                let mut acc = -x[k * NU + j];
                for i in 0..NX {
                    acc = b[i][j].mul_add(pv[i], acc);
                }
                re[j] = acc;
            }
            Self::forward_sub(&self.l[k], &mut re);
            self.v[k] = re;
            let y = &self.y[k];
            let mut np = [T::ZERO; NX];
            for r in 0..NX {
                let pr = pv[r];
                for i in 0..NX {
                    np[i] = a[r][i].mul_add(pr, np[i]);
                }
            }
            for j in 0..NU {
                let rj = -re[j];
                for i in 0..NX {
                    np[i] = y[j][i].mul_add(rj, np[i]);
                }
            }
            pv = np;
        }
        // Forward: du_k = -L'^{-1} (Y_k dx_k + v_k), dx_{k+1} = A dx_k + B du_k. With rows the
        // state steps are kept (`rows_of_last_solve`).
        let keep = self.nc > 0 && !self.row_x.is_empty();
        let mut dx = [T::ZERO; NX];
        for k in 0..n {
            if keep {
                self.dx[k] = dx;
            }
            let y = &self.y[k];
            let mut w = self.v[k];
            for j in 0..NU {
                let mut acc = T::ZERO;
                for i in 0..NX {
                    acc = y[j][i].mul_add(dx[i], acc);
                }
                w[j] += acc;
            }
            Self::backward_sub(&self.l[k], &mut w);
            for j in 0..NU {
                w[j] = -w[j];
                x[k * NU + j] = w[j];
            }
            let (a, b) = (&self.a[k], &self.b[k]);
            let mut next = [T::ZERO; NX];
            for i in 0..NX {
                let mut acc = T::ZERO;
                for j in 0..NX {
                    acc = a[i][j].mul_add(dx[j], acc);
                }
                for j in 0..NU {
                    acc = b[i][j].mul_add(w[j], acc);
                }
                next[i] = acc;
            }
            dx = next;
        }
        if keep {
            self.dx[n] = dx;
        }
    }

    fn rows_of_last_solve(&mut self, z: &[T], out: &mut [T]) {
        let (n, nc) = (self.n(), self.nc);
        if nc == 0 || self.row_x.is_empty() {
            return;
        }
        for k in 0..=n {
            let dx = self.dx[k];
            self.stage_rows(k, &dx, z, out);
        }
    }
}

impl<T: Real, const NX: usize, const NU: usize> RiccatiKkt<'_, T, NX, NU> {
    /// The rows of stage `k` for the state step `dx_k` and the input steps `z` (rows out of the
    /// mask give 0).
    #[inline(always)]
    fn stage_rows(&self, k: usize, dx: &[T; NX], z: &[T], out: &mut [T]) {
        let (n, nc) = (self.n(), self.nc);
        for j in k * nc..(k + 1) * nc {
            if !self.row_on.is_empty() && self.row_on[j] == T::ZERO {
                out[j] = T::ZERO;
                continue;
            }
            let mut acc = T::ZERO;
            for i in 0..NX {
                acc += self.row_x[j][i] * dx[i];
            }
            if k < n {
                for i in 0..NU {
                    acc += self.row_u[j][i] * z[k * NU + i];
                }
            }
            out[j] = acc;
        }
    }

    /// The backward recursion for `H + diag(d) + G' diag(w) G` (`ROWS = false`: `H + diag(d)`,
    /// with the row terms compiled out).
    fn factor_impl<const ROWS: bool>(&mut self, d: &[T], w: &[T]) -> bool {
        let n = self.n();
        let nc = if ROWS { self.nc } else { 0 };
        let mut p = *self.q_n;
        if ROWS {
            for j in n * nc..(n + 1) * nc {
                add_outer(&mut p, w[j], &self.row_x[j], &self.row_x[j]);
            }
        }
        for k in (0..n).rev() {
            let (a, b) = (&self.a[k], &self.b[k]);
            // PA = P A, PB = P B.
            let mut pa = [[T::ZERO; NX]; NX];
            let mut pb = [[T::ZERO; NU]; NX];
            for row in 0..NX {
                for m in 0..NX {
                    let prm = p[row][m];
                    for c in 0..NX {
                        pa[row][c] = prm.mul_add(a[m][c], pa[row][c]);
                    }
                    for c in 0..NU {
                        pb[row][c] = prm.mul_add(b[m][c], pb[row][c]);
                    }
                }
            }
            // Re = R + D + B' PB (lower part), Se = S + B' PA.
            let mut re = *self.r;
            let mut se = *self.s;
            if ROWS {
                for j in k * nc..(k + 1) * nc {
                    add_outer(&mut re, w[j], &self.row_u[j], &self.row_u[j]);
                    add_outer(&mut se, w[j], &self.row_u[j], &self.row_x[j]);
                }
            }
            for i in 0..NU {
                for j in 0..=i {
                    let mut acc = T::ZERO;
                    for m in 0..NX {
                        acc = b[m][i].mul_add(pb[m][j], acc);
                    }
                    re[i][j] += acc;
                }
                if let Some(di) = d.get(k * NU + i) {
                    re[i][i] += *di;
                }
                for c in 0..NX {
                    let mut acc = T::ZERO;
                    for m in 0..NX {
                        acc = b[m][i].mul_add(pa[m][c], acc);
                    }
                    se[i][c] += acc;
                }
            }
            // Cholesky of Re, inverse diagonal stored.
            let l = &mut self.l[k];
            for j in 0..NU {
                let mut s = re[j][j];
                for m in 0..j {
                    s -= l[j][m] * l[j][m];
                }
                if !(s > T::ZERO) || !s.is_finite() {
                    return false;
                }
                let inv = T::ONE / s.sqrt();
                l[j][j] = inv;
                for i in j + 1..NU {
                    let mut v = re[i][j];
                    for m in 0..j {
                        v -= l[i][m] * l[j][m];
                    }
                    l[i][j] = v * inv;
                }
                for i in 0..j {
                    l[i][j] = T::ZERO;
                }
            }
            // Y = L^{-1} Se, column by column of Se.
            let y = &mut self.y[k];
            for c in 0..NX {
                let mut col = [T::ZERO; NU];
                for i in 0..NU {
                    col[i] = se[i][c];
                }
                Self::forward_sub(l, &mut col);
                for i in 0..NU {
                    y[i][c] = col[i];
                }
            }
            // P = Q + A' PA - Y' Y: the lower triangle, then mirrored (P stays exactly symmetric).
            let mut pn = *self.q;
            if ROWS {
                for j in k * nc..(k + 1) * nc {
                    add_outer(&mut pn, w[j], &self.row_x[j], &self.row_x[j]);
                }
            }
            for rr in 0..NX {
                for c in 0..=rr {
                    let mut acc = pn[rr][c];
                    for m in 0..NX {
                        acc = a[m][rr].mul_add(pa[m][c], acc);
                    }
                    for i in 0..NU {
                        acc = (-y[i][rr]).mul_add(y[i][c], acc);
                    }
                    pn[rr][c] = acc;
                }
            }
            for rr in 0..NX {
                for c in rr + 1..NX {
                    pn[rr][c] = pn[c][rr];
                }
            }
            p = pn;
        }
        true
    }
}

/// `m += w a b'`.
#[inline(always)]
fn add_outer<T: Real, const R: usize, const C: usize>(
    m: &mut [[T; C]; R],
    w: T,
    a: &[T; R],
    b: &[T; C],
) {
    if w == T::ZERO {
        return;
    }
    for i in 0..R {
        let wa = w * a[i];
        for j in 0..C {
            m[i][j] += wa * b[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{cholesky_packed, cholesky_solve_packed, packed_len, symv_packed};
    use crate::qp::dense::tests::{N, hessian, lq};

    extern crate std;
    use std::vec;

    #[test]
    fn riccati_solves_and_multiplies_as_the_dense_system() {
        let p = lq();
        let (a, b, q, s, r, q_n) = &p;
        let h = hessian(&p);
        let g = [0.3, -0.2, 0.1, 0.5];
        let d = [0.0, 2.0, 0.0, 0.5];
        let (mut y, mut l, mut v, mut dx) = (
            [[[0.0; 2]; 1]; N],
            [[[0.0; 1]; 1]; N],
            [[0.0; 1]; N],
            [[0.0; 2]; N + 1],
        );
        let mut kkt = RiccatiKkt {
            a,
            b,
            q,
            s,
            r,
            q_n,
            g: &g,
            y: &mut y,
            l: &mut l,
            v: &mut v,
            dx: &mut dx,
            row_x: &[],
            row_u: &[],
            nc: 0,
            row_on: &[],
        };
        // (H + diag(d))^{-1} x, both ways.
        assert!(kkt.factor(&d));
        let mut x = [1.0, -2.0, 0.5, 3.0];
        kkt.solve(&mut x);
        let mut lf = vec![0.0; packed_len(N)];
        assert!(cholesky_packed(N, &h, &d, &mut lf));
        let mut want = [1.0, -2.0, 0.5, 3.0];
        cholesky_solve_packed(N, &lf, &mut want);
        for i in 0..N {
            // Two factorisations of a well-conditioned 4 x 4 system: agreement to ~1e-14.
            assert!(
                (x[i] - want[i]).abs() < 1e-12,
                "solve {i}: {} vs {}",
                x[i],
                want[i]
            );
        }
        // H z + g.
        let z = [0.2, 0.4, -0.6, 0.8];
        let mut out = [0.0; N];
        kkt.grad(&z, &mut out);
        let mut hz = [0.0; N];
        symv_packed(N, &h, &z, &mut hz);
        for i in 0..N {
            assert!((out[i] - hz[i] - g[i]).abs() < 1e-12, "grad {i}");
        }
    }

    #[test]
    fn an_indefinite_system_fails_to_factor() {
        let p = lq();
        let (a, b, q, s, _, q_n) = &p;
        let r = [[-10.0]];
        let (mut y, mut l, mut v, mut dx) = (
            [[[0.0; 2]; 1]; N],
            [[[0.0; 1]; 1]; N],
            [[0.0; 1]; N],
            [[0.0; 2]; N + 1],
        );
        let mut kkt = RiccatiKkt {
            a,
            b,
            q,
            s,
            r: &r,
            q_n,
            g: &[],
            y: &mut y,
            l: &mut l,
            v: &mut v,
            dx: &mut dx,
            row_x: &[],
            row_u: &[],
            nc: 0,
            row_on: &[],
        };
        assert!(!kkt.factor(&[]));
    }
}
