//! Discrete joint controllers (docs/model.md §15–§16): PID with a filtered derivative of the
//! reference and anti-windup, and the computed-torque law τ = Â(q) w + Ĥ(q, q̇).
//!
//! A controller is called once per period Ts by the closed loop ([`crate::sim`]),
//! which tells it Ts through [`Controller::set_period`] before [`Controller::reset`].

use crate::dynamics::{self, Data, LastInputs, Side};
use crate::error::{Error, Result};
use crate::names::Named;
use crate::plant::Measurement;
use crate::robot::Robot;

pub trait Controller {
    fn reset(&mut self);
    fn command(&mut self, q_d: &[f64], qd_d: &[f64], qdd_d: &[f64], m: &Measurement, tau: &mut [f64]);
    /// The sampling period Ts (s); called by the loop before `reset`. Controllers
    /// without discrete-time state ignore it.
    fn set_period(&mut self, _ts: f64) {}
    /// The number of joints the controller is built for, if it knows (the loop
    /// refuses a mismatch with the plant before starting).
    fn dof_hint(&self) -> Option<usize> {
        None
    }
    /// Why the last command failed, if it did (a controller that cannot compute a
    /// command fills it with NaN; the loop then stops with this message).
    fn failure(&mut self) -> Option<String> {
        None
    }
}

/// The rule for a controller's per-joint gains: `n` entries, each finite and
/// >= 0 (> 0 where `positive`: ω and ζ). Errors name the gain and the joint.
pub fn check_gains(name: &str, x: &[f64], n: usize, positive: bool) -> Result<()> {
    if x.len() != n {
        return Err(Error::Control(format!("{name} must have {n} entries (one per joint), got {}", x.len())));
    }
    for (j, &v) in x.iter().enumerate() {
        if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
            let what = if positive { "finite and > 0" } else { "finite and >= 0" };
            return Err(Error::Control(format!("{name}[{j}] (joint {}) must be {what}, got {v}", j + 1)));
        }
    }
    Ok(())
}

/// Default period until the loop sets it (s).
const DEFAULT_TS: f64 = 1e-3;

/// A PID's settings as [`Pid::gains`] lends them: (Kp, Ki, Kd, cutoff in Hz, integral clamp).
pub type PidGains<'a> = (&'a [f64], &'a [f64], &'a [f64], f64, Option<&'a [f64]>);

/// Per-joint PID (docs/model.md §15):
///
///   e_k = q_d,k - q_k,  I_k = clamp(I_{k-1} + Ts e_k, ±i_max),
///   v_k = a v_{k-1} + (1 - a) (q_d,k - q_d,k-1) / Ts,  a = exp(-2π fc Ts),
///   u_k = Kp e_k + Ki I_k + Kd (v_k - q̇_k)  [+ G(q_k) with a gravity model].
///
/// The derivative filter is the first-order low-pass 2π fc / (s + 2π fc) applied
/// to the backward difference of q_d, discretised with its exact pole. At the first
/// sample it starts from v = q̇_d (the value it converges to), so a run starting in
/// motion gets no derivative kick.
#[derive(Clone, Debug)]
pub struct Pid {
    kp: Vec<f64>,
    ki: Vec<f64>,
    kd: Vec<f64>,
    fc: f64,
    i_max: Option<Vec<f64>>,
    gravity: Option<(Robot, Data)>,
    ts: f64,
    a: f64,
    integral: Vec<f64>,
    v: Vec<f64>,
    q_d_prev: Vec<f64>,
    started: bool,
}

impl Pid {
    pub fn new(
        kp: &[f64],
        ki: &[f64],
        kd: &[f64],
        fc: f64,
        i_max: Option<&[f64]>,
        gravity_model: Option<Robot>,
    ) -> Result<Self> {
        let n = kp.len();
        if n == 0 {
            return Err(Error::Control("kp must have one entry per joint, got none".into()));
        }
        check_gains("kp", kp, n, false)?;
        check_gains("ki", ki, n, false)?;
        check_gains("kd", kd, n, false)?;
        if !(fc.is_finite() && fc > 0.0) {
            return Err(Error::Control(format!("fc (derivative filter cutoff) must be finite and > 0 Hz, got {fc}")));
        }
        if let Some(im) = i_max {
            if im.len() != n {
                return Err(Error::Control(format!("i_max must have {n} entries (one per joint), got {}", im.len())));
            }
            if let Some(j) = im.iter().position(|v| v.is_nan() || *v < 0.0) {
                return Err(Error::Control(format!("i_max[{j}] (joint {}) must be >= 0, got {}", j + 1, im[j])));
            }
        }
        if let Some(r) = &gravity_model {
            if r.dof() != n {
                return Err(Error::Control(format!("gravity_model has {} joints, the gains {n}", r.dof())));
            }
        }
        let mut pid = Pid {
            kp: kp.to_vec(),
            ki: ki.to_vec(),
            kd: kd.to_vec(),
            fc,
            i_max: i_max.map(|x| x.to_vec()),
            gravity: gravity_model.map(|r| {
                let d = Data::new(&r);
                (r, d)
            }),
            ts: DEFAULT_TS,
            a: 0.0,
            integral: vec![0.0; n],
            v: vec![0.0; n],
            q_d_prev: vec![0.0; n],
            started: false,
        };
        pid.set_period(DEFAULT_TS);
        Ok(pid)
    }

