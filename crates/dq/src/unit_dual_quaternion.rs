//! Unit dual quaternions `x in Spin(3) x| R3`: poses (section 3.2).

use core::fmt;
use core::ops::{Deref, Mul, Neg};

use nalgebra::Unit;

use crate::{DualQuat, PureDualQuat, Quat, UnitQuat, Vec3};

/// Why a quaternion or DQ was refused as a unit one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NotUnitError {
    /// A coefficient is NaN or infinite.
    NotFinite,
    /// The (primary) quaternion is zero, so it has no direction to normalize to.
    Zero,
    /// `|P(x)|` is not 1 within the tolerance.
    PrimaryNorm {
        /// The norm found.
        norm: f64,
    },
    /// `<P(x), D(x)>` (the dual part of `|x|`) is not 0 within the tolerance: the dual part is
    /// not of the form `(1/2) p r`.
    DualNotOrthogonal {
        /// The inner product found.
        dot: f64,
    },
}

impl fmt::Display for NotUnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NotUnitError::NotFinite => write!(f, "a coefficient is not finite"),
            NotUnitError::Zero => write!(f, "the primary part is zero"),
            NotUnitError::PrimaryNorm { norm } => {
                write!(f, "the primary part has norm {norm}, not 1")
            }
            NotUnitError::DualNotOrthogonal { dot } => write!(
                f,
                "the primary and dual parts are not orthogonal (<P, D> = {dot}), \
                 so the dual part is not (1/2) p r"
            ),
        }
    }
}

impl std::error::Error for NotUnitError {}

/// A unit DQ `x = r + eps (1/2) p r` (3.9): the translation `p` followed by the rotation `r`.
///
/// The unit norm (`|P(x)| = 1` and `<P(x), D(x)> = 0`) is an invariant of the type. `x` and
/// `-x` are the same pose; the log, the power and the unwinding switch
/// ([`crate::unwinding`]) keep them apart where it matters.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct UnitDualQuat(DualQuat);

impl Deref for UnitDualQuat {
    type Target = DualQuat;
    #[inline]
    fn deref(&self) -> &DualQuat {
        &self.0
    }
}

impl Default for UnitDualQuat {
    fn default() -> Self {
        UnitDualQuat::IDENTITY
    }
}

impl UnitDualQuat {
    /// `x = 1`.
    pub const IDENTITY: UnitDualQuat = UnitDualQuat(DualQuat::ONE);

    /// Wraps `x` without a check. The caller guarantees that `x` is unit up to rounding.
    #[inline]
    #[must_use]
    pub const fn new_unchecked(x: DualQuat) -> UnitDualQuat {
        UnitDualQuat(x)
    }

    /// `x` itself when `| |P(x)| - 1 | <= tol` and `|<P(x), D(x)>| <= tol`.
    pub fn try_new(x: DualQuat, tol: f64) -> Result<UnitDualQuat, NotUnitError> {
        if !x.is_finite() {
            return Err(NotUnitError::NotFinite);
        }
        let n = x.primary.norm();
        if (n - 1.0).abs() > tol {
            return Err(NotUnitError::PrimaryNorm { norm: n });
        }
        let dot = x.primary.dot(&x.dual);
        if dot.abs() > tol {
            return Err(NotUnitError::DualNotOrthogonal { dot });
        }
        Ok(UnitDualQuat(x))
    }

    /// `x / |x|` with the dual-number norm: `P / |P| + eps (D / |P| - P <P, D> / |P|^3)`, the
    /// nearest unit DQ in the sense that it keeps the rotation direction and the translation
    /// `2 D P^* / |P|^2`. Fails on a zero primary part or a non-finite coefficient.
    pub fn new_normalize(x: DualQuat) -> Result<UnitDualQuat, NotUnitError> {
        if !x.is_finite() {
            return Err(NotUnitError::NotFinite);
        }
        let n = x.primary.norm();
        if n == 0.0 {
            return Err(NotUnitError::Zero);
        }
        let inv = 1.0 / n;
        let p = x.primary.scale(inv);
        let d = x.dual.scale(inv);
        let d = d - p.scale(p.dot(&d));
        Ok(UnitDualQuat(DualQuat::new(p, d)))
    }

    /// `x = r + eps (1/2) p r` (3.9): translate by `p`, then rotate by `r`.
    #[inline]
    #[must_use]
    pub fn from_rotation_translation(r: &UnitQuat, p: &Vec3) -> UnitDualQuat {
        let r = r.quat();
        UnitDualQuat(DualQuat::new(r, (Quat::from_vec3(p) * r).scale(0.5)))
    }

    /// `x = r`, a pure rotation.
    #[inline]
    #[must_use]
    pub fn from_rotation(r: &UnitQuat) -> UnitDualQuat {
        UnitDualQuat(DualQuat::new(r.quat(), Quat::ZERO))
    }

