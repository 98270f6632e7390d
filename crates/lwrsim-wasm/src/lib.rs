//! lwrsim-wasm: the lab page's interface to lwrsim-core, as C-ABI functions over
//! linear memory (built for `wasm32-unknown-unknown`; no wasm-bindgen, plain JS glue
//! in `python/lwrsim/data/lab/lab.js`).
//!
//! Nothing here computes: every number comes from the core's own types and
//! functions (`Robot`, `kinematics`, `Igm`, `JointTrajectory`, `Pid`,
//! `ComputedTorque`, `AnalyticPlant`, `sim::simulate`, `batch::Summary`), built
//! the way `lwrsim.run` builds them (python/lwrsim/run.py), so a re-run in the
//! page is the run `lwrsim run` makes on the analytic plant.
//!
//! The calling convention: JS writes numbers into the input buffer
//! ([`lab_input`]) and text into the text buffer ([`lab_text_input`]), calls a
//! function, and reads numbers from the output buffer ([`lab_output_ptr`],
//! [`lab_output_len`]) or, when the status is not 0, the message
//! ([`lab_message_ptr`], [`lab_message_len`]). One page, one thread: the state is
//! a thread-local of the module instance.

use std::cell::RefCell;

use lwrsim_core::batch::Summary;
use lwrsim_core::control::{gains_from_omega, ComputedTorque, Controller, FrictionCompensation, Pid};
use lwrsim_core::igm::{Igm, IgmOptions};
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::robot::{mdh_transform, JointType, LinkParameters, Mdh, PARAMS_PER_JOINT};
use lwrsim_core::rotation::bryant_to_rotation;
use lwrsim_core::sim::{self, Log, PlantLimits, SimConfig};
use lwrsim_core::stability;
use lwrsim_core::trajectory::JointTrajectory;
use lwrsim_core::{dynamics, kinematics};
use lwrsim_core::{Data, Error, Joint, Limits, Robot};
use nalgebra::{DMatrix, Matrix4, Vector3};

/// Numbers per joint in the robot description of [`lab_robot`]: sigma, alpha, d,
/// theta, r, the 17 standard parameters, q_min, q_max, qd_max, qdd_max, tau_max.
pub const ROBOT_JOINT_FIELDS: usize = 5 + PARAMS_PER_JOINT + 5;

/// Status of a call: done; refused (the message says why, nothing computed);
/// a run that stopped (the message says when and why, the log holds the samples before).
pub const OK: i32 = 0;
pub const REFUSED: i32 = 1;
pub const STOPPED: i32 = 2;

struct Lab {
    input: Vec<f64>,
    text: Vec<u8>,
    output: Vec<f64>,
    message: String,
    robot: Option<(Robot, Data, Igm)>,
    log: Log,
}

thread_local! {
    static LAB: RefCell<Lab> = RefCell::new(Lab {
        input: Vec::new(),
        text: Vec::new(),
        output: Vec::new(),
        message: String::new(),
        robot: None,
        log: Log::default(),
    });
}

fn with<T>(f: impl FnOnce(&mut Lab) -> T) -> T {
    LAB.with(|lab| f(&mut lab.borrow_mut()))
}

/// Runs `f` on the lab; an Err(message) is kept for [`lab_message_ptr`] and gives [`REFUSED`].
fn call(f: impl FnOnce(&mut Lab) -> Result<i32, String>) -> i32 {
    with(|lab| {
        lab.message.clear();
        match f(lab) {
            Ok(status) => status,
            Err(message) => {
                lab.message = message;
                REFUSED
            }
        }
    })
}

/// [`call`] for a function of the input that writes the output: the input lent to `f`.
fn compute(f: impl FnOnce(&mut Lab, &[f64]) -> Result<Vec<f64>, String>) -> i32 {
    call(|lab| {
        let input = std::mem::take(&mut lab.input);
        let out = f(lab, &input);
        lab.input = input;
        lab.output = out?;
        Ok(OK)
    })
}

fn robot_of(lab: &mut Lab) -> Result<(&mut Robot, &mut Data, &mut Igm), String> {
    match lab.robot.as_mut() {
        Some((r, d, i)) => Ok((r, d, i)),
        None => Err("no robot: call lab_robot first".into()),
    }
}

/// The input buffer, `len` f64 long (its contents kept up to `len`); JS writes the arguments there.
#[no_mangle]
pub extern "C" fn lab_input(len: usize) -> *mut f64 {
    with(|lab| {
        lab.input.resize(len, 0.0);
        lab.input.as_mut_ptr()
    })
}

