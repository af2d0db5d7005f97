//! ACLog with the DQ twist and lever arms (section 4.1.3): the impedance of ACLog written on the
//! twist `xi^c_cd = omega + eps (dp + p x omega) = A(x_cd) zeta` (3.23), driven by the wrench
//! moved to the compliant frame with its lever arm, `psi^c = Ad(x^c_eff) varsigma^eff` (3.32):
//! `M_dxi dxi + B_dxi xi + K_dxi y = -I# psi^c` (4.28)-(4.31), with the unwinding switch (4.24).

use dq::differential::{a, a_inv};
use dq::unwinding::switched_argument;
use dq::{Mat6, PureDualQuat, UnitDualQuat, Vec6, adjoint};

use super::aclog::{AcLogParams, aclog_stiffness_wrench, flip};
use super::{
    AdmittanceStepError, PoseTrajectory, compliant_pose, integrate_zeta, step_args_ok, vec6_finite,
};
use dq::matrices::skew;

/// What the twist-based ACLog reads each step: it needs the end-effector's whole pose, for the
/// lever arm of the measured wrench.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwistAdmittanceInput {
    /// The desired trajectory at the end of the step.
    pub desired: PoseTrajectory,
    /// The wrench measured at the end-effector, in its frame, vec6 `[f; m]`.
    pub wrench: PureDualQuat,
    /// The end-effector pose `x_eff` in the reference frame.
    pub x_eff: UnitDualQuat,
}

/// The twist-based ACLog controller (4.31). State: `x_cd` and the twist `xi^c_cd`.
#[derive(Clone, Debug)]
pub struct AcLogTwist {
    params: AcLogParams,
    x_cd: UnitDualQuat,
    xi: Vec6,
}

impl AcLogTwist {
    /// A controller at rest with `x_c = x_d`.
    #[must_use]
    pub fn new(params: AcLogParams) -> AcLogTwist {
        AcLogTwist {
            params,
            x_cd: UnitDualQuat::IDENTITY,
            xi: Vec6::zeros(),
        }
    }

    /// Restarts from a displacement and twist.
    pub fn reset(&mut self, x_cd: UnitDualQuat, xi: Vec6) {
        self.x_cd = x_cd;
        self.xi = xi;
    }

    /// The displacement `x_cd`.
    #[must_use]
    pub fn displacement(&self) -> &UnitDualQuat {
        &self.x_cd
    }

    /// The twist `xi^c_cd`, vec6 `[omega; dp + p x omega]`.
    #[must_use]
    pub fn twist(&self) -> &Vec6 {
        &self.xi
    }

    /// The dual velocity `zeta = A^-1(x_cd) xi` (3.23).
    #[must_use]
    pub fn dual_velocity(&self) -> Vec6 {
        a_inv(&self.x_cd) * self.xi
    }

    /// `dxi = M_dxi^-1 (-I# psi^c - B_dxi xi - K_dxi y)` (4.31), with `M_dxi = A^-T M_d A^-1`
    /// (4.28), `B_dxi = A^-T M_d d/dt(A^-1) + A^-T B_d A^-1` (4.29), `K_dxi = A^-T K'_d` (4.30),
    /// `d/dt A^-1 = [[0, 0], [-S(dp), 0]]`.
    #[must_use]
    pub fn acceleration(&self, wrench_c: &PureDualQuat) -> Vec6 {
        let ainv = a_inv(&self.x_cd);
        let ainv_t = ainv.transpose();
        let zeta = ainv * self.xi;
        let p_dot = zeta.fixed_rows::<3>(3).into_owned();
        let mut dainv = Mat6::zeros();
        dainv
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-skew(&p_dot)));
        let m = self.params.inertia.matrix();
        let m_xi = ainv_t * m * ainv;
        let b_xi = ainv_t * m * dainv + ainv_t * self.params.damping.matrix() * ainv;
        let arg = if self.params.unwinding_switch {
            switched_argument(&self.x_cd).0
        } else {
            self.x_cd
        };
        let k: Vec6 = ainv_t
            * aclog_stiffness_wrench(
                &arg,
                self.params.stiffness_rotation.matrix(),
                self.params.stiffness_translation.matrix(),
            );
        let rhs = -flip(&wrench_c.vec6()) - b_xi * self.xi - k;
        // M_dxi = A^-T M_d A^-1 is symmetric positive definite (M_d is)
        match m_xi.cholesky() {
            Some(c) => c.solve(&rhs),
            None => Vec6::from_element(f64::NAN),
        }
    }

    /// The stored energy, ACLog's: `zeta^T M_d zeta / 2 + U`, `zeta = A^-1 xi`.
    #[must_use]
    pub fn energy(&self) -> f64 {
        let mut inner = super::AcLog::new(self.params);
        inner.reset(self.x_cd, self.dual_velocity());
        inner.energy()
    }

    /// One step of the error dynamics under `psi^c` (the wrench at and in the compliant frame);
    /// returns `(x_cd, dx_cd, ddx_cd)`.
    pub fn step_displacement(
        &mut self,
        wrench_c: &PureDualQuat,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        step_args_ok(wrench_c, dt)?;
        let xi_dot = self.acceleration(wrench_c);
        if !vec6_finite(&xi_dot) {
            return Err(AdmittanceStepError::Singular);
        }
        // the pose advances with zeta = A^-1 xi, dzeta = A^-1 dxi + d/dt(A^-1) xi
        let ainv = a_inv(&self.x_cd);
        let zeta_old = ainv * self.xi;
        let p_dot = zeta_old.fixed_rows::<3>(3).into_owned();
        let mut dainv = Mat6::zeros();
        dainv
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-skew(&p_dot)));
        let zeta_dot = ainv * xi_dot + dainv * self.xi;
        let (x_new, zeta_new, disp) = integrate_zeta(&self.x_cd, &zeta_old, &zeta_dot, dt);
        let traj = disp.trajectory();
        if !(x_new.is_finite() && traj.dx.is_finite() && traj.ddx.is_finite()) {
            return Err(AdmittanceStepError::Singular);
        }
        // the twist of the new state: xi = A(x_new) zeta_new (3.23)
        self.xi = a(&x_new) * zeta_new;
        self.x_cd = x_new;
        Ok(traj)
    }

    /// One control step: `psi^c = Ad(x_c^* x_eff) varsigma^eff` (3.32), (4.31), and the compliant
    /// trajectory (4.3)-(4.5).
    pub fn step(
        &mut self,
        input: &TwistAdmittanceInput,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        if !(input.desired.x.is_finite()
            && input.desired.dx.is_finite()
            && input.desired.ddx.is_finite()
            && input.wrench.is_finite()
            && input.x_eff.is_finite())
        {
            return Err(AdmittanceStepError::BadInput);
        }
        let x_c = input.desired.x * self.x_cd.inverse();
        let psi = adjoint::ad_pose(&(x_c.inverse() * input.x_eff), &input.wrench);
        let disp = self.step_displacement(&psi, dt)?;
        Ok(compliant_pose(&input.desired, &disp))
    }
}
