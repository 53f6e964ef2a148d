//! Reaction-wheel torques: friction of paper eq. 5 with a smooth sign, and the
//! motor with its current and speed limits (the method docs: Plant).
//!
//! `tau_f(W) = b W + s(W) [c + d exp(-W² / ws²)]`, `s(W) = tanh(W / W_eps)`;
//! `tau_m = K i`, `i = clamp(tau_cmd / K_nominal, -i_max, i_max)`.

use super::faults::WheelHealth;
use super::spacecraft::WheelParams;

/// `(W / ws)²` beyond which the Stribeck term is taken as zero.
pub const STRIBECK_CUTOFF: f64 = 40.0;

/// A wheel's law with its divisions done once: the friction and motor
/// torques multiply by `1 / W_eps`, `1 / ws`, `1 / ws²` and `1 / K`
/// instead of dividing (on the Cortex-M4F a software division costs three
/// multiplications; the plant, the detector and the filters evaluate the
/// law every sample). [`Spacecraft::law`](super::Spacecraft::law) holds
/// the reciprocals; the free functions of this module build the law on
/// the spot and give the same numbers bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct WheelLaw<'a> {
    p: &'a WheelParams,
    inv: Reciprocals,
    inv_sign_eps: f64,
}

/// A wheel's `[1 / ws, 1 / ws², 1 / K]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reciprocals([f64; 3]);

impl Reciprocals {
    /// The reciprocals of wheel `p`'s parameters.
    pub fn new(p: &WheelParams) -> Self {
        let ws = p.stribeck_speed;
        Self([1.0 / ws, 1.0 / (ws * ws), 1.0 / p.motor_constant])
    }
}

impl<'a> WheelLaw<'a> {
    /// Wheel `p`'s law with its reciprocals `inv` ([`Reciprocals::new`]
    /// of `p`) and the smooth sign's `1 / W_eps`.
    pub fn new(p: &'a WheelParams, inv: Reciprocals, inv_sign_eps: f64) -> Self {
        Self {
            p,
            inv,
            inv_sign_eps,
        }
    }

    /// Wheel `p`'s law with smooth-sign width `sign_eps`, its reciprocals
    /// computed here (four divisions: for a law evaluated once).
    pub fn of(p: &'a WheelParams, sign_eps: f64) -> Self {
        Self::new(p, Reciprocals::new(p), 1.0 / sign_eps)
    }

    /// The same law with another smooth-sign width (the detector's
    /// sharpened one), given as `1 / W_eps`.
    pub fn with_inv_sign_eps(self, inv_sign_eps: f64) -> Self {
        Self {
            inv_sign_eps,
            ..self
        }
    }

    /// The wheel's parameters.
    pub fn params(&self) -> &'a WheelParams {
        self.p
    }

    /// `1 / W_eps`, `1 / ws` and `1 / ws²`: what the friction law
    /// multiplies by (for the filters' packs, which evaluate it for four
    /// filters at once).
    #[cfg(all(feature = "std", not(feature = "f32-filters")))]
    pub(crate) fn friction_reciprocals(&self) -> (f64, f64, f64) {
        (self.inv_sign_eps, self.inv.0[0], self.inv.0[1])
    }

    /// Friction torque (paper eq. 5), its derivative with respect to the
    /// speed, and the smooth sign `s(W)`, sharing one `tanh` and one `exp`.
    pub fn friction_parts(&self, viscous: f64, coulomb: f64, speed: f64) -> (f64, f64, f64) {
        let (f, s, stribeck) = self.friction_terms(viscous, coulomb, speed);
        let ds = (1.0 - s * s) * self.inv_sign_eps;
        let df =
            viscous + ds * (coulomb + stribeck) + s * stribeck * (-2.0 * speed * self.inv.0[1]);
        (f, df, s)
    }

    /// Friction torque, the smooth sign `s(W) = tanh(W / W_eps)` and the
    /// Stribeck excess `d exp(-(W/ws)^2)` it used, without the derivative
    /// (what [`Self::friction_parts`] adds): the same numbers, fewer
    /// operations where the derivative is not needed (the detector's
    /// residual and calibration).
    #[inline]
    pub fn friction_terms(&self, viscous: f64, coulomb: f64, speed: f64) -> (f64, f64, f64) {
        let s = libm::tanh(speed * self.inv_sign_eps);
        let x = speed * self.inv.0[0];
        // beyond 6.3 Stribeck speeds the term is below exp(-40) = 4e-18 of the
        // static excess: zero, without the exp
        let stribeck = if x * x > STRIBECK_CUTOFF {
            0.0
        } else {
            self.p.stribeck * libm::exp(-x * x)
        };
        (viscous * speed + s * (coulomb + stribeck), s, stribeck)
    }

    /// Current the driver commands for a torque command, after the current
    /// limit, A.
    #[inline]
    pub fn commanded_current(&self, torque_cmd: f64) -> f64 {
        let i_max = self.p.max_current;
        (torque_cmd * self.inv.0[2]).clamp(-i_max, i_max)
    }

    /// Motor torque delivered for a torque command, N m, with the wheel's
    /// health (dead, gain, bias faults) and the speed limit: at `|W| >=
    /// W_max` the motor gives no torque that would spin the wheel further.
    #[inline]
    pub fn motor_torque(&self, h: &WheelHealth, torque_cmd: f64, speed: f64) -> f64 {
        if h.dead {
            return 0.0;
        }
        let p = self.p;
        let tau = h.motor_scale * p.motor_constant * self.commanded_current(torque_cmd) + h.bias;
        if libm::fabs(speed) >= p.max_speed && tau * speed > 0.0 {
            0.0
        } else {
            tau
        }
    }

    /// Net torque on the wheel rotor, `tau_m - tau_f`, N m.
    #[inline]
    pub fn net_torque(&self, h: &WheelHealth, torque_cmd: f64, speed: f64) -> f64 {
        self.motor_torque(h, torque_cmd, speed) - self.friction_terms(h.viscous, h.coulomb, speed).0
    }
}

