//! A controller written in Python, called by the Rust loop once per sample
//! (docs/controllers.md).
//!
//! `PythonController(obj, dof, model=None)` wraps either an object with
//! `command(t, measurement, reference) -> tau` (and optionally
//! `reset(ts=..., model=...)`, called once before the first sample) or a plain
//! function `f(t, measurement, reference) -> tau`. `measurement` has read-only
//! numpy arrays `q`, `qd`, `qdd`, `tau_s` (what the sensors report) and
//! `reference` has `q`, `qd`, `qdd` (the desired motion); both objects and their
//! arrays are allocated once per run and overwritten in place each sample, so a
//! controller that keeps values between samples must copy them.
//!
//! A Python exception, or a return value that is not a float64 numpy array of
//! `dof` entries, stops the run: the loop reports the sample time and the message
//! (with the traceback), and the original exception becomes the `__cause__` of the
//! SimulationError.

use std::cell::RefCell;

use lwrsim_core::control::Controller;
use lwrsim_core::plant::Measurement;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

thread_local! {
    /// The Python exception that stopped the last run on this thread (the loop
    /// keeps only a message; `simulate` attaches the exception as the cause).
    static LAST_ERROR: RefCell<Option<PyErr>> = const { RefCell::new(None) };
}

/// The exception a Python controller raised in the run that just ended on this thread.
pub(crate) fn take_error() -> Option<PyErr> {
    LAST_ERROR.with(|e| e.borrow_mut().take())
}

/// What the controller is measured with: read-only views, rewritten each sample.
#[pyclass(name = "ControllerMeasurement", module = "lwrsim._core", frozen)]
pub struct PyMeasurementView {
    #[pyo3(get)]
    q: Py<PyArray1<f64>>,
    #[pyo3(get)]
    qd: Py<PyArray1<f64>>,
    #[pyo3(get)]
    qdd: Py<PyArray1<f64>>,
    #[pyo3(get)]
    tau_s: Py<PyArray1<f64>>,
}

/// The desired motion at the sample: q, qd, qdd (read-only views).
#[pyclass(name = "ControllerReference", module = "lwrsim._core", frozen)]
pub struct PyReferenceView {
    #[pyo3(get)]
    q: Py<PyArray1<f64>>,
    #[pyo3(get)]
    qd: Py<PyArray1<f64>>,
    #[pyo3(get)]
    qdd: Py<PyArray1<f64>>,
}

/// PythonController(obj, dof, model=None): a Python controller for `simulate`.
/// `model` (a Robot, the controller's own model) is passed to obj.reset.
#[pyclass(name = "PythonController", module = "lwrsim._core")]
pub struct PyPythonController {
    #[pyo3(get)]
    obj: Py<PyAny>,
    #[pyo3(get)]
    dof: usize,
    #[pyo3(get)]
    model: Option<Py<PyAny>>,
}

#[pymethods]
impl PyPythonController {
    #[new]
    #[pyo3(signature = (obj, dof, model=None))]
    fn new(obj: &Bound<'_, PyAny>, dof: usize, model: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        // The interface is lwrsim.protocols.Controller (or a function).
        let is_controller: bool =
            obj.py().import("lwrsim.protocols")?.call_method1("is_controller", (obj,))?.extract()?;
        if !is_controller {
            return Err(PyTypeError::new_err(format!(
                "controller must have a command(t, measurement, reference) method or be a function of (t, measurement, reference), got {}",
                obj.get_type().name()?
            )));
        }
        if dof == 0 {
            return Err(PyTypeError::new_err("dof must be >= 1"));
        }
        Ok(PyPythonController { obj: obj.clone().unbind(), dof, model: model.map(|m| m.clone().unbind()) })
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let name = self.obj.bind(py).repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
        format!("PythonController({name}, dof={})", self.dof)
    }
}

/// A read-only float64 array of n zeros and the address of its data.
fn view(py: Python<'_>, n: usize) -> PyResult<(Py<PyArray1<f64>>, *mut f64)> {
    let a = PyArray1::<f64>::zeros(py, n, false);
    let ptr = a.data();
    a.call_method1("setflags", (false,))?;
    Ok((a.unbind(), ptr))
}

/// Drives a Python controller from the loop. The data pointers point into the
/// arrays this adapter owns (`meas`, `refv` keep them alive, they are never
/// resized, and Python sees them read-only); they are written with the GIL held.
pub(crate) struct PyControllerAdapter {
    command: Py<PyAny>,
    reset: Option<Py<PyAny>>,
    model: Option<Py<PyAny>>,
    n: usize,
    ts: f64,
    k: u64,
    meas: Py<PyMeasurementView>,
    refv: Py<PyReferenceView>,
    /// q, qd, qdd, tau_s of the measurement, then q, qd, qdd of the reference.
    ptrs: [*mut f64; 7],
    failure: Option<String>,
}

// SAFETY: see the struct's comment; the raw pointers are only dereferenced inside
// Python::attach, i.e. with the GIL held, and the arrays outlive the adapter's use.
unsafe impl Send for PyControllerAdapter {}

