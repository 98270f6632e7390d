//! Bindings of the joint-space simulator: `JointTrajectory`, `Pid`,
//! `ComputedTorque`, `AnalyticPlant` and `simulate`.
//!
//! `simulate` runs the Rust loop with the GIL released. A plant may also be any
//! Python object with reset(q0, qd0), step(tau, dt) and measurement() -> (q, qd,
//! qdd, tau_s); a reference may be any object with evaluate(t) -> (q, qd, qdd) and
//! a `duration` attribute. Adapters re-acquire the GIL to call them.

use lwrsim_core::control::{ComputedTorque, Controller, FrictionCompensation, Pid};
use lwrsim_core::plant::{AnalyticPlant, Integrator, Measurement, Plant};
use lwrsim_core::robot::Robot;
use lwrsim_core::sim::{self, Log, Reference, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::to_py;
use crate::PyRobot;

use crate::real::{Mat2, Vec1};

fn vec_of(x: &Vec1<'_>) -> Vec<f64> {
    x.as_array().iter().copied().collect()
}

fn per_joint(name: &str, x: &Vec1<'_>, n: Option<usize>) -> PyResult<Vec<f64>> {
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

fn robot_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Robot> {
    let r = obj
        .cast::<PyRobot>()
        .map_err(|_| PyTypeError::new_err(format!("{what} must be a Robot (lwrsim.Robot), got {}", type_name(obj))))?;
    Ok(r.borrow().robot().clone())
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

fn rows_out<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, n: usize) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((rows, n), v).expect("shape").into_pyarray(py)
}

// ---------------------------------------------------------------- trajectory

/// JointTrajectory(points (m, n), kv (n,), ka (n,), dwell=0.0): degree-5 segments,
/// minimum time synchronised over the joints, through every point at rest, with
/// `dwell` seconds at rest between segments.
#[pyclass(name = "JointTrajectory", module = "lwrsim._core")]
#[derive(Clone)]
pub struct PyJointTrajectory {
    pub(crate) inner: JointTrajectory,
}

#[pymethods]
impl PyJointTrajectory {
    #[new]
    #[pyo3(signature = (points, kv, ka, dwell=0.0))]
    fn new(points: Mat2<'_>, kv: Vec1<'_>, ka: Vec1<'_>, dwell: f64) -> PyResult<Self> {
        let p = points.as_array();
        let n = p.shape()[1];
        let flat: Vec<f64> = p.iter().copied().collect();
        let inner = JointTrajectory::new(&flat, n, &vec_of(&kv), &vec_of(&ka), dwell).map_err(to_py)?;
        Ok(PyJointTrajectory { inner })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// Total duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    #[getter]
    fn dwell(&self) -> f64 {
        self.inner.dwell()
    }

    /// The points (m, n).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.inner.dof();
        let p = self.inner.points().to_vec();
        let m = p.len() / n;
        rows_out(py, p, m, n)
    }

    #[getter]
    fn segment_durations(&self) -> Vec<f64> {
        self.inner.segment_durations()
    }

    /// Start time of each segment (s).
    #[getter]
    fn segment_starts(&self) -> Vec<f64> {
        self.inner.segment_starts()
    }

    /// The 0-based joint that sets each segment's duration (-1: no joint moves).
    #[getter]
    fn limiting_joints(&self) -> Vec<i64> {
        self.inner.limiting_joints().iter().map(|j| j.map(|j| j as i64).unwrap_or(-1)).collect()
    }

    /// "velocity", "acceleration" or "none" per segment.
    #[getter]
    fn limiting_kinds(&self) -> Vec<&'static str> {
        self.inner.limiting_kinds().iter().map(|k| k.as_str()).collect()
    }

    /// (q, qd, qdd) at time t (clamped to [0, duration]).
    fn evaluate<'py>(&mut self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyTuple>> {
        if t.is_nan() {
            return Err(PyValueError::new_err("t is NaN"));
        }
        let n = self.inner.dof();
        let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.inner.evaluate(t, &mut q, &mut qd, &mut qdd);
        PyTuple::new(py, [q.into_pyarray(py), qd.into_pyarray(py), qdd.into_pyarray(py)])
    }

    /// (t (N,), q, qd, qdd (N, n)) at t = 0, ts, 2 ts, ... up to t_end (default: duration).
    #[pyo3(signature = (ts, t_end=None))]
    fn sample<'py>(&mut self, py: Python<'py>, ts: f64, t_end: Option<f64>) -> PyResult<Bound<'py, PyTuple>> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(PyValueError::new_err(format!("ts must be finite and > 0 s, got {ts}")));
        }
        let t_end = t_end.unwrap_or(self.inner.duration());
        if !(t_end.is_finite() && t_end >= 0.0) {
            return Err(PyValueError::new_err(format!("t_end must be finite and >= 0 s, got {t_end}")));
        }
        let n = self.inner.dof();
        let rows = lwrsim_core::limits::sample_count(t_end, ts, n).map_err(|e| to_py(e.into()))?;
        let (mut q, mut qd, mut qdd) = (vec![0.0; rows * n], vec![0.0; rows * n], vec![0.0; rows * n]);
        let t: Vec<f64> = (0..rows).map(|k| k as f64 * ts).collect();
        for (k, &tk) in t.iter().enumerate() {
            let s = k * n..(k + 1) * n;
            self.inner.evaluate(tk, &mut q[s.clone()], &mut qd[s.clone()], &mut qdd[s]);
        }
        PyTuple::new(
            py,
            [
                Array1::from(t).into_pyarray(py).into_any(),
                rows_out(py, q, rows, n).into_any(),
                rows_out(py, qd, rows, n).into_any(),
                rows_out(py, qdd, rows, n).into_any(),
            ],
        )
    }

    /// Raises ValueError naming the point and joint if a point is outside the
    /// robot's joint range.
    fn check_joint_limits(&self, robot: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.check_joint_limits(&robot_of(robot, "robot")?).map_err(to_py)
    }

    fn __repr__(&self) -> String {
        format!(
            "JointTrajectory(dof={}, segments={}, duration={:.6} s)",
            self.inner.dof(),
            self.inner.segment_durations().len(),
            self.inner.duration()
        )
    }
}

