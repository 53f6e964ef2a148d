//! `memmae._core.Simulator`: the closed-loop simulator, streaming (`step`) and
//! batch (`run`, GIL released). Both call the same `ClosedLoop::step`, so they
//! give identical numbers for the same seed.

use nalgebra::{SVector, Vector3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::errors::input_error;
use super::spacecraft::{AnySpacecraft, PySpacecraft};
use super::{dispatch, map_variant};
use crate::estimators::MemmaeConfig;
use crate::models::{Disturbances, FaultKind};
use crate::sim::{
    ClosedLoop, ControllerGains, Fault, Maneuver, Sample, SensorConfig, SimConfig, Simulator,
    WheelAction,
};

/// A closed loop of any supported wheel count. Its size is the largest
/// variant's (under 3 KB), held once inside each Python simulator object:
/// boxing the variants would only add an indirection to every step.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum AnyLoop {
    /// 3 wheels.
    N3(ClosedLoop<3>),
    /// 4 wheels.
    N4(ClosedLoop<4>),
    /// 5 wheels.
    N5(ClosedLoop<5>),
    /// 6 wheels.
    N6(ClosedLoop<6>),
    /// 7 wheels.
    N7(ClosedLoop<7>),
    /// 8 wheels.
    N8(ClosedLoop<8>),
}

/// Fault as passed from Python: `(wheel 1-based, kind, magnitude, onset, end)`.
type PyFault = (usize, String, f64, f64, Option<f64>);

fn parse_fault(f: &PyFault, n: usize) -> PyResult<Fault> {
    let (wheel, kind, magnitude, onset, end) = f;
    if *wheel < 1 || *wheel > n {
        return Err(input_error(format!(
            "faults: wheel {wheel} out of range 1..{n}"
        )));
    }
    let kind = FaultKind::from_name(kind, *magnitude).ok_or_else(|| {
        input_error(format!(
            "faults: unknown fault kind {kind:?} (expected one of {})",
            FaultKind::NAMES.join(", ")
        ))
    })?;
    Ok(Fault {
        wheel: wheel - 1,
        kind,
        onset: *onset,
        end: *end,
    })
}

fn parse_maneuver(kind: &str, a: [f64; 3], b: [f64; 3]) -> PyResult<Maneuver> {
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return Err(input_error("maneuver: values must be finite"));
    }
    match kind {
        "target" => Ok(Maneuver::Target { euler_deg: a }),
        "sinusoidal" => {
            if b.iter().any(|p| *p <= 0.0) {
                return Err(input_error("maneuver: sinusoid periods must be positive"));
            }
            Ok(Maneuver::Sinusoidal {
                amplitude_deg: a,
                period: b,
            })
        }
        other => Err(input_error(format!(
            "maneuver: unknown kind {other:?} (expected target or sinusoidal)"
        ))),
    }
}

fn build_loop<const N: usize>(
    sc: &crate::models::Spacecraft<N>,
    cfg: SimConfig,
    faults: &[PyFault],
    maneuver: Maneuver,
    bandwidth: f64,
    damping: f64,
) -> PyResult<ClosedLoop<N>> {
    let faults = faults
        .iter()
        .map(|f| parse_fault(f, N))
        .collect::<PyResult<Vec<_>>>()?;
    if !(bandwidth.is_finite() && bandwidth > 0.0 && damping.is_finite() && damping > 0.0) {
        return Err(input_error("bandwidth and damping must be positive"));
    }
    let sim = Simulator::new(sc.clone(), cfg, faults)?;
    let gains = ControllerGains::from_bandwidth(sc, bandwidth, damping);
    Ok(ClosedLoop::new(sim, gains, maneuver))
}

/// One closed-loop sample (see `memmae.Simulator.step`).
#[pyclass(name = "SimSample", module = "memmae._core", frozen, get_all)]
pub struct PySimSample {
    /// Sample time, s.
    t: f64,
    /// Gyro reading, rad/s.
    gyro: Vec<f64>,
    /// Star-tracker quaternion.
    attitude: Vec<f64>,
    /// Tachometer readings, rad/s.
    wheel_speed: Vec<f64>,
    /// Commanded wheel torques issued at t, N m.
    cmd: Vec<f64>,
    /// True attitude.
    q_true: Vec<f64>,
    /// True body rate, rad/s.
    w_true: Vec<f64>,
    /// True wheel speeds, rad/s.
    wheel_speed_true: Vec<f64>,
    /// Which wheels are faulty at t.
    faulty: Vec<bool>,
    /// FDIR action code per wheel after this sample (0 nominal, 1 excluded,
    /// 2 weighted, 3 friction fed forward, 4 bias fed forward).
    action: Vec<i8>,
    /// Whether this sample's report changed an action.
    reconfigured: bool,
}