impl PyControllerAdapter {
    pub(crate) fn new(c: &PyPythonController, py: Python<'_>) -> PyResult<Self> {
        let obj = c.obj.bind(py);
        let (command, reset) = if obj.is_instance(&crate::adapters::protocol(py, "Controller")?)? {
            let resettable = obj.is_instance(&crate::adapters::protocol(py, "ResettableController")?)?;
            let reset = if resettable { Some(obj.getattr("reset")?.unbind()) } else { None };
            (obj.getattr("command")?.unbind(), reset)
        } else {
            (obj.clone().unbind(), None)
        };
        let n = c.dof;
        let mut ptrs = [std::ptr::null_mut(); 7];
        let mut arrays = Vec::with_capacity(7);
        for p in ptrs.iter_mut() {
            let (a, ptr) = view(py, n)?;
            *p = ptr;
            arrays.push(a);
        }
        let mut it = arrays.into_iter();
        let mut next = || it.next().expect("seven arrays");
        let meas = Py::new(py, PyMeasurementView { q: next(), qd: next(), qdd: next(), tau_s: next() })?;
        let refv = Py::new(py, PyReferenceView { q: next(), qd: next(), qdd: next() })?;
        Ok(PyControllerAdapter {
            command,
            reset,
            model: c.model.as_ref().map(|m| m.clone_ref(py)),
            n,
            ts: 1e-3,
            k: 0,
            meas,
            refv,
            ptrs,
            failure: None,
        })
    }

    /// Keeps the exception for `simulate` and a message (with the traceback) for the loop.
    fn fail(&mut self, py: Python<'_>, e: PyErr, what: &str) {
        let tb = py
            .import("traceback")
            .and_then(|m| m.call_method1("format_exception", (e.get_type(py), e.value(py), e.traceback(py))))
            .and_then(|l| l.extract::<Vec<String>>())
            .map(|l| l.concat())
            .unwrap_or_else(|_| e.to_string());
        let kind = e.get_type(py).name().map(|n| n.to_string()).unwrap_or_default();
        self.failure = Some(format!("controller {what} {kind}: {}\n{}", e.value(py), tb.trim_end()));
        LAST_ERROR.with(|slot| *slot.borrow_mut() = Some(e));
    }

    /// The returned torque into tau, or a message naming what was wrong.
    fn read_tau(&self, out: &Bound<'_, PyAny>, tau: &mut [f64]) -> Result<(), String> {
        let n = self.n;
        if let Ok(a) = out.cast::<PyArray1<f64>>() {
            if a.len() == n {
                // SAFETY: the GIL is held and nothing else writes this array now.
                match unsafe { a.as_slice() } {
                    Ok(s) => tau.copy_from_slice(s),
                    Err(_) => tau.iter_mut().zip(a.to_owned_array().iter()).for_each(|(d, s)| *d = *s),
                }
                return Ok(());
            }
        }
        let what = if let Ok(a) = out.cast::<PyUntypedArray>() {
            let dims: Vec<String> = a.shape().iter().map(|d| d.to_string()).collect();
            let shape = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
            format!("an array of shape {shape} and dtype {}", a.dtype())
        } else {
            let name = out.get_type().name().map(|s| s.to_string()).unwrap_or_default();
            let repr = out.repr().map(|s| s.to_string()).unwrap_or_default();
            format!("{name} {repr}")
        };
        Err(format!(
            "controller command() must return a float64 numpy array of shape ({n},) (one motor torque per joint, N*m), got {what}"
        ))
    }
}

impl Controller for PyControllerAdapter {
    fn dof_hint(&self) -> Option<usize> {
        Some(self.n)
    }

    fn set_period(&mut self, ts: f64) {
        self.ts = ts;
    }

    fn reset(&mut self) {
        self.k = 0;
        self.failure = None;
        if self.reset.is_none() {
            return;
        }
        Python::attach(|py| {
            let reset = self.reset.as_ref().expect("checked").clone_ref(py);
            let kw = PyDict::new(py);
            let r = kw
                .set_item("ts", self.ts)
                .and_then(|_| kw.set_item("model", self.model.as_ref().map(|m| m.clone_ref(py))))
                .and_then(|_| reset.bind(py).call((), Some(&kw)).map(|_| ()));
            if let Err(e) = r {
                self.fail(py, e, "reset(ts, model) raised");
            }
        });
    }

    fn command(&mut self, q_d: &[f64], qd_d: &[f64], qdd_d: &[f64], m: &Measurement, tau: &mut [f64]) {
        let t = self.k as f64 * self.ts;
        self.k += 1;
        if self.failure.is_some() {
            tau.fill(f64::NAN);
            return;
        }
        let n = self.n;
        Python::attach(|py| {
            for (p, src) in self.ptrs.iter().zip([&m.q[..], &m.qd, &m.qdd, &m.tau_s, q_d, qd_d, qdd_d]) {
                // SAFETY: each pointer addresses n float64 owned by this adapter (see above).
                unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), *p, n) };
            }
            match self.command.bind(py).call1((t, self.meas.bind(py), self.refv.bind(py))) {
                Err(e) => {
                    self.fail(py, e, "raised");
                    tau.fill(f64::NAN);
                }
                Ok(out) => {
                    if let Err(msg) = self.read_tau(&out, tau) {
                        self.failure = Some(msg);
                        tau.fill(f64::NAN);
                    }
                }
            }
        });
    }

    fn failure(&mut self) -> Option<String> {
        self.failure.take()
    }
}

/// Whether `simulate` was given a Python controller.
pub(crate) fn is_python(obj: &Bound<'_, PyAny>) -> bool {
    obj.cast::<PyPythonController>().is_ok()
}

/// Runs the loop with the GIL released, except for a Python controller: it
/// needs the GIL at every sample, and keeping it saves re-acquiring it each time.
pub(crate) fn run_loop<T: Send>(py: Python<'_>, keep_gil: bool, f: impl FnOnce() -> T + Send) -> T {
    if keep_gil {
        f()
    } else {
        py.detach(f)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPythonController>()?;
    m.add_class::<PyMeasurementView>()?;
    m.add_class::<PyReferenceView>()?;
    Ok(())
}