// ---------------------------------------------------------------- controllers

/// Pid(kp, ki, kd, fc=50.0, i_max=None, gravity_model=None): per-joint gains; fc
/// the cutoff (Hz) of the derivative filter on q_d; i_max the clamp of the
/// integral (rad·s, None: no clamp); gravity_model a Robot whose G(q) is added.
#[pyclass(name = "Pid", module = "lwrsim._core")]
pub struct PyPid {
    pub(crate) inner: Pid,
    model: Option<Py<PyAny>>,
}

#[pymethods]
impl PyPid {
    #[new]
    #[pyo3(signature = (kp, ki, kd, fc=50.0, i_max=None, gravity_model=None))]
    fn new(
        kp: Vec1<'_>,
        ki: Vec1<'_>,
        kd: Vec1<'_>,
        fc: f64,
        i_max: Option<Vec1<'_>>,
        gravity_model: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let i_max = i_max.map(|x| vec_of(&x));
        let model = gravity_model.map(|m| robot_of(m, "gravity_model")).transpose()?;
        let inner = Pid::new(&vec_of(&kp), &vec_of(&ki), &vec_of(&kd), fc, i_max.as_deref(), model).map_err(to_py)?;
        Ok(PyPid { inner, model: gravity_model.map(|m| m.clone().unbind()) })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().0)
    }

    #[getter]
    fn ki<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().1)
    }

    #[getter]
    fn kd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().2)
    }

    #[getter]
    fn fc(&self) -> f64 {
        self.inner.gains().3
    }

    #[getter]
    fn i_max<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.gains().4.map(|x| PyArray1::from_slice(py, x))
    }

    /// The gravity model given at construction (None without one).
    #[getter]
    fn gravity_model(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.model.as_ref().map(|m| m.clone_ref(py))
    }

    fn __repr__(&self) -> String {
        let (_, _, _, fc, i_max) = self.inner.gains();
        format!(
            "Pid(dof={}, fc={fc} Hz, i_max={}, gravity_model={})",
            self.inner.dof(),
            if i_max.is_some() { "set" } else { "None" },
            if self.model.is_some() { "set" } else { "None" }
        )
    }
}