fn to_sample<const N: usize>(s: &Sample<N>) -> PySimSample {
    let m = &s.measurement;
    PySimSample {
        t: m.t,
        gyro: m.gyro.iter().copied().collect(),
        attitude: m.attitude.iter().copied().collect(),
        wheel_speed: m.wheel_speed.iter().copied().collect(),
        cmd: s.cmd.iter().copied().collect(),
        q_true: s.truth.q.iter().copied().collect(),
        w_true: s.truth.w.iter().copied().collect(),
        wheel_speed_true: s.truth.wheel_speed.iter().copied().collect(),
        faulty: s.faulty.to_vec(),
        action: s.actions.iter().map(action_code).collect(),
        reconfigured: s.reconfigured,
    }
}

#[pymethods]
impl PySimSample {
    fn __repr__(&self) -> String {
        format!("SimSample(t={})", self.t)
    }
}

/// Columns of a batch run, row-major, filled in Rust without the GIL.
#[derive(Default)]
struct Columns {
    t: Vec<f64>,
    gyro: Vec<f64>,
    attitude: Vec<f64>,
    wheel_speed: Vec<f64>,
    cmd: Vec<f64>,
    q_true: Vec<f64>,
    w_true: Vec<f64>,
    wheel_speed_true: Vec<f64>,
    faulty: Vec<bool>,
    action: Vec<i8>,
    reconfigured: Vec<bool>,
}

/// The recovery action's code in `run()["action"]`: 0 nominal, 1
/// excluded, 2 weighted (weak motor), 3 friction fed forward, 4 bias fed
/// forward.
fn action_code(a: &WheelAction) -> i8 {
    match a {
        WheelAction::Nominal => 0,
        WheelAction::Excluded => 1,
        WheelAction::Weak(_) => 2,
        WheelAction::Friction { .. } => 3,
        WheelAction::Bias(_) => 4,
    }
}

impl Columns {
    fn push<const N: usize>(&mut self, s: &Sample<N>) {
        let m = &s.measurement;
        self.t.push(m.t);
        self.gyro.extend(m.gyro.iter());
        self.attitude.extend(m.attitude.iter());
        self.wheel_speed.extend(m.wheel_speed.iter());
        self.cmd.extend(s.cmd.iter());
        self.q_true.extend(s.truth.q.iter());
        self.w_true.extend(s.truth.w.iter());
        self.wheel_speed_true.extend(s.truth.wheel_speed.iter());
        self.faulty.extend(s.faulty.iter());
        self.action.extend(s.actions.iter().map(action_code));
        self.reconfigured.push(s.reconfigured);
    }
}

