//! Floating-point scalars (`f32`, `f64`) and the scalar interface model code is written against.
//!
//! [`Real`] is the engine's floating-point type: the solver, the integrator and the QP are generic
//! over it, and both `f32` (the Crazyflie's FPU) and `f64` are supported and tested.
//!
//! [`Scalar`] is what a model's dynamics are written in. Every `Real` is a `Scalar` of itself, and
//! so is [`crate::dual::Dual`]: dynamics written once, generic over `S: Scalar<T>`, can be evaluated
//! plainly or with exact forward-mode derivatives.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point number the engine computes in: implemented for `f32` and `f64`.
pub trait Real:
    Copy
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Scalar<Self>
    + 'static
{
    /// 0
    const ZERO: Self;
    /// 1
    const ONE: Self;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Positive infinity (an absent bound).
    const INFINITY: Self;
    /// Converts a constant. Used with literals, which the compiler folds, so no `f64`
    /// arithmetic reaches an `f32` build's hot path.
    fn of(v: f64) -> Self;
    /// Converts a count directly (no `f64` intermediate, which is software arithmetic on an
    /// `f32`-only FPU).
    fn from_usize(n: usize) -> Self;
    /// Widens to `f64` (reporting only; never used in the solver's arithmetic).
    fn to_f64(self) -> f64;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether the value is neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// Whether the value is NaN.
    fn is_nan(self) -> bool;
    /// The larger of two values (NaN-propagation is not specified).
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self > other { self } else { other }
    }
    /// The smaller of two values.
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        if self < other { self } else { other }
    }
    /// `self^3`.
    #[inline(always)]
    fn cube(self) -> Self {
        self * self * self
    }
    /// `self * a + b`, fused into one rounding where that is a single fast instruction the
    /// compiler can vectorise: `f64` on x86-64 builds with FMA (`x86-64-v3`, the project's host
    /// default). Everywhere else, and always for `f32`, it is the plain product and sum, so that
    /// a host's `f32` run computes bit for bit what a microcontroller without fused `f64`
    /// computes.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

/// The arithmetic a model's dynamics may use: implemented by every [`Real`] and by
/// [`crate::dual::Dual`], so one function yields both values and exact derivatives.
///
/// Mixed operations with the underlying real (`s * t`, `s + t`) are available so that model
/// parameters stay plain numbers.
pub trait Scalar<T>:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<T, Output = Self>
    + Sub<T, Output = Self>
    + Mul<T, Output = Self>
    + Div<T, Output = Self>
{
    /// A constant (derivative zero).
    fn cst(v: T) -> Self;
    /// The value part.
    fn re(self) -> T;
    /// Square root. For `f32` on Cortex-M4F targets, the hardware `vsqrt.f32` instruction.
    fn sqrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
}

macro_rules! impl_real {
    ($t:ty, $sqrt:path, $sin:path, $cos:path, $fma:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const EPSILON: Self = <$t>::EPSILON;
            const INFINITY: Self = <$t>::INFINITY;
            #[inline(always)]
            fn of(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn from_usize(n: usize) -> Self {
                n as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $fma(self, a, b)
            }
        }
        impl Scalar<$t> for $t {
            #[inline(always)]
            fn cst(v: $t) -> Self {
                v
            }
            #[inline(always)]
            fn re(self) -> $t {
                self
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                $cos(self)
            }
        }
    };
}

impl_real!(f64, sqrt_f64, libm::sin, libm::cos, mul_add_f64);
impl_real!(f32, sqrt_f32, libm::sinf, libm::cosf, mul_add_plain);

/// `a * b + c` with one rounding on x86-64 with FMA (the scalar intrinsic, which the compiler
/// widens to packed FMAs in vectorised loops), two roundings elsewhere.
#[inline(always)]
fn mul_add_f64(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(all(target_arch = "x86_64", target_feature = "fma"))]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_fmadd_sd, _mm_set_sd};
        // SAFETY: register-only FMA intrinsics on a build that targets FMA (the cfg above).
        unsafe { _mm_cvtsd_f64(_mm_fmadd_sd(_mm_set_sd(a), _mm_set_sd(b), _mm_set_sd(c))) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "fma")))]
    {
        a * b + c
    }
}

