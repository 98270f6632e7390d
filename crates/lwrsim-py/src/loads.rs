//! External wrenches from Python: dicts → the core's ExternalWrench
//! (python/lwrsim/loads.py makes them from a scenario), given to the analytic
//! plant, and the same wrenches applied through MuJoCo's xfrc_applied by the
//! native MuJoCo plant.

use lwrsim_core::load::{Body, ExternalLoad, ExternalWrench, Profile};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::analytic_plant::PyAnalyticPlant;

fn v3(d: &Bound<'_, PyDict>, k: &str) -> PyResult<[f64; 3]> {
    match d.get_item(k)? {
        None => Ok([0.0; 3]),
        Some(v) => {
            let v: Vec<f64> = v.extract()?;
            v.try_into().map_err(|_| PyValueError::new_err(format!("external wrench: {k} must have 3 numbers")))
        }
    }
}

fn num(d: &Bound<'_, PyDict>, k: &str) -> PyResult<f64> {
    d.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("external wrench: {k} is missing")))?.extract()
}

/// One wrench dict: body ("tool" or a 0-based link index), point, force, moment,
/// profile ("constant", "step" with t_start, "ramp" with t_start and t_end,
/// "table" with times and scale).
pub(crate) fn wrench_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ExternalWrench> {
    let body = match d.get_item("body")? {
        None => Body::Tool,
        Some(b) if b.extract::<String>().is_ok_and(|s| s == "tool") => Body::Tool,
        Some(b) => Body::Link(b.extract::<usize>().map_err(|_| {
            PyValueError::new_err(format!("external wrench: body must be \"tool\" or a 0-based link index, got {b}"))
        })?),
    };
    let kind: String = d.get_item("profile")?.map(|p| p.extract()).transpose()?.unwrap_or_else(|| "constant".into());
    let profile = match kind.as_str() {
        "constant" => Profile::Constant,
        "step" => Profile::Step { t0: num(d, "t_start")? },
        "ramp" => Profile::Ramp { t0: num(d, "t_start")?, t1: num(d, "t_end")? },
        "table" => Profile::Table {
            times: d.get_item("times")?.map(|v| v.extract()).transpose()?.unwrap_or_default(),
            scale: d.get_item("scale")?.map(|v| v.extract()).transpose()?.unwrap_or_default(),
        },
        other => return Err(PyValueError::new_err(format!("external wrench: unknown profile {other:?}"))),
    };
    Ok(ExternalWrench { body, point: v3(d, "point")?, force: v3(d, "force")?, moment: v3(d, "moment")?, profile })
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
    let load = if list.is_empty() {
        None
    } else {
        Some(ExternalLoad::new(plant.inner.robot(), list).map_err(PyValueError::new_err)?)
    };
    plant.inner.set_external(load);
    Ok(())
}

/// The wrenches of a MuJoCo plant: each on a body (its MuJoCo id), at a point in
/// the body's frame, written into xfrc_applied (force and moment at the body's
/// centre of mass, world frame) before every MuJoCo step.
pub(crate) struct MujocoWrenches {
    items: Vec<(usize, ExternalWrench)>,
    xpos: *const f64,
    xmat: *const f64,
    xipos: *const f64,
    xfrc: *mut f64,
}

fn flat_view(data: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<*mut f64> {
    let a = data.getattr(name)?;
    let flat = a.call_method0("ravel")?;
    let flat = flat.cast::<PyArray1<f64>>().map_err(|_| PyValueError::new_err(format!("{name}: not float64")))?;
    if flat.len() != len
        || !flat.is_c_contiguous()
        || !a.getattr("flags")?.getattr("c_contiguous")?.extract::<bool>()?
    {
        return Err(PyValueError::new_err(format!("{name}: expected a contiguous array of {len} floats")));
    }
    Ok(flat.data())
}

impl MujocoWrenches {
    /// From the Python MujocoPlant's `_wrench_items` (list of (body id, wrench dict)); None when empty.
    pub(crate) fn from_owner(owner: &Bound<'_, PyAny>) -> PyResult<Option<Self>> {
        let Ok(items) = owner.getattr("_wrench_items") else { return Ok(None) };
        let mut out = Vec::new();
        for item in items.try_iter()? {
            let (id, d): (usize, Bound<'_, PyDict>) = item?.extract()?;
            out.push((id, wrench_from_dict(&d)?));
        }
        if out.is_empty() {
            return Ok(None);
        }
        let nbody: usize = owner.getattr("model")?.getattr("nbody")?.extract()?;
        let data = owner.getattr("data")?;
        Ok(Some(MujocoWrenches {
            items: out,
            xpos: flat_view(&data, "xpos", 3 * nbody)?,
            xmat: flat_view(&data, "xmat", 9 * nbody)?,
            xipos: flat_view(&data, "xipos", 3 * nbody)?,
            xfrc: flat_view(&data, "xfrc_applied", 6 * nbody)?,
        }))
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
            let s = w.profile.at(t);
            let (xpos, xmat, xipos) = (self.xpos.add(3 * b), self.xmat.add(9 * b), self.xipos.add(3 * b));
            let frc = std::slice::from_raw_parts_mut(self.xfrc.add(6 * b), 6);
            let mut p = [0.0; 3];
            for (r, pr) in p.iter_mut().enumerate() {
                *pr = *xpos.add(r) + (0..3).map(|c| *xmat.add(3 * r + c) * w.point[c]).sum::<f64>();
            }
            let d = [p[0] - *xipos, p[1] - *xipos.add(1), p[2] - *xipos.add(2)];
            let f = [w.force[0] * s, w.force[1] * s, w.force[2] * s];
            let cross = [d[1] * f[2] - d[2] * f[1], d[2] * f[0] - d[0] * f[2], d[0] * f[1] - d[1] * f[0]];
            for k in 0..3 {
                frc[k] += f[k];
                frc[3 + k] += w.moment[k] * s + cross[k];
            }
        }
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
    let mut load = ExternalLoad::new(&r, wrenches_from_list(wrenches)?).map_err(PyValueError::new_err)?;
    let mut out = vec![0.0; r.dof()];
    load.add_torques(&r, &q, t, &vec![0.0; r.dof()], &mut out);
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_external_wrenches, m)?)?;
    m.add_function(wrap_pyfunction!(external_torques, m)?)?;
    Ok(())
}
