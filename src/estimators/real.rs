//! The scalar of the cause banks' filters (EKF state, covariance, model
//! evaluation and hypothesis weights).
//!
//! `f64` by default. The `f32-filters` feature makes it `f32`: on a
//! processor whose FPU is single precision (the Cortex-M4F) every `f64`
//! operation is a software routine of about a hundred instructions, and a
//! bank step is some ten thousand of them. Step 1 (the detector) and
//! everything outside the banks stay `f64` either way (but for the
//! exponentials of MEMMAE's decision weights, which are in this scalar):
//! the detector's residual differences wheel speeds of hundreds of rad/s
//! and its CUSUM sums over hours. The banks' interfaces take and return `f64`, so the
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

/// The spacecraft constants the filters' model reads, rounded to `f32`
/// once when the spacecraft is built ([`Spacecraft::filter_constants`](crate::models::Spacecraft::filter_constants))
/// instead of on every evaluation (a conversion is a software routine on a
/// processor without a double-precision FPU).
#[cfg(feature = "f32-filters")]
#[derive(Debug, Clone, PartialEq)]
pub struct FilterConstants<const N: usize> {
    /// `J`.
    pub inertia: nalgebra::Matrix3<Real>,
    /// `J_b⁻¹`.
    pub body_inertia_inv: nalgebra::Matrix3<Real>,
    /// Spin axes, one column per wheel.
    pub axes: nalgebra::SMatrix<Real, 3, N>,
    /// `J_b⁻¹ a_i`, one column per wheel, from the rounded `J_b⁻¹` and axes.
    pub body_inertia_inv_axes: nalgebra::SMatrix<Real, 3, N>,
    /// Rotor inertias `Js`.
    pub wheel_inertias: nalgebra::SVector<Real, N>,
    /// Per wheel: `[d, ws, K, i_max, W_max]` (Stribeck excess, Stribeck
    /// speed, motor constant, current limit, speed limit).
    pub wheels: [[Real; 5]; N],
    /// Per wheel, the speed beyond which its torque is linear in its speed.
    pub linear_region: [Real; N],
    /// The smooth sign's width `W_eps`.
    pub sign_eps: Real,
}

#[cfg(feature = "f32-filters")]
impl<const N: usize> FilterConstants<N> {
    /// Rounds the spacecraft's constants.
    pub fn new(
        inertia: &nalgebra::Matrix3<f64>,
        body_inertia_inv: &nalgebra::Matrix3<f64>,
        wheels: &[crate::models::WheelParams; N],
        sign_eps: f64,
    ) -> Self {
        let jbi: nalgebra::Matrix3<Real> = body_inertia_inv.cast();
        let axes: nalgebra::SMatrix<Real, 3, N> =
            nalgebra::SMatrix::from_fn(|r, c| wheels[c].axis[r] as Real);
        Self {
            body_inertia_inv_axes: nalgebra::SMatrix::from_columns(
                &core::array::from_fn::<_, N, _>(|c| jbi * axes.column(c)),
            ),
            inertia: inertia.cast(),
            body_inertia_inv: body_inertia_inv.cast(),
            axes,
            wheel_inertias: nalgebra::SVector::from_fn(|i, _| wheels[i].inertia as Real),
            wheels: core::array::from_fn(|i| {
                let p = &wheels[i];
                [
                    p.stribeck,
                    p.stribeck_speed,
                    p.motor_constant,
                    p.max_current,
                    p.max_speed,
                ]
                .map(|v| v as Real)
            }),
            linear_region: core::array::from_fn(|i| {
                super::model::linear_region(&wheels[i], sign_eps) as Real
            }),
            sign_eps: sign_eps as Real,
        }
    }
}

/// The wheel law of [`crate::models::wheel`] in `f32` (the filters' model
/// in a single-precision build): the same operations on the parameters
/// rounded to `f32`. Tested against the `f64` law.
#[cfg(feature = "f32-filters")]
mod wheel_f32 {
    use super::Real;
    use crate::models::wheel::STRIBECK_CUTOFF;
    use crate::models::WheelHealth;

