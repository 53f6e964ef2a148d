//! `memmae._core.Memmae`, `Emmae` (both a `Diagnoser`), their `Step`, and
//! `Rls`. Thin: a diagnoser is a `Box<dyn Diagnoser>` built in one place
//! ([`build`]); `step()` and `run()` both convert the core's [`Report`], so
//! the two give identical numbers and one shape for every method.

use nalgebra::SVector;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::errors::{config_error, input_error, row_error};
use super::spacecraft::{AnySpacecraft, PySpacecraft};
use crate::estimators::options::{option, Table, OPTIONS};
use crate::estimators::sweep::Sweep;
use crate::estimators::{
    CauseSet, Decision, DetectionSweep, Diagnoser, Emmae, EmmaeConfig, EventKind, Hypothesis,
    Memmae, MemmaeConfig, Report, Rls, BANK_SIZE,
};
use crate::models::{Spacecraft, CAUSE_TABLE};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Method {
    Memmae,
    Emmae,
    EmmaeFull,
}

/// The one factory: method and runtime wheel count to the const-generic core type.
/// A MEMMAE of the spacecraft's wheel count (the diagnoser of a closed
/// loop with FDIR).
pub(crate) fn build_memmae(
    sc: &AnySpacecraft,
    m: MemmaeConfig,
) -> crate::Result<Box<dyn Diagnoser + Send + Sync>> {
    build(Method::Memmae, sc, m, EmmaeConfig::default())
}

/// The ROC's detection sweep of the spacecraft's wheel count.
fn build_sweep(
    sc: &AnySpacecraft,
    m: MemmaeConfig,
    rates: &[f64],
) -> crate::Result<Box<dyn Sweep + Send>> {
    fn boxed<const N: usize, const OS: usize>(
        sc: &Spacecraft<N>,
        m: MemmaeConfig,
        rates: &[f64],
    ) -> crate::Result<Box<dyn Sweep + Send>> {
        Ok(Box::new(DetectionSweep::<N, OS>::new(
            sc.clone(),
            m,
            rates,
        )?))
    }
    match sc {
        AnySpacecraft::N3(s) => boxed::<3, 6>(s, m, rates),
        AnySpacecraft::N4(s) => boxed::<4, 7>(s, m, rates),
        AnySpacecraft::N5(s) => boxed::<5, 8>(s, m, rates),
        AnySpacecraft::N6(s) => boxed::<6, 9>(s, m, rates),
        AnySpacecraft::N7(s) => boxed::<7, 10>(s, m, rates),
        AnySpacecraft::N8(s) => boxed::<8, 11>(s, m, rates),
    }
}

fn build(
    method: Method,
    sc: &AnySpacecraft,
    m: MemmaeConfig,
    e: EmmaeConfig,
) -> crate::Result<Box<dyn Diagnoser + Send + Sync>> {
    fn boxed<const N: usize, const SS: usize, const OS: usize, const H: usize, const HF: usize>(
        sc: &Spacecraft<N>,
        method: Method,
        m: MemmaeConfig,
        e: EmmaeConfig,
    ) -> crate::Result<Box<dyn Diagnoser + Send + Sync>> {
        Ok(match method {
            Method::Memmae => Box::new(Memmae::<N, SS, OS>::new(sc.clone(), m)?),
            Method::Emmae => Box::new(Emmae::<N, SS, OS, H>::new(sc.clone(), e)?),
            Method::EmmaeFull => Box::new(Emmae::<N, SS, OS, HF>::new(sc.clone(), e)?),
        })
    }
    match sc {
        AnySpacecraft::N3(s) => boxed::<3, 7, 6, 4, 13>(s, method, m, e),
        AnySpacecraft::N4(s) => boxed::<4, 8, 7, 5, 17>(s, method, m, e),
        AnySpacecraft::N5(s) => boxed::<5, 9, 8, 6, 21>(s, method, m, e),
        AnySpacecraft::N6(s) => boxed::<6, 10, 9, 7, 25>(s, method, m, e),
        AnySpacecraft::N7(s) => boxed::<7, 11, 10, 8, 29>(s, method, m, e),
        AnySpacecraft::N8(s) => boxed::<8, 12, 11, 9, 33>(s, method, m, e),
    }
}

