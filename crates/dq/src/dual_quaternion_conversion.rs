//! Conversions between dual quaternions and the `[f64; 8]` they travel as (a message's pose, its
//! derivatives): the 8 coefficients in `vec8` order, `[P.w, P.x, P.y, P.z, D.w, D.x, D.y, D.z]`
//! (3.6).
//!
//! - Any DQ (a velocity `dx`, an acceleration `ddx`): [`DualQuat::from_array`],
//!   [`DualQuat::to_array`], and the `From` impls both ways.
//! - A pose: [`UnitDualQuat::to_array`] (and `From`) always; the way back,
//!   [`UnitDualQuat::try_from_array`] (and `TryFrom`), only for eight finite numbers that are
//!   unit within [`POSE_TOLERANCE`]. A pose read off the wire is checked with it, never wrapped
//!   with [`UnitDualQuat::new_unchecked`].
//!
//! ```
//! use dq::{NotUnitError, UnitDualQuat, Vec3};
//!
//! let x = UnitDualQuat::from_translation(&Vec3::new(0.3, 0.0, 0.6));
//! let wire: [f64; 8] = x.to_array();
//! assert_eq!(UnitDualQuat::try_from_array(&wire), Ok(x));
//! // twice the rotation is no pose
//! let mut bad = wire;
//! bad[0] = 2.0;
//! assert!(matches!(
//!     UnitDualQuat::try_from_array(&bad),
//!     Err(NotUnitError::PrimaryNorm { .. })
//! ));
//! ```

use crate::{DualQuat, NotUnitError, Quat, UnitDualQuat};

/// How far from unit a pose read as `[f64; 8]` may be: `| |P(x)| - 1 | <= POSE_TOLERANCE` and
/// `|<P(x), D(x)>| <= POSE_TOLERANCE` ([`UnitDualQuat::try_from_array`]).
///
/// Shared memory copies a message's bits, so the wire adds no error; what a pose is off by is
/// the rounding of the f64 arithmetic that made it. Every pose the cell publishes is made anew
/// each cycle by a few operations on unit DQs (forward kinematics, a product of some ten
/// factors; `exp` of an integrated log; a product `x_d x_cd`), each adding a few units of
/// `f64::EPSILON` (2.2e-16) to `|P|` and to `<P, D>` (the latter times the translation in
/// metres): about 1e-15 for the cell's arms. Even a pose composed step by step, without
/// renormalizing, of 1e5 random poses (100 s at 1 kHz) was measured off by 7e-14 in `|P|` and
/// 3e-14 per metre of translation in `<P, D>`. 1e-9 leaves a margin of 1e4 over that, and is
/// still far below what a pose that is not one is off by: a pose printed and typed back with six
/// digits (about 1e-7), the parts in another order, a velocity sent in a pose's place, a torn or
/// never-written (all-zero) message. Hand-typed poses need a wider tolerance of their own
/// ([`UnitDualQuat::try_new`]).
pub const POSE_TOLERANCE: f64 = 1e-9;

impl DualQuat {
    /// The DQ with these coefficients in `vec8` order (3.6).
    #[inline]
    #[must_use]
    pub const fn from_array(v: &[f64; 8]) -> DualQuat {
        DualQuat::new(
            Quat::new(v[0], v[1], v[2], v[3]),
            Quat::new(v[4], v[5], v[6], v[7]),
        )
    }

    /// Its coefficients in `vec8` order (3.6).
    #[inline]
    #[must_use]
    pub const fn to_array(&self) -> [f64; 8] {
        let (p, d) = (&self.primary, &self.dual);
        [p.w, p.x, p.y, p.z, d.w, d.x, d.y, d.z]
    }
}

impl From<[f64; 8]> for DualQuat {
    /// [`DualQuat::from_array`].
    #[inline]
    fn from(v: [f64; 8]) -> DualQuat {
        DualQuat::from_array(&v)
    }
}

impl From<DualQuat> for [f64; 8] {
    /// [`DualQuat::to_array`].
    #[inline]
    fn from(h: DualQuat) -> [f64; 8] {
        h.to_array()
    }
}

impl UnitDualQuat {
    /// The pose with these coefficients in `vec8` order, if it is one: every coefficient
    /// finite, `| |P(x)| - 1 | <= POSE_TOLERANCE` and `|<P(x), D(x)>| <= POSE_TOLERANCE`
    /// ([`POSE_TOLERANCE`]). The coefficients are taken as they are (not normalized), so a pose
    /// written with [`UnitDualQuat::to_array`] reads back bit for bit.
    ///
    /// # Errors
    /// The first condition that failed: [`NotUnitError::NotFinite`],
    /// [`NotUnitError::PrimaryNorm`] (with the norm found) or
    /// [`NotUnitError::DualNotOrthogonal`] (with the inner product found).
    #[inline]
    pub fn try_from_array(v: &[f64; 8]) -> Result<UnitDualQuat, NotUnitError> {
        UnitDualQuat::try_new(DualQuat::from_array(v), POSE_TOLERANCE)
    }

    /// Its coefficients in `vec8` order (3.6).
    #[inline]
    #[must_use]
    pub fn to_array(&self) -> [f64; 8] {
        self.dual_quat().to_array()
    }
}

impl TryFrom<[f64; 8]> for UnitDualQuat {
    type Error = NotUnitError;
    /// [`UnitDualQuat::try_from_array`].
    #[inline]
    fn try_from(v: [f64; 8]) -> Result<UnitDualQuat, NotUnitError> {
        UnitDualQuat::try_from_array(&v)
    }
}

impl From<UnitDualQuat> for [f64; 8] {
    /// [`UnitDualQuat::to_array`].
    #[inline]
    fn from(x: UnitDualQuat) -> [f64; 8] {
        x.to_array()
    }
}