/// ComputedTorque(model, kp, kv, friction="model"): τ = Â(q) w + Ĥ(q, q̇) with
/// w = q̈_d + Kv ė + Kp e, the model a Robot (the controller's own copy).
/// friction: "model" (Ĥ on the measured q̇), "desired" (friction terms on q̇_d),
/// "none" (no friction compensation).
#[pyclass(name = "ComputedTorque", module = "lwrsim._core")]
pub struct PyComputedTorque {
    pub(crate) inner: ComputedTorque,
    model: Py<PyAny>,
}

#[pymethods]
impl PyComputedTorque {
    #[new]
    #[pyo3(signature = (model, kp, kv, friction="model"))]
    fn new(model: &Bound<'_, PyAny>, kp: Vec1<'_>, kv: Vec1<'_>, friction: &str) -> PyResult<Self> {
        let robot = robot_of(model, "model")?;
        let f = FrictionCompensation::parse(friction).map_err(to_py)?;
        let inner = ComputedTorque::new(robot, &vec_of(&kp), &vec_of(&kv), f).map_err(to_py)?;
        Ok(PyComputedTorque { inner, model: model.clone().unbind() })
    }

    /// ComputedTorque.from_omega(model, omega, zeta=1.0, friction="model"):
    /// Kp = ω², Kv = 2ζω (scalars or per-joint arrays).
    #[staticmethod]
    #[pyo3(signature = (model, omega, zeta=None, friction="model"))]
    fn from_omega(
        model: &Bound<'_, PyAny>,
        omega: &Bound<'_, PyAny>,
        zeta: Option<&Bound<'_, PyAny>>,
        friction: &str,
    ) -> PyResult<Self> {
        let robot = robot_of(model, "model")?;
        let n = robot.dof();
        let spread = |name: &str, x: Option<&Bound<'_, PyAny>>, default: f64| -> PyResult<Vec<f64>> {
            match x {
                None => Ok(vec![default; n]),
                Some(x) => match x.extract::<f64>() {
                    Ok(v) => Ok(vec![v; n]),
                    Err(_) => {
                        let a: Vec1<'_> = x.extract()?;
                        per_joint(name, &a, Some(n))
                    }
                },
            }
        };
        let omega = spread("omega", Some(omega), 0.0)?;
        let zeta = spread("zeta", zeta, 1.0)?;
        let f = FrictionCompensation::parse(friction).map_err(to_py)?;
        let inner = ComputedTorque::with_omega(robot, &omega, &zeta, f).map_err(to_py)?;
        Ok(PyComputedTorque { inner, model: model.clone().unbind() })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn friction(&self) -> &'static str {
        self.inner.friction().as_str()
    }

    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().0)
    }

    #[getter]
    fn kv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().1)
    }

    /// The model given at construction (the Robot object).
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<PyAny> {
        self.model.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "ComputedTorque(model={:?}, dof={}, friction={:?})",
            self.inner.model().name,
            self.inner.dof(),
            self.inner.friction().as_str()
        )
    }
}

// ---------------------------------------------------------------- plant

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
    #[pyo3(signature = (robot, integrator="time_stepping", substeps=1, friction_epsilon=1e-3))]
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

