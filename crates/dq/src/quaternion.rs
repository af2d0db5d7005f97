//! Quaternions, section 3.1.1.

use core::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::{Mat3, Mat4, Vec3, Vec4};

/// A quaternion `h = w + i x + j y + k z` (section 3.1.1), `i^2 = j^2 = k^2 = ijk = -1` (3.1).
///
/// `vec4 h = [w, x, y, z]` (the real part first).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Quat {
    /// Real part `Re(h)`.
    pub w: f64,
    /// Coefficient of `i`.
    pub x: f64,
    /// Coefficient of `j`.
    pub y: f64,
    /// Coefficient of `k`.
    pub z: f64,
}

impl Quat {
    /// The zero quaternion.
    pub const ZERO: Quat = Quat::new(0.0, 0.0, 0.0, 0.0);
    /// The identity `1`.
    pub const ONE: Quat = Quat::new(1.0, 0.0, 0.0, 0.0);
    /// The imaginary unit `i`.
    pub const I: Quat = Quat::new(0.0, 1.0, 0.0, 0.0);
    /// The imaginary unit `j`.
    pub const J: Quat = Quat::new(0.0, 0.0, 1.0, 0.0);
    /// The imaginary unit `k`.
    pub const K: Quat = Quat::new(0.0, 0.0, 0.0, 1.0);

    /// `w + i x + j y + k z`.
    #[inline]
    #[must_use]
    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Quat {
        Quat { w, x, y, z }
    }

    /// The real number `a` as a quaternion.
    #[inline]
    #[must_use]
    pub const fn from_real(a: f64) -> Quat {
        Quat::new(a, 0.0, 0.0, 0.0)
    }

    /// The pure quaternion `underline vec3 v = i v1 + j v2 + k v3` (a point, a translation, an
    /// angular velocity, a force).
    #[inline]
    #[must_use]
    pub fn from_vec3(v: &Vec3) -> Quat {
        Quat::new(0.0, v[0], v[1], v[2])
    }

    /// `underline vec4 u = u1 + i u2 + j u3 + k u4`.
    #[inline]
    #[must_use]
    pub fn from_vec4(u: &Vec4) -> Quat {
        Quat::new(u[0], u[1], u[2], u[3])
    }

    /// `vec4 h = [w, x, y, z]`.
    #[inline]
    #[must_use]
    pub fn vec4(&self) -> Vec4 {
        Vec4::new(self.w, self.x, self.y, self.z)
    }

    /// `vec3 Im(h) = [x, y, z]`; for a pure quaternion this is `vec3 h`.
    #[inline]
    #[must_use]
    pub fn vec3(&self) -> Vec3 {
        Vec3::new(self.x, self.y, self.z)
    }

    /// `Re(h)`.
    #[inline]
    #[must_use]
    pub fn re(&self) -> f64 {
        self.w
    }

    /// `Im(h)`, as a quaternion with zero real part.
    #[inline]
    #[must_use]
    pub fn im(&self) -> Quat {
        Quat::new(0.0, self.x, self.y, self.z)
    }

