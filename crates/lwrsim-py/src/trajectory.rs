//! Binding of the joint-space degree-5 trajectory: `JointTrajectory`.

use crate::errors::to_py;
use lwrsim_core::fourier::FourierTrajectory;
use lwrsim_core::trajectory::JointTrajectory;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{robot_of, rows_out, vec_of};
use crate::real::{Mat2, Vec1};

/// JointTrajectory(points (m, n), kv (n,), ka (n,), dwell=0.0): degree-5 segments,
/// minimum time synchronised over the joints, through every point at rest, with
/// `dwell` seconds at rest between segments.
#[pyclass(name = "JointTrajectory", module = "lwrsim._core")]
#[derive(Clone)]
pub struct PyJointTrajectory {
    pub(crate) inner: JointTrajectory,
}

#[pymethods]
impl PyJointTrajectory {
    #[new]
    #[pyo3(signature = (points, kv, ka, dwell=0.0))]
    fn new(points: Mat2<'_>, kv: Vec1<'_>, ka: Vec1<'_>, dwell: f64) -> PyResult<Self> {
        let p = points.as_array();
        let n = p.shape()[1];
        let flat: Vec<f64> = p.iter().copied().collect();
        let inner = JointTrajectory::new(&flat, n, &vec_of(&kv), &vec_of(&ka), dwell).map_err(to_py)?;
        Ok(PyJointTrajectory { inner })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// Total duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    #[getter]
    fn dwell(&self) -> f64 {
        self.inner.dwell()
    }

    /// The points (m, n).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.inner.dof();
        let p = self.inner.points().to_vec();
        let m = p.len() / n;
        rows_out(py, p, m, n)
    }

    #[getter]
    fn segment_durations(&self) -> Vec<f64> {
        self.inner.segment_durations()
    }

    /// Start time of each segment (s).
    #[getter]
    fn segment_starts(&self) -> Vec<f64> {
        self.inner.segment_starts()
    }

    /// The 0-based joint that sets each segment's duration (-1: no joint moves).
    #[getter]
    fn limiting_joints(&self) -> Vec<i64> {
        self.inner.limiting_joints().iter().map(|j| j.map(|j| j as i64).unwrap_or(-1)).collect()
    }

    /// "velocity", "acceleration" or "none" per segment.
    #[getter]
    fn limiting_kinds(&self) -> Vec<&'static str> {
        self.inner.limiting_kinds().iter().map(|k| k.as_str()).collect()
    }

    /// (q, qd, qdd) at time t (clamped to [0, duration]).
    fn evaluate<'py>(&mut self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyTuple>> {
        let n = self.inner.dof();
        state_at(py, n, t, |t, q, qd, qdd| self.inner.evaluate(t, q, qd, qdd))
    }

    /// (t (N,), q, qd, qdd (N, n)) at t = 0, ts, 2 ts, ... up to t_end (default: duration).
    #[pyo3(signature = (ts, t_end=None))]
    fn sample<'py>(&mut self, py: Python<'py>, ts: f64, t_end: Option<f64>) -> PyResult<Bound<'py, PyTuple>> {
        let s = self.inner.sample_every(ts, t_end).map_err(to_py)?;
        PyTuple::new(
            py,
            [
                Array1::from(s.t).into_pyarray(py).into_any(),
                rows_out(py, s.q, s.rows, s.n).into_any(),
                rows_out(py, s.qd, s.rows, s.n).into_any(),
                rows_out(py, s.qdd, s.rows, s.n).into_any(),
            ],
        )
    }

    /// Raises ValueError naming the point and joint if a point is outside the
    /// robot's joint range.
    fn check_joint_limits(&self, robot: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.check_joint_limits(&robot_of(robot, "robot")?).map_err(to_py)
    }

    fn __repr__(&self) -> String {
        format!(
            "JointTrajectory(dof={}, segments={}, duration={:.6} s)",
            self.inner.dof(),
            self.inner.segment_durations().len(),
            self.inner.duration()
        )
    }
}

