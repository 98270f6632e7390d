//! External wrenches from Python: dicts → the core's ExternalWrench
//! (python/lwrsim/loads.py makes them from a scenario), given to the analytic
//! plant, and the same wrenches applied through MuJoCo's xfrc_applied by the
//! native MuJoCo plant.

use lwrsim_core::load::{Body, ExternalLoad, ExternalWrench, Profile, ProfileFields, ProfileKind, PROFILE_FIELDS};
use lwrsim_core::mujoco::add_body_wrench;
use lwrsim_core::names::Named;
use lwrsim_core::Error;
use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList};

use crate::analytic_plant::PyAnalyticPlant;
use crate::errors::to_py;

fn v3(d: &Bound<'_, PyDict>, k: &str) -> PyResult<[f64; 3]> {
    match d.get_item(k)? {
        None => Ok([0.0; 3]),
        Some(v) => {
            let v: Vec<f64> = v.extract()?;
            v.try_into().map_err(|_| PyValueError::new_err(format!("external wrench: {k} must have 3 numbers")))
        }
    }
}

/// A profile field's value, converted: `None` when absent; a value of the wrong type is a
/// ConfigError naming the field (the core checks the numbers themselves).
fn field<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, k: &str, what: &str) -> PyResult<Option<T>> {
    let Some(v) = d.get_item(k)? else { return Ok(None) };
    let wrong = || {
        let got: String = v.repr().map_or("?".into(), |r| r.to_string()).chars().take(60).collect();
        to_py(Error::Config(format!("{k}: expected {what}, got {got}")))
    };
    // true/false are ints to Python, never a time or a scale.
    let is_bool = |x: &Bound<'py, PyAny>| x.is_instance_of::<PyBool>();
    if is_bool(&v) || v.cast::<PyList>().is_ok_and(|l| l.iter().any(|x| is_bool(&x))) {
        return Err(wrong());
    }
    v.extract::<T>().map(Some).map_err(|_| wrong())
}

/// The core's profile of `kind` from a dict's fields (the names ProfileKind::fields gives),
/// checked by Profile::new.
fn profile_from_dict(kind: ProfileKind, d: &Bound<'_, PyDict>) -> PyResult<Profile> {
    let fields = ProfileFields {
        t_start: field(d, "t_start", "a number (s)")?,
        t_end: field(d, "t_end", "a number (s)")?,
        times: field(d, "times", "a list of numbers (s)")?,
        scale: field(d, "scale", "a list of numbers")?,
    };
    Profile::new(kind, fields).map_err(to_py)
}

fn profile_kind(name: Option<Bound<'_, PyAny>>) -> PyResult<ProfileKind> {
    match name {
        None => Ok(ProfileKind::Constant),
        Some(p) => ProfileKind::from_name(&p.extract::<String>()?).map_err(|m| to_py(Error::Config(m))),
    }
}

/// One wrench dict: body ("tool" or a 0-based link index), point, force, moment,
/// profile (one of `NAMES["profile"]`, default "constant") and the fields that
/// profile takes (`WRENCH_PROFILE_FIELDS`).
pub(crate) fn wrench_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ExternalWrench> {
    let body = match d.get_item("body")? {
        None => Body::Tool,
        Some(b) if b.extract::<String>().is_ok_and(|s| s == "tool") => Body::Tool,
        Some(b) => Body::Link(b.extract::<usize>().map_err(|_| {
            PyValueError::new_err(format!("external wrench: body must be \"tool\" or a 0-based link index, got {b}"))
        })?),
    };
    let kind = profile_kind(d.get_item("profile")?)?;
    let profile = profile_from_dict(kind, d).map_err(|e| {
        let message = format!("external wrench: {}", e.value(d.py()));
        PyErr::from_type(e.get_type(d.py()), message)
    })?;
    Ok(ExternalWrench { body, point: v3(d, "point")?, force: v3(d, "force")?, moment: v3(d, "moment")?, profile })
}