    pub fn dof(&self) -> usize {
        self.kp.len()
    }

    /// The integral state I_k (rad·s).
    pub fn integral(&self) -> &[f64] {
        &self.integral
    }

    /// Gains (Kp, Ki, Kd), derivative filter cutoff (Hz) and integral clamp.
    pub fn gains(&self) -> PidGains<'_> {
        (&self.kp, &self.ki, &self.kd, self.fc, self.i_max.as_deref())
    }
}

impl Controller for Pid {
    fn dof_hint(&self) -> Option<usize> {
        Some(self.kp.len())
    }

    fn set_period(&mut self, ts: f64) {
        self.ts = ts;
        self.a = (-2.0 * std::f64::consts::PI * self.fc * ts).exp();
    }

    fn reset(&mut self) {
        self.integral.iter_mut().for_each(|x| *x = 0.0);
        self.v.iter_mut().for_each(|x| *x = 0.0);
        self.started = false;
    }

    fn command(&mut self, q_d: &[f64], qd_d: &[f64], _qdd_d: &[f64], m: &Measurement, tau: &mut [f64]) {
        let n = self.kp.len();
        // First sample: no previous q_d; the filter starts at its steady state.
        let first = !self.started;
        if first {
            self.v.copy_from_slice(qd_d);
            self.q_d_prev.copy_from_slice(q_d);
            self.started = true;
        }
        if let Some((robot, data)) = &mut self.gravity {
            tau.copy_from_slice(dynamics::gravity(robot, data, &m.q));
        } else {
            tau.iter_mut().for_each(|x| *x = 0.0);
        }
        for j in 0..n {
            let e = q_d[j] - m.q[j];
            let mut i = self.integral[j] + self.ts * e;
            if let Some(im) = &self.i_max {
                i = i.clamp(-im[j], im[j]);
            }
            self.integral[j] = i;
            if !first {
                let diff = (q_d[j] - self.q_d_prev[j]) / self.ts;
                self.v[j] = self.a * self.v[j] + (1.0 - self.a) * diff;
                self.q_d_prev[j] = q_d[j];
            }
            tau[j] += self.kp[j] * e + self.ki[j] * i + self.kd[j] * (self.v[j] - m.qd[j]);
        }
    }
}

/// How the computed-torque law compensates friction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrictionCompensation {
    /// Ĥ(q, q̇) with the measured q̇, friction included (the full IDM).
    Model,
    /// Friction terms evaluated on q̇_d (the rest of Ĥ on the measured q̇).
    Desired,
    /// No friction compensation (Fv and Fc dropped from Ĥ).
    None,
}

impl Named for FrictionCompensation {
    const FIELD: &'static str = "friction";
    const VALUES: &'static [Self] =
        &[FrictionCompensation::Model, FrictionCompensation::Desired, FrictionCompensation::None];
    const NAMES: &'static [&'static str] = &["model", "desired", "none"];
}

impl FrictionCompensation {
    pub fn parse(s: &str) -> Result<Self> {
        <Self as Named>::from_name(s).map_err(Error::Control)
    }

    pub fn as_str(&self) -> &'static str {
        Named::name(*self)
    }
}

/// Kp = ω², Kv = 2ζω per joint (docs/model.md §16): the gains that give the error
/// dynamics ë + Kv ė + Kp e = 0 the natural frequency ω and damping ratio ζ.
pub fn gains_from_omega(omega: &[f64], zeta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let kp = omega.iter().map(|w| w * w).collect();
    let kv = omega.iter().zip(zeta).map(|(w, z)| 2.0 * z * w).collect();
    (kp, kv)
}

/// Friction torque at velocity v (motor + link, viscous + Coulomb) of a joint with
/// fv = Fvm + Fvl and fc = Fcm + Fcl.
#[inline(always)]
fn friction(fv: f64, fc: f64, v: f64) -> f64 {
    fv * v + fc * dynamics::sign(v)
}