/// The text buffer, `len` bytes (UTF-8); JS writes the text arguments there.
#[no_mangle]
pub extern "C" fn lab_text_input(len: usize) -> *mut u8 {
    with(|lab| {
        lab.text.resize(len, 0);
        lab.text.as_mut_ptr()
    })
}

#[no_mangle]
pub extern "C" fn lab_output_ptr() -> *const f64 {
    with(|lab| lab.output.as_ptr())
}

#[no_mangle]
pub extern "C" fn lab_output_len() -> usize {
    with(|lab| lab.output.len())
}

/// The last call's message (UTF-8), empty after a call that succeeded.
#[no_mangle]
pub extern "C" fn lab_message_ptr() -> *const u8 {
    with(|lab| lab.message.as_ptr())
}

#[no_mangle]
pub extern "C" fn lab_message_len() -> usize {
    with(|lab| lab.message.len())
}

fn matrix4_row_major(x: &[f64]) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| x[4 * i + j])
}

/// Builds the robot (the core's `Robot::new`, its own checks) from the input:
/// n, gravity (3), base (16, row-major), tool (16, row-major), then n blocks of
/// [`ROBOT_JOINT_FIELDS`]; the text: the robot's name, then one joint name a line.
/// Output: n.
#[no_mangle]
pub extern "C" fn lab_robot() -> i32 {
    call(|lab| {
        let x = &lab.input;
        let n = x.first().copied().unwrap_or(0.0);
        if !((1.0..=64.0).contains(&n) && n.fract() == 0.0) {
            return Err(format!("the robot description must start with its joint count, got {n}"));
        }
        let n = n as usize;
        let expected = 1 + 3 + 32 + n * ROBOT_JOINT_FIELDS;
        if x.len() != expected {
            return Err(format!("the robot description of {n} joints has {expected} numbers, got {}", x.len()));
        }
        let text = String::from_utf8(lab.text.clone()).map_err(|_| "the robot's names are not UTF-8".to_string())?;
        let mut names = text.lines();
        let name = names.next().unwrap_or("robot").to_string();
        let gravity = Vector3::new(x[1], x[2], x[3]);
        let base = matrix4_row_major(&x[4..20]);
        let tool = matrix4_row_major(&x[20..36]);
        let mut joints = Vec::with_capacity(n);
        for j in 0..n {
            let b = &x[36 + j * ROBOT_JOINT_FIELDS..36 + (j + 1) * ROBOT_JOINT_FIELDS];
            let sigma = if b[0] == 0.0 || b[0] == 1.0 { b[0] as u8 } else { 2 };
            let joint_type = JointType::from_sigma(sigma).map_err(|e| format!("joint {}: {e}", j + 1))?;
            let p = 5 + PARAMS_PER_JOINT;
            joints.push(Joint {
                name: names.next().map(str::to_string).unwrap_or_else(|| format!("q{}", j + 1)),
                mdh: Mdh { joint_type, alpha: b[1], d: b[2], theta_offset: b[3], r_offset: b[4] },
                params: LinkParameters::from_array(&b[5..p]),
                limits: Limits { q_min: b[p], q_max: b[p + 1], qd_max: b[p + 2], qdd_max: b[p + 3], tau_max: b[p + 4] },
            });
        }
        let robot = Robot::new(name, joints, gravity, base, tool).map_err(|e| e.to_string())?;
        let data = Data::new(&robot);
        let igm = Igm::new(&robot);
        lab.robot = Some((robot, data, igm));
        lab.output.clear();
        lab.output.push(n as f64);
        Ok(OK)
    })
}

fn joint_vector<'a>(x: &'a [f64], n: usize, what: &str) -> Result<&'a [f64], String> {
    if x.len() < n {
        return Err(format!("{what} must have {n} entries (one per joint), got {}", x.len()));
    }
    let v = &x[..n];
    if let Some(j) = v.iter().position(|v| !v.is_finite()) {
        return Err(format!("{what}[{j}] (joint {}) is not finite: {}", j + 1, v[j]));
    }
    Ok(v)
}

/// Smallest singular value of the 6 × n Jacobian (column-major, as the core writes it).
fn sigma_min(jac: &[f64], n: usize) -> f64 {
    let m = DMatrix::from_column_slice(6, n, jac);
    m.singular_values().iter().copied().fold(f64::INFINITY, f64::min)
}

