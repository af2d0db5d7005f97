//! ACLogOnly (section 4.1, 4.1.1): the impedance imposed on the log of the displacement,
//! `M_d ddy + B_d dy + K_d y = -varsigma_log` (4.1), `varsigma_log = (I# E(x_cd))^T
//! varsigma^c` (3.33), integrated as the admittance (4.2). Simple, and it unwinds: its
//! equilibrium is `y = 0`, `x_cd = 1` only.

use dq::differential::e;
use dq::{Mat6, PureDualQuat, UnitDualQuat, Vec6};
use serde::{Deserialize, Serialize};

use super::aclog::flip;
use super::{
    AdmittanceInput, AdmittanceStepError, Displacement, PoseTrajectory, control_step, step_args_ok,
    vec6_finite,
};
use crate::params::Spd6;

/// ACLogOnly's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcLogOnlyParams {
    /// `M_d`.
    pub inertia: Spd6,
    /// `B_d`.
    pub damping: Spd6,
    /// `K_d`, on `vec6 y = [n phi/2; p/2]`.
    pub stiffness: Spd6,
}

/// The ACLogOnly admittance controller (4.2). State: `y = log x_cd` and `dy`.
#[derive(Clone, Debug)]
pub struct AcLogOnly {
    params: AcLogOnlyParams,
    inertia_inv: Mat6,
    y: Vec6,
    y_dot: Vec6,
}

impl AcLogOnly {
    /// A controller at rest with `x_c = x_d`.
    #[must_use]
    pub fn new(params: AcLogOnlyParams) -> AcLogOnly {
        let inertia_inv = params.inertia.inverse();
        AcLogOnly {
            params,
            inertia_inv,
            y: Vec6::zeros(),
            y_dot: Vec6::zeros(),
        }
    }

    /// Restarts from `x_cd` (its log) and `dy`.
    pub fn reset(&mut self, x_cd: UnitDualQuat, y_dot: Vec6) {
        self.y = x_cd.log().vec6();
        self.y_dot = y_dot;
    }

    /// New parameters (a gain change), the state (`y` and `dy`) kept as it is: the compliant
    /// pose does not jump.
    pub fn set_params(&mut self, params: AcLogOnlyParams) {
        self.inertia_inv = params.inertia.inverse();
        self.params = params;
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &AcLogOnlyParams {
        &self.params
    }

    /// `vec6 y = vec6 log x_cd`.
    #[must_use]
    pub fn log_displacement(&self) -> &Vec6 {
        &self.y
    }

    /// `vec6 dy`.
    #[must_use]
    pub fn log_rate(&self) -> &Vec6 {
        &self.y_dot
    }

    /// `x_cd = exp y`.
    #[must_use]
    pub fn displacement(&self) -> UnitDualQuat {
        UnitDualQuat::exp(&PureDualQuat::from_vec6(&self.y))
    }

    /// The dual velocity `zeta = E(x_cd) dy` (3.19).
    #[must_use]
    pub fn dual_velocity(&self) -> Vec6 {
        e(&self.displacement()) * self.y_dot
    }

    /// `ddy = M_d^-1 (-B_d dy - K_d y - varsigma_log)` (4.2).
    #[must_use]
    pub fn acceleration(&self, wrench_c: &PureDualQuat) -> Vec6 {
        let sigma_log = e(&self.displacement()).transpose() * flip(&wrench_c.vec6());
        self.inertia_inv
            * (-self.params.damping.matrix() * self.y_dot
                - self.params.stiffness.matrix() * self.y
                - sigma_log)
    }

    /// The stored energy of (4.1) in log coordinates: `dy^T M_d dy / 2 + y^T K_d y / 2`.
    #[must_use]
    pub fn energy(&self) -> f64 {
        0.5 * self.y_dot.dot(&(self.params.inertia.matrix() * self.y_dot))
            + 0.5 * self.y.dot(&(self.params.stiffness.matrix() * self.y))
    }

    /// One step under the wrench in the compliant frame; returns `(x_cd, dx_cd, ddx_cd)`
    /// (4.1.1).
    pub fn step_displacement(
        &mut self,
        wrench_c: &PureDualQuat,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        step_args_ok(wrench_c, dt)?;
        let y_ddot = self.acceleration(wrench_c);
        let y_dot = self.y_dot + y_ddot * dt;
        let y = self.y + y_dot * dt;
        let disp = Displacement {
            a: UnitDualQuat::exp(&PureDualQuat::from_vec6(&y)),
            sign: 1.0,
            y_dot,
            y_ddot,
        };
        let traj = disp.trajectory();
        if !(vec6_finite(&y) && vec6_finite(&y_dot) && traj.dx.is_finite() && traj.ddx.is_finite())
        {
            return Err(AdmittanceStepError::Singular);
        }
        self.y = y;
        self.y_dot = y_dot;
        Ok(traj)
    }

    /// One control step (4.2), (4.3)-(4.5).
    pub fn step(
        &mut self,
        input: &AdmittanceInput,
        dt: f64,
    ) -> Result<PoseTrajectory, AdmittanceStepError> {
        let x_cd = self.displacement();
        control_step(input, dt, &x_cd, |w| self.step_displacement(w, dt))
    }
}
