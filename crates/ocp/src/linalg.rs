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

/// Dot product of two slices (over the shorter length).
#[inline(always)]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    // Four accumulators break the add-latency chain; chunks_exact removes the bounds checks.
    let mut s = [T::ZERO; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    for (x, y) in ar.iter().zip(br) {
        s[0] += *x * *y;
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

/// Cholesky factorisation `A + diag(d) = L L'` of a packed symmetric positive definite matrix
/// (`d` may be empty: no shift), reading `a` and writing `l`.
///
/// The factor is stored packed with its diagonal *inverted*: `l[row_start(i) + i] = 1 / L_ii`, so
/// that the factorisation and the solves multiply instead of divide. Returns `false` if a pivot is
/// not positive and finite (the matrix is not numerically positive definite); `l` is then
/// unspecified.
pub fn cholesky_packed<T: Real>(n: usize, a: &[T], d: &[T], l: &mut [T]) -> bool {
    if a.len() < packed_len(n) || l.len() < packed_len(n) {
        return false;
    }
    // Column by column (left-looking): entry (i, j) is the dot product of the first j entries
    // of rows i and j, both contiguous. The entries of one column are independent of each other,
    // so their dot products overlap in the pipeline instead of forming one long dependency chain.
    for j in 0..n {
        let rj = row_start(j);
        let (head, tail) = l.split_at_mut(rj + j + 1);
        let rowj = &mut head[rj..];
        let mut s = a[rj + j] - dot(&rowj[..j], &rowj[..j]);
        if let Some(dj) = d.get(j) {
            s += *dj;
        }
        if !(s > T::ZERO) || !s.is_finite() {
            return false;
        }
        let inv = T::ONE / s.sqrt();
        rowj[j] = inv;
        let rowj = &rowj[..j];
        let base = rj + j + 1;
        for i in j + 1..n {
            let ri = row_start(i);
            let rowi = &mut tail[ri - base..ri - base + j + 1];
            let v = a[ri + j] - dot(&rowi[..j], rowj);
            rowi[j] = v * inv;
        }
    }
    true
}

/// Solves `L L' x = b` in place (`x` holds `b` on entry) with a factor from [`cholesky_packed`].
pub fn cholesky_solve_packed<T: Real>(n: usize, l: &[T], x: &mut [T]) {
    // Forward: L y = b (row access).
    for i in 0..n {
        let ri = row_start(i);
        let s = x[i] - dot(&l[ri..ri + i], &x[..i]);
        x[i] = s * l[ri + i];
    }
    // Backward: L' x = y, as axpys with the rows of L.
    for i in (0..n).rev() {
        let ri = row_start(i);
        let xi = x[i] * l[ri + i];
        x[i] = xi;
        for (xk, lk) in x[..i].iter_mut().zip(&l[ri..ri + i]) {
            *xk -= *lk * xi;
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

/// `K` consecutive slices of `n` numbers from the front of `buf`, which holds at least `K n`
/// (work-space vectors carved out of one buffer).
pub(crate) fn split_equal<T, const K: usize>(buf: &mut [T], n: usize) -> [&mut [T]; K] {
    let mut rest = buf;
    core::array::from_fn(|_| {
        let (head, tail) = core::mem::take(&mut rest).split_at_mut(n);
        rest = tail;
        head
    })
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
            // L L' == A to rounding (entries are O(n)); the stored diagonal is 1 / L_ii.
            let lij = |i: usize, j: usize| {
                let v = l[row_start(i) + j];
                if i == j { 1.0 / v } else { v }
            };
            for i in 0..n {
                for j in 0..=i {
                    let mut acc = 0.0;
                    for k in 0..=j {
                        acc += lij(i, k) * lij(j, k);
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
