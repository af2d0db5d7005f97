//! The whole-body bimanual admittance (section 4.1.4): the twist-based ACLog (4.31) on the
//! absolute variable, driven by the external wrench, and on the relative variable, driven by
//! the internal wrench, with block-diagonal impedances, `dxi_wb = M_wb^-1 (-I# psi_wb - B_wb
//! xi_wb - K_wb y_wb)`. The blocks do not couple, so it is two twist laws stepped together.
//!
//! The text writes `psi_wb` with an `I#` already applied to each block and then applies `I#`
//! again in the law; the two would cancel and drive rotations by forces. Here each block gets
//! one `I#`, as (4.31) does.

use dq::{PureDualQuat, adjoint};

use super::{AcLogParams, AcLogTwist, AdmittanceStepError, PoseTrajectory, compliant_pose};

/// What the whole-body admittance reads each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WholeBodyAdmittanceInput {
    /// The desired absolute trajectory `(x_abs_d, ...)` (in the world frame, (3.46)).
    pub absolute: PoseTrajectory,
    /// The desired relative trajectory `(x_rel_d, ...)` (3.41).
    pub relative: PoseTrajectory,
    /// The external wrench `psi^0_ext` (3.50), in and at the world frame, vec6 `[f; m]`.
    pub external: PureDualQuat,
    /// The internal wrench `psi^0_int` (3.51), in and at the world frame.
    pub internal: PureDualQuat,
}

/// The compliant absolute and relative trajectories.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WholeBodyCompliant {
    /// `(x_abs_c, ...)`.
    pub absolute: PoseTrajectory,
    /// `(x_rel_c, ...)`.
    pub relative: PoseTrajectory,
}

/// The whole-body admittance controller of section 4.1.4.
#[derive(Clone, Debug)]
pub struct WholeBodyAdmittance {
    absolute: AcLogTwist,
    relative: AcLogTwist,
}

impl WholeBodyAdmittance {
    /// The absolute and relative impedances.
    #[must_use]
    pub fn new(absolute: AcLogParams, relative: AcLogParams) -> WholeBodyAdmittance {
        WholeBodyAdmittance {
            absolute: AcLogTwist::new(absolute),
            relative: AcLogTwist::new(relative),
        }
    }

    /// The absolute block.
    #[must_use]
    pub fn absolute(&self) -> &AcLogTwist {
        &self.absolute
    }

    /// The relative block.
    #[must_use]
    pub fn relative(&self) -> &AcLogTwist {
        &self.relative
    }

    /// One step of both blocks: the wrenches move to the compliant frames, `Ad(x_abs_c^*)
    /// psi^0_ext` and `Ad(x_rel_c^*) psi^0_int`, with their lever arms (3.32).
    pub fn step(
        &mut self,
        input: &WholeBodyAdmittanceInput,
        dt: f64,
    ) -> Result<WholeBodyCompliant, AdmittanceStepError> {
        if !(input.external.is_finite() && input.internal.is_finite()) {
            return Err(AdmittanceStepError::BadInput);
        }
        let abs_c = input.absolute.x * self.absolute.displacement().inverse();
        let rel_c = input.relative.x * self.relative.displacement().inverse();
        let w_abs = adjoint::ad_pose(&abs_c.inverse(), &input.external);
        let w_rel = adjoint::ad_pose(&rel_c.inverse(), &input.internal);
        // step both or neither: a refused relative step restores the absolute block
        let saved = self.absolute.clone();
        let da = self.absolute.step_displacement(&w_abs, dt)?;
        let dr = match self.relative.step_displacement(&w_rel, dt) {
            Ok(d) => d,
            Err(e) => {
                self.absolute = saved;
                return Err(e);
            }
        };
        Ok(WholeBodyCompliant {
            absolute: compliant_pose(&input.absolute, &da),
            relative: compliant_pose(&input.relative, &dr),
        })
    }
}
