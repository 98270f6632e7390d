//! Binding of the analytic plant: `AnalyticPlant`.

use crate::errors::to_py;
use lwrsim_core::defaults;
use lwrsim_core::plant::{AnalyticPlant, Integrator, Measurement, Plant};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{robot_of, vec_of};
use crate::real::Vec1;

/// AnalyticPlant(robot, integrator="time_stepping", substeps=1, friction_epsilon=1e-3):
/// the robot's own dynamic model integrated under a held torque. "time_stepping":
/// semi-implicit Euler with exact Coulomb friction (stiction); "rk4": classical RK4
/// with sign(q̇) regularised as tanh(q̇/friction_epsilon).
#[pyclass(name = "AnalyticPlant", module = "lwrsim._core")]
pub struct PyAnalyticPlant {
    pub(crate) inner: AnalyticPlant,
    robot: Py<PyAny>,
}

fn meas_tuple<'py>(py: Python<'py>, m: &Measurement) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(
        py,
        [
            PyArray1::from_slice(py, &m.q),
            PyArray1::from_slice(py, &m.qd),
            PyArray1::from_slice(py, &m.qdd),
            PyArray1::from_slice(py, &m.tau_s),
        ],
    )
}

#[pymethods]
impl PyAnalyticPlant {
    #[new]
    #[pyo3(signature = (robot, integrator="time_stepping", substeps=defaults::SUBSTEPS, friction_epsilon=defaults::FRICTION_EPSILON))]
    fn new(robot: &Bound<'_, PyAny>, integrator: &str, substeps: usize, friction_epsilon: f64) -> PyResult<Self> {
        let model = robot_of(robot, "robot")?;
        let integ = Integrator::parse(integrator).map_err(to_py)?;
        let inner = AnalyticPlant::new(model, integ, substeps, friction_epsilon).map_err(to_py)?;
        Ok(PyAnalyticPlant { inner, robot: robot.clone().unbind() })
    }

    /// The robot given at construction.
    #[getter]
    fn robot(&self, py: Python<'_>) -> Py<PyAny> {
        self.robot.clone_ref(py)
    }

    /// Largest eigenvalue (1/s) of A(q)⁻¹ diag(Fv + Fc/friction_epsilon): how stiff
    /// the regularised friction is at rest (q: default the current configuration).
    #[pyo3(signature = (q=None))]
    fn friction_stiffness(&mut self, q: Option<Vec1<'_>>) -> PyResult<f64> {
        let q = q.map(|q| vec_of(&q)).unwrap_or_else(|| self.inner.measurement().q.clone());
        self.inner.friction_stiffness(&q).map_err(to_py)
    }

    /// Sub-steps per period ts for which "rk4" stays stable on that stiffness
    /// (h · stiffness < 2.78).
    #[pyo3(signature = (ts, q=None))]
    fn rk4_substeps_needed(&mut self, ts: f64, q: Option<Vec1<'_>>) -> PyResult<usize> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(PyValueError::new_err(format!("ts must be finite and > 0 s, got {ts}")));
        }
        let q = q.map(|q| vec_of(&q)).unwrap_or_else(|| self.inner.measurement().q.clone());
        self.inner.rk4_substeps_needed(&q, ts).map_err(to_py)
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn integrator(&self) -> &'static str {
        self.inner.integrator().as_str()
    }

    #[getter]
    fn substeps(&self) -> usize {
        self.inner.substeps()
    }

    #[getter]
    fn friction_epsilon(&self) -> f64 {
        self.inner.friction_epsilon()
    }

    fn reset(&mut self, q0: Vec1<'_>, qd0: Vec1<'_>) -> PyResult<()> {
        self.inner.reset(&vec_of(&q0), &vec_of(&qd0)).map_err(to_py)
    }

    /// Advances by dt under the held motor torque tau.
    fn step(&mut self, tau: Vec1<'_>, dt: f64) -> PyResult<()> {
        self.inner.step(&vec_of(&tau), dt).map_err(to_py)
    }

    /// (q, qd, qdd, tau_s) of the current state.
    fn measurement<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        meas_tuple(py, self.inner.measurement())
    }

    fn __repr__(&self) -> String {
        format!(
            "AnalyticPlant(robot={:?}, integrator={:?}, substeps={}, friction_epsilon={})",
            self.inner.robot().name,
            self.inner.integrator().as_str(),
            self.inner.substeps(),
            self.inner.friction_epsilon()
        )
    }
}
