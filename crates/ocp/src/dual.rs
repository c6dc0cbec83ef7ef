//! Forward-mode dual numbers with two blocks of directions.
//!
//! A [`Dual<T, NA, NB>`] carries a value and its derivatives along `NA + NB` directions, stored in
//! two blocks. The engine seeds the first block with the state and the second with the input,
//! so that evaluating dynamics `f(x, u)` in duals yields `df/dx` in `da` and `df/du` in `db`
//! exactly (to rounding), with no finite-difference step to choose. Use `NB = 0` for a plain
//! `NA`-direction dual.

use crate::real::{Real, Scalar};
use core::ops::{Add, Div, Mul, Neg, Sub};

/// A number `re + sum_i da_i e_i + sum_j db_j e'_j` with nilpotent `e`, `e'`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T, const NA: usize, const NB: usize> {
    /// The value.
    pub re: T,
    /// Derivatives along the first block of directions.
    pub da: [T; NA],
    /// Derivatives along the second block of directions.
    pub db: [T; NB],
}

impl<T: Real, const NA: usize, const NB: usize> Dual<T, NA, NB> {
    /// A constant: all derivatives zero.
    #[inline(always)]
    pub fn constant(re: T) -> Self {
        Self {
            re,
            da: [T::ZERO; NA],
            db: [T::ZERO; NB],
        }
    }

    /// The `i`-th variable of the first block (derivative 1 along direction `i`).
    #[inline(always)]
    pub fn var_a(re: T, i: usize) -> Self {
        let mut d = Self::constant(re);
        d.da[i] = T::ONE;
        d
    }

    /// The `j`-th variable of the second block.
    #[inline(always)]
    pub fn var_b(re: T, j: usize) -> Self {
        let mut d = Self::constant(re);
        d.db[j] = T::ONE;
        d
    }

    /// `self * a + b * c` in one pass, the chain rule for a function with derivative `a` at `re`
    /// mapped to value `c`: the result has value `c` and derivatives `a * self.d`.
    #[inline(always)]
    fn chain(self, value: T, deriv: T) -> Self {
        let mut out = Self {
            re: value,
            da: self.da,
            db: self.db,
        };
        for v in out.da.iter_mut() {
            *v *= deriv;
        }
        for v in out.db.iter_mut() {
            *v *= deriv;
        }
        out
    }
}

impl<T: Real, const NA: usize, const NB: usize> Add for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for (a, b) in self.da.iter_mut().zip(o.da.iter()) {
            *a += *b;
        }
        for (a, b) in self.db.iter_mut().zip(o.db.iter()) {
            *a += *b;
        }
        self
    }
}

impl<T: Real, const NA: usize, const NB: usize> Sub for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for (a, b) in self.da.iter_mut().zip(o.da.iter()) {
            *a -= *b;
        }
        for (a, b) in self.db.iter_mut().zip(o.db.iter()) {
            *a -= *b;
        }
        self
    }
}

impl<T: Real, const NA: usize, const NB: usize> Mul for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut out = Self::constant(self.re * o.re);
        for i in 0..NA {
            out.da[i] = self.da[i].mul_add(o.re, o.da[i] * self.re);
        }
        for j in 0..NB {
            out.db[j] = self.db[j].mul_add(o.re, o.db[j] * self.re);
        }
        out
    }
}

impl<T: Real, const NA: usize, const NB: usize> Div for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = T::ONE / o.re;
        let q = self.re * inv;
        let mut out = Self::constant(q);
        for i in 0..NA {
            out.da[i] = (-q).mul_add(o.da[i], self.da[i]) * inv;
        }
        for j in 0..NB {
            out.db[j] = (-q).mul_add(o.db[j], self.db[j]) * inv;
        }
        out
    }
}

impl<T: Real, const NA: usize, const NB: usize> Neg for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.re, -T::ONE)
    }
}

impl<T: Real, const NA: usize, const NB: usize> Add<T> for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: T) -> Self {
        self.re += o;
        self
    }
}

impl<T: Real, const NA: usize, const NB: usize> Sub<T> for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: T) -> Self {
        self.re -= o;
        self
    }
}

impl<T: Real, const NA: usize, const NB: usize> Mul<T> for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: T) -> Self {
        self.chain(self.re * o, o)
    }
}

impl<T: Real, const NA: usize, const NB: usize> Div<T> for Dual<T, NA, NB> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: T) -> Self {
        let inv = T::ONE / o;
        self.chain(self.re * inv, inv)
    }
}

impl<T: Real, const NA: usize, const NB: usize> Scalar<T> for Dual<T, NA, NB> {
    #[inline(always)]
    fn cst(v: T) -> Self {
        Self::constant(v)
    }
    #[inline(always)]
    fn re(self) -> T {
        self.re
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = Scalar::sqrt(self.re);
        self.chain(s, T::of(0.5) / s)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.chain(Scalar::sin(self.re), Scalar::cos(self.re))
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.chain(Scalar::cos(self.re), -Scalar::sin(self.re))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type D = Dual<f64, 2, 1>;

    /// g(a, b, c) = sin(a b) / (c + 2) + sqrt(a^2 + 1) - cos(c) * 3
    fn g<S: Scalar<f64>>(a: S, b: S, c: S) -> S {
        (a * b).sin() / (c + 2.0) + (a * a + 1.0).sqrt() - c.cos() * 3.0 - (-a)
    }

    #[test]
    fn derivatives_match_central_differences() {
        let (a, b, c) = (0.7, -1.3, 0.4);
        let d = g(D::var_a(a, 0), D::var_a(b, 1), D::var_b(c, 0));
        assert!((d.re - g(a, b, c)).abs() < 1e-15);
        let h = 1e-6;
        let fd = [
            (g(a + h, b, c) - g(a - h, b, c)) / (2.0 * h),
            (g(a, b + h, c) - g(a, b - h, c)) / (2.0 * h),
            (g(a, b, c + h) - g(a, b, c - h)) / (2.0 * h),
        ];
        // Central differences with h = 1e-6 are accurate to about h^2 |g'''| + eps/h ~ 1e-9.
        assert!((d.da[0] - fd[0]).abs() < 1e-8, "{} vs {}", d.da[0], fd[0]);
        assert!((d.da[1] - fd[1]).abs() < 1e-8, "{} vs {}", d.da[1], fd[1]);
        assert!((d.db[0] - fd[2]).abs() < 1e-8, "{} vs {}", d.db[0], fd[2]);
    }

    #[test]
    fn quotient_rule_is_exact_on_a_rational() {
        // (x^2) / (x + 1) at x = 3: value 9/4, derivative (x^2 + 2x)/(x+1)^2 = 15/16.
        let x = Dual::<f64, 1, 0>::var_a(3.0, 0);
        let r = (x * x) / (x + 1.0);
        assert_eq!(r.re, 2.25);
        assert!((r.da[0] - 15.0 / 16.0).abs() < 1e-15);
    }
}
