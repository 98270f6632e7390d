//! Conversions shared by the simulation classes: per-joint vectors in, a Robot
//! argument, a type's name for messages, (rows, n) arrays out.

use lwrsim_core::robot::Robot;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::real::Vec1;
use crate::PyRobot;

pub(crate) fn vec_of(x: &Vec1<'_>) -> Vec<f64> {
    x.as_array().iter().copied().collect()
}

pub(crate) fn per_joint(name: &str, x: &Vec1<'_>, n: Option<usize>) -> PyResult<Vec<f64>> {
    let v = vec_of(x);
    if let Some(n) = n {
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name} must have {n} entries (one per joint), got {}",
                v.len()
            )));
        }
    }
    Ok(v)
}

pub(crate) fn robot_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Robot> {
    let r = obj
        .cast::<PyRobot>()
        .map_err(|_| PyTypeError::new_err(format!("{what} must be a Robot (lwrsim.Robot), got {}", type_name(obj))))?;
    Ok(r.borrow().robot().clone())
}

pub(crate) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

pub(crate) fn rows_out<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, n: usize) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((rows, n), v).expect("shape").into_pyarray(py)
}