/// Applies one option to the method's configuration; `strict`: an option
/// the method does not use is an error (keyword arguments), otherwise it is
/// skipped (a shared TOML table).
fn apply(
    method: Method,
    m: &mut MemmaeConfig,
    e: &mut EmmaeConfig,
    key: &str,
    value: &Bound<'_, PyAny>,
    prefix: &str,
    strict: bool,
) -> PyResult<()> {
    let Some(info) = option(key) else {
        let keys: Vec<&str> = OPTIONS.iter().map(|o| o.key).collect();
        return Err(config_error(format!(
            "{prefix}{key}: unknown key (expected one of {})",
            keys.join(", ")
        )));
    };
    let uses = if method == Method::Memmae {
        info.memmae
    } else {
        info.emmae
    };
    if !uses {
        return match strict {
            true => Err(config_error(format!(
                "{prefix}{key}: not an option of this method"
            ))),
            false => Ok(()),
        };
    }
    if value.is_none() {
        return Ok(());
    }
    let v: f64 = value
        .extract()
        .ok()
        .filter(|_| !value.is_instance_of::<pyo3::types::PyBool>())
        .ok_or_else(|| config_error(format!("{prefix}{key}: expected a number")))?;
    let r = if method == Method::Memmae {
        m.set(key, v)
    } else {
        e.set(key, v)
    };
    r.map_err(|err| option_error(&format!("{prefix}{key}"), err))
}

/// A configuration error on option `name` (the core's reason without its
/// own name for the value).
fn option_error(name: &str, err: crate::Error) -> PyErr {
    let why = match err {
        crate::Error::InvalidParameter { reason, .. } => reason.to_string(),
        other => other.to_string(),
    };
    config_error(format!("{name}: {why}"))
}

/// The spacecraft and the configuration a `Memmae` / `Emmae` is built with:
/// a `_core.Spacecraft`, or a `memmae.SpacecraftConfig` whose `sensors`,
/// `[detector]` and `[diagnoser]` tables apply; then the keyword options.
fn configure(
    method: Method,
    spacecraft: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<(usize, Box<dyn Diagnoser + Send + Sync>)> {
    let (sc, m, e) = settings(method, spacecraft, options)?;
    let d = build(method, &sc, m, e)?;
    Ok((d.wheel_count(), d))
}

/// What [`configure`] builds from: the spacecraft and both methods'
/// configurations with the tables and keyword options applied.
fn settings(
    method: Method,
    spacecraft: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<(AnySpacecraft, MemmaeConfig, EmmaeConfig)> {
    let (mut m, mut e) = (MemmaeConfig::default(), EmmaeConfig::default());
    let sc = if let Ok(sc) = spacecraft.cast::<PySpacecraft>() {
        sc.get().inner.clone()
    } else {
        let core = spacecraft.call_method0("to_core").map_err(|_| {
            input_error("spacecraft: expected a memmae.SpacecraftConfig or memmae._core.Spacecraft")
        })?;
        let sensors = spacecraft.getattr("sensors")?;
        for o in OPTIONS.iter().filter(|o| o.table == Table::Sensors) {
            let key = o.key;
            let v = sensors.getattr(key)?;
            apply(method, &mut m, &mut e, key, &v, "sensors.", false)?;
        }
        for table in ["detector", "diagnoser"] {
            let d = spacecraft.getattr(table)?;
            let d = d
                .cast::<PyDict>()
                .map_err(|_| config_error(format!("{table}: expected a table")))?;
            let prefix = format!("{table}.");
            for (k, v) in d.iter() {
                apply(
                    method,
                    &mut m,
                    &mut e,
                    &k.extract::<String>()?,
                    &v,
                    &prefix,
                    false,
                )?;
            }
        }
        let sc = core.cast::<PySpacecraft>().map_err(PyErr::from)?;
        sc.get().inner.clone()
    };
    for (k, v) in options.into_iter().flat_map(|d| d.iter()) {
        apply(
            method,
            &mut m,
            &mut e,
            &k.extract::<String>()?,
            &v,
            "",
            true,
        )?;
    }
    Ok((sc, m, e))
}

/// A float vector argument: a numpy array of any numeric dtype or a sequence.
fn vector(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = match obj.extract::<PyReadonlyArray1<'_, f64>>() {
        Ok(a) => a.as_array().to_vec(),
        Err(_) => obj
            .extract()
            .map_err(|_| input_error(format!("{name}: expected a sequence of {n} numbers")))?,
    };
    if v.len() != n {
        return Err(input_error(format!(
            "{name}: expected {n} values, got {}",
            v.len()
        )));
    }
    Ok(v)
}

fn hypothesis_label(h: &Hypothesis) -> String {
    match h {
        Hypothesis::NoFault => "none".to_string(),
        Hypothesis::DeliveredTorque { wheel } => format!("RW{}", wheel + 1),
        Hypothesis::Cause { wheel, cause } => format!("RW{}:{}", wheel + 1, cause.letter()),
    }
}

fn decision_label(d: &Decision) -> Option<String> {
    match d {
        Decision::Pending => None,
        Decision::NoFault => Some("none".to_string()),
        Decision::Causes(set) => cause_label(*set),
    }
}

/// `K|bias` for a set of causes; `None` for the empty set.
fn cause_label(set: CauseSet) -> Option<String> {
    (!set.is_empty()).then(|| set.iter().map(|c| c.letter()).collect::<Vec<_>>().join("|"))
}

/// One event: `(wheel 1-based, event, cause, probability, estimate, estimate_std)`.
type EventTuple = (
    usize,
    &'static str,
    Option<String>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
);

fn events(r: &Report) -> impl Iterator<Item = EventTuple> + '_ {
    let finite = |v: f64| (!v.is_nan()).then_some(v);
    r.events().iter().map(move |e| match e.kind {
        EventKind::Flagged => (e.wheel + 1, "flagged", None, None, None, None),
        EventKind::Held(set) => (e.wheel + 1, "held", cause_label(set), None, None, None),
        EventKind::Resumed => (e.wheel + 1, "resumed", None, None, None, None),
        EventKind::Cleared(set) => (e.wheel + 1, "cleared", cause_label(set), None, None, None),
        EventKind::Final(d) => (
            e.wheel + 1,
            "final",
            decision_label(&d),
            finite(e.probability),
            finite(e.estimate),
            finite(e.estimate_std),
        ),
        EventKind::Diagnosed(d) => (
            e.wheel + 1,
            "diagnosed",
            decision_label(&d),
            finite(e.probability),
            finite(e.estimate),
            finite(e.estimate_std),
        ),
    })
}

