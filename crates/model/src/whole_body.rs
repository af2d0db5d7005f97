//! The whole body of a bimanual mobile manipulator (section 3.6.5): a holonomic base and two
//! arms, serialized through the absolute variable, `x_ba = x_base x^base_abs` (3.46), over
//! `q_wb = [q_base; q_right; q_left]`, with `J_ba = [H-8(x^base_abs) J_base | H+8(x_base)
//! J^base_abs]` (3.47).

use dq::{DualQuat, UnitDualQuat, Vec3};
use nalgebra::DMatrix;

use crate::chain::{ChainData, SerialChain, SizeError};
use crate::cooperative::{
    absolute_jacobian, absolute_jacobian_derivative, relative_jacobian,
    relative_jacobian_derivative, relative_pose,
};
use crate::kinematics::{pose_jacobian, pose_jacobian_derivative};
use crate::mobile::{base_jacobian, base_jacobian_derivative, base_pose};

/// A holonomic base `[x, y, phi]` carrying a right and a left arm, each a [`SerialChain`] whose
/// reference frame is the platform's (its base is the arm's mount).
#[derive(Clone, Debug)]
pub struct BimanualMobile {
    name: String,
    right: SerialChain,
    left: SerialChain,
    base_velocity: Vec3,
}

impl BimanualMobile {
    /// Two arms on one holonomic base; `base_velocity` limits `[vx, vy, wz]`.
    #[must_use]
    pub fn new(
        name: String,
        right: SerialChain,
        left: SerialChain,
        base_velocity: Vec3,
    ) -> BimanualMobile {
        BimanualMobile {
            name,
            right,
            left,
            base_velocity,
        }
    }

    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The right arm (platform frame).
    #[must_use]
    pub fn right(&self) -> &SerialChain {
        &self.right
    }

    /// The left arm (platform frame).
    #[must_use]
    pub fn left(&self) -> &SerialChain {
        &self.left
    }

    /// The base's speed limits `[vx, vy, wz]`.
    #[must_use]
    pub fn base_velocity_limits(&self) -> Vec3 {
        self.base_velocity
    }

    /// Degrees of freedom: 3 for the base plus both arms'.
    #[must_use]
    pub fn dof(&self) -> usize {
        3 + self.right.dof() + self.left.dof()
    }
}

/// The working memory and outputs of [`whole_body_kinematics`].
#[derive(Clone, Debug)]
pub struct BimanualMobileData {
    /// The right arm's data (platform frame).
    pub right: ChainData,
    /// The left arm's data (platform frame).
    pub left: ChainData,
    /// `x_base` (3.44).
    pub base_pose: UnitDualQuat,
    /// The right end-effector in the world frame.
    pub right_pose: UnitDualQuat,
    /// The left end-effector in the world frame.
    pub left_pose: UnitDualQuat,
    /// `x_rel` (3.41), the same in every frame.
    pub relative_pose: UnitDualQuat,
    /// `x^base_abs` (3.42), in the platform frame.
    pub absolute_pose_in_base: UnitDualQuat,
    /// `x_ba = x_base x^base_abs` (3.46), in the world frame.
    pub absolute_pose: UnitDualQuat,
    /// `J_ba`, 8 x dof (3.47).
    pub absolute_jacobian: DMatrix<f64>,
    /// `J_rel` over `q_wb`, 8 x dof, zero base columns (3.43).
    pub relative_jacobian: DMatrix<f64>,
    /// `dJ_ba/dt`, 8 x dof (after [`whole_body_kinematics_derivative`]).
    pub absolute_jacobian_dot: DMatrix<f64>,
    /// `dJ_rel/dt`, 8 x dof (after [`whole_body_kinematics_derivative`]).
    pub relative_jacobian_dot: DMatrix<f64>,
    arms_rel: DMatrix<f64>,
    arms_abs: DMatrix<f64>,
    arms_rel_dot: DMatrix<f64>,
    arms_abs_dot: DMatrix<f64>,
}

impl BimanualMobileData {
    /// Allocates the working memory for `robot`.
    #[must_use]
    pub fn new(robot: &BimanualMobile) -> BimanualMobileData {
        let n = robot.dof();
        let na = n - 3;
        BimanualMobileData {
            right: ChainData::new(&robot.right),
            left: ChainData::new(&robot.left),
            base_pose: UnitDualQuat::IDENTITY,
            right_pose: UnitDualQuat::IDENTITY,
            left_pose: UnitDualQuat::IDENTITY,
            relative_pose: UnitDualQuat::IDENTITY,
            absolute_pose_in_base: UnitDualQuat::IDENTITY,
            absolute_pose: UnitDualQuat::IDENTITY,
            absolute_jacobian: DMatrix::zeros(8, n),
            relative_jacobian: DMatrix::zeros(8, n),
            absolute_jacobian_dot: DMatrix::zeros(8, n),
            relative_jacobian_dot: DMatrix::zeros(8, n),
            arms_rel: DMatrix::zeros(8, na),
            arms_abs: DMatrix::zeros(8, na),
            arms_rel_dot: DMatrix::zeros(8, na),
            arms_abs_dot: DMatrix::zeros(8, na),
        }
    }
}

fn split(q: &[f64], nr: usize) -> ([f64; 3], &[f64], &[f64]) {
    ([q[0], q[1], q[2]], &q[3..3 + nr], &q[3 + nr..])
}

fn check(robot: &BimanualMobile, argument: &'static str, v: &[f64]) -> Result<(), SizeError> {
    if v.len() == robot.dof() {
        Ok(())
    } else {
        Err(SizeError {
            argument,
            expected: robot.dof(),
            got: v.len(),
        })
    }
}

