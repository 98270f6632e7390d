//! Native fast path of the MuJoCo plant (python/lwrsim/plants/mujoco.py): the
//! core's plant (lwrsim_core::mujoco, which decides the step sequence, the limit
//! test and the sensor torque) on MuJoCo's C functions and arrays
//! (src/mujoco_engine.rs).
//!
//! The Python `MujocoPlant` owns the model and data and fills a
//! `MujocoNativeConfig` once (`MujocoPlant.native()`); the rare cases go back
//! to it through its public callbacks (reset, measurement, start_period,
//! warning_message, bad_torque_message). `MujocoCoefficients` gives the Python
//! plant the core's sensor torque, so both plants compute the same numbers.

use lwrsim_core::mujoco::{period_steps, Coefficients, MujocoPlant, Owner, Settings, StepMode};
use lwrsim_core::plant::{Measurement, Plant};
use lwrsim_core::Error;
use numpy::{PyArray1, PyReadonlyArray1, PyReadwriteArray1};
use pyo3::call::PyCallArgs;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::errors::to_py;
use crate::loads::PyMujocoWrenches;
use crate::mujoco_engine::NativeEngine;
use crate::PyRobot;

/// A contiguous array of n floats, as a slice.
fn joint_slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<&'a [f64]> {
    let v = a.as_slice().ok().filter(|v| v.len() == n);
    v.ok_or_else(|| PyValueError::new_err(format!("{name}: expected a contiguous array of {n} floats")))
}

/// mujoco_step_mode(rk4, acceleration) -> "rk4" | "split" | "step": how the
/// MuJoCo plant steps a control period, for an RK4 (or an Euler-type)
/// integrator and an acceleration setting ("state" or "step").
#[pyfunction]
pub fn mujoco_step_mode(rk4: bool, acceleration: &str) -> PyResult<&'static str> {
    StepMode::choose(rk4, acceleration).map(|m| m.as_str()).map_err(to_py)
}

/// mujoco_period(timestep, substeps, dt) -> (h, steps): MuJoCo's step and the
/// steps per control period dt for the plant's timestep and substeps (None: free).
#[pyfunction]
pub fn mujoco_period(timestep: Option<f64>, substeps: Option<usize>, dt: f64) -> PyResult<(f64, usize)> {
    period_steps(timestep, substeps, dt).map_err(to_py)
}

/// MujocoCoefficients(robot, friction): the MuJoCo plant's drive coefficients
/// (offm, ia, fvm, motor_share, offl per joint) and its sensor torque.
#[pyclass(name = "MujocoCoefficients", module = "lwrsim._core", frozen)]
pub struct PyMujocoCoefficients {
    inner: Coefficients,
}

#[pymethods]
impl PyMujocoCoefficients {
    #[new]
    fn new(robot: PyRef<'_, PyRobot>, friction: bool) -> Self {
        PyMujocoCoefficients { inner: Coefficients::of(robot.robot(), friction) }
    }

    #[getter]
    fn offm(&self) -> Vec<f64> {
        self.inner.offm.clone()
    }

    #[getter]
    fn ia(&self) -> Vec<f64> {
        self.inner.ia.clone()
    }

    #[getter]
    fn fvm(&self) -> Vec<f64> {
        self.inner.fvm.clone()
    }

    #[getter]
    fn motor_share(&self) -> Vec<f64> {
        self.inner.motor_share.clone()
    }

    #[getter]
    fn offl(&self) -> Vec<f64> {
        self.inner.offl.clone()
    }

    /// sensor_torques(qfrc_actuator, qacc, qvel, friction_force, out): τ_s into
    /// out (docs/model.md §21), friction_force being MuJoCo's joint friction force.
    fn sensor_torques(
        &self,
        qfrc_actuator: PyReadonlyArray1<'_, f64>,
        qacc: PyReadonlyArray1<'_, f64>,
        qvel: PyReadonlyArray1<'_, f64>,
        friction_force: PyReadonlyArray1<'_, f64>,
        mut out: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.inner.dof();
        let fa = joint_slice("qfrc_actuator", &qfrc_actuator, n)?;
        let (qdd, qd) = (joint_slice("qacc", &qacc, n)?, joint_slice("qvel", &qvel, n)?);
        let fc = joint_slice("friction_force", &friction_force, n)?;
        let out = out.as_slice_mut().ok().filter(|o| o.len() == n);
        let out =
            out.ok_or_else(|| PyValueError::new_err(format!("out: expected a contiguous array of {n} floats")))?;
        self.inner.sensor_torques(fa, qdd, qd, fc, out);
        Ok(())
    }
}