/// Shared by `Memmae` and `Emmae`: streaming `step()`, batch `run()`.
#[pyclass(name = "Diagnoser", module = "memmae._core", subclass)]
pub struct PyDiagnoser {
    inner: Box<dyn Diagnoser + Send + Sync>,
    n: usize,
}

#[pymethods]
impl PyDiagnoser {
    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.n
    }
    /// Samples skipped so far because a measurement was missing (NaN) or rejected.
    #[getter]
    fn skipped(&self) -> u64 {
        self.inner.skipped()
    }
    /// What the measurement screen rejected so far: channel values
    /// `out_of_range`, `jumps` and `stuck`, `rejected_samples` (samples
    /// with a rejected channel) and `restarts` (after gaps).
    #[getter]
    fn screen_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.inner.screen_counts();
        let d = PyDict::new(py);
        d.set_item("out_of_range", c.out_of_range)?;
        d.set_item("jumps", c.jumps)?;
        d.set_item("stuck", c.stuck)?;
        d.set_item("rejected_samples", c.rejected_samples)?;
        d.set_item("restarts", c.restarts)?;
        Ok(d)
    }
    /// Labels of the always-running bank's hypotheses (`none`, `RW1`, ... or
    /// `RW1:K`, ...; empty for MEMMAE, whose banks are per flagged wheel).
    #[getter]
    fn hypotheses(&self) -> Vec<String> {
        self.inner
            .hypotheses()
            .iter()
            .map(hypothesis_label)
            .collect()
    }

    /// One sample: `t` (s), `gyro` (3, rad/s; NaN: missing), `wheel_speeds`
    /// (N, rad/s; NaN: missing) and `wheel_cmds`, the torque commands
    /// issued at `t` and held over `[t, t + dt)` (N, N m). Returns a `Step`.
    fn step(
        &mut self,
        t: f64,
        gyro: &Bound<'_, PyAny>,
        wheel_speeds: &Bound<'_, PyAny>,
        wheel_cmds: &Bound<'_, PyAny>,
    ) -> PyResult<PyStep> {
        let g = vector(gyro, "gyro", 3)?;
        let w = vector(wheel_speeds, "wheel_speeds", self.n)?;
        let c = vector(wheel_cmds, "wheel_cmds", self.n)?;
        let r = self.inner.step_slices(t, &[g[0], g[1], g[2]], &w, &c)?;
        Ok(PyStep { r: *r })
    }

    /// Whole arrays (`t` (n,), `gyro` (n, 3), `wheel_speeds` (n, N),
    /// `wheel_cmds` (n, N), any numeric dtype) in Rust with the GIL
    /// released; same numbers as stepping, and a later call continues
    /// where the last one ended (a file in chunks). Returns a dict of
    /// arrays and the list of events. `first_row` numbers the rows in
    /// error messages (the chunk's first row in its file). `flags_only`
    /// collects only `t` and `flagged` (the same flags; a campaign's ROC
    /// needs no more, and the other columns are most of a nominal run's
    /// cost).
    #[pyo3(signature = (t, gyro, wheel_speeds, wheel_cmds, *, first_row = 1, flags_only = false))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        gyro: &Bound<'py, PyAny>,
        wheel_speeds: &Bound<'py, PyAny>,
        wheel_cmds: &Bound<'py, PyAny>,
        first_row: usize,
        flags_only: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = Inputs::read(py, t, gyro, wheel_speeds, wheel_cmds, self.n)?;
        let (rows, n) = (x.t.len(), self.n);
        let (inner, x_) = (&mut self.inner, &x);
        let out = py.detach(move || {
            let hypotheses = inner.hypotheses().len();
            let mut cols = Columns::new(if flags_only { 0 } else { rows }, n, hypotheses);
            let mut flags = Vec::with_capacity(if flags_only { rows * n } else { 0 });
            for k in 0..rows {
                let r = x_.step(inner.as_mut(), k).map_err(|e| (k, e))?;
                if flags_only {
                    flags.extend(r.wheels().iter().map(|x| x.flagged));
                } else {
                    cols.push(r);
                }
            }
            Ok::<_, (usize, crate::Error)>((cols, flags))
        });
        let (cols, flags) = out.map_err(|e| row_error(py, &x.t, first_row, e))?;
        if !flags_only {
            return cols.into_dict(py);
        }
        let d = PyDict::new(py);
        let flagged =
            Array2::from_shape_vec((rows, n), flags).map_err(|e| input_error(e.to_string()))?;
        d.set_item("t", Array1::from(x.t).into_pyarray(py))?;
        d.set_item("flagged", flagged.into_pyarray(py))?;
        Ok(d)
    }
}

