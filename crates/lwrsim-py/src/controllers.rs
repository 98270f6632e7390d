//! Bindings of the Rust controllers: `Pid` and `ComputedTorque`.

use crate::errors::to_py;
use lwrsim_core::control::{self, ComputedTorque, FrictionCompensation, Pid};
use lwrsim_core::defaults;
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::convert::{per_joint, robot_of, vec_of};
use crate::real::Vec1;

/// Pid(kp, ki, kd, fc=50.0, i_max=None, gravity_model=None): per-joint gains; fc
/// the cutoff (Hz) of the derivative filter on q_d; i_max the clamp of the
/// integral (rad·s, None: no clamp); gravity_model a Robot whose G(q) is added.
#[pyclass(name = "Pid", module = "lwrsim._core")]
pub struct PyPid {
    pub(crate) inner: Pid,
    model: Option<Py<PyAny>>,
}

#[pymethods]
impl PyPid {
    #[new]
    #[pyo3(signature = (kp, ki, kd, fc=defaults::PID_FC, i_max=None, gravity_model=None))]
    fn new(
        kp: Vec1<'_>,
        ki: Vec1<'_>,
        kd: Vec1<'_>,
        fc: f64,
        i_max: Option<Vec1<'_>>,
        gravity_model: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let i_max = i_max.map(|x| vec_of(&x));
        let model = gravity_model.map(|m| robot_of(m, "gravity_model")).transpose()?;
        let inner = Pid::new(&vec_of(&kp), &vec_of(&ki), &vec_of(&kd), fc, i_max.as_deref(), model).map_err(to_py)?;
        Ok(PyPid { inner, model: gravity_model.map(|m| m.clone().unbind()) })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().0)
    }

    #[getter]
    fn ki<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().1)
    }

    #[getter]
    fn kd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().2)
    }

    #[getter]
    fn fc(&self) -> f64 {
        self.inner.gains().3
    }

    #[getter]
    fn i_max<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.gains().4.map(|x| PyArray1::from_slice(py, x))
    }

    /// The gravity model given at construction (None without one).
    #[getter]
    fn gravity_model(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.model.as_ref().map(|m| m.clone_ref(py))
    }

    fn __repr__(&self) -> String {
        let (_, _, _, fc, i_max) = self.inner.gains();
        format!(
            "Pid(dof={}, fc={fc} Hz, i_max={}, gravity_model={})",
            self.inner.dof(),
            if i_max.is_some() { "set" } else { "None" },
            if self.model.is_some() { "set" } else { "None" }
        )
    }
}

/// ComputedTorque(model, kp, kv, friction="model"): τ = Â(q) w + Ĥ(q, q̇) with
/// w = q̈_d + Kv ė + Kp e, the model a Robot (the controller's own copy).
/// friction: "model" (Ĥ on the measured q̇), "desired" (friction terms on q̇_d),
/// "none" (no friction compensation).
#[pyclass(name = "ComputedTorque", module = "lwrsim._core")]
pub struct PyComputedTorque {
    pub(crate) inner: ComputedTorque,
    model: Py<PyAny>,
}

#[pymethods]
impl PyComputedTorque {
    #[new]
    #[pyo3(signature = (model, kp, kv, friction="model"))]
    fn new(model: &Bound<'_, PyAny>, kp: Vec1<'_>, kv: Vec1<'_>, friction: &str) -> PyResult<Self> {
        let robot = robot_of(model, "model")?;
        let f = FrictionCompensation::parse(friction).map_err(to_py)?;
        let inner = ComputedTorque::new(robot, &vec_of(&kp), &vec_of(&kv), f).map_err(to_py)?;
        Ok(PyComputedTorque { inner, model: model.clone().unbind() })
    }

    /// ComputedTorque.from_omega(model, omega, zeta=1.0, friction="model"):
    /// Kp = ω², Kv = 2ζω (scalars or per-joint arrays).
    #[staticmethod]
    #[pyo3(signature = (model, omega, zeta=None, friction="model"))]
    fn from_omega(
        model: &Bound<'_, PyAny>,
        omega: &Bound<'_, PyAny>,
        zeta: Option<&Bound<'_, PyAny>>,
        friction: &str,
    ) -> PyResult<Self> {
        let robot = robot_of(model, "model")?;
        let n = robot.dof();
        let spread = |name: &str, x: Option<&Bound<'_, PyAny>>, default: f64| -> PyResult<Vec<f64>> {
            match x {
                None => Ok(vec![default; n]),
                Some(x) => match x.extract::<f64>() {
                    Ok(v) => Ok(vec![v; n]),
                    Err(_) => {
                        let a: Vec1<'_> = x.extract()?;
                        per_joint(name, &a, Some(n))
                    }
                },
            }
        };
        let omega = spread("omega", Some(omega), 0.0)?;
        let zeta = spread("zeta", zeta, defaults::ZETA)?;
        let f = FrictionCompensation::parse(friction).map_err(to_py)?;
        let inner = ComputedTorque::with_omega(robot, &omega, &zeta, f).map_err(to_py)?;
        Ok(PyComputedTorque { inner, model: model.clone().unbind() })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn friction(&self) -> &'static str {
        self.inner.friction().as_str()
    }

    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().0)
    }

    #[getter]
    fn kv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gains().1)
    }

    /// The model given at construction (the Robot object).
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<PyAny> {
        self.model.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "ComputedTorque(model={:?}, dof={}, friction={:?})",
            self.inner.model().name,
            self.inner.dof(),
            self.inner.friction().as_str()
        )
    }
}