/// Computed torque (docs/model.md §16): w = q̈_d + Kv (q̇_d - q̇) + Kp (q_d - q),
/// τ = Â(q) w + Ĥ(q, q̇), with the controller's own model. Â w + Ĥ is one IDM
/// call at (q, q̇, w): no inertia matrix is formed.
#[derive(Clone, Debug)]
pub struct ComputedTorque {
    model: Robot,
    data: Data,
    /// (q, q̇, w) of the IDM whose torques data.tau holds: an arm held at rest on
    /// a constant reference repeats them, and skips the IDM.
    idm_at: LastInputs,
    kp: Vec<f64>,
    kv: Vec<f64>,
    friction: FrictionCompensation,
    /// The model's Fvm + Fvl and Fcm + Fcl per joint.
    fv: Vec<f64>,
    fc: Vec<f64>,
    w: Vec<f64>,
}

impl ComputedTorque {
    pub fn new(model: Robot, kp: &[f64], kv: &[f64], friction: FrictionCompensation) -> Result<Self> {
        let n = model.dof();
        check_gains("kp", kp, n, false)?;
        check_gains("kv", kv, n, false)?;
        let data = Data::new(&model);
        let fv = model.joints().iter().map(|j| j.params.fvm + j.params.fvl).collect();
        let fc = model.joints().iter().map(|j| j.params.fcm + j.params.fcl).collect();
        Ok(ComputedTorque {
            model,
            data,
            idm_at: LastInputs::default(),
            kp: kp.to_vec(),
            kv: kv.to_vec(),
            friction,
            fv,
            fc,
            w: vec![0.0; n],
        })
    }

    /// Kp = ω², Kv = 2ζω per joint (error dynamics ë + Kv ė + Kp e = 0).
    pub fn with_omega(model: Robot, omega: &[f64], zeta: &[f64], friction: FrictionCompensation) -> Result<Self> {
        let n = model.dof();
        check_gains("omega", omega, n, true)?;
        check_gains("zeta", zeta, n, true)?;
        let (kp, kv) = gains_from_omega(omega, zeta);
        Self::new(model, &kp, &kv, friction)
    }

    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    pub fn model(&self) -> &Robot {
        &self.model
    }

    pub fn friction(&self) -> FrictionCompensation {
        self.friction
    }

    /// (Kp, Kv).
    pub fn gains(&self) -> (&[f64], &[f64]) {
        (&self.kp, &self.kv)
    }
}

impl Controller for ComputedTorque {
    fn reset(&mut self) {}

    fn dof_hint(&self) -> Option<usize> {
        Some(self.kp.len())
    }

    fn command(&mut self, q_d: &[f64], qd_d: &[f64], qdd_d: &[f64], m: &Measurement, tau: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::isa::has_v3() {
            // SAFETY: this CPU has every feature command_v3 is compiled for.
            return unsafe { self.command_v3(q_d, qd_d, qdd_d, m, tau) };
        }
        self.command_any(q_d, qd_d, qdd_d, m, tau)
    }
}

impl ComputedTorque {
    crate::isa::v3_copy! {
        /// [`Controller::command`] compiled for x86-64-v3 (crate::isa): the same bits, faster.
        pub(crate) unsafe fn command_v3(
            &mut self,
            q_d: &[f64],
            qd_d: &[f64],
            qdd_d: &[f64],
            m: &Measurement,
            tau: &mut [f64],
        ) {
            self.command_any(q_d, qd_d, qdd_d, m, tau)
        }
    }

