//! The scalar of the cause banks' filters (EKF state, covariance, model
//! evaluation and hypothesis weights).
//!
//! `f64` by default. The `f32-filters` feature makes it `f32`: on a
//! processor whose FPU is single precision (the Cortex-M4F) every `f64`
//! operation is a software routine of about a hundred instructions, and a
//! bank step is some ten thousand of them. Step 1 (the detector) and
//! everything outside the banks stay `f64` either way: the detector's
//! residual differences wheel speeds of hundreds of rad/s and its CUSUM
//! sums over hours. The banks' interfaces take and return `f64`, so the
//! feature changes no signature; how the single-precision build compares
//! is measured in the project's benchmarks.

/// The filters' scalar.
#[cfg(not(feature = "f32-filters"))]
pub type Real = f64;
/// The filters' scalar.
#[cfg(feature = "f32-filters")]
pub type Real = f32;

/// `ln(2π)`.
#[cfg(not(feature = "f32-filters"))]
pub const LN_2PI: Real = 1.837_877_066_409_345_5;
/// `ln(2π)`.
#[cfg(feature = "f32-filters")]
pub const LN_2PI: Real = 1.837_877_1;

/// `e^x` (the `libm` routine of the scalar's width).
#[inline]
pub fn exp(x: Real) -> Real {
    #[cfg(not(feature = "f32-filters"))]
    return libm::exp(x);
    #[cfg(feature = "f32-filters")]
    return libm::expf(x);
}

/// Natural logarithm.
#[inline]
pub fn ln(x: Real) -> Real {
    #[cfg(not(feature = "f32-filters"))]
    return libm::log(x);
    #[cfg(feature = "f32-filters")]
    return libm::logf(x);
}

/// Square root.
#[inline]
pub fn sqrt(x: Real) -> Real {
    #[cfg(not(feature = "f32-filters"))]
    return libm::sqrt(x);
    #[cfg(feature = "f32-filters")]
    return libm::sqrtf(x);
}

/// `|x|`.
#[inline]
pub fn abs(x: Real) -> Real {
    #[cfg(not(feature = "f32-filters"))]
    return libm::fabs(x);
    #[cfg(feature = "f32-filters")]
    return libm::fabsf(x);
}

/// An `f64` in the filters' scalar (rounded to nearest).
#[inline]
#[allow(clippy::unnecessary_cast)]
pub fn real(x: f64) -> Real {
    x as Real
}

/// A value of the filters' scalar as `f64` (exact).
#[inline]
#[allow(clippy::useless_conversion)]
pub fn wide(x: Real) -> f64 {
    f64::from(x)
}

/// The filters' unit roundoff, as `f64`.
#[allow(clippy::unnecessary_cast)]
pub const EPSILON: f64 = Real::EPSILON as f64;
