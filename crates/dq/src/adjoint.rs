//! Adjoint transformations (3.8), (3.31), (3.32): changing the frame a twist or a wrench is
//! observed in, with or without moving the point it acts at.
//!
//! The two operators differ in what happens to the lever arm (Remark 3.1):
//! - `Ad(r) h = r h r^*` rotates both parts; a wrench keeps its point of actuation (3.31);
//! - `Ad(x) h = x h x^*` also moves the point of actuation: for a wrench `f + eps m` it gives
//!   `Rf + eps (Rm + p x Rf)` (3.32), for a twist `omega + eps v` it gives
//!   `R omega + eps (Rv + p x R omega)`.
//!
//! For `x = x^b_a` (the pose of frame a in frame b), both map a quantity given in frame a to one
//! given in frame b.

use crate::matrices::skew;
use crate::{DualQuat, Mat6, PureDualQuat, UnitDualQuat, UnitQuat};

/// `Ad(r) h = r h r^*` for a pure DQ (3.8), (3.31).
#[inline]
#[must_use]
pub fn ad_rotation(r: &UnitQuat, h: &PureDualQuat) -> PureDualQuat {
    PureDualQuat::new(r.rotate(&h.primary), r.rotate(&h.dual))
}

/// `Ad(x) h = x h x^*` for a pure DQ (3.32): the lever arm `p x R P(h)` is added to the dual part.
#[inline]
#[must_use]
pub fn ad_pose(x: &UnitDualQuat, h: &PureDualQuat) -> PureDualQuat {
    let r = x.rotation();
    let primary = r.rotate(&h.primary);
    let dual = r.rotate(&h.dual) + x.translation().cross(&primary);
    PureDualQuat::new(primary, dual)
}

/// `Ad(x) h = x h x^*` for any DQ, by two DQ products.
#[inline]
#[must_use]
pub fn ad_dual_quat(x: &UnitDualQuat, h: &DualQuat) -> DualQuat {
    *x * *h * x.inverse()
}

/// The 6 x 6 matrix of [`ad_rotation`] on vec6: `diag(R, R)`.
#[must_use]
pub fn ad_rotation_matrix(r: &UnitQuat) -> Mat6 {
    let rm = r.rotation_matrix();
    let mut m = Mat6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rm);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rm);
    m
}

/// The 6 x 6 matrix of [`ad_pose`] on vec6: `[[R, 0], [S(p) R, R]]`.
#[must_use]
pub fn ad_pose_matrix(x: &UnitDualQuat) -> Mat6 {
    let rm = x.rotation().rotation_matrix();
    let mut m = Mat6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rm);
    m.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(skew(&x.translation()) * rm));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rm);
    m
}