/// (Kp, Kv) per joint, as numpy arrays.
type Gains<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// gains_from_omega(omega, zeta) -> (kp, kv): Kp = ω², Kv = 2ζω per joint, the core's rule.
#[pyfunction]
pub fn gains_from_omega<'py>(py: Python<'py>, omega: Vec1<'py>, zeta: Vec1<'py>) -> PyResult<Gains<'py>> {
    let omega = vec_of(&omega);
    let zeta = per_joint("zeta", &zeta, Some(omega.len()))?;
    let (kp, kv) = lwrsim_core::control::gains_from_omega(&omega, &zeta);
    Ok((PyArray1::from_vec(py, kp), PyArray1::from_vec(py, kv)))
}

/// check_gains(name, values, positive=False): the core's rule for a controller's
/// gains (finite and >= 0, or > 0 where positive); raises ControlError naming the joint.
#[pyfunction]
#[pyo3(signature = (name, values, positive=false))]
pub fn check_gains(name: &str, values: Vec1<'_>, positive: bool) -> PyResult<()> {
    let v = vec_of(&values);
    control::check_gains(name, &v, v.len(), positive).map_err(to_py)
}

/// hold_gain(plant, integrator, substeps): how far one period's held acceleration
/// moves the position, in units of ts², for the plant's own step
/// (lwrsim_core::stability::hold_gain): plant "analytic" or "mujoco".
#[pyfunction]
pub fn hold_gain(plant: &str, integrator: &str, substeps: usize) -> f64 {
    lwrsim_core::stability::hold_gain(plant == "analytic", integrator.eq_ignore_ascii_case("rk4"), substeps)
}

/// ctc_spectral_radius(kp, kv, ts, delay, hold=0.5): the spectral radius of one
/// joint's sampled computed-torque error loop (below 1: stable).
#[pyfunction]
#[pyo3(signature = (kp, kv, ts, delay, hold=0.5))]
pub fn ctc_spectral_radius(kp: f64, kv: f64, ts: f64, delay: usize, hold: f64) -> f64 {
    lwrsim_core::stability::ctc_spectral_radius(kp, kv, ts, delay, hold)
}

/// pid_spectral_radius(kp, ki, kd, inertia, ts, delay, hold=0.5): the spectral
/// radius of one joint's sampled loop under the discrete PID (below 1: stable).
#[pyfunction]
#[pyo3(signature = (kp, ki, kd, inertia, ts, delay, hold=0.5))]
#[allow(clippy::too_many_arguments)]
pub fn pid_spectral_radius(kp: f64, ki: f64, kd: f64, inertia: f64, ts: f64, delay: usize, hold: f64) -> f64 {
    lwrsim_core::stability::pid_spectral_radius(kp, ki, kd, inertia, ts, delay, hold)
}

/// ctc_refusal(kp, kv, ts, delay, hold=0.5): the core's refusal of computed-torque
/// gains the sampled loop cannot hold (lwrsim_core::stability::ctc_refusal), None
/// when every joint's loop is stable.
#[pyfunction]
#[pyo3(signature = (kp, kv, ts, delay, hold=0.5))]
pub fn ctc_refusal(kp: Vec1<'_>, kv: Vec1<'_>, ts: f64, delay: usize, hold: f64) -> Option<String> {
    lwrsim_core::stability::ctc_refusal(&vec_of(&kp), &vec_of(&kv), ts, delay, hold)
}

/// pid_refusal(joint_names, kp, ki, kd, inertia_min, inertia_max, ts, delay, hold=0.5):
/// the core's refusal of PID gains on the inertias each joint sees
/// (lwrsim_core::stability::pid_refusal), None when every joint's loop is stable.
#[pyfunction]
#[pyo3(signature = (joint_names, kp, ki, kd, inertia_min, inertia_max, ts, delay, hold=0.5))]
#[allow(clippy::too_many_arguments)]
pub fn pid_refusal(
    joint_names: Vec<String>,
    kp: Vec1<'_>,
    ki: Vec1<'_>,
    kd: Vec1<'_>,
    inertia_min: Vec1<'_>,
    inertia_max: Vec1<'_>,
    ts: f64,
    delay: usize,
    hold: f64,
) -> Option<String> {
    let names: Vec<&str> = joint_names.iter().map(String::as_str).collect();
    let range: Vec<[f64; 2]> =
        vec_of(&inertia_min).into_iter().zip(vec_of(&inertia_max)).map(|(a, b)| [a, b]).collect();
    lwrsim_core::stability::pid_refusal(&names, &vec_of(&kp), &vec_of(&ki), &vec_of(&kd), &range, ts, delay, hold)
}