/// Drives a Python plant object from the loop (the GIL re-acquired per call).
struct PyPlantAdapter {
    obj: Py<PyAny>,
    n: usize,
    meas: Measurement,
    error: Option<PyErr>,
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
struct PyReferenceAdapter {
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

enum AnyReference {
    Rust(Box<dyn Reference + Send>),
    Python(PyReferenceAdapter),
}

impl AnyReference {
    fn as_dyn(&mut self) -> &mut (dyn Reference + Send) {
        match self {
            AnyReference::Rust(r) => r.as_mut(),
            AnyReference::Python(r) => r,
        }
    }

    fn take_error(&mut self) -> Option<PyErr> {
        match self {
            AnyReference::Python(r) => r.error.take(),
            AnyReference::Rust(_) => None,
        }
    }
}

/// A run's own copy of the reference: Rust references by value (the Python object
/// is left untouched), other objects through the adapter. Another Rust reference
/// class joins by one more `cast` branch here.
fn reference_from_py(obj: &Bound<'_, PyAny>) -> PyResult<AnyReference> {
    if let Ok(t) = obj.cast::<PyJointTrajectory>() {
        return Ok(AnyReference::Rust(Box::new(t.borrow().inner.clone())));
    }
    if let Ok(c) = obj.cast::<crate::cartesian::PyCartesianReference>() {
        return Ok(AnyReference::Rust(Box::new(c.borrow().inner.clone())));
    }
    if obj.hasattr("evaluate")? && obj.hasattr("duration")? {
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
        "reference must be a JointTrajectory, a CartesianReference or an object with evaluate(t) -> (q, qd, qdd) and duration, got {}",
        type_name(obj)
    )))
}

fn controller_from_py(obj: &Bound<'_, PyAny>) -> PyResult<(Box<dyn Controller + Send>, Option<Robot>)> {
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

fn limits_of(robot: &Robot) -> (Vec<f64>, Vec<f64>) {
    (
        robot.joints().iter().map(|j| j.limits.tau_max).collect(),
        robot.joints().iter().map(|j| j.limits.qd_max).collect(),
    )
}

pub(crate) fn log_to_dict<'py>(py: Python<'py>, log: Log) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (rows, n) = (log.len, log.n);
    d.set_item("t", Array1::from(log.t).into_pyarray(py))?;
    for (k, v) in [
        ("q_d", log.q_d),
        ("qd_d", log.qd_d),
        ("qdd_d", log.qdd_d),
        ("q", log.q),
        ("qd", log.qd),
        ("qdd", log.qdd),
        ("tau_ctrl", log.tau_ctrl),
        ("tau_cmd", log.tau_cmd),
        ("tau_applied", log.tau_applied),
        ("tau_s", log.tau_s),
        ("e", log.e),
        ("ed", log.ed),
    ] {
        d.set_item(k, rows_out(py, v, rows, n))?;
    }
    for (k, v) in [("q_sensed", log.q_sensed), ("qd_sensed", log.qd_sensed), ("tau_s_sensed", log.tau_s_sensed)] {
        if !v.is_empty() {
            d.set_item(k, rows_out(py, v, rows, n))?;
        }
    }
    d.set_item("clipped", Array2::from_shape_vec((rows, n), log.clipped).expect("shape").into_pyarray(py))?;
    let counts: Vec<i64> = log.clip_count.iter().map(|c| *c as i64).collect();
    d.set_item("clip_count", Array1::from(counts).into_pyarray(py))?;
    Ok(d)
}

