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

pub mod bank;
pub mod detector;
pub mod ekf;
pub mod emmae;
pub mod memmae;
pub mod model;
pub mod rls;

pub use bank::{Bank, BankConfig, ParameterTuning};
pub use detector::{DetectorConfig, WheelDetector};
pub use ekf::{Ekf, Innovation};
pub use emmae::{Emmae, EmmaeConfig, EmmaeOutput};
pub use memmae::{CauseSet, Decision, Diagnosis, Memmae, MemmaeConfig, MemmaeOutput, WheelReport};
pub use model::{FilterModel, Hypothesis};
pub use rls::Rls;

/// MEMMAE for the 3-wheel triad (state 7, observation 6).
pub type Memmae3 = Memmae<3, 7, 6>;
/// MEMMAE for 4 wheels.
pub type Memmae4 = Memmae<4, 8, 7>;
/// EMMAE (N + 1 filters) for 3 wheels.
pub type Emmae3 = Emmae<3, 7, 6, 4>;
/// Full-diagnostic EMMAE (4 N + 1 filters) for 3 wheels.
pub type EmmaeFull3 = Emmae<3, 7, 6, 13>;
/// EMMAE for 4 wheels.
pub type Emmae4 = Emmae<4, 8, 7, 5>;
/// Full-diagnostic EMMAE for 4 wheels.
pub type EmmaeFull4 = Emmae<4, 8, 7, 17>;