/// [`WheelLaw::friction_parts`] of wheel `p` with smooth-sign width `sign_eps`.
pub fn friction_parts(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> (f64, f64, f64) {
    WheelLaw::of(p, sign_eps).friction_parts(viscous, coulomb, speed)
}

/// [`WheelLaw::friction_terms`] of wheel `p` with smooth-sign width `sign_eps`.
pub fn friction_terms(
    p: &WheelParams,
    viscous: f64,
    coulomb: f64,
    speed: f64,
    sign_eps: f64,
) -> (f64, f64, f64) {
    WheelLaw::of(p, sign_eps).friction_terms(viscous, coulomb, speed)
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

/// [`WheelLaw::commanded_current`] of wheel `p`.
pub fn commanded_current(p: &WheelParams, torque_cmd: f64) -> f64 {
    WheelLaw::of(p, 1.0).commanded_current(torque_cmd)
}

/// [`WheelLaw::motor_torque`] of wheel `p`.
pub fn motor_torque(p: &WheelParams, h: &WheelHealth, torque_cmd: f64, speed: f64) -> f64 {
    WheelLaw::of(p, 1.0).motor_torque(h, torque_cmd, speed)
}

/// [`WheelLaw::net_torque`] of wheel `p` with smooth-sign width `sign_eps`.
pub fn net_torque(
    p: &WheelParams,
    h: &WheelHealth,
    torque_cmd: f64,
    speed: f64,
    sign_eps: f64,
) -> f64 {
    WheelLaw::of(p, sign_eps).net_torque(h, torque_cmd, speed)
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

    #[test]
    fn the_law_multiplies_by_reciprocals_and_agrees_with_dividing() {
        // the law's numbers against eq. 5 written with divisions, to a few
        // rounding errors
        let p = WheelParams::reference(Vector3::x());
        let (b, c, eps) = (4e-4, 3e-3, 0.05);
        let law = WheelLaw::of(&p, eps);
        for &w in &[
            -400.0, -30.0, -4.0, -0.3, -0.02, 0.0, 0.01, 2.0, 9.0, 31.0, 600.0,
        ] {
            let s = (w / eps).tanh();
            let x = w / p.stribeck_speed;
            let st = if x * x > STRIBECK_CUTOFF {
                0.0
            } else {
                p.stribeck * (-x * x).exp()
            };
            let f = b * w + s * (c + st);
            let df = b
                + (1.0 - s * s) / eps * (c + st)
                + s * st * (-2.0 * w / (p.stribeck_speed * p.stribeck_speed));
            let (lf, ldf, ls) = law.friction_parts(b, c, w);
            let scale = c + p.stribeck + b * w.abs();
            assert!((lf - f).abs() <= 1e-15 * scale, "friction at {w}");
            assert!(
                (ldf - df).abs() <= 1e-14 * (df.abs() + scale / eps),
                "slope at {w}"
            );
            assert!((ls - s).abs() <= 1e-15, "sign at {w}");
            // the free functions are this law, bit for bit
            let (ff, fdf, fs) = friction_parts(&p, b, c, w, eps);
            assert_eq!(
                [ff, fdf, fs].map(f64::to_bits),
                [lf, ldf, ls].map(f64::to_bits)
            );
            for &u in &[-1.0, -0.05, 0.0, 0.03, 0.3] {
                let i = (u / p.motor_constant).clamp(-p.max_current, p.max_current);
                let di = law.commanded_current(u) - i;
                assert!(di.abs() <= 1e-15 * p.max_current, "current at {u}");
            }
        }
    }
}