/// A batch's input arrays, checked and converted (rows contiguous).
struct Inputs {
    t: Vec<f64>,
    gyro: Array2<f64>,
    speeds: Array2<f64>,
    cmds: Array2<f64>,
}

impl Inputs {
    fn read<'py>(
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        gyro: &Bound<'py, PyAny>,
        wheel_speeds: &Bound<'py, PyAny>,
        wheel_cmds: &Bound<'py, PyAny>,
        n: usize,
    ) -> PyResult<Self> {
        let t = as_f64(py, t, "t", 1)?;
        let t: PyReadonlyArray1<'py, f64> = t.extract()?;
        let t = t.as_array().to_vec();
        let rows = t.len();
        Ok(Self {
            gyro: matrix(py, gyro, "gyro", rows, 3)?,
            speeds: matrix(py, wheel_speeds, "wheel_speeds", rows, n)?,
            cmds: matrix(py, wheel_cmds, "wheel_cmds", rows, n)?,
            t,
        })
    }

    /// Row `k` through `d`.
    fn step<'d>(
        &self,
        d: &'d mut (dyn Diagnoser + Send + Sync),
        k: usize,
    ) -> crate::Result<&'d Report> {
        let g = [self.gyro[[k, 0]], self.gyro[[k, 1]], self.gyro[[k, 2]]];
        let (w, c) = (self.speeds.row(k), self.cmds.row(k));
        // `matrix` returns standard layout: its rows are contiguous
        let (w, c) = (w.as_slice().unwrap_or(&[]), c.as_slice().unwrap_or(&[]));
        d.step_slices(self.t[k], &g, w, c)
    }
}

