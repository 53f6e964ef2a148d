//! pyo3 bindings, compiled only with the `python` feature and built by
//! maturin as `memmae._core`. Thin: convert, call the core, convert back, map
//! errors. Diagnosers are `Box<dyn Diagnoser>` built by one factory
//! (`estimators::build`); the spacecraft and the simulator are served for 3
//! to 8 wheels by enums over the const-generic core types (see [`dispatch`]).

mod errors;
mod estimators;
mod sim;
mod spacecraft;

use pyo3::prelude::*;

/// `match` over the `N3` ... `N8` variants of an enum, binding the inner
/// value to `$x` and evaluating `$body` (generic in the wheel count).
macro_rules! dispatch {
    ($enum:ident, $value:expr, $x:ident => $body:expr) => {
        match $value {
            $enum::N3($x) => $body,
            $enum::N4($x) => $body,
            $enum::N5($x) => $body,
            $enum::N6($x) => $body,
            $enum::N7($x) => $body,
            $enum::N8($x) => $body,
        }
    };
}

/// Like [`dispatch`], wrapping the result back into the same variant of
/// another enum.
macro_rules! map_variant {
    ($from:ident => $to:ident, $value:expr, $x:ident => $body:expr) => {
        match $value {
            $from::N3($x) => $to::N3($body),
            $from::N4($x) => $to::N4($body),
            $from::N5($x) => $to::N5($body),
            $from::N6($x) => $to::N6($body),
            $from::N7($x) => $to::N7($body),
            $from::N8($x) => $to::N8($body),
        }
    };
}
pub(crate) use dispatch;
pub(crate) use map_variant;

/// `[roll, pitch, yaw]` (deg, 3-2-1) of each row quaternion (scalar last).
#[pyfunction]
fn euler321_deg<'py>(
    py: Python<'py>,
    q: numpy::PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let q = quaternions(&q)?;
    let out = numpy::ndarray::Array2::from_shape_fn((q.len(), 3), |(k, j)| {
        crate::math::quat_to_euler321(&q[k])[j].to_degrees()
    });
    Ok(numpy::IntoPyArray::into_pyarray(out, py))
}

/// The quaternion (scalar last, `q4 >= 0`) of Euler angles in degrees (3-2-1).
#[pyfunction]
fn quat_from_euler_deg(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let q =
        crate::math::quat_from_euler321(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
    [q[0], q[1], q[2], q[3]]
}

/// Rotation angle (deg) from each row attitude to `target`.
#[pyfunction]
fn angle_between_deg<'py>(
    py: Python<'py>,
    q: numpy::PyReadonlyArray2<'py, f64>,
    target: [f64; 4],
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let target = crate::math::Quat::from(target);
    let q = quaternions(&q)?;
    let out: Vec<f64> = q
        .iter()
        .map(|x| crate::math::quat_angle_between(x, &target).to_degrees())
        .collect();
    Ok(numpy::PyArray1::from_vec(py, out))
}

fn quaternions(q: &numpy::PyReadonlyArray2<'_, f64>) -> PyResult<Vec<crate::math::Quat>> {
    let v = q.as_array();
    if v.shape()[1] != 4 {
        return Err(errors::input_error(format!(
            "q: expected shape (n, 4), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| crate::math::Quat::new(r[0], r[1], r[2], r[3]))
        .collect())
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // the cause banks' scalar this extension was built with (`f32-filters`)
    m.add(
        "FILTER_SCALAR",
        if cfg!(feature = "f32-filters") {
            "f32"
        } else {
            "f64"
        },
    )?;
    m.add_function(wrap_pyfunction!(euler321_deg, m)?)?;
    m.add_function(wrap_pyfunction!(quat_from_euler_deg, m)?)?;
    m.add_function(wrap_pyfunction!(angle_between_deg, m)?)?;
    m.add_function(wrap_pyfunction!(sim::validate_sensors, m)?)?;
    m.add_function(wrap_pyfunction!(estimators::detection_sweep, m)?)?;
    m.add_class::<spacecraft::PySpacecraft>()?;
    m.add_class::<sim::PySimulator>()?;
    m.add_class::<sim::PySimSample>()?;
    m.add_class::<estimators::PyDiagnoser>()?;
    m.add_class::<estimators::PyMemmae>()?;
    m.add_class::<estimators::PyEmmae>()?;
    m.add_class::<estimators::PyStep>()?;
    m.add_class::<estimators::PyRls>()?;
    let [options, causes, kinds] = estimators::tables(m.py())?;
    m.add("OPTIONS", options)?;
    m.add("CAUSES", causes)?;
    m.add("FAULT_KINDS", kinds)?;
    m.add("SHOWS_CLEARLY", crate::estimators::memmae::SHOWS_CLEARLY)?;
    m.add("SMOOTH_DT", crate::sim::SMOOTH_DT)?;
    Ok(())
}
