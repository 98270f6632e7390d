//! Bindings of the IGM, the Cartesian trajectories and the Cartesian reference.

use lwrsim_core::cartesian::{
    approach_limits, cartesian_limits, first_out_of_reach as core_first_out_of_reach, CartesianReference,
    CartesianState, CartesianTrajectory, OrientationMode,
};
use lwrsim_core::igm::{self as core_igm, Igm, IgmError as CoreIgmError, IgmFailure, IgmOptions, Objective};
use lwrsim_core::kinematics::bryant_to_rotation;
use lwrsim_core::names::Named;
use lwrsim_core::robot::transform;
use lwrsim_core::Error;
use nalgebra::{Matrix4, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;
use crate::{check_finite, vec_arg, Mat2, PyRobot, Vec1};

/// (q_d, q̇_d, q̈_d) of one sample, as numpy arrays.
type JointSample<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A target given as a 4 × 4 transform or as X = (x, y, z, θ1, θ2, θ3).
/// Also returns X when given as X, so that messages quote the pose as given.
fn target_arg(obj: &Bound<'_, PyAny>) -> PyResult<(Matrix4<f64>, Option<[f64; 6]>)> {
    let bad = || PyValueError::new_err("target must be a 4x4 transform or 6 values (x, y, z, theta1, theta2, theta3)");
    if let Ok(m) = obj.extract::<Mat2<'_>>() {
        let v = m.as_array();
        if v.shape() != [4, 4] {
            return Err(bad());
        }
        let t = Matrix4::from_fn(|i, j| v[[i, j]]);
        check_finite("target", t.as_slice())?;
        if let Some(problem) = lwrsim_core::robot::rigid_transform_problem(&t) {
            return Err(to_py(Error::Config(format!("target transform {problem}"))));
        }
        return Ok((t, None));
    }
    let v = obj.extract::<Vec1<'_>>().map_err(|_| bad())?;
    let x = vec_arg("target", &v, 6).map_err(|e| if v.as_array().len() != 6 { bad() } else { e })?;
    let x = [x[0], x[1], x[2], x[3], x[4], x[5]];
    Ok((pose_transform(&x), Some(x)))
}

fn pose_transform(x: &[f64; 6]) -> Matrix4<f64> {
    transform(&bryant_to_rotation(&[x[3], x[4], x[5]]), &Vector3::new(x[0], x[1], x[2]))
}

/// The IGM settings: each one given, else the core's default (`IgmOptions::default()`,
/// exported as `IGM_DEFAULTS`).
#[allow(clippy::too_many_arguments)]
fn options(
    tol_p: Option<f64>,
    tol_o: Option<f64>,
    max_iter: Option<usize>,
    damping: Option<f64>,
    sigma_threshold: Option<f64>,
    null_gain: Option<f64>,
    objective: Option<&str>,
    restarts: Option<usize>,
) -> PyResult<IgmOptions> {
    let d = IgmOptions::default();
    let o = IgmOptions {
        tol_p: tol_p.unwrap_or(d.tol_p),
        tol_o: tol_o.unwrap_or(d.tol_o),
        max_iter: max_iter.unwrap_or(d.max_iter),
        damping: damping.unwrap_or(d.damping),
        sigma_threshold: sigma_threshold.unwrap_or(d.sigma_threshold),
        null_gain: null_gain.unwrap_or(d.null_gain),
        objective: objective
            .map(Objective::from_name)
            .transpose()
            .map_err(|m| to_py(Error::Config(m)))?
            .unwrap_or(d.objective),
        restarts: restarts.unwrap_or(d.restarts),
        ..d
    };
    o.check().map_err(to_py)?;
    Ok(o)
}

/// The defaults of the IGM settings, for Python (`_core.IGM_DEFAULTS`).
fn igm_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let o = IgmOptions::default();
    let d = PyDict::new(py);
    d.set_item("tol_p", o.tol_p)?;
    d.set_item("tol_o", o.tol_o)?;
    d.set_item("max_iter", o.max_iter)?;
    d.set_item("damping", o.damping)?;
    d.set_item("sigma_threshold", o.sigma_threshold)?;
    d.set_item("null_gain", o.null_gain)?;
    d.set_item("objective", o.objective.name())?;
    d.set_item("restarts", o.restarts)?;
    Ok(d)
}