/// The teach pose: input q (n); output x, y, z, θ1, θ2, θ3 (the core's
/// `kinematics::pose`: position and Bryant angles of the tool) and σ_min of the
/// tool Jacobian (`kinematics::jacobian`, world frame).
#[no_mangle]
pub extern "C" fn lab_pose() -> i32 {
    compute(|lab, input| {
        let (robot, data, _) = robot_of(lab)?;
        let n = robot.dof();
        let q = joint_vector(input, n, "q")?;
        let x = kinematics::pose(robot, data, q);
        let mut jac = vec![0.0; 6 * n];
        kinematics::jacobian(robot, data, q, &mut jac);
        let mut out = x.to_vec();
        out.push(sigma_min(&jac, n));
        Ok(out)
    })
}

/// What the 3-D view draws: input q (rows of n, any number of rows); output per
/// row, for frames 1..n, the world transform's rotation (9, row-major) and
/// origin (3): the MDH chain (`robot::mdh_transform`) from the base.
#[no_mangle]
pub extern "C" fn lab_frames() -> i32 {
    compute(|lab, input| {
        let (robot, _, _) = robot_of(lab)?;
        let n = robot.dof();
        if input.len() % n != 0 {
            return Err(format!("q must hold rows of {n} joints, got {} numbers", input.len()));
        }
        let mut out = Vec::with_capacity(input.len() * 12);
        for q in input.chunks_exact(n) {
            let mut t = *robot.base();
            for (j, joint) in robot.joints().iter().enumerate() {
                let m = &joint.mdh;
                let (theta, r) = match m.joint_type {
                    JointType::Revolute => (q[j] + m.theta_offset, m.r_offset),
                    JointType::Prismatic => (m.theta_offset, q[j] + m.r_offset),
                };
                t *= mdh_transform(m.alpha, m.d, theta, r);
                for i in 0..3 {
                    for k in 0..3 {
                        out.push(t[(i, k)]);
                    }
                }
                out.extend([t[(0, 3)], t[(1, 3)], t[(2, 3)]]);
            }
        }
        Ok(out)
    })
}

/// The IGM (the core's `Igm::solve`, default options, restarts included, as
/// `Robot.igm` without options): input the target x, y, z, θ1, θ2, θ3 (Bryant
/// angles) then the seed (n); output q (n), then iterations, residual_p,
/// residual_o, sigma_min, restarts. Refused: the IGM's own message.
#[no_mangle]
pub extern "C" fn lab_igm() -> i32 {
    compute(|lab, input| {
        let (robot, _, igm) = robot_of(lab)?;
        let n = robot.dof();
        if input.len() != 6 + n {
            return Err(format!("the IGM needs a target (6) and a seed ({n}), got {} numbers", input.len()));
        }
        let x: [f64; 6] = input[..6].try_into().expect("6");
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(format!("target[{k}] is not finite: {}", x[k]));
        }
        let seed = joint_vector(&input[6..], n, "q_seed")?;
        let t = kinematics_transform(&x);
        let mut q = vec![0.0; n];
        let rep = igm.solve(robot, &t, seed, &IgmOptions::default(), &mut q).map_err(|mut e| {
            e.target = x; // the pose as typed, as the binding reports it
            Error::from(e).to_string()
        })?;
        q.extend([rep.iterations as f64, rep.residual_p, rep.residual_o, rep.sigma_min, rep.restarts as f64]);
        Ok(q)
    })
}

fn kinematics_transform(x: &[f64; 6]) -> Matrix4<f64> {
    lwrsim_core::robot::transform(&bryant_to_rotation(&[x[3], x[4], x[5]]), &Vector3::new(x[0], x[1], x[2]))
}

/// Reads the input of [`lab_run`] in order.
struct Reader<'a> {
    x: &'a [f64],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, count: usize, what: &str) -> Result<&'a [f64], String> {
        if self.at + count > self.x.len() {
            return Err(format!("the run description ends before {what}"));
        }
        let s = &self.x[self.at..self.at + count];
        self.at += count;
        Ok(s)
    }

    fn one(&mut self, what: &str) -> Result<f64, String> {
        Ok(self.take(1, what)?[0])
    }

    fn count(&mut self, what: &str) -> Result<usize, String> {
        let v = self.one(what)?;
        if !((0.0..=1e9).contains(&v) && v.fract() == 0.0) {
            return Err(format!("{what} must be a whole number >= 0, got {v}"));
        }
        Ok(v as usize)
    }
}

