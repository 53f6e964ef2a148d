//! `memmae._core.Memmae`, `Emmae` and `Rls`: streaming `step()` and batch
//! `run()` (GIL released). `run()` calls the same `step` as streaming, so the
//! two give identical numbers.

use nalgebra::{SVector, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::dispatch;
use super::errors::input_error;
use super::spacecraft::{AnySpacecraft, PySpacecraft};
use crate::estimators::memmae::{
    CauseSet, Decision, Diagnosis, Memmae, MemmaeConfig, MemmaeOutput,
};
use crate::estimators::{
    BankConfig, DetectorConfig, Emmae, EmmaeConfig, EmmaeOutput, Hypothesis, ParameterTuning, Rls,
};
use crate::models::Spacecraft;

/// Sensor settings read from a `SpacecraftConfig` (dt, gyro σ, wheel σ).
type Sensors = (f64, f64, f64);

/// Accepts a `_core.Spacecraft` or anything with `to_core()` (a
/// `memmae.SpacecraftConfig`), whose `sensors` then give the noise defaults.
fn resolve(obj: &Bound<'_, PyAny>) -> PyResult<(AnySpacecraft, Option<Sensors>)> {
    if let Ok(sc) = obj.cast::<PySpacecraft>() {
        return Ok((sc.get().inner.clone(), None));
    }
    let core = obj.call_method0("to_core").map_err(|_| {
        input_error("spacecraft: expected a memmae.SpacecraftConfig or memmae._core.Spacecraft")
    })?;
    let sc = core
        .cast::<PySpacecraft>()
        .map_err(|_| input_error("spacecraft: to_core() did not return a Spacecraft"))?;
    let sensors = obj.getattr("sensors").and_then(|s| {
        Ok((
            s.getattr("dt")?.extract()?,
            s.getattr("gyro_noise")?.extract()?,
            s.getattr("wheel_speed_noise")?.extract()?,
        ))
    });
    Ok((sc.get().inner.clone(), sensors.ok()))
}

/// A float vector argument of length `n` (numpy array or sequence).
fn vector(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<[f64; 8]> {
    let mut out = [0.0; 8];
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        let v = a.as_array();
        if v.len() != n {
            return Err(input_error(format!(
                "{name}: expected {n} values, got {}",
                v.len()
            )));
        }
        for (o, x) in out.iter_mut().zip(v.iter()) {
            *o = *x;
        }
        return Ok(out);
    }
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| input_error(format!("{name}: expected a sequence of {n} numbers")))?;
    if v.len() != n {
        return Err(input_error(format!(
            "{name}: expected {n} values, got {}",
            v.len()
        )));
    }
    out[..n].copy_from_slice(&v);
    Ok(out)
}

fn matrix_arg<'py>(
    a: &'py PyReadonlyArray2<'py, f64>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<numpy::ndarray::ArrayView2<'py, f64>> {
    let v = a.as_array();
    if v.shape() != [rows, cols] {
        return Err(input_error(format!(
            "{name}: expected shape ({rows}, {cols}), got {:?}",
            v.shape()
        )));
    }
    Ok(v)
}

/// Arrays of a batch `run()`, checked and copied out of numpy.
struct BatchInput {
    t: Vec<f64>,
    gyro: Array2<f64>,
    speeds: Array2<f64>,
    cmds: Array2<f64>,
    n: usize,
}

impl BatchInput {
    fn new(
        t: &PyReadonlyArray1<'_, f64>,
        gyro: &PyReadonlyArray2<'_, f64>,
        wheel_speeds: &PyReadonlyArray2<'_, f64>,
        wheel_cmds: &PyReadonlyArray2<'_, f64>,
        n: usize,
    ) -> PyResult<Self> {
        let t = t.as_array().to_vec();
        let rows = t.len();
        Ok(Self {
            gyro: matrix_arg(gyro, "gyro", rows, 3)?.to_owned(),
            speeds: matrix_arg(wheel_speeds, "wheel_speeds", rows, n)?.to_owned(),
            cmds: matrix_arg(wheel_cmds, "wheel_cmds", rows, n)?.to_owned(),
            t,
            n,
        })
    }

    /// Calls `step` on every row (the same per-sample path as streaming);
    /// the error carries the 0-based row.
    fn run<R>(
        &self,
        mut step: impl FnMut(f64, &[f64; 8], &[f64; 8], &[f64; 8]) -> crate::Result<R>,
    ) -> Result<Vec<R>, (usize, crate::Error)> {
        let mut out = Vec::with_capacity(self.t.len());
        let (mut g, mut w, mut c) = ([0.0; 8], [0.0; 8], [0.0; 8]);
        for (k, &t) in self.t.iter().enumerate() {
            for j in 0..3 {
                g[j] = self.gyro[[k, j]];
            }
            for j in 0..self.n {
                w[j] = self.speeds[[k, j]];
                c[j] = self.cmds[[k, j]];
            }
            out.push(step(t, &g, &w, &c).map_err(|e| (k, e))?);
        }
        Ok(out)
    }
}

