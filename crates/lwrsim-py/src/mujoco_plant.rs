//! Native fast path of the MuJoCo plant (python/lwrsim/plants/mujoco.py): the
//! core's plant (lwrsim_core::mujoco, which decides the step sequence, the limit
//! test and the sensor torque) on an engine made of MuJoCo's C functions, looked
//! up in the libmujoco the `mujoco` package has already loaded, and the
//! package's own numpy views of the C arrays: no struct offsets are computed here.
//!
//! The Python `MujocoPlant` owns the model and data and fills a
//! `MujocoNativeConfig` once (`MujocoPlant.native()`); the rare cases go back
//! to it through its public callbacks (reset, measurement, start_period,
//! warning_message, bad_torque_message). `MujocoCoefficients` gives the Python
//! plant the core's sensor torque, so both plants compute the same numbers.

use std::ffi::{c_char, c_int, c_void, CStr, CString};

use lwrsim_core::mujoco::{Coefficients, Engine, MujocoPlant, Owner, StepMode};
use lwrsim_core::plant::{Measurement, Plant, PlantError};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray1, PyUntypedArrayMethods};
use pyo3::call::PyCallArgs;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::loads::{MujocoWrenches, PyMujocoWrenches};
use crate::PyRobot;

type StepFn = unsafe extern "C" fn(*const c_void, *mut c_void);
type SkipFn = unsafe extern "C" fn(*const c_void, *mut c_void, c_int, c_int);

const RTLD_NOW: c_int = 2;
const RTLD_NOLOAD: c_int = 4;
const MJSTAGE_VEL: c_int = 2;

extern "C" {
    fn dlopen(filename: *const c_char, flag: c_int) -> *mut c_void;
    fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
    fn dlerror() -> *const c_char;
}

/// The MuJoCo functions the plant calls.
#[derive(Clone, Copy)]
struct Api {
    step: StepFn,
    step1: StepFn,
    step2: StepFn,
    forward: StepFn,
    forward_skip: SkipFn,
}

fn dl_error(what: &str) -> PyErr {
    // SAFETY: dlerror returns null or a NUL-terminated string owned by libc.
    let detail = unsafe {
        let e = dlerror();
        if e.is_null() {
            "unknown error".to_string()
        } else {
            CStr::from_ptr(e).to_string_lossy().into_owned()
        }
    };
    PyRuntimeError::new_err(format!("{what}: {detail}"))
}

impl Api {
    /// The functions of the libmujoco at `path`, preferably the copy already loaded.
    fn load(path: &str) -> PyResult<Api> {
        let c_path = CString::new(path).map_err(|_| PyValueError::new_err("library path contains a NUL byte"))?;
        // SAFETY: plain dlopen/dlsym calls on a NUL-terminated path and names; the
        // symbols are MuJoCo's documented C functions with these signatures.
        unsafe {
            let mut handle = dlopen(c_path.as_ptr(), RTLD_NOW | RTLD_NOLOAD);
            if handle.is_null() {
                handle = dlopen(c_path.as_ptr(), RTLD_NOW);
            }
            if handle.is_null() {
                return Err(dl_error(&format!("cannot open {path}")));
            }
            let sym = |name: &str| -> PyResult<*mut c_void> {
                let c_name = CString::new(name).expect("symbol names have no NUL");
                let p = dlsym(handle, c_name.as_ptr());
                if p.is_null() {
                    Err(dl_error(&format!("{path} has no symbol {name}")))
                } else {
                    Ok(p)
                }
            };
            Ok(Api {
                step: std::mem::transmute::<*mut c_void, StepFn>(sym("mj_step")?),
                step1: std::mem::transmute::<*mut c_void, StepFn>(sym("mj_step1")?),
                step2: std::mem::transmute::<*mut c_void, StepFn>(sym("mj_step2")?),
                forward: std::mem::transmute::<*mut c_void, StepFn>(sym("mj_forward")?),
                forward_skip: std::mem::transmute::<*mut c_void, SkipFn>(sym("mj_forwardSkip")?),
            })
        }
    }
}

/// The data pointer of a contiguous float64 view of one of MuJoCo's arrays, of length n.
fn f64_view(name: &str, a: &Bound<'_, PyArray1<f64>>, n: usize) -> PyResult<*mut f64> {
    if a.len() != n || !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a contiguous array of {n} floats")));
    }
    Ok(a.data())
}

fn plant_error(e: PlantError) -> PyErr {
    PyValueError::new_err(e.0)
}

