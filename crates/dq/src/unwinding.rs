//! The unwinding-safe logarithm (4.24), used by the ACLog admittance, the second-order kinematic
//! controller (Remark 4.7) and the twist-based admittance.

use crate::{PureDualQuat, UnitDualQuat};

/// Which sheet of Spin(3) the switch of (4.24) chose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sheet {
    /// `|vec8(x - 1)| <= |vec8(x + 1)|`: `y = log x`.
    Positive,
    /// `|vec8(x - 1)| > |vec8(x + 1)|`: `y = log(-x)`.
    Negative,
}

/// The argument (4.24) takes the log of: `x` when `|vec8(x - 1)|_2 <= |vec8(x + 1)|_2`, else
/// `-x`, with the sheet chosen.
///
/// `|vec8(x -+ 1)|^2 = |x|^2 + 1 -+ 2 Re P(x)`, so the test is `Re P(x) >= 0`, written that way
/// (no subtraction, exact at the boundary).
#[inline]
#[must_use]
pub fn switched_argument(x: &UnitDualQuat) -> (UnitDualQuat, Sheet) {
    if x.primary.w >= 0.0 {
        (*x, Sheet::Positive)
    } else {
        (-*x, Sheet::Negative)
    }
}

/// `y = log x` if `|vec8(x - 1)|_2 <= |vec8(x + 1)|_2`, `log(-x)` otherwise (4.24).
///
/// It is zero at both `x = 1` and `x = -1`, and its rotation part has `|P(y)| = phi/2 <= pi/2`:
/// the short way to the nearer of the two equilibria. Where `Re P(x)` changes sign the result
/// jumps (from a rotation of `phi` to one of `phi - 2 pi` about the same axis): that is the
/// switch, and its two sides are the same pose.
#[inline]
#[must_use]
pub fn switched_log(x: &UnitDualQuat) -> PureDualQuat {
    switched_argument(x).0.log()
}