/// A batch error as an `InputError` naming the row.
fn row_error(py: Python<'_>, (k, e): (usize, crate::Error)) -> PyErr {
    let err: PyErr = e.into();
    input_error(format!("row {k}: {}", err.value(py)))
}

// ---------------------------------------------------------------- MEMMAE

/// MEMMAE of any supported wheel count.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyMemmae {
    /// 3 wheels.
    N3(Memmae<3, 7, 6>),
    /// 4 wheels.
    N4(Memmae<4, 8, 7>),
    /// 5 wheels.
    N5(Memmae<5, 9, 8>),
    /// 6 wheels.
    N6(Memmae<6, 10, 9>),
    /// 7 wheels.
    N7(Memmae<7, 11, 10>),
    /// 8 wheels.
    N8(Memmae<8, 12, 11>),
}

fn cause_label(set: CauseSet) -> String {
    set.iter().map(|c| c.letter()).collect::<Vec<_>>().join("|")
}

/// `decision` code of a bank that decided "no fault" (other codes: -1 no
/// bank, 0 pending, else the cause bitmask 1 K, 2 b, 4 c, 8 bias).
const DECISION_NO_FAULT: i8 = 16;

/// One event of a step: `(wheel 1-based, event, cause, probability, estimate)`.
type Event = (
    usize,
    &'static str,
    Option<String>,
    Option<f64>,
    Option<f64>,
);

/// Plain-data copy of a MEMMAE step (what Python sees).
#[derive(Debug, Clone)]
struct MemmaeRow {
    t: f64,
    flagged: Vec<bool>,
    statistic: Vec<f64>,
    kappa: Vec<f64>,
    beta: Vec<f64>,
    probabilities: Vec<[f64; 5]>,
    cause: Vec<Option<String>>,
    estimate: Vec<f64>,
    events: Vec<Event>,
    fused_state: Vec<f64>,
    ekf_steps: u32,
    skipped: bool,
}

fn decision_label(d: &Diagnosis) -> Option<String> {
    match d.decision {
        Decision::Causes(set) => Some(cause_label(set)),
        Decision::NoFault => Some("none".to_string()),
        Decision::Pending => None,
    }
}

fn decision_code(d: Option<&Diagnosis>) -> i8 {
    match d.map(|d| d.decision) {
        None => -1,
        Some(Decision::Pending) => 0,
        Some(Decision::NoFault) => DECISION_NO_FAULT,
        Some(Decision::Causes(set)) => set.0 as i8,
    }
}

/// The flag, clear and decision events of one step.
fn push_events<const N: usize, const OS: usize>(o: &MemmaeOutput<N, OS>, out: &mut Vec<Event>) {
    for (i, w) in o.wheels.iter().enumerate() {
        if w.flagged_now {
            out.push((i + 1, "flagged", None, None, None));
        }
        if w.cleared_now {
            out.push((i + 1, "cleared", None, None, None));
        }
        if let (true, Some(d)) = (w.decided_now, &w.diagnosis) {
            let est = matches!(d.decision, Decision::Causes(_)).then_some(d.estimate);
            out.push((
                i + 1,
                "diagnosed",
                decision_label(d),
                Some(d.probability),
                est,
            ));
        }
    }
}

fn memmae_row<const N: usize, const OS: usize>(o: &MemmaeOutput<N, OS>) -> MemmaeRow {
    let w = &o.wheels;
    let mut events = Vec::new();
    push_events(o, &mut events);
    MemmaeRow {
        t: o.t,
        flagged: w.iter().map(|w| w.flagged).collect(),
        statistic: w.iter().map(|w| w.statistic).collect(),
        kappa: w.iter().map(|w| w.kappa).collect(),
        beta: w.iter().map(|w| w.beta).collect(),
        probabilities: w
            .iter()
            .map(|w| w.diagnosis.map_or([f64::NAN; 5], |d| d.probabilities))
            .collect(),
        cause: w
            .iter()
            .map(|w| w.diagnosis.as_ref().and_then(decision_label))
            .collect(),
        estimate: w
            .iter()
            .map(|w| w.diagnosis.map_or(f64::NAN, |d| d.estimate))
            .collect(),
        events,
        fused_state: o.fused_state.iter().copied().collect(),
        ekf_steps: o.ekf_steps,
        skipped: o.skipped,
    }
}

/// Outputs of a batch run, filled row by row without per-row allocation.
#[derive(Default)]
struct MemmaeColumns {
    t: Vec<f64>,
    flagged: Vec<bool>,
    statistic: Vec<f64>,
    kappa: Vec<f64>,
    beta: Vec<f64>,
    probability: Vec<f64>,
    estimate: Vec<f64>,
    probabilities: Vec<f64>,
    decision: Vec<i8>,
    mode: Vec<u32>,
    ekf_steps: Vec<u32>,
    skipped: Vec<bool>,
    events: Vec<(f64, Event)>,
    scratch: Vec<Event>,
}

