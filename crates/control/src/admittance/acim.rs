//! ACIm, the baseline from the literature (Appendix D, Caccavale et al. 2008): the same
//! structure as ACLog, with the imaginary part of the rotation quaternion in the rotational
//! stiffness term, (D.1)-(D.2). It has the topological obstruction of section 4.1.2.2: at a
//! rotation of pi about an eigenvector of `K_phi` its rotational stiffness wrench vanishes.

use dq::matrices::skew;
use dq::{Mat6, PureDualQuat, UnitDualQuat, Vec6};
use serde::{Deserialize, Serialize};

use super::aclog::flip;
use super::{
    AdmittanceInput, AdmittanceStepError, PoseTrajectory, advance_zeta, control_step, step_args_ok,
};
use crate::params::{Spd3, Spd6};

/// ACIm's parameters (the same as ACLog's, without a switch: the law is the same for `x_cd`
/// and `-x_cd`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcImParams {
    /// `M_d`.
    pub inertia: Spd6,
    /// `B_d`.
    pub damping: Spd6,
    /// `K_phi`.
    pub stiffness_rotation: Spd3,
    /// `K_p`.
    pub stiffness_translation: Spd3,
}

/// The ACIm admittance controller (D.1).
#[derive(Clone, Debug)]
pub struct AcIm {
    params: AcImParams,
    inertia_inv: Mat6,
    x_cd: UnitDualQuat,
    zeta: Vec6,
}

/// `K''_d h` (D.2): `[2 E'^T(r) K_phi Im(r) + K''_p p/2; K'_p p]`, with
/// `E'(r) = Re(r) I - S(Im r)`.
#[must_use]
pub fn acim_stiffness_wrench(x_cd: &UnitDualQuat, params: &AcImParams) -> Vec6 {
    let r = x_cd.rotation();
    let eps = r.vec3();
    let rm = r.rotation_matrix();
    let p = x_cd.translation();
    let kp = params.stiffness_translation.matrix();
    let rkr = rm * kp * rm.transpose();
    let v = params.stiffness_rotation.matrix() * eps;
    // E'^T v = Re(r) v + Im(r) x v
    let top = (v * r.w + eps.cross(&v)) * 2.0 + skew(&p).transpose() * rkr * (p * 0.5);
    let bottom = (kp + rkr) * 0.5 * p;
    Vec6::from([top[0], top[1], top[2], bottom[0], bottom[1], bottom[2]])
}

impl AcIm {
    /// A controller at rest with `x_c = x_d`.
    #[must_use]
    pub fn new(params: AcImParams) -> AcIm {
        let inertia_inv = params.inertia.inverse();
        AcIm {
            params,
            inertia_inv,
            x_cd: UnitDualQuat::IDENTITY,
            zeta: Vec6::zeros(),
        }
    }

    /// Restarts from a displacement and dual velocity.
    pub fn reset(&mut self, x_cd: UnitDualQuat, zeta: Vec6) {
        self.x_cd = x_cd;
        self.zeta = zeta;
    }

    /// New parameters (a gain change), the state (`x_cd` and `zeta`) kept as it is: the compliant
    /// pose does not jump.
    pub fn set_params(&mut self, params: AcImParams) {
        self.inertia_inv = params.inertia.inverse();
        self.params = params;
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &AcImParams {
        &self.params
    }

    /// The displacement `x_cd`.
    #[must_use]
    pub fn displacement(&self) -> &UnitDualQuat {
        &self.x_cd
    }

    /// The dual velocity `zeta^c_cd`.
    #[must_use]
    pub fn dual_velocity(&self) -> &Vec6 {
        &self.zeta
    }

    /// `dzeta = M_d^-1 (-I# varsigma^c - B_d zeta - K''_d h)` (D.1).
    #[must_use]
    pub fn acceleration(&self, wrench_c: &PureDualQuat) -> Vec6 {
        let k = acim_stiffness_wrench(&self.x_cd, &self.params);
        self.inertia_inv * (-flip(&wrench_c.vec6()) - self.params.damping.matrix() * self.zeta - k)
    }

    /// The stored energy: `zeta^T M_d zeta / 2 + 2 Im(r)^T K_phi Im(r) + p^T K'_p p / 2`.
    #[must_use]
    pub fn energy(&self) -> f64 {
        let r = self.x_cd.rotation();
        let eps = r.vec3();
        let p = self.x_cd.translation();
        let rm = r.rotation_matrix();
        let kp = self.params.stiffness_translation.matrix();
        let k1p = (kp + rm * kp * rm.transpose()) * 0.5;
        0.5 * self.zeta.dot(&(self.params.inertia.matrix() * self.zeta))
            + 2.0 * eps.dot(&(self.params.stiffness_rotation.matrix() * eps))
            + 0.5 * p.dot(&(k1p * p))
    }

    /// One step of the error dynamics under the wrench in the compliant frame; returns
    /// `(x_cd, dx_cd, ddx_cd)`.
    pub fn step_displacement(
        &mut self,
        wrench_c: &PureDualQuat,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        step_args_ok(wrench_c, dt)?;
        let zeta_dot = self.acceleration(wrench_c);
        advance_zeta(&mut self.x_cd, &mut self.zeta, &zeta_dot, dt)
    }

    /// One control step, as [`super::AcLog::step`].
    pub fn step(
        &mut self,
        input: &AdmittanceInput,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        let x_cd = self.x_cd;
        control_step(input, dt, &x_cd, |w| self.step_displacement(w, dt))
    }
}