/// check_wrench_profile(profile, fields): the core's check of one wrench profile
/// and its fields (a dict); returns the fields it takes, as floats. Raises
/// ConfigError "field: message", the field first.
#[pyfunction]
pub fn check_wrench_profile<'py>(
    py: Python<'py>,
    profile: &str,
    fields: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = ProfileKind::from_name(profile).map_err(|m| to_py(Error::Config(m)))?;
    if let Some(k) =
        fields.keys().iter().find(|k| !k.extract::<String>().is_ok_and(|k| PROFILE_FIELDS.contains(&k.as_str())))
    {
        return Err(to_py(Error::Config(format!("{k}: not a field of any profile"))));
    }
    let out = PyDict::new(py);
    let (_, parts) = profile_from_dict(kind, fields)?.parts();
    if let Some(t) = parts.t_start {
        out.set_item("t_start", t)?;
    }
    if let Some(t) = parts.t_end {
        out.set_item("t_end", t)?;
    }
    if let Some(v) = parts.times {
        out.set_item("times", v)?;
    }
    if let Some(v) = parts.scale {
        out.set_item("scale", v)?;
    }
    Ok(out)
}

pub(crate) fn wrenches_from_list(items: &Bound<'_, PyAny>) -> PyResult<Vec<ExternalWrench>> {
    let mut out = Vec::new();
    for item in items.try_iter()? {
        let item = item?;
        let d =
            item.cast::<PyDict>().map_err(|_| PyValueError::new_err("external wrenches: expected a list of dicts"))?;
        out.push(wrench_from_dict(d)?);
    }
    Ok(out)
}

/// set_external_wrenches(plant, wrenches): the wrenches an AnalyticPlant's arm
/// feels from its next reset on (a list of dicts; empty: none).
#[pyfunction]
pub fn set_external_wrenches(mut plant: PyRefMut<'_, PyAnalyticPlant>, wrenches: &Bound<'_, PyAny>) -> PyResult<()> {
    let list = wrenches_from_list(wrenches)?;
    let load = if list.is_empty() { None } else { Some(ExternalLoad::new(plant.inner.robot(), list).map_err(to_py)?) };
    plant.inner.set_external(load);
    Ok(())
}

/// The wrenches of a MuJoCo plant: each on a body (its MuJoCo id), at a point in
/// the body's frame, written into xfrc_applied (force and moment at the body's
/// centre of mass, world frame; lwrsim_core::mujoco::add_body_wrench) before
/// every MuJoCo step.
#[derive(Clone)]
pub(crate) struct MujocoWrenches {
    items: Vec<(usize, ExternalWrench)>,
    xpos: *const f64,
    xmat: *const f64,
    xipos: *const f64,
    xfrc: *mut f64,
}

// SAFETY: the pointers address arrays of an mjData kept alive by whoever holds
// this (PyMujocoWrenches keeps the views); the MuJoCo plant, their only user,
// steps one data from one thread at a time.
unsafe impl Send for MujocoWrenches {}
unsafe impl Sync for MujocoWrenches {}

/// The data pointer of a contiguous (nbody, cols) float64 view.
fn body_view(name: &str, a: &Bound<'_, PyArray2<f64>>, cols: usize, nbody: usize) -> PyResult<*mut f64> {
    if a.shape() != [nbody, cols] || !a.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a contiguous {nbody} x {cols} array of floats")));
    }
    Ok(a.data())
}

impl MujocoWrenches {
    pub(crate) fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Writes xfrc_applied for time t from the body poses MuJoCo last computed.
    ///
    /// # Safety
    /// The pointers must address the live mjData the views were taken from.
    pub(crate) unsafe fn apply(&self, t: f64) {
        for (b, _) in &self.items {
            std::slice::from_raw_parts_mut(self.xfrc.add(6 * b), 6).fill(0.0);
        }
        for (b, w) in &self.items {
            let at = |p: *const f64, k: usize| std::slice::from_raw_parts(p.add(k * b), k);
            let frc = std::slice::from_raw_parts_mut(self.xfrc.add(6 * b), 6);
            add_body_wrench(w, w.profile.at(t), at(self.xpos, 3), at(self.xmat, 9), at(self.xipos, 3), frc);
        }
    }
}