impl MemmaeColumns {
    fn push<const N: usize, const OS: usize>(&mut self, o: &MemmaeOutput<N, OS>) {
        self.t.push(o.t);
        for w in &o.wheels {
            self.flagged.push(w.flagged);
            self.statistic.push(w.statistic);
            self.kappa.push(w.kappa);
            self.beta.push(w.beta);
            self.probability
                .push(w.diagnosis.map_or(f64::NAN, |d| d.probability));
            self.estimate
                .push(w.diagnosis.map_or(f64::NAN, |d| d.estimate));
            self.probabilities
                .extend(w.diagnosis.map_or([f64::NAN; 5], |d| d.probabilities));
            self.decision.push(decision_code(w.diagnosis.as_ref()));
        }
        self.mode.push(o.mode);
        self.ekf_steps.push(o.ekf_steps);
        self.skipped.push(o.skipped);
        push_events(o, &mut self.scratch);
        self.events.extend(self.scratch.drain(..).map(|e| (o.t, e)));
    }
}

fn step_memmae_into<const N: usize, const SS: usize, const OS: usize>(
    m: &mut Memmae<N, SS, OS>,
    cols: &mut MemmaeColumns,
    t: f64,
    gyro: &[f64; 8],
    speed: &[f64; 8],
    cmd: &[f64; 8],
) -> crate::Result<()> {
    let o = m.step(
        t,
        &Vector3::new(gyro[0], gyro[1], gyro[2]),
        &SVector::from_fn(|i, _| speed[i]),
        &SVector::from_fn(|i, _| cmd[i]),
    )?;
    cols.push(&o);
    Ok(())
}

/// One MEMMAE step seen from Python. Python objects are built only when an
/// attribute is read, so `step()` itself stays cheap.
#[pyclass(name = "MemmaeStep", module = "memmae._core", frozen)]
pub struct PyMemmaeStep {
    row: MemmaeRow,
}

impl PyMemmaeStep {
    fn new(row: MemmaeRow) -> Self {
        Self { row }
    }

    fn per_wheel<'py, T: pyo3::IntoPyObject<'py> + Clone>(
        &self,
        py: Python<'py>,
        value: impl Fn(usize) -> T,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for i in 0..self.row.flagged.len() {
            if !self.row.probabilities[i][0].is_nan() {
                d.set_item(i + 1, value(i))?;
            }
        }
        Ok(d)
    }
}

#[pymethods]
impl PyMemmaeStep {
    /// Sample time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.row.t
    }
    /// Step-1 flag per wheel.
    #[getter]
    fn flagged(&self) -> Vec<bool> {
        self.row.flagged.clone()
    }
    /// Step-1 test statistic per wheel.
    #[getter]
    fn statistic(&self) -> Vec<f64> {
        self.row.statistic.clone()
    }
    /// RLS torque-gain estimate per wheel.
    #[getter]
    fn kappa(&self) -> Vec<f64> {
        self.row.kappa.clone()
    }
    /// RLS unexplained-torque estimate per wheel, N m.
    #[getter]
    fn beta(&self) -> Vec<f64> {
        self.row.beta.clone()
    }
    /// Flagged wheels, 1-based.
    #[getter]
    fn faulty_wheels(&self) -> Vec<usize> {
        (0..self.row.flagged.len())
            .filter(|i| self.row.flagged[*i])
            .map(|i| i + 1)
            .collect()
    }
    /// Fault mode of paper Table 2 for 3 wheels (0 none, 1-3 one wheel,
    /// 4 RW1+RW2, 5 RW1+RW3, 6 RW2+RW3), `None` for other sets or counts.
    #[getter]
    fn fault_mode(&self) -> Option<u32> {
        table2_mode(&self.faulty_wheels(), self.row.flagged.len())
    }
    /// Cause probabilities per flagged wheel (1-based): none, K, b, c, bias.
    #[getter]
    fn probabilities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for i in 0..self.row.flagged.len() {
            let p = self.row.probabilities[i];
            if !p[0].is_nan() {
                let w = PyDict::new(py);
                for (k, name) in ["none", "K", "b", "c", "bias"].iter().enumerate() {
                    w.set_item(name, p[k])?;
                }
                d.set_item(i + 1, w)?;
            }
        }
        Ok(d)
    }
    /// Decided cause per flagged wheel (`K`, `b`, `c`, `bias`, `c|bias`, `none`; None while pending).
    #[getter]
    fn causes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.per_wheel(py, |i| self.row.cause[i].clone())
    }
    /// Parameter estimate of the most probable cause per flagged wheel.
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.per_wheel(py, |i| self.row.estimate[i])
    }
    /// Events at this sample: `(wheel, event, cause, probability, estimate)`.
    #[getter]
    fn events(&self) -> Vec<Event> {
        self.row.events.clone()
    }
    /// Fused state `[wx, wy, wz, W1..WN]`.
    #[getter]
    fn fused_state(&self) -> Vec<f64> {
        self.row.fused_state.clone()
    }
    /// EKF steps at this sample.
    #[getter]
    fn ekf_steps(&self) -> u32 {
        self.row.ekf_steps
    }
    /// Whether the sample was missing (NaN) and skipped.
    #[getter]
    fn skipped(&self) -> bool {
        self.row.skipped
    }

    /// All attributes as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t", self.t())?;
        d.set_item("flagged", self.flagged())?;
        d.set_item("statistic", self.statistic())?;
        d.set_item("kappa", self.kappa())?;
        d.set_item("beta", self.beta())?;
        d.set_item("faulty_wheels", self.faulty_wheels())?;
        d.set_item("fault_mode", self.fault_mode())?;
        d.set_item("probabilities", self.probabilities(py)?)?;
        d.set_item("causes", self.causes(py)?)?;
        d.set_item("estimates", self.estimates(py)?)?;
        d.set_item("events", self.events())?;
        d.set_item("fused_state", self.fused_state())?;
        d.set_item("ekf_steps", self.ekf_steps())?;
        d.set_item("skipped", self.skipped())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "MemmaeStep(t={}, faulty_wheels={:?})",
            self.row.t,
            self.faulty_wheels()
        )
    }
}