/// Runs the closed loop and returns its log as a dict of numpy arrays: "t" (N,),
/// "q_d", "qd_d", "qdd_d", "q", "qd", "qdd", "tau_ctrl" (before clipping),
/// "tau_cmd" (clipped), "tau_applied" (delayed, held over [t, t + ts)), "tau_s",
/// "e", "ed" (N, n), "clipped" (N, n) bool, "clip_count" (n,).
///
/// tau_max / qd_max (clipping, divergence at 10 × qd_max) default to the limits of
/// the AnalyticPlant's robot, else of a Python plant's `robot` attribute (or its
/// `tau_max`, `qd_max` attributes), else of the ComputedTorque's model.
#[pyfunction]
#[pyo3(signature = (reference, controller, plant, ts, duration, delay_samples=1, q0=None, qd0=None, tau_max=None, qd_max=None, sensors=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
    plant: &Bound<'py, PyAny>,
    ts: f64,
    duration: f64,
    delay_samples: usize,
    q0: Option<Vec1<'py>>,
    qd0: Option<Vec1<'py>>,
    tau_max: Option<Vec1<'py>>,
    qd_max: Option<Vec1<'py>>,
    sensors: Option<&Bound<'py, PyDict>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sensors = sensors.map(crate::sensors::config_from_dict).transpose()?;
    let keep_gil = crate::pycontroller::is_python(controller);
    let mut checker = Checker { progress, error: None };
    let mut reference = reference_from_py(reference)?;
    let (mut controller, model) = controller_from_py(controller)?;
    let n = reference.as_dyn().dof();
    if let Ok(p) = plant.cast::<PyAnalyticPlant>() {
        // Runs on the plant object itself: its state after the run is the final one.
        let mut p = p.borrow_mut();
        let limits = limits_of(p.inner.robot());
        let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, Some(limits))?;
        cfg.sensors = sensors;
        let (r, c, pl) = (reference.as_dyn(), controller.as_mut(), &mut p.inner);
        let ck = &mut checker;
        let out = crate::pycontroller::run_loop(py, keep_gil, move || {
            sim::simulate_checked(r, c, pl, &cfg, &mut |k, n| ck.check(k, n))
        });
        return finish(py, out, checker.error.take().or_else(|| reference.take_error()));
    }
    if let Some(mut p) = crate::mujoco_plant::extract_native(plant) {
        // MujocoPlant.native(): MuJoCo stepped from Rust, the limits of its robot.
        let robot = p.plant(py).bind(py).getattr("robot")?;
        let limits = limits_of(&robot_of(&robot, "plant.robot")?);
        let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, Some(limits))?;
        cfg.sensors = sensors;
        let (r, c, pl) = (reference.as_dyn(), controller.as_mut(), &mut *p);
        let ck = &mut checker;
        let out = crate::pycontroller::run_loop(py, keep_gil, move || {
            sim::simulate_checked(r, c, pl, &cfg, &mut |k, n| ck.check(k, n))
        });
        return finish(py, out, checker.error.take().or_else(|| reference.take_error()));
    }
    if plant.cast::<PyRobot>().is_ok() {
        return Err(PyTypeError::new_err("plant must be a plant (e.g. AnalyticPlant(robot)), not a Robot"));
    }
    for m in ["reset", "step", "measurement"] {
        if !plant.hasattr(m)? {
            return Err(PyTypeError::new_err(format!(
                "plant must be an AnalyticPlant or have reset(q0, qd0), step(tau, dt) and measurement(); {} has no {m}",
                type_name(plant)
            )));
        }
    }
    let limits = if let Some(r) = plant.getattr("robot").ok().and_then(|r| robot_of(&r, "plant.robot").ok()) {
        Some(limits_of(&r))
    } else if plant.hasattr("tau_max")? {
        let t: Vec1<'_> = plant.getattr("tau_max")?.extract()?;
        let q = if plant.hasattr("qd_max")? {
            vec_of(&plant.getattr("qd_max")?.extract::<Vec1<'_>>()?)
        } else {
            vec![f64::INFINITY; n]
        };
        Some((vec_of(&t), q))
    } else {
        model.as_ref().map(limits_of)
    };
    let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, limits)?;
    cfg.sensors = sensors;
    let mut adapter = PyPlantAdapter { obj: plant.clone().unbind(), n, meas: Measurement::zeros(n), error: None };
    let (r, c, pl) = (reference.as_dyn(), controller.as_mut(), &mut adapter);
    let ck = &mut checker;
    let out = crate::pycontroller::run_loop(py, keep_gil, move || {
        sim::simulate_checked(r, c, pl, &cfg, &mut |k, n| ck.check(k, n))
    });
    let cause = checker.error.take().or_else(|| adapter.error.take()).or_else(|| reference.take_error());
    finish(py, out, cause)
}