/// MEMMAE's step 1 at several false-alarm settings over the same data, in
/// one pass with the GIL released (a campaign's ROC).
///
/// `detection_sweep(spacecraft, false_alarm_rates, t, gyro, wheel_speeds,
/// wheel_cmds, *, first_row=1, **options)`: arguments as `Memmae` and its
/// `run()`; `false_alarm_rates` in false alarms per wheel-hour. Returns a
/// bool array `(settings, rows, N)`: the flags each setting raises, the same
/// as `Memmae(spacecraft, false_alarm_rate=r, detect_only=1,
/// **options).run(...)["flagged"]` for each `r`.
#[pyfunction]
#[pyo3(signature = (spacecraft, false_alarm_rates, t, gyro, wheel_speeds, wheel_cmds, *, first_row = 1, **options))]
#[allow(clippy::too_many_arguments)]
pub fn detection_sweep<'py>(
    py: Python<'py>,
    spacecraft: &Bound<'py, PyAny>,
    false_alarm_rates: &Bound<'py, PyAny>,
    t: &Bound<'py, PyAny>,
    gyro: &Bound<'py, PyAny>,
    wheel_speeds: &Bound<'py, PyAny>,
    wheel_cmds: &Bound<'py, PyAny>,
    first_row: usize,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, numpy::PyArray3<bool>>> {
    let rates: Vec<f64> = false_alarm_rates
        .extract()
        .map_err(|_| input_error("false_alarm_rates: expected a sequence of numbers"))?;
    if rates.is_empty() {
        return Err(input_error("false_alarm_rates: expected at least one rate"));
    }
    for key in ["false_alarm_rate", "detect_only"] {
        if options.is_some_and(|o| o.contains(key).unwrap_or(false)) {
            return Err(config_error(format!(
                "{key}: set by the sweep, not an option of it"
            )));
        }
    }
    let (sc, m, _) = settings(Method::Memmae, spacecraft, options)?;
    for (i, &rate) in rates.iter().enumerate() {
        let mut cfg = m;
        cfg.detect_only = true;
        cfg.set("false_alarm_rate", rate)
            .and_then(|()| cfg.validate())
            .map_err(|err| option_error(&format!("false_alarm_rates[{i}]"), err))?;
    }
    let mut sweep = build_sweep(&sc, m, &rates)?;
    let n = sweep.wheel_count();
    let x = Inputs::read(py, t, gyro, wheel_speeds, wheel_cmds, n)?;
    let rows = x.t.len();
    let settings = rates.len();
    let x_ = &x;
    let out = py.detach(move || {
        let mut flags = vec![false; settings * rows * n];
        let mut row = vec![false; settings * n];
        for k in 0..rows {
            let g = [x_.gyro[[k, 0]], x_.gyro[[k, 1]], x_.gyro[[k, 2]]];
            let (w, c) = (x_.speeds.row(k), x_.cmds.row(k));
            // `matrix` returns standard layout: its rows are contiguous
            let (w, c) = (w.as_slice().unwrap_or(&[]), c.as_slice().unwrap_or(&[]));
            sweep
                .step_slices(x_.t[k], &g, w, c, &mut row)
                .map_err(|e| (k, e))?;
            for (s, r) in row.chunks_exact(n).enumerate() {
                let at = (s * rows + k) * n;
                flags[at..at + n].copy_from_slice(r);
            }
        }
        Ok::<_, (usize, crate::Error)>(flags)
    });
    let flags = out.map_err(|e| row_error(py, &x.t, first_row, e))?;
    let a = Array3::from_shape_vec((rates.len(), rows, n), flags)
        .map_err(|e| input_error(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Converts an array-like argument to a float64 ndarray of `ndim` dimensions.
fn as_f64<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let a = py
        .import("numpy")?
        .call_method1("asarray", (obj, "float64"))
        .map_err(|_| input_error(format!("{name}: expected an array of numbers")))?;
    let got: usize = a.getattr("ndim")?.extract()?;
    if got != ndim {
        return Err(input_error(format!(
            "{name}: expected {ndim} dimension(s), got {got}"
        )));
    }
    Ok(a)
}

fn matrix(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<Array2<f64>> {
    let a = as_f64(py, obj, name, 2)?;
    let a: PyReadonlyArray2<'_, f64> = a.extract()?;
    let v = a.as_array();
    if v.shape() != [rows, cols] {
        return Err(input_error(format!(
            "{name}: expected shape ({rows}, {cols}), got {:?}",
            v.shape()
        )));
    }
    // rows contiguous whatever the input's order (a DataFrame is column-major)
    Ok(v.as_standard_layout().into_owned())
}

/// A batch run's outputs, filled row by row from the reports.
struct Columns {
    n: usize,
    t: Vec<f64>,
    flagged: Vec<bool>,
    state: Vec<i8>,
    per_wheel: [Vec<f64>; 7],
    probabilities: Vec<f64>,
    decision: Vec<i8>,
    mode: Vec<u32>,
    ekf_steps: Vec<u32>,
    skipped: Vec<bool>,
    rejected: Vec<bool>,
    restarted: Vec<bool>,
    fused: Vec<f64>,
    hypothesis_p: Vec<f64>,
    h: usize,
    events: Vec<(f64, EventTuple)>,
}

/// Per-wheel float columns, in `Columns::per_wheel` order.
const PER_WHEEL: [&str; 7] = [
    "statistic",
    "threshold",
    "kappa",
    "beta",
    "probability",
    "estimate",
    "estimate_std",
];

impl Columns {
    fn new(rows: usize, n: usize, h: usize) -> Self {
        fn grid<T>(len: usize) -> Vec<T> {
            Vec::with_capacity(len)
        }
        let g = rows * n;
        Self {
            n,
            t: Vec::with_capacity(rows),
            flagged: grid(g),
            state: grid(g),
            per_wheel: core::array::from_fn(|_| grid(g)),
            probabilities: Vec::with_capacity(rows * n * BANK_SIZE),
            decision: grid(g),
            mode: Vec::with_capacity(rows),
            ekf_steps: Vec::with_capacity(rows),
            skipped: Vec::with_capacity(rows),
            rejected: Vec::with_capacity(rows),
            restarted: Vec::with_capacity(rows),
            fused: Vec::with_capacity(rows * (n + 3)),
            hypothesis_p: Vec::with_capacity(rows * h),
            h,
            events: Vec::new(),
        }
    }

    fn push(&mut self, r: &Report) {
        self.t.push(r.t);
        for w in r.wheels() {
            let d = w.diagnosis;
            self.flagged.push(w.flagged);
            self.state.push(w.state as i8);
            let values = [
                w.statistic,
                w.threshold,
                w.kappa,
                w.beta,
                d.map_or(f64::NAN, |d| d.probability),
                d.map_or(f64::NAN, |d| d.estimate),
                d.map_or(f64::NAN, |d| d.estimate_std),
            ];
            for (col, v) in self.per_wheel.iter_mut().zip(values) {
                col.push(v);
            }
            self.probabilities
                .extend(d.map_or([f64::NAN; BANK_SIZE], |d| d.probabilities));
            self.decision.push(d.map_or(-1, |d| d.decision.code()));
        }
        self.mode.push(r.mode);
        self.ekf_steps.push(r.ekf_steps);
        self.skipped.push(r.skipped);
        self.rejected.push(r.rejected);
        self.restarted.push(r.restarted);
        self.fused.extend_from_slice(r.fused_state());
        self.hypothesis_p
            .extend_from_slice(r.hypothesis_probabilities());
        self.events.extend(events(r).map(|e| (r.t, e)));
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let (m, n) = (self.t.len(), self.n);
        let bad = |e: numpy::ndarray::ShapeError| input_error(e.to_string());
        let d = PyDict::new(py);
        d.set_item("t", Array1::from(self.t).into_pyarray(py))?;
        d.set_item(
            "flagged",
            Array2::from_shape_vec((m, n), self.flagged)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        d.set_item(
            "state",
            Array2::from_shape_vec((m, n), self.state)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        for (name, col) in PER_WHEEL.iter().zip(self.per_wheel) {
            d.set_item(
                name,
                Array2::from_shape_vec((m, n), col)
                    .map_err(bad)?
                    .into_pyarray(py),
            )?;
        }
        let p = Array3::from_shape_vec((m, n, BANK_SIZE), self.probabilities).map_err(bad)?;
        d.set_item("probabilities", p.into_pyarray(py))?;
        d.set_item(
            "decision",
            Array2::from_shape_vec((m, n), self.decision)
                .map_err(bad)?
                .into_pyarray(py),
        )?;
        d.set_item("mode", Array1::from(self.mode).into_pyarray(py))?;
        d.set_item("ekf_steps", Array1::from(self.ekf_steps).into_pyarray(py))?;
        d.set_item("skipped", Array1::from(self.skipped).into_pyarray(py))?;
        d.set_item("rejected", Array1::from(self.rejected).into_pyarray(py))?;
        d.set_item("restarted", Array1::from(self.restarted).into_pyarray(py))?;
        let fused = Array2::from_shape_vec((m, n + 3), self.fused).map_err(bad)?;
        d.set_item("fused_state", fused.into_pyarray(py))?;
        let hp = Array2::from_shape_vec((m, self.h), self.hypothesis_p).map_err(bad)?;
        d.set_item("hypothesis_probabilities", hp.into_pyarray(py))?;
        let ev = PyList::empty(py);
        for (t, e) in self.events {
            ev.append((t, e.0, e.1, e.2, e.3, e.4, e.5))?;
        }
        d.set_item("events", ev)?;
        Ok(d)
    }
}

/// MEMMAE: a sequential test per wheel (step 1), cause banks for flagged wheels (step 2).
///
/// `Memmae(spacecraft, **options)`: `spacecraft` is a
/// `memmae.SpacecraftConfig` (its sample time, sensor noise and
/// `[detector]` / `[diagnoser]` tables apply) or a `_core.Spacecraft`;
/// `options` are tuning keys by name (units and defaults:
/// `memmae.estimators.OPTIONS`, e.g. `false_alarm_rate` in false alarms per
/// wheel-hour). Feed it with `step(t, gyro, wheel_speeds, wheel_cmds)` or
/// `run(...)` on whole arrays; SI units, wheels 1-based in events. The
/// documentation's Python API and method pages have the details.
#[pyclass(name = "Memmae", module = "memmae._core", extends = PyDiagnoser)]
pub struct PyMemmae;

#[pymethods]
impl PyMemmae {
    #[new]
    #[pyo3(signature = (spacecraft, **options))]
    fn new(
        spacecraft: &Bound<'_, PyAny>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let (n, inner) = configure(Method::Memmae, spacecraft, options)?;
        Ok(PyClassInitializer::from(PyDiagnoser { inner, n }).add_subclass(Self))
    }
}

/// EMMAE baseline: `N + 1` filters ("no fault" and "wheel i delivers an
/// unknown torque"), or `4 N + 1`, one per wheel and cause, with `full=True`.
///
/// `Emmae(spacecraft, *, full=False, **options)`, arguments as `Memmae`;
/// the same `step()` / `run()` and result shapes.
#[pyclass(name = "Emmae", module = "memmae._core", extends = PyDiagnoser)]
pub struct PyEmmae;

#[pymethods]
impl PyEmmae {
    #[new]
    #[pyo3(signature = (spacecraft, *, full = false, **options))]
    fn new(
        spacecraft: &Bound<'_, PyAny>,
        full: bool,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let method = if full {
            Method::EmmaeFull
        } else {
            Method::Emmae
        };
        let (n, inner) = configure(method, spacecraft, options)?;
        Ok(PyClassInitializer::from(PyDiagnoser { inner, n }).add_subclass(Self))
    }
}

/// One step's report seen from Python (the same for every method); Python
/// objects are built only when an attribute is read.
#[pyclass(name = "Step", module = "memmae._core", frozen)]
pub struct PyStep {
    r: Report,
}

impl PyStep {
    fn per_wheel<T>(&self, f: impl Fn(&crate::estimators::WheelReport) -> T) -> Vec<T> {
        self.r.wheels().iter().map(f).collect()
    }
    /// `{wheel (1-based): value}` for the wheels with a diagnosis.
    fn diagnosed<'py, T: IntoPyObject<'py>>(
        &self,
        py: Python<'py>,
        f: impl Fn(&crate::estimators::Diagnosis) -> T,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (i, w) in self.r.wheels().iter().enumerate() {
            if let Some(x) = &w.diagnosis {
                d.set_item(i + 1, f(x))?;
            }
        }
        Ok(d)
    }
}

#[pymethods]
impl PyStep {
    /// Sample time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.r.t
    }
    /// Step-1 flag per wheel.
    #[getter]
    fn flagged(&self) -> Vec<bool> {
        self.per_wheel(|w| w.flagged)
    }
    /// Step-1 state per wheel (0 healthy, 1 flagged with the fault showing,
    /// 2 held: flagged, the fault not showing, not yet proven healthy).
    #[getter]
    fn state(&self) -> Vec<i8> {
        self.per_wheel(|w| w.state as i8)
    }
    /// Test statistic per wheel (MEMMAE: CUSUM in noise floors; EMMAE: the
    /// wheel's probability).
    #[getter]
    fn statistic(&self) -> Vec<f64> {
        self.per_wheel(|w| w.statistic)
    }
    /// The statistic's flag threshold per wheel.
    #[getter]
    fn threshold(&self) -> Vec<f64> {
        self.per_wheel(|w| w.threshold)
    }
    /// Torque-gain estimate per wheel (NaN for EMMAE).
    #[getter]
    fn kappa(&self) -> Vec<f64> {
        self.per_wheel(|w| w.kappa)
    }
    /// Unexplained-torque estimate per wheel, N m (NaN for EMMAE).
    #[getter]
    fn beta(&self) -> Vec<f64> {
        self.per_wheel(|w| w.beta)
    }
    /// Flagged wheels, 1-based.
    #[getter]
    fn faulty_wheels(&self) -> Vec<usize> {
        (0..self.r.wheel_count())
            .filter(|i| self.r.mode & (1 << i) != 0)
            .map(|i| i + 1)
            .collect()
    }
    /// Fault mode bitmask (bit i-1 for wheel i).
    #[getter]
    fn mode(&self) -> u32 {
        self.r.mode
    }
    /// Per diagnosed wheel: probabilities of no fault and of each cause.
    #[getter]
    fn probabilities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for (i, w) in self.r.wheels().iter().enumerate() {
            if let Some(d) = &w.diagnosis {
                let p = PyDict::new(py);
                p.set_item("none", d.probabilities[0])?;
                for (c, v) in CAUSE_TABLE.iter().zip(&d.probabilities[1..]) {
                    p.set_item(c.letter, *v)?;
                }
                out.set_item(i + 1, p)?;
            }
        }
        Ok(out)
    }
    /// Decided cause per diagnosed wheel (`K`, `c|bias`, `none`; None while pending).
    #[getter]
    fn causes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.diagnosed(py, |d| decision_label(&d.decision))
    }
    /// Estimate of the most probable cause per diagnosed wheel (physical units).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.diagnosed(py, |d| d.estimate)
    }
    /// Standard deviation of each estimate.
    #[getter]
    fn estimate_stds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.diagnosed(py, |d| d.estimate_std)
    }
    /// Events at this sample: `(wheel, event, cause, probability, estimate)`.
    #[getter]
    fn events(&self) -> Vec<EventTuple> {
        events(&self.r).collect()
    }
    /// Fused state `[wx, wy, wz, W1..WN]` (eq. 18).
    #[getter]
    fn fused_state(&self) -> Vec<f64> {
        self.r.fused_state().to_vec()
    }
    /// Probabilities of the always-running bank (EMMAE; empty for MEMMAE).
    #[getter]
    fn hypothesis_probabilities(&self) -> Vec<f64> {
        self.r.hypothesis_probabilities().to_vec()
    }
    /// EKF steps at this sample.
    #[getter]
    fn ekf_steps(&self) -> u32 {
        self.r.ekf_steps
    }
    /// Whether the sample was missing (NaN) or rejected, and skipped.
    #[getter]
    fn skipped(&self) -> bool {
        self.r.skipped
    }
    /// Whether the measurement screen rejected a channel of this sample.
    #[getter]
    fn rejected(&self) -> bool {
        self.r.rejected
    }
    /// Whether the estimators restarted at this sample after a gap.
    #[getter]
    fn restarted(&self) -> bool {
        self.r.restarted
    }

    /// All attributes as a plain dict.
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for name in STEP_FIELDS {
            d.set_item(name, slf.getattr(name)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Step(t={}, faulty_wheels={:?})",
            self.r.t,
            self.faulty_wheels()
        )
    }
}

