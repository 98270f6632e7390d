//! The robot model's rules for Python: the parameter count per joint, the MDH
//! transform, the rigid-transform check and the inertia about the centre of mass,
//! each written once in lwrsim-core (docs/model.md §2, §5).

use lwrsim_core::robot::{self, LinkParameters, PARAMS_PER_JOINT};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{mat3_out, mat4_out, vec_arg, Vec1};

/// Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r): frame j relative to frame j-1 (4 × 4).
#[pyfunction]
fn mdh_transform(py: Python<'_>, alpha: f64, d: f64, theta: f64, r: f64) -> Bound<'_, PyArray2<f64>> {
    mat4_out(py, &robot::mdh_transform(alpha, d, theta, r))
}

/// A centre of mass (3) and an inertia about it (3 × 3).
type MassDistribution<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// (c, I_c) of one joint's 17 standard parameters: the centre of mass MS / M and
/// the inertia about it, frame j (NaN where M = 0).
#[pyfunction]
fn inertia_at_com<'py>(py: Python<'py>, chi: Vec1<'py>) -> PyResult<MassDistribution<'py>> {
    if chi.as_array().len() != PARAMS_PER_JOINT {
        return Err(PyValueError::new_err(format!(
            "chi must have {PARAMS_PER_JOINT} entries (one joint's standard parameters), got {}",
            chi.as_array().len()
        )));
    }
    let chi = vec_arg("chi", &chi, PARAMS_PER_JOINT)?;
    let (c, i_c) = LinkParameters::from_array(&chi).inertia_at_com();
    Ok((Array1::from(vec![c.x, c.y, c.z]).into_pyarray(py), mat3_out(py, &i_c)))
}

fn one_link(chi: &Vec1<'_>) -> PyResult<LinkParameters> {
    if chi.as_array().len() != PARAMS_PER_JOINT {
        return Err(PyValueError::new_err(format!(
            "chi must have {PARAMS_PER_JOINT} entries (one joint's standard parameters), got {}",
            chi.as_array().len()
        )));
    }
    Ok(LinkParameters::from_array(&vec_arg("chi", chi, PARAMS_PER_JOINT)?))
}

/// Why one joint's 17 standard parameters are not those of a rigid body (mass > 0,
/// the inertia about the centre of mass positive definite and within the triangle
/// inequality, by the margin CONSISTENCY_RTOL), or None: the core's one rule.
#[pyfunction]
fn inertial_problem(chi: Vec1<'_>) -> PyResult<Option<String>> {
    Ok(one_link(&chi)?.inertial_problem().map(|(_, why)| why))
}

/// Why one joint's 17 standard parameters are not those of a physical link and
/// drive: the inertial problem, a negative drive inertia or friction coefficient,
/// or a magnitude beyond ROBOT_BOUNDS, as (parameter name, reason); or None.
#[pyfunction]
fn physical_problem(chi: Vec1<'_>) -> PyResult<Option<(&'static str, String)>> {
    Ok(one_link(&chi)?.physical_problem())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PARAMS_PER_JOINT", PARAMS_PER_JOINT)?;
    m.add("CONSISTENCY_RTOL", robot::CONSISTENCY_RTOL)?;
    let bounds = pyo3::types::PyDict::new(m.py());
    bounds.set_item("length", robot::bounds::LENGTH)?;
    bounds.set_item("mass", (robot::bounds::MASS_MIN, robot::bounds::MASS_MAX))?;
    bounds.set_item("inertia", robot::bounds::INERTIA)?;
    bounds.set_item("friction", robot::bounds::FRICTION)?;
    bounds.set_item("gravity", robot::bounds::GRAVITY)?;
    m.add("ROBOT_BOUNDS", bounds)?;
    m.add_function(wrap_pyfunction!(inertial_problem, m)?)?;
    m.add_function(wrap_pyfunction!(physical_problem, m)?)?;
    m.add_function(wrap_pyfunction!(mdh_transform, m)?)?;
    m.add_function(wrap_pyfunction!(inertia_at_com, m)?)?;
    Ok(())
}