/// What the native plant needs of a MujocoPlant, filled once by
/// `MujocoPlant.native()`: the library, the model and data (their addresses
/// and the `mujoco` package's views of the data's arrays), the step mode, the
/// coefficients, the joint ranges and the external wrenches.
#[pyclass(name = "MujocoNativeConfig", module = "lwrsim._core", frozen)]
pub struct MujocoNativeConfig {
    pub(crate) library: String,
    pub(crate) model_address: usize,
    pub(crate) data_address: usize,
    /// qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint.
    pub(crate) state: [Py<PyArray1<f64>>; 6],
    pub(crate) warning_counts: Py<PyArray1<i32>>,
    pub(crate) settings: Settings,
    pub(crate) wrenches: Option<Py<PyMujocoWrenches>>,
}

#[pymethods]
impl MujocoNativeConfig {
    /// Keyword arguments only; wrenches: the plant's external wrenches, if any.
    #[new]
    #[pyo3(signature = (*, library, model_address, data_address, qpos, qvel, qacc, ctrl, qfrc_actuator,
        qfrc_constraint, warning_counts, step_mode, coefficients, q_min, q_max, wrenches=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        library: String,
        model_address: usize,
        data_address: usize,
        qpos: Py<PyArray1<f64>>,
        qvel: Py<PyArray1<f64>>,
        qacc: Py<PyArray1<f64>>,
        ctrl: Py<PyArray1<f64>>,
        qfrc_actuator: Py<PyArray1<f64>>,
        qfrc_constraint: Py<PyArray1<f64>>,
        warning_counts: Py<PyArray1<i32>>,
        step_mode: &str,
        coefficients: PyRef<'_, PyMujocoCoefficients>,
        q_min: Vec<f64>,
        q_max: Vec<f64>,
        wrenches: Option<Py<PyMujocoWrenches>>,
    ) -> PyResult<Self> {
        let settings = Settings {
            mode: StepMode::parse(step_mode).map_err(to_py)?,
            coefficients: coefficients.inner.clone(),
            q_min,
            q_max,
        };
        settings.check().map_err(to_py)?;
        Ok(MujocoNativeConfig {
            library,
            model_address,
            data_address,
            state: [qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint],
            warning_counts,
            settings,
            wrenches,
        })
    }

    #[getter]
    fn step_mode(&self) -> &'static str {
        self.settings.mode.as_str()
    }
}

fn py_err(e: PyErr) -> Error {
    Error::Plant(Python::attach(|py| e.value(py).to_string()))
}

/// The Python MujocoPlant, for the rare cases: its public callbacks.
struct PythonOwner {
    plant: Py<PyAny>,
}

impl PythonOwner {
    /// Copies the Python plant's measurement().
    fn measurement(&self, meas: &mut Measurement) -> Result<(), Error> {
        Python::attach(|py| -> PyResult<()> {
            let m = self.plant.bind(py).call_method0("measurement")?;
            let m = m.cast::<PyTuple>()?;
            for (i, out) in [&mut meas.q, &mut meas.qd, &mut meas.qdd, &mut meas.tau_s].into_iter().enumerate() {
                let v: Vec<f64> = m.get_item(i)?.extract()?;
                out.copy_from_slice(&v);
            }
            Ok(())
        })
        .map_err(py_err)
    }

    /// The message a callback returns, as the error (or the callback's own error).
    fn message<'py>(&self, py: Python<'py>, method: &str, args: impl PyCallArgs<'py>) -> Error {
        match self.plant.bind(py).call_method1(method, args) {
            Ok(msg) => Error::Plant(msg.to_string()),
            Err(e) => Error::Plant(format!("{method}: {}", e.value(py))),
        }
    }
}

