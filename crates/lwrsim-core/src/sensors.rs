//! Sensors as a real arm has them: what the controller sees instead of the plant's
//! exact state. Applied by the closed loop ([`crate::sim`]) to either plant's
//! measurement, once per sample k (t = k Ts):
//!
//! - encoders: q_s = Δ round(q / Δ), Δ the encoder step (rad, or m for a prismatic
//!   joint; 2π / counts per revolution);
//! - velocity ([`VelocityEstimate`]): the exact q̇, or the backward difference
//!   d_k = (q_s,k - q_s,k-1) / Ts alone, through a first-order low-pass, or through a
//!   second-order Butterworth low-pass. Every filter starts at its steady state on
//!   the true q̇ at t = 0 (as a controller started on a robot at rest would);
//! - q̈: the backward difference of the estimated velocity (0 at t = 0), the exact
//!   q̈ when the velocity is exact;
//! - joint torque sensors: τ_s + bias + n_k, n_k ~ N(0, σ²) independent per joint
//!   and sample from a seeded ChaCha8 generator (the same seed gives the same run on
//!   every platform), optionally through a first-order low-pass started at the
//!   first sample's value.
//!
//! The first-order low-pass is 2π fc / (s + 2π fc) with its exact pole:
//! y_k = a y_k-1 + (1 - a) x_k, a = exp(-2π fc Ts). The Butterworth filter is the
//! bilinear transform of 1 / (s²/ω² + √2 s/ω + 1) with the cutoff prewarped,
//! K = tan(π fc Ts) (the design of scipy.signal.butter(2, fc, fs=1/Ts)).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{Error, Result};
use crate::names::Named;
use crate::plant::Measurement;

/// How the controller's velocity is obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityEstimate {
    /// The plant's exact q̇.
    Exact,
    /// Backward difference of the encoder positions.
    Difference,
    /// Backward difference through a first-order low-pass of cutoff fc (Hz).
    LowPass { fc: f64 },
    /// Backward difference through a second-order Butterworth low-pass of cutoff fc (Hz).
    Butterworth2 { fc: f64 },
}

/// A velocity estimate as chosen by name (its names beside it, the parser in [`crate::names`]), before
/// its cutoff is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityKind {
    Exact,
    Difference,
    LowPass,
    Butterworth2,
}

impl Named for VelocityKind {
    const FIELD: &'static str = "velocity";
    const VALUES: &'static [Self] =
        &[VelocityKind::Exact, VelocityKind::Difference, VelocityKind::LowPass, VelocityKind::Butterworth2];
    const NAMES: &'static [&'static str] = &["exact", "difference", "lowpass", "butterworth2"];
}

/// The names of the velocity estimates that filter (need a cutoff).
pub fn filtering_velocity_estimates() -> Vec<&'static str> {
    VelocityKind::VALUES.iter().filter(|k| k.filters()).map(|k| k.name()).collect()
}

impl VelocityKind {
    /// Whether the estimate filters, so needs a cutoff fc (Hz).
    pub fn filters(self) -> bool {
        matches!(self, VelocityKind::LowPass | VelocityKind::Butterworth2)
    }

    /// The estimate, with the cutoff `fc` (Hz) where it filters.
    pub fn with_cutoff(self, fc: Option<f64>) -> std::result::Result<VelocityEstimate, String> {
        let need_fc = || fc.ok_or_else(|| format!("velocity = {:?} needs velocity_fc (Hz)", self.name()));
        Ok(match self {
            VelocityKind::Exact => VelocityEstimate::Exact,
            VelocityKind::Difference => VelocityEstimate::Difference,
            VelocityKind::LowPass => VelocityEstimate::LowPass { fc: need_fc()? },
            VelocityKind::Butterworth2 => VelocityEstimate::Butterworth2 { fc: need_fc()? },
        })
    }
}

/// Sensor settings; `SensorConfig::exact(n)` changes nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorConfig {
    /// Encoder step per joint (rad or m; None: exact positions).
    pub encoder_step: Option<Vec<f64>>,
    pub velocity: VelocityEstimate,
    /// Torque-sensor noise standard deviation per joint (N·m).
    pub torque_noise: Vec<f64>,
    /// Torque-sensor bias per joint (N·m).
    pub torque_bias: Vec<f64>,
    /// Cutoff (Hz) of the torque sensors' first-order low-pass (None: unfiltered).
    pub torque_fc: Option<f64>,
    pub seed: u64,
}

impl SensorConfig {
    pub fn exact(n: usize) -> Self {
        SensorConfig {
            encoder_step: None,
            velocity: VelocityEstimate::Exact,
            torque_noise: vec![0.0; n],
            torque_bias: vec![0.0; n],
            torque_fc: None,
            seed: 0,
        }
    }
}

/// Second-order section coefficients (b0, b1, b2, a1, a2), a0 = 1.
pub fn butterworth2(fc: f64, ts: f64) -> [f64; 5] {
    let k = (std::f64::consts::PI * fc * ts).tan();
    let s2 = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + s2 * k + k * k);
    let b0 = k * k * norm;
    [b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - s2 * k + k * k) * norm]
}

/// The sensor models' state over a run.
#[derive(Clone, Debug)]
pub struct Sensors {
    cfg: SensorConfig,
    ts: f64,
    out: Measurement,
    rng: ChaCha8Rng,
    started: bool,
    q_prev: Vec<f64>,
    /// Velocity filter state: first order y; Butterworth direct form II transposed z1, z2.
    y: Vec<f64>,
    z1: Vec<f64>,
    z2: Vec<f64>,
    a_vel: f64,
    sos: [f64; 5],
    a_tau: f64,
}

