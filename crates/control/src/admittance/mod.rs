//! Admittance controllers, the outer loop (section 4.1): from the desired trajectory
//! `(x_d, dx_d, ddx_d)`, the wrench measured at the end-effector and the end-effector's
//! orientation, each produces the compliant trajectory `(x_c, dx_c, ddx_c)` the inner loop
//! tracks.
//!
//! All of them evolve the pose displacement `x_cd = x_c^* x_d` and recover the compliant pose
//! by (4.3)-(4.5): `x_c = x_d x_cd^*`. [`AcLogOnly`] integrates the log of `x_cd` directly
//! (4.1)-(4.2); [`AcLog`] (4.20) and [`AcIm`] (D.1) integrate the dual velocity `zeta^c_cd`.
//!
//! [`AdmittanceController`] is the closed set of these three, built from [`AdmittanceLaw`], the
//! parameter set as the cell's configuration writes it (`[admittance.law]`).
//!
//! # Integration
//!
//! Semi-implicit Euler at the step `dt`: the velocity first, then the pose with the new
//! velocity. The pose is advanced through the log of the displacement's representative with
//! `Re P >= 0` (`x_cd` or `-x_cd`, the same pose), where `E^-1` is well conditioned, and
//! `exp` makes it a unit DQ again at every step, so `x_c` never drifts off the unit sphere.
//! The sign of the state is kept continuous, so `x_c` never jumps.

mod acim;
mod aclog;
mod aclog_only;
mod aclog_twist;
mod advance;
mod controller;
pub mod free_body;
mod law;
mod whole_body;

pub use acim::{AcIm, AcImParams, acim_stiffness_wrench};
pub use aclog::{AcLog, AcLogParams, aclog_stiffness_matrix, aclog_stiffness_wrench};
pub use aclog_only::{AcLogOnly, AcLogOnlyParams};
pub use aclog_twist::{AcLogTwist, TwistAdmittanceInput};
pub use controller::{AdmittanceController, AdmittanceGainError};
pub use law::{AdmittanceKind, AdmittanceLaw, AdmittanceLawError, GainBounds, GainOutOfBounds};
pub use whole_body::{WholeBodyAdmittance, WholeBodyAdmittanceInput, WholeBodyCompliant};

use core::fmt;

use dq::differential::{e_dot, e_inv, q8, q8_dot};
use dq::unwinding::{Sheet, switched_argument};
use dq::{DualQuat, PureDualQuat, UnitDualQuat, UnitQuat, Vec6, adjoint};

/// A pose trajectory sample: the pose and its first and second time derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseTrajectory {
    /// The pose.
    pub x: UnitDualQuat,
    /// `dx/dt`.
    pub dx: DualQuat,
    /// `d^2x/dt^2`.
    pub ddx: DualQuat,
}

impl PoseTrajectory {
    /// A pose at rest.
    #[must_use]
    pub fn at_rest(x: UnitDualQuat) -> PoseTrajectory {
        PoseTrajectory {
            x,
            dx: DualQuat::ZERO,
            ddx: DualQuat::ZERO,
        }
    }

    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.dx.is_finite() && self.ddx.is_finite()
    }
}

/// What an admittance controller reads each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdmittanceInput {
    /// The desired trajectory `(x_d, dx_d, ddx_d)`.
    pub desired: PoseTrajectory,
    /// The wrench measured at the end-effector, in the end-effector frame,
    /// `varsigma^eff_{eff,eff} = f + eps m` (vec6 `[f; m]`).
    pub wrench: PureDualQuat,
    /// The end-effector's orientation `r_eff` in the reference frame.
    pub r_eff: UnitQuat,
}

/// Why a step was refused. The controller's state is left as it was before the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdmittanceStepError {
    /// An input (desired trajectory, wrench, orientation) or `dt` is not finite, or `dt <= 0`.
    BadInput,
    /// The law produced a non-finite value (it is singular at this state: for instance the
    /// unswitched ACLog at exactly `x_cd = -1` with an anisotropic rotational stiffness).
    Singular,
}

impl fmt::Display for AdmittanceStepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AdmittanceStepError::BadInput => {
                write!(
                    f,
                    "an input of the admittance step is not finite, or dt <= 0"
                )
            }
            AdmittanceStepError::Singular => write!(
                f,
                "the admittance law is singular at this state and produced a non-finite value"
            ),
        }
    }
}

impl std::error::Error for AdmittanceStepError {}

/// The displacement `x_cd` and its log-space derivatives after a step, from which the compliant
/// trajectory is built: `x_cd = s a`, `s` the sign, `a` with `Re P(a) >= 0` (or any `a` for
/// ACLogOnly, with `s = 1`), `dy`, `ddy` the first two derivatives of `log a`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Displacement {
    pub a: UnitDualQuat,
    pub sign: f64,
    pub y_dot: Vec6,
    pub y_ddot: Vec6,
}

impl Displacement {
    /// `(x_cd, dx_cd, ddx_cd)`: `x_cd = exp y`, `dx_cd = Q8 dy` (3.14), `ddx_cd = Q8-dot dy + Q8
    /// ddy` (3.18), times the sign.
    pub fn trajectory(&self) -> PoseTrajectory {
        let q = q8(&self.a);
        let dx = DualQuat::from_vec8(&(q * self.y_dot * self.sign));
        let ddx = DualQuat::from_vec8(
            &((q8_dot(&self.a, &self.y_dot) * self.y_dot + q * self.y_ddot) * self.sign),
        );
        let x = if self.sign < 0.0 { -self.a } else { self.a };
        PoseTrajectory { x, dx, ddx }
    }
}