/// The attributes of a `Step`, in `to_dict` order.
const STEP_FIELDS: [&str; 20] = [
    "t",
    "flagged",
    "state",
    "statistic",
    "threshold",
    "kappa",
    "beta",
    "faulty_wheels",
    "mode",
    "probabilities",
    "causes",
    "estimates",
    "estimate_stds",
    "events",
    "fused_state",
    "hypothesis_probabilities",
    "ekf_steps",
    "skipped",
    "rejected",
    "restarted",
];

/// Recursive least squares of 1 to 4 parameters with stabilized forgetting.
#[pyclass(name = "Rls", module = "memmae._core")]
pub struct PyRls {
    inner: Rls<4>,
    p: usize,
}

#[pymethods]
impl PyRls {
    #[new]
    #[pyo3(signature = (theta0, *, forgetting_factor = 0.98, delta = 1e-4))]
    fn new(theta0: Vec<f64>, forgetting_factor: f64, delta: f64) -> PyResult<Self> {
        let p = theta0.len();
        if !(1..=4).contains(&p) {
            return Err(input_error(format!(
                "theta0: 1 to 4 parameters are supported, got {p}"
            )));
        }
        let padded = SVector::<f64, 4>::from_fn(|i, _| theta0.get(i).copied().unwrap_or(0.0));
        Ok(Self {
            inner: Rls::new(padded, delta, forgetting_factor)?,
            p,
        })
    }

