//! Shared by the integration tests and the criterion benches (included with
//! `#[path]`): spacecraft of any wheel count, simulated samples, and one
//! diagnoser step from a simulator sample.
#![allow(dead_code)]

use memmae::estimators::{Diagnoser, Report};
use memmae::models::dynamics::PlantState;
use memmae::models::spacecraft::pyramid_axes;
use memmae::models::{FaultKind, Spacecraft, WheelParams};
use memmae::sim::{ClosedLoop, Fault, Maneuver, Sample, SimConfig, Simulator};
use nalgebra::{Matrix3, SVector, Vector3};

/// N wheels: the reference triad, the pyramid, or N axes on the pyramid's
/// cone at equal azimuths.
pub fn spacecraft<const N: usize>() -> Spacecraft<N> {
    let axes: [Vector3<f64>; N] = match N {
        3 => core::array::from_fn(|i| Vector3::ith(i, 1.0)),
        4 => core::array::from_fn(|i| pyramid_axes()[i]),
        _ => core::array::from_fn(|i| {
            let tilt = (1.0f64 / 3.0f64.sqrt()).acos();
            let az = 2.0 * std::f64::consts::PI * i as f64 / N as f64;
            Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos())
        }),
    };
    Spacecraft::new(
        Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)),
        axes.map(WheelParams::reference),
        0.05,
    )
    .unwrap()
}

/// A fault that lasts from `onset` to `end` (`None`: to the end of the run).
pub fn fault(wheel: usize, kind: FaultKind, onset: f64, end: Option<f64>) -> Fault {
    Fault {
        wheel,
        kind,
        onset,
        end,
    }
}

/// `count` closed-loop samples of `sc` flying `maneuver`, starting with
/// the wheels at `wheel0` rad/s.
pub fn simulate_with<const N: usize>(
    sc: Spacecraft<N>,
    maneuver: Maneuver,
    faults: Vec<Fault>,
    count: usize,
    seed: u64,
    wheel0: [f64; N],
) -> Vec<Sample<N>> {
    let cfg = SimConfig {
        seed,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(sc, cfg, faults).unwrap();
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::zeros(),
        SVector::from(wheel0),
    ));
    let mut lp = ClosedLoop::with_default_gains(sim, maneuver);
    let mut out = Vec::with_capacity(count);
    lp.run(count, |s| out.push(*s));
    out
}

/// `seconds` of the reference spacecraft flying `maneuver` (10 Hz, both
/// ends included), the wheels starting at `wheel0` rad/s.
pub fn reference_from(
    maneuver: Maneuver,
    faults: Vec<Fault>,
    seconds: f64,
    seed: u64,
    wheel0: [f64; 3],
) -> Vec<Sample<3>> {
    let count = (seconds / 0.1).round() as usize + 1;
    simulate_with(
        Spacecraft::reference(),
        maneuver,
        faults,
        count,
        seed,
        wheel0,
    )
}

/// [`reference_from`] with the wheels at rest.
pub fn reference(
    maneuver: Maneuver,
    faults: Vec<Fault>,
    seconds: f64,
    seed: u64,
) -> Vec<Sample<3>> {
    reference_from(maneuver, faults, seconds, seed, [0.0; 3])
}

/// `count` samples of the sinusoidal maneuver with the wheels in `dead`
/// dead from the start (the benches' data).
pub fn samples<const N: usize>(dead: &[usize], count: usize) -> Vec<Sample<N>> {
    let faults = dead
        .iter()
        .map(|&w| fault(w, FaultKind::Dead, 0.0, None))
        .collect();
    simulate_with(
        spacecraft::<N>(),
        Maneuver::sinusoidal_default(),
        faults,
        count,
        0,
        [0.0; N],
    )
}

/// One diagnoser step on a simulator sample.
pub fn step<'a, const N: usize>(d: &'a mut dyn Diagnoser, s: &Sample<N>) -> &'a Report {
    let g = s.measurement.gyro;
    d.step_slices(
        s.measurement.t,
        &[g[0], g[1], g[2]],
        s.measurement.wheel_speed.as_slice(),
        s.cmd.as_slice(),
    )
    .unwrap()
}

/// Every report of a diagnoser over the samples.
pub fn run<const N: usize>(d: &mut dyn Diagnoser, samples: &[Sample<N>]) -> Vec<Report> {
    samples.iter().map(|s| *step(d, s)).collect()
}