/// Paper Table 2 numbering for 3 wheels.
fn table2_mode(wheels: &[usize], n: usize) -> Option<u32> {
    if n != 3 {
        return None;
    }
    match wheels {
        [] => Some(0),
        [w] => Some(*w as u32),
        [1, 2] => Some(4),
        [1, 3] => Some(5),
        [2, 3] => Some(6),
        _ => None,
    }
}

fn memmae_config(
    sensors: Option<Sensors>,
    detector: DetectorConfig,
    bank: BankConfig,
    ambiguity_ratio: f64,
    decision_probability: f64,
    noise: (Option<f64>, Option<f64>, Option<f64>),
) -> MemmaeConfig {
    let d = MemmaeConfig::default();
    let (dt, g, w) = sensors.unwrap_or((d.dt, d.gyro_noise, d.wheel_speed_noise));
    MemmaeConfig {
        detector,
        bank,
        ambiguity_ratio,
        decision_probability,
        dt: noise.0.unwrap_or(dt),
        gyro_noise: noise.1.unwrap_or(g),
        wheel_speed_noise: noise.2.unwrap_or(w),
    }
}

fn build_memmae<const N: usize, const SS: usize, const OS: usize>(
    sc: &Spacecraft<N>,
    cfg: MemmaeConfig,
) -> PyResult<Memmae<N, SS, OS>> {
    Ok(Memmae::new(sc.clone(), cfg)?)
}

fn step_memmae<const N: usize, const SS: usize, const OS: usize>(
    m: &mut Memmae<N, SS, OS>,
    t: f64,
    gyro: &[f64; 8],
    speed: &[f64; 8],
    cmd: &[f64; 8],
) -> crate::Result<MemmaeRow> {
    let o = m.step(
        t,
        &Vector3::new(gyro[0], gyro[1], gyro[2]),
        &SVector::from_fn(|i, _| speed[i]),
        &SVector::from_fn(|i, _| cmd[i]),
    )?;
    Ok(memmae_row(&o))
}

/// MEMMAE (see `memmae.Memmae` in the Python docs).
#[pyclass(name = "Memmae", module = "memmae._core")]
pub struct PyMemmae {
    inner: AnyMemmae,
    n: usize,
}

