//! Condensing: eliminating the state steps of the multiple-shooting QP.
//!
//! With `dx_0` fixed, the linearised dynamics `dx_{k+1} = A_k dx_k + B_k du_k + c_k` express every
//! state step through the input steps, and the QP becomes a dense one in `du = (du_0, ..., du_{N-1})`
//! only. The Hessian is formed here by a backward recursion; the gradient, which depends on the
//! measured state, is formed in the feedback phase (see [`crate::rti`]).

use crate::linalg::{packed_len, row_start};
use crate::real::Real;

/// Condensed Hessian `H` (packed lower triangle, block `(i, j)` = inputs of stages `i` and `j`):
/// ```text
///   P_N = W_N,  P_i = Q + A_i' P_{i+1} A_i
///   H_ii = R + B_i' P_{i+1} B_i
///   H_ij = K_i A_{i-1} ... A_{j+1} B_j  (i > j),   K_i = S + B_i' P_{i+1} A_i
/// ```
/// (`Q`, `S`, `R` already scaled by dt). O(N^2 NU NX^2) work, no N NX x N NU matrix formed.
pub fn condense_hessian<T: Real, const NX: usize, const NU: usize>(
    n: usize,
    a: &[[[T; NX]; NX]],
    b: &[[[T; NU]; NX]],
    q: &[[T; NX]; NX],
    s: &[[T; NX]; NU],
    r: &[[T; NU]; NU],
    q_n: &[[T; NX]; NX],
    h: &mut [T],
) {
    let nv = n * NU;
    let mut p = *q_n;
    for i in (0..n).rev() {
        let (ai, bi) = (&a[i], &b[i]);
        // PA = P A_i, PB = P B_i.
        let mut pa = [[T::ZERO; NX]; NX];
        let mut pb = [[T::ZERO; NU]; NX];
        for row in 0..NX {
            for k in 0..NX {
                let prk = p[row][k];
                if prk != T::ZERO {
                    for c in 0..NX {
                        pa[row][c] += prk * ai[k][c];
                    }
                    for c in 0..NU {
                        pb[row][c] += prk * bi[k][c];
                    }
                }
            }
        }
        // H_ii = R + B' PB, K = S + B' PA.
        let mut kmat = *s;
        for jr in 0..NU {
            for jc in 0..=jr {
                let mut acc = r[jr][jc];
                for k in 0..NX {
                    acc += bi[k][jr] * pb[k][jc];
                }
                h[row_start(i * NU + jr) + i * NU + jc] = acc;
            }
            for c in 0..NX {
                let mut acc = T::ZERO;
                for k in 0..NX {
                    acc += bi[k][jr] * pa[k][c];
                }
                kmat[jr][c] += acc;
            }
        }
        // Off-diagonal blocks of block row i.
        let mut m = kmat;
        for j in (0..i).rev() {
            let bj = &b[j];
            for jr in 0..NU {
                let base = row_start(i * NU + jr) + j * NU;
                for jc in 0..NU {
                    let mut acc = T::ZERO;
                    for k in 0..NX {
                        acc += m[jr][k] * bj[k][jc];
                    }
                    h[base + jc] = acc;
                }
            }
            if j > 0 {
                let aj = &a[j];
                let mut mn = [[T::ZERO; NX]; NU];
                for jr in 0..NU {
                    for k in 0..NX {
                        let mk = m[jr][k];
                        if mk != T::ZERO {
                            for c in 0..NX {
                                mn[jr][c] += mk * aj[k][c];
                            }
                        }
                    }
                }
                m = mn;
            }
        }
        // P_i = Q + A_i' PA.
        let mut pn = *q;
        for rr in 0..NX {
            for k in 0..NX {
                let akr = ai[k][rr];
                if akr != T::ZERO {
                    for c in 0..NX {
                        pn[rr][c] += akr * pa[k][c];
                    }
                }
            }
        }
        p = pn;
    }
    debug_assert!(h.len() >= packed_len(nv));
}
