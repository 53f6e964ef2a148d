//! Attitude references (the method docs: Attitude control): hold, slew/pointing to a target, and a
//! sinusoidal maneuver with one sine per Euler angle.

use nalgebra::{Vector3, Vector4};

use crate::math::{quat_conj, quat_from_euler321, quat_mul, Quat};

/// An attitude reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Maneuver {
    /// Go to and hold the attitude given by Euler angles `[roll, pitch, yaw]`
    /// in degrees (3-2-1). Used for the slew and pointing scenarios.
    Target {
        /// Target `[roll, pitch, yaw]`, deg.
        euler_deg: [f64; 3],
    },
    /// Each Euler angle `amplitude_deg[i] * sin(2π t / period[i])`.
    Sinusoidal {
        /// Amplitudes `[roll, pitch, yaw]`, deg.
        amplitude_deg: [f64; 3],
        /// Periods, s.
        period: [f64; 3],
    },
}

impl Maneuver {
    /// The paper's sinusoidal maneuver with the defaults of the method docs: Attitude control.
    pub fn sinusoidal_default() -> Self {
        Maneuver::Sinusoidal {
            amplitude_deg: [20.0, 15.0, 25.0],
            period: [30.0, 40.0, 50.0],
        }
    }

    fn euler_rad(&self, t: f64) -> [f64; 3] {
        match *self {
            Maneuver::Target { euler_deg } => euler_deg.map(f64::to_radians),
            Maneuver::Sinusoidal {
                amplitude_deg,
                period,
            } => {
                let mut e = [0.0; 3];
                for i in 0..3 {
                    e[i] = amplitude_deg[i].to_radians()
                        * libm::sin(2.0 * core::f64::consts::PI * t / period[i]);
                }
                e
            }
        }
    }

    /// Reference attitude at `t`.
    pub fn attitude(&self, t: f64) -> Quat {
        let e = self.euler_rad(t);
        quat_from_euler321(e[0], e[1], e[2])
    }

    /// Reference attitude and its angular rate in reference axes at `t`,
    /// from `[ω; 0] = 2 q̇ ⊗ q⁻¹` with a central difference.
    pub fn reference(&self, t: f64) -> (Quat, Vector3<f64>) {
        let q = self.attitude(t);
        match self {
            Maneuver::Target { .. } => (q, Vector3::zeros()),
            Maneuver::Sinusoidal { .. } => {
                let h = 1e-4;
                let mut qp = self.attitude(t + h);
                let mut qm = self.attitude(t - h);
                // keep the hemisphere of q for the difference
                if qp.dot(&q) < 0.0 {
                    qp = -qp;
                }
                if qm.dot(&q) < 0.0 {
                    qm = -qm;
                }
                let qdot: Vector4<f64> = (qp - qm) / (2.0 * h);
                let w = quat_mul(&qdot, &quat_conj(&q)) * 2.0;
                (q, Vector3::new(w[0], w[1], w[2]))
            }
        }
    }
}