impl Owner for PythonOwner {
    fn reset(&mut self, q0: &[f64], qd0: &[f64], meas: &mut Measurement) -> Result<(), Error> {
        Python::attach(|py| self.plant.bind(py).call_method1("reset", (q0.to_vec(), qd0.to_vec())).map(|_| ()))
            .map_err(py_err)?;
        self.measurement(meas)
    }

    fn start_period(&mut self, dt: f64) -> Result<usize, Error> {
        Python::attach(|py| self.plant.bind(py).call_method1("start_period", (dt,))?.extract()).map_err(py_err)
    }

    fn measurement_beyond_limit(&mut self, meas: &mut Measurement) -> Result<(), Error> {
        self.measurement(meas)
    }

    fn warning_error(&self, t: f64) -> Error {
        Python::attach(|py| self.message(py, "warning_message", (t,)))
    }

    fn bad_torque_error(&self, t: f64, tau: &[f64]) -> Error {
        Python::attach(|py| self.message(py, "bad_torque_message", (t, tau.to_vec())))
    }
}

/// The MuJoCo plant stepped from Rust. Made by `MujocoPlant.native()`; pass it
/// to the closed loop as the plant.
#[pyclass(name = "MujocoNative", module = "lwrsim._core")]
pub struct MujocoNative {
    inner: MujocoPlant<NativeEngine, PythonOwner>,
    /// Keeps the views of the data alive.
    _config: Py<MujocoNativeConfig>,
}

#[pymethods]
impl MujocoNative {
    /// MujocoNative(plant, config): `plant` is the Python MujocoPlant that owns
    /// the model and data (its callbacks serve the rare cases), `config` what
    /// it filled for this plant.
    #[new]
    fn new(py: Python<'_>, plant: &Bound<'_, PyAny>, config: Py<MujocoNativeConfig>) -> PyResult<Self> {
        let c = config.get();
        let n = c.settings.coefficients.dof();
        let engine = NativeEngine::new(py, c, n)?;
        let owner = PythonOwner { plant: plant.clone().unbind() };
        let inner = MujocoPlant::new(engine, owner, c.settings.clone()).map_err(to_py)?;
        Ok(MujocoNative { inner, _config: config })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// The Python MujocoPlant this drives.
    #[getter]
    pub fn plant(&self, py: Python<'_>) -> Py<PyAny> {
        self.inner.owner().plant.clone_ref(py)
    }

    /// reset(q0, qd0): as MujocoPlant.reset.
    #[pyo3(name = "reset")]
    fn py_reset(&mut self, q0: Vec<f64>, qd0: Vec<f64>) -> PyResult<()> {
        self.inner.reset(&q0, &qd0).map_err(to_py)
    }

    /// step(tau, dt): as MujocoPlant.step.
    #[pyo3(name = "step")]
    fn py_step(&mut self, tau: Vec<f64>, dt: f64) -> PyResult<()> {
        let n = self.inner.dof();
        if tau.len() != n {
            return Err(PyValueError::new_err(format!("tau: expected {n} motor torques, got {}", tau.len())));
        }
        self.inner.step(&tau, dt).map_err(to_py)
    }

    /// measurement() -> (q, qd, qdd, tau_s) as lists.
    #[pyo3(name = "measurement")]
    fn py_measurement(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let m = self.inner.measurement();
        (m.q.clone(), m.qd.clone(), m.qdd.clone(), m.tau_s.clone())
    }
}

impl Plant for MujocoNative {
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<(), Error> {
        self.inner.reset(q0, qd0)
    }

    fn step(&mut self, tau: &[f64], dt: f64) -> Result<(), Error> {
        self.inner.step(tau, dt)
    }

    fn measurement(&self) -> &Measurement {
        self.inner.measurement()
    }
}

/// The native plant behind a Python object, if it is one.
pub fn extract_native<'py>(obj: &Bound<'py, PyAny>) -> Option<PyRefMut<'py, MujocoNative>> {
    obj.extract::<PyRefMut<'py, MujocoNative>>().ok()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MujocoNative>()?;
    m.add_class::<MujocoNativeConfig>()?;
    m.add_class::<PyMujocoCoefficients>()?;
    m.add_function(wrap_pyfunction!(mujoco_step_mode, m)?)?;
    m.add_function(wrap_pyfunction!(mujoco_period, m)?)?;
    Ok(())
}