fn check_per_joint(name: &str, v: &[f64], n: usize, positive: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::Config(format!("sensors.{name} must have {n} entries (one per joint), got {}", v.len())));
    }
    if let Some(j) = v.iter().position(|x| !x.is_finite() || (positive && *x <= 0.0) || (!positive && *x < 0.0)) {
        let what = if positive { "> 0" } else { ">= 0" };
        return Err(Error::Config(format!(
            "sensors.{name}[{j}] (joint {}) must be finite and {what}, got {}",
            j + 1,
            v[j]
        )));
    }
    Ok(())
}

fn check_cutoff(name: &str, fc: f64, ts: f64) -> Result<()> {
    if !(fc.is_finite() && fc > 0.0 && fc < 0.5 / ts) {
        return Err(Error::Config(format!(
            "sensors.{name} = {fc} Hz must be > 0 and below the Nyquist frequency {} Hz",
            0.5 / ts
        )));
    }
    Ok(())
}

impl Sensors {
    /// Checks the settings against n joints and Ts; empty torque noise or bias
    /// lists mean zeros.
    pub fn new(cfg: &SensorConfig, n: usize, ts: f64) -> Result<Self> {
        let mut cfg = cfg.clone();
        for v in [&mut cfg.torque_noise, &mut cfg.torque_bias] {
            if v.is_empty() {
                *v = vec![0.0; n];
            }
        }
        let cfg = &cfg;
        if let Some(step) = &cfg.encoder_step {
            check_per_joint("encoder_step", step, n, true)?;
        }
        check_per_joint("torque_noise", &cfg.torque_noise, n, false)?;
        if cfg.torque_bias.len() != n || cfg.torque_bias.iter().any(|x| !x.is_finite()) {
            return Err(Error::Config(format!("sensors.torque_bias must be {n} finite numbers")));
        }
        let (mut a_vel, mut sos) = (0.0, [0.0; 5]);
        match cfg.velocity {
            VelocityEstimate::LowPass { fc } => {
                check_cutoff("velocity_fc", fc, ts)?;
                a_vel = (-2.0 * std::f64::consts::PI * fc * ts).exp();
            }
            VelocityEstimate::Butterworth2 { fc } => {
                check_cutoff("velocity_fc", fc, ts)?;
                sos = butterworth2(fc, ts);
            }
            _ => {}
        }
        let a_tau = match cfg.torque_fc {
            Some(fc) => {
                check_cutoff("torque_fc", fc, ts)?;
                (-2.0 * std::f64::consts::PI * fc * ts).exp()
            }
            None => 0.0,
        };
        let z = || vec![0.0; n];
        Ok(Sensors {
            cfg: cfg.clone(),
            ts,
            out: Measurement::zeros(n),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            started: false,
            q_prev: z(),
            y: z(),
            z1: z(),
            z2: z(),
            a_vel,
            sos,
            a_tau,
        })
    }

    /// Back to the state before the first sample (same seed, same noise).
    pub fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        self.started = false;
    }

    /// What the sensors report for the plant's true measurement `m` at the next sample.
    pub fn sense(&mut self, m: &Measurement) -> &Measurement {
        let n = m.q.len();
        let first = !self.started;
        self.started = true;
        let out = &mut self.out;
        for j in 0..n {
            out.q[j] = match &self.cfg.encoder_step {
                Some(step) => step[j] * (m.q[j] / step[j]).round(),
                None => m.q[j],
            };
        }
        let [b0, b1, b2, a1, a2] = self.sos;
        for j in 0..n {
            let v_prev = out.qd[j];
            let v = if first {
                // Steady state on the true velocity: y = v0, and the Butterworth
                // transposed-form state that holds the output at v0.
                self.y[j] = m.qd[j];
                self.z1[j] = (b1 + b2 - a1 - a2) * m.qd[j];
                self.z2[j] = (b2 - a2) * m.qd[j];
                m.qd[j]
            } else {
                let d = (out.q[j] - self.q_prev[j]) / self.ts;
                match self.cfg.velocity {
                    VelocityEstimate::Exact => m.qd[j],
                    VelocityEstimate::Difference => d,
                    VelocityEstimate::LowPass { .. } => {
                        self.y[j] = self.a_vel * self.y[j] + (1.0 - self.a_vel) * d;
                        self.y[j]
                    }
                    VelocityEstimate::Butterworth2 { .. } => {
                        let y = b0 * d + self.z1[j];
                        self.z1[j] = b1 * d - a1 * y + self.z2[j];
                        self.z2[j] = b2 * d - a2 * y;
                        y
                    }
                }
            };
            out.qd[j] = v;
            out.qdd[j] = match self.cfg.velocity {
                VelocityEstimate::Exact => m.qdd[j],
                _ if first => 0.0,
                _ => (v - v_prev) / self.ts,
            };
            self.q_prev[j] = out.q[j];
        }
        for j in 0..n {
            let sigma = self.cfg.torque_noise[j];
            let noise = if sigma > 0.0 {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                sigma * z
            } else {
                0.0
            };
            let x = m.tau_s[j] + self.cfg.torque_bias[j] + noise;
            out.tau_s[j] = if first || self.cfg.torque_fc.is_none() {
                x
            } else {
                self.a_tau * out.tau_s[j] + (1.0 - self.a_tau) * x
            };
        }
        &self.out
    }
}