/// igm(robot, target, q_seed, ...) -> (q, report dict). Raises IgmError. A setting
/// left None takes its default (`IGM_DEFAULTS`).
#[pyfunction]
#[pyo3(signature = (robot, target, q_seed, tol_p=None, tol_o=None, max_iter=None, damping=None,
                    sigma_threshold=None, null_gain=None, objective=None, restarts=None))]
#[allow(clippy::too_many_arguments)]
fn igm<'py>(
    py: Python<'py>,
    robot: PyRef<'py, PyRobot>,
    target: &Bound<'py, PyAny>,
    q_seed: Vec1<'py>,
    tol_p: Option<f64>,
    tol_o: Option<f64>,
    max_iter: Option<usize>,
    damping: Option<f64>,
    sigma_threshold: Option<f64>,
    null_gain: Option<f64>,
    objective: Option<&str>,
    restarts: Option<usize>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
    let r = robot.robot();
    let n = r.dof();
    let seed = vec_arg("q_seed", &q_seed, n)?;
    let (t, as_given) = target_arg(target)?;
    let opts = options(tol_p, tol_o, max_iter, damping, sigma_threshold, null_gain, objective, restarts)?;
    let mut solver = Igm::new(r);
    let mut q = vec![0.0; n];
    let rep = solver.solve(r, &t, &seed, &opts, &mut q).map_err(|mut e| {
        if let Some(x) = as_given {
            e.target = x;
        }
        to_py(e.into())
    })?;
    let d = PyDict::new(py);
    d.set_item("success", true)?;
    d.set_item("reason", "converged")?;
    d.set_item("iterations", rep.iterations)?;
    d.set_item("restarts", rep.restarts)?;
    d.set_item("residual_p", rep.residual_p)?;
    d.set_item("residual_o", rep.residual_o)?;
    d.set_item("sigma_min", rep.sigma_min)?;
    Ok((PyArray1::from_vec(py, q), d))
}

/// reach(robot) -> (centre (3), radius): a ball holding every reachable tool position.
#[pyfunction]
fn reach<'py>(py: Python<'py>, robot: PyRef<'py, PyRobot>) -> (Bound<'py, PyArray1<f64>>, f64) {
    let (c, r) = core_igm::reach(robot.robot());
    (PyArray1::from_slice(py, c.as_slice()), r)
}

/// first_out_of_reach(robot, positions (m x 3)) -> (index, distance, reach) or None:
/// the first position out of the robot's reach (the IGM's reach check), its index
/// from 0, its distance from the reach centre and the reach (m).
#[pyfunction]
fn first_out_of_reach(robot: PyRef<'_, PyRobot>, positions: Mat2<'_>) -> PyResult<Option<(usize, f64, f64)>> {
    let p = positions.as_array();
    if p.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("positions must be an array of shape (m, 3), got {:?}", p.shape())));
    }
    let rows: Vec<[f64; 3]> = p.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    check_finite("positions", rows.as_flattened())?;
    let igm = Igm::new(robot.robot());
    match core_first_out_of_reach(&igm, &rows) {
        None => Ok(None),
        Some((index, CoreIgmError { failure: IgmFailure::OutOfReach { distance, reach }, .. })) => {
            Ok(Some((index, distance, reach)))
        }
        Some((_, e)) => Err(to_py(e.into())),
    }
}

/// kv/ka as the core takes them (`cartesian_limits`: 6 values, or 4 in geodesic mode).
fn limits6(name: &str, x: &Vec1<'_>, mode: OrientationMode) -> PyResult<[f64; 6]> {
    let v: Vec<f64> = x.as_array().iter().copied().collect();
    check_finite(name, &v)?;
    cartesian_limits(name, &v, mode).map_err(to_py)
}

/// Multi-point Cartesian degree-5 motion through rest.
/// CartesianTrajectory(poses (m x 6: x, y, z, θ1, θ2, θ3), kv, ka, dwell=0, orientation="bryant"|"geodesic")
#[pyclass(name = "CartesianTrajectory", module = "lwrsim._core")]
#[derive(Clone)]
pub struct PyCartesianTrajectory {
    pub(crate) inner: CartesianTrajectory,
}