#[pymethods]
impl PyMemmae {
    #[new]
    #[pyo3(signature = (spacecraft, *, forgetting_factor = 0.7, false_alarm = 1e-6, clear_level = 0.05, confirm_samples = 2, clear_samples = 3, torque_noise = None, model_noise = 1e-3, probability_floor = 1e-4, ambiguity_ratio = 0.1, decision_probability = 0.9, body_torque_noise = 2e-3, wheel_torque_noise = 1e-3, dt = None, gyro_noise = None, wheel_speed_noise = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        spacecraft: &Bound<'_, PyAny>,
        forgetting_factor: f64,
        false_alarm: f64,
        clear_level: f64,
        confirm_samples: u32,
        clear_samples: u32,
        torque_noise: Option<f64>,
        model_noise: f64,
        probability_floor: f64,
        ambiguity_ratio: f64,
        decision_probability: f64,
        body_torque_noise: f64,
        wheel_torque_noise: f64,
        dt: Option<f64>,
        gyro_noise: Option<f64>,
        wheel_speed_noise: Option<f64>,
    ) -> PyResult<Self> {
        let (sc, sensors) = resolve(spacecraft)?;
        let detector = DetectorConfig {
            forgetting_factor,
            false_alarm,
            clear_level,
            confirm_samples,
            clear_samples,
            torque_noise,
            model_noise,
            ..DetectorConfig::default()
        };
        let bank = BankConfig {
            body_torque_noise,
            wheel_torque_noise,
            probability_floor,
            ..BankConfig::default()
        };
        let cfg = memmae_config(
            sensors,
            detector,
            bank,
            ambiguity_ratio,
            decision_probability,
            (dt, gyro_noise, wheel_speed_noise),
        );
        let n = dispatch!(AnySpacecraft, &sc, s => s.wheels().len());
        let inner = match &sc {
            AnySpacecraft::N3(s) => AnyMemmae::N3(build_memmae(s, cfg)?),
            AnySpacecraft::N4(s) => AnyMemmae::N4(build_memmae(s, cfg)?),
            AnySpacecraft::N5(s) => AnyMemmae::N5(build_memmae(s, cfg)?),
            AnySpacecraft::N6(s) => AnyMemmae::N6(build_memmae(s, cfg)?),
            AnySpacecraft::N7(s) => AnyMemmae::N7(build_memmae(s, cfg)?),
            AnySpacecraft::N8(s) => AnyMemmae::N8(build_memmae(s, cfg)?),
        };
        Ok(Self { inner, n })
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.n
    }

    /// Samples skipped so far because a measurement was NaN.
    #[getter]
    fn skipped(&self) -> u64 {
        dispatch!(AnyMemmae, &self.inner, m => m.skipped())
    }

    /// One sample: time (s), gyro (3, rad/s), wheel speeds (N, rad/s), and
    /// the wheel torque commands issued at `t` (N, N m).
    fn step(
        &mut self,
        t: f64,
        gyro: &Bound<'_, PyAny>,
        wheel_speeds: &Bound<'_, PyAny>,
        wheel_cmds: &Bound<'_, PyAny>,
    ) -> PyResult<PyMemmaeStep> {
        let g = vector(gyro, "gyro", 3)?;
        let w = vector(wheel_speeds, "wheel_speeds", self.n)?;
        let c = vector(wheel_cmds, "wheel_cmds", self.n)?;
        let row = dispatch!(AnyMemmae, &mut self.inner, m => step_memmae(m, t, &g, &w, &c))?;
        Ok(PyMemmaeStep::new(row))
    }

    /// Whole arrays (`t` (n,), `gyro` (n, 3), `wheel_speeds` (n, N),
    /// `wheel_cmds` (n, N)) in Rust with the GIL released; same numbers as
    /// stepping. Returns a dict of arrays and the list of events.
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
        gyro: PyReadonlyArray2<'py, f64>,
        wheel_speeds: PyReadonlyArray2<'py, f64>,
        wheel_cmds: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.n;
        let input = BatchInput::new(&t, &gyro, &wheel_speeds, &wheel_cmds, n)?;
        let inner = &mut self.inner;
        let result = py.detach(move || {
            let mut cols = MemmaeColumns::default();
            input
                .run(|t, g, w, c| dispatch!(AnyMemmae, &mut *inner, m => step_memmae_into(m, &mut cols, t, g, w, c)))
                .map(|_| cols)
        });
        let cols = result.map_err(|e| row_error(py, e))?;
        let m = cols.t.len();
        let bad = |e: numpy::ndarray::ShapeError| input_error(e.to_string());
        let grid = |v: Vec<f64>| Array2::from_shape_vec((m, n), v).map_err(bad);
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, cols.t))?;
        d.set_item(
            "flagged",
            Array2::from_shape_vec((m, n), cols.flagged)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        d.set_item("statistic", grid(cols.statistic)?.into_pyarray(py))?;
        d.set_item("kappa", grid(cols.kappa)?.into_pyarray(py))?;
        d.set_item("beta", grid(cols.beta)?.into_pyarray(py))?;
        d.set_item("probability", grid(cols.probability)?.into_pyarray(py))?;
        d.set_item("estimate", grid(cols.estimate)?.into_pyarray(py))?;
        d.set_item(
            "probabilities",
            Array3::from_shape_vec((m, n, 5), cols.probabilities)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        d.set_item(
            "decision",
            Array2::from_shape_vec((m, n), cols.decision)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        d.set_item("mode", PyArray1::from_vec(py, cols.mode))?;
        d.set_item("ekf_steps", PyArray1::from_vec(py, cols.ekf_steps))?;
        d.set_item("skipped", PyArray1::from_vec(py, cols.skipped))?;
        let events = PyList::empty(py);
        for (t, e) in cols.events {
            events.append((t, e.0, e.1, e.2, e.3, e.4))?;
        }
        d.set_item("events", events)?;
        Ok(d)
    }
}

// ---------------------------------------------------------------- EMMAE

/// EMMAE, standard (`N + 1` filters) or full diagnostic (`4 N + 1`).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyEmmae {
    /// 3 wheels, 4 filters.
    S3(Emmae<3, 7, 6, 4>),
    /// 4 wheels, 5 filters.
    S4(Emmae<4, 8, 7, 5>),
    /// 5 wheels.
    S5(Emmae<5, 9, 8, 6>),
    /// 6 wheels.
    S6(Emmae<6, 10, 9, 7>),
    /// 7 wheels.
    S7(Emmae<7, 11, 10, 8>),
    /// 8 wheels.
    S8(Emmae<8, 12, 11, 9>),
    /// 3 wheels, 13 filters.
    F3(Emmae<3, 7, 6, 13>),
    /// 4 wheels, 17 filters.
    F4(Emmae<4, 8, 7, 17>),
    /// 5 wheels.
    F5(Emmae<5, 9, 8, 21>),
    /// 6 wheels.
    F6(Emmae<6, 10, 9, 25>),
    /// 7 wheels.
    F7(Emmae<7, 11, 10, 29>),
    /// 8 wheels.
    F8(Emmae<8, 12, 11, 33>),
}

