//! Binding of the closed loop: `simulate` (a stopped run raises `SimulationError`, src/errors.rs).
//!
//! `simulate` runs the Rust loop with the GIL released. A plant may also be any
//! Python object with reset(q0, qd0), step(tau, dt) and measurement() -> (q, qd,
//! qdd, tau_s); a reference may be any object with evaluate(t) -> (q, qd, qdd) and
//! a `duration` attribute (crate::adapters drives them).

use crate::errors::to_py;
use lwrsim_core::control::Controller;
use lwrsim_core::plant::{Measurement, Plant};
use lwrsim_core::robot::Robot;
use lwrsim_core::sim::{self, Log, PlantLimits, Reference, SimConfig};
use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::adapters::{controller_from_py, missing_members, reference_from_py, PyPlantAdapter};
use crate::analytic_plant::PyAnalyticPlant;
use crate::controllers::{PyComputedTorque, PyPid};
use crate::convert::{per_joint, robot_of, rows_out, type_name, vec_of};
use crate::real::Vec1;
use crate::trajectory::PyJointTrajectory;
use crate::PyRobot;

pub(crate) fn log_to_dict<'py>(py: Python<'py>, log: Log) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (rows, n) = (log.len, log.n);
    d.set_item("t", Array1::from(log.t).into_pyarray(py))?;
    for (k, v) in [
        ("q_d", log.q_d),
        ("qd_d", log.qd_d),
        ("qdd_d", log.qdd_d),
        ("q", log.q),
        ("qd", log.qd),
        ("qdd", log.qdd),
        ("tau_ctrl", log.tau_ctrl),
        ("tau_cmd", log.tau_cmd),
        ("tau_applied", log.tau_applied),
        ("tau_s", log.tau_s),
        ("e", log.e),
        ("ed", log.ed),
    ] {
        d.set_item(k, rows_out(py, v, rows, n))?;
    }
    for (k, v) in [("q_sensed", log.q_sensed), ("qd_sensed", log.qd_sensed), ("tau_s_sensed", log.tau_s_sensed)] {
        if !v.is_empty() {
            d.set_item(k, rows_out(py, v, rows, n))?;
        }
    }
    d.set_item("clipped", Array2::from_shape_vec((rows, n), log.clipped).expect("shape").into_pyarray(py))?;
    let counts: Vec<i64> = log.clip_count.iter().map(|c| *c as i64).collect();
    d.set_item("clip_count", Array1::from(counts).into_pyarray(py))?;
    Ok(d)
}

