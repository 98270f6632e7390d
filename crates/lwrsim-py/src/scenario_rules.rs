//! What a scenario's checks ask of the core: the allowed names of the analytic
//! plant's integrators and of the friction compensations, the IGM's defaults and
//! the ω → (Kp, Kv) rule of computed torque, each written once in lwrsim-core.

use lwrsim_core::control::{self, FrictionCompensation};
use lwrsim_core::igm::IgmOptions;
use lwrsim_core::plant::Integrator;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{vec_arg, Vec1};

/// Kp and Kv, one entry per joint each.
type Gains<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// gains_from_omega(omega, zeta) -> (kp, kv): Kp = ω², Kv = 2ζω, per joint
/// (no check: a gain that overflows is for the stability check to refuse).
#[pyfunction]
fn gains_from_omega<'py>(py: Python<'py>, omega: Vec1<'py>, zeta: Vec1<'py>) -> PyResult<Gains<'py>> {
    let n = omega.as_array().len();
    if zeta.as_array().len() != n {
        return Err(PyValueError::new_err(format!(
            "zeta must have as many entries as omega ({n}), got {}",
            zeta.as_array().len()
        )));
    }
    let (omega, zeta) = (vec_arg("omega", &omega, n)?, vec_arg("zeta", &zeta, n)?);
    let (kp, kv) = control::gains_from_omega(&omega, &zeta);
    Ok((PyArray1::from_vec(py, kp), PyArray1::from_vec(py, kv)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ANALYTIC_INTEGRATORS", Integrator::ALL.map(|i| i.as_str()).to_vec())?;
    m.add("FRICTION_COMPENSATIONS", FrictionCompensation::ALL.map(|f| f.as_str()).to_vec())?;
    let igm = IgmOptions::default();
    let d = PyDict::new(py);
    d.set_item("tolerance", igm.tol_p)?;
    d.set_item("damping", igm.damping)?;
    d.set_item("sigma_threshold", igm.sigma_threshold)?;
    m.add("IGM_DEFAULTS", d)?;
    m.add_function(wrap_pyfunction!(gains_from_omega, m)?)?;
    Ok(())
}
