//! Maps between the representations of an orientation (docs/model.md §3, §12, §13): Bryant
//! angles (x-y-z, the pose X of the DGM), and the rotation vector (the exp and log maps
//! of SO(3), the orientation error of the IGM and the geodesic interpolation). Pure
//! functions of 3 × 3 matrices: no robot, no workspace.

use nalgebra::{Matrix3, Vector3};

/// Bryant angles below this |cos θ2| are treated as the representation
/// singularity θ2 = ±π/2, where θ1 is set to 0 (docs/model.md §3).
pub const BRYANT_SINGULAR_COS: f64 = 1e-12;

/// R = Rot(x, θ1) Rot(y, θ2) Rot(z, θ3).
pub fn bryant_to_rotation(theta: &[f64; 3]) -> Matrix3<f64> {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    let (s3, c3) = theta[2].sin_cos();
    Matrix3::new(
        c2 * c3,
        -c2 * s3,
        s2,
        s1 * s2 * c3 + c1 * s3,
        -s1 * s2 * s3 + c1 * c3,
        -s1 * c2,
        -c1 * s2 * c3 + s1 * s3,
        c1 * s2 * s3 + s1 * c3,
        c1 * c2,
    )
}

/// Bryant angles of a rotation matrix, θ2 in [-π/2, π/2]; θ1 = 0 at θ2 = ±π/2.
pub fn rotation_to_bryant(r: &Matrix3<f64>) -> [f64; 3] {
    let (sy, sz) = (r[(1, 0)], r[(2, 0)]);
    let (ny, nz) = (r[(1, 1)], r[(2, 1)]);
    let (ax, ay, az) = (r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    let t1 = if ay.hypot(az) < BRYANT_SINGULAR_COS { 0.0 } else { (-ay).atan2(az) };
    let (s1, c1) = t1.sin_cos();
    let t2 = ax.atan2(-ay * s1 + az * c1);
    let t3 = (c1 * sy + s1 * sz).atan2(c1 * ny + s1 * nz);
    [t1, t2, t3]
}

/// ω = B(θ) θ̇ for Bryant rates.
pub fn bryant_rate_matrix(theta: &[f64; 3]) -> Matrix3<f64> {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    Matrix3::new(1.0, 0.0, s2, 0.0, c1, -s1 * c2, 0.0, s1, c1 * c2)
}

/// Rotation vector of a rotation matrix (the log map), accurate near 0 and π.
pub fn log_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let c = 0.5 * (r.trace() - 1.0);
    let s = v.norm();
    let angle = s.atan2(c);
    if c > -0.7 {
        // sin θ = |v| is accurate here; θ/sin θ → 1 at 0.
        if s < 1e-300 {
            Vector3::zeros()
        } else {
            v * (angle / s)
        }
    } else {
        // Near π the axis comes from the symmetric part: (R + Rᵀ)/2 - c I = (1 - c) a aᵀ.
        let b = 0.5 * (r + r.transpose()) - Matrix3::identity() * c;
        let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
        let mut a: Vector3<f64> = b.column(k).into_owned() / (b[(k, k)] * (1.0 - c)).sqrt();
        if a.dot(&v) < 0.0 {
            a = -a;
        }
        a * angle
    }
}

/// Rotation about the unit axis of `w` by |w| (the exp map).
pub fn exp_rotation(w: &Vector3<f64>) -> Matrix3<f64> {
    nalgebra::Rotation3::new(*w).into_inner()
}
