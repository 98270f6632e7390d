//! `simulate_batch`: many closed-loop runs in one call, on every core, with the
//! GIL released. Python describes each run with objects it built once (the
//! reference, the controller and the analytic plant, shared between runs that
//! share them) and, per run, optional parameter vectors for the controller's
//! model and for the plant's robot. This file converts them into the core's
//! specs (`lwrsim_core::batch::Batch`), which builds and runs each run on its
//! worker thread, and converts the rows back. MuJoCo runs draw their plant from
//! a pool of native plants, one MjData each, one per worker, lent to the core.
//!
//! The calling thread waits with the GIL released, waking every 50 ms to call
//! the progress callback and to check for Ctrl-C; on Ctrl-C no new run starts
//! and the finished rows come back with `interrupted` set.

use std::sync::mpsc;
use std::time::Duration;

use lwrsim_core::batch::{
    Batch, Control, ControllerSpec, LentPlant, Outcome, PlantSpec, ReferenceSpec, RunSpec, Summary,
};
use lwrsim_core::lockstep::{Observations, Policy};
use lwrsim_core::plant::Plant;
use lwrsim_core::sensors::SensorConfig;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::analytic_plant::PyAnalyticPlant;
use crate::cartesian::PyCartesianReference;
use crate::controllers::{PyComputedTorque, PyPid};
use crate::mujoco_plant::MujocoNative;
use crate::simulate::log_to_dict;
use crate::trajectory::PyJointTrajectory;

use crate::real::Vec1;

/// Interns Python objects by identity: runs that share an object share one copy.
struct Table<T> {
    ids: Vec<usize>,
    items: Vec<T>,
}

impl<T> Table<T> {
    fn new() -> Self {
        Table { ids: Vec::new(), items: Vec::new() }
    }

    fn index(&mut self, obj: &Bound<'_, PyAny>, make: impl FnOnce() -> PyResult<T>) -> PyResult<usize> {
        let id = obj.as_ptr() as usize;
        if let Some(i) = self.ids.iter().rposition(|&x| x == id) {
            return Ok(i);
        }
        self.items.push(make()?);
        self.ids.push(id);
        Ok(self.items.len() - 1)
    }
}

fn reference_of(obj: &Bound<'_, PyAny>) -> PyResult<ReferenceSpec> {
    if let Ok(t) = obj.cast::<PyJointTrajectory>() {
        return Ok(ReferenceSpec::Joint(t.borrow().inner.clone()));
    }
    if let Ok(c) = obj.cast::<PyCartesianReference>() {
        return Ok(ReferenceSpec::Cartesian(Box::new(c.borrow().inner.clone())));
    }
    if let Ok(f) = obj.cast::<crate::trajectory::PyFourierTrajectory>() {
        return Ok(ReferenceSpec::Fourier(f.borrow().inner.clone()));
    }
    Err(PyTypeError::new_err(
        "a batch run's reference must be a JointTrajectory, a CartesianReference or a FourierTrajectory",
    ))
}

fn controller_of(obj: &Bound<'_, PyAny>) -> PyResult<ControllerSpec> {
    if obj.is_none() {
        return Ok(ControllerSpec::Policy);
    }
    if let Ok(c) = obj.cast::<PyComputedTorque>() {
        return Ok(ControllerSpec::ComputedTorque(Box::new(c.borrow().inner.clone())));
    }
    if let Ok(c) = obj.cast::<PyPid>() {
        return Ok(ControllerSpec::Pid(Box::new(c.borrow().inner.clone())));
    }
    Err(PyTypeError::new_err("a batch run's controller must be a Pid or a ComputedTorque"))
}

fn plant_of(obj: &Bound<'_, PyAny>) -> PyResult<PlantSpec> {
    if obj.is_none() {
        return Ok(PlantSpec::Mujoco);
    }
    if let Ok(p) = obj.cast::<PyAnalyticPlant>() {
        return Ok(PlantSpec::Analytic(Box::new(p.borrow().inner.clone())));
    }
    Err(PyTypeError::new_err("a batch run's plant must be an AnalyticPlant, or None for the MuJoCo pool"))
}

