//! The inertia matrix A(q) = M(q) + diag(Ia) by composite rigid bodies (docs/model.md §8).

use nalgebra::{DMatrix, Vector3};

use super::{update_mdh, Data};
use crate::robot::Robot;

/// Inertia matrix A(q) = M(q) + diag(Ia), by composite rigid bodies, into data.a.
pub fn inertia<'a>(robot: &Robot, data: &'a mut Data, q: &[f64]) -> &'a DMatrix<f64> {
    update_mdh(robot, data, q);
    crba_core(robot, data);
    &data.a
}

/// Composite rigid bodies on the factored transforms already in data.
#[inline(always)]
pub(super) fn crba_core(robot: &Robot, data: &mut Data) {
    let n = data.n;
    let (geo, joints) = (&robot.geometry()[..n], &robot.joints()[..n]);
    let (rot, pos, lever0) = (&data.mrot[..n], &data.mpos[..n], &data.mlever0[..n]);
    let (cm, cms, cj) = (&mut data.cm[..n], &mut data.cms[..n], &mut data.cj[..n]);
    // Composite inertia of links j..n about O_j in frame j: mass, first moment,
    // tensor (xx, xy, xz, yy, yz, zz).
    for j in (0..n).rev() {
        let p = &joints[j].params;
        let t = &p.inertia;
        let mut m = p.mass;
        let mut s = p.ms;
        let mut c = [t[(0, 0)], t[(0, 1)], t[(0, 2)], t[(1, 1)], t[(1, 2)], t[(2, 2)]];
        if j + 1 < n {
            let (r, pp, m1) = (&rot[j + 1], &pos[j + 1], cm[j + 1]);
            let s1 = r.mul(&cms[j + 1]);
            let c1 = r.congruence(&cj[j + 1]);
            // Parallel-axis shift from O_{j+1} to O_j:
            // -[p]×[s]× - [s]×[p]× - m [p]×[p]× = 2(p·u) I - (u pᵀ + p uᵀ), u = s + m p / 2.
            let u = s1 + pp * (0.5 * m1);
            let d = 2.0 * pp.dot(&u);
            c[0] += c1[0] + d - 2.0 * u.x * pp.x;
            c[1] += c1[1] - (u.x * pp.y + pp.x * u.y);
            c[2] += c1[2] - (u.x * pp.z + pp.x * u.z);
            c[3] += c1[3] + d - 2.0 * u.y * pp.y;
            c[4] += c1[4] - (u.y * pp.z + pp.y * u.z);
            c[5] += c1[5] + d - 2.0 * u.z * pp.z;
            s += s1 + pp * m1;
            m += m1;
        }
        cm[j] = m;
        cms[j] = s;
        cj[j] = c;
    }
    // A's column-major buffer (n × n): one bounds check an entry, where the matrix's
    // (i, j) index checks both.
    let a = &mut data.a.as_mut_slice()[..n * n];
    for j in 0..n {
        // Wrench at O_j needed to give joint j a unit acceleration from rest.
        let (mut f, mut m) = if geo[j].revolute {
            (Vector3::new(-cms[j].y, cms[j].x, 0.0), Vector3::new(cj[j][2], cj[j][4], cj[j][5]))
        } else {
            (Vector3::new(0.0, 0.0, cm[j]), Vector3::new(cms[j].y, -cms[j].x, 0.0))
        };
        let own = if geo[j].revolute { m.z } else { f.z };
        a[j * n + j] = own + joints[j].params.ia;
        for i in (0..j).rev() {
            f = rot[i + 1].mul(&f);
            m = rot[i + 1].mul(&m);
            if !lever0[i + 1] {
                m += pos[i + 1].cross(&f);
            }
            let v = if geo[i].revolute { m.z } else { f.z };
            a[j * n + i] = v;
            a[i * n + j] = v;
        }
    }
}

/// The smallest and largest inertia each joint sees along a reference: the
/// diagonal of A(q) ([`inertia`]) over the points (rows of n), for
/// `stability::pid_refusal`.
pub fn inertia_range(robot: &Robot, data: &mut Data, points: &[f64]) -> Vec<[f64; 2]> {
    let n = robot.dof();
    let mut range = vec![[f64::INFINITY, f64::NEG_INFINITY]; n];
    for q in points.chunks_exact(n) {
        let a = inertia(robot, data, q);
        for (j, r) in range.iter_mut().enumerate() {
            r[0] = r[0].min(a[(j, j)]);
            r[1] = r[1].max(a[(j, j)]);
        }
    }
    range
}