    /// `x = 1 + eps (1/2) p`, a pure translation.
    #[inline]
    #[must_use]
    pub fn from_translation(p: &Vec3) -> UnitDualQuat {
        UnitDualQuat(DualQuat::new(
            Quat::ONE,
            Quat::new(0.0, 0.5 * p[0], 0.5 * p[1], 0.5 * p[2]),
        ))
    }

    /// The pose `(axis, angle)` rotation after translating by `p`.
    #[must_use]
    pub fn from_axis_angle_translation(axis: &Unit<Vec3>, phi: f64, p: &Vec3) -> UnitDualQuat {
        UnitDualQuat::from_rotation_translation(&UnitQuat::from_axis_angle(axis, phi), p)
    }

    /// The DQ itself.
    #[inline]
    #[must_use]
    pub fn dual_quat(&self) -> DualQuat {
        self.0
    }

    /// The rotation `r = P(x)`.
    #[inline]
    #[must_use]
    pub fn rotation(&self) -> UnitQuat {
        UnitQuat::new_unchecked(self.0.primary)
    }

    /// The translation `p = 2 D(x) P(x)^*`, as a 3-vector.
    #[inline]
    #[must_use]
    pub fn translation(&self) -> Vec3 {
        (self.0.dual * self.0.primary.conj()).vec3() * 2.0
    }

    /// The rotation angle `phi in [0, 2 pi]` ([`UnitQuat::angle`]).
    #[inline]
    #[must_use]
    pub fn angle(&self) -> f64 {
        self.rotation().angle()
    }

    /// The rotation axis `n` ([`UnitQuat::axis`]).
    #[inline]
    #[must_use]
    pub fn axis(&self) -> Unit<Vec3> {
        self.rotation().axis()
    }

    /// The inverse, which is the conjugate `x^*`.
    #[inline]
    #[must_use]
    pub fn inverse(&self) -> UnitDualQuat {
        UnitDualQuat(self.0.conj())
    }

    /// `log x = phi n / 2 + eps p / 2` (Proposition 3.1).
    ///
    /// The primary part is [`UnitQuat::log`], `|P(log x)| = phi/2 in [0, pi]`; the dual part is
    /// `Im(D(x) P(x)^*) = p / 2`. Near `phi = 2 pi` (`x` near `-1`) the log is continuous only
    /// along a fixed axis: the axis of `-1` is arbitrary, and `log(-1) = pi k`. Where a log must
    /// be continuous across `-1`, use [`crate::unwinding::switched_log`] instead.
    #[must_use]
    pub fn log(&self) -> PureDualQuat {
        let primary = self.rotation().log();
        let dual = (self.0.dual * self.0.primary.conj()).vec3();
        PureDualQuat::new(primary, dual)
    }

    /// `exp g = P(exp g) + eps D(g) P(exp g)` (3.10)-(3.11), for a pure DQ `g`.
    #[must_use]
    pub fn exp(g: &PureDualQuat) -> UnitDualQuat {
        let r = UnitQuat::exp(&g.primary).quat();
        UnitDualQuat(DualQuat::new(r, Quat::from_vec3(&g.dual) * r))
    }

    /// The geometric power `x^{lambda} = exp(lambda log x) = r^{lambda} + eps (1/2) lambda p
    /// r^{lambda}` (Definition 3.1): the angle and the translation are scaled separately.
    #[must_use]
    pub fn powf(&self, lambda: f64) -> UnitDualQuat {
        UnitDualQuat::exp(&self.log().scale(lambda))
    }

    /// The point `v` (given in the frame `x` moves to) expressed in the frame `x` moves from:
    /// `r v r^* + p`.
    #[inline]
    #[must_use]
    pub fn transform_point(&self, v: &Vec3) -> Vec3 {
        self.rotation().rotate(v) + self.translation()
    }
}

impl Mul for UnitDualQuat {
    type Output = UnitDualQuat;
    /// Composition of rigid motions, `x^0_2 = x^0_1 x^1_2`.
    #[inline]
    fn mul(self, b: UnitDualQuat) -> UnitDualQuat {
        UnitDualQuat(self.0 * b.0)
    }
}

impl Mul<DualQuat> for UnitDualQuat {
    type Output = DualQuat;
    #[inline]
    fn mul(self, b: DualQuat) -> DualQuat {
        self.0 * b
    }
}

impl Mul<UnitDualQuat> for DualQuat {
    type Output = DualQuat;
    #[inline]
    fn mul(self, b: UnitDualQuat) -> DualQuat {
        self * b.0
    }
}

impl Neg for UnitDualQuat {
    type Output = UnitDualQuat;
    /// `-x`, the same pose on the other sheet of Spin(3).
    #[inline]
    fn neg(self) -> UnitDualQuat {
        UnitDualQuat(-self.0)
    }
}

impl From<UnitDualQuat> for DualQuat {
    fn from(x: UnitDualQuat) -> DualQuat {
        x.0
    }
}