fn params_of(obj: &Bound<'_, PyAny>) -> PyResult<Option<Vec<f64>>> {
    if obj.is_none() {
        return Ok(None);
    }
    let a: Vec1<'_> = obj.extract()?;
    Ok(Some(a.as_array().iter().copied().collect()))
}

/// A native MuJoCo plant lent to one worker at a time.
struct PlantPtr(*mut MujocoNative);
// SAFETY: each pointer is taken out of the pool by one worker, used by it alone
// and put back; the PyRefMut guards that keep the objects borrowed live on the
// calling thread for the whole batch.
unsafe impl Send for PlantPtr {}

impl LentPlant for PlantPtr {
    fn plant(&mut self) -> &mut dyn Plant {
        // SAFETY: see PlantPtr; the worker holding this handle is its only user until it is put back.
        unsafe { &mut *self.0 }
    }
}

/// The description of one run of a batch, declared (every field named, none by
/// position): the shared objects (a reference, a controller, an analytic plant or
/// None for a plant of the batch's MuJoCo pool), the timing, the sensors (the
/// `sensors=` dict of `simulate`, converted and checked here) and optional
/// per-run parameter vectors replacing the computed-torque model's and the
/// analytic plant robot's 17n standard parameters (None: as built). The plant
/// rebuilt on other parameters keeps its settings and external wrenches.
#[pyclass(frozen, name = "RunSpec", module = "lwrsim._core")]
pub struct PyRunSpec {
    #[pyo3(get)]
    reference: Py<PyAny>,
    #[pyo3(get)]
    controller: Py<PyAny>,
    #[pyo3(get)]
    plant: Py<PyAny>,
    #[pyo3(get)]
    ts: f64,
    #[pyo3(get)]
    duration: f64,
    #[pyo3(get)]
    delay_samples: usize,
    sensors: Option<SensorConfig>,
    model_parameters: Option<Vec<f64>>,
    plant_parameters: Option<Vec<f64>>,
}

#[pymethods]
impl PyRunSpec {
    #[new]
    #[pyo3(signature = (*, reference, controller, plant, ts, duration, delay_samples, sensors=None, model_parameters=None, plant_parameters=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        reference: &Bound<'_, PyAny>,
        controller: &Bound<'_, PyAny>,
        plant: &Bound<'_, PyAny>,
        ts: f64,
        duration: f64,
        delay_samples: usize,
        sensors: Option<&Bound<'_, PyDict>>,
        model_parameters: Option<&Bound<'_, PyAny>>,
        plant_parameters: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let params = |o: Option<&Bound<'_, PyAny>>| -> PyResult<Option<Vec<f64>>> {
            match o {
                Some(o) => params_of(o),
                None => Ok(None),
            }
        };
        Ok(PyRunSpec {
            reference: reference.clone().unbind(),
            controller: controller.clone().unbind(),
            plant: plant.clone().unbind(),
            ts,
            duration,
            delay_samples,
            sensors: sensors.map(crate::sensors::config_from_dict).transpose()?,
            model_parameters: params(model_parameters)?,
            plant_parameters: params(plant_parameters)?,
        })
    }

    /// Whether the run has sensors between plant and controller.
    #[getter]
    fn has_sensors(&self) -> bool {
        self.sensors.is_some()
    }
}

