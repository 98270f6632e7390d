//! The one mapping of the core's errors onto Python exceptions: each variant of
//! `lwrsim_core::Error` raises one class of `lwrsim._core`, with the core's message
//! and, for the structured kinds, its data as attributes (docs/bad-input.md has the
//! table). The classes keep the bases that the errors of their kind had before
//! (ValueError for refused arguments), so `except ValueError` still catches them.

use lwrsim_core::igm::{IgmError as CoreIgmError, IgmFailure};
use lwrsim_core::Error;
use pyo3::create_exception;
use pyo3::exceptions::{PyArithmeticError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyType};

create_exception!(
    lwrsim._core,
    ModelError,
    PyValueError,
    "A robot model refused: its MDH table, parameters, base or tool transform."
);
create_exception!(
    lwrsim._core,
    TrajectoryError,
    PyValueError,
    "A joint or Cartesian trajectory refused: its points, speed limits, dwell or times."
);
create_exception!(lwrsim._core, ControlError, PyValueError, "A controller refused: its gains, filter or model.");
create_exception!(
    lwrsim._core,
    ConfigError,
    PyValueError,
    "A setting refused before anything runs: of a run, the sensors, the loads, the IGM or a batch."
);
create_exception!(
    lwrsim._core,
    LimitError,
    PyValueError,
    "A size over its limit (samples, sub-steps, delay, dpi, figure size) or a value that cannot be a count; `field` names the setting."
);
create_exception!(
    lwrsim._core,
    IgmError,
    PyValueError,
    "The IGM found no valid solution. Attributes: reason (\"out of reach\", \"joint limit\", \"no convergence\"), pose (x, y, z, θ1, θ2, θ3), residual_p (m), residual_o (rad), iterations, and for out of reach distance and reach (m); time (s) when raised along a Cartesian reference."
);
create_exception!(
    lwrsim._core,
    SingularInertiaError,
    PyArithmeticError,
    "Forward dynamics: the inertia matrix A(q) is not positive definite (non-physical parameters?)."
);
create_exception!(
    lwrsim._core,
    SimulationError,
    PyRuntimeError,
    "A closed-loop run stopped: divergence, plant or reference failure. Attributes: time (s), joint (0-based or None), result (the log up to the failure, as simulate returns it)."
);

/// PlantError has two bases: a plant's refused settings and state were ValueErrors,
/// its failed steps RuntimeErrors, and both still are.
fn plant_error(py: Python<'_>) -> &Bound<'_, PyType> {
    static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    TYPE.get_or_init(py, || {
        let ns = PyDict::new(py);
        let made = ns
            .set_item("__module__", "lwrsim._core")
            .and_then(|_| ns.set_item("__doc__", "A plant refused its settings or state, or failed to step."))
            .and_then(|_| {
                let bases = (py.get_type::<PyRuntimeError>(), py.get_type::<PyValueError>());
                py.get_type::<PyType>().call1(("PlantError", bases, ns))
            })
            .and_then(|t| Ok(t.cast_into::<PyType>()?));
        made.expect("the PlantError class").unbind()
    })
    .bind(py)
}

/// The Python exception of a core error.
pub(crate) fn to_py(e: Error) -> PyErr {
    Python::attach(|py| match e {
        Error::Model(m) => ModelError::new_err(m),
        Error::Trajectory(m) => TrajectoryError::new_err(m),
        Error::Control(m) => ControlError::new_err(m),
        Error::Plant(m) => PyErr::from_type(plant_error(py).clone(), m),
        Error::Config(m) => ConfigError::new_err(m),
        Error::Limit(l) => {
            let err = LimitError::new_err(l.to_string());
            let _ = err.value(py).setattr("field", l.field);
            err
        }
        Error::Igm(i) => igm_error(py, &i),
        Error::SingularInertia => SingularInertiaError::new_err(Error::SingularInertia.to_string()),
        Error::Simulation(s) => {
            let err = SimulationError::new_err(s.to_string());
            let v = err.value(py);
            let _ = v.setattr("time", s.time);
            let _ = v.setattr("joint", s.joint);
            match crate::simulate::log_to_dict(py, *s.log) {
                Ok(log) => {
                    let _ = v.setattr("result", log);
                }
                Err(e) => return e,
            }
            err
        }
    })
}

/// An IgmError with the failure's data as attributes.
fn igm_error(py: Python<'_>, e: &CoreIgmError) -> PyErr {
    let err = IgmError::new_err(e.to_string());
    let v = err.value(py);
    let _ = v.setattr("reason", e.reason());
    let _ = v.setattr("pose", e.target.to_vec());
    let _ = v.setattr("residual_p", e.residual_p);
    let _ = v.setattr("residual_o", e.residual_o);
    let _ = v.setattr("iterations", e.iterations);
    let _ = v.setattr("time", e.time());
    if let IgmFailure::OutOfReach { distance, reach } = e.failure {
        let _ = v.setattr("distance", distance);
        let _ = v.setattr("reach", reach);
    }
    if let IgmFailure::JointLimit { joints } = &e.failure {
        let _ = v.setattr("joints", joints.clone());
    }
    err
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("TrajectoryError", py.get_type::<TrajectoryError>())?;
    m.add("ControlError", py.get_type::<ControlError>())?;
    m.add("PlantError", plant_error(py))?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("LimitError", py.get_type::<LimitError>())?;
    m.add("IgmError", py.get_type::<IgmError>())?;
    m.add("SingularInertiaError", py.get_type::<SingularInertiaError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    Ok(())
}
