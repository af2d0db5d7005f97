//! ACLog, the physically meaningful admittance (section 4.1.2): the impedance equation (4.19)
//! `M_d dzeta + B_d zeta + K'_d y = -I# varsigma^c`, from the kinetic energy (4.6) and the
//! port-symmetric potential (4.10), as the admittance (4.20), with the unwinding switch (4.24).

use dq::differential::w_inv_transpose_mul;
use dq::matrices::skew;
use dq::unwinding::switched_argument;
use dq::{Mat3, Mat6, PureDualQuat, UnitDualQuat, Vec6};
use serde::{Deserialize, Serialize};

use super::{
    AdmittanceInput, AdmittanceStepError, PoseTrajectory, advance_zeta, control_step, step_args_ok,
};
use crate::params::{Spd3, Spd6};

fn default_switch() -> bool {
    true
}

/// ACLog's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcLogParams {
    /// The apparent inertia `M_d` (6 x 6, rotation block first: kg m^2, then kg).
    pub inertia: Spd6,
    /// The damping `B_d` (6 x 6: N m s/rad, then N s/m).
    pub damping: Spd6,
    /// The rotational stiffness `K_phi` (N m/rad).
    pub stiffness_rotation: Spd3,
    /// The translational stiffness `K_p` (N/m).
    pub stiffness_translation: Spd3,
    /// The unwinding switch (4.24); on by default (off shows the unwinding of E7).
    #[serde(default = "default_switch")]
    pub unwinding_switch: bool,
}

/// `K'_d vec6 y` (4.16)-(4.18), the elastic wrench (flipped) of the displacement `x_cd`, whose
/// log `y = u + eps p/2` is taken as given (apply the switch before):
/// `[4 W^-T(r) K_phi u + K''_p p/2; 2 K'_p p/2]`, with `K'_p = (K_p + R K_p R^T)/2` (4.11) and
/// `K''_p = S(p)^T R K_p R^T` (4.13), `R` the rotation matrix of `r_cd` (Lemma C.2).
///
/// Computed as vectors, never forming `K'_phi`, so it stays finite at `x_cd = -1` for an
/// isotropic `K_phi`, where `W^-1` is singular.
#[must_use]
pub fn aclog_stiffness_wrench(x_cd: &UnitDualQuat, k_phi: &Mat3, k_p: &Mat3) -> Vec6 {
    let y = x_cd.log();
    let r = x_cd.rotation();
    let rm = r.rotation_matrix();
    let p = x_cd.translation();
    let rkr = rm * k_p * rm.transpose();
    let top = w_inv_transpose_mul(&r, &(k_phi * y.primary)) * 4.0
        + skew(&p).transpose() * rkr * (p * 0.5);
    let k1p = (k_p + rkr) * 0.5;
    let bottom = k1p * p;
    Vec6::from([top[0], top[1], top[2], bottom[0], bottom[1], bottom[2]])
}

/// The matrix `K'_d = [[K'_phi, K''_p], [0, 2 K'_p]]` (4.17), `K'_phi = 4 W^-T(r) K_phi`
/// (4.18): for analysis (Lemma 4.1, Example 4.1); the law uses [`aclog_stiffness_wrench`].
/// `K_phi` and `K_p` may be semi-definite here (Remark 4.2).
#[must_use]
pub fn aclog_stiffness_matrix(x_cd: &UnitDualQuat, k_phi: &Mat3, k_p: &Mat3) -> Mat6 {
    let r = x_cd.rotation();
    let rm = r.rotation_matrix();
    let p = x_cd.translation();
    let rkr = rm * k_p * rm.transpose();
    let winv_t = dq::differential::w_inv(&r).transpose();
    let mut m = Mat6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(winv_t * k_phi * 4.0));
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(skew(&p).transpose() * rkr));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(k_p + rkr));
    m
}

/// `I# v`: swaps the two 3-blocks (force first becomes moment first).
#[inline]
pub(crate) fn flip(v: &Vec6) -> Vec6 {
    Vec6::from([v[3], v[4], v[5], v[0], v[1], v[2]])
}

/// The ACLog admittance controller (4.20). State: the displacement `x_cd = x_c^* x_d` and the
/// dual velocity `zeta^c_cd = omega + eps dp` (vec6 `[omega; dp]`), both in the compliant frame.
#[derive(Clone, Debug)]
pub struct AcLog {
    params: AcLogParams,
    inertia_inv: Mat6,
    x_cd: UnitDualQuat,
    zeta: Vec6,
}

