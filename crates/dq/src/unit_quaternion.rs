//! Unit quaternions `r in S3 = Spin(3)`: rotations (section 3.2).

use core::ops::{Deref, Mul};

use nalgebra::Unit;

use crate::series::sinc;
use crate::unit_dual_quaternion::NotUnitError;
use crate::{Mat3, Quat, Vec3};

/// A unit quaternion `r = cos(phi/2) + n sin(phi/2)`, a rotation of `phi` about the unit axis `n`.
///
/// The unit norm is an invariant of the type: it is built by [`UnitQuat::from_axis_angle`],
/// [`UnitQuat::exp`], [`UnitQuat::new_normalize`] or the checked [`UnitQuat::try_new`]. `r` and
/// `-r` are the same rotation but different elements of Spin(3); nothing here identifies them.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct UnitQuat(Quat);

impl Deref for UnitQuat {
    type Target = Quat;
    #[inline]
    fn deref(&self) -> &Quat {
        &self.0
    }
}

impl Default for UnitQuat {
    fn default() -> Self {
        UnitQuat::IDENTITY
    }
}

impl UnitQuat {
    /// `r = 1`, no rotation.
    pub const IDENTITY: UnitQuat = UnitQuat(Quat::ONE);

    /// Wraps `q` without checking its norm. The caller guarantees `|q| = 1` up to rounding.
    #[inline]
    #[must_use]
    pub const fn new_unchecked(q: Quat) -> UnitQuat {
        UnitQuat(q)
    }

    /// `q / |q|`, or an error when `q` is zero or not finite.
    pub fn new_normalize(q: Quat) -> Result<UnitQuat, NotUnitError> {
        if !q.is_finite() {
            return Err(NotUnitError::NotFinite);
        }
        let n = q.norm();
        if n == 0.0 {
            return Err(NotUnitError::Zero);
        }
        Ok(UnitQuat(q.scale(1.0 / n)))
    }

    /// `q` itself when `| |q| - 1 | <= tol`, else an error naming the norm.
    pub fn try_new(q: Quat, tol: f64) -> Result<UnitQuat, NotUnitError> {
        if !q.is_finite() {
            return Err(NotUnitError::NotFinite);
        }
        let n = q.norm();
        if (n - 1.0).abs() > tol {
            return Err(NotUnitError::PrimaryNorm { norm: n });
        }
        Ok(UnitQuat(q))
    }

    /// `r = cos(phi/2) + n sin(phi/2)` (section 3.2).
    #[must_use]
    pub fn from_axis_angle(axis: &Unit<Vec3>, phi: f64) -> UnitQuat {
        let (s, c) = (0.5 * phi).sin_cos();
        UnitQuat(Quat::new(c, s * axis[0], s * axis[1], s * axis[2]))
    }