fn matrix<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    cols: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let rows = v.len() / cols.max(1);
    let a = Array2::from_shape_vec((rows, cols), v).map_err(|e| input_error(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The closed-loop simulator (see `memmae.Simulator`).
#[pyclass(name = "Simulator", module = "memmae._core")]
pub struct PySimulator {
    inner: AnyLoop,
    n: usize,
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (spacecraft, *, maneuver, faults, seed, plant_dt, smooth_dt, dt, gyro_noise, gyro_bias, wheel_speed_noise, attitude_noise, disturbances, bandwidth, damping, fdir = false, schedule = Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        spacecraft: &PySpacecraft,
        maneuver: (String, [f64; 3], [f64; 3]),
        faults: Vec<PyFault>,
        seed: u64,
        plant_dt: f64,
        smooth_dt: f64,
        dt: f64,
        gyro_noise: f64,
        gyro_bias: [f64; 3],
        wheel_speed_noise: f64,
        attitude_noise: f64,
        disturbances: [bool; 4],
        bandwidth: f64,
        damping: f64,
        fdir: bool,
        schedule: Vec<(f64, String, [f64; 3], [f64; 3])>,
    ) -> PyResult<Self> {
        let maneuver = parse_maneuver(&maneuver.0, maneuver.1, maneuver.2)?;
        let later = schedule
            .iter()
            .map(|(start, kind, a, b)| Ok((*start, parse_maneuver(kind, *a, *b)?)))
            .collect::<PyResult<Vec<_>>>()?;
        let cfg = SimConfig {
            plant_dt,
            smooth_dt,
            sensors: SensorConfig {
                dt,
                gyro_noise,
                gyro_bias: Vector3::from(gyro_bias),
                wheel_speed_noise,
                attitude_noise,
            },
            disturbances: Disturbances {
                gravity_gradient: disturbances[0],
                aerodynamic: disturbances[1],
                solar_pressure: disturbances[2],
                magnetic: disturbances[3],
                ..Disturbances::default()
            },
            seed,
        };
        let mut inner = map_variant!(AnySpacecraft => AnyLoop, &spacecraft.inner, s =>
            build_loop(s, cfg.clone(), &faults, maneuver, bandwidth, damping)?
                .with_schedule(later.clone())?);
        if fdir {
            // MEMMAE on the plant's own model and sensors, in the loop
            let m = MemmaeConfig {
                gyro_noise,
                wheel_speed_noise,
                dt,
                ..MemmaeConfig::default()
            };
            let d = super::estimators::build_memmae(&spacecraft.inner, m).map_err(|e| {
                input_error(format!(
                    "fdir: the diagnoser in the loop cannot be built: {e}"
                ))
            })?;
            inner = match inner {
                AnyLoop::N3(l) => AnyLoop::N3(l.with_fdir(d)),
                AnyLoop::N4(l) => AnyLoop::N4(l.with_fdir(d)),
                AnyLoop::N5(l) => AnyLoop::N5(l.with_fdir(d)),
                AnyLoop::N6(l) => AnyLoop::N6(l.with_fdir(d)),
                AnyLoop::N7(l) => AnyLoop::N7(l.with_fdir(d)),
                AnyLoop::N8(l) => AnyLoop::N8(l.with_fdir(d)),
            };
        }
        let n = spacecraft.inner_wheel_count();
        Ok(Self { inner, n })
    }

    /// Time of the next sample, s.
    #[getter]
    fn t(&self) -> f64 {
        dispatch!(AnyLoop, &self.inner, l => l.simulator().time())
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.n
    }

    /// One sample: measure, command (the built-in controller's, or `cmd`),
    /// then advance the plant by one sample time.
    #[pyo3(signature = (cmd = None))]
    fn step(&mut self, cmd: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<PySimSample> {
        let cmd: Option<Vec<f64>> = match cmd {
            None => None,
            Some(c) => {
                let v = c.as_array();
                if v.len() != self.n {
                    return Err(input_error(format!(
                        "cmd: expected {} values, got {}",
                        self.n,
                        v.len()
                    )));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(input_error("cmd: values must be finite"));
                }
                Some(v.to_vec())
            }
        };
        Ok(dispatch!(AnyLoop, &mut self.inner, l => {
            let c = cmd.as_ref().map(|v| SVector::from_iterator(v.iter().copied()));
            to_sample(&l.step(c.as_ref()))
        }))
    }

    /// `samples` closed-loop samples as a dict of numpy arrays (rows are
    /// samples), computed in Rust with the GIL released.
    fn run<'py>(&mut self, py: Python<'py>, samples: usize) -> PyResult<Bound<'py, PyDict>> {
        let inner = &mut self.inner;
        let cols = py.detach(move || {
            let mut c = Columns::default();
            dispatch!(AnyLoop, inner, l => l.run(samples, |s| c.push(s)));
            c
        });
        let n = self.n;
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, cols.t))?;
        d.set_item("gyro", matrix(py, cols.gyro, 3)?)?;
        d.set_item("attitude", matrix(py, cols.attitude, 4)?)?;
        d.set_item("wheel_speed", matrix(py, cols.wheel_speed, n)?)?;
        d.set_item("cmd", matrix(py, cols.cmd, n)?)?;
        d.set_item("q_true", matrix(py, cols.q_true, 4)?)?;
        d.set_item("w_true", matrix(py, cols.w_true, 3)?)?;
        d.set_item("wheel_speed_true", matrix(py, cols.wheel_speed_true, n)?)?;
        d.set_item("faulty", matrix(py, cols.faulty, n)?)?;
        d.set_item("action", matrix(py, cols.action, n)?)?;
        d.set_item("reconfigured", PyArray1::from_vec(py, cols.reconfigured))?;
        Ok(d)
    }
}

/// Checks sensor settings the way the simulator does (noise may be zero).
#[pyfunction]
pub fn validate_sensors(
    dt: f64,
    gyro_noise: f64,
    gyro_bias: [f64; 3],
    wheel_speed_noise: f64,
    attitude_noise: f64,
) -> PyResult<()> {
    let s = SensorConfig {
        dt,
        gyro_noise,
        gyro_bias: Vector3::from(gyro_bias),
        wheel_speed_noise,
        attitude_noise,
    };
    Ok(s.validate()?)
}