impl AcLog {
    /// A controller at rest with `x_c = x_d`.
    #[must_use]
    pub fn new(params: AcLogParams) -> AcLog {
        let inertia_inv = params.inertia.inverse();
        AcLog {
            params,
            inertia_inv,
            x_cd: UnitDualQuat::IDENTITY,
            zeta: Vec6::zeros(),
        }
    }

    /// Restarts from a displacement and dual velocity (a restart from the measured pose, a
    /// scenario's initial state).
    pub fn reset(&mut self, x_cd: UnitDualQuat, zeta: Vec6) {
        self.x_cd = x_cd;
        self.zeta = zeta;
    }

    /// New parameters (a gain change), the state (`x_cd` and `zeta`) kept as it is: the compliant
    /// pose does not jump.
    pub fn set_params(&mut self, params: AcLogParams) {
        self.inertia_inv = params.inertia.inverse();
        self.params = params;
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &AcLogParams {
        &self.params
    }

    /// The displacement `x_cd`.
    #[must_use]
    pub fn displacement(&self) -> &UnitDualQuat {
        &self.x_cd
    }

    /// The dual velocity `zeta^c_cd`, vec6 `[omega; dp]`.
    #[must_use]
    pub fn dual_velocity(&self) -> &Vec6 {
        &self.zeta
    }

    /// The displacement whose log enters the stiffness: `x_cd`, or with the switch (4.24) the
    /// one of `x_cd`, `-x_cd` nearer to 1.
    #[must_use]
    pub fn stiffness_argument(&self) -> UnitDualQuat {
        if self.params.unwinding_switch {
            switched_argument(&self.x_cd).0
        } else {
            self.x_cd
        }
    }

    /// `dzeta = M_d^-1 (-I# varsigma^c - B_d zeta - K'_d y)` (4.20) at the current state, for
    /// the wrench `varsigma^c` (vec6 `[f; m]`) in the compliant frame.
    #[must_use]
    pub fn acceleration(&self, wrench_c: &PureDualQuat) -> Vec6 {
        let k = aclog_stiffness_wrench(
            &self.stiffness_argument(),
            self.params.stiffness_rotation.matrix(),
            self.params.stiffness_translation.matrix(),
        );
        self.inertia_inv * (-flip(&wrench_c.vec6()) - self.params.damping.matrix() * self.zeta - k)
    }

    /// The stored energy `E = K + U` of Theorem 4.1: `K = zeta^T M_d zeta / 2` (4.6),
    /// `U = y^T K_d y = 2 u^T K_phi u + p^T K'_p p / 2` (4.10), `y` the log of
    /// [`AcLog::stiffness_argument`].
    #[must_use]
    pub fn energy(&self) -> f64 {
        let a = self.stiffness_argument();
        let y = a.log();
        let p = a.translation();
        let rm = a.rotation().rotation_matrix();
        let kp = self.params.stiffness_translation.matrix();
        let k1p = (kp + rm * kp * rm.transpose()) * 0.5;
        let kinetic = 0.5 * self.zeta.dot(&(self.params.inertia.matrix() * self.zeta));
        let u = y.primary;
        kinetic
            + 2.0 * u.dot(&(self.params.stiffness_rotation.matrix() * u))
            + 0.5 * p.dot(&(k1p * p))
    }

    /// One step of the error dynamics alone under the wrench `varsigma^c` in the compliant
    /// frame; returns the displacement trajectory `(x_cd, dx_cd, ddx_cd)`. With `x_d = 1` (a
    /// free-flying body, a perfect inner loop), `x_c = x_cd^*`.
    pub fn step_displacement(
        &mut self,
        wrench_c: &PureDualQuat,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        step_args_ok(wrench_c, dt)?;
        let zeta_dot = self.acceleration(wrench_c);
        advance_zeta(&mut self.x_cd, &mut self.zeta, &zeta_dot, dt)
    }

    /// One control step: the measured wrench moved to the compliant frame, the admittance
    /// (4.20), its trajectory generation (4.1.2.3) and the compliant trajectory (4.3)-(4.5).
    pub fn step(
        &mut self,
        input: &AdmittanceInput,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        let x_cd = self.x_cd;
        control_step(input, dt, &x_cd, |w| self.step_displacement(w, dt))
    }
}