    /// The unit quaternion of a rotation matrix (Shepperd's method, always the branch with the
    /// largest pivot). The result has `Re(r) >= 0`. `m` is assumed orthonormal.
    #[must_use]
    pub fn from_rotation_matrix(m: &Mat3) -> UnitQuat {
        let t = m.trace();
        let q = if t >= m[(0, 0)] && t >= m[(1, 1)] && t >= m[(2, 2)] {
            let s = (1.0 + t).sqrt() * 2.0;
            Quat::new(
                0.25 * s,
                (m[(2, 1)] - m[(1, 2)]) / s,
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(1, 0)] - m[(0, 1)]) / s,
            )
        } else if m[(0, 0)] >= m[(1, 1)] && m[(0, 0)] >= m[(2, 2)] {
            let s = (1.0 + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]).sqrt() * 2.0;
            Quat::new(
                (m[(2, 1)] - m[(1, 2)]) / s,
                0.25 * s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
            )
        } else if m[(1, 1)] >= m[(2, 2)] {
            let s = (1.0 - m[(0, 0)] + m[(1, 1)] - m[(2, 2)]).sqrt() * 2.0;
            Quat::new(
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                0.25 * s,
                (m[(1, 2)] + m[(2, 1)]) / s,
            )
        } else {
            let s = (1.0 - m[(0, 0)] - m[(1, 1)] + m[(2, 2)]).sqrt() * 2.0;
            Quat::new(
                (m[(1, 0)] - m[(0, 1)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
                (m[(1, 2)] + m[(2, 1)]) / s,
                0.25 * s,
            )
        };
        let q = if q.w < 0.0 { -q } else { q };
        let n = q.norm();
        UnitQuat(q.scale(1.0 / n))
    }

    /// The quaternion itself.
    #[inline]
    #[must_use]
    pub fn quat(&self) -> Quat {
        self.0
    }

    /// The inverse, which is the conjugate `r^*`.
    #[inline]
    #[must_use]
    pub fn inverse(&self) -> UnitQuat {
        UnitQuat(self.0.conj())
    }

    /// The rotation angle `phi = 2 atan2(|Im r|, Re r)`, in `[0, 2 pi]`.
    ///
    /// `atan2` keeps full relative precision near `phi = 0` and near `2 pi`, where `2 acos(Re r)`
    /// does not.
    #[inline]
    #[must_use]
    pub fn angle(&self) -> f64 {
        2.0 * self.0.im_norm().atan2(self.0.w)
    }

    /// The unit rotation axis `n = Im r / |Im r|`; `k` when `Im r = 0` (`r = 1` or `r = -1`),
    /// where every axis is one.
    #[must_use]
    pub fn axis(&self) -> Unit<Vec3> {
        let v = self.0.vec3();
        let n = self.0.im_norm();
        if n == 0.0 {
            Unit::new_unchecked(Vec3::z())
        } else {
            Unit::new_unchecked(v / n)
        }
    }

    /// `log r = n phi / 2` as the 3-vector `u` (Proposition 3.1, primary part), `|u| in [0, pi]`.
    ///
    /// Computed as `Im r * (theta / |Im r|)`, `theta = atan2(|Im r|, Re r)`, which has no 0/0
    /// except at `Im r = 0` exactly, handled apart: `log 1 = 0`, `log(-1) = pi k` (the axis is
    /// arbitrary there; `k` keeps `exp(log r) = r`).
    #[must_use]
    pub fn log(&self) -> Vec3 {
        self.log_parts().0
    }

    /// `(log r, theta = |log r|, |Im r|)`, sharing one `atan2` and one square root.
    #[inline]
    pub(crate) fn log_parts(&self) -> (Vec3, f64, f64) {
        let v = self.0.vec3();
        let s = self.0.im_norm();
        if s == 0.0 {
            if self.0.w >= 0.0 {
                (Vec3::zeros(), 0.0, 0.0)
            } else {
                let pi = core::f64::consts::PI;
                (Vec3::new(0.0, 0.0, pi), pi, 0.0)
            }
        } else {
            let theta = s.atan2(self.0.w);
            (v * (theta / s), theta, s)
        }
    }

    /// `exp u = cos|u| + (sin|u| / |u|) u` for the pure quaternion `u` (3.11).
    #[must_use]
    pub fn exp(u: &Vec3) -> UnitQuat {
        let theta = u.norm();
        let k = sinc(theta);
        UnitQuat(Quat::new(theta.cos(), k * u[0], k * u[1], k * u[2]))
    }

    /// `r^{lambda} = exp(lambda log r) = cos(lambda phi / 2) + n sin(lambda phi / 2)`.
    #[must_use]
    pub fn powf(&self, lambda: f64) -> UnitQuat {
        UnitQuat::exp(&(self.log() * lambda))
    }

    /// The rotation matrix `R = Ī H+4(r) H-4(r^*) Ī^T` (Lemma C.2).
    #[inline]
    #[must_use]
    pub fn rotation_matrix(&self) -> Mat3 {
        self.0.sandwich_matrix()
    }

    /// `Ad(r) v = r v r^*` for the pure quaternion `v` (3.8), as a 3-vector.
    #[inline]
    #[must_use]
    pub fn rotate(&self, v: &Vec3) -> Vec3 {
        // v + 2 w (q x v) + 2 q x (q x v), with q = Im r: two cross products, no matrix.
        let q = self.0.vec3();
        let t = q.cross(v) * 2.0;
        v + t * self.0.w + q.cross(&t)
    }
}

impl Mul for UnitQuat {
    type Output = UnitQuat;
    #[inline]
    fn mul(self, b: UnitQuat) -> UnitQuat {
        UnitQuat(self.0 * b.0)
    }
}

impl Mul<Quat> for UnitQuat {
    type Output = Quat;
    #[inline]
    fn mul(self, b: Quat) -> Quat {
        self.0 * b
    }
}

impl Mul<UnitQuat> for Quat {
    type Output = Quat;
    #[inline]
    fn mul(self, b: UnitQuat) -> Quat {
        self * b.0
    }
}

impl core::ops::Neg for UnitQuat {
    type Output = UnitQuat;
    #[inline]
    fn neg(self) -> UnitQuat {
        UnitQuat(-self.0)
    }
}
