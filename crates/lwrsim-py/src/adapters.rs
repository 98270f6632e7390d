//! What `simulate` runs: a Python plant or reference object driven from the Rust
//! loop (the GIL re-acquired per call), a run's own copy of a Rust reference, and
//! the Rust form of a controller argument.

use lwrsim_core::control::Controller;
use lwrsim_core::plant::{Measurement, Plant};
use lwrsim_core::robot::Robot;
use lwrsim_core::sim::Reference;
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::controllers::{PyComputedTorque, PyPid};
use crate::convert::type_name;
use crate::real::Vec1;
use crate::trajectory::PyJointTrajectory;

/// Drives a Python plant object from the loop (the GIL re-acquired per call).
pub(crate) struct PyPlantAdapter {
    pub(crate) obj: Py<PyAny>,
    pub(crate) n: usize,
    pub(crate) meas: Measurement,
    pub(crate) error: Option<PyErr>,
}

impl PyPlantAdapter {
    fn read(&mut self, py: Python<'_>) -> PyResult<()> {
        let out = self.obj.call_method0(py, "measurement")?;
        let out = out.bind(py);
        let t = out
            .cast::<PyTuple>()
            .map_err(|_| PyTypeError::new_err("plant.measurement() must return a tuple (q, qd, qdd, tau_s)"))?;
        if t.len() != 4 {
            return Err(PyTypeError::new_err(format!(
                "plant.measurement() must return 4 arrays (q, qd, qdd, tau_s), got {}",
                t.len()
            )));
        }
        let names = ["q", "qd", "qdd", "tau_s"];
        for (i, dst) in
            [&mut self.meas.q, &mut self.meas.qd, &mut self.meas.qdd, &mut self.meas.tau_s].into_iter().enumerate()
        {
            let a: Vec1<'_> = t.get_item(i)?.extract()?;
            let v = a.as_array();
            if v.len() != self.n {
                return Err(PyValueError::new_err(format!(
                    "plant.measurement(): {} must have {} entries, got {}",
                    names[i],
                    self.n,
                    v.len()
                )));
            }
            dst.iter_mut().zip(v.iter()).for_each(|(d, s)| *d = *s);
        }
        Ok(())
    }

    fn fail(&mut self, e: PyErr, what: &str) -> lwrsim_core::Error {
        let msg = Python::attach(|py| format!("{what}: {}", e.value(py)));
        self.error = Some(e);
        lwrsim_core::Error::Plant(msg)
    }
}

impl Plant for PyPlantAdapter {
    fn dof(&self) -> usize {
        self.n
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> lwrsim_core::Result<()> {
        let r = Python::attach(|py| -> PyResult<()> {
            self.obj.call_method1(py, "reset", (PyArray1::from_slice(py, q0), PyArray1::from_slice(py, qd0)))?;
            self.read(py)
        });
        r.map_err(|e| self.fail(e, "plant.reset"))
    }

    fn step(&mut self, tau: &[f64], dt: f64) -> lwrsim_core::Result<()> {
        let r = Python::attach(|py| -> PyResult<()> {
            self.obj.call_method1(py, "step", (PyArray1::from_slice(py, tau), dt))?;
            self.read(py)
        });
        r.map_err(|e| self.fail(e, "plant.step"))
    }

    fn measurement(&self) -> &Measurement {
        &self.meas
    }
}

/// Drives a Python reference object (evaluate(t) -> (q, qd, qdd), `duration`).
pub(crate) struct PyReferenceAdapter {
    obj: Py<PyAny>,
    n: usize,
    duration: f64,
    error: Option<PyErr>,
}

impl Reference for PyReferenceAdapter {
    fn dof(&self) -> usize {
        self.n
    }

