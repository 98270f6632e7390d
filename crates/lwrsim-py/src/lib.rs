//! Python bindings of lwrsim-core: `lwrsim._core`.
//!
//! Thin by design: argument checks (lengths, finiteness) with messages naming the
//! argument, conversion to and from numpy arrays, and the GIL released for the
//! batch forms. All modelling lives in lwrsim-core.

use std::borrow::Cow;

mod adapters;
mod analytic_plant;
mod batch;
mod cartesian;
mod controllers;
mod convert;
mod csv;
mod errors;
mod figures;
mod limits;
mod loads;
mod model;
mod mujoco_engine;
mod mujoco_plant;
mod pycontroller;
mod real;
mod sensors;
mod simulate;
mod trajectory;

use lwrsim_core::dynamics::{self, Data, Side, Wrench};
use lwrsim_core::kinematics;
use lwrsim_core::names::Named;
use lwrsim_core::robot::{Joint, JointType, Limits, LinkParameters, Mdh, Robot, PARAMS_PER_JOINT};
use nalgebra::{Matrix3, Matrix4, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub(crate) use real::{Mat2, Vec1};

fn check_finite(name: &str, x: &[f64]) -> PyResult<()> {
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}[{i}] is {} (every entry must be finite)", x[i])));
    }
    Ok(())
}

/// A result must be finite: finite but huge inputs (q̇ = 1e200) overflow, and a
/// NaN returned silently would reach a plot or a file.
fn finite_result(what: &str, x: &[f64]) -> PyResult<()> {
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: the result is not finite (entry {i} is {}): the inputs are too large for double precision",
            x[i]
        )));
    }
    Ok(())
}

/// A 1-D argument of the expected length, borrowed when contiguous.
fn vec_arg<'a>(name: &str, x: &'a Vec1<'_>, n: usize) -> PyResult<Cow<'a, [f64]>> {
    let view = x.as_array();
    if view.len() != n {
        return Err(PyValueError::new_err(format!("{name} must have {n} entries (one per joint), got {}", view.len())));
    }
    let s: Cow<[f64]> = match x.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(view.iter().copied().collect()),
    };
    check_finite(name, &s)?;
    Ok(s)
}

/// A 2-D argument N × n (a trajectory of states), flattened row-major.
fn batch_arg(name: &str, x: &Mat2<'_>, n: usize) -> PyResult<(usize, Vec<f64>)> {
    let view = x.as_array();
    let shape = view.shape();
    if shape[1] != n {
        return Err(PyValueError::new_err(format!(
            "{name} must be an array of shape (N, {n}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    let data: Vec<f64> = view.iter().copied().collect();
    check_finite(name, &data)?;
    Ok((shape[0], data))
}

/// N rows and q, q̇, q̈, each (N, n) flattened row-major.
type States = (usize, Vec<f64>, Vec<f64>, Vec<f64>);

/// A trajectory of states: q, q̇, q̈ of shape (N, n) each, flattened row-major.
fn states_arg(q: &Mat2<'_>, qd: &Mat2<'_>, qdd: &Mat2<'_>, n: usize) -> PyResult<States> {
    let (rows, q) = batch_arg("q", q, n)?;
    let (rows_d, qd) = batch_arg("qd", qd, n)?;
    let (rows_dd, qdd) = batch_arg("qdd", qdd, n)?;
    if rows_d != rows || rows_dd != rows {
        return Err(PyValueError::new_err(format!(
            "q, qd, qdd must have the same number of rows, got {rows}, {rows_d}, {rows_dd}"
        )));
    }
    Ok((rows, q, qd, qdd))
}

fn parse_side(side: &str) -> PyResult<Side> {
    Side::from_name(side).map_err(|m| errors::to_py(lwrsim_core::Error::Config(m)))
}

fn parse_wrench(w: Option<Vec1<'_>>) -> PyResult<Option<Wrench>> {
    let Some(w) = w else { return Ok(None) };
    let s = vec_arg("wrench", &w, 6).map_err(|_| {
        PyValueError::new_err(
            "wrench must have 6 finite entries: force (N) then moment (N*m), world frame, at the tool point",
        )
    })?;
    Ok(Some(Wrench { force: Vector3::new(s[0], s[1], s[2]), moment: Vector3::new(s[3], s[4], s[5]) }))
}

fn mat4_arg(name: &str, x: &Mat2<'_>) -> PyResult<Matrix4<f64>> {
    let v = x.as_array();
    if v.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("{name} must be a 4x4 matrix")));
    }
    Ok(Matrix4::from_fn(|i, j| v[[i, j]]))
}

/// A new C-contiguous (rows, cols) array filled by `fill` through its buffer: one
/// numpy allocation (building an ndarray first and handing it over costs a second
/// object and shows in per-call timings).
fn array2_out<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    fill: impl FnOnce(&mut [f64]),
) -> Bound<'py, PyArray2<f64>> {
    let out = PyArray2::<f64>::zeros(py, [rows, cols], false);
    // SAFETY: the array was just created here, is C-contiguous and no other
    // reference to its buffer exists yet.
    fill(unsafe { out.as_slice_mut() }.expect("new array is contiguous"));
    out
}

