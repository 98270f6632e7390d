//! Native fast path of the MuJoCo plant (python/lwrsim/plants/mujoco.py).
//!
//! The Python `MujocoPlant` owns the MuJoCo model and data; this plant drives
//! the same `mjModel`/`mjData` from Rust, calling MuJoCo's C functions (looked
//! up in the libmujoco the `mujoco` package has already loaded) and reading and
//! writing the state through the package's own numpy views of the C arrays
//! (qpos, qvel, qacc, ctrl, qfrc_actuator, qfrc_constraint, the warning
//! counters), taken once: no struct offsets are computed here.
//!
//! Each step repeats the same operations as the Python plant, in the same
//! order, so both give the same numbers. The rare cases go back to the Python
//! object: reset, a new control period, a joint beyond its limit (where the
//! friction force must be read from the constraint rows), and the text of a
//! MuJoCo warning.

use std::ffi::{c_char, c_int, c_void, CStr, CString};

use lwrsim_core::plant::{Measurement, Plant};
use lwrsim_core::Error;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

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

/// A contiguous float64 numpy view of one of MuJoCo's arrays, of length n.
fn f64_view(name: &str, a: &Bound<'_, PyArray1<f64>>, n: usize) -> PyResult<*mut f64> {
    if a.len() != n || !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a contiguous array of {n} floats")));
    }
    Ok(a.data())
}

/// The MuJoCo plant stepped from Rust. Made by `MujocoPlant.native()`; pass it
/// to the closed loop as the plant.
#[pyclass(name = "MujocoNative", module = "lwrsim._core")]
pub struct MujocoNative {
    /// The Python MujocoPlant: owns the MjModel/MjData these pointers point into.
    owner: Py<PyAny>,
    api: Api,
    m: *const c_void,
    d: *mut c_void,
    qpos: *mut f64,
    qvel: *mut f64,
    qacc: *mut f64,
    ctrl: *mut f64,
    qfrc_actuator: *mut f64,
    qfrc_constraint: *mut f64,
    warnings: *const i32,
    warning_stride: isize,
    n_warnings: usize,
    n: usize,
    rk4: bool,
    /// acceleration="state" with an Euler-type integrator: split steps, then
    /// the acceleration stage at the new state.
    split: bool,
    /// Where the last step started, for acceleration="step" (its constraint
    /// rows belong to that state).
    q_start: Vec<f64>,
    substeps: usize,
    dt: f64,
    time: f64,
    synced: bool,
    ia: Vec<f64>,
    fvm: Vec<f64>,
    offm: Vec<f64>,
    offl: Vec<f64>,
    share: Vec<f64>,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    meas: Measurement,
    /// External wrenches through xfrc_applied (src/loads.rs); None: none.
    wrenches: Option<crate::loads::MujocoWrenches>,
}

// SAFETY: the raw pointers address the MjModel/MjData kept alive by `owner`;
// they are only used through `&mut self`, so never from two threads at once.
unsafe impl Send for MujocoNative {}
unsafe impl Sync for MujocoNative {}

fn vec_attr(owner: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    owner.getattr(name)?.extract()
}

#[pymethods]
impl MujocoNative {
    /// MujocoNative(owner, library): `owner` is the Python MujocoPlant, `library`
    /// the path of the libmujoco its `mujoco` package loaded.
    #[new]
    fn new(owner: &Bound<'_, PyAny>, library: &str) -> PyResult<Self> {
        let api = Api::load(library)?;
        let model = owner.getattr("model")?;
        let data = owner.getattr("data")?;
        let n: usize = owner.getattr("dof")?.extract()?;
        let view = |name: &str| -> PyResult<*mut f64> {
            let a = data.getattr(name)?;
            let a =
                a.cast::<PyArray1<f64>>().map_err(|_| PyValueError::new_err(format!("{name}: not a float64 array")))?;
            f64_view(name, a, n)
        };
        let warnings = owner.getattr("_warnings")?;
        let warnings =
            warnings.cast::<PyArray1<i32>>().map_err(|_| PyValueError::new_err("_warnings: not an int32 array"))?;
        let warning_stride = warnings.strides()[0];
        let n_warnings = warnings.len();
        let m_addr: usize = model.getattr("_address")?.extract()?;
        let d_addr: usize = data.getattr("_address")?.extract()?;
        let range: Vec<Vec<f64>> = model.getattr("jnt_range")?.call_method0("tolist")?.extract()?;
        if range.len() != n {
            return Err(PyValueError::new_err(format!("jnt_range: expected {n} rows")));
        }
        let ptr_of = |name: &str| view(name);
        Ok(MujocoNative {
            api,
            m: m_addr as *const c_void,
            d: d_addr as *mut c_void,
            qpos: ptr_of("qpos")?,
            qvel: ptr_of("qvel")?,
            qacc: ptr_of("qacc")?,
            ctrl: ptr_of("ctrl")?,
            qfrc_actuator: ptr_of("qfrc_actuator")?,
            qfrc_constraint: ptr_of("qfrc_constraint")?,
            warnings: warnings.data() as *const i32,
            warning_stride,
            n_warnings,
            n,
            rk4: owner.getattr("_rk4")?.extract()?,
            split: owner.getattr("_split")?.extract()?,
            q_start: vec![0.0; n],
            substeps: 1,
            dt: f64::NAN,
            time: 0.0,
            synced: false,
            ia: vec_attr(owner, "_ia")?,
            fvm: vec_attr(owner, "_fvm")?,
            offm: vec_attr(owner, "_offm")?,
            offl: vec_attr(owner, "_offl")?,
            share: vec_attr(owner, "_motor_share")?,
            q_min: range.iter().map(|r| r[0]).collect(),
            q_max: range.iter().map(|r| r[1]).collect(),
            meas: Measurement::zeros(n),
            wrenches: crate::loads::MujocoWrenches::from_owner(owner)?,
            owner: owner.clone().unbind(),
        })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.n
    }

