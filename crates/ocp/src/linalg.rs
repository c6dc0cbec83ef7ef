//! Small dense linear algebra on packed symmetric matrices.
//!
//! A symmetric `n x n` matrix is stored as its lower triangle, row by row: entry `(i, j)`,
//! `j <= i`, sits at `i (i + 1) / 2 + j`, so a matrix takes `n (n + 1) / 2` numbers. Rows are
//! contiguous, which is what the row-oriented (left-looking) Cholesky below walks.

use crate::real::Real;

/// Length of a packed lower triangle of an `n x n` matrix.
#[inline(always)]
pub const fn packed_len(n: usize) -> usize {
    n * (n + 1) / 2
}

/// Offset of the first entry of row `i` of a packed lower triangle.
#[inline(always)]
pub const fn row_start(i: usize) -> usize {
    i * (i + 1) / 2
}

/// Dot product of two equally long slices.
#[inline(always)]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    // Four accumulators break the add-latency chain.
    let mut s = [T::ZERO; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        s[0] += a[i] * b[i];
        s[1] += a[i + 1] * b[i + 1];
        s[2] += a[i + 2] * b[i + 2];
        s[3] += a[i + 3] * b[i + 3];
    }
    for i in 4 * chunks..n {
        s[0] += a[i] * b[i];
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

/// In-place Cholesky factorisation `A = L L'` of a packed symmetric positive definite matrix,
/// with `diag_add[i]` added to the diagonal of `A` first (pass an empty slice for none), reading
/// `a` and writing `l` (they may not alias). Returns `false` if a pivot is not positive and
/// finite (the matrix is not numerically positive definite); `l` is then unspecified.
pub fn cholesky_packed<T: Real>(n: usize, a: &[T], diag_add: &[T], l: &mut [T]) -> bool {
    for i in 0..n {
        let ri = row_start(i);
        for j in 0..=i {
            let rj = row_start(j);
            // s = A_ij - sum_{k<j} L_ik L_jk
            let (li_head, lj) = if j < i {
                let (head, tail) = l.split_at(ri);
                (&tail[..j], &head[rj..rj + j])
            } else {
                (&l[ri..ri + j], &l[ri..ri + j])
            };
            let mut s = a[ri + j] - dot(li_head, lj);
            if j < i {
                s /= l[rj + j];
                l[ri + j] = s;
            } else {
                if let Some(d) = diag_add.get(i) {
                    s += *d;
                }
                if !(s > T::ZERO) || !s.is_finite() {
                    return false;
                }
                l[ri + i] = s.sqrt();
            }
        }
    }
    true
}

/// Solves `L L' x = b` in place (`x` holds `b` on entry) with a packed Cholesky factor.
pub fn cholesky_solve_packed<T: Real>(n: usize, l: &[T], x: &mut [T]) {
    // Forward: L y = b (row access).
    for i in 0..n {
        let ri = row_start(i);
        let s = x[i] - dot(&l[ri..ri + i], &x[..i]);
        x[i] = s / l[ri + i];
    }
    // Backward: L' x = y (column access of L = row access of L', done as axpy by rows).
    for i in (0..n).rev() {
        let ri = row_start(i);
        let xi = x[i] / l[ri + i];
        x[i] = xi;
        for k in 0..i {
            x[k] -= l[ri + k] * xi;
        }
    }
}

/// `y = A x` for a packed symmetric `A`.
pub fn symv_packed<T: Real>(n: usize, a: &[T], x: &[T], y: &mut [T]) {
    for v in y[..n].iter_mut() {
        *v = T::ZERO;
    }
    for i in 0..n {
        let ri = row_start(i);
        let row = &a[ri..ri + i];
        y[i] += dot(row, &x[..i]) + a[ri + i] * x[i];
        let xi = x[i];
        for k in 0..i {
            y[k] += row[k] * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize, seed: u64) -> ([f64; 64], [f64; 36]) {
        // A = M M' + n I from a deterministic pseudo-random M (n <= 8).
        let mut s = seed;
        let mut m = [0.0f64; 64];
        for v in m.iter_mut() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *v = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
        }
        let mut full = [0.0; 64];
        let mut packed = [0.0; 36];
        for i in 0..n {
            for j in 0..n {
                let mut acc = if i == j { n as f64 } else { 0.0 };
                for k in 0..n {
                    acc += m[i * 8 + k] * m[j * 8 + k];
                }
                full[i * 8 + j] = acc;
                if j <= i {
                    packed[row_start(i) + j] = acc;
                }
            }
        }
        (full, packed)
    }

    #[test]
    fn cholesky_reconstructs_and_solves() {
        for n in 1..=8 {
            let (full, a) = spd(n, n as u64);
            let mut l = [0.0; 36];
            assert!(cholesky_packed(n, &a[..packed_len(n)], &[], &mut l));
            // L L' == A to rounding (entries are O(n)).
            for i in 0..n {
                for j in 0..=i {
                    let mut acc = 0.0;
                    for k in 0..=j {
                        acc += l[row_start(i) + k] * l[row_start(j) + k];
                    }
                    assert!((acc - full[i * 8 + j]).abs() < 1e-13, "n={n} ({i},{j})");
                }
            }
            let b: [f64; 8] = core::array::from_fn(|i| i as f64 - 2.5);
            let mut x = b;
            cholesky_solve_packed(n, &l, &mut x);
            let mut ax = [0.0; 8];
            symv_packed(n, &a, &x, &mut ax);
            for i in 0..n {
                assert!(
                    (ax[i] - b[i]).abs() < 1e-12,
                    "n={n} residual {}",
                    ax[i] - b[i]
                );
            }
        }
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        // [[1, 2], [2, 1]] has eigenvalues 3 and -1.
        let a = [1.0f64, 2.0, 1.0];
        let mut l = [0.0; 3];
        assert!(!cholesky_packed(2, &a, &[], &mut l));
        // Adding 2 I makes it definite.
        assert!(cholesky_packed(2, &a, &[2.0, 2.0], &mut l));
        // NaN never passes.
        assert!(!cholesky_packed(2, &[f64::NAN, 0.0, 1.0], &[], &mut l));
    }
}