/// The core's batch of `runs` (RunSpec objects; the shared objects interned by
/// identity) and the largest joint count.
fn batch_of<P: LentPlant>(py: Python<'_>, runs: &Bound<'_, PyList>, keep_every: usize) -> PyResult<(Batch<P>, usize)> {
    let (mut refs, mut ctrls, mut plants) = (Table::new(), Table::new(), Table::new());
    let mut specs = Vec::with_capacity(runs.len());
    let mut n = 0usize;
    for (i, item) in runs.iter().enumerate() {
        let spec = item.cast::<PyRunSpec>().map_err(|_| {
            PyTypeError::new_err(format!("run {i}: expected a RunSpec, got {}", crate::convert::type_name(&item)))
        })?;
        let r = spec.get();
        let (rf, ct, pl) = (r.reference.bind(py), r.controller.bind(py), r.plant.bind(py));
        let reference = refs.index(rf, || reference_of(rf))?;
        let controller = ctrls.index(ct, || controller_of(ct))?;
        let plant = plants.index(pl, || plant_of(pl))?;
        n = n.max(refs.items[reference].dof());
        specs.push(RunSpec {
            reference,
            controller,
            plant,
            ts: r.ts,
            duration: r.duration,
            delay_samples: r.delay_samples,
            model_parameters: r.model_parameters.clone(),
            plant_parameters: r.plant_parameters.clone(),
            sensors: r.sensors.clone(),
        });
    }
    Ok((Batch::new(refs.items, ctrls.items, plants.items, specs, keep_every), n))
}

/// simulate_batch(runs, workers=None, keep_every=0, mujoco_plants=None, progress=None)
///
/// `runs`: a list of `RunSpec`: plant an AnalyticPlant (each run steps its own
/// copy) or None for a plant of `mujoco_plants` (native MuJoCo plants, at least
/// one per worker). keep_every > 0 keeps every k-th row of each log.
/// `progress(done)` is called from this thread as runs finish.
///
/// Returns a dict: "status" (list of "ok", "failed", "refused", or None for a
/// run not started), "message", "time", "joint" (lists), "seconds" (loop time
/// per run), the per-joint figures as (runs, n) arrays ("max_position_error",
/// "rms_position_error", "max_velocity_error", "rms_velocity_error",
/// "max_torque", "clipped_samples"; NaN where a run has none), "samples", "logs"
/// (dicts as simulate returns, or None) and "interrupted" (Ctrl-C).
#[pyfunction]
#[pyo3(signature = (runs, workers=None, keep_every=0, mujoco_plants=None, progress=None))]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    runs: &Bound<'py, PyList>,
    workers: Option<usize>,
    keep_every: usize,
    mujoco_plants: Option<&Bound<'py, PyList>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (mut batch, n) = batch_of(py, runs, keep_every)?;
    // The MuJoCo plants stay borrowed (by these guards, on this thread) for the whole batch.
    let mut guards: Vec<PyRefMut<'py, MujocoNative>> = Vec::new();
    if let Some(list) = mujoco_plants {
        for p in list.iter() {
            let p = p
                .cast_into::<MujocoNative>()
                .map_err(|_| PyTypeError::new_err("mujoco_plants: expected MujocoNative plants"))?;
            guards.push(p.try_borrow_mut().map_err(|_| PyValueError::new_err("mujoco_plants: a plant is in use"))?);
        }
        if let Some(first) = guards.first() {
            let robot = first.plant(py).bind(py).getattr("robot")?;
            let r = robot
                .cast::<crate::PyRobot>()
                .map_err(|_| PyTypeError::new_err("the MuJoCo plant's robot is not a Robot"))?;
            let robot = r.borrow().robot().clone();
            let pool = guards.iter_mut().map(|g| PlantPtr(&mut **g as *mut MujocoNative)).collect();
            batch = batch.with_mujoco(robot, pool);
        }
    }
    // Refused before any thread starts (no MuJoCo plants for runs that need them).
    batch.workers(workers).map_err(crate::errors::to_py)?;
    let control = Control::default();
    let progress = progress.map(|p| p.clone().unbind());
    let (out, interrupted) = py.detach(|| -> PyResult<_> {
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel();
            let (b, c) = (&batch, &control);
            scope.spawn(move || {
                let _ = tx.send(b.run_all(workers, c));
            });
            let mut interrupted = false;
            let mut reported = usize::MAX;
            loop {
                let got = rx.recv_timeout(Duration::from_millis(50));
                let done = control.done.load(std::sync::atomic::Ordering::Relaxed);
                let stop = Python::attach(|py| -> bool {
                    if let Some(p) = &progress {
                        if done != reported {
                            reported = done;
                            if p.call1(py, (done,)).is_err() {
                                return true;
                            }
                        }
                    }
                    py.check_signals().is_err()
                });
                if stop && !interrupted {
                    interrupted = true;
                    control.cancel.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                match got {
                    Ok(r) => return Ok((r.map_err(crate::errors::to_py)?, interrupted)),
                    Err(mpsc::RecvTimeoutError::Timeout) => continue,
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(PyValueError::new_err("the batch's worker thread stopped"))
                    }
                }
            }
        })
    })?;
    drop(guards);
    rows_to_dict(py, out, n, interrupted)
}