/// A reference's (q, qd, qdd) at time t, as new arrays (t must not be NaN).
fn state_at<'py>(
    py: Python<'py>,
    n: usize,
    t: f64,
    evaluate: impl FnOnce(f64, &mut [f64], &mut [f64], &mut [f64]),
) -> PyResult<Bound<'py, PyTuple>> {
    if t.is_nan() {
        return Err(PyValueError::new_err("t is NaN"));
    }
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    evaluate(t, &mut q, &mut qd, &mut qdd);
    PyTuple::new(py, [q.into_pyarray(py), qd.into_pyarray(py), qdd.into_pyarray(py)])
}

/// FourierTrajectory(period, a (n, L), b (n, L), offset (n,), periods=1): the
/// excitation trajectory of identification, a Fourier series of each joint's
/// velocity (crates/lwrsim-core/src/fourier.rs), held at its end.
#[pyclass(name = "FourierTrajectory", module = "lwrsim._core")]
#[derive(Clone)]
pub struct PyFourierTrajectory {
    pub(crate) inner: FourierTrajectory,
}

#[pymethods]
impl PyFourierTrajectory {
    #[new]
    #[pyo3(signature = (period, a, b, offset, periods=1))]
    fn new(period: f64, a: Mat2<'_>, b: Mat2<'_>, offset: Vec1<'_>, periods: usize) -> PyResult<Self> {
        let (a, b) = (a.as_array(), b.as_array());
        if a.shape() != b.shape() || a.shape()[0] != offset.as_array().len() {
            return Err(PyValueError::new_err(format!(
                "a and b must both be (n, L) with n = {} offsets, got {:?} and {:?}",
                offset.as_array().len(),
                a.shape(),
                b.shape()
            )));
        }
        let flat = |m: numpy::ndarray::ArrayView2<'_, f64>| m.iter().copied().collect::<Vec<f64>>();
        let inner = FourierTrajectory::new(period, &flat(a), &flat(b), &vec_of(&offset), periods).map_err(to_py)?;
        Ok(PyFourierTrajectory { inner })
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    #[getter]
    fn periods(&self) -> usize {
        self.inner.periods()
    }

    /// The cosines' velocity amplitudes (n, L).
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_out(py, self.inner.coefficients().0.to_vec(), self.inner.dof(), self.inner.harmonics())
    }

    /// The sines' velocity amplitudes (n, L).
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_out(py, self.inner.coefficients().1.to_vec(), self.inner.dof(), self.inner.harmonics())
    }

    /// The offsets q0 (n,).
    #[getter]
    fn q0<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.inner.offsets().to_vec().into_pyarray(py)
    }

    /// (q, qd, qdd) at time t (clamped to [0, duration]).
    fn evaluate<'py>(&mut self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyTuple>> {
        let n = self.inner.dof();
        state_at(py, n, t, |t, q, qd, qdd| self.inner.evaluate(t, q, qd, qdd))
    }

    /// (q, qd, qdd), each (N, n), at the times t (N,) (each clamped to [0, duration]).
    fn sample<'py>(&mut self, py: Python<'py>, t: Vec1<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let n = self.inner.dof();
        let times: Vec<f64> = t.as_array().iter().copied().collect();
        if let Some(i) = times.iter().position(|x| x.is_nan()) {
            return Err(PyValueError::new_err(format!("t[{i}] is NaN")));
        }
        let rows = times.len();
        let (mut q, mut qd, mut qdd) = (vec![0.0; rows * n], vec![0.0; rows * n], vec![0.0; rows * n]);
        for (k, &tk) in times.iter().enumerate() {
            let r = k * n..(k + 1) * n;
            self.inner.evaluate(tk, &mut q[r.clone()], &mut qd[r.clone()], &mut qdd[r]);
        }
        PyTuple::new(py, [rows_out(py, q, rows, n), rows_out(py, qd, rows, n), rows_out(py, qdd, rows, n)])
    }

    fn __repr__(&self) -> String {
        format!(
            "FourierTrajectory(dof={}, harmonics={}, period={} s, periods={})",
            self.inner.dof(),
            self.inner.harmonics(),
            self.inner.period(),
            self.inner.periods()
        )
    }
}
