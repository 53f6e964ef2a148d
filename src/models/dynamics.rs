//! Coupled rigid-body and reaction-wheel dynamics (the method docs: Plant; paper eqs. 1, 3, 5).
//!
//! ```text
//! H            = J ω + A (Js ∘ W)
//! J_b dω/dt    = M_ext − ω × H − A τ,            J_b = J − Σ Js_i a_i a_iᵀ
//! Js_i dW_i/dt = τ_i − Js_i a_iᵀ dω/dt,          τ_i = τ_m,i − τ_f,i(W_i)
//! dq/dt        = ½ Ω(ω) q
//! ```
//! `W` is the wheel speed relative to the body. These equations conserve the
//! inertial angular momentum `A(q)ᵀ H` exactly when `M_ext = 0`.

use nalgebra::{SVector, Vector3};

use super::faults::WheelHealth;
use super::spacecraft::Spacecraft;
use crate::math::{quat_rate, Quat};

/// Plant state: attitude, body rate and wheel speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState<const N: usize> {
    /// Attitude quaternion (inertial to body, scalar last).
    pub q: Quat,
    /// Body rate ω, rad/s.
    pub w: Vector3<f64>,
    /// Wheel speeds relative to the body, rad/s.
    pub wheel_speed: SVector<f64, N>,
}

/// Time derivative of a [`PlantState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDerivative<const N: usize> {
    /// dq/dt.
    pub dq: Quat,
    /// dω/dt.
    pub dw: Vector3<f64>,
    /// dW/dt.
    pub dwheel: SVector<f64, N>,
}

impl<const N: usize> PlantState<N> {
    /// At rest in the given attitude with the wheels at the given speeds.
    pub fn new(q: Quat, w: Vector3<f64>, wheel_speed: SVector<f64, N>) -> Self {
        Self { q, w, wheel_speed }
    }

    /// `self + h * d`.
    pub fn advanced(&self, d: &StateDerivative<N>, h: f64) -> Self {
        Self {
            q: self.q + d.dq * h,
            w: self.w + d.dw * h,
            wheel_speed: self.wheel_speed + d.dwheel * h,
        }
    }
}

/// Body acceleration for given net wheel torques `tau` and external torque.
pub fn body_acceleration<const N: usize>(
    sc: &Spacecraft<N>,
    w: &Vector3<f64>,
    wheel_speed: &SVector<f64, N>,
    tau: &SVector<f64, N>,
    m_ext: &Vector3<f64>,
) -> Vector3<f64> {
    let h = sc.momentum(w, wheel_speed);
    sc.body_inertia_inv() * (m_ext - w.cross(&h) - sc.axes() * tau)
}

/// Net torque on every wheel rotor for the commands and health given.
pub fn wheel_torques<const N: usize>(
    sc: &Spacecraft<N>,
    wheel_speed: &SVector<f64, N>,
    cmd: &SVector<f64, N>,
    health: &[WheelHealth; N],
) -> SVector<f64, N> {
    SVector::from_fn(|i, _| sc.law(i).net_torque(&health[i], cmd[i], wheel_speed[i]))
}

/// Full plant derivative.
pub fn derivative<const N: usize>(
    sc: &Spacecraft<N>,
    x: &PlantState<N>,
    cmd: &SVector<f64, N>,
    health: &[WheelHealth; N],
    m_ext: &Vector3<f64>,
) -> StateDerivative<N> {
    let tau = wheel_torques(sc, &x.wheel_speed, cmd, health);
    let dw = body_acceleration(sc, &x.w, &x.wheel_speed, &tau, m_ext);
    let dwheel = SVector::from_fn(|i, _| {
        let p = &sc.wheels()[i];
        tau[i] / p.inertia - p.axis.dot(&dw)
    });
    StateDerivative {
        dq: quat_rate(&x.w, &x.q),
        dw,
        dwheel,
    }
}