/// `a * b + c`, two roundings.
#[inline(always)]
fn mul_add_plain<T: core::ops::Mul<Output = T> + core::ops::Add<Output = T>>(
    a: T,
    b: T,
    c: T,
) -> T {
    a * b + c
}

/// `f64` square root: the SSE2/AVX instruction on x86-64 (an intrinsic, so that the compiler
/// encodes it like its neighbours), libm elsewhere.
#[inline(always)]
fn sqrt_f64(v: f64) -> f64 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_sd};
        // SAFETY: these SSE2 intrinsics only move and compute on registers, and the cfg above
        // guarantees that the build targets SSE2.
        unsafe {
            let x = _mm_set_sd(v);
            _mm_cvtsd_f64(_mm_sqrt_sd(x, x))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        libm::sqrt(v)
    }
}

/// `f32` square root: the FPU instruction where there is one, libm elsewhere. On ARM the
/// hard-float ABI (`eabihf`) is the test: it implies an FPU, and stable Rust does not set
/// `cfg(target_feature = "vfp2")` (ARM target features are unstable), so a test on it is always
/// false.
#[inline(always)]
fn sqrt_f32(v: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        let r: u32;
        // SAFETY: `vsqrt.f32` exists on every core with a single-precision FPU, which the
        // hard-float ABI implies. The value travels through a core register, because the `sreg`
        // operand class needs the (unstable) `vfp2` target feature; `s0` is declared clobbered.
        // No memory is touched.
        unsafe {
            core::arch::asm!(
                "vmov s0, {v}",
                "vsqrt.f32 s0, s0",
                "vmov {r}, s0",
                v = in(reg) v.to_bits(),
                r = lateout(reg) r,
                out("s0") _,
                options(pure, nomem, nostack),
            );
        }
        f32::from_bits(r)
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    {
        use core::arch::x86_64::{_mm_cvtss_f32, _mm_set_ss, _mm_sqrt_ss};
        // SAFETY: as in `sqrt_f64`: register-only SSE intrinsics on a build that targets SSE.
        unsafe { _mm_cvtss_f32(_mm_sqrt_ss(_mm_set_ss(v))) }
    }
    #[cfg(not(any(
        all(target_arch = "arm", target_abi = "eabihf"),
        all(target_arch = "x86_64", target_feature = "sse")
    )))]
    {
        libm::sqrtf(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sqrt_matches_reference() {
        for &v in &[0.0f64, 1e-12, 0.25, 2.0, 1e6] {
            assert!((Scalar::sqrt(v) - v.powf(0.5)).abs() <= 1e-15 * (1.0 + v));
            let vf = v as f32;
            assert!((Scalar::sqrt(vf) - vf.powf(0.5)).abs() <= 1e-6 * (1.0 + vf));
        }
    }

    #[test]
    fn mul_add_is_fused_for_f64_on_x86_64_with_fma_and_plain_for_f32() {
        // (1 + e)(1 - e) - 1 = -e^2 exactly; rounding the product first gives 0.
        let e = 2f64.powi(-30);
        let fused = Real::mul_add(1.0 + e, 1.0 - e, -1.0);
        if cfg!(all(target_arch = "x86_64", target_feature = "fma")) {
            assert_eq!(fused, -e * e);
        } else {
            assert_eq!(fused, 0.0);
        }
        let ef = 2f32.powi(-13);
        assert_eq!(
            Real::mul_add(1.0 + ef, 1.0 - ef, -1.0f32),
            0.0,
            "f32 stays unfused"
        );
        // Ordinary values agree with the plain expression to rounding.
        let (a, b, c) = (0.3f64, -1.7, 2.9);
        assert!((Real::mul_add(a, b, c) - (a * b + c)).abs() <= 4.0 * f64::EPSILON);
    }

    #[test]
    fn min_max_and_conversion() {
        assert_eq!(Real::max(1.0f64, 2.0), 2.0);
        assert_eq!(Real::min(1.0f32, 2.0), 1.0);
        assert_eq!(f32::of(0.5), 0.5f32);
        assert!(!Real::is_finite(f64::NAN));
        assert!(!Real::is_finite(f32::INFINITY));
    }
}