    fn duration(&self) -> f64 {
        self.duration
    }

    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> lwrsim_core::Result<()> {
        let n = self.n;
        let r = Python::attach(|py| -> PyResult<()> {
            let out = self.obj.call_method1(py, "evaluate", (t,))?;
            let (a, b, c): (Vec1<'_>, Vec1<'_>, Vec1<'_>) = out.bind(py).extract()?;
            for (name, src, dst) in [("q", a, &mut *q), ("qd", b, &mut *qd), ("qdd", c, &mut *qdd)] {
                let v = src.as_array();
                if v.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "reference.evaluate(): {name} must have {n} entries, got {}",
                        v.len()
                    )));
                }
                dst.iter_mut().zip(v.iter()).for_each(|(d, s)| *d = *s);
            }
            Ok(())
        });
        r.map_err(|e| {
            let msg = Python::attach(|py| e.value(py).to_string());
            self.error = Some(e);
            lwrsim_core::Error::Trajectory(msg)
        })
    }
}

pub(crate) enum AnyReference {
    Rust(Box<dyn Reference + Send>),
    Python(PyReferenceAdapter),
}

impl AnyReference {
    pub(crate) fn as_dyn(&mut self) -> &mut (dyn Reference + Send) {
        match self {
            AnyReference::Rust(r) => r.as_mut(),
            AnyReference::Python(r) => r,
        }
    }

    pub(crate) fn take_error(&mut self) -> Option<PyErr> {
        match self {
            AnyReference::Python(r) => r.error.take(),
            AnyReference::Rust(_) => None,
        }
    }
}

/// A class of lwrsim.protocols, the one statement of each Python interface.
pub(crate) fn protocol<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("lwrsim.protocols")?.getattr(name)
}

/// The members of the protocol `name` that `obj` lacks.
pub(crate) fn missing_members(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<String>> {
    let py = obj.py();
    py.import("lwrsim.protocols")?.call_method1("missing", (obj, protocol(py, name)?))?.extract()
}

/// A run's own copy of the reference: Rust references by value (the Python object
/// is left untouched), other objects through the adapter. Another Rust reference
/// class joins by one more `cast` branch here.
pub(crate) fn reference_from_py(obj: &Bound<'_, PyAny>) -> PyResult<AnyReference> {
    if let Ok(t) = obj.cast::<PyJointTrajectory>() {
        return Ok(AnyReference::Rust(Box::new(t.borrow().inner.clone())));
    }
    if let Ok(c) = obj.cast::<crate::cartesian::PyCartesianReference>() {
        return Ok(AnyReference::Rust(Box::new(c.borrow().inner.clone())));
    }
    if let Ok(f) = obj.cast::<crate::trajectory::PyFourierTrajectory>() {
        return Ok(AnyReference::Rust(Box::new(f.borrow().inner.clone())));
    }
    if obj.is_instance(&protocol(obj.py(), "Reference")?)? {
        let duration: f64 = obj.getattr("duration")?.extract()?;
        let (q, _, _): (Vec1<'_>, Vec1<'_>, Vec1<'_>) = obj.call_method1("evaluate", (0.0,))?.extract()?;
        return Ok(AnyReference::Python(PyReferenceAdapter {
            obj: obj.clone().unbind(),
            n: q.as_array().len(),
            duration,
            error: None,
        }));
    }
    Err(PyTypeError::new_err(format!(
        "reference must be a JointTrajectory, a CartesianReference, a FourierTrajectory or an object with evaluate(t) -> (q, qd, qdd) and duration, got {}",
        type_name(obj)
    )))
}

pub(crate) fn controller_from_py(obj: &Bound<'_, PyAny>) -> PyResult<(Box<dyn Controller + Send>, Option<Robot>)> {
    if let Ok(c) = obj.cast::<PyComputedTorque>() {
        let c = c.borrow().inner.clone();
        let model = c.model().clone();
        return Ok((Box::new(c), Some(model)));
    }
    if let Ok(c) = obj.cast::<PyPid>() {
        return Ok((Box::new(c.borrow().inner.clone()), None));
    }
    if let Ok(c) = obj.cast::<crate::pycontroller::PyPythonController>() {
        return Ok((Box::new(crate::pycontroller::PyControllerAdapter::new(&c.borrow(), obj.py())?), None));
    }
    Err(PyTypeError::new_err(format!(
        "controller must be a Pid, a ComputedTorque or a PythonController, got {}",
        type_name(obj)
    )))
}
