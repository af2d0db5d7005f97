//! Pure dual quaternions: logarithms, twists, wrenches.

use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use crate::{DualQuat, Quat, Vec3, Vec6};

/// A pure dual quaternion `h = P(h) + eps D(h)` with `Re(h) = 0`, stored as its two 3-vectors.
///
/// What it is used for, with this project's vec6 order:
/// - a logarithm `y = log x = phi n / 2 + eps p / 2`;
/// - a twist-like quantity, rotation first: `zeta = omega + eps v`, `vec6 zeta = [omega; v]`;
/// - a wrench, force first: `varsigma = f + eps m`, `vec6 varsigma = [f; m]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct PureDualQuat {
    /// `vec3 P(h)`.
    pub primary: Vec3,
    /// `vec3 D(h)`.
    pub dual: Vec3,
}

impl PureDualQuat {
    /// The zero pure DQ.
    pub const ZERO: PureDualQuat = PureDualQuat {
        primary: Vec3::new(0.0, 0.0, 0.0),
        dual: Vec3::new(0.0, 0.0, 0.0),
    };

    /// `underline vec3 primary + eps underline vec3 dual`.
    #[inline]
    #[must_use]
    pub const fn new(primary: Vec3, dual: Vec3) -> PureDualQuat {
        PureDualQuat { primary, dual }
    }

    /// `underline vec6 u` (3.7).
    #[inline]
    #[must_use]
    pub fn from_vec6(u: &Vec6) -> PureDualQuat {
        PureDualQuat::new(Vec3::new(u[0], u[1], u[2]), Vec3::new(u[3], u[4], u[5]))
    }

    /// The imaginary part of `h`, dropping any real part: `Im(h)` as a pure DQ.
    #[inline]
    #[must_use]
    pub fn from_im(h: &DualQuat) -> PureDualQuat {
        PureDualQuat::new(h.primary.vec3(), h.dual.vec3())
    }

    /// `vec6 h = [vec3 P(h); vec3 D(h)]`.
    #[inline]
    #[must_use]
    pub fn vec6(&self) -> Vec6 {
        let (p, d) = (self.primary, self.dual);
        Vec6::from([p[0], p[1], p[2], d[0], d[1], d[2]])
    }

    /// As a general dual quaternion (real parts zero).
    #[inline]
    #[must_use]
    pub fn dual_quat(&self) -> DualQuat {
        DualQuat::new(Quat::from_vec3(&self.primary), Quat::from_vec3(&self.dual))
    }

    /// `a h` for a real `a`.
    #[inline]
    #[must_use]
    pub fn scale(&self, a: f64) -> PureDualQuat {
        PureDualQuat::new(self.primary * a, self.dual * a)
    }

    /// Whether all six coefficients are finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.primary
            .iter()
            .chain(self.dual.iter())
            .all(|v| v.is_finite())
    }
}

impl Add for PureDualQuat {
    type Output = PureDualQuat;
    #[inline]
    fn add(self, b: PureDualQuat) -> PureDualQuat {
        PureDualQuat::new(self.primary + b.primary, self.dual + b.dual)
    }
}

impl Sub for PureDualQuat {
    type Output = PureDualQuat;
    #[inline]
    fn sub(self, b: PureDualQuat) -> PureDualQuat {
        PureDualQuat::new(self.primary - b.primary, self.dual - b.dual)
    }
}

impl Neg for PureDualQuat {
    type Output = PureDualQuat;
    #[inline]
    fn neg(self) -> PureDualQuat {
        PureDualQuat::new(-self.primary, -self.dual)
    }
}

impl AddAssign for PureDualQuat {
    #[inline]
    fn add_assign(&mut self, b: PureDualQuat) {
        *self = *self + b;
    }
}

impl SubAssign for PureDualQuat {
    #[inline]
    fn sub_assign(&mut self, b: PureDualQuat) {
        *self = *self - b;
    }
}

impl Mul<f64> for PureDualQuat {
    type Output = PureDualQuat;
    #[inline]
    fn mul(self, a: f64) -> PureDualQuat {
        self.scale(a)
    }
}

impl From<PureDualQuat> for DualQuat {
    fn from(h: PureDualQuat) -> DualQuat {
        h.dual_quat()
    }
}