/// MujocoWrenches(wrenches, xpos, xmat, xipos, xfrc_applied): the external
/// wrenches of a MuJoCo plant, (MuJoCo body id, wrench dict) pairs with the
/// point in that body's frame, on the data whose arrays (nbody rows) these are.
/// `apply(t)` writes xfrc_applied for time t; the MujocoPlant and its native
/// plant both call it, so both apply the same forces.
#[pyclass(name = "MujocoWrenches", module = "lwrsim._core", frozen)]
pub struct PyMujocoWrenches {
    pub(crate) inner: MujocoWrenches,
    /// Keep the data the pointers address alive.
    _views: [Py<PyArray2<f64>>; 4],
}

#[pymethods]
impl PyMujocoWrenches {
    #[new]
    fn new(
        wrenches: Vec<(usize, Bound<'_, PyDict>)>,
        xpos: Bound<'_, PyArray2<f64>>,
        xmat: Bound<'_, PyArray2<f64>>,
        xipos: Bound<'_, PyArray2<f64>>,
        xfrc_applied: Bound<'_, PyArray2<f64>>,
    ) -> PyResult<Self> {
        let nbody = xpos.shape()[0];
        let mut items = Vec::with_capacity(wrenches.len());
        for (id, d) in &wrenches {
            if *id >= nbody {
                return Err(PyValueError::new_err(format!(
                    "external wrench: body id {id} is not one of the {nbody} bodies"
                )));
            }
            items.push((*id, wrench_from_dict(d)?));
        }
        let inner = MujocoWrenches {
            items,
            xpos: body_view("xpos", &xpos, 3, nbody)?,
            xmat: body_view("xmat", &xmat, 9, nbody)?,
            xipos: body_view("xipos", &xipos, 3, nbody)?,
            xfrc: body_view("xfrc_applied", &xfrc_applied, 6, nbody)?,
        };
        Ok(PyMujocoWrenches { inner, _views: [xpos.unbind(), xmat.unbind(), xipos.unbind(), xfrc_applied.unbind()] })
    }

    fn __len__(&self) -> usize {
        self.inner.items.len()
    }

    /// apply(t): xfrc_applied at time t from the body poses of the last position stage.
    fn apply(&self, t: f64) {
        // SAFETY: the views kept by self address the live mjData.
        unsafe { self.inner.apply(t) }
    }
}

/// external_torques(robot, wrenches, q, t): τ_ext = Σ Jᵀ w(t) at q (N·m).
#[pyfunction]
pub fn external_torques(
    robot: &Bound<'_, PyAny>,
    wrenches: &Bound<'_, PyAny>,
    q: Vec<f64>,
    t: f64,
) -> PyResult<Vec<f64>> {
    let r = robot
        .cast::<crate::PyRobot>()
        .map_err(|_| PyValueError::new_err("robot must be a Robot"))?
        .borrow()
        .robot()
        .clone();
    if q.len() != r.dof() {
        return Err(PyValueError::new_err(format!("q must have {} entries, got {}", r.dof(), q.len())));
    }
    let mut load = ExternalLoad::new(&r, wrenches_from_list(wrenches)?).map_err(to_py)?;
    let mut out = vec![0.0; r.dof()];
    load.add_torques(&r, &q, t, &vec![0.0; r.dof()], &mut out);
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_external_wrenches, m)?)?;
    m.add_function(wrap_pyfunction!(external_torques, m)?)?;
    m.add_function(wrap_pyfunction!(check_wrench_profile, m)?)?;
    let table = PyDict::new(m.py());
    for &kind in ProfileKind::VALUES {
        table.set_item(kind.name(), kind.fields().to_vec())?;
    }
    m.add("WRENCH_PROFILE_FIELDS", table)?;
    m.add_class::<PyMujocoWrenches>()?;
    Ok(())
}
