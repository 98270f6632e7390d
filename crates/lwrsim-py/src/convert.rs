//! Conversions shared by the simulation classes: per-joint vectors in, a Robot
//! argument, a type's name for messages, (rows, n) arrays out.

use lwrsim_core::robot::Robot;
use numpy::ndarray::ArrayView2;
use numpy::PyArray2;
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

/// A (rows, n) array of `v`'s numbers (row-major), without a copy. Its buffer goes
/// back to the core's pool of log columns when the array dies
/// (lwrsim_core::log::give_back_column): the next run's log is written into pages
/// already mapped.
pub(crate) fn rows_out<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, n: usize) -> Bound<'py, PyArray2<f64>> {
    assert_eq!(v.len(), rows * n, "rows_out: {rows} x {n} numbers");
    let owner = Bound::new(py, PooledColumn { data: v }).expect("a PooledColumn");
    let view = ArrayView2::from_shape((rows, n), &owner.get().data[..]).expect("shape");
    // SAFETY: the array's base object is `owner`, which holds the buffer and never
    // changes it (frozen), so the memory stays valid and in place while the array lives.
    unsafe { PyArray2::borrow_from_array(&view, owner.clone().into_any()) }
}

/// The owner of an array's buffer made by [`rows_out`] (the array's base object).
#[pyclass(module = "lwrsim._core", frozen)]
pub(crate) struct PooledColumn {
    data: Vec<f64>,
}

impl Drop for PooledColumn {
    fn drop(&mut self) {
        lwrsim_core::log::give_back_column(std::mem::take(&mut self.data));
    }
}