    /// One update with regressor `x` (length P) and observation `y`;
    /// returns `(a-priori residual, theta)`.
    fn step(&mut self, x: &Bound<'_, PyAny>, y: f64) -> PyResult<(f64, Vec<f64>)> {
        let x = vector(x, "x", self.p)?;
        let xv = SVector::<f64, 4>::from_fn(|i, _| x.get(i).copied().unwrap_or(0.0));
        let u = self.inner.update(&xv, y)?;
        Ok((u.residual, self.theta()))
    }

    /// Current estimate.
    #[getter]
    fn theta(&self) -> Vec<f64> {
        self.inner.theta().iter().take(self.p).copied().collect()
    }

    /// Current `P` as a nested list.
    #[getter]
    fn covariance(&self) -> Vec<Vec<f64>> {
        let c = self.inner.covariance();
        (0..self.p)
            .map(|i| (0..self.p).map(|j| c[(i, j)]).collect())
            .collect()
    }
}

/// `memmae._core.OPTIONS`, `CAUSES` and `FAULT_KINDS` (kind name to
/// cause letter): the core's tables for Python.
pub fn tables(py: Python<'_>) -> PyResult<[Bound<'_, PyAny>; 3]> {
    let (m, e) = (MemmaeConfig::default(), EmmaeConfig::default());
    let options = PyList::empty(py);
    for o in OPTIONS {
        let d = PyDict::new(py);
        d.set_item("key", o.key)?;
        d.set_item("table", o.table.name())?;
        let methods: Vec<&str> = [(o.memmae, "memmae"), (o.emmae, "emmae")]
            .into_iter()
            .filter_map(|(used, name)| used.then_some(name))
            .collect();
        d.set_item("methods", methods)?;
        let default = m.get(o.key).or_else(|| e.get(o.key));
        d.set_item("default", default.filter(|v| !v.is_nan()))?;
        d.set_item("unit", o.unit)?;
        d.set_item("doc", o.doc)?;
        options.append(d)?;
    }
    let causes = PyList::empty(py);
    for c in CAUSE_TABLE {
        let d = PyDict::new(py);
        d.set_item("letter", c.letter)?;
        d.set_item("unit", c.unit)?;
        d.set_item("meaning", c.meaning)?;
        d.set_item("min", c.min)?;
        d.set_item("max", c.max)?;
        d.set_item("process_noise", c.process_noise)?;
        d.set_item("prior_std", c.prior_std)?;
        causes.append(d)?;
    }
    let kinds = PyDict::new(py);
    for name in crate::models::FaultKind::NAMES {
        let kind = crate::models::FaultKind::from_name(name, 0.5).expect("a listed name");
        kinds.set_item(name, kind.cause().letter())?;
    }
    Ok([options.into_any(), causes.into_any(), kinds.into_any()])
}
