//! The periodic excitation trajectory of identification (docs/identification.md):
//! per joint, a finite Fourier series of the velocity,
//!
//! ```text
//! q̇_j(t) = Σ_l a_jl cos(l ω t) + b_jl sin(l ω t),      ω = 2π / period,
//! q_j(t)  = q0_j + Σ_l (a_jl sin(l ω t) − b_jl cos(l ω t)) / (l ω),
//! q̈_j(t) = Σ_l l ω (b_jl cos(l ω t) − a_jl sin(l ω t)),
//! ```
//!
//! repeated `periods` times and held at its end (a `Reference`).

use crate::error::{Error, Result};
use crate::trajectory::Reference;

#[derive(Clone, Debug, PartialEq)]
pub struct FourierTrajectory {
    period: f64,
    periods: usize,
    n: usize,
    harmonics: usize,
    /// (n, L) row-major velocity amplitudes of the cosines and the sines (rad/s).
    a: Vec<f64>,
    b: Vec<f64>,
    q0: Vec<f64>,
    /// Per harmonic: sin and cos of l ω t at the time last asked (one evaluation per call).
    sc: Vec<(f64, f64)>,
}

impl FourierTrajectory {
    /// `a`, `b`: n × L (row-major), `q0`: n offsets; `period` > 0 s, `periods` ≥ 1.
    pub fn new(period: f64, a: &[f64], b: &[f64], q0: &[f64], periods: usize) -> Result<Self> {
        let n = q0.len();
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::Trajectory(format!("the Fourier period must be finite and > 0 s, got {period}")));
        }
        if periods == 0 {
            return Err(Error::Trajectory("the Fourier trajectory needs at least one period".into()));
        }
        if n == 0 || a.len() != b.len() || a.is_empty() || !a.len().is_multiple_of(n) {
            return Err(Error::Trajectory(format!(
                "the Fourier coefficients a and b must both be n × L with n = {n} offsets (got {} and {} values)",
                a.len(),
                b.len()
            )));
        }
        for (name, v) in [("a", a), ("b", b), ("offset", q0)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::Trajectory(format!("the Fourier {name}[{i}] is {} (must be finite)", v[i])));
            }
        }
        let harmonics = a.len() / n;
        Ok(FourierTrajectory {
            period,
            periods,
            n,
            harmonics,
            a: a.to_vec(),
            b: b.to_vec(),
            q0: q0.to_vec(),
            sc: vec![(0.0, 0.0); harmonics],
        })
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    pub fn periods(&self) -> usize {
        self.periods
    }

    pub fn harmonics(&self) -> usize {
        self.harmonics
    }

    pub fn dof(&self) -> usize {
        self.n
    }

    pub fn offsets(&self) -> &[f64] {
        &self.q0
    }

    /// a and b, each n × L row-major.
    pub fn coefficients(&self) -> (&[f64], &[f64]) {
        (&self.a, &self.b)
    }

    pub fn duration(&self) -> f64 {
        self.period * self.periods as f64
    }

    /// q, q̇, q̈ at time t (s), held at the ends of [0, duration].
    pub fn evaluate(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let t = t.clamp(0.0, self.duration());
        let w = 2.0 * std::f64::consts::PI / self.period;
        // sin and cos of each harmonic once, shared by the joints.
        for (l, sc) in self.sc.iter_mut().enumerate() {
            *sc = ((l + 1) as f64 * w * t).sin_cos();
        }
        let big_l = self.harmonics;
        for j in 0..self.n {
            let (mut p, mut v, mut acc) = (self.q0[j], 0.0, 0.0);
            for (l, &(s, c)) in self.sc.iter().enumerate() {
                let lw = (l + 1) as f64 * w;
                let (a, b) = (self.a[j * big_l + l], self.b[j * big_l + l]);
                p += (a * s - b * c) / lw;
                v += a * c + b * s;
                acc += lw * (b * c - a * s);
            }
            q[j] = p;
            qd[j] = v;
            qdd[j] = acc;
        }
    }
}

impl Reference for FourierTrajectory {
    fn dof(&self) -> usize {
        self.n
    }

    fn duration(&self) -> f64 {
        FourierTrajectory::duration(self)
    }

    fn sample(&mut self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        self.evaluate(t, q, qd, qdd);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_and_acceleration_are_the_derivatives() {
        let (a, b) = ([0.3, -0.2, 0.1, 0.05], [0.1, 0.2, -0.3, 0.0]);
        let mut f = FourierTrajectory::new(4.0, &a, &b, &[0.5, -0.1], 2).unwrap();
        let (mut q0, mut q1, mut qd, mut qdd, mut v0, mut v1) =
            ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
        let (t, h) = (1.3, 1e-6);
        f.evaluate(t, &mut q0, &mut v0, &mut qdd);
        f.evaluate(t + h, &mut q1, &mut v1, &mut qd);
        f.evaluate(t + 0.5 * h, &mut [0.0; 2], &mut qd, &mut qdd);
        for j in 0..2 {
            assert!(((q1[j] - q0[j]) / h - qd[j]).abs() < 1e-8);
            assert!(((v1[j] - v0[j]) / h - qdd[j]).abs() < 1e-7);
        }
        // Each period starts where the last ended, held after the end.
        let (mut qa, mut qb) = ([0.0; 2], [0.0; 2]);
        f.evaluate(0.0, &mut qa, &mut v0, &mut qdd);
        f.evaluate(100.0, &mut qb, &mut v1, &mut qdd);
        for j in 0..2 {
            assert!((qa[j] - qb[j]).abs() < 1e-12);
        }
    }
}
