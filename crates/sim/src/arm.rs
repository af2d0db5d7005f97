//! The simulated arms.

// Joint-indexed loops over several parallel vectors read better with the index.
#![allow(clippy::needless_range_loop)]

use core::fmt;

use dq::PureDualQuat;
use model::dynamics::forward_dynamics;
use model::kinematics::geometric_jacobian;
use model::{ChainData, MotorInertia, SerialChain};

/// How the torque-actuated arm is integrated over one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// (5.1): `qdd = FD(q, qd, tau)`, `qd += T qdd`, `q += T qd` (the new velocity).
    SemiImplicitEuler,
    /// The classic fourth-order Runge-Kutta on `(q, qd)`, the torque held over the step.
    Rk4,
}

/// Why a simulation step was refused; the state is left as it was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimStepError {
    /// An input has the wrong length, is not finite, or `dt <= 0`.
    BadInput,
    /// The dynamics produced a non-finite state (the arm blew up, as E1's does).
    Diverged,
}

impl fmt::Display for SimStepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimStepError::BadInput => write!(
                f,
                "a simulation input has the wrong length, is not finite, or dt <= 0"
            ),
            SimStepError::Diverged => write!(f, "the simulated arm diverged (a non-finite state)"),
        }
    }
}

impl std::error::Error for SimStepError {}

/// The torque-actuated arm's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueArmParams {
    /// Whether the plant carries the motor inertia `Mm` of (3.53) (E2-E5) or not (E1).
    pub motor_inertia: MotorInertia,
    /// Viscous friction per joint, `tau_friction = f_i qd_i` (E1: 0.01 N m s/rad).
    pub friction: Vec<f64>,
    /// The integration scheme.
    pub integrator: Integrator,
}

/// The torque-actuated arm: state `(q, qd)`, the chain's free joints.
#[derive(Clone, Debug)]
pub struct TorqueArm {
    params: TorqueArmParams,
    data: ChainData,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// Stage storage: k1..k4, the stage state (q, qd), a spare, the net torque, the RK4
    /// velocity sum.
    k: [Vec<f64>; 9],
}

impl TorqueArm {
    /// An arm at `q0` at rest. `friction` must have one entry per degree of freedom.
    pub fn new(
        chain: &SerialChain,
        params: TorqueArmParams,
        q0: &[f64],
    ) -> Result<TorqueArm, SimStepError> {
        let n = chain.dof();
        if params.friction.len() != n
            || q0.len() != n
            || !params.friction.iter().chain(q0).all(|v| v.is_finite())
        {
            return Err(SimStepError::BadInput);
        }
        Ok(TorqueArm {
            params,
            data: ChainData::new(chain),
            q: q0.to_vec(),
            qd: vec![0.0; n],
            k: core::array::from_fn(|_| vec![0.0; n]),
        })
    }