fn rows_to_dict<'py>(
    py: Python<'py>,
    out: Vec<Option<Outcome>>,
    n: usize,
    interrupted: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let count = out.len();
    let mut status: Vec<Option<&'static str>> = Vec::with_capacity(count);
    let mut message = Vec::with_capacity(count);
    let mut time = Vec::with_capacity(count);
    let mut joint = Vec::with_capacity(count);
    let mut seconds = Vec::with_capacity(count);
    let mut samples = Vec::with_capacity(count);
    let names = Summary::FIGURES;
    let mut figs: Vec<Vec<f64>> = names.iter().map(|_| vec![f64::NAN; count * n]).collect();
    let logs = PyList::empty(py);
    for (i, o) in out.into_iter().enumerate() {
        let Some(o) = o else {
            status.push(None);
            message.push(String::new());
            time.push(None);
            joint.push(None);
            seconds.push(f64::NAN);
            samples.push(0usize);
            logs.append(py.None())?;
            continue;
        };
        status.push(Some(o.status.as_str()));
        message.push(o.message);
        time.push(o.time);
        joint.push(o.joint);
        seconds.push(o.seconds);
        samples.push(o.summary.samples);
        for (k, v) in o.summary.figures().iter().enumerate() {
            if v.len() == n {
                figs[k][i * n..(i + 1) * n].copy_from_slice(v);
            }
        }
        match o.log {
            Some(log) => logs.append(log_to_dict(py, log)?)?,
            None => logs.append(py.None())?,
        }
    }
    d.set_item("status", status)?;
    d.set_item("message", message)?;
    d.set_item("time", time)?;
    d.set_item("joint", joint)?;
    d.set_item("seconds", seconds)?;
    d.set_item("samples", samples)?;
    for (name, v) in names.iter().zip(figs) {
        d.set_item(*name, Array2::from_shape_vec((count, n), v).expect("shape").into_pyarray(py))?;
    }
    d.set_item("logs", logs)?;
    d.set_item("interrupted", interrupted)?;
    Ok(d)
}