    /// [`Controller::command`] for any CPU; inlined into each clone with the IDM.
    // Per-joint loops over parallel slices: an index reads clearer than a zip.
    #[allow(clippy::needless_range_loop)]
    #[cfg_attr(target_arch = "x86_64", inline(always))]
    pub(crate) fn command_any(&mut self, q_d: &[f64], qd_d: &[f64], qdd_d: &[f64], m: &Measurement, tau: &mut [f64]) {
        let n = self.kp.len();
        let (q_d, qd_d, qdd_d, q, qd, tau) = (&q_d[..n], &qd_d[..n], &qdd_d[..n], &m.q[..n], &m.qd[..n], &mut tau[..n]);
        let (kp, kv, fv, fc, w) = (&self.kp[..n], &self.kv[..n], &self.fv[..n], &self.fc[..n], &mut self.w[..n]);
        for j in 0..n {
            w[j] = qdd_d[j] + kv[j] * (qd_d[j] - qd[j]) + kp[j] * (q_d[j] - q[j]);
        }
        if self.idm_at.repeat(&[q, qd, w]) {
            tau.copy_from_slice(&self.data.tau[..n]);
        } else {
            tau.copy_from_slice(dynamics::idm_inline(&self.model, &mut self.data, q, qd, w, Side::Motor, None));
        }
        match self.friction {
            FrictionCompensation::Model => {}
            FrictionCompensation::Desired => {
                for j in 0..n {
                    tau[j] += friction(fv[j], fc[j], qd_d[j]) - friction(fv[j], fc[j], qd[j]);
                }
            }
            FrictionCompensation::None => {
                for j in 0..n {
                    tau[j] -= friction(fv[j], fc[j], qd[j]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    /// An LWR-like 7-joint arm (α of 0 and ±π/2, offsets r on joints 3 and 5) with
    /// drives and both sides' friction, so that joints stick and slip.
    fn lwr_like() -> crate::robot::Robot {
        use crate::robot::{Joint, JointType, Limits, LinkParameters, Mdh};
        use std::f64::consts::FRAC_PI_2 as H;
        let alpha = [0.0, H, -H, -H, H, H, -H];
        let r = [0.0, 0.0, 0.4, 0.0, 0.39, 0.0, 0.0];
        let joints = (0..7)
            .map(|j| {
                let x = j as f64;
                let m = 3.0 - 0.3 * x;
                // Ia Fvm Fcm offm XX XY XZ YY YZ ZZ MX MY MZ M Fvl Fcl offl
                let chi = [
                    0.2,
                    0.5,
                    0.8,
                    0.05,
                    0.3,
                    0.01,
                    -0.02,
                    0.28,
                    0.015,
                    0.1,
                    0.01 * x,
                    0.02 * m,
                    -0.1 * m,
                    m,
                    0.3,
                    0.4,
                    -0.03,
                ];
                Joint {
                    name: format!("q{}", j + 1),
                    mdh: Mdh {
                        joint_type: JointType::Revolute,
                        alpha: alpha[j],
                        d: 0.0,
                        theta_offset: 0.0,
                        r_offset: r[j],
                    },
                    params: LinkParameters::from_array(&chi),
                    limits: Limits::default(),
                }
            })
            .collect();
        let eye = nalgebra::Matrix4::identity();
        crate::robot::Robot::new("lwr-like", joints, nalgebra::Vector3::new(0.0, 0.0, -9.81), eye, eye).unwrap()
    }

    /// The x86-64-v3 clones (crate::isa) of the step, with either integrator, and of
    /// the computed-torque command give the baseline's bits, through stick, slip and
    /// reversals.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_v3_clones_give_the_baseline_bits() {
        use super::{ComputedTorque, FrictionCompensation};
        use crate::plant::{AnalyticPlant, Integrator, Plant};
        if !crate::isa::has_v3() {
            eprintln!("this CPU has no x86-64-v3: nothing to compare");
            return;
        }
        for integrator in [Integrator::TimeStepping, Integrator::Rk4] {
            let mut any = AnalyticPlant::new(lwr_like(), integrator, 2, 1e-3).unwrap();
            any.reset(&[0.1, 0.5, -0.2, -1.0, 0.3, 0.6, 0.0], &[0.0; 7]).unwrap();
            let mut v3 = any.clone();
            let mut ctc_any =
                ComputedTorque::new(lwr_like(), &[400.0; 7], &[40.0; 7], FrictionCompensation::Desired).unwrap();
            let mut ctc_v3 = ctc_any.clone();
            let (mut tau_any, mut tau_v3) = ([0.0; 7], [0.0; 7]);
            let mut tau = [0.0; 7];
            let (mut held, mut moving) = (0, 0);
            for k in 0..3000 {
                let t = k as f64 * 1e-3;
                for (j, x) in tau.iter_mut().enumerate() {
                    // Mostly too small to beat the friction, sometimes enough to move.
                    *x = 8.0 * (2.0 * t + j as f64).sin() * (0.7 * t).cos();
                }
                any.step_any(&tau, 1e-3).unwrap();
                // SAFETY: has_v3() said this CPU has the clone's features.
                unsafe { v3.step_v3(&tau, 1e-3) }.unwrap();
                let (a, b) = (any.measurement(), v3.measurement());
                for (x, y) in [(&a.q, &b.q), (&a.qd, &b.qd), (&a.qdd, &b.qdd), (&a.tau_s, &b.tau_s)] {
                    let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(x), bits(y), "{integrator:?}, step {k}");
                }
                let (q_d, qd_d, qdd_d) = ([0.3 * t.sin(); 7], [0.3 * t.cos(); 7], [-0.3 * t.sin(); 7]);
                ctc_any.command_any(&q_d, &qd_d, &qdd_d, a, &mut tau_any);
                // SAFETY: as above.
                unsafe { ctc_v3.command_v3(&q_d, &qd_d, &qdd_d, a, &mut tau_v3) };
                assert_eq!(tau_any.map(f64::to_bits), tau_v3.map(f64::to_bits), "command, step {k}");
                held += a.qd.iter().filter(|v| **v == 0.0).count();
                moving += a.qd.iter().filter(|v| **v != 0.0).count();
            }
            if integrator == Integrator::TimeStepping {
                assert!(held > 300 && moving > 1000, "stick and slip both seen: {held} held, {moving} moving");
            }
        }
    }
}
