//! Closed-loop simulation: attitude controller and maneuvers (the method docs: Attitude control), the
//! RK4 plant integrator with zero-order hold of commands, seeded sensors
//! (the method docs: Plant, sensors) and fault schedules (the method docs: Faults).
//!
//! The controller and maneuvers are `no_std`; the simulator, which owns a
//! random-number generator and a fault list, needs `std`.

pub mod controller;
pub mod maneuvers;
pub mod reconfiguration;
#[cfg(feature = "std")]
pub mod simulator;

pub use controller::{AttitudeController, ControllerGains};
pub use maneuvers::Maneuver;
pub use reconfiguration::{Reconfiguration, WheelAction};
#[cfg(feature = "std")]
pub use simulator::{
    ClosedLoop, Fault, Fdir, Measurement, Sample, SensorConfig, SimConfig, Simulator, SMOOTH_DT,
};