/// The per-joint figures of a run's log (a dict as `simulate` returns: its "e",
/// "ed", "tau_cmd" and "clip_count"), computed as a batch row's are
/// (`lwrsim_core::batch::Summary::of`): a dict of (n,) arrays named BATCH_FIGURES.
#[pyfunction]
fn log_figures<'py>(py: Python<'py>, log: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyDict>> {
    let col = |k: &str| -> PyResult<numpy::PyReadonlyArray2<'py, f64>> {
        let v = log.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("log: no {k:?} column")))?;
        v.extract()
    };
    let (e, ed, tau) = (col("e")?, col("ed")?, col("tau_cmd")?);
    let (e, ed, tau) = (e.as_array(), ed.as_array(), tau.as_array());
    let (rows, n) = e.dim();
    if ed.dim() != (rows, n) || tau.dim() != (rows, n) {
        return Err(PyValueError::new_err("log: e, ed and tau_cmd must have the same shape"));
    }
    let counts: Vec<i64> =
        log.get_item("clip_count")?.ok_or_else(|| PyValueError::new_err("log: no \"clip_count\" column"))?.extract()?;
    let counts: Vec<usize> = counts.iter().map(|&c| c.max(0) as usize).collect();
    // Read in place when row-major (as the log's arrays are), else copied so.
    fn flat<'a>(a: &'a numpy::ndarray::ArrayView2<'_, f64>) -> std::borrow::Cow<'a, [f64]> {
        match a.as_slice() {
            Some(s) => std::borrow::Cow::Borrowed(s),
            None => std::borrow::Cow::Owned(a.iter().copied().collect()),
        }
    }
    let s = Summary::of_columns(n, rows, &flat(&e), &flat(&ed), &flat(&tau), &counts);
    let d = PyDict::new(py);
    for (name, v) in Summary::FIGURES.iter().zip(s.figures()) {
        d.set_item(*name, numpy::ndarray::Array1::from(v.into_owned()).into_pyarray(py))?;
    }
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(log_figures, m)?)?;
    m.add("BATCH_FIGURES", Summary::FIGURES.to_vec())?;
    m.add_class::<PyRunSpec>()?;
    m.add_class::<PyObservations>()?;
    m.add_function(wrap_pyfunction!(simulate_lockstep, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    Ok(())
}

/// What a policy sees each sample: read-only (runs, n) arrays, rewritten in place.
#[pyclass(name = "PolicyObservations", module = "lwrsim._core", frozen)]
pub struct PyObservations {
    #[pyo3(get)]
    q: Py<PyArray2<f64>>,
    #[pyo3(get)]
    qd: Py<PyArray2<f64>>,
    #[pyo3(get)]
    qdd: Py<PyArray2<f64>>,
    #[pyo3(get)]
    tau_s: Py<PyArray2<f64>>,
    #[pyo3(get)]
    q_d: Py<PyArray2<f64>>,
    #[pyo3(get)]
    qd_d: Py<PyArray2<f64>>,
    #[pyo3(get)]
    qdd_d: Py<PyArray2<f64>>,
    /// (runs,) bool: false for a run that has stopped or ended.
    #[pyo3(get)]
    active: Py<PyArray1<bool>>,
}

/// Data pointers of the observation arrays, written with the GIL held.
struct Views([*mut f64; 7], *mut bool);
// SAFETY: the arrays are owned by the PyObservations the policy adapter keeps alive,
// never resized, read-only to Python, and written only while the GIL is held.
unsafe impl Send for Views {}

/// A Python policy(t, obs) -> (runs, n) torques, driven by the core's lockstep.
struct PyPolicy {
    policy: Py<PyAny>,
    obs: Py<PyObservations>,
    views: Views,
    runs: usize,
    n: usize,
    calls: u64,
    error: Option<PyErr>,
}

impl PyPolicy {
    fn new(py: Python<'_>, policy: Py<PyAny>, runs: usize, n: usize) -> PyResult<Self> {
        let mut ptrs = [std::ptr::null_mut(); 7];
        let mut arrays = Vec::with_capacity(7);
        for p in ptrs.iter_mut() {
            let a = PyArray2::<f64>::zeros(py, (runs, n), false);
            *p = a.data();
            a.call_method1("setflags", (false,))?;
            arrays.push(a.unbind());
        }
        let active = PyArray1::<bool>::from_vec(py, vec![true; runs]);
        let active_ptr = active.data();
        active.call_method1("setflags", (false,))?;
        let mut it = arrays.into_iter();
        let mut next = || it.next().expect("seven arrays");
        let obs = PyObservations {
            q: next(),
            qd: next(),
            qdd: next(),
            tau_s: next(),
            q_d: next(),
            qd_d: next(),
            qdd_d: next(),
            active: active.unbind(),
        };
        Ok(PyPolicy { policy, obs: Py::new(py, obs)?, views: Views(ptrs, active_ptr), runs, n, calls: 0, error: None })
    }
}

impl Policy for PyPolicy {
    fn command(&mut self, t: f64, obs: &Observations, tau: &mut [f64]) -> Result<(), String> {
        let m = self.runs * self.n;
        Python::attach(|py| {
            // Ctrl-C between samples (every 100: a signal check is not free).
            self.calls += 1;
            if self.calls.is_multiple_of(100) {
                if let Err(e) = py.check_signals() {
                    let msg = format!("stopped: {}", e.value(py));
                    self.error = Some(e);
                    return Err(msg);
                }
            }
            for (ptr, src) in
                self.views.0.iter().zip([&obs.q, &obs.qd, &obs.qdd, &obs.tau_s, &obs.q_d, &obs.qd_d, &obs.qdd_d])
            {
                // SAFETY: see Views; each array holds runs × n float64s, C-contiguous.
                unsafe { std::slice::from_raw_parts_mut(*ptr, m) }.copy_from_slice(src);
            }
            // SAFETY: as above, runs bools.
            unsafe { std::slice::from_raw_parts_mut(self.views.1, self.runs) }.copy_from_slice(&obs.active);
            let out = self.policy.call1(py, (t, self.obs.clone_ref(py)));
            let fail = |e: PyErr, this: &mut Self| {
                let msg = format!("the policy raised at t = {t:.6} s: {}", e.value(py));
                this.error = Some(e);
                msg
            };
            let out = match out {
                Ok(o) => o,
                Err(e) => return Err(fail(e, self)),
            };
            let arr = match out.bind(py).extract::<numpy::PyReadonlyArray2<'_, f64>>() {
                Ok(a) => a,
                Err(_) => {
                    return Err(format!(
                        "the policy must return a float64 array of shape ({}, {}) (runs, joints), got {}",
                        self.runs,
                        self.n,
                        crate::convert::type_name(out.bind(py))
                    ))
                }
            };
            let a = arr.as_array();
            if a.dim() != (self.runs, self.n) {
                return Err(format!(
                    "the policy must return an array of shape ({}, {}) (runs, joints), got {:?}",
                    self.runs,
                    self.n,
                    a.shape()
                ));
            }
            match a.as_slice() {
                Some(s) => tau.copy_from_slice(s),
                None => {
                    for (d, x) in tau.iter_mut().zip(a.iter()) {
                        *d = *x;
                    }
                }
            }
            Ok(())
        })
    }
}