fn mat4_out<'py>(py: Python<'py>, t: &Matrix4<f64>) -> Bound<'py, PyArray2<f64>> {
    array2_out(py, 4, 4, |o| {
        for (k, x) in o.iter_mut().enumerate() {
            *x = t[(k / 4, k % 4)];
        }
    })
}

fn mat3_out<'py>(py: Python<'py>, t: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(i, j)| t[(i, j)]).into_pyarray(py)
}

/// The compiled model of one robot. Build it through `lwrsim.Robot` (which checks
/// the robot file); this class holds the model and its workspace.
#[pyclass(subclass, name = "Robot", module = "lwrsim._core")]
pub struct PyRobot {
    robot: Robot,
    data: Data,
}

impl PyRobot {
    fn n(&self) -> usize {
        self.robot.dof()
    }

    pub(crate) fn robot(&self) -> &Robot {
        &self.robot
    }

    /// An n × 5 array, one row per joint.
    fn joint_rows<'py>(&self, py: Python<'py>, row: impl Fn(&Joint) -> [f64; 5]) -> Bound<'py, PyArray2<f64>> {
        let joints = self.robot.joints();
        array2_out(py, joints.len(), 5, |o| {
            for (out, j) in o.chunks_mut(5).zip(joints) {
                out.copy_from_slice(&row(j));
            }
        })
    }
}