#[allow(clippy::too_many_arguments)]
fn config(
    n: usize,
    ts: f64,
    duration: f64,
    delay_samples: usize,
    q0: Option<Vec1<'_>>,
    qd0: Option<Vec1<'_>>,
    tau_max: Option<Vec1<'_>>,
    qd_max: Option<Vec1<'_>>,
    limits: Option<(Vec<f64>, Vec<f64>)>,
) -> PyResult<SimConfig> {
    let (lt, lq) = match limits {
        Some((t, q)) => (Some(t), Some(q)),
        None => (None, None),
    };
    let tau_max = match (tau_max, lt) {
        (Some(t), _) => per_joint("tau_max", &t, Some(n))?,
        (None, Some(t)) => t,
        (None, None) => {
            return Err(PyValueError::new_err(
                "tau_max is unknown: pass tau_max=, or give the plant a `robot` (or `tau_max`) attribute",
            ))
        }
    };
    let qd_max = match (qd_max, lq) {
        (Some(q), _) => per_joint("qd_max", &q, Some(n))?,
        (None, Some(q)) => q,
        (None, None) => vec![f64::INFINITY; n],
    };
    let mut cfg = SimConfig::new(ts, duration, tau_max, qd_max);
    cfg.delay_samples = delay_samples;
    cfg.q0 = q0.map(|x| per_joint("q0", &x, Some(n))).transpose()?;
    cfg.qd0 = qd0.map(|x| per_joint("qd0", &x, Some(n))).transpose()?;
    Ok(cfg)
}

/// The loop's periodic check (every sim::CHECK_EVERY samples, the GIL re-acquired):
/// Ctrl-C and other signals (KeyboardInterrupt stops the run), then the optional
/// progress(k, samples) callable.
struct Checker {
    progress: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Checker {
    fn check(&mut self, k: usize, rows: usize) -> Result<(), String> {
        Python::attach(|py| {
            let r = py.check_signals().and_then(|_| match &self.progress {
                Some(p) => p.call1(py, (k, rows)).map(|_| ()),
                None => Ok(()),
            });
            r.map_err(|e| {
                let msg = format!("stopped: {}", e.value(py));
                self.error = Some(e);
                msg
            })
        })
    }
}

fn finish<'py>(py: Python<'py>, out: lwrsim_core::Result<Log>, cause: Option<PyErr>) -> PyResult<Bound<'py, PyDict>> {
    // A signal (KeyboardInterrupt) or a failing progress callable is raised as itself,
    // also when it arrived inside a controller written in Python (which holds the GIL).
    let cause = match &out {
        Err(lwrsim_core::Error::Simulation(_)) => cause.or_else(crate::pycontroller::take_error),
        _ => cause,
    };
    if let (Err(lwrsim_core::Error::Simulation(_)), Some(c)) = (&out, &cause) {
        if c.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py)
            || c.is_instance_of::<pyo3::exceptions::PySystemExit>(py)
        {
            return Err(cause.unwrap());
        }
    }
    match out {
        Ok(log) => log_to_dict(py, log),
        Err(e) => {
            let stopped = matches!(e, lwrsim_core::Error::Simulation(_));
            let err = to_py(e);
            if stopped && cause.is_some() {
                err.set_cause(py, cause);
            }
            Err(err)
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyJointTrajectory>()?;
    m.add_class::<PyPid>()?;
    m.add_class::<PyComputedTorque>()?;
    m.add_class::<PyAnalyticPlant>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}
