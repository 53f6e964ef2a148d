//! Fault kinds of the method docs: Faults (paper §2.2) and the effective wheel parameters
//! they produce.

use super::causes::Cause;
use super::spacecraft::WheelParams;

/// One fault kind with its magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// No current reaches the motor: `tau_m = 0` (cause letter K).
    Dead,
    /// Decreased reaction torque: `K -> alpha K`, `0 <= alpha < 1` (cause K).
    Gain(f64),
    /// Bearing friction rise: `b -> b_new`, N m s/rad (cause b).
    Viscous(f64),
    /// Dry friction rise: `c -> c_new`, N m (cause c).
    Coulomb(f64),
    /// Continuous unwanted torque `tau_m += tau_bias`, N m (cause bias).
    Bias(f64),
}

impl FaultKind {
    /// The kind names used in files and on the command line.
    pub const NAMES: [&'static str; 5] = ["dead", "gain", "viscous", "coulomb", "bias"];

    /// The kind called `name` with `magnitude` (ignored for `dead`).
    pub fn from_name(name: &str, magnitude: f64) -> Option<Self> {
        Some(match name {
            "dead" => FaultKind::Dead,
            "gain" => FaultKind::Gain(magnitude),
            "viscous" => FaultKind::Viscous(magnitude),
            "coulomb" => FaultKind::Coulomb(magnitude),
            "bias" => FaultKind::Bias(magnitude),
            _ => return None,
        })
    }

    /// The diagnosis cause letter of the paper (`K`, `b`, `c`, `bias`).
    pub fn cause(&self) -> Cause {
        match self {
            FaultKind::Dead | FaultKind::Gain(_) => Cause::MotorConstant,
            FaultKind::Viscous(_) => Cause::Viscous,
            FaultKind::Coulomb(_) => Cause::Coulomb,
            FaultKind::Bias(_) => Cause::Bias,
        }
    }
}

/// Effective, possibly faulty, parameters of one wheel at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelHealth {
    /// No motor torque at all.
    pub dead: bool,
    /// Multiplier of the motor constant (1 nominal).
    pub motor_scale: f64,
    /// Added motor torque, N m.
    pub bias: f64,
    /// Viscous friction coefficient in force, N m s/rad.
    pub viscous: f64,
    /// Coulomb friction in force, N m.
    pub coulomb: f64,
}

impl WheelHealth {
    /// A healthy wheel.
    pub fn nominal(p: &WheelParams) -> Self {
        Self {
            dead: false,
            motor_scale: 1.0,
            bias: 0.0,
            viscous: p.viscous,
            coulomb: p.coulomb,
        }
    }

    /// Applies one active fault.
    pub fn apply(&mut self, kind: &FaultKind) {
        match *kind {
            FaultKind::Dead => self.dead = true,
            FaultKind::Gain(alpha) => self.motor_scale *= alpha,
            FaultKind::Viscous(b) => self.viscous = b,
            FaultKind::Coulomb(c) => self.coulomb = c,
            FaultKind::Bias(t) => self.bias += t,
        }
    }

    /// Whether any parameter differs from the healthy wheel.
    pub fn is_faulty(&self, p: &WheelParams) -> bool {
        *self != Self::nominal(p)
    }
}
