//! Dual quaternions, section 3.1.2.

use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use crate::{Mat8, Quat, Vec8};

/// A dual quaternion `h = P(h) + eps D(h)`, `eps != 0`, `eps^2 = 0` (section 3.1.2).
///
/// `vec8 h = [vec4 P(h); vec4 D(h)]` (3.6).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DualQuat {
    /// The primary part `P(h)`.
    pub primary: Quat,
    /// The dual part `D(h)`.
    pub dual: Quat,
}

impl DualQuat {
    /// The zero DQ.
    pub const ZERO: DualQuat = DualQuat::new(Quat::ZERO, Quat::ZERO);
    /// The identity `1`.
    pub const ONE: DualQuat = DualQuat::new(Quat::ONE, Quat::ZERO);
    /// The dual unit `eps`.
    pub const EPS: DualQuat = DualQuat::new(Quat::ZERO, Quat::ONE);

    /// `primary + eps dual`.
    #[inline]
    #[must_use]
    pub const fn new(primary: Quat, dual: Quat) -> DualQuat {
        DualQuat { primary, dual }
    }

    /// `underline vec8 u` (3.6).
    #[inline]
    #[must_use]
    pub fn from_vec8(u: &Vec8) -> DualQuat {
        DualQuat::new(
            Quat::new(u[0], u[1], u[2], u[3]),
            Quat::new(u[4], u[5], u[6], u[7]),
        )
    }

    /// `vec8 h = [vec4 P(h); vec4 D(h)]`.
    #[inline]
    #[must_use]
    pub fn vec8(&self) -> Vec8 {
        let (p, d) = (self.primary, self.dual);
        Vec8::from([p.w, p.x, p.y, p.z, d.w, d.x, d.y, d.z])
    }

    /// `P(h)`.
    #[inline]
    #[must_use]
    pub fn primary(&self) -> Quat {
        self.primary
    }

    /// `D(h)`.
    #[inline]
    #[must_use]
    pub fn dual(&self) -> Quat {
        self.dual
    }

    /// `Re(h) = Re(P(h)) + eps Re(D(h))`.
    #[inline]
    #[must_use]
    pub fn re(&self) -> DualQuat {
        DualQuat::new(
            Quat::from_real(self.primary.w),
            Quat::from_real(self.dual.w),
        )
    }

    /// `Im(h) = Im(P(h)) + eps Im(D(h))`.
    #[inline]
    #[must_use]
    pub fn im(&self) -> DualQuat {
        DualQuat::new(self.primary.im(), self.dual.im())
    }

    /// The conjugate `h^* = Re(h) - Im(h)`; `vec8 h^* = C8 vec8 h`.
    #[inline]
    #[must_use]
    pub fn conj(&self) -> DualQuat {
        DualQuat::new(self.primary.conj(), self.dual.conj())
    }

    /// The norm `|h| = sqrt(h h^*)`, a dual number `a + eps b` returned as `(a, b)`:
    /// `a = |P(h)|`, `b = <P(h), D(h)> / |P(h)|` (`b = 0` when `P(h) = 0`).
    ///
    /// For a unit DQ it is `(1, 0)`.
    #[inline]
    #[must_use]
    pub fn norm(&self) -> (f64, f64) {
        let a = self.primary.norm();
        let b = if a == 0.0 {
            0.0
        } else {
            self.primary.dot(&self.dual) / a
        };
        (a, b)
    }

    /// `a h` for a real `a`.
    #[inline]
    #[must_use]
    pub fn scale(&self, a: f64) -> DualQuat {
        DualQuat::new(self.primary.scale(a), self.dual.scale(a))
    }

    /// Whether all eight coefficients are finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.primary.is_finite() && self.dual.is_finite()
    }

    /// The Hamilton operator `H+8(h)`: `vec8(h b) = H+8(h) vec8 b`.
    #[must_use]
    pub fn hamilton_plus(&self) -> Mat8 {
        let p = self.primary.hamilton_plus();
        let d = self.dual.hamilton_plus();
        let mut m = Mat8::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&p);
        m.fixed_view_mut::<4, 4>(4, 0).copy_from(&d);
        m.fixed_view_mut::<4, 4>(4, 4).copy_from(&p);
        m
    }

    /// The Hamilton operator `H-8(h)`: `vec8(a h) = H-8(h) vec8 a`.
    #[must_use]
    pub fn hamilton_minus(&self) -> Mat8 {
        let p = self.primary.hamilton_minus();
        let d = self.dual.hamilton_minus();
        let mut m = Mat8::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&p);
        m.fixed_view_mut::<4, 4>(4, 0).copy_from(&d);
        m.fixed_view_mut::<4, 4>(4, 4).copy_from(&p);
        m
    }
}

impl Add for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn add(self, b: DualQuat) -> DualQuat {
        DualQuat::new(self.primary + b.primary, self.dual + b.dual)
    }
}

impl Sub for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn sub(self, b: DualQuat) -> DualQuat {
        DualQuat::new(self.primary - b.primary, self.dual - b.dual)
    }
}

impl Neg for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn neg(self) -> DualQuat {
        DualQuat::new(-self.primary, -self.dual)
    }
}

impl AddAssign for DualQuat {
    #[inline]
    fn add_assign(&mut self, b: DualQuat) {
        *self = *self + b;
    }
}

impl SubAssign for DualQuat {
    #[inline]
    fn sub_assign(&mut self, b: DualQuat) {
        *self = *self - b;
    }
}

/// The DQ product `(a1 + eps a2)(b1 + eps b2) = a1 b1 + eps (a1 b2 + a2 b1)`.
impl Mul for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn mul(self, b: DualQuat) -> DualQuat {
        DualQuat::new(
            self.primary * b.primary,
            self.primary * b.dual + self.dual * b.primary,
        )
    }
}

impl Mul<f64> for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn mul(self, a: f64) -> DualQuat {
        self.scale(a)
    }
}

impl Mul<DualQuat> for f64 {
    type Output = DualQuat;
    #[inline]
    fn mul(self, h: DualQuat) -> DualQuat {
        h.scale(self)
    }
}

impl From<Quat> for DualQuat {
    /// `h + eps 0`.
    fn from(h: Quat) -> DualQuat {
        DualQuat::new(h, Quat::ZERO)
    }
}