    /// The conjugate `h^* = Re(h) - Im(h)`.
    #[inline]
    #[must_use]
    pub fn conj(&self) -> Quat {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    /// `|h|^2 = h h^*`.
    #[inline]
    #[must_use]
    pub fn norm_squared(&self) -> f64 {
        self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z
    }

    /// The norm `|h| = sqrt(h h^*)` (3.2).
    #[inline]
    #[must_use]
    pub fn norm(&self) -> f64 {
        self.vec4().norm()
    }

    /// `|Im(h)|`, without underflow or overflow of the squares (a rotation of 1e-300 rad has
    /// `|Im r| = 5e-301`, whose square is zero in `f64`).
    #[inline]
    #[must_use]
    pub fn im_norm(&self) -> f64 {
        let n2 = self.x * self.x + self.y * self.y + self.z * self.z;
        if n2 > 1e-290 && n2 < 1e290 {
            return n2.sqrt();
        }
        let m = self.x.abs().max(self.y.abs()).max(self.z.abs());
        if m == 0.0 || !m.is_finite() {
            return m;
        }
        let (a, b, c) = (self.x / m, self.y / m, self.z / m);
        m * (a * a + b * b + c * c).sqrt()
    }

    /// `a h` for a real `a`.
    #[inline]
    #[must_use]
    pub fn scale(&self, a: f64) -> Quat {
        Quat::new(a * self.w, a * self.x, a * self.y, a * self.z)
    }

    /// The inner product of `vec4 a` and `vec4 b`.
    #[inline]
    #[must_use]
    pub fn dot(&self, b: &Quat) -> f64 {
        self.w * b.w + self.x * b.x + self.y * b.y + self.z * b.z
    }

    /// The cross product of the imaginary parts, `(u v - v u) / 2` (section 3.1.1).
    #[inline]
    #[must_use]
    pub fn cross(&self, v: &Quat) -> Quat {
        Quat::from_vec3(&self.vec3().cross(&v.vec3()))
    }

    /// Whether all four coefficients are finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// The Hamilton operator `H+4(h)`: `vec4(h b) = H+4(h) vec4 b` (3.3).
    #[inline]
    #[must_use]
    pub fn hamilton_plus(&self) -> Mat4 {
        let Quat { w, x, y, z } = *self;
        Mat4::new(
            w, -x, -y, -z, //
            x, w, -z, y, //
            y, z, w, -x, //
            z, -y, x, w,
        )
    }

    /// The Hamilton operator `H-4(h)`: `vec4(a h) = H-4(h) vec4 a` (3.4).
    #[inline]
    #[must_use]
    pub fn hamilton_minus(&self) -> Mat4 {
        let Quat { w, x, y, z } = *self;
        Mat4::new(
            w, -x, -y, -z, //
            x, w, z, -y, //
            y, -z, w, x, //
            z, y, -x, w,
        )
    }

    /// `Ī H+4(h) H-4(h^*) Ī^T` (Lemma C.2), written out. For a unit quaternion this is its
    /// rotation matrix; for any `h` it is `v -> Im(h v h^*)` restricted to pure `v`.
    #[inline]
    #[must_use]
    pub fn sandwich_matrix(&self) -> Mat3 {
        let Quat { w, x, y, z } = *self;
        let (ww, xx, yy, zz) = (w * w, x * x, y * y, z * z);
        let (wx, wy, wz) = (w * x, w * y, w * z);
        let (xy, xz, yz) = (x * y, x * z, y * z);
        Mat3::new(
            ww + xx - yy - zz,
            2.0 * (xy - wz),
            2.0 * (xz + wy),
            2.0 * (xy + wz),
            ww - xx + yy - zz,
            2.0 * (yz - wx),
            2.0 * (xz - wy),
            2.0 * (yz + wx),
            ww - xx - yy + zz,
        )
    }
}

impl Add for Quat {
    type Output = Quat;
    #[inline]
    fn add(self, b: Quat) -> Quat {
        Quat::new(self.w + b.w, self.x + b.x, self.y + b.y, self.z + b.z)
    }
}

impl Sub for Quat {
    type Output = Quat;
    #[inline]
    fn sub(self, b: Quat) -> Quat {
        Quat::new(self.w - b.w, self.x - b.x, self.y - b.y, self.z - b.z)
    }
}

impl Neg for Quat {
    type Output = Quat;
    #[inline]
    fn neg(self) -> Quat {
        Quat::new(-self.w, -self.x, -self.y, -self.z)
    }
}

impl AddAssign for Quat {
    #[inline]
    fn add_assign(&mut self, b: Quat) {
        *self = *self + b;
    }
}

impl SubAssign for Quat {
    #[inline]
    fn sub_assign(&mut self, b: Quat) {
        *self = *self - b;
    }
}

/// The Hamilton product.
impl Mul for Quat {
    type Output = Quat;
    #[inline]
    fn mul(self, b: Quat) -> Quat {
        let a = self;
        Quat::new(
            a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
            a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        )
    }
}

impl MulAssign for Quat {
    #[inline]
    fn mul_assign(&mut self, b: Quat) {
        *self = *self * b;
    }
}

impl Mul<f64> for Quat {
    type Output = Quat;
    #[inline]
    fn mul(self, a: f64) -> Quat {
        self.scale(a)
    }
}

impl Mul<Quat> for f64 {
    type Output = Quat;
    #[inline]
    fn mul(self, h: Quat) -> Quat {
        h.scale(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_obey_hamilton_rules() {
        let (i, j, k) = (Quat::I, Quat::J, Quat::K);
        let m1 = Quat::from_real(-1.0);
        assert_eq!(i * i, m1);
        assert_eq!(j * j, m1);
        assert_eq!(k * k, m1);
        assert_eq!(i * j * k, m1);
        assert_eq!(i * j, k);
        assert_eq!(j * i, -k);
    }

    #[test]
    fn hamilton_operators_reproduce_the_product() {
        let a = Quat::new(0.3, -1.2, 0.7, 2.0);
        let b = Quat::new(-0.4, 0.5, 1.1, -0.9);
        let ab = (a * b).vec4();
        assert!((a.hamilton_plus() * b.vec4() - ab).norm() < 1e-15);
        assert!((b.hamilton_minus() * a.vec4() - ab).norm() < 1e-15);
    }
}
