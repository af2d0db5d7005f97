//! Forward and differential kinematics of a serial chain (sections 3.6.1-3.6.2).
//!
//! With `x_eff = x^{ref}_{eff}` (3.38) and `s_i` joint `i`'s axis as a unit line (a pure DQ
//! `z_i + eps (o_i x z_i)` in the reference frame), `d x_eff / d q_i = (1/2) s_i x_eff`, so
//! column `i` of the pose Jacobian (3.39) is `vec8((1/2) s_i x_eff)`, and its time derivative
//! (3.40) is `vec8((1/2) (ds_i x_eff + s_i dx_eff))` with `ds_i = xi_{i-1} x s_i` (the twist of
//! the body before joint `i` crossed with the axis) and `dx_eff = (1/2) xi_n x_eff`.

use dq::{DualQuat, PureDualQuat, Quat, UnitDualQuat, Vec3};
use nalgebra::DMatrix;

use crate::chain::{ChainData, SerialChain, SizeError, expand};
use crate::spatial::Motion;

/// `x rot_z(angle)`, with `rot_z = cos(angle/2) + k sin(angle/2)`: half the multiplications of
/// a general DQ product, since `rot_z` has two non-zero coefficients and no dual part.
#[inline]
fn times_rot_z(x: &UnitDualQuat, angle: f64) -> UnitDualQuat {
    let (s, c) = (0.5 * angle).sin_cos();
    // h (c + k s) = c h + s (h k), h k = (-z, y, -x, w) for h = (w, x, y, z)
    let m = |h: &Quat| {
        Quat::new(
            c * h.w - s * h.z,
            c * h.x + s * h.y,
            c * h.y - s * h.x,
            c * h.z + s * h.w,
        )
    };
    UnitDualQuat::new_unchecked(DualQuat::new(m(&x.primary), m(&x.dual)))
}

/// The z axis of the frame of the unit quaternion `r`: the third column of its rotation matrix.
#[inline]
fn z_axis(r: &Quat) -> Vec3 {
    Vec3::new(
        2.0 * (r.x * r.z + r.w * r.y),
        2.0 * (r.y * r.z - r.w * r.x),
        r.w * r.w - r.x * r.x - r.y * r.y + r.z * r.z,
    )
}

#[inline]
fn line_dq(m: &Motion) -> DualQuat {
    PureDualQuat::new(m.w, m.v).dual_quat()
}

#[inline]
fn write_col(j: &mut DMatrix<f64>, col: usize, h: &DualQuat) {
    let (p, d) = (h.primary, h.dual);
    for (row, v) in [p.w, p.x, p.y, p.z, d.w, d.x, d.y, d.z]
        .into_iter()
        .enumerate()
    {
        j[(row, col)] = v;
    }
}

/// Frames of every joint and the end-effector pose at the data's full `q` (already expanded).
pub(crate) fn frames_at_full_q(chain: &SerialChain, data: &mut ChainData) {
    let mut k = chain.params().base;
    data.frames[0] = k;
    for (i, jt) in chain.joints.iter().enumerate() {
        let j = k * jt.pre;
        let o = j.translation();
        let z = z_axis(&j.primary);
        data.axes[i] = Motion {
            w: z,
            v: o.cross(&z),
        };
        // K_i = J_i rot_z(q_i) shares J_i's origin and z axis
        data.origins[i] = o;
        k = times_rot_z(&j, jt.theta + data.q[i]);
        data.frames[i + 1] = k;
    }
    data.ee = k * chain.ee_offset;
}

/// The end-effector pose `x_eff = x^{ref}_0 x^0_1 ... x^{n-1}_n x^n_eff` (3.38), and the frame
/// of every joint (read them with [`ChainData::joint_frame`]).
pub fn forward_kinematics<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
) -> Result<&'d UnitDualQuat, SizeError> {
    chain.check_q(data, q)?;
    expand(chain, q, &mut data.q, true);
    frames_at_full_q(chain, data);
    Ok(&data.ee)
}

/// The analytic pose Jacobian `J = d vec8 x_eff / d q`, 8 x dof (3.39).
pub fn pose_jacobian<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, SizeError> {
    forward_kinematics(chain, data, q)?;
    let x = data.ee.dual_quat();
    for (col, &i) in chain.active_joints().iter().enumerate() {
        let c = (line_dq(&data.axes[i]) * x).scale(0.5);
        write_col(&mut data.jacobian, col, &c);
    }
    Ok(&data.jacobian)
}

/// The pose Jacobian and its analytic time derivative `dJ/dt` along `qd` (3.40); returns
/// `(J, dJ/dt)`.
pub fn pose_jacobian_derivative<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
    qd: &[f64],
) -> Result<(&'d DMatrix<f64>, &'d DMatrix<f64>), SizeError> {
    chain.check("qd", qd)?;
    pose_jacobian(chain, data, q)?;
    expand(chain, qd, &mut data.qd, false);
    let x = data.ee.dual_quat();
    // xi_{i-1}: the twist of the body before joint i; xi_n the end-effector's.
    let mut xi = Motion::ZERO;
    for (i, s) in data.axes.iter().enumerate() {
        data.velocities[i] = xi;
        xi = xi.add_scaled(s, data.qd[i]);
    }
    data.velocities[data.axes.len()] = xi;
    let x_dot = (line_dq(&xi) * x).scale(0.5);
    for (col, &i) in chain.active_joints().iter().enumerate() {
        let s = &data.axes[i];
        let s_dot = data.velocities[i].cross(s);
        let c = (line_dq(&s_dot) * x + line_dq(s) * x_dot).scale(0.5);
        write_col(&mut data.jacobian_dot, col, &c);
    }
    Ok((&data.jacobian, &data.jacobian_dot))
}

/// The geometric Jacobian, 6 x dof: column `i` is `[z_i; z_i x (p_eff - o_i)]` (angular
/// velocity first, then the end-effector point's linear velocity, both in the reference frame).
pub fn geometric_jacobian<'d>(
    chain: &SerialChain,
    data: &'d mut ChainData,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, SizeError> {
    forward_kinematics(chain, data, q)?;
    let p = data.ee.translation();
    for (col, &i) in chain.active_joints().iter().enumerate() {
        let z = data.axes[i].w;
        let v = z.cross(&(p - data.origins[i]));
        for r in 0..3 {
            data.geometric[(r, col)] = z[r];
            data.geometric[(r + 3, col)] = v[r];
        }
    }
    Ok(&data.geometric)
}

/// The DH frame of link `i` (0-based; `x^{ref}_{i+1}` in the thesis's numbering) at the `q` of
/// the last kinematics call, or `None` past the last link.
#[must_use]
pub fn dh_frame(chain: &SerialChain, data: &ChainData, i: usize) -> Option<UnitDualQuat> {
    let jt = chain.joints.get(i)?;
    Some(*data.frames.get(i + 1)? * jt.post)
}
