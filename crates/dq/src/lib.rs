//! Quaternions and dual quaternions over `f64`: the algebra of chapter 3 of the thesis.
//!
//! Everything here is a plain `Copy` value on the stack: fixed-size `nalgebra` vectors and
//! matrices, no heap allocation anywhere in the crate, no clock, no I/O.
//!
//! # Types
//!
//! | type | set | what it is used for |
//! |---|---|---|
//! | [`Quat`] | H | any quaternion |
//! | [`UnitQuat`] | S3 = Spin(3) | a rotation `r = cos(phi/2) + n sin(phi/2)` |
//! | [`DualQuat`] | dual quaternions | any DQ (a difference `x - 1`, a derivative `dx`) |
//! | [`UnitDualQuat`] | Spin(3) x R3 | a pose `x = r + eps (1/2) p r` (3.9) |
//! | [`PureDualQuat`] | pure DQs | a logarithm `y = log x`, a twist, a wrench |
//!
//! On the wire (the cell's messages) a DQ is its `[f64; 8]` in `vec8` order:
//! [`DualQuat::from_array`] / [`DualQuat::to_array`] for any DQ, [`UnitDualQuat::to_array`] for
//! a pose, and the one checked way back, [`UnitDualQuat::try_from_array`], which refuses what is
//! not a pose within [`POSE_TOLERANCE`].
//!
//! # Example
//!
//! ```
//! use dq::{UnitDualQuat, Vec3, differential};
//! use nalgebra::Unit;
//!
//! // 0.5 rad about z after a translation of 0.3 m along x: x = r + eps (1/2) p r (3.9)
//! let x = UnitDualQuat::from_axis_angle_translation(
//!     &Unit::new_normalize(Vec3::z()), 0.5, &Vec3::new(0.3, 0.0, 0.0));
//! let y = x.log(); // phi n / 2 + eps p / 2
//! assert!((y.primary - Vec3::new(0.0, 0.0, 0.25)).norm() < 1e-15);
//! assert!((UnitDualQuat::exp(&y).vec8() - x.vec8()).norm() < 1e-15);
//! // vec8 dx = Q8(x) vec6 dy (3.14)
//! let q8 = differential::q8(&x);
//! assert_eq!(q8.shape(), (8, 6));
//! ```
//!
//! # Conventions (fixed by this project, `docs/math.md`)
//!
//! - `vec8 x = [vec4 P(x); vec4 D(x)]`, `vec6 h = [vec3 P(h); vec3 D(h)]` for a pure DQ.
//! - Twists put rotation first (`zeta = omega + eps v`), wrenches put force first
//!   (`varsigma = f + eps m`).
//! - `log x = phi n / 2 + eps p / 2` with `phi = 2 atan2(|Im r|, Re r)` in `[0, 2 pi]`.
//! - The flipper `I# = [[0, I3], [I3, 0]]`, the reducing matrix `Ī = [0 | I3]` (3 x 4),
//!   `C8 = diag(1, -1, -1, -1, 1, -1, -1, -1)`.
//!
//! # Where each equation lives
//!
//! - (3.3)-(3.4), (3.5), `C8`, `I#`, `Ī`, Lemma C.2: [`matrices`] and [`Quat`].
//! - (3.8), (3.31), (3.32): [`adjoint`].
//! - (3.9), (3.10)-(3.11), Proposition 3.1, Definition 3.1: [`UnitDualQuat`].
//! - (3.6) as the `[f64; 8]` of a message: [`DualQuat::from_array`],
//!   [`UnitDualQuat::try_from_array`] and their inverses.
//! - (3.14)-(3.30): [`differential`].
//! - (4.24), the unwinding switch: [`unwinding`].

mod dual_quaternion;
mod dual_quaternion_conversion;
mod pure;
mod quaternion;
mod series;
mod unit_dual_quaternion;
mod unit_quaternion;

pub mod adjoint;
pub mod differential;
pub mod matrices;
pub mod unwinding;

pub use dual_quaternion::DualQuat;
pub use dual_quaternion_conversion::POSE_TOLERANCE;
pub use pure::PureDualQuat;
pub use quaternion::Quat;
pub use unit_dual_quaternion::{NotUnitError, UnitDualQuat};
pub use unit_quaternion::UnitQuat;

/// Fixed-size column vector of 3 `f64`.
pub type Vec3 = nalgebra::SVector<f64, 3>;
/// Fixed-size column vector of 4 `f64`.
pub type Vec4 = nalgebra::SVector<f64, 4>;
/// Fixed-size column vector of 6 `f64`.
pub type Vec6 = nalgebra::SVector<f64, 6>;
/// Fixed-size column vector of 8 `f64`.
pub type Vec8 = nalgebra::SVector<f64, 8>;
/// 3 x 3 matrix.
pub type Mat3 = nalgebra::SMatrix<f64, 3, 3>;
/// 3 x 4 matrix (the reducing matrix `Ī`).
pub type Mat3x4 = nalgebra::SMatrix<f64, 3, 4>;
/// 4 x 3 matrix (`Q4`, `Ī^T`).
pub type Mat4x3 = nalgebra::SMatrix<f64, 4, 3>;
/// 4 x 4 matrix (Hamilton operators of quaternions).
pub type Mat4 = nalgebra::SMatrix<f64, 4, 4>;
/// 6 x 6 matrix (`E`, `A`, `G_log`, adjoints).
pub type Mat6 = nalgebra::SMatrix<f64, 6, 6>;
/// 8 x 6 matrix (`Q8`).
pub type Mat8x6 = nalgebra::SMatrix<f64, 8, 6>;
/// 8 x 8 matrix (Hamilton operators of DQs, `C8`).
pub type Mat8 = nalgebra::SMatrix<f64, 8, 8>;
