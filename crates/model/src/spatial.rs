//! Spatial vectors in one fixed frame (the chain's reference frame), at its origin.
//!
//! A motion `(omega, v)` is the DQ twist `omega + eps v` of section 3.3.1, `v = dp + p x omega`
//! being the velocity of the body-fixed point at the origin; a force `(f, n)` is the wrench
//! `f + eps n` with the moment `n` about the origin. Rotation first for motions, force first for
//! forces, as everywhere in this project.

use dq::{Mat3, Vec3};

/// A spatial motion vector (twist, or spatial acceleration), rotation first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Motion {
    pub w: Vec3,
    pub v: Vec3,
}

/// A spatial force vector (wrench about the origin), force first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Force {
    pub f: Vec3,
    pub n: Vec3,
}

impl Motion {
    pub const ZERO: Motion = Motion {
        w: Vec3::new(0.0, 0.0, 0.0),
        v: Vec3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn scale(&self, a: f64) -> Motion {
        Motion {
            w: self.w * a,
            v: self.v * a,
        }
    }

    #[inline]
    pub fn add(&self, b: &Motion) -> Motion {
        Motion {
            w: self.w + b.w,
            v: self.v + b.v,
        }
    }

    /// `self + b a`.
    #[inline]
    pub fn add_scaled(&self, b: &Motion, a: f64) -> Motion {
        Motion {
            w: self.w + b.w * a,
            v: self.v + b.v * a,
        }
    }

    /// The motion cross product `self x m` (the DQ cross product of two pure DQs).
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// The dual cross product `self x* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            f: self.w.cross(&f.f),
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
        }
    }

    /// Power `omega . n + v . f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl Force {
    pub const ZERO: Force = Force {
        f: Vec3::new(0.0, 0.0, 0.0),
        n: Vec3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn scale(&self, a: f64) -> Force {
        Force {
            f: self.f * a,
            n: self.n * a,
        }
    }

    #[inline]
    pub fn add(&self, b: &Force) -> Force {
        Force {
            f: self.f + b.f,
            n: self.n + b.n,
        }
    }
}

/// A rigid body's spatial inertia at the origin of the reference frame: mass `m`, first moment
/// `h = m c` (`c` the centre of mass) and the rotational inertia `i_o` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SpatialInertia {
    pub m: f64,
    pub h: Vec3,
    pub i_o: Mat3,
}

impl SpatialInertia {
    pub const ZERO: SpatialInertia = SpatialInertia {
        m: 0.0,
        h: Vec3::new(0.0, 0.0, 0.0),
        i_o: Mat3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A body of mass `m`, centre of mass `c` and rotational inertia `i_c` about `c`, all in the
    /// reference frame.
    #[inline]
    pub fn from_com(m: f64, c: &Vec3, i_c: &Mat3) -> SpatialInertia {
        // parallel axis: I_o = I_c + m (|c|^2 I - c c^T)
        let cc = c.dot(c);
        let i_o = i_c + (Mat3::identity() * cc - c * c.transpose()) * m;
        SpatialInertia { m, h: c * m, i_o }
    }

    /// The momentum `I (omega, v) = (m v + omega x h, I_o omega + h x v)`.
    #[inline]
    pub fn apply(&self, m: &Motion) -> Force {
        Force {
            f: m.v * self.m + m.w.cross(&self.h),
            n: self.i_o * m.w + self.h.cross(&m.v),
        }
    }

    #[inline]
    pub fn add(&self, b: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            m: self.m + b.m,
            h: self.h + b.h,
            i_o: self.i_o + b.i_o,
        }
    }
}