/// The compliant trajectory from the desired one and the displacement (4.3)-(4.5):
/// `x_c = x_d x_cd^*`, `dx_c = dx_d x_cd^* + x_d dx_cd^*`,
/// `ddx_c = ddx_d x_cd^* + 2 dx_d dx_cd^* + x_d ddx_cd^*`.
#[must_use]
pub fn compliant_pose(desired: &PoseTrajectory, x_cd: &PoseTrajectory) -> PoseTrajectory {
    let xcd_c = x_cd.x.conj();
    let dxcd_c = x_cd.dx.conj();
    let ddxcd_c = x_cd.ddx.conj();
    let xd = desired.x.dual_quat();
    PoseTrajectory {
        x: desired.x * x_cd.x.inverse(),
        dx: desired.dx * xcd_c + xd * dxcd_c,
        ddx: desired.ddx * xcd_c + (desired.dx * dxcd_c).scale(2.0) + xd * ddxcd_c,
    }
}

/// The wrench at the end-effector seen from the compliant frame, `varsigma^c = Ad(r_c^* r_eff)
/// varsigma^eff` (3.31): the observer changes, the point of actuation does not.
#[must_use]
pub fn wrench_in_compliant_frame(
    r_c: &UnitQuat,
    r_eff: &UnitQuat,
    wrench: &PureDualQuat,
) -> PureDualQuat {
    adjoint::ad_rotation(&(r_c.inverse() * *r_eff), wrench)
}

/// One semi-implicit Euler step of the dual velocity and the pose displacement: `zeta_new =
/// zeta + dt zeta_dot`, then `x_cd` advanced by `dy = E^-1(a) zeta_new` through the log of the
/// representative `a` with `Re P(a) >= 0`. Returns the new state and its displacement.
pub(crate) fn integrate_zeta(
    x_cd: &UnitDualQuat,
    zeta: &Vec6,
    zeta_dot: &Vec6,
    dt: f64,
) -> (UnitDualQuat, Vec6, Displacement) {
    let (a, sheet) = switched_argument(x_cd);
    let sign = if sheet == Sheet::Negative { -1.0 } else { 1.0 };
    let zeta_new = zeta + zeta_dot * dt;
    let y_dot = e_inv(&a) * zeta_new;
    let a_new = UnitDualQuat::exp(&PureDualQuat::from_vec6(&(a.log().vec6() + y_dot * dt)));
    let x_new = if sign < 0.0 { -a_new } else { a_new };
    // derivatives at the new state: dy = E^-1 zeta, ddy = E^-1 (zeta_dot - E-dot dy) (4.1.2.3)
    let (a2, sheet2) = switched_argument(&x_new);
    let sign2 = if sheet2 == Sheet::Negative { -1.0 } else { 1.0 };
    let einv = e_inv(&a2);
    let y_dot2 = einv * zeta_new;
    let y_ddot = einv * (zeta_dot - e_dot(&a2, &y_dot2) * y_dot2);
    (
        x_new,
        zeta_new,
        Displacement {
            a: a2,
            sign: sign2,
            y_dot: y_dot2,
            y_ddot,
        },
    )
}

/// Advances `(x_cd, zeta)` by [`integrate_zeta`] with the law's `dzeta`; the state changes only
/// if every result is finite. Returns the displacement trajectory.
pub(crate) fn advance_zeta(
    x_cd: &mut UnitDualQuat,
    zeta: &mut Vec6,
    zeta_dot: &Vec6,
    dt: f64,
) -> Result<PoseTrajectory, AdmittanceStepError> {
    if !vec6_finite(zeta_dot) {
        return Err(AdmittanceStepError::Singular);
    }
    let (x_new, zeta_new, disp) = integrate_zeta(x_cd, zeta, zeta_dot, dt);
    let traj = disp.trajectory();
    if !(x_new.is_finite() && vec6_finite(&zeta_new) && traj.dx.is_finite() && traj.ddx.is_finite())
    {
        return Err(AdmittanceStepError::Singular);
    }
    *x_cd = x_new;
    *zeta = zeta_new;
    Ok(traj)
}

/// `dt` and the wrench of a displacement step are usable.
pub(crate) fn step_args_ok(wrench_c: &PureDualQuat, dt: f64) -> Result<(), AdmittanceStepError> {
    if dt.is_finite() && dt > 0.0 && wrench_c.is_finite() {
        Ok(())
    } else {
        Err(AdmittanceStepError::BadInput)
    }
}

/// The control step every single-arm law shares: the measured wrench to the compliant frame
/// (`x_c = x_d x_cd^*`), the law's displacement step, then (4.3)-(4.5).
pub(crate) fn control_step(
    input: &AdmittanceInput,
    dt: f64,
    x_cd: &UnitDualQuat,
    step_displacement: impl FnOnce(&PureDualQuat) -> Result<PoseTrajectory, AdmittanceStepError>,
) -> Result<PoseTrajectory, AdmittanceStepError> {
    if !input_ok(input, dt) {
        return Err(AdmittanceStepError::BadInput);
    }
    let r_c = (input.desired.x * x_cd.inverse()).rotation();
    let wrench_c = wrench_in_compliant_frame(&r_c, &input.r_eff, &input.wrench);
    let disp = step_displacement(&wrench_c)?;
    Ok(compliant_pose(&input.desired, &disp))
}

pub(crate) fn input_ok(input: &AdmittanceInput, dt: f64) -> bool {
    dt.is_finite()
        && dt > 0.0
        && input.desired.is_finite()
        && input.wrench.is_finite()
        && input.r_eff.is_finite()
}

pub(crate) fn vec6_finite(v: &Vec6) -> bool {
    v.iter().all(|x| x.is_finite())
}