macro_rules! dispatch_emmae {
    ($value:expr, $x:ident => $body:expr) => {
        match $value {
            AnyEmmae::S3($x) => $body,
            AnyEmmae::S4($x) => $body,
            AnyEmmae::S5($x) => $body,
            AnyEmmae::S6($x) => $body,
            AnyEmmae::S7($x) => $body,
            AnyEmmae::S8($x) => $body,
            AnyEmmae::F3($x) => $body,
            AnyEmmae::F4($x) => $body,
            AnyEmmae::F5($x) => $body,
            AnyEmmae::F6($x) => $body,
            AnyEmmae::F7($x) => $body,
            AnyEmmae::F8($x) => $body,
        }
    };
}

/// Plain-data copy of an EMMAE step.
#[derive(Debug, Clone)]
struct EmmaeRow {
    t: f64,
    probabilities: Vec<f64>,
    best: usize,
    flagged_wheel: Option<usize>,
    cause: Option<&'static str>,
    estimate: f64,
    fused_state: Vec<f64>,
    ekf_steps: u32,
    skipped: bool,
}

fn emmae_row<const OS: usize, const H: usize>(o: &EmmaeOutput<OS, H>) -> EmmaeRow {
    EmmaeRow {
        t: o.t,
        probabilities: o.probabilities.to_vec(),
        best: o.best,
        flagged_wheel: o.flagged_wheel.map(|w| w + 1),
        cause: o.cause.map(|c| c.letter()),
        estimate: o.estimate,
        fused_state: o.fused_state.iter().copied().collect(),
        ekf_steps: o.ekf_steps,
        skipped: o.skipped,
    }
}

fn step_emmae<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    m: &mut Emmae<N, SS, OS, H>,
    t: f64,
    gyro: &[f64; 8],
    speed: &[f64; 8],
    cmd: &[f64; 8],
) -> crate::Result<EmmaeRow> {
    let o = m.step(
        t,
        &Vector3::new(gyro[0], gyro[1], gyro[2]),
        &SVector::from_fn(|i, _| speed[i]),
        &SVector::from_fn(|i, _| cmd[i]),
    )?;
    Ok(emmae_row(&o))
}

fn hypothesis_labels<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    m: &Emmae<N, SS, OS, H>,
) -> Vec<String> {
    m.hypotheses()
        .iter()
        .map(|h| match h {
            Hypothesis::NoFault => "none".to_string(),
            Hypothesis::DeliveredTorque { wheel } => format!("RW{}", wheel + 1),
            Hypothesis::Cause { wheel, cause } => format!("RW{}:{}", wheel + 1, cause.letter()),
        })
        .collect()
}

/// One EMMAE step seen from Python.
#[pyclass(name = "EmmaeStep", module = "memmae._core", frozen, get_all)]
pub struct PyEmmaeStep {
    /// Sample time, s.
    t: f64,
    /// Probability per hypothesis (see `Emmae.hypotheses`).
    probabilities: Vec<f64>,
    /// Index of the most probable hypothesis.
    best: usize,
    /// Declared faulty wheel (1-based) or None.
    flagged_wheel: Option<usize>,
    /// Declared cause (full-diagnostic variant) or None.
    cause: Option<&'static str>,
    /// Augmented parameter of the most probable filter.
    estimate: f64,
    /// Fused state `[wx, wy, wz, W1..WN]`.
    fused_state: Vec<f64>,
    /// EKF steps at this sample.
    ekf_steps: u32,
    /// Whether the sample was missing and skipped.
    skipped: bool,
}

#[pymethods]
impl PyEmmaeStep {
    /// Flagged wheels, 1-based (at most one).
    #[getter]
    fn faulty_wheels(&self) -> Vec<usize> {
        self.flagged_wheel.into_iter().collect()
    }

    /// All attributes as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t", self.t)?;
        d.set_item("probabilities", self.probabilities.clone())?;
        d.set_item("best", self.best)?;
        d.set_item("flagged_wheel", self.flagged_wheel)?;
        d.set_item("faulty_wheels", self.faulty_wheels())?;
        d.set_item("cause", self.cause)?;
        d.set_item("estimate", self.estimate)?;
        d.set_item("fused_state", self.fused_state.clone())?;
        d.set_item("ekf_steps", self.ekf_steps)?;
        d.set_item("skipped", self.skipped)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "EmmaeStep(t={}, flagged_wheel={:?})",
            self.t, self.flagged_wheel
        )
    }
}