/// mujoco_step_mode(rk4, acceleration) -> "rk4" | "split" | "step": how the
/// MuJoCo plant steps a control period, for an RK4 (or an Euler-type)
/// integrator and an acceleration setting ("state" or "step").
#[pyfunction]
pub fn mujoco_step_mode(rk4: bool, acceleration: &str) -> PyResult<&'static str> {
    StepMode::choose(rk4, acceleration).map(|m| m.as_str()).map_err(plant_error)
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
        let out = out.as_slice_mut().map_err(|_| PyValueError::new_err("out: expected a contiguous array"))?;
        let mut inputs = [&qfrc_actuator, &qacc, &qvel, &friction_force].into_iter();
        let mut next = |name: &str| -> PyResult<&[f64]> {
            inputs
                .next()
                .expect("four inputs")
                .as_slice()
                .ok()
                .filter(|a| a.len() == n)
                .ok_or_else(|| PyValueError::new_err(format!("{name}: expected a contiguous array of {n} floats")))
        };
        let (fa, qdd, qd, fc) = (next("qfrc_actuator")?, next("qacc")?, next("qvel")?, next("friction_force")?);
        if out.len() != n {
            return Err(PyValueError::new_err(format!("out: expected {n} floats")));
        }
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
    library: String,
    model_address: usize,
    data_address: usize,
    /// qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint.
    state: [Py<PyArray1<f64>>; 6],
    warning_counts: Py<PyArray1<i32>>,
    step_mode: StepMode,
    coefficients: Coefficients,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    wrenches: Option<Py<PyMujocoWrenches>>,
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
        let n = coefficients.inner.dof();
        if q_min.len() != n || q_max.len() != n {
            return Err(PyValueError::new_err(format!("q_min, q_max: expected {n} values each")));
        }
        Ok(MujocoNativeConfig {
            library,
            model_address,
            data_address,
            state: [qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint],
            warning_counts,
            step_mode: StepMode::parse(step_mode).map_err(plant_error)?,
            coefficients: coefficients.inner.clone(),
            q_min,
            q_max,
            wrenches,
        })
    }

    #[getter]
    fn step_mode(&self) -> &'static str {
        self.step_mode.as_str()
    }
}

/// MuJoCo's C functions on the model and data of a MujocoPlant, through the
/// `mujoco` package's views of the data's arrays.
struct NativeEngine {
    api: Api,
    m: *const c_void,
    d: *mut c_void,
    n: usize,
    qpos: *mut f64,
    qvel: *mut f64,
    qacc: *mut f64,
    ctrl: *mut f64,
    qfrc_actuator: *mut f64,
    qfrc_constraint: *mut f64,
    warnings: *const i32,
    warning_stride: isize,
    n_warnings: usize,
    wrenches: Option<MujocoWrenches>,
}

// SAFETY: the raw pointers address the MjModel/MjData kept alive by the owning
// MujocoPlant (held by MujocoNative); they are only used through `&mut self`
// or `&self` of the one MujocoNative, never from two threads at once.
unsafe impl Send for NativeEngine {}
unsafe impl Sync for NativeEngine {}

impl NativeEngine {
    fn new(py: Python<'_>, config: &MujocoNativeConfig, n: usize) -> PyResult<Self> {
        let names = ["qpos", "qvel", "qacc", "ctrl", "qfrc_actuator", "qfrc_constraint"];
        let mut views = [std::ptr::null_mut(); 6];
        for ((view, a), name) in views.iter_mut().zip(&config.state).zip(names) {
            *view = f64_view(name, a.bind(py), n)?;
        }
        let warnings = config.warning_counts.bind(py);
        let [qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint] = views;
        Ok(NativeEngine {
            api: Api::load(&config.library)?,
            m: config.model_address as *const c_void,
            d: config.data_address as *mut c_void,
            n,
            qpos,
            qvel,
            qacc,
            ctrl,
            qfrc_actuator,
            qfrc_constraint,
            warnings: warnings.data() as *const i32,
            warning_stride: warnings.strides()[0],
            n_warnings: warnings.len(),
            // None too where the list is empty: no xfrc_applied writes at all.
            wrenches: config.wrenches.as_ref().map(|w| w.get().inner.clone()).filter(|w| !w.is_empty()),
        })
    }

    fn view(&self, p: *mut f64) -> &[f64] {
        // SAFETY: p is one of the n-arrays of the live mjData (see `new`).
        unsafe { std::slice::from_raw_parts(p, self.n) }
    }
}

