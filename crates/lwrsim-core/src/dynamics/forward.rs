//! Forward dynamics q̈ = A⁻¹ (τ - H) by the Cholesky of A (docs/model.md §8), and the
//! bias and inertia from one set of transforms that the plant's integrators use.

use nalgebra::DMatrix;

use super::crba::crba_core;
use super::rnea::{add_joint_terms, rnea_core, wrench_in_frame_n};
use super::{update_mdh, zeros, Data, Side, Wrench};
use crate::error::{Error, Result};
use crate::robot::Robot;

/// Rigid-body bias C(q, q̇) q̇ + G(q) (no friction, drives or offsets) into
/// data.tau and A(q) into data.a, from one set of transforms: what an integrator
/// needs at each stage, for one trigonometric evaluation instead of two.
#[cfg_attr(target_arch = "x86_64", inline(always))] // into the plant's clones (crate::isa)
pub fn bias_and_inertia(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64]) {
    update_mdh(robot, data, q);
    rnea_core(robot, data, qd, &zeros(data.n), true, None);
    crba_core(robot, data);
}

/// Forward dynamics: q̈ = A⁻¹ (τ - H(q, q̇)) for the motor torque τ (docs/model.md §8),
/// into data.qdd; [`Error::SingularInertia`] if A(q) is not positive definite (a
/// non-physical parameter set).
pub fn forward<'a>(
    robot: &Robot,
    data: &'a mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    wrench: Option<&Wrench>,
) -> Result<&'a [f64]> {
    // One set of transforms for H and A.
    update_mdh(robot, data, q);
    let wrench_n = wrench.map(|w| wrench_in_frame_n(robot, data, w));
    rnea_core(robot, data, qd, &zeros(data.n), true, wrench_n);
    add_joint_terms(robot, &mut data.tau, qd, None, Side::Motor);
    let n = data.n;
    for ((h, t), b) in data.h[..n].iter_mut().zip(&tau[..n]).zip(&data.tau[..n]) {
        *h = t - b;
    }
    crba_core(robot, data);
    solve_inertia(data)?;
    Ok(&data.qdd)
}

/// Solves A x = data.h into data.qdd, A already in data.a (which is kept):
/// nalgebra's Cholesky on a preallocated copy (no allocation per call).
fn solve_inertia(data: &mut Data) -> Result<()> {
    let mut l = std::mem::replace(&mut data.chol, DMatrix::zeros(0, 0));
    l.copy_from(&data.a);
    let Some(chol) = l.cholesky() else {
        data.chol = DMatrix::zeros(data.n, data.n);
        return Err(Error::SingularInertia);
    };
    let mut b = nalgebra::DVectorViewMut::from_slice(&mut data.h, data.n);
    chol.solve_mut(&mut b);
    data.qdd.copy_from_slice(&data.h);
    data.chol = chol.unpack();
    Ok(())
}
