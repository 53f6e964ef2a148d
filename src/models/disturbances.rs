//! External disturbance torques `M_ext` (paper eq. 2): gravity gradient,
//! aerodynamic, solar radiation pressure and a residual magnetic dipole in a
//! tilted-free dipole field, on a circular orbit. Simple models, each
//! switchable; defaults give torques of order 1e-7 to 1e-5 N m (the method docs: Plant).

use nalgebra::{Matrix3, Vector3};

use crate::math::{quat_to_dcm, Quat};

/// Earth's gravitational parameter, m³/s².
pub const MU_EARTH: f64 = 3.986_004_418e14;
/// Earth's mean radius, m.
pub const R_EARTH: f64 = 6.371e6;

/// Disturbance-torque model and its switches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbances {
    /// Gravity-gradient torque on.
    pub gravity_gradient: bool,
    /// Aerodynamic torque on.
    pub aerodynamic: bool,
    /// Solar-pressure torque on.
    pub solar_pressure: bool,
    /// Residual-magnetic-dipole torque on.
    pub magnetic: bool,
    /// Orbit altitude, m (circular orbit).
    pub altitude: f64,
    /// Orbit inclination, rad.
    pub inclination: f64,
    /// Atmospheric density at the altitude, kg/m³.
    pub air_density: f64,
    /// Drag coefficient.
    pub drag_coefficient: f64,
    /// Projected area for drag and solar pressure, m².
    pub area: f64,
    /// Centre of pressure relative to the centre of mass, body axes, m.
    pub center_of_pressure: Vector3<f64>,
    /// Solar reflectivity coefficient (force factor `1 + reflectivity`).
    pub reflectivity: f64,
    /// Residual magnetic dipole, body axes, A m².
    pub dipole: Vector3<f64>,
}

impl Default for Disturbances {
    fn default() -> Self {
        Self {
            gravity_gradient: true,
            aerodynamic: true,
            solar_pressure: true,
            magnetic: true,
            altitude: 500e3,
            inclination: 97.4f64.to_radians(),
            air_density: 2e-13,
            drag_coefficient: 2.2,
            area: 0.5,
            center_of_pressure: Vector3::new(0.05, 0.02, -0.03),
            reflectivity: 0.6,
            dipole: Vector3::new(0.05, -0.05, 0.05),
        }
    }
}

impl Disturbances {
    /// All disturbances switched off (`M_ext = 0`).
    pub fn none() -> Self {
        Self {
            gravity_gradient: false,
            aerodynamic: false,
            solar_pressure: false,
            magnetic: false,
            ..Self::default()
        }
    }

    /// Whether any disturbance is on.
    pub fn any(&self) -> bool {
        self.gravity_gradient || self.aerodynamic || self.solar_pressure || self.magnetic
    }

    /// External torque in body axes at time `t` for attitude `q`, N m.
    pub fn torque(&self, t: f64, q: &Quat, inertia: &Matrix3<f64>) -> Vector3<f64> {
        if !self.any() {
            return Vector3::zeros();
        }
        let r = R_EARTH + self.altitude;
        let n = libm::sqrt(MU_EARTH / (r * r * r));
        let u = n * t;
        let (su, cu) = (libm::sin(u), libm::cos(u));
        let (si, ci) = (libm::sin(self.inclination), libm::cos(self.inclination));
        let r_hat = Vector3::new(cu, ci * su, si * su);
        let v_hat = Vector3::new(-su, ci * cu, si * cu);
        let a = quat_to_dcm(q);
        let mut m = Vector3::zeros();
        if self.gravity_gradient {
            let rb = a * r_hat;
            m += rb.cross(&(inertia * rb)) * (3.0 * MU_EARTH / (r * r * r));
        }
        if self.aerodynamic {
            let v = n * r;
            let force =
                -(a * v_hat) * (0.5 * self.air_density * v * v * self.drag_coefficient * self.area);
            m += self.center_of_pressure.cross(&force);
        }
        if self.solar_pressure {
            const SOLAR_PRESSURE: f64 = 4.56e-6; // N/m² at 1 AU
            let sun_b = a * Vector3::x();
            let force = -sun_b * (SOLAR_PRESSURE * (1.0 + self.reflectivity) * self.area);
            m += self.center_of_pressure.cross(&force);
        }
        if self.magnetic {
            const B0: f64 = 3.12e-5; // T, equatorial surface field
            let m_hat = -Vector3::z();
            let scale = B0 * (R_EARTH / r) * (R_EARTH / r) * (R_EARTH / r);
            let b_i = (r_hat * (3.0 * m_hat.dot(&r_hat)) - m_hat) * scale;
            m += self.dipole.cross(&(a * b_i));
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat_from_euler321;

    #[test]
    fn magnitudes_are_of_the_specified_order() {
        let d = Disturbances::default();
        let j = Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0));
        let q = quat_from_euler321(0.3, 0.2, 0.1);
        let mut peak: f64 = 0.0;
        for k in 0..600 {
            peak = peak.max(d.torque(k as f64 * 10.0, &q, &j).norm());
        }
        assert!(peak > 1e-7 && peak < 1e-4, "peak disturbance {peak}");
        assert_eq!(Disturbances::none().torque(3.0, &q, &j), Vector3::zeros());
    }

    #[test]
    fn gravity_gradient_vanishes_on_principal_axes() {
        let d = Disturbances {
            gravity_gradient: true,
            ..Disturbances::none()
        };
        let j = Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0));
        // At t = 0 the radius is inertial x; identity attitude puts it on a
        // principal axis, where the gravity-gradient torque is zero.
        let m = d.torque(0.0, &crate::math::quat_identity(), &j);
        assert!(m.norm() < 1e-20);
    }
}
