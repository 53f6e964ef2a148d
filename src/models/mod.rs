//! Physical models: spacecraft and wheels (the method docs: Plant), friction (paper eq. 5),
//! faults (the method docs: Faults), external disturbances, and the coupled dynamics that
//! both the simulator and the estimators use.

pub mod causes;
pub mod disturbances;
pub mod dynamics;
pub mod faults;
pub mod spacecraft;
pub mod wheel;

pub use causes::{Cause, CauseInfo, CAUSE_COUNT, CAUSE_TABLE};
pub use disturbances::Disturbances;
pub use dynamics::{PlantState, StateDerivative};
pub use faults::{FaultKind, WheelHealth};
pub use spacecraft::{Spacecraft, WheelParams};
