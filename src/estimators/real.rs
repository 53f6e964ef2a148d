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

/// The wheel law of [`crate::models::wheel`] in `f32` (the filters' model
/// in a single-precision build): the same operations on the parameters
/// rounded to `f32`. Tested against the `f64` law.
#[cfg(feature = "f32-filters")]
mod wheel_f32 {
    use super::Real;
    use crate::models::wheel::STRIBECK_CUTOFF;
    use crate::models::{WheelHealth, WheelParams};

    /// [`crate::models::wheel::friction_parts`]: friction, its derivative
    /// by the speed, and the smooth sign.
    pub fn friction_parts(
        p: &WheelParams,
        viscous: f64,
        coulomb: f64,
        speed: Real,
        sign_eps: f64,
    ) -> (Real, Real, Real) {
        let (viscous, coulomb, eps) = (viscous as Real, coulomb as Real, sign_eps as Real);
        let ws = p.stribeck_speed as Real;
        let s = libm::tanhf(speed / eps);
        let x = speed / ws;
        let stribeck = if x * x > STRIBECK_CUTOFF as Real {
            0.0
        } else {
            p.stribeck as Real * libm::expf(-x * x)
        };
        let f = viscous * speed + s * (coulomb + stribeck);
        let ds = (1.0 - s * s) / eps;
        let df = viscous + ds * (coulomb + stribeck) + s * stribeck * (-2.0 * speed / (ws * ws));
        (f, df, s)
    }

    /// [`crate::models::wheel::motor_torque`] and the commanded current
    /// (the motor constant's sensitivity, `∂τ/∂K = K_nom i`).
    pub fn motor_torque(
        p: &WheelParams,
        h: &WheelHealth,
        torque_cmd: Real,
        speed: Real,
    ) -> (Real, Real) {
        let k = p.motor_constant as Real;
        let i_max = p.max_current as Real;
        let current = (torque_cmd / k).clamp(-i_max, i_max);
        if h.dead {
            return (0.0, current);
        }
        let tau = h.motor_scale as Real * k * current + h.bias as Real;
        if libm::fabsf(speed) >= p.max_speed as Real && tau * speed > 0.0 {
            (0.0, current)
        } else {
            (tau, current)
        }
    }

    #[cfg(test)]
    mod tests {
        use crate::models::wheel as law;
        use crate::models::{WheelHealth, WheelParams};
        use nalgebra::Vector3;

        #[test]
        fn the_f32_wheel_law_matches_the_f64_one() {
            let p = WheelParams::reference(Vector3::x());
            let eps = 0.05;
            let scale = p.coulomb + p.stribeck;
            for &w in &[
                -400.0, -30.0, -4.0, -0.3, -0.02, 0.0, 0.01, 0.07, 2.0, 9.0, 250.0, 600.0,
            ] {
                let (f, df, s) = law::friction_parts(&p, 2.0 * p.viscous, 0.7 * p.coulomb, w, eps);
                let (g, dg, t) =
                    super::friction_parts(&p, 2.0 * p.viscous, 0.7 * p.coulomb, w as f32, eps);
                let tol = 1e-6 * (scale + 2.0 * p.viscous * f64::abs(w));
                assert!(
                    (f - f64::from(g)).abs() < tol,
                    "friction at {w}: {f} vs {g}"
                );
                assert!(
                    (df - f64::from(dg)).abs() < 1e-5 * (df.abs() + scale / eps),
                    "derivative at {w}"
                );
                assert!((s - f64::from(t)).abs() < 1e-6, "sign at {w}");
                for &u in &[-1.0, -0.05, 0.0, 0.03, 0.3] {
                    let mut h = WheelHealth::nominal(&p);
                    h.motor_scale = 0.6;
                    h.bias = 1e-3;
                    let m = law::motor_torque(&p, &h, u, w);
                    let (n, i) = super::motor_torque(&p, &h, u as f32, w as f32);
                    assert!(
                        (m - f64::from(n)).abs() < 1e-7 * (1.0 + m.abs()),
                        "motor at {u}, {w}"
                    );
                    let c = law::commanded_current(&p, u);
                    assert!((c - f64::from(i)).abs() < 1e-6 * (1.0 + c.abs()));
                }
            }
        }
    }
}
#[cfg(feature = "f32-filters")]
pub use wheel_f32::{friction_parts, motor_torque};
