//! Real-valued array arguments: numbers, lists or arrays of any real dtype,
//! converted to f64 (borrowed when already f64). A complex array is refused:
//! numpy's own cast would drop the imaginary part with only a warning.

use std::ops::Deref;

use numpy::{AllowTypeChange, Ix1, Ix2, PyArrayDescrMethods, PyArrayLike, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

/// An f64 array argument of dimension `D` (see the module documentation).
pub struct Real<'py, D: numpy::ndarray::Dimension>(PyArrayLike<'py, f64, D, AllowTypeChange>);

/// A 1-D real argument (a vector per joint, a wrench, ...).
pub type Vec1<'py> = Real<'py, Ix1>;
/// A 2-D real argument (a trajectory of states, a transform).
pub type Mat2<'py> = Real<'py, Ix2>;

impl<'a, 'py, D: numpy::ndarray::Dimension + 'py> FromPyObject<'a, 'py> for Real<'py, D> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let complex = match ob.cast::<PyUntypedArray>() {
            Ok(array) => array.dtype().kind() == b'c',
            Err(_) => ob.is_instance_of::<pyo3::types::PyComplex>(),
        };
        if complex {
            return Err(PyTypeError::new_err(
                "expected real numbers, got complex ones (the imaginary part would be dropped)",
            ));
        }
        Ok(Real(ob.extract()?))
    }
}

impl<'py, D: numpy::ndarray::Dimension> Deref for Real<'py, D> {
    type Target = PyArrayLike<'py, f64, D, AllowTypeChange>;

    fn deref(&self) -> &Self::Target {
        &self.0
    }
}
