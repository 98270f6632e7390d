//! The sampled-loop stability of one joint (docs/model.md §17): the spectral
//! radius of the loop's one-period map, below 1 when the loop is stable. The plant
//! is seen through its own integration step: `hold` is how far one period's held
//! acceleration moves the position, in units of ts² (1/2 for an exact
//! integration and for the analytic plant's midpoint drift–kick–drift steps;
//! (s + 1)/(2 s) for s semi-implicit Euler steps, MuJoCo's euler, implicit and
//! implicitfast).

use nalgebra::DMatrix;

/// The hold gain of a plant's step: `analytic` (the core's plant, any integrator)
/// or MuJoCo with `rk4` or not, `substeps` steps per period.
pub fn hold_gain(analytic: bool, rk4: bool, substeps: usize) -> f64 {
    if analytic || rk4 {
        0.5
    } else {
        let s = substeps.max(1) as f64;
        (s + 1.0) / (2.0 * s)
    }
}

/// max |λ| of m; +inf when an entry is not finite (gains so large they overflow).
fn spectral_radius(m: DMatrix<f64>) -> f64 {
    if m.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    m.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The sampled error loop of one joint under computed torque with a perfect model:
/// a double integrator driven through a zero-order hold by w = −kp e − kv ė,
/// delayed by `delay` periods. State: e, ė, then the commands in the delay line.
pub fn ctc_spectral_radius(kp: f64, kv: f64, ts: f64, delay: usize, hold: f64) -> f64 {
    let size = 2 + delay;
    let mut m = DMatrix::zeros(size, size);
    let (b0, b1) = (ts * ts * hold, ts);
    m[(0, 0)] = 1.0;
    m[(0, 1)] = ts;
    m[(1, 1)] = 1.0;
    if delay == 0 {
        m[(0, 0)] -= b0 * kp;
        m[(0, 1)] -= b0 * kv;
        m[(1, 0)] -= b1 * kp;
        m[(1, 1)] -= b1 * kv;
    } else {
        // The oldest command acts now, the newest enters the line.
        m[(0, 2 + delay - 1)] = b0;
        m[(1, 2 + delay - 1)] = b1;
        m[(2, 0)] = -kp;
        m[(2, 1)] = -kv;
        for i in 1..delay {
            m[(2 + i, 2 + i - 1)] = 1.0;
        }
    }
    spectral_radius(m)
}

/// The sampled loop of one joint under the discrete PID of docs/model.md §15, the
/// joint an inertia driven through a zero-order hold and a `delay`-period delay (no
/// friction: the conservative case). State: q, q̇, the integral (when ki > 0; without
/// integral action its state is decoupled, an eigenvalue 1 the loop never sees),
/// then the delay line. Reference 0: u = −(kp + ki ts) q − kd q̇ + ki I_{k−1}.
pub fn pid_spectral_radius(kp: f64, ki: f64, kd: f64, inertia: f64, ts: f64, delay: usize, hold: f64) -> f64 {
    let (b0, b1) = (ts * ts * hold / inertia, ts / inertia);
    let k = [-(kp + ki * ts), -kd, ki];
    let s = if ki > 0.0 { 3 } else { 2 };
    let size = s + delay;
    let mut m = DMatrix::zeros(size, size);
    m[(0, 0)] = 1.0;
    m[(0, 1)] = ts;
    m[(1, 1)] = 1.0;
    if s == 3 {
        m[(2, 0)] = -ts;
        m[(2, 2)] = 1.0;
    }
    if delay == 0 {
        for c in 0..s {
            m[(0, c)] += b0 * k[c];
            m[(1, c)] += b1 * k[c];
        }
    } else {
        m[(0, s + delay - 1)] = b0;
        m[(1, s + delay - 1)] = b1;
        for c in 0..s {
            m[(s, c)] = k[c];
        }
        for i in 1..delay {
            m[(s + i, s + i - 1)] = 1.0;
        }
    }
    spectral_radius(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_double_integrator_without_delay_has_its_closed_form_bound() {
        // No delay, exact hold: stable iff 0 < kp ts² < 2 (kv ts + ...) — check two known points.
        let ts = 1e-3;
        assert!(ctc_spectral_radius(100.0_f64.powi(2), 200.0, ts, 0, 0.5) < 1.0);
        assert!(ctc_spectral_radius(1e7, 1e4, ts, 0, 0.5) > 1.0);
        // Without gains the double integrator sits on the unit circle.
        assert!((ctc_spectral_radius(0.0, 0.0, ts, 1, 0.5) - 1.0).abs() < 1e-6);
        assert_eq!(ctc_spectral_radius(f64::INFINITY, 1.0, ts, 1, 0.5), f64::INFINITY);
    }
}