    /// The Python MujocoPlant this drives.
    #[getter]
    pub fn plant(&self, py: Python<'_>) -> Py<PyAny> {
        self.owner.clone_ref(py)
    }

    /// reset(q0, qd0): as MujocoPlant.reset.
    #[pyo3(name = "reset")]
    fn py_reset(&mut self, q0: Vec<f64>, qd0: Vec<f64>) -> PyResult<()> {
        Plant::reset(self, &q0, &qd0).map_err(crate::errors::to_py)
    }

    /// step(tau, dt): as MujocoPlant.step.
    #[pyo3(name = "step")]
    fn py_step(&mut self, tau: Vec<f64>, dt: f64) -> PyResult<()> {
        if tau.len() != self.n {
            return Err(PyValueError::new_err(format!("tau: expected {} motor torques, got {}", self.n, tau.len())));
        }
        Plant::step(self, &tau, dt).map_err(crate::errors::to_py)
    }

    /// measurement() -> (q, qd, qdd, tau_s) as lists.
    #[pyo3(name = "measurement")]
    fn py_measurement(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let m = &self.meas;
        (m.q.clone(), m.qd.clone(), m.qdd.clone(), m.tau_s.clone())
    }
}

type MeasurementLists = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn py_err(e: PyErr) -> Error {
    Error::Plant(Python::attach(|py| e.value(py).to_string()))
}

impl MujocoNative {
    /// Copies the Python plant's measurement (after reset, or when a joint is
    /// beyond its limit).
    fn measurement_from_python(&mut self, method: &str) -> lwrsim_core::Result<()> {
        let r: PyResult<MeasurementLists> = Python::attach(|py| {
            let m = self.owner.bind(py).call_method0(method)?;
            let m = m.cast::<pyo3::types::PyTuple>()?;
            let get = |i: usize| -> PyResult<Vec<f64>> { m.get_item(i)?.extract() };
            Ok((get(0)?, get(1)?, get(2)?, get(3)?))
        });
        let (q, qd, qdd, ts) = r.map_err(py_err)?;
        self.meas.q.copy_from_slice(&q);
        self.meas.qd.copy_from_slice(&qd);
        self.meas.qdd.copy_from_slice(&qdd);
        self.meas.tau_s.copy_from_slice(&ts);
        Ok(())
    }

    fn any_warning(&self) -> bool {
        // SAFETY: n_warnings int32 counters, warning_stride bytes apart, inside mjData.
        (0..self.n_warnings).any(|k| unsafe {
            *((self.warnings as *const u8).offset(k as isize * self.warning_stride) as *const i32) != 0
        })
    }

    fn warning_error(&self, t0: f64) -> Error {
        Python::attach(|py| match self.owner.bind(py).call_method1("_warning_message", (t0,)) {
            Ok(msg) => Error::Plant(msg.to_string()),
            Err(e) => Error::Plant(e.value(py).to_string()),
        })
    }
}

impl Plant for MujocoNative {
    fn dof(&self) -> usize {
        self.n
    }

    fn reset(&mut self, q0: &[f64], qd0: &[f64]) -> lwrsim_core::Result<()> {
        Python::attach(|py| self.owner.bind(py).call_method1("reset", (q0.to_vec(), qd0.to_vec())).map(|_| ()))
            .map_err(py_err)?;
        self.time = 0.0;
        self.synced = false;
        self.measurement_from_python("measurement")
    }

