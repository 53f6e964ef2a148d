//! Estimators: RLS (paper eqs. 6-7), EKF (eqs. 8-9), hypothesis bank
//! (eqs. 18-22), MEMMAE and the EMMAE baseline.

/// A diagnosis cause (paper §3: the parameter that changed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Cause {
    /// Motor constant `K` (dead wheel or decreased reaction torque).
    MotorConstant,
    /// Viscous friction `b`.
    Viscous,
    /// Coulomb friction `c`.
    Coulomb,
    /// Bias torque.
    Bias,
}

impl Cause {
    /// The letter used in reports: `K`, `b`, `c`, `bias`.
    pub fn letter(&self) -> &'static str {
        match self {
            Cause::MotorConstant => "K",
            Cause::Viscous => "b",
            Cause::Coulomb => "c",
            Cause::Bias => "bias",
        }
    }
}