/// A closed-loop joint run on the analytic plant, built as `lwrsim.run` builds it
/// (python/lwrsim/run.py: `build_reference`, `build_controller`, `build_plant`,
/// then `_core.simulate`, whose limits are the plant robot's).
///
/// Input, in order: ts, duration (NaN: the reference's duration + settle),
/// settle, delay_samples, the point count m, the points (m × n), kv (n), ka (n),
/// dwell, the model-error scale of the controller's model, the controller kind (0 PID, 1 computed torque from ω and ζ, 2 computed
/// torque from Kp and Kv); for a PID kp, ki, kd (3 × n), fc, whether it has i_max
/// (0/1), i_max (n), gravity compensation (0/1); for computed torque ω, ζ (or Kp,
/// Kv), 2 × n; then the plant's sub-steps and friction_epsilon. Text: the friction compensation's name (computed
/// torque), a newline, the integrator's name.
///
/// Output: the reference's duration and the sample count. The log stays for
/// [`lab_log_ptr`] and [`lab_summary`] (the samples before the stop when [`STOPPED`]).
#[no_mangle]
pub extern "C" fn lab_run() -> i32 {
    call(|lab| {
        let input = std::mem::take(&mut lab.input);
        let out = run_of(lab, &input);
        lab.input = input;
        lab.log = Log::default();
        match out? {
            (duration, Ok(log)) => {
                lab.output = vec![duration, log.len as f64];
                lab.log = log;
                Ok(OK)
            }
            (duration, Err(e)) => {
                lab.output = vec![duration, 0.0];
                lab.message = e.to_string();
                if let Error::Simulation(s) = e {
                    lab.output[1] = s.log.len as f64;
                    lab.log = *s.log;
                    return Ok(STOPPED);
                }
                Ok(REFUSED)
            }
        }
    })
}

type RunOutcome = (f64, lwrsim_core::Result<Log>);

fn run_of(lab: &mut Lab, input: &[f64]) -> Result<RunOutcome, String> {
    let text = String::from_utf8(lab.text.clone()).map_err(|_| "the run's names are not UTF-8".to_string())?;
    let mut names = text.lines();
    let (friction, integrator) = (names.next().unwrap_or(""), names.next().unwrap_or(""));
    let (robot, _, _) = robot_of(lab)?;
    let robot = robot.clone();
    run(&robot, input, friction, integrator)
}

fn run(robot: &Robot, input: &[f64], friction: &str, integrator: &str) -> Result<RunOutcome, String> {
    let n = robot.dof();
    let mut r = Reader { x: input, at: 0 };
    let ts = r.one("ts")?;
    let duration = r.one("duration")?;
    let settle = r.one("settle")?;
    let delay_samples = r.count("delay_samples")?;
    let m = r.count("the point count")?;
    let points = r.take(m * n, "the points")?;
    let kv = r.take(n, "kv")?;
    let ka = r.take(n, "ka")?;
    let dwell = r.one("dwell")?;
    let scale = r.one("the model error")?;
    let kind = r.count("the controller kind")?;
    let core = |e: Error| e.to_string();
    let reference = JointTrajectory::new(points, n, kv, ka, dwell).map_err(core)?;
    // The controller's model: the plant's robot, its parameters scaled by the model
    // error (Robot.scaled, as Scenario.controller_model makes it).
    let model = if scale != 1.0 {
        let chi: Vec<f64> = robot.parameters().iter().map(|x| x * scale).collect();
        robot.with_parameters(&chi).map_err(core)?
    } else {
        robot.clone()
    };
    // The gains' stability on the sampled loop (docs/model.md §17): the scenario
    // check's rule and message (lwrsim_core::stability), on the analytic plant's hold,
    // with the field it names, so the page refuses what `lwrsim run` refuses.
    let hold = stability::hold_gain(true, false, 1);
    let delay = delay_samples;
    let controller: Box<dyn Controller> = match kind {
        0 => {
            let (kp, ki, kd) = (r.take(n, "kp")?, r.take(n, "ki")?, r.take(n, "kd")?);
            let fc = r.one("fc")?;
            let has_imax = r.one("i_max given")? != 0.0;
            let i_max = r.take(n, "i_max")?;
            let gravity = r.one("gravity_compensation")? != 0.0;
            let pid =
                Pid::new(kp, ki, kd, fc, has_imax.then_some(i_max), gravity.then(|| model.clone())).map_err(core)?;
            // Over the inertias of the plant's robot along the reference points, as the scenario check.
            let inertia = dynamics::inertia_range(robot, &mut Data::new(robot), points);
            let names: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
            if let Some(m) = stability::pid_refusal(&names, kp, ki, kd, &inertia, ts, delay, hold) {
                return Err(format!("field 'controller': {m}"));
            }
            Box::new(pid)
        }
        1 | 2 => {
            let (a, b) = (r.take(n, "omega or kp")?, r.take(n, "zeta or kv")?);
            let friction = FrictionCompensation::parse(friction).map_err(core)?;
            // ω, ζ: the core's check of both, then Kp = ω², Kv = 2ζω (gains_from_omega), as the scenario's.
            let ct = if kind == 1 {
                ComputedTorque::with_omega(model.clone(), a, b, friction)
            } else {
                ComputedTorque::new(model.clone(), a, b, friction)
            };
            let ct = ct.map_err(core)?;
            let ((kp, kv), field) =
                if kind == 1 { (gains_from_omega(a, b), "omega") } else { ((a.to_vec(), b.to_vec()), "kp") };
            if let Some(m) = stability::ctc_refusal(&kp, &kv, ts, delay, hold) {
                return Err(format!("field 'controller.{field}': {m}"));
            }
            Box::new(ct)
        }
        k => return Err(format!("controller kind must be 0 (PID), 1 (computed torque, omega) or 2 (kp, kv), got {k}")),
    };
    let substeps = r.count("substeps")?;
    let friction_epsilon = r.one("friction_epsilon")?;
    if r.at != input.len() {
        return Err(format!("the run description has {} numbers, {} were read", input.len(), r.at));
    }
    let integrator = Integrator::parse(integrator).map_err(core)?;
    let mut plant = AnalyticPlant::new(robot.clone(), integrator, substeps, friction_epsilon).map_err(core)?;
    let mut reference = reference;
    let duration = if duration.is_nan() { reference.duration() + settle } else { duration };
    let mut controller = controller;
    let (tau_max, qd_max) =
        sim::resolve_limits(n, None, None, PlantLimits::Robot(plant.robot()), Some(&model)).map_err(core)?;
    let mut cfg = SimConfig::new(ts, duration, tau_max, qd_max);
    cfg.delay_samples = delay_samples;
    let log = sim::simulate(&mut reference, controller.as_mut(), &mut plant, &cfg);
    Ok((reference.duration(), log))
}