impl From<EmmaeRow> for PyEmmaeStep {
    fn from(r: EmmaeRow) -> Self {
        Self {
            t: r.t,
            probabilities: r.probabilities,
            best: r.best,
            flagged_wheel: r.flagged_wheel,
            cause: r.cause,
            estimate: r.estimate,
            fused_state: r.fused_state,
            ekf_steps: r.ekf_steps,
            skipped: r.skipped,
        }
    }
}

fn build_emmae<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    sc: &Spacecraft<N>,
    cfg: EmmaeConfig,
) -> PyResult<Emmae<N, SS, OS, H>> {
    Ok(Emmae::new(sc.clone(), cfg)?)
}

/// EMMAE baseline (see `memmae.Emmae` in the Python docs).
#[pyclass(name = "Emmae", module = "memmae._core")]
pub struct PyEmmae {
    inner: AnyEmmae,
    n: usize,
}

#[pymethods]
impl PyEmmae {
    #[new]
    #[pyo3(signature = (spacecraft, *, full = false, detection_probability = 0.9, probability_floor = 1e-4, body_torque_noise = 2e-3, wheel_torque_noise = 1e-3, torque_random_walk = 2e-2, dt = None, gyro_noise = None, wheel_speed_noise = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        spacecraft: &Bound<'_, PyAny>,
        full: bool,
        detection_probability: f64,
        probability_floor: f64,
        body_torque_noise: f64,
        wheel_torque_noise: f64,
        torque_random_walk: f64,
        dt: Option<f64>,
        gyro_noise: Option<f64>,
        wheel_speed_noise: Option<f64>,
    ) -> PyResult<Self> {
        let (sc, sensors) = resolve(spacecraft)?;
        let d = EmmaeConfig::default();
        let (sdt, sg, sw) = sensors.unwrap_or((d.dt, d.gyro_noise, d.wheel_speed_noise));
        let defaults = BankConfig::default();
        let cfg = EmmaeConfig {
            bank: BankConfig {
                body_torque_noise,
                wheel_torque_noise,
                probability_floor,
                parameter_noise: ParameterTuning {
                    delivered_torque: torque_random_walk,
                    ..defaults.parameter_noise
                },
                ..defaults
            },
            detection_probability,
            dt: dt.unwrap_or(sdt),
            gyro_noise: gyro_noise.unwrap_or(sg),
            wheel_speed_noise: wheel_speed_noise.unwrap_or(sw),
        };
        let n = dispatch!(AnySpacecraft, &sc, s => s.wheels().len());
        let inner = match (&sc, full) {
            (AnySpacecraft::N3(s), false) => AnyEmmae::S3(build_emmae(s, cfg)?),
            (AnySpacecraft::N4(s), false) => AnyEmmae::S4(build_emmae(s, cfg)?),
            (AnySpacecraft::N5(s), false) => AnyEmmae::S5(build_emmae(s, cfg)?),
            (AnySpacecraft::N6(s), false) => AnyEmmae::S6(build_emmae(s, cfg)?),
            (AnySpacecraft::N7(s), false) => AnyEmmae::S7(build_emmae(s, cfg)?),
            (AnySpacecraft::N8(s), false) => AnyEmmae::S8(build_emmae(s, cfg)?),
            (AnySpacecraft::N3(s), true) => AnyEmmae::F3(build_emmae(s, cfg)?),
            (AnySpacecraft::N4(s), true) => AnyEmmae::F4(build_emmae(s, cfg)?),
            (AnySpacecraft::N5(s), true) => AnyEmmae::F5(build_emmae(s, cfg)?),
            (AnySpacecraft::N6(s), true) => AnyEmmae::F6(build_emmae(s, cfg)?),
            (AnySpacecraft::N7(s), true) => AnyEmmae::F7(build_emmae(s, cfg)?),
            (AnySpacecraft::N8(s), true) => AnyEmmae::F8(build_emmae(s, cfg)?),
        };
        Ok(Self { inner, n })
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.n
    }

    /// Hypothesis labels in probability order (`none`, `RW1`, ... or `RW1:K`, ...).
    #[getter]
    fn hypotheses(&self) -> Vec<String> {
        dispatch_emmae!(&self.inner, m => hypothesis_labels(m))
    }

    /// One sample (same arguments as `Memmae.step`).
    fn step(
        &mut self,
        t: f64,
        gyro: &Bound<'_, PyAny>,
        wheel_speeds: &Bound<'_, PyAny>,
        wheel_cmds: &Bound<'_, PyAny>,
    ) -> PyResult<PyEmmaeStep> {
        let g = vector(gyro, "gyro", 3)?;
        let w = vector(wheel_speeds, "wheel_speeds", self.n)?;
        let c = vector(wheel_cmds, "wheel_cmds", self.n)?;
        let row = dispatch_emmae!(&mut self.inner, m => step_emmae(m, t, &g, &w, &c))?;
        Ok(row.into())
    }

    /// Whole arrays in Rust with the GIL released (same numbers as stepping).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
        gyro: PyReadonlyArray2<'py, f64>,
        wheel_speeds: PyReadonlyArray2<'py, f64>,
        wheel_cmds: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let input = BatchInput::new(&t, &gyro, &wheel_speeds, &wheel_cmds, self.n)?;
        let inner = &mut self.inner;
        let result = py.detach(move || {
            input.run(|t, g, w, c| dispatch_emmae!(&mut *inner, m => step_emmae(m, t, g, w, c)))
        });
        let rows_out = result.map_err(|e| row_error(py, e))?;
        let m = rows_out.len();
        let h = rows_out.first().map_or(0, |r| r.probabilities.len());
        let d = PyDict::new(py);
        d.set_item(
            "t",
            PyArray1::from_vec(py, rows_out.iter().map(|r| r.t).collect()),
        )?;
        d.set_item(
            "probabilities",
            Array2::from_shape_fn((m, h), |(k, j)| rows_out[k].probabilities[j]).into_pyarray(py),
        )?;
        d.set_item(
            "best",
            PyArray1::from_vec(py, rows_out.iter().map(|r| r.best as i64).collect()),
        )?;
        d.set_item(
            "flagged_wheel",
            PyArray1::from_vec(
                py,
                rows_out
                    .iter()
                    .map(|r| r.flagged_wheel.map_or(0, |w| w as i64))
                    .collect(),
            ),
        )?;
        d.set_item(
            "estimate",
            PyArray1::from_vec(py, rows_out.iter().map(|r| r.estimate).collect()),
        )?;
        d.set_item(
            "ekf_steps",
            PyArray1::from_vec(py, rows_out.iter().map(|r| r.ekf_steps).collect()),
        )?;
        d.set_item(
            "cause",
            rows_out.iter().map(|r| r.cause).collect::<Vec<_>>(),
        )?;
        Ok(d)
    }
}

