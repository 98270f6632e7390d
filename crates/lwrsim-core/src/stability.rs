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

/// `x` written as Python's `format(x, ".{p}g")` writes it (the refusals below are
/// read by the scenario check and by the lab page alike, digit for digit): `p`
/// significant digits, fixed notation while the exponent is in -4..p, else
/// `d.ddde+XX`, trailing zeros dropped.
pub fn format_g(x: f64, p: usize) -> String {
    let p = p.max(1);
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0".into() } else { "0".into() };
    }
    let sci = format!("{:.*e}", p - 1, x);
    let (mantissa, exp) = sci.split_once('e').expect("an exponent");
    let exp: i32 = exp.parse().expect("a whole exponent");
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if (-4..p as i32).contains(&exp) {
        trim(&format!("{:.*}", (p as i32 - 1 - exp) as usize, x))
    } else {
        format!("{}e{}{:02}", trim(mantissa), if exp < 0 { '-' } else { '+' }, exp.abs())
    }
}

/// The refusal of computed-torque gains (a perfect model, docs/model.md §17): the
/// first joint whose sampled error loop is not stable, as the scenario check and
/// the lab page report it; None when every joint's loop is stable.
pub fn ctc_refusal(kp: &[f64], kv: &[f64], ts: f64, delay: usize, hold: f64) -> Option<String> {
    kp.iter().zip(kv).enumerate().find_map(|(j, (&kp, &kv))| {
        let rho = ctc_spectral_radius(kp, kv, ts, delay, hold);
        (rho >= 1.0).then(|| {
            format!(
                "joint {}: gains Kp = {}, Kv = {} are unstable at Ts = {} s with a {delay}-sample delay and the \
                 plant's own integration step (sampled error loop spectral radius {rho:.3} >= 1); lower omega or Ts",
                j + 1,
                format_g(kp, 4),
                format_g(kv, 4),
                format_g(ts, 6),
            )
        })
    })
}

/// The refusal of PID gains (docs/model.md §15, §17): the first joint whose loop is
/// not stable on the smallest or the largest inertia it sees along the reference
/// (`inertia`: [min, max] per joint, `dynamics::inertia_range`), as the scenario check and
/// the lab page report it; None when every joint's loop is stable.
#[allow(clippy::too_many_arguments)]
pub fn pid_refusal(
    joint_names: &[&str],
    kp: &[f64],
    ki: &[f64],
    kd: &[f64],
    inertia: &[[f64; 2]],
    ts: f64,
    delay: usize,
    hold: f64,
) -> Option<String> {
    for j in 0..kp.len() {
        for &m in &inertia[j] {
            let rho = pid_spectral_radius(kp[j], ki[j], kd[j], m, ts, delay, hold);
            if rho >= 1.0 {
                return Some(format!(
                    "joint {} ({}): gains kp = {}, ki = {}, kd = {} are unstable on an inertia of {} kg*m^2 at \
                     Ts = {} s with a {delay}-sample delay (sampled loop spectral radius {rho:.3} >= 1): lower kd \
                     or kp, or Ts",
                    j + 1,
                    joint_names.get(j).copied().unwrap_or(""),
                    format_g(kp[j], 4),
                    format_g(ki[j], 4),
                    format_g(kd[j], 4),
                    format_g(m, 3),
                    format_g(ts, 6),
                ));
            }
        }
    }
    None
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

    #[test]
    fn format_g_writes_numbers_as_pythons_g_format() {
        // Each pair: Python's format(x, ".{p}g").
        for (x, p, py) in [
            (810000.0, 4, "8.1e+05"),
            (1800.0, 4, "1800"),
            (0.001, 6, "0.001"),
            (1e-5, 6, "1e-05"),
            (123456.0, 6, "123456"),
            (1234567.0, 6, "1.23457e+06"),
            (0.00012345, 3, "0.000123"),
            (2.5, 1, "2"),
            (9.9996, 4, "10"),
            (99995.0, 4, "1e+05"),
            (-1.23456, 3, "-1.23"),
            (0.0, 4, "0"),
            (f64::INFINITY, 4, "inf"),
            (1e300, 4, "1e+300"),
        ] {
            assert_eq!(format_g(x, p), py, "{x} to {p} digits");
        }
    }

    #[test]
    fn a_refusal_names_the_first_unstable_joint() {
        let ts = 1e-3;
        let (kp, kv) = (vec![3600.0, 810000.0], vec![120.0, 1800.0]);
        let m = ctc_refusal(&kp, &kv, ts, 1, 0.5).expect("joint 2 is unstable");
        assert!(
            m.starts_with("joint 2: gains Kp = 8.1e+05, Kv = 1800 are unstable at Ts = 0.001 s with a 1-sample"),
            "{m}"
        );
        assert!(ctc_refusal(&kp[..1], &kv[..1], ts, 1, 0.5).is_none());
        let m = pid_refusal(&["A1"], &[1e7], &[0.0], &[1e4], &[[0.5, 2.0]], ts, 1, 0.5).expect("unstable");
        assert!(
            m.starts_with("joint 1 (A1): gains kp = 1e+07, ki = 0, kd = 1e+04 are unstable on an inertia of 0.5"),
            "{m}"
        );
    }
}
