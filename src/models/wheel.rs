//! Reaction-wheel torques: friction of paper eq. 5 with a smooth sign, and the
//! motor with its current and speed limits (the method docs: Plant).
//!
//! `tau_f(W) = b W + s(W) [c + d exp(-W² / ws²)]`, `s(W) = tanh(W / W_eps)`;
//! `tau_m = K i`, `i = clamp(tau_cmd / K_nominal, -i_max, i_max)`.

use super::faults::WheelHealth;
use super::spacecraft::WheelParams;
use crate::math::smooth_sign;

/// `(W / ws)²` beyond which the Stribeck term is taken as zero.
pub const STRIBECK_CUTOFF: f64 = 40.0;

/// Friction torque (paper eq. 5), its derivative with respect to the
/// speed, and the smooth sign `s(W)`, sharing one `tanh` and one `exp`.
pub fn friction_parts(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> (f64, f64, f64) {
    let (f, s, stribeck) = friction_terms(p, viscous, coulomb, speed, sign_eps);
    let ds = (1.0 - s * s) / sign_eps;
    let df = viscous
        + ds * (coulomb + stribeck)
        + s * stribeck * (-2.0 * speed / (p.stribeck_speed * p.stribeck_speed));
    (f, df, s)
}

/// Friction torque, the smooth sign `s(W)` and the Stribeck excess
/// `d exp(-(W/ws)^2)` it used, without the derivative (what
/// [`friction_parts`] adds): the same numbers, fewer operations where the
/// derivative is not needed (the detector's residual and calibration).
#[inline]
pub fn friction_terms(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> (f64, f64, f64) {
    let s = smooth_sign(speed, sign_eps);
    let x = speed / p.stribeck_speed;
    // beyond 6.3 Stribeck speeds the term is below exp(-40) = 4e-18 of the
    // static excess: zero, without the exp
    let stribeck = if x * x > STRIBECK_CUTOFF {
        0.0
    } else {
        p.stribeck * libm::exp(-x * x)
    };
    (viscous * speed + s * (coulomb + stribeck), s, stribeck)
}

/// Friction torque opposing the wheel's rotation, N m (paper eq. 5).
pub fn friction_torque(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> f64 {
    friction_terms(p, viscous, coulomb, speed, sign_eps).0
}

/// Derivative of [`friction_torque`] with respect to the wheel speed.
pub fn friction_torque_derivative(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> f64 {
    friction_parts(p, viscous, coulomb, speed, sign_eps).1
}

/// Current the driver commands for a torque command, after the current limit, A.
pub fn commanded_current(p: &WheelParams, torque_cmd: f64) -> f64 {
    (torque_cmd / p.motor_constant).clamp(-p.max_current, p.max_current)
}

/// Motor torque delivered for a torque command, N m, with the wheel's health
/// (dead, gain, bias faults) and the speed limit: at `|W| >= W_max` the motor
/// gives no torque that would spin the wheel further.
pub fn motor_torque(p: &WheelParams, h: &WheelHealth, torque_cmd: f64, speed: f64) -> f64 {
    if h.dead {
        return 0.0;
    }
    let tau = h.motor_scale * p.motor_constant * commanded_current(p, torque_cmd) + h.bias;
    if libm::fabs(speed) >= p.max_speed && tau * speed > 0.0 {
        0.0
    } else {
        tau
    }
}

/// Net torque on the wheel rotor, `tau_m - tau_f`, N m.
pub fn net_torque(
    p: &WheelParams,
    h: &WheelHealth,
    torque_cmd: f64,
    speed: f64,
    sign_eps: f64,
) -> f64 {
    motor_torque(p, h, torque_cmd, speed)
        - friction_torque(p, h.viscous, h.coulomb, speed, sign_eps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn friction_matches_hand_values() {
        let p = WheelParams::reference(Vector3::x());
        // W = 100 rad/s: b W + tanh(2000) (c + d e^-400) = 4e-4 + 2e-3.
        let f = friction_torque(&p, p.viscous, p.coulomb, 100.0, 0.05);
        assert!((f - (4e-6 * 100.0 + 2e-3)).abs() < 1e-15);
        // W = -5 rad/s: -2e-5 - (2e-3 + 1e-3 / e).
        let f = friction_torque(&p, p.viscous, p.coulomb, -5.0, 0.05);
        let expected = -2e-5 - (2e-3 + 1e-3 * (-1.0f64).exp());
        assert!((f - expected).abs() < 1e-15);
        assert_eq!(friction_torque(&p, p.viscous, p.coulomb, 0.0, 0.05), 0.0);
    }

    #[test]
    fn friction_derivative_matches_finite_difference() {
        let p = WheelParams::reference(Vector3::x());
        for &w in &[-30.0, -4.0, -0.02, 0.0, 0.03, 2.0, 250.0] {
            let h = 1e-6;
            let fd = (friction_torque(&p, 4e-4, 3e-3, w + h, 0.05)
                - friction_torque(&p, 4e-4, 3e-3, w - h, 0.05))
                / (2.0 * h);
            let an = friction_torque_derivative(&p, 4e-4, 3e-3, w, 0.05);
            assert!(
                (fd - an).abs() < 1e-6 * (1.0 + an.abs()),
                "w={w}: {fd} vs {an}"
            );
        }
    }

    #[test]
    fn motor_limits() {
        let p = WheelParams::reference(Vector3::x());
        let h = WheelHealth::nominal(&p);
        assert_eq!(motor_torque(&p, &h, 1.0, 0.0), 0.2);
        assert_eq!(motor_torque(&p, &h, -0.05, 0.0), -0.05);
        assert_eq!(motor_torque(&p, &h, 0.05, p.max_speed), 0.0);
        assert_eq!(motor_torque(&p, &h, -0.05, p.max_speed), -0.05);
    }
}