#[pymethods]
impl PyRobot {
    /// Robot(name, joint_names, mdh (n x 5: sigma, alpha, d, theta_offset, r),
    /// parameters (17n), limits (n x 5: q_min, q_max, qd_max, qdd_max, tau_max),
    /// gravity (3), base (4x4), tool (4x4))
    #[new]
    #[pyo3(signature = (name, joint_names, mdh, parameters, limits, gravity, base, tool))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: String,
        joint_names: Vec<String>,
        mdh: Mat2<'_>,
        parameters: Vec1<'_>,
        limits: Mat2<'_>,
        gravity: Vec1<'_>,
        base: Mat2<'_>,
        tool: Mat2<'_>,
    ) -> PyResult<Self> {
        let n = joint_names.len();
        let mdh = mdh.as_array();
        let lim = limits.as_array();
        if mdh.shape() != [n, 5] {
            return Err(PyValueError::new_err(format!("mdh must be ({n}, 5)")));
        }
        if lim.shape() != [n, 5] {
            return Err(PyValueError::new_err(format!("limits must be ({n}, 5)")));
        }
        let chi = vec_arg("parameters", &parameters, PARAMS_PER_JOINT * n)?;
        let g = vec_arg("gravity", &gravity, 3)?;
        let mut joints = Vec::with_capacity(n);
        for (j, jname) in joint_names.into_iter().enumerate() {
            let sigma = mdh[[j, 0]];
            let joint_type = JointType::from_sigma(sigma as u8)
                .ok()
                .filter(|_| sigma == 0.0 || sigma == 1.0)
                .ok_or_else(|| PyValueError::new_err(format!("joint {}: sigma must be 0 or 1", j + 1)))?;
            joints.push(Joint {
                name: jname,
                mdh: Mdh {
                    joint_type,
                    alpha: mdh[[j, 1]],
                    d: mdh[[j, 2]],
                    theta_offset: mdh[[j, 3]],
                    r_offset: mdh[[j, 4]],
                },
                params: LinkParameters::from_array(&chi[j * PARAMS_PER_JOINT..(j + 1) * PARAMS_PER_JOINT]),
                limits: Limits {
                    q_min: lim[[j, 0]],
                    q_max: lim[[j, 1]],
                    qd_max: lim[[j, 2]],
                    qdd_max: lim[[j, 3]],
                    tau_max: lim[[j, 4]],
                },
            });
        }
        let robot = Robot::new(
            name,
            joints,
            Vector3::new(g[0], g[1], g[2]),
            mat4_arg("base", &base)?,
            mat4_arg("tool", &tool)?,
        )
        .map_err(errors::to_py)?;
        let data = Data::new(&robot);
        Ok(PyRobot { robot, data })
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.n()
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> &str {
        &self.robot.name
    }

    /// The joints' names, from the base.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.robot.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// MDH table, n × 5: sigma, alpha, d, theta_offset, r (docs/model.md §2).
    #[getter]
    fn mdh<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.joint_rows(py, |j| {
            let m = &j.mdh;
            let sigma = if m.joint_type == JointType::Revolute { 0.0 } else { 1.0 };
            [sigma, m.alpha, m.d, m.theta_offset, m.r_offset]
        })
    }

    /// Limits, n × 5: q_min, q_max, qd_max, qdd_max, tau_max (inf where unknown).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.joint_rows(py, |j| {
            let l = &j.limits;
            [l.q_min, l.q_max, l.qd_max, l.qdd_max, l.tau_max]
        })
    }

    /// Gravity in the world frame (m/s², 3).
    #[getter]
    fn gravity_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.robot.gravity().as_slice())
    }

    /// World → frame 0 transform (4 × 4).
    #[getter]
    fn base<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat4_out(py, self.robot.base())
    }

    /// Frame n → tool transform (4 × 4).
    #[getter]
    fn tool<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat4_out(py, self.robot.tool())
    }

    /// Why this robot is not a physical arm (a non-positive mass, an inertia outside
    /// the consistent set, a negative drive inertia or friction, a magnitude beyond
    /// ROBOT_BOUNDS), naming the joint and the parameter; None when it is. The core's
    /// one rule (a plant or a controller's model must pass it).
    fn physical_problem(&self) -> Option<String> {
        self.robot.physical_problem()
    }

    /// What a payload fixed to the tool adds to the 17n standard parameters (zero but
    /// for the last link; the merge is parameters() + increment): `mass` (kg), `com`
    /// (3, m) and `inertia_com` (3 × 3, kg·m², about the centre of mass), both in the
    /// tool frame.
    fn payload_increment<'py>(
        &self,
        py: Python<'py>,
        mass: f64,
        com: Vec1<'py>,
        inertia_com: numpy::PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let c = vec_arg("com", &com, 3)?;
        let i = inertia_com.as_array();
        if i.shape() != [3, 3] || i.iter().any(|x| !x.is_finite()) || !mass.is_finite() {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "payload: expected a finite mass and a finite 3 x 3 inertia_com",
            ));
        }
        let inertia = nalgebra::Matrix3::from_fn(|r, k| i[[r, k]]);
        let chi = self.robot.payload_increment(mass, &nalgebra::Vector3::new(c[0], c[1], c[2]), &inertia);
        Ok(numpy::ndarray::Array1::from(chi).into_pyarray(py))
    }

    /// The same robot, of the same class, with other standard parameters (17n, the
    /// order of docs/model.md §5): geometry and limits kept, the count and
    /// finiteness checked by the core. Attributes a subclass adds are its own to copy.
    fn with_parameters<'py>(slf: &Bound<'py, Self>, chi: Vec1<'py>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let chi: Vec<f64> = chi.as_array().iter().copied().collect();
        let this = slf.borrow();
        let robot = this.robot.with_parameters(&chi).map_err(errors::to_py)?;
        // An instance of the caller's class, built from this robot's own fields, then
        // given the new model (a subclass's __init__ is not called, as with copy).
        let cls = slf.get_type();
        let args = (
            cls.clone(),
            this.name(),
            this.joint_names(),
            this.mdh(py),
            this.parameters(py),
            this.limits(py),
            this.gravity_vector(py),
            this.base(py),
            this.tool(py),
        );
        let new = cls.call_method1(pyo3::intern!(py, "__new__"), args)?;
        {
            let mut out = new.cast::<PyRobot>()?.borrow_mut();
            out.data = Data::new(&robot);
            out.robot = robot;
        }
        Ok(new)
    }

    /// The 17n standard parameters, joint after joint (the order of docs/model.md §5).
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.robot.parameters().into_pyarray(py)
    }

    /// Inverse dynamic model: joint torques (N·m) for q, q̇, q̈.
    /// side="motor" (default) or "link"; wrench = (f, m) exerted by the tool on the
    /// environment at the tool point, world frame.
    #[pyo3(signature = (q, qd, qdd, side="motor", wrench=None))]
    fn idm<'py>(
        &mut self,
        py: Python<'py>,
        q: Vec1<'py>,
        qd: Vec1<'py>,
        qdd: Vec1<'py>,
        side: &str,
        wrench: Option<Vec1<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let (q, qd, qdd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("qdd", &qdd, n)?);
        let side = parse_side(side)?;
        let w = parse_wrench(wrench)?;
        let tau = dynamics::idm(&self.robot, &mut self.data, &q, &qd, &qdd, side, w.as_ref());
        finite_result("idm (tau)", tau)?;
        Ok(PyArray1::from_slice(py, tau))
    }

    /// IDM over a trajectory: Q, QD, QDD of shape (N, n) → torques (N, n).
    #[pyo3(signature = (q, qd, qdd, side="motor"))]
    fn idm_batch<'py>(
        &mut self,
        py: Python<'py>,
        q: Mat2<'py>,
        qd: Mat2<'py>,
        qdd: Mat2<'py>,
        side: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.n();
        let (rows, q, qd, qdd) = states_arg(&q, &qd, &qdd, n)?;
        let side = parse_side(side)?;
        let (robot, data) = (&self.robot, &mut self.data);
        let out = py.detach(|| {
            let mut out = vec![0.0; rows * n];
            dynamics::idm_rows(robot, data, &q, &qd, &qdd, side, &mut out);
            out
        });
        finite_result("idm_batch (tau)", &out)?;
        Ok(Array2::from_shape_vec((rows, n), out).expect("shape").into_pyarray(py))
    }

    /// Inertia matrix A(q) (n × n, drive inertias included).
    fn inertia<'py>(&mut self, py: Python<'py>, q: Vec1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.n();
        let q = vec_arg("q", &q, n)?;
        let a = dynamics::inertia(&self.robot, &mut self.data, &q);
        finite_result("inertia (A)", a.as_slice())?;
        // A is symmetric: its column-major buffer is also its row-major one.
        Ok(array2_out(py, n, n, |o| o.copy_from_slice(a.as_slice())))
    }

    /// H(q, q̇) = IDM(q, q̇, 0): Coriolis, centrifugal, gravity, friction, offsets.
    #[pyo3(signature = (q, qd, side="motor", wrench=None))]
    fn h<'py>(
        &mut self,
        py: Python<'py>,
        q: Vec1<'py>,
        qd: Vec1<'py>,
        side: &str,
        wrench: Option<Vec1<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let (q, qd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?);
        let side = parse_side(side)?;
        let w = parse_wrench(wrench)?;
        let h = dynamics::h(&self.robot, &mut self.data, &q, &qd, side, w.as_ref());
        finite_result("h", h)?;
        Ok(PyArray1::from_slice(py, h))
    }

    /// Gravity torques G(q) (rigid body only).
    fn gravity<'py>(&mut self, py: Python<'py>, q: Vec1<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vec_arg("q", &q, self.n())?;
        Ok(PyArray1::from_slice(py, dynamics::gravity(&self.robot, &mut self.data, &q)))
    }

    /// Forward dynamics: q̈ = A⁻¹(τ - H) for the motor torque τ.
    #[pyo3(signature = (q, qd, tau, wrench=None))]
    fn forward<'py>(
        &mut self,
        py: Python<'py>,
        q: Vec1<'py>,
        qd: Vec1<'py>,
        tau: Vec1<'py>,
        wrench: Option<Vec1<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let (q, qd, tau) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("tau", &tau, n)?);
        let w = parse_wrench(wrench)?;
        let qdd = dynamics::forward(&self.robot, &mut self.data, &q, &qd, &tau, w.as_ref()).map_err(errors::to_py)?;
        finite_result("forward (qdd)", qdd)?;
        Ok(PyArray1::from_slice(py, qdd))
    }

    /// Exact regressor W (n × 17n): idm(q, q̇, q̈) = W · parameters().
    #[pyo3(signature = (q, qd, qdd, side="motor"))]
    fn regressor<'py>(
        &mut self,
        py: Python<'py>,
        q: Vec1<'py>,
        qd: Vec1<'py>,
        qdd: Vec1<'py>,
        side: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.n();
        let (q, qd, qdd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("qdd", &qdd, n)?);
        let side = parse_side(side)?;
        let cols = PARAMS_PER_JOINT * n;
        let (robot, data) = (&self.robot, &mut self.data);
        Ok(array2_out(py, n, cols, |w| dynamics::regressor(robot, data, &q, &qd, &qdd, side, w)))
    }

    /// Regressor over a trajectory: (N, n) states → (N, n, 17n).
    #[pyo3(signature = (q, qd, qdd, side="motor"))]
    fn regressor_batch<'py>(
        &mut self,
        py: Python<'py>,
        q: Mat2<'py>,
        qd: Mat2<'py>,
        qdd: Mat2<'py>,
        side: &str,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.n();
        let (rows, q, qd, qdd) = states_arg(&q, &qd, &qdd, n)?;
        let side = parse_side(side)?;
        let cols = PARAMS_PER_JOINT * n;
        let (robot, data) = (&self.robot, &mut self.data);
        let out = py.detach(|| {
            let mut out = vec![0.0; rows * n * cols];
            dynamics::regressor_rows(robot, data, &q, &qd, &qdd, side, &mut out);
            out
        });
        Ok(Array3::from_shape_vec((rows, n, cols), out).expect("shape").into_pyarray(py))
    }

    /// World → tool transform (4 × 4), base and tool transforms included.
    fn dgm<'py>(&mut self, py: Python<'py>, q: Vec1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = vec_arg("q", &q, self.n())?;
        let t = kinematics::dgm(&self.robot, &mut self.data, &q);
        Ok(mat4_out(py, &t))
    }

    /// Tool pose X = (x, y, z, θ1, θ2, θ3), Bryant angles in rad.
    fn pose<'py>(&mut self, py: Python<'py>, q: Vec1<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vec_arg("q", &q, self.n())?;
        Ok(PyArray1::from_slice(py, &kinematics::pose(&self.robot, &mut self.data, &q)))
    }

    /// Geometric Jacobian (6 × n, world frame, at the tool point; linear rows first).
    fn jacobian<'py>(&mut self, py: Python<'py>, q: Vec1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.n();
        let q = vec_arg("q", &q, n)?;
        let mut j = [0.0; 6 * 16];
        let mut heap = Vec::new();
        let j: &mut [f64] = if n <= 16 {
            &mut j[..6 * n]
        } else {
            heap.resize(6 * n, 0.0);
            &mut heap
        };
        kinematics::jacobian(&self.robot, &mut self.data, &q, j);
        Ok(array2_out(py, 6, n, |o| {
            for (k, x) in o.iter_mut().enumerate() {
                *x = j[6 * (k % n) + k / n];
            }
        }))
    }

    /// J̇(q, q̇) q̇ (6: linear then angular, world frame, at the tool point).
    fn jdot_qd<'py>(&mut self, py: Python<'py>, q: Vec1<'py>, qd: Vec1<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let (q, qd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?);
        Ok(PyArray1::from_slice(py, &kinematics::jdot_qd(&self.robot, &mut self.data, &q, &qd)))
    }

    /// Origins of frame 0 (base), frames 1..n and the tool point over a motion:
    /// q (N, n) → (N, n + 2, 3), world frame (the points an arm is drawn through).
    fn frame_origins<'py>(&mut self, py: Python<'py>, q: Mat2<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.n();
        let (rows, q) = batch_arg("q", &q, n)?;
        let (robot, data) = (&self.robot, &mut self.data);
        let out = py.detach(|| {
            let mut points = vec![[0.0; 3]; rows * (n + 2)];
            kinematics::frame_origins_rows(robot, data, &q, &mut points);
            points.into_iter().flatten().collect::<Vec<f64>>()
        });
        Ok(Array3::from_shape_vec((rows, n + 2, 3), out).expect("shape").into_pyarray(py))
    }
}