fn state_dict<'py>(py: Python<'py>, s: &CartesianState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x", PyArray1::from_slice(py, &s.pose()))?;
    d.set_item("p", PyArray1::from_slice(py, s.p.as_slice()))?;
    d.set_item("v", PyArray1::from_slice(py, s.v.as_slice()))?;
    d.set_item("a", PyArray1::from_slice(py, s.a.as_slice()))?;
    d.set_item("w", PyArray1::from_slice(py, s.w.as_slice()))?;
    d.set_item("wd", PyArray1::from_slice(py, s.wd.as_slice()))?;
    d.set_item("rotation", Array2::from_shape_fn((3, 3), |(i, j)| s.r[(i, j)]).into_pyarray(py))?;
    Ok(d)
}

fn times_arg(ts: &Vec1<'_>) -> PyResult<Vec<f64>> {
    let t: Vec<f64> = ts.as_array().iter().copied().collect();
    check_finite("ts", &t)?;
    if let Some(k) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(PyValueError::new_err(format!("ts must be non-decreasing: ts[{}] < ts[{k}]", k + 1)));
    }
    Ok(t)
}

#[pymethods]
impl PyCartesianTrajectory {
    #[new]
    #[pyo3(signature = (poses, kv, ka, dwell=0.0, orientation="bryant"))]
    fn new(poses: Mat2<'_>, kv: Vec1<'_>, ka: Vec1<'_>, dwell: f64, orientation: &str) -> PyResult<Self> {
        let mode = OrientationMode::from_name(orientation).map_err(|m| to_py(Error::Trajectory(m)))?;
        let p = poses.as_array();
        if p.shape()[1] != 6 {
            return Err(PyValueError::new_err(format!(
                "poses must be an array of shape (m, 6): x, y, z, theta1, theta2, theta3; got {:?}",
                p.shape()
            )));
        }
        let w: Vec<[f64; 6]> = p.rows().into_iter().map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]]).collect();
        let (kv, ka) = (limits6("kv", &kv, mode)?, limits6("ka", &ka, mode)?);
        let inner = CartesianTrajectory::new(&w, &kv, &ka, dwell, mode).map_err(to_py)?;
        Ok(PyCartesianTrajectory { inner })
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// Start time and duration of each segment, (m-1) x 2.
    fn segment_times<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        let v: Vec<(f64, f64)> = self.inner.segment_times().collect();
        Array2::from_shape_fn((v.len(), 2), |(i, j)| if j == 0 { v[i].0 } else { v[i].1 }).into_pyarray(py)
    }

    /// Desired motion at t: dict x (6), p, v, a, w, wd (3, world frame), rotation (3x3).
    fn evaluate<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyDict>> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t must be finite, got {t}")));
        }
        state_dict(py, &self.inner.evaluate(t))
    }

    /// The motion at every time of ts: dict t, x (N x 6), p, v, a, w, wd (N x 3), rotation (N x 3 x 3).
    fn sample<'py>(&self, py: Python<'py>, ts: Vec1<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t: Vec<f64> = ts.as_array().iter().copied().collect();
        check_finite("ts", &t)?;
        cartesian_arrays(py, &t, &self.inner.sample_at(&t))
    }
}

fn cartesian_arrays<'py>(py: Python<'py>, t: &[f64], s: &[CartesianState]) -> PyResult<Bound<'py, PyDict>> {
    let n = s.len();
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_slice(py, t))?;
    d.set_item("x", Array2::from_shape_fn((n, 6), |(i, j)| s[i].pose()[j]).into_pyarray(py))?;
    let v3 = |f: &dyn Fn(&CartesianState) -> Vector3<f64>| Array2::from_shape_fn((n, 3), |(i, j)| f(&s[i])[j]);
    d.set_item("p", v3(&|s| s.p).into_pyarray(py))?;
    d.set_item("v", v3(&|s| s.v).into_pyarray(py))?;
    d.set_item("a", v3(&|s| s.a).into_pyarray(py))?;
    d.set_item("w", v3(&|s| s.w).into_pyarray(py))?;
    d.set_item("wd", v3(&|s| s.wd).into_pyarray(py))?;
    d.set_item("rotation", Array3::from_shape_fn((n, 3, 3), |(i, j, k)| s[i].r[(j, k)]).into_pyarray(py))?;
    Ok(d)
}

/// Joint reference of a Cartesian motion: q_d = IGM(X_d) warm-started along the
/// path, q̇_d = J#[ṗ; ω], q̈_d = J#([p̈; ω̇] - J̇q̇_d); optionally preceded by a
/// joint-space degree-5 move from q_from (kv_joint, ka_joint, then approach_dwell s).
/// Every pose is checked against the reach when built (IgmError otherwise).
#[pyclass(name = "CartesianReference", module = "lwrsim._core")]
#[derive(Clone)]
pub struct PyCartesianReference {
    pub(crate) inner: CartesianReference,
}

