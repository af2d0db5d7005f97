//! The holonomic mobile base (section 3.6.4): `q_base = [x, y, phi]`,
//! `x_base = r + eps (1/2) p r`, `p = i x + j y`, `r = cos(phi/2) + k sin(phi/2)` (3.44).

use dq::{DualQuat, Quat, UnitDualQuat, UnitQuat, Vec3};
use nalgebra::SMatrix;

/// 8 x 3 matrix, the base's Jacobian.
pub type BaseJacobian = SMatrix<f64, 8, 3>;

/// `x_base` (3.44).
#[must_use]
pub fn base_pose(q_base: &[f64; 3]) -> UnitDualQuat {
    let (s, c) = (0.5 * q_base[2]).sin_cos();
    let r = UnitQuat::new_unchecked(Quat::new(c, 0.0, 0.0, s));
    UnitDualQuat::from_rotation_translation(&r, &Vec3::new(q_base[0], q_base[1], 0.0))
}

fn set_col(j: &mut BaseJacobian, c: usize, h: &DualQuat) {
    for (r, v) in h.vec8().iter().enumerate() {
        j[(r, c)] = *v;
    }
}

/// `J_base = d vec8 x_base / d q_base` (3.45): the columns are `(1/2) eps i r`,
/// `(1/2) eps j r` and `(1/2) k r + eps (1/4) p k r`.
#[must_use]
pub fn base_jacobian(q_base: &[f64; 3]) -> BaseJacobian {
    let x = base_pose(q_base);
    let r = x.rotation().quat();
    let p = Quat::new(0.0, q_base[0], q_base[1], 0.0);
    let mut j = BaseJacobian::zeros();
    set_col(
        &mut j,
        0,
        &DualQuat::new(Quat::ZERO, (Quat::I * r).scale(0.5)),
    );
    set_col(
        &mut j,
        1,
        &DualQuat::new(Quat::ZERO, (Quat::J * r).scale(0.5)),
    );
    let kr = Quat::K * r;
    set_col(
        &mut j,
        2,
        &DualQuat::new(kr.scale(0.5), (p * kr).scale(0.25)),
    );
    j
}

/// `d J_base / dt` along `qd_base`.
#[must_use]
pub fn base_jacobian_derivative(q_base: &[f64; 3], qd_base: &[f64; 3]) -> BaseJacobian {
    let x = base_pose(q_base);
    let r = x.rotation().quat();
    let r_dot = (Quat::K * r).scale(0.5 * qd_base[2]);
    let p = Quat::new(0.0, q_base[0], q_base[1], 0.0);
    let p_dot = Quat::new(0.0, qd_base[0], qd_base[1], 0.0);
    let mut j = BaseJacobian::zeros();
    set_col(
        &mut j,
        0,
        &DualQuat::new(Quat::ZERO, (Quat::I * r_dot).scale(0.5)),
    );
    set_col(
        &mut j,
        1,
        &DualQuat::new(Quat::ZERO, (Quat::J * r_dot).scale(0.5)),
    );
    let kr = Quat::K * r;
    let kr_dot = Quat::K * r_dot;
    set_col(
        &mut j,
        2,
        &DualQuat::new(kr_dot.scale(0.5), (p_dot * kr + p * kr_dot).scale(0.25)),
    );
    j
}
