//! Spacecraft and reaction-wheel parameters (the method docs: Reference spacecraft) with validation.
//!
//! `J` is the spacecraft inertia including the wheels; the "body" inertia that
//! multiplies `dω/dt` in the coupled equations is `J_b = J - Σ Js_i a_i a_iᵀ`
//! (the method docs: Plant), precomputed with its inverse.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::wheel::{Reciprocals, WheelLaw};
use crate::error::{ensure, ensure_range, Error, Result};
use crate::math;

/// Parameters of one reaction wheel (the `[[wheels]]` table of the configuration docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelParams {
    /// Unit spin axis in body axes.
    pub axis: Vector3<f64>,
    /// Spin inertia `Js`, kg m².
    pub inertia: f64,
    /// Motor constant `K`, N m / A.
    pub motor_constant: f64,
    /// Current limit `i_max`, A.
    pub max_current: f64,
    /// Speed limit `W_max`, rad/s.
    pub max_speed: f64,
    /// Viscous friction `b`, N m s / rad.
    pub viscous: f64,
    /// Coulomb friction `c`, N m.
    pub coulomb: f64,
    /// Stribeck (starting) friction `d`, N m.
    pub stribeck: f64,
    /// Stribeck speed `ws`, rad/s.
    pub stribeck_speed: f64,
}

impl WheelParams {
    /// The reference wheel of the method docs: Reference spacecraft on the given axis.
    pub fn reference(axis: Vector3<f64>) -> Self {
        Self {
            axis,
            inertia: 0.01,
            motor_constant: 0.04,
            max_current: 5.0,
            max_speed: 6000.0 * core::f64::consts::PI / 30.0,
            viscous: 4e-6,
            coulomb: 2e-3,
            stribeck: 1e-3,
            stribeck_speed: 5.0,
        }
    }

    /// Largest torque the motor can deliver, `K i_max`, N m.
    pub fn max_torque(&self) -> f64 {
        self.motor_constant * self.max_current
    }

    fn validate(&self, wheel: usize) -> Result<()> {
        ensure(
            self.axis.iter().all(|x| x.is_finite()),
            "axis",
            wheel,
            "must be finite",
        )?;
        ensure(
            (self.axis.norm() - 1.0).abs() < 1e-6,
            "axis",
            wheel,
            "must be a unit vector",
        )?;
        // physical ranges: wide enough for any reaction wheel flown, narrow
        // enough that the filters' arithmetic stays well conditioned
        let w = wheel;
        ensure_range(
            self.inertia,
            1e-7,
            10.0,
            "inertia",
            w,
            "must be in [1e-7, 10] kg m^2",
        )?;
        ensure_range(
            self.motor_constant,
            1e-5,
            10.0,
            "motor_constant",
            w,
            "must be in [1e-5, 10] N m/A",
        )?;
        ensure_range(
            self.max_current,
            1e-3,
            1e3,
            "max_current",
            w,
            "must be in [1e-3, 1000] A",
        )?;
        ensure_range(
            self.max_speed,
            1.0,
            1e4,
            "max_speed",
            w,
            "must be in [1, 10000] rad/s",
        )?;
        ensure_range(
            self.viscous,
            0.0,
            0.1,
            "viscous",
            w,
            "must be in [0, 0.1] N m s/rad",
        )?;
        ensure_range(
            self.coulomb,
            0.0,
            10.0,
            "coulomb",
            w,
            "must be in [0, 10] N m",
        )?;
        ensure_range(
            self.stribeck,
            0.0,
            10.0,
            "stribeck",
            w,
            "must be in [0, 10] N m",
        )?;
        ensure_range(
            self.stribeck_speed,
            1e-3,
            1e4,
            "stribeck_speed",
            w,
            "must be in [1e-3, 10000] rad/s",
        )
    }
}

/// A rigid spacecraft with `N` reaction wheels.
#[derive(Debug, Clone, PartialEq)]
pub struct Spacecraft<const N: usize> {
    inertia: Matrix3<f64>,
    wheels: [WheelParams; N],
    sign_eps: f64,
    /// The wheel law's reciprocals, per wheel, and `1 / sign_eps`.
    reciprocals: [Reciprocals; N],
    inv_sign_eps: f64,
    axes: SMatrix<f64, 3, N>,
    body_inertia_inv: Matrix3<f64>,
    /// `J_b⁻¹ a_i`, one column per wheel (what a wheel's torque does to the
    /// body's rate; the filters' Jacobian uses it).
    #[cfg(not(feature = "f32-filters"))]
    body_inertia_inv_axes: SMatrix<f64, 3, N>,
    distribution: SMatrix<f64, N, 3>,
    /// The filters' copy of the constants in single precision.
    #[cfg(feature = "f32-filters")]
    filter: crate::estimators::real::FilterConstants<N>,
}