impl Engine for NativeEngine {
    fn step(&mut self) {
        // SAFETY (each call): MuJoCo's functions on the model and data they were made for.
        unsafe { (self.api.step)(self.m, self.d) }
    }
    fn step1(&mut self) {
        unsafe { (self.api.step1)(self.m, self.d) }
    }
    fn step2(&mut self) {
        unsafe { (self.api.step2)(self.m, self.d) }
    }
    fn forward(&mut self) {
        unsafe { (self.api.forward)(self.m, self.d) }
    }
    fn acceleration_stage(&mut self) {
        unsafe { (self.api.forward_skip)(self.m, self.d, MJSTAGE_VEL, 0) }
    }
    fn apply_wrenches(&mut self, t: f64) {
        if let Some(w) = &self.wrenches {
            // SAFETY: the views address the live mjData (MujocoWrenches::new).
            unsafe { w.apply(t) }
        }
    }
    fn any_warning(&self) -> bool {
        // SAFETY: n_warnings int32 counters, warning_stride bytes apart, inside mjData.
        (0..self.n_warnings).any(|k| unsafe {
            *((self.warnings as *const u8).offset(k as isize * self.warning_stride) as *const i32) != 0
        })
    }
    fn ctrl(&mut self) -> &mut [f64] {
        // SAFETY: as `view`, and only through &mut self.
        unsafe { std::slice::from_raw_parts_mut(self.ctrl, self.n) }
    }
    fn qpos(&self) -> &[f64] {
        self.view(self.qpos)
    }
    fn qvel(&self) -> &[f64] {
        self.view(self.qvel)
    }
    fn qacc(&self) -> &[f64] {
        self.view(self.qacc)
    }
    fn qfrc_actuator(&self) -> &[f64] {
        self.view(self.qfrc_actuator)
    }
    fn qfrc_constraint(&self) -> &[f64] {
        self.view(self.qfrc_constraint)
    }
}

fn py_err(e: PyErr) -> PlantError {
    PlantError(Python::attach(|py| e.value(py).to_string()))
}

/// The Python MujocoPlant, for the rare cases: its public callbacks.
struct PythonOwner {
    plant: Py<PyAny>,
}

impl PythonOwner {
    /// Copies the Python plant's measurement().
    fn measurement(&self, meas: &mut Measurement) -> Result<(), PlantError> {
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
    fn message<'py>(&self, py: Python<'py>, method: &str, args: impl PyCallArgs<'py>) -> PlantError {
        match self.plant.bind(py).call_method1(method, args) {
            Ok(msg) => PlantError(msg.to_string()),
            Err(e) => PlantError(format!("{method}: {}", e.value(py))),
        }
    }
}

impl Owner for PythonOwner {
    fn reset(&mut self, q0: &[f64], qd0: &[f64], meas: &mut Measurement) -> Result<(), PlantError> {
        Python::attach(|py| self.plant.bind(py).call_method1("reset", (q0.to_vec(), qd0.to_vec())).map(|_| ()))
            .map_err(py_err)?;
        self.measurement(meas)
    }

    fn start_period(&mut self, dt: f64) -> Result<usize, PlantError> {
        Python::attach(|py| self.plant.bind(py).call_method1("start_period", (dt,))?.extract()).map_err(py_err)
    }

    fn measurement_beyond_limit(&mut self, meas: &mut Measurement) -> Result<(), PlantError> {
        self.measurement(meas)
    }

    fn warning_error(&self, t: f64) -> PlantError {
        Python::attach(|py| self.message(py, "warning_message", (t,)))
    }

    fn bad_torque_error(&self, t: f64, tau: &[f64]) -> PlantError {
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
        let n = c.coefficients.dof();
        let engine = NativeEngine::new(py, c, n)?;
        let owner = PythonOwner { plant: plant.clone().unbind() };
        let inner =
            MujocoPlant::new(engine, owner, c.step_mode, c.coefficients.clone(), c.q_min.clone(), c.q_max.clone())
                .map_err(plant_error)?;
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
        self.inner.reset(&q0, &qd0).map_err(plant_error)
    }

    /// step(tau, dt): as MujocoPlant.step.
    #[pyo3(name = "step")]
    fn py_step(&mut self, tau: Vec<f64>, dt: f64) -> PyResult<()> {
        let n = self.inner.dof();
        if tau.len() != n {
            return Err(PyValueError::new_err(format!("tau: expected {n} motor torques, got {}", tau.len())));
        }
        self.inner.step(&tau, dt).map_err(|e| PyRuntimeError::new_err(e.0))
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

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> Result<(), PlantError> {
        self.inner.reset(q0, qd0)
    }

    fn step(&mut self, tau: &[f64], dt: f64) -> Result<(), PlantError> {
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
    Ok(())
}
