//! The constant matrices of the thesis and the skew operator.
//!
//! The Hamilton operators are methods: [`crate::Quat::hamilton_plus`] (H+4, (3.3)),
//! [`crate::Quat::hamilton_minus`] (H-4, (3.4)), [`crate::DualQuat::hamilton_plus`] (H+8),
//! [`crate::DualQuat::hamilton_minus`] (H-8). The rotation matrix of Lemma C.2 is
//! [`crate::UnitQuat::rotation_matrix`].

use crate::{Mat3, Mat3x4, Mat6, Mat8, Vec3};

/// `S(v)`, the skew-symmetric matrix with `S(v) w = v x w` (3.5).
#[inline]
#[must_use]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(
        0.0, -v[2], v[1], //
        v[2], 0.0, -v[0], //
        -v[1], v[0], 0.0,
    )
}

/// The reducing matrix `Ī = [0 | I3]` (the thesis's "Equation (2)"): `Ī vec4 h = vec3 Im(h)`.
#[inline]
#[must_use]
pub fn reducing() -> Mat3x4 {
    Mat3x4::new(
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// The flipper `I# = [[0, I3], [I3, 0]]` (the thesis's "Equation (1)"): it swaps the two
/// 3-blocks, so that `(vec6 zeta)^T I# vec6 varsigma = omega . m + v . f` is power.
#[inline]
#[must_use]
pub fn flipper() -> Mat6 {
    let mut m = Mat6::zeros();
    for i in 0..3 {
        m[(i, i + 3)] = 1.0;
        m[(i + 3, i)] = 1.0;
    }
    m
}

/// `C8 = diag(1, -1, -1, -1, 1, -1, -1, -1)`: `C8 vec8 h = vec8 h^*`.
#[inline]
#[must_use]
pub fn c8() -> Mat8 {
    Mat8::from_diagonal(&crate::Vec8::from([
        1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0,
    ]))
}

/// `C4 = diag(1, -1, -1, -1)`: `C4 vec4 h = vec4 h^*`.
#[inline]
#[must_use]
pub fn c4() -> crate::Mat4 {
    crate::Mat4::from_diagonal(&crate::Vec4::new(1.0, -1.0, -1.0, -1.0))
}
