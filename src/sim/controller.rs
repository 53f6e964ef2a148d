//! Quaternion-error PID attitude controller with anti-windup and
//! minimum-norm torque distribution (the method docs: Attitude control).
//!
//! `δq = q ⊗ q_ref⁻¹`, `τ = −Kp sgn(δq4) δq_vec − Kd (ω − A(δq) ω_ref) − Ki ∫ sgn(δq4) δq_vec dt`.
//! Wheel commands are `−Aᵀ(AAᵀ)⁻¹ τ` (the body feels `−A τ_wheel`); if any wheel exceeds its torque limit,
//! the whole command is scaled down so the torque direction is kept
//! (per-wheel saturation that does not rotate the control torque). The
//! integral is frozen while saturated and bounded in norm (anti-windup).

use nalgebra::{SVector, Vector3};

use crate::math::{quat_conj, quat_mul, quat_to_dcm, Quat};
use crate::models::Spacecraft;

/// The factor by which wheel commands exceed their limits (at least 1): a
/// command over the limit is divided by it as a whole, keeping the torque's
/// direction.
pub fn saturation_scale<const N: usize>(cmd: &SVector<f64, N>, limits: &SVector<f64, N>) -> f64 {
    let mut scale: f64 = 1.0;
    for i in 0..N {
        scale = scale.max(libm::fabs(cmd[i]) / limits[i]);
    }
    scale
}

/// Controller gains (diagonal, body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerGains {
    /// Proportional gain on the error quaternion's vector part, N m.
    pub kp: Vector3<f64>,
    /// Derivative gain on the rate error, N m s.
    pub kd: Vector3<f64>,
    /// Integral gain, N m / s.
    pub ki: Vector3<f64>,
    /// Bound on the norm of the integral state, s.
    pub integral_limit: f64,
}

impl ControllerGains {
    /// Gains placing each axis at natural frequency `wn` (rad/s) and damping
    /// `zeta` for the diagonal of the inertia: `Kp = 2 J wn²` (the error's
    /// vector part is half the angle), `Kd = 2 zeta wn J`, `Ki = 0.1 wn Kp`.
    pub fn from_bandwidth<const N: usize>(sc: &Spacecraft<N>, wn: f64, zeta: f64) -> Self {
        let j = sc.inertia().diagonal();
        let kp = j * (2.0 * wn * wn);
        Self {
            kp,
            kd: j * (2.0 * zeta * wn),
            ki: kp * (0.1 * wn),
            integral_limit: 0.05,
        }
    }
}

/// The attitude controller's state.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeController<const N: usize> {
    gains: ControllerGains,
    limits: SVector<f64, N>,
    integral: Vector3<f64>,
    torque: Vector3<f64>,
}

impl<const N: usize> AttitudeController<N> {
    /// A controller for the spacecraft, with each wheel limited to `K i_max`.
    pub fn new(sc: &Spacecraft<N>, gains: ControllerGains) -> Self {
        let limits = SVector::from_fn(|i, _| sc.wheels()[i].max_torque());
        Self {
            gains,
            limits,
            integral: Vector3::zeros(),
            torque: Vector3::zeros(),
        }
    }

    /// Gains in use.
    pub fn gains(&self) -> &ControllerGains {
        &self.gains
    }

    /// One control sample: wheel torque commands, N m.
    pub fn update(
        &mut self,
        sc: &Spacecraft<N>,
        dt: f64,
        q: &Quat,
        w: &Vector3<f64>,
        q_ref: &Quat,
        w_ref: &Vector3<f64>,
    ) -> SVector<f64, N> {
        self.update_allocated(sc.distribution(), dt, q, w, q_ref, w_ref)
    }

    /// The body torque the last update asked for, N m (before allocation
    /// and saturation).
    pub fn torque(&self) -> Vector3<f64> {
        self.torque
    }

    /// [`Self::update`] with another torque allocation (`N × 3`, body
    /// torque to wheel torques before the reaction's sign), such as the one
    /// of a [`super::Reconfiguration`] after a wheel was taken out.
    pub fn update_allocated(
        &mut self,
        allocation: &nalgebra::SMatrix<f64, N, 3>,
        dt: f64,
        q: &Quat,
        w: &Vector3<f64>,
        q_ref: &Quat,
        w_ref: &Vector3<f64>,
    ) -> SVector<f64, N> {
        let dq = quat_mul(q, &quat_conj(q_ref));
        let s = if dq[3] < 0.0 { -1.0 } else { 1.0 };
        let e = Vector3::new(dq[0], dq[1], dq[2]) * s;
        let w_err = w - quat_to_dcm(&dq) * w_ref;
        let g = &self.gains;
        let tau = -g.kp.component_mul(&e)
            - g.kd.component_mul(&w_err)
            - g.ki.component_mul(&self.integral);
        self.torque = tau;
        // The wheels' reaction on the body is `−A τ_wheel` (the method docs: Plant), so the
        // wheel torques that give the body torque `tau` are `−Aᵀ(AAᵀ)⁻¹ tau`.
        let mut cmd = -(allocation * tau);
        let scale = saturation_scale(&cmd, &self.limits);
        if scale > 1.0 {
            cmd /= scale;
        } else {
            self.integral += e * dt;
            let n = self.integral.norm();
            if n > g.integral_limit {
                self.integral *= g.integral_limit / n;
            }
        }
        cmd
    }
}