fn three(name: &str, x: &Vec1<'_>) -> PyResult<[f64; 3]> {
    let s = vec_arg(name, x, 3)?;
    Ok([s[0], s[1], s[2]])
}

/// R = Rot(x, θ1) Rot(y, θ2) Rot(z, θ3).
#[pyfunction]
fn bryant_to_rotation<'py>(py: Python<'py>, theta: Vec1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat3_out(py, &kinematics::bryant_to_rotation(&three("theta", &theta)?)))
}

/// Bryant angles (θ1, θ2, θ3) of a rotation matrix; θ1 = 0 at θ2 = ±π/2.
#[pyfunction]
fn rotation_to_bryant<'py>(py: Python<'py>, rotation: Mat2<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let v = rotation.as_array();
    if v.shape() != [3, 3] {
        return Err(PyValueError::new_err("rotation must be a 3x3 matrix"));
    }
    let r = Matrix3::from_fn(|i, j| v[[i, j]]);
    check_finite("rotation", r.as_slice())?;
    Ok(Array1::from(kinematics::rotation_to_bryant(&r).to_vec()).into_pyarray(py))
}

/// B(θ) with ω = B(θ) θ̇.
#[pyfunction]
fn bryant_rate_matrix<'py>(py: Python<'py>, theta: Vec1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat3_out(py, &kinematics::bryant_rate_matrix(&three("theta", &theta)?)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<PyRobot>()?;
    mujoco_plant::register(m)?;
    simulate::register(m)?;
    pycontroller::register(m)?;
    loads::register(m)?;
    model::register(m)?;
    limits::register(m)?;
    csv::register(m)?;
    cartesian::register(m)?;
    batch::register(m)?;
    figures::register(m)?;
    m.add_function(wrap_pyfunction!(bryant_to_rotation, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_to_bryant, m)?)?;
    m.add_function(wrap_pyfunction!(bryant_rate_matrix, m)?)?;
    m.add("PARAM_NAMES", lwrsim_core::robot::PARAM_NAMES.to_vec())?;
    let names = pyo3::types::PyDict::new(m.py());
    for (field, allowed) in lwrsim_core::defaults::named_settings() {
        names.set_item(field, allowed.to_vec())?;
    }
    m.add("NAMES", names)?;
    m.add("FILTERING_VELOCITY_ESTIMATES", lwrsim_core::sensors::filtering_velocity_estimates())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