/// simulate_lockstep(runs, policy, workers=None, keep_every=0)
///
/// Every run of `runs` (RunSpec objects with controller None and an AnalyticPlant)
/// advanced in lockstep: each sample the core senses every run (in parallel,
/// the GIL released), calls `policy(t, obs)` once (obs: PolicyObservations, (runs,
/// n) read-only arrays q, qd, qdd, tau_s, q_d, qd_d, qdd_d and the (runs,) active
/// mask, rewritten in place) for a (runs, n) float64 array of torques, then clips,
/// delays, logs and steps every run (in parallel). Returns the dict of
/// simulate_batch. A policy that raises stops every run still going; the exception
/// is named in those runs' messages (a Ctrl-C sets `interrupted`).
#[pyfunction]
#[pyo3(signature = (runs, policy, workers=None, keep_every=0))]
pub fn simulate_lockstep<'py>(
    py: Python<'py>,
    runs: &Bound<'py, PyList>,
    policy: &Bound<'py, PyAny>,
    workers: Option<usize>,
    keep_every: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if !policy.is_callable() {
        return Err(PyTypeError::new_err("policy must be callable as policy(t, obs) -> (runs, n) torques"));
    }
    let (batch, n) = batch_of::<PlantPtr>(py, runs, keep_every)?;
    let mut adapter = PyPolicy::new(py, policy.clone().unbind(), runs.len(), n)?;
    let control = Control::default();
    let out = py.detach(|| batch.run_lockstep(&mut adapter, workers, &control)).map_err(crate::errors::to_py)?;
    // Ctrl-C: the rows so far come back with `interrupted` set, as simulate_batch's do.
    let interrupted =
        adapter.error.take().is_some_and(|e| e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py));
    rows_to_dict(py, out, n, interrupted)
}