#[pymethods]
impl PyCartesianReference {
    #[new]
    #[pyo3(signature = (robot, trajectory, q_seed, q_from=None, kv_joint=None, ka_joint=None, approach_dwell=0.0,
                        tol_p=None, tol_o=None, max_iter=None, damping=None, sigma_threshold=None,
                        null_gain=None, objective=None))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        robot: PyRef<'py, PyRobot>,
        trajectory: PyRef<'py, PyCartesianTrajectory>,
        q_seed: Vec1<'py>,
        q_from: Option<Vec1<'py>>,
        kv_joint: Option<Vec1<'py>>,
        ka_joint: Option<Vec1<'py>>,
        approach_dwell: f64,
        tol_p: Option<f64>,
        tol_o: Option<f64>,
        max_iter: Option<usize>,
        damping: Option<f64>,
        sigma_threshold: Option<f64>,
        null_gain: Option<f64>,
        objective: Option<&str>,
    ) -> PyResult<Self> {
        let r = robot.robot();
        let n = r.dof();
        let seed = vec_arg("q_seed", &q_seed, n)?;
        let opts = options(tol_p, tol_o, max_iter, damping, sigma_threshold, null_gain, objective, None)?;
        // Refuses unreachable poses (the IgmError of the first) before any solve.
        let mut inner = CartesianReference::new(r, trajectory.inner.clone(), &seed, opts).map_err(to_py)?;
        if let Some(qf) = q_from {
            let qf = vec_arg("q_from", &qf, n)?;
            let given =
                |name: &str, v: Option<Vec1<'py>>| v.map(|v| vec_arg(name, &v, n).map(|v| v.into_owned())).transpose();
            let (kv, ka) =
                approach_limits(r, given("kv_joint", kv_joint)?, given("ka_joint", ka_joint)?).map_err(to_py)?;
            inner = inner.with_joint_approach(&qf, &kv, &ka, approach_dwell).map_err(to_py)?;
        }
        Ok(PyCartesianReference { inner })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// Time at which the Cartesian part starts (after the joint approach).
    #[getter]
    fn cartesian_start(&self) -> f64 {
        self.inner.cartesian_start()
    }

    /// Joint configuration at the start of the Cartesian part.
    #[getter]
    fn q_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.q_start())
    }

    #[getter]
    fn trajectory(&self) -> PyCartesianTrajectory {
        PyCartesianTrajectory { inner: self.inner.trajectory().clone() }
    }

    /// (q_d, q̇_d, q̈_d) at t; meant for increasing t (warm start from the last call).
    fn evaluate<'py>(&mut self, py: Python<'py>, t: f64) -> PyResult<JointSample<'py>> {
        let n = self.inner.dof();
        let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.inner.sample(t, &mut q, &mut qd, &mut qdd).map_err(to_py)?;
        Ok((PyArray1::from_vec(py, q), PyArray1::from_vec(py, qd), PyArray1::from_vec(py, qdd)))
    }

    /// The reference at every time of ts (non-decreasing, from the start: each
    /// solve is warm-started from the previous sample), on a fresh copy:
    /// dict t, x (N x 6, X_d), q, qd, qdd (N x n). Raises IgmError naming the time.
    fn sample<'py>(&self, py: Python<'py>, ts: Vec1<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = times_arg(&ts)?;
        let mut r = self.inner.clone();
        let (s, x) = py.detach(move || r.sample_at(&t)).map_err(to_py)?;
        let (m, n) = (s.rows, s.n);
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, s.t))?;
        d.set_item("x", Array2::from_shape_vec((m, 6), x).expect("shape").into_pyarray(py))?;
        for (name, v) in [("q", s.q), ("qd", s.qd), ("qdd", s.qdd)] {
            d.set_item(name, Array2::from_shape_vec((m, n), v).expect("shape").into_pyarray(py))?;
        }
        Ok(d)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("IGM_DEFAULTS", igm_defaults(m.py())?)?;
    m.add_function(wrap_pyfunction!(igm, m)?)?;
    m.add_function(wrap_pyfunction!(reach, m)?)?;
    m.add_function(wrap_pyfunction!(first_out_of_reach, m)?)?;
    m.add_class::<PyCartesianTrajectory>()?;
    m.add_class::<PyCartesianReference>()?;
    Ok(())
}