/// Poses and Jacobians of the whole body at `q_wb = [x, y, phi, q_right, q_left]`.
pub fn whole_body_kinematics<'d>(
    robot: &BimanualMobile,
    data: &'d mut BimanualMobileData,
    q_wb: &[f64],
) -> Result<&'d BimanualMobileData, SizeError> {
    check(robot, "q_wb", q_wb)?;
    let nr = robot.right.dof();
    let (qb, qr, ql) = split(q_wb, nr);
    pose_jacobian(&robot.right, &mut data.right, qr)?;
    pose_jacobian(&robot.left, &mut data.left, ql)?;
    let xr = *data.right.end_effector();
    let xl = *data.left.end_effector();
    let x_rel = relative_pose(&xr, &xl);
    relative_jacobian(
        &xr,
        data.right.jacobian(),
        &xl,
        data.left.jacobian(),
        &mut data.arms_rel,
    );
    absolute_jacobian(
        &xr,
        data.right.jacobian(),
        &x_rel,
        &data.arms_rel,
        &mut data.arms_abs,
    );
    let x_abs = xr * x_rel.powf(0.5);
    let xb = base_pose(&qb);
    let jb = base_jacobian(&qb);
    let a = x_abs.hamilton_minus() * jb;
    let b = xb.hamilton_plus();
    data.absolute_jacobian.fill(0.0);
    data.relative_jacobian.fill(0.0);
    for r in 0..8 {
        for c in 0..3 {
            data.absolute_jacobian[(r, c)] = a[(r, c)];
        }
    }
    for c in 0..data.arms_abs.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for k in 0..8 {
                s += b[(r, k)] * data.arms_abs[(k, c)];
            }
            data.absolute_jacobian[(r, 3 + c)] = s;
            data.relative_jacobian[(r, 3 + c)] = data.arms_rel[(r, c)];
        }
    }
    data.base_pose = xb;
    data.right_pose = xb * xr;
    data.left_pose = xb * xl;
    data.relative_pose = x_rel;
    data.absolute_pose_in_base = x_abs;
    data.absolute_pose = xb * x_abs;
    Ok(data)
}

/// [`whole_body_kinematics`] and the time derivatives of both Jacobians along `qd_wb`.
pub fn whole_body_kinematics_derivative<'d>(
    robot: &BimanualMobile,
    data: &'d mut BimanualMobileData,
    q_wb: &[f64],
    qd_wb: &[f64],
) -> Result<&'d BimanualMobileData, SizeError> {
    check(robot, "qd_wb", qd_wb)?;
    whole_body_kinematics(robot, data, q_wb)?;
    let nr = robot.right.dof();
    let (qb, qr, ql) = split(q_wb, nr);
    let (qdb, qdr, qdl) = split(qd_wb, nr);
    pose_jacobian_derivative(&robot.right, &mut data.right, qr, qdr)?;
    pose_jacobian_derivative(&robot.left, &mut data.left, ql, qdl)?;
    let xr = *data.right.end_effector();
    let xl = *data.left.end_effector();
    let dxr = times(data.right.jacobian(), qdr, 0);
    let dxl = times(data.left.jacobian(), qdl, 0);
    let x_rel = data.relative_pose;
    let dx_rel = xr.conj() * dxl + dxr.conj() * xl.dual_quat();
    relative_jacobian_derivative(
        &xr,
        &dxr,
        data.right.jacobian(),
        data.right.jacobian_dot(),
        &xl,
        &dxl,
        data.left.jacobian(),
        data.left.jacobian_dot(),
        &mut data.arms_rel_dot,
    );
    absolute_jacobian_derivative(
        &xr,
        &dxr,
        data.right.jacobian(),
        data.right.jacobian_dot(),
        &x_rel,
        &dx_rel,
        &data.arms_rel,
        &data.arms_rel_dot,
        &mut data.arms_abs_dot,
    );
    let x_abs = data.absolute_pose_in_base;
    let dx_abs = times(&data.arms_abs, &qd_wb[3..], 0);
    let xb = data.base_pose;
    let jb = base_jacobian(&qb);
    let jb_dot = base_jacobian_derivative(&qb, &qdb);
    let dxb = DualQuat::from_vec8(&(jb * nalgebra::Vector3::from(qdb)));
    let a = dx_abs.hamilton_minus() * jb + x_abs.hamilton_minus() * jb_dot;
    let hp = xb.hamilton_plus();
    let hp_dot = dxb.hamilton_plus();
    data.absolute_jacobian_dot.fill(0.0);
    data.relative_jacobian_dot.fill(0.0);
    for r in 0..8 {
        for c in 0..3 {
            data.absolute_jacobian_dot[(r, c)] = a[(r, c)];
        }
    }
    for c in 0..data.arms_abs.ncols() {
        for r in 0..8 {
            let mut s = 0.0;
            for k in 0..8 {
                s +=
                    hp_dot[(r, k)] * data.arms_abs[(k, c)] + hp[(r, k)] * data.arms_abs_dot[(k, c)];
            }
            data.absolute_jacobian_dot[(r, 3 + c)] = s;
            data.relative_jacobian_dot[(r, 3 + c)] = data.arms_rel_dot[(r, c)];
        }
    }
    Ok(data)
}

/// `vec8 dx = J v` as a DQ (columns `col0..` of `j` against `v`).
fn times(j: &DMatrix<f64>, v: &[f64], col0: usize) -> DualQuat {
    let mut out = dq::Vec8::zeros();
    for (c, vc) in v.iter().enumerate() {
        for r in 0..8 {
            out[r] += j[(r, col0 + c)] * vc;
        }
    }
    DualQuat::from_vec8(&out)
}