impl<const N: usize> Spacecraft<N> {
    /// Builds and validates a spacecraft.
    ///
    /// `inertia` is the total inertia including the wheels (kg m²), symmetric
    /// positive definite; the wheel axes must be unit vectors that span 3-D
    /// space; `sign_eps` is the smooth-sign width `W_eps` of the method docs: Plant (rad/s).
    pub fn new(inertia: Matrix3<f64>, wheels: [WheelParams; N], sign_eps: f64) -> Result<Self> {
        ensure(N >= 3, "wheels", 0, "at least 3 wheels are needed")?;
        ensure(
            inertia.iter().all(|x| x.is_finite()),
            "spacecraft.inertia",
            0,
            "must be finite",
        )?;
        ensure(
            (inertia - inertia.transpose()).abs().max() <= 1e-12 * inertia.abs().max(),
            "spacecraft.inertia",
            0,
            "must be symmetric",
        )?;
        ensure(
            inertia.cholesky().is_some(),
            "spacecraft.inertia",
            0,
            "must be positive definite",
        )?;
        ensure(
            math::smallest_eigenvalue(&inertia) >= 1e-5
                && math::largest_eigenvalue(&inertia) <= 1e9,
            "spacecraft.inertia",
            0,
            "principal moments must be in [1e-5, 1e9] kg m^2",
        )?;
        ensure_range(
            sign_eps,
            1e-6,
            100.0,
            "spacecraft.sign_eps",
            0,
            "must be in [1e-6, 100] rad/s",
        )?;
        for (i, w) in wheels.iter().enumerate() {
            w.validate(i + 1)?;
        }
        let mut axes = SMatrix::<f64, 3, N>::zeros();
        let mut wheel_inertia = Matrix3::zeros();
        for (i, w) in wheels.iter().enumerate() {
            axes.set_column(i, &w.axis);
            wheel_inertia += w.axis * w.axis.transpose() * w.inertia;
        }
        let aat = axes * axes.transpose();
        let aat_inv = aat
            .try_inverse()
            .filter(|_| math::smallest_eigenvalue(&aat) > 1e-9 * math::largest_eigenvalue(&aat));
        let Some(aat_inv) = aat_inv else {
            return Err(Error::InvalidParameter {
                name: "wheels.axis",
                wheel: 0,
                reason: "the spin axes are linearly dependent (they must span 3-D)",
            });
        };
        let body = inertia - wheel_inertia;
        let Some(chol) = body.cholesky() else {
            return Err(Error::InvalidParameter {
                name: "spacecraft.inertia",
                wheel: 0,
                reason: "must exceed the wheels' spin inertia about their axes",
            });
        };
        let body_inertia_inv = chol.inverse();
        Ok(Self {
            #[cfg(feature = "f32-filters")]
            filter: crate::estimators::real::FilterConstants::new(
                &inertia,
                &body_inertia_inv,
                &wheels,
                sign_eps,
            ),
            #[cfg(not(feature = "f32-filters"))]
            body_inertia_inv_axes: SMatrix::from_columns(&core::array::from_fn::<_, N, _>(|c| {
                body_inertia_inv * axes.column(c)
            })),
            inertia,
            reciprocals: wheels.map(|w| Reciprocals::new(&w)),
            wheels,
            sign_eps,
            inv_sign_eps: 1.0 / sign_eps,
            axes,
            body_inertia_inv,
            distribution: axes.transpose() * aat_inv,
        })
    }

    /// The filters' single-precision copy of the constants.
    #[cfg(feature = "f32-filters")]
    pub fn filter_constants(&self) -> &crate::estimators::real::FilterConstants<N> {
        &self.filter
    }