    /// Joint positions.
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities.
    #[must_use]
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Sets the state.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) -> Result<(), SimStepError> {
        if q.len() != self.q.len()
            || qd.len() != self.qd.len()
            || !q.iter().chain(qd).all(|v| v.is_finite())
        {
            return Err(SimStepError::BadInput);
        }
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        Ok(())
    }

    /// `qdd` at `(q, qd)` under `tau` and the external wrench (in the reference frame, at the
    /// end-effector point, vec6 `[f; m]`), into `out`.
    #[allow(clippy::too_many_arguments)]
    fn acceleration(
        chain: &SerialChain,
        data: &mut ChainData,
        params: &TorqueArmParams,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        wrench: &PureDualQuat,
        net: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), SimStepError> {
        // tau_net = tau - F qd + J_g^T [m; f] (the geometric Jacobian is angular first)
        let jg = geometric_jacobian(chain, data, q).map_err(|_| SimStepError::BadInput)?;
        let w = wrench.vec6();
        for i in 0..tau.len() {
            let mut ext = 0.0;
            for r in 0..3 {
                ext += jg[(r, i)] * w[3 + r] + jg[(3 + r, i)] * w[r];
            }
            net[i] = tau[i] - params.friction[i] * qd[i] + ext;
        }
        let qdd = forward_dynamics(chain, data, q, qd, net, params.motor_inertia)
            .map_err(|_| SimStepError::Diverged)?;
        out.copy_from_slice(qdd.as_slice());
        Ok(())
    }

    /// Advances by `dt` under the joint torques `tau` and the external wrench `wrench` at the
    /// end-effector (reference frame, `[f; m]`).
    pub fn step(
        &mut self,
        chain: &SerialChain,
        tau: &[f64],
        wrench: &PureDualQuat,
        dt: f64,
    ) -> Result<(), SimStepError> {
        let n = self.q.len();
        let usable = tau.len() == n
            && tau.iter().all(|v| v.is_finite())
            && wrench.is_finite()
            && dt.is_finite()
            && dt > 0.0;
        if !usable {
            return Err(SimStepError::BadInput);
        }
        let [k1, k2, k3, k4, qa, qda, acc, net, v_sum] = &mut self.k;
        match self.params.integrator {
            Integrator::SemiImplicitEuler => {
                Self::acceleration(
                    chain,
                    &mut self.data,
                    &self.params,
                    &self.q,
                    &self.qd,
                    tau,
                    wrench,
                    net,
                    acc,
                )?;
                for i in 0..n {
                    qda[i] = self.qd[i] + dt * acc[i];
                    qa[i] = self.q[i] + dt * qda[i];
                }
            }
            Integrator::Rk4 => {
                // y = (q, qd), y' = (qd, qdd); k_i hold qdd at the stages, the velocities are the
                // stage velocities
                let (q0, v0) = (&self.q, &self.qd);
                Self::acceleration(
                    chain,
                    &mut self.data,
                    &self.params,
                    q0,
                    v0,
                    tau,
                    wrench,
                    net,
                    k1,
                )?;
                for i in 0..n {
                    qa[i] = q0[i] + 0.5 * dt * v0[i];
                    qda[i] = v0[i] + 0.5 * dt * k1[i];
                }
                Self::acceleration(
                    chain,
                    &mut self.data,
                    &self.params,
                    qa,
                    qda,
                    tau,
                    wrench,
                    net,
                    k2,
                )?;
                // v2 = qda (kept in acc for stage 3's position)
                acc.copy_from_slice(qda);
                for i in 0..n {
                    qa[i] = q0[i] + 0.5 * dt * acc[i];
                    qda[i] = v0[i] + 0.5 * dt * k2[i];
                }
                Self::acceleration(
                    chain,
                    &mut self.data,
                    &self.params,
                    qa,
                    qda,
                    tau,
                    wrench,
                    net,
                    k3,
                )?;
                // v3 = qda; stage 4 at q0 + dt v3, v0 + dt k3
                for i in 0..n {
                    v_sum[i] = v0[i] + 2.0 * acc[i] + 2.0 * qda[i];
                    qa[i] = q0[i] + dt * qda[i];
                    qda[i] = v0[i] + dt * k3[i];
                }
                // v4 = qda
                Self::acceleration(
                    chain,
                    &mut self.data,
                    &self.params,
                    qa,
                    qda,
                    tau,
                    wrench,
                    net,
                    k4,
                )?;
                for i in 0..n {
                    let q_new = q0[i] + dt / 6.0 * (v_sum[i] + qda[i]);
                    let v_new = v0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    qa[i] = q_new;
                    qda[i] = v_new;
                }
            }
        }
        if !qa.iter().chain(qda.iter()).all(|v| v.is_finite()) {
            return Err(SimStepError::Diverged);
        }
        self.q.copy_from_slice(qa);
        self.qd.copy_from_slice(qda);
        Ok(())
    }
}

/// The position-actuated arm's parameters (the LWR4+ under FRI joint-position command).
#[derive(Clone, Debug, PartialEq)]
pub struct PositionArmParams {
    /// The servo's first-order lag (s): the joint moves toward the command at `(q_cmd - q) /
    /// lag`; 0 makes it reach the command within the speed limit in one step.
    pub lag: f64,
}

/// The position-actuated arm: commanded positions tracked within the speed limits of the
/// description, behind a first-order lag.
#[derive(Clone, Debug)]
pub struct PositionArm {
    params: PositionArmParams,
    limits: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
}

impl PositionArm {
    /// An arm at `q0` at rest.
    pub fn new(
        chain: &SerialChain,
        params: PositionArmParams,
        q0: &[f64],
    ) -> Result<PositionArm, SimStepError> {
        if q0.len() != chain.dof()
            || !q0.iter().all(|v| v.is_finite())
            || !(params.lag.is_finite() && params.lag >= 0.0)
        {
            return Err(SimStepError::BadInput);
        }
        Ok(PositionArm {
            limits: chain.active_limits().map(|l| l.velocity).collect(),
            params,
            q: q0.to_vec(),
            qd: vec![0.0; q0.len()],
        })
    }

    /// Joint positions.
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities of the last step.
    #[must_use]
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Advances by `dt` toward the commanded positions.
    pub fn step(&mut self, q_cmd: &[f64], dt: f64) -> Result<(), SimStepError> {
        if q_cmd.len() != self.q.len()
            || !q_cmd.iter().all(|v| v.is_finite())
            || !(dt.is_finite() && dt > 0.0)
        {
            return Err(SimStepError::BadInput);
        }
        let tau = self.params.lag.max(dt);
        for i in 0..self.q.len() {
            let v = ((q_cmd[i] - self.q[i]) / tau).clamp(-self.limits[i], self.limits[i]);
            self.qd[i] = v;
            self.q[i] += dt * v;
        }
        Ok(())
    }
}
