//! pyo3 bindings, compiled only with the `python` feature and built by
//! maturin as `memmae._core`. Thin: convert, call the core, convert back, map
//! errors. Wheel counts 3 to 8 are served by enums over the const-generic core
//! types (see [`dispatch`]).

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

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<spacecraft::PySpacecraft>()?;
    m.add_class::<sim::PySimulator>()?;
    m.add_class::<sim::PySimSample>()?;
    m.add_class::<estimators::PyMemmae>()?;
    m.add_class::<estimators::PyMemmaeStep>()?;
    m.add_class::<estimators::PyEmmae>()?;
    m.add_class::<estimators::PyEmmaeStep>()?;
    m.add_class::<estimators::PyRls>()?;
    Ok(())
}