    /// Total inertia `J`, kg m².
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.inertia
    }
    /// Wheel parameters, index 0-based.
    pub fn wheels(&self) -> &[WheelParams; N] {
        &self.wheels
    }
    /// Smooth-sign width `W_eps`, rad/s.
    pub fn sign_eps(&self) -> f64 {
        self.sign_eps
    }
    /// Wheel `i`'s (0-based) friction and motor law, its divisions done
    /// once here.
    pub fn law(&self, i: usize) -> WheelLaw<'_> {
        WheelLaw::new(&self.wheels[i], self.reciprocals[i], self.inv_sign_eps)
    }
    /// Spin-axis matrix `A` (3 × N).
    pub fn axes(&self) -> &SMatrix<f64, 3, N> {
        &self.axes
    }
    /// `(J - Σ Js a aᵀ)⁻¹`.
    pub fn body_inertia_inv(&self) -> &Matrix3<f64> {
        &self.body_inertia_inv
    }

    /// `J_b⁻¹ a_i`, one column per wheel.
    #[cfg(not(feature = "f32-filters"))]
    pub(crate) fn body_inertia_inv_axes(&self) -> &SMatrix<f64, 3, N> {
        &self.body_inertia_inv_axes
    }
    /// Minimum-norm torque distribution `Aᵀ (A Aᵀ)⁻¹` (N × 3, the method docs: Attitude control).
    pub fn distribution(&self) -> &SMatrix<f64, N, 3> {
        &self.distribution
    }
    /// Wheel spin inertias as a vector.
    pub fn wheel_inertias(&self) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.wheels[i].inertia)
    }
    /// Total angular momentum in body axes, `H = J ω + A (Js ∘ W)`.
    pub fn momentum(&self, w: &Vector3<f64>, wheel_speed: &SVector<f64, N>) -> Vector3<f64> {
        self.inertia * w + self.axes * self.wheel_inertias().component_mul(wheel_speed)
    }
    /// Kinetic energy `½ ωᵀ J_b ω + ½ Σ Js (W + aᵀω)²`, J.
    pub fn kinetic_energy(&self, w: &Vector3<f64>, wheel_speed: &SVector<f64, N>) -> f64 {
        let body = self.inertia
            - self.axes
                * SMatrix::<f64, N, N>::from_diagonal(&self.wheel_inertias())
                * self.axes.transpose();
        let mut e = 0.5 * w.dot(&(body * w));
        for (i, p) in self.wheels.iter().enumerate() {
            let abs = wheel_speed[i] + p.axis.dot(w);
            e += 0.5 * p.inertia * abs * abs;
        }
        e
    }
}

impl Spacecraft<3> {
    /// The reference 3-wheel microsatellite of the method docs: Reference spacecraft.
    pub fn reference() -> Self {
        Self::new(
            Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)),
            [
                WheelParams::reference(Vector3::x()),
                WheelParams::reference(Vector3::y()),
                WheelParams::reference(Vector3::z()),
            ],
            0.05,
        )
        .expect("the reference spacecraft is valid")
    }
}

/// Unit spin axes of a pyramid of four wheels tilted `54.74°` from body z, at
/// azimuths 45°, 135°, 225°, 315° (the method docs: Reference spacecraft).
pub fn pyramid_axes() -> [Vector3<f64>; 4] {
    let tilt = libm::acos(1.0 / libm::sqrt(3.0)); // 54.7356 deg
    let az = [45.0f64, 135.0, 225.0, 315.0];
    az.map(|a| {
        let a = a.to_radians();
        Vector3::new(
            libm::sin(tilt) * libm::cos(a),
            libm::sin(tilt) * libm::sin(a),
            libm::cos(tilt),
        )
    })
}

impl Spacecraft<4> {
    /// The reference microsatellite with a 4-wheel pyramid instead of the
    /// orthogonal triad.
    pub fn pyramid4() -> Self {
        Self::new(
            Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)),
            pyramid_axes().map(WheelParams::reference),
            0.05,
        )
        .expect("the pyramid spacecraft is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_is_valid_and_distribution_is_right_inverse() {
        let sc = Spacecraft::reference();
        let i = sc.axes() * sc.distribution();
        assert!((i - Matrix3::identity()).abs().max() < 1e-14);
        let p = Spacecraft::pyramid4();
        let i = p.axes() * p.distribution();
        assert!((i - Matrix3::identity()).abs().max() < 1e-14);
    }

    #[test]
    fn rejects_dependent_axes_and_bad_values() {
        let mut w = [WheelParams::reference(Vector3::x()); 3];
        w[1].axis = Vector3::x();
        let e = Spacecraft::new(Matrix3::identity() * 10.0, w, 0.05).unwrap_err();
        assert!(matches!(
            e,
            Error::InvalidParameter {
                name: "wheels.axis",
                ..
            }
        ));
        let mut w = [
            WheelParams::reference(Vector3::x()),
            WheelParams::reference(Vector3::y()),
            WheelParams::reference(Vector3::z()),
        ];
        w[2].viscous = -1.0;
        let e = Spacecraft::new(Matrix3::identity() * 10.0, w, 0.05).unwrap_err();
        assert_eq!(
            e,
            Error::InvalidParameter {
                name: "viscous",
                wheel: 3,
                reason: "must be in [0, 0.1] N m s/rad"
            }
        );
        w[2].viscous = 0.0;
        let e = Spacecraft::new(-Matrix3::identity(), w, 0.05).unwrap_err();
        assert!(matches!(
            e,
            Error::InvalidParameter {
                name: "spacecraft.inertia",
                ..
            }
        ));
    }
}