/// Column `column` of a log: 0 t, 1 q_d, 2 qd_d, 3 qdd_d, 4 q, 5 qd, 6 qdd,
/// 7 tau_ctrl, 8 tau_cmd, 9 tau_applied, 10 tau_s, 11 e, 12 ed; (rows × n)
/// row-major except t (rows). None for another index.
fn log_column(l: &Log, column: u32) -> Option<&Vec<f64>> {
    Some(match column {
        0 => &l.t,
        1 => &l.q_d,
        2 => &l.qd_d,
        3 => &l.qdd_d,
        4 => &l.q,
        5 => &l.qd,
        6 => &l.qdd,
        7 => &l.tau_ctrl,
        8 => &l.tau_cmd,
        9 => &l.tau_applied,
        10 => &l.tau_s,
        11 => &l.e,
        12 => &l.ed,
        _ => return None,
    })
}

/// Where column `column` of the last run's log lies in linear memory (see
/// [`log_column`]; null for another index), [`lab_log_len`] numbers long: JS
/// copies it out once, with no copy made here. Valid until the next run.
#[no_mangle]
pub extern "C" fn lab_log_ptr(column: u32) -> *const f64 {
    with(|lab| log_column(&lab.log, column).map_or(std::ptr::null(), |c| c.as_ptr()))
}

/// The length of column `column` of the last run's log (0 for another index).
#[no_mangle]
pub extern "C" fn lab_log_len(column: u32) -> usize {
    with(|lab| log_column(&lab.log, column).map_or(0, Vec::len))
}

/// The last run's figures (the core's `batch::Summary::of`, computed as
/// summary.json's): samples, then per joint max |e|, rms e, max |ė|, rms ė,
/// max |τ_cmd|, clipped samples (6 × n).
#[no_mangle]
pub extern "C" fn lab_summary() -> i32 {
    call(|lab| {
        if lab.log.len == 0 {
            return Err("no run logged yet".into());
        }
        let s = Summary::of(&lab.log);
        let mut out = vec![s.samples as f64];
        for v in
            [&s.max_position_error, &s.rms_position_error, &s.max_velocity_error, &s.rms_velocity_error, &s.max_torque]
        {
            out.extend(v.iter().copied());
        }
        out.extend(s.clipped_samples.iter().map(|c| *c as f64));
        lab.output = out;
        Ok(OK)
    })
}

/// The build's own sin and cos (Rust's `f64::sin`, `f64::cos` as compiled for this
/// target), for the documented comparison with the platform's: input x values;
/// output sin x, cos x per value.
#[no_mangle]
pub extern "C" fn lab_sin_cos() -> i32 {
    call(|lab| {
        lab.output = lab.input.iter().flat_map(|x| [x.sin(), x.cos()]).collect();
        Ok(OK)
    })
}
