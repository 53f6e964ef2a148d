//! `memmae._core.Spacecraft`: a validated spacecraft of 3 to 8 wheels.

use nalgebra::{Matrix3, Vector3};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::dispatch;
use super::errors::input_error;
use crate::models::{Spacecraft, WheelParams};

/// A spacecraft of any supported wheel count.
#[derive(Debug, Clone)]
pub enum AnySpacecraft {
    /// 3 wheels.
    N3(Spacecraft<3>),
    /// 4 wheels.
    N4(Spacecraft<4>),
    /// 5 wheels.
    N5(Spacecraft<5>),
    /// 6 wheels.
    N6(Spacecraft<6>),
    /// 7 wheels.
    N7(Spacecraft<7>),
    /// 8 wheels.
    N8(Spacecraft<8>),
}

impl PySpacecraft {
    pub(crate) fn inner_wheel_count(&self) -> usize {
        self.inner.wheel_count()
    }
}

impl AnySpacecraft {
    fn wheel_count(&self) -> usize {
        dispatch!(AnySpacecraft, self, s => s.wheels().len())
    }
}

fn build<const N: usize>(
    inertia: Matrix3<f64>,
    wheels: &[WheelParams],
    eps: f64,
) -> crate::Result<Spacecraft<N>> {
    let arr: [WheelParams; N] = core::array::from_fn(|i| wheels[i]);
    Spacecraft::new(inertia, arr, eps)
}

fn column(name: &str, a: &PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<Vec<f64>> {
    let v = a.as_array();
    if v.len() != n {
        return Err(input_error(format!(
            "{name}: expected {n} values (one per wheel), got {}",
            v.len()
        )));
    }
    Ok(v.to_vec())
}

/// Spacecraft inertia and wheels (SI units; see `memmae.SpacecraftConfig`).
#[pyclass(name = "Spacecraft", module = "memmae._core", frozen)]
pub struct PySpacecraft {
    pub(crate) inner: AnySpacecraft,
}

#[pymethods]
impl PySpacecraft {
    #[new]
    #[pyo3(signature = (inertia, axes, wheel_inertia, motor_constant, max_current, max_speed, viscous, coulomb, stribeck, stribeck_speed, sign_eps = 0.05))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        inertia: PyReadonlyArray2<'_, f64>,
        axes: PyReadonlyArray2<'_, f64>,
        wheel_inertia: PyReadonlyArray1<'_, f64>,
        motor_constant: PyReadonlyArray1<'_, f64>,
        max_current: PyReadonlyArray1<'_, f64>,
        max_speed: PyReadonlyArray1<'_, f64>,
        viscous: PyReadonlyArray1<'_, f64>,
        coulomb: PyReadonlyArray1<'_, f64>,
        stribeck: PyReadonlyArray1<'_, f64>,
        stribeck_speed: PyReadonlyArray1<'_, f64>,
        sign_eps: f64,
    ) -> PyResult<Self> {
        let j = inertia.as_array();
        if j.shape() != [3, 3] {
            return Err(input_error(format!(
                "inertia: expected shape (3, 3), got {:?}",
                j.shape()
            )));
        }
        let a = axes.as_array();
        let n = a.shape()[0];
        if a.shape()[1] != 3 || !(3..=8).contains(&n) {
            return Err(input_error(format!(
                "axes: expected shape (N, 3) with 3 <= N <= 8, got {:?}",
                a.shape()
            )));
        }
        let cols = [
            column("wheel_inertia", &wheel_inertia, n)?,
            column("motor_constant", &motor_constant, n)?,
            column("max_current", &max_current, n)?,
            column("max_speed", &max_speed, n)?,
            column("viscous", &viscous, n)?,
            column("coulomb", &coulomb, n)?,
            column("stribeck", &stribeck, n)?,
            column("stribeck_speed", &stribeck_speed, n)?,
        ];
        let wheels: Vec<WheelParams> = (0..n)
            .map(|i| WheelParams {
                axis: Vector3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]]),
                inertia: cols[0][i],
                motor_constant: cols[1][i],
                max_current: cols[2][i],
                max_speed: cols[3][i],
                viscous: cols[4][i],
                coulomb: cols[5][i],
                stribeck: cols[6][i],
                stribeck_speed: cols[7][i],
            })
            .collect();
        let jm = Matrix3::from_fn(|r, c| j[[r, c]]);
        let inner = match n {
            3 => AnySpacecraft::N3(build(jm, &wheels, sign_eps)?),
            4 => AnySpacecraft::N4(build(jm, &wheels, sign_eps)?),
            5 => AnySpacecraft::N5(build(jm, &wheels, sign_eps)?),
            6 => AnySpacecraft::N6(build(jm, &wheels, sign_eps)?),
            7 => AnySpacecraft::N7(build(jm, &wheels, sign_eps)?),
            _ => AnySpacecraft::N8(build(jm, &wheels, sign_eps)?),
        };
        Ok(Self { inner })
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.inner.wheel_count()
    }

    fn __repr__(&self) -> String {
        format!("Spacecraft(wheels={})", self.inner.wheel_count())
    }
}
