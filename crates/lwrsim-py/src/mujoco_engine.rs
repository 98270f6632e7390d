//! MuJoCo's C functions and arrays as the core's `Engine` (lwrsim_core::mujoco):
//! the functions looked up (dlopen/dlsym) in the libmujoco the `mujoco` package
//! has already loaded, the arrays through the package's own numpy views of
//! mjData, taken once: no struct offsets are computed here.

use std::ffi::{c_char, c_int, c_void, CStr, CString};

use lwrsim_core::mujoco::Engine;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::loads::MujocoWrenches;
use crate::mujoco_plant::MujocoNativeConfig;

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

/// MuJoCo's C functions on the model and data of a MujocoPlant, through the
/// `mujoco` package's views of the data's arrays.
pub(crate) struct NativeEngine {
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
    pub(crate) fn new(py: Python<'_>, config: &MujocoNativeConfig, n: usize) -> PyResult<Self> {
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