/// Runs the closed loop and returns its log as a dict of numpy arrays: "t" (N,),
/// "q_d", "qd_d", "qdd_d", "q", "qd", "qdd", "tau_ctrl" (before clipping),
/// "tau_cmd" (clipped), "tau_applied" (delayed, held over [t, t + ts)), "tau_s",
/// "e", "ed" (N, n), "clipped" (N, n) bool, "clip_count" (n,).
///
/// tau_max / qd_max (clipping, divergence at 10 × qd_max) default to the limits of
/// the AnalyticPlant's robot, else of a Python plant's `robot` attribute (or its
/// `tau_max`, `qd_max` attributes), else of the ComputedTorque's model
/// (`lwrsim_core::sim::resolve_limits` decides).
#[pyfunction]
#[pyo3(signature = (reference, controller, plant, ts, duration, delay_samples=lwrsim_core::defaults::DELAY_SAMPLES, q0=None, qd0=None, tau_max=None, qd_max=None, sensors=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
    plant: &Bound<'py, PyAny>,
    ts: f64,
    duration: f64,
    delay_samples: usize,
    q0: Option<Vec1<'py>>,
    qd0: Option<Vec1<'py>>,
    tau_max: Option<Vec1<'py>>,
    qd_max: Option<Vec1<'py>>,
    sensors: Option<&Bound<'py, PyDict>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sensors = sensors.map(crate::sensors::config_from_dict).transpose()?;
    let keep_gil = crate::pycontroller::is_python(controller);
    let mut checker = Checker { progress, error: None };
    let mut reference = reference_from_py(reference)?;
    let (mut controller, model) = controller_from_py(controller)?;
    let n = reference.as_dyn().dof();
    if let Ok(p) = plant.cast::<PyAnalyticPlant>() {
        // Runs on the plant object itself: its state after the run is the final one.
        let mut p = p.borrow_mut();
        let limits = PlantLimits::Robot(p.inner.robot());
        let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, limits, model.as_ref())?;
        cfg.sensors = sensors;
        let out = run_on(py, keep_gil, reference.as_dyn(), controller.as_mut(), &mut p.inner, &cfg, &mut checker);
        return finish(py, out, checker.error.take().or_else(|| reference.take_error()));
    }
    if let Some(mut p) = crate::mujoco_plant::extract_native(plant) {
        // MujocoPlant.native(): MuJoCo stepped from Rust, the limits of its robot.
        let robot = robot_of(&p.plant(py).bind(py).getattr("robot")?, "plant.robot")?;
        let limits = PlantLimits::Robot(&robot);
        let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, limits, model.as_ref())?;
        cfg.sensors = sensors;
        let out = run_on(py, keep_gil, reference.as_dyn(), controller.as_mut(), &mut *p, &cfg, &mut checker);
        return finish(py, out, checker.error.take().or_else(|| reference.take_error()));
    }
    if plant.cast::<PyRobot>().is_ok() {
        return Err(PyTypeError::new_err("plant must be a plant (e.g. AnalyticPlant(robot)), not a Robot"));
    }
    // A Python plant: the interface is lwrsim.protocols.Plant.
    if let Some(m) = missing_members(plant, "Plant")?.first() {
        return Err(PyTypeError::new_err(format!(
            "plant must be an AnalyticPlant or have reset(q0, qd0), step(tau, dt) and measurement(); {} has no {m}",
            type_name(plant)
        )));
    }
    let robot = plant.getattr("robot").ok().and_then(|r| robot_of(&r, "plant.robot").ok());
    let limits = if let Some(r) = &robot {
        PlantLimits::Robot(r)
    } else if plant.hasattr("tau_max")? {
        let tau_max = vec_of(&plant.getattr("tau_max")?.extract::<Vec1<'_>>()?);
        let qd_max = if plant.hasattr("qd_max")? {
            Some(vec_of(&plant.getattr("qd_max")?.extract::<Vec1<'_>>()?))
        } else {
            None
        };
        PlantLimits::Stated { tau_max, qd_max }
    } else {
        PlantLimits::Unknown
    };
    let mut cfg = config(n, ts, duration, delay_samples, q0, qd0, tau_max, qd_max, limits, model.as_ref())?;
    cfg.sensors = sensors;
    let mut adapter = PyPlantAdapter { obj: plant.clone().unbind(), n, meas: Measurement::zeros(n), error: None };
    let out = run_on(py, keep_gil, reference.as_dyn(), controller.as_mut(), &mut adapter, &cfg, &mut checker);
    let cause = checker.error.take().or_else(|| adapter.error.take()).or_else(|| reference.take_error());
    finish(py, out, cause)
}

/// The core loop on `plant`, the GIL released (kept for a controller written in
/// Python), with the periodic check of Ctrl-C and progress.
fn run_on(
    py: Python<'_>,
    keep_gil: bool,
    reference: &mut (dyn Reference + Send),
    controller: &mut (dyn Controller + Send),
    plant: &mut (dyn Plant + Send),
    cfg: &SimConfig,
    checker: &mut Checker,
) -> lwrsim_core::Result<Log> {
    crate::pycontroller::run_loop(py, keep_gil, move || {
        sim::simulate_checked(reference, controller, plant, cfg, &mut |k, n| checker.check(k, n))
    })
}

/// The run's settings; the limits are the core's choice (`sim::resolve_limits`).
#[allow(clippy::too_many_arguments)]
fn config(
    n: usize,
    ts: f64,
    duration: f64,
    delay_samples: usize,
    q0: Option<Vec1<'_>>,
    qd0: Option<Vec1<'_>>,
    tau_max: Option<Vec1<'_>>,
    qd_max: Option<Vec1<'_>>,
    plant: PlantLimits<'_>,
    controller_model: Option<&Robot>,
) -> PyResult<SimConfig> {
    let (tau_max, qd_max) =
        sim::resolve_limits(n, tau_max.map(|x| vec_of(&x)), qd_max.map(|x| vec_of(&x)), plant, controller_model)
            .map_err(to_py)?;
    let mut cfg = SimConfig::new(ts, duration, tau_max, qd_max);
    cfg.delay_samples = delay_samples;
    cfg.q0 = q0.map(|x| per_joint("q0", &x, Some(n))).transpose()?;
    cfg.qd0 = qd0.map(|x| per_joint("qd0", &x, Some(n))).transpose()?;
    Ok(cfg)
}

/// The loop's periodic check (every sim::CHECK_EVERY samples, the GIL re-acquired):
/// Ctrl-C and other signals (KeyboardInterrupt stops the run), then the optional
/// progress(k, samples) callable.
struct Checker {
    progress: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Checker {
    fn check(&mut self, k: usize, rows: usize) -> Result<(), String> {
        Python::attach(|py| {
            let r = py.check_signals().and_then(|_| match &self.progress {
                Some(p) => p.call1(py, (k, rows)).map(|_| ()),
                None => Ok(()),
            });
            r.map_err(|e| {
                let msg = format!("stopped: {}", e.value(py));
                self.error = Some(e);
                msg
            })
        })
    }
}

fn finish<'py>(py: Python<'py>, out: lwrsim_core::Result<Log>, cause: Option<PyErr>) -> PyResult<Bound<'py, PyDict>> {
    // A signal (KeyboardInterrupt) or a failing progress callable is raised as itself,
    // also when it arrived inside a controller written in Python (which holds the GIL).
    let cause = match &out {
        Err(lwrsim_core::Error::Simulation(_)) => cause.or_else(crate::pycontroller::take_error),
        _ => cause,
    };
    if let (Err(lwrsim_core::Error::Simulation(_)), Some(c)) = (&out, &cause) {
        if c.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py)
            || c.is_instance_of::<pyo3::exceptions::PySystemExit>(py)
        {
            return Err(cause.unwrap());
        }
    }
    match out {
        Ok(log) => log_to_dict(py, log),
        Err(e) => {
            let stopped = matches!(e, lwrsim_core::Error::Simulation(_));
            let err = to_py(e);
            if stopped && cause.is_some() {
                err.set_cause(py, cause);
            }
            Err(err)
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let d = PyDict::new(m.py());
    {
        use lwrsim_core::defaults::*;
        d.set_item("ts", TS)?;
        d.set_item("settle", SETTLE)?;
        d.set_item("delay_samples", DELAY_SAMPLES)?;
        d.set_item("substeps", SUBSTEPS)?;
        d.set_item("friction_epsilon", FRICTION_EPSILON)?;
        d.set_item("pid_fc", PID_FC)?;
        d.set_item("omega", OMEGA)?;
        d.set_item("zeta", ZETA)?;
        d.set_item("dwell", DWELL)?;
        d.set_item("robot", ROBOT)?;
    }
    // The defaults of a run's settings (lwrsim_core::defaults), for the scenario check.
    m.add("DEFAULTS", d)?;
    m.add_class::<PyJointTrajectory>()?;
    m.add_class::<crate::trajectory::PyFourierTrajectory>()?;
    m.add_class::<PyPid>()?;
    m.add_class::<PyComputedTorque>()?;
    m.add_class::<PyAnalyticPlant>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::gains_from_omega, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::check_gains, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::hold_gain, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::ctc_spectral_radius, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::pid_spectral_radius, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::ctc_refusal, m)?)?;
    m.add_function(wrap_pyfunction!(crate::controllers::pid_refusal, m)?)?;
    Ok(())
}
