//! Estimators: RLS (paper eqs. 6-7), EKF (eqs. 8-9), hypothesis bank
//! (eqs. 18-22), MEMMAE and the EMMAE baseline.

pub use crate::models::causes::Cause;

pub mod bank;
pub mod detector;
pub mod ekf;
pub mod emmae;
pub(crate) mod lanes;
pub mod memmae;
pub mod model;
pub mod options;
#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
pub(crate) mod pack_math;
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
pub(crate) mod pack_model;
pub mod real;
pub mod report;
pub mod rls;
pub mod screen;
#[cfg(feature = "std")]
pub mod sweep;

pub use bank::{Bank, BankConfig, ParameterTuning};
pub use detector::{DetectorConfig, WheelDetector};
pub use ekf::{Ekf, Innovation};
pub use emmae::{Emmae, EmmaeConfig};
pub use memmae::{Memmae, MemmaeConfig};
pub use model::{FilterModel, Hypothesis};
pub use report::{
    CauseSet, Decision, Diagnoser, Diagnosis, Event, EventKind, Report, WheelReport, WheelState,
    BANK_SIZE, MAX_WHEELS,
};
pub use rls::Rls;
pub use screen::{Screen, ScreenConfig, ScreenCounts};
#[cfg(feature = "std")]
pub use sweep::DetectionSweep;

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