    /// [`crate::models::wheel::friction_parts`]: friction, its derivative
    /// by the speed, and the smooth sign.
    pub fn friction_parts(
        c: &[Real; 5],
        viscous: f64,
        coulomb: f64,
        speed: Real,
        eps: Real,
    ) -> (Real, Real, Real) {
        let (viscous, coulomb) = (viscous as Real, coulomb as Real);
        let ws = c[1];
        let s = libm::tanhf(speed / eps);
        let x = speed / ws;
        let stribeck = if x * x > STRIBECK_CUTOFF as Real {
            0.0
        } else {
            c[0] * libm::expf(-x * x)
        };
        let f = viscous * speed + s * (coulomb + stribeck);
        let ds = (1.0 - s * s) / eps;
        let df = viscous + ds * (coulomb + stribeck) + s * stribeck * (-2.0 * speed / (ws * ws));
        (f, df, s)
    }

    /// [`crate::models::wheel::commanded_current`].
    fn commanded_current(c: &[Real; 5], torque_cmd: Real) -> Real {
        (torque_cmd / c[2]).clamp(-c[3], c[3])
    }

    /// [`crate::models::wheel::motor_torque`].
    pub fn motor_torque(c: &[Real; 5], h: &WheelHealth, torque_cmd: Real, speed: Real) -> Real {
        if h.dead {
            return 0.0;
        }
        let tau = h.motor_scale as Real * c[2] * commanded_current(c, torque_cmd) + h.bias as Real;
        if libm::fabsf(speed) >= c[4] && tau * speed > 0.0 {
            0.0
        } else {
            tau
        }
    }

    /// [`Cause::torque_derivative`](crate::models::Cause::torque_derivative).
    pub fn torque_derivative(
        cause: crate::models::Cause,
        c: &[Real; 5],
        torque_cmd: Real,
        speed: Real,
        sign: Real,
    ) -> Real {
        use crate::models::Cause;
        match cause {
            Cause::MotorConstant => c[2] * commanded_current(c, torque_cmd),
            Cause::Viscous => -speed,
            Cause::Coulomb => -sign,
            Cause::Bias => 1.0,
        }
    }

    #[cfg(test)]
    mod tests {
        use crate::models::wheel as law;
        use crate::models::{WheelHealth, WheelParams};
        use nalgebra::{Matrix3, Vector3};

        #[test]
        fn the_f32_wheel_law_matches_the_f64_one() {
            let p = WheelParams::reference(Vector3::x());
            let eps = 0.05;
            let fc = super::super::FilterConstants::<1>::new(
                &Matrix3::identity(),
                &Matrix3::identity(),
                &[p],
                eps,
            );
            let c = &fc.wheels[0];
            let scale = p.coulomb + p.stribeck;
            for &w in &[
                -400.0, -30.0, -4.0, -0.3, -0.02, 0.0, 0.01, 0.07, 2.0, 9.0, 250.0, 600.0,
            ] {
                let (f, df, s) = law::friction_parts(&p, 2.0 * p.viscous, 0.7 * p.coulomb, w, eps);
                let (g, dg, t) = super::friction_parts(
                    c,
                    2.0 * p.viscous,
                    0.7 * p.coulomb,
                    w as f32,
                    fc.sign_eps,
                );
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
                    let n = super::motor_torque(c, &h, u as f32, w as f32);
                    assert!(
                        (m - f64::from(n)).abs() < 1e-7 * (1.0 + m.abs()),
                        "motor at {u}, {w}"
                    );
                    for cause in crate::models::Cause::ALL {
                        let d = cause.torque_derivative(&law::WheelLaw::of(&p, eps), u, w, s);
                        let e = super::torque_derivative(cause, c, u as f32, w as f32, t);
                        assert!(
                            (d - f64::from(e)).abs() < 1e-6 * (1.0 + d.abs()),
                            "{cause:?} at {u}, {w}"
                        );
                    }
                }
            }
        }
    }
}
#[cfg(feature = "f32-filters")]
pub use wheel_f32::{friction_parts, motor_torque, torque_derivative};