    fn step(&mut self, tau: &[f64], dt: f64) -> lwrsim_core::Result<()> {
        let n = self.n;
        if tau.len() != n {
            return Err(Error::Plant(format!("tau: expected {n} motor torques, got {}", tau.len())));
        }
        if let Some(j) = tau.iter().position(|x| !x.is_finite()) {
            // MuJoCo would clamp an infinite torque silently.
            return Err(Python::attach(|py| {
                match self.owner.bind(py).call_method1("_bad_torque_message", (self.time, tau.to_vec())) {
                    Ok(msg) => Error::Plant(msg.to_string()),
                    Err(e) => Error::Plant(format!("motor torque for joint {} is {}: {}", j + 1, tau[j], e.value(py))),
                }
            }));
        }
        if dt != self.dt || !self.synced {
            // A new period: the Python plant resolves the MuJoCo step count; it
            // also learns that the state has moved on from the reset.
            let k: PyResult<usize> = Python::attach(|py| {
                let owner = self.owner.bind(py);
                owner.call_method1("_resolve", (dt,))?;
                owner.setattr("_at_reset", false)?;
                owner.setattr("_acc_fresh", true)?;
                owner.getattr("substeps")?.extract()
            });
            self.substeps = k.map_err(py_err)?;
            self.dt = dt;
            self.synced = true;
        }
        // SAFETY: every pointer addresses an n-array of the live mjData (see `new`);
        // the MuJoCo calls get the model and data they were made for.
        unsafe {
            let ctrl = std::slice::from_raw_parts_mut(self.ctrl, n);
            for ((c, t), off) in ctrl.iter_mut().zip(tau).zip(&self.offm) {
                *c = t - off;
            }
            let (m, d) = (self.m, self.d);
            // Wrenches set before each MuJoCo step from the poses of the last position stage.
            let (w, h) = (self.wrenches.as_ref(), dt / self.substeps as f64);
            let wrench_at = |i: usize| {
                if let Some(w) = w {
                    w.apply(self.time + i as f64 * h);
                }
            };
            if self.rk4 {
                for i in 0..self.substeps {
                    wrench_at(i);
                    (self.api.step)(m, d);
                }
                (self.api.forward)(m, d);
            } else if self.split {
                for i in 0..self.substeps {
                    wrench_at(i);
                    (self.api.step2)(m, d);
                    (self.api.step1)(m, d);
                }
                wrench_at(self.substeps);
                (self.api.forward_skip)(m, d, MJSTAGE_VEL, 0);
            } else {
                for i in 0..self.substeps {
                    if i + 1 == self.substeps {
                        self.q_start.copy_from_slice(std::slice::from_raw_parts(self.qpos, n));
                    }
                    wrench_at(i);
                    (self.api.step)(m, d);
                }
            }
        }
        let t0 = self.time;
        self.time += dt;
        if self.any_warning() {
            return Err(self.warning_error(t0));
        }
        // SAFETY: as above.
        let (q, qd, qdd, qfa, qfc) = unsafe {
            (
                std::slice::from_raw_parts(self.qpos, n),
                std::slice::from_raw_parts(self.qvel, n),
                std::slice::from_raw_parts(self.qacc, n),
                std::slice::from_raw_parts(self.qfrc_actuator, n),
                std::slice::from_raw_parts(self.qfrc_constraint, n),
            )
        };
        // A joint beyond its limit (where the forces were evaluated) has a limit
        // row too: only the Python plant reads the constraint rows apart.
        let at = if self.rk4 || self.split { q } else { &self.q_start[..] };
        if (0..n).any(|j| !(at[j] >= self.q_min[j] && at[j] <= self.q_max[j])) {
            return self.measurement_from_python("_fill");
        }
        let meas = &mut self.meas;
        meas.q.copy_from_slice(q);
        meas.qd.copy_from_slice(qd);
        meas.qdd.copy_from_slice(qdd);
        for j in 0..n {
            // Same operations, same order as MujocoPlant._fill.
            let mut ts = qfa[j] - self.ia[j] * qdd[j];
            ts -= self.fvm[j] * qd[j];
            ts += self.share[j] * qfc[j];
            ts += self.offl[j];
            meas.tau_s[j] = ts;
        }
        Ok(())
    }

    fn measurement(&self) -> &Measurement {
        &self.meas
    }
}

/// The native plant behind a Python object, if it is one.
pub fn extract_native<'py>(obj: &Bound<'py, PyAny>) -> Option<PyRefMut<'py, MujocoNative>> {
    obj.extract::<PyRefMut<'py, MujocoNative>>().ok()
}