// ---------------------------------------------------------------- RLS

/// RLS of 1 to 4 parameters.
#[derive(Debug, Clone)]
enum AnyRls {
    P1(Rls<1>),
    P2(Rls<2>),
    P3(Rls<3>),
    P4(Rls<4>),
}

macro_rules! dispatch_rls {
    ($value:expr, $x:ident => $body:expr) => {
        match $value {
            AnyRls::P1($x) => $body,
            AnyRls::P2($x) => $body,
            AnyRls::P3($x) => $body,
            AnyRls::P4($x) => $body,
        }
    };
}

fn rls_update<const P: usize>(
    r: &mut Rls<P>,
    x: &[f64; 8],
    y: f64,
) -> crate::Result<(f64, Vec<f64>)> {
    let u = r.update(&SVector::from_fn(|i, _| x[i]), y)?;
    Ok((u.residual, r.theta().iter().copied().collect()))
}

/// Recursive least squares with forgetting and stabilized-forgetting guard.
#[pyclass(name = "Rls", module = "memmae._core")]
pub struct PyRls {
    inner: AnyRls,
    p: usize,
}

#[pymethods]
impl PyRls {
    #[new]
    #[pyo3(signature = (theta0, *, forgetting_factor = 0.98, delta = 1e-4))]
    fn new(theta0: Vec<f64>, forgetting_factor: f64, delta: f64) -> PyResult<Self> {
        let p = theta0.len();
        let v = |k: usize| theta0[k];
        let inner = match p {
            1 => AnyRls::P1(Rls::new(
                SVector::from_fn(|i, _| v(i)),
                delta,
                forgetting_factor,
            )?),
            2 => AnyRls::P2(Rls::new(
                SVector::from_fn(|i, _| v(i)),
                delta,
                forgetting_factor,
            )?),
            3 => AnyRls::P3(Rls::new(
                SVector::from_fn(|i, _| v(i)),
                delta,
                forgetting_factor,
            )?),
            4 => AnyRls::P4(Rls::new(
                SVector::from_fn(|i, _| v(i)),
                delta,
                forgetting_factor,
            )?),
            _ => {
                return Err(input_error(format!(
                    "theta0: 1 to 4 parameters are supported, got {p}"
                )))
            }
        };
        Ok(Self { inner, p })
    }

    /// One update with regressor `x` (length P) and observation `y`;
    /// returns `(a-priori residual, theta)`.
    fn step(&mut self, x: &Bound<'_, PyAny>, y: f64) -> PyResult<(f64, Vec<f64>)> {
        let xv = vector(x, "x", self.p)?;
        Ok(dispatch_rls!(&mut self.inner, r => rls_update(r, &xv, y))?)
    }

    /// Current estimate.
    #[getter]
    fn theta(&self) -> Vec<f64> {
        dispatch_rls!(&self.inner, r => r.theta().iter().copied().collect())
    }

    /// Current `P` as a nested list.
    #[getter]
    fn covariance(&self) -> Vec<Vec<f64>> {
        dispatch_rls!(&self.inner, r => {
            let c = r.covariance();
            (0..self.p).map(|i| (0..self.p).map(|j| c[(i, j)]).collect()).collect()
        })
    }
}
