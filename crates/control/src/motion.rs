//! The closed set of the motion laws the servo runs (inner loops, sections 4.2-4.3):
//! [`InnerLoop`], the parameter set as the cell's configuration writes it (`[servo.inner]`), and
//! [`MotionController`], the law built from it for a chain, with its state.
//!
//! Position mode: the second-order kinematic controller (4.36)-(4.37) gives joint
//! accelerations, integrated on the commanded joint state with the speed and acceleration
//! clamps of [`KinematicLimits`]. Torque mode: TPID (4.60), TIDFL (4.57)-(4.59) or TAC (4.61)
//! with the ACD adaptation (4.56) give joint torques from the filtered measurement.

use core::fmt;

use model::SerialChain;
use serde::{Deserialize, Serialize};

use crate::admittance::PoseTrajectory;
use crate::dynamic::{AdaptiveKind, AdaptiveParams, DynamicStepError, JointGains};
use crate::kinematic::{KinematicStepError, SecondOrderKinematic, SecondOrderParams};
use crate::params::{ParamError, Spd6, positive};
use crate::task_space::{TaskAdaptive, TaskGains, TaskLaw, TaskSpaceController};

/// Which inner loop, and its gains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "controller", rename_all = "snake_case", deny_unknown_fields)]
pub enum InnerLoop {
    /// The second-order kinematic controller (position mode), (4.36)-(4.37).
    SecondOrderKinematic {
        /// `K_P` (1/s^2), isotropic.
        kp: f64,
        /// `K_D` (1/s), isotropic.
        kd: f64,
        /// `k_dis` of the dissipative term (1/s).
        dissipation: f64,
        /// The joint speed clamp (rad/s).
        speed_limit: f64,
        /// The joint acceleration clamp (rad/s^2): the whole acceleration is scaled down to
        /// it (its direction kept), so a reference that jumps never makes the commanded
        /// velocity jump.
        #[serde(default = "default_acceleration_limit")]
        acceleration_limit: f64,
    },
    /// TPID (4.60), torque mode, with the joint-equivalent gains of 5.4.1.
    Tpid {
        /// `K_Pq`, `K_Dq`, `K_Iq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
    },
    /// TIDFL (4.57)-(4.59), torque mode.
    Tidfl {
        /// `K_Pq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
    },
    /// TAC (4.61) with the ACD adaptation (4.56), torque mode.
    Tac {
        /// `K_Pq`.
        kp: f64,
        /// `K_Dq`.
        kd: f64,
        /// `K_Iq`.
        ki: f64,
        /// `alpha` of the sliding vector.
        alpha: f64,
        /// The adaptation rate `L` (one for all joints).
        rate: f64,
        /// The initial estimates.
        initial: Vec<f64>,
    },
}

fn default_acceleration_limit() -> f64 {
    10.0
}

impl InnerLoop {
    /// The thesis's kinematic gains (5.5): `K_P = 25`, `K_D = 10`, `k_dis = 1`, 0.2 rad/s.
    #[must_use]
    pub fn default_kinematic() -> InnerLoop {
        InnerLoop::SecondOrderKinematic {
            kp: 25.0,
            kd: 10.0,
            dissipation: 1.0,
            speed_limit: 0.2,
            acceleration_limit: default_acceleration_limit(),
        }
    }

    /// Whether the loop commands torques.
    #[must_use]
    pub fn is_torque(&self) -> bool {
        !matches!(self, InnerLoop::SecondOrderKinematic { .. })
    }

    /// Which of the laws it is.
    #[must_use]
    pub fn kind(&self) -> MotionLawKind {
        match self {
            InnerLoop::SecondOrderKinematic { .. } => MotionLawKind::SecondOrderKinematic,
            InnerLoop::Tpid { .. } => MotionLawKind::Tpid,
            InnerLoop::Tidfl { .. } => MotionLawKind::Tidfl,
            InnerLoop::Tac { .. } => MotionLawKind::Tac,
        }
    }
}

/// One of the motion laws, without its gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MotionLawKind {
    /// The second-order kinematic controller (4.36)-(4.37), position mode.
    SecondOrderKinematic,
    /// TPID (4.60), torque mode.
    Tpid,
    /// TIDFL (4.57)-(4.59), torque mode.
    Tidfl,
    /// TAC (4.61) with the ACD adaptation (4.56), torque mode.
    Tac,
}

impl MotionLawKind {
    /// Its name in the configuration (`controller = "..."`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            MotionLawKind::SecondOrderKinematic => "second_order_kinematic",
            MotionLawKind::Tpid => "tpid",
            MotionLawKind::Tidfl => "tidfl",
            MotionLawKind::Tac => "tac",
        }
    }
}

impl fmt::Display for MotionLawKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an [`InnerLoop`] could not be built: the key of `[servo.inner]` refused, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotionLawError {
    /// `kp` (`K_P` of (4.35), or `K_Pq` of 5.4.1).
    Kp(ParamError),
    /// `kd` (`K_D`, or `K_Dq`).
    Kd(ParamError),
    /// `ki` (`K_Iq`).
    Ki(ParamError),
    /// `dissipation` (`k_dis` of (4.37)).
    Dissipation(ParamError),
    /// `speed_limit` is not a finite number > 0 (rad/s).
    SpeedLimit {
        /// The value given.
        value: f64,
    },
    /// `acceleration_limit` is not a finite number > 0 (rad/s^2).
    AccelerationLimit {
        /// The value given.
        value: f64,
    },
    /// `alpha` of TAC's sliding vector.
    Alpha(ParamError),
    /// `rate`, TAC's adaptation rate `L`.
    Rate(ParamError),
    /// `initial`, TAC's initial estimates: one finite number per joint.
    Initial(ParamError),
    /// The law refused its parameters for this chain on a ground the keys above do not
    /// cover (the cause says which).
    Law {
        /// The law.
        law: MotionLawKind,
        /// Why.
        cause: ParamError,
    },
}

impl fmt::Display for MotionLawError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use MotionLawError as E;
        match self {
            E::Kp(e) => write!(f, "kp: {e}"),
            E::Kd(e) => write!(f, "kd: {e}"),
            E::Ki(e) => write!(f, "ki: {e}"),
            E::Dissipation(e) => write!(f, "dissipation: {e}"),
            E::SpeedLimit { value } => write!(f, "speed_limit = {value}: must be > 0 (rad/s)"),
            E::AccelerationLimit { value } => {
                write!(f, "acceleration_limit = {value}: must be > 0 (rad/s^2)")
            }
            E::Alpha(e) => write!(f, "alpha: {e}"),
            E::Rate(e) => write!(f, "rate: {e}"),
            E::Initial(e) => write!(f, "initial: {e}"),
            E::Law { law, cause } => write!(f, "{law}: {cause}"),
        }
    }
}

impl std::error::Error for MotionLawError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        use MotionLawError as E;
        match self {
            E::Kp(e)
            | E::Kd(e)
            | E::Ki(e)
            | E::Dissipation(e)
            | E::Alpha(e)
            | E::Rate(e)
            | E::Initial(e)
            | E::Law { cause: e, .. } => Some(e),
            E::SpeedLimit { .. } | E::AccelerationLimit { .. } => None,
        }
    }
}

/// Why a motion step was refused; the law's state is left as it was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotionStepError {
    /// The kinematic law refused the step (an input not finite or of the wrong size, or the
    /// law singular).
    Kinematic(KinematicStepError),
    /// The torque law refused the step.
    Dynamic(DynamicStepError),
    /// [`MotionController::step_position`] on a torque law.
    NotPositionMode,
}

impl From<KinematicStepError> for MotionStepError {
    fn from(e: KinematicStepError) -> Self {
        MotionStepError::Kinematic(e)
    }
}

impl From<DynamicStepError> for MotionStepError {
    fn from(e: DynamicStepError) -> Self {
        MotionStepError::Dynamic(e)
    }
}

impl fmt::Display for MotionStepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MotionStepError::Kinematic(e) => e.fmt(f),
            MotionStepError::Dynamic(e) => e.fmt(f),
            MotionStepError::NotPositionMode => {
                f.write_str("a torque law has no position-mode step")
            }
        }
    }
}

impl std::error::Error for MotionStepError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            MotionStepError::Kinematic(e) => Some(e),
            MotionStepError::Dynamic(e) => Some(e),
            MotionStepError::NotPositionMode => None,
        }
    }
}

/// The joint speed and acceleration clamps of position mode (5.5: 0.2 rad/s in the thesis's
/// experiments), both finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicLimits {
    speed_limit: f64,
    acceleration_limit: f64,
}

impl KinematicLimits {
    /// The clamps (rad/s, rad/s^2), refused unless finite and positive.
    pub fn new(speed_limit: f64, acceleration_limit: f64) -> Result<Self, MotionLawError> {
        if !(speed_limit.is_finite() && speed_limit > 0.0) {
            return Err(MotionLawError::SpeedLimit { value: speed_limit });
        }
        if !(acceleration_limit.is_finite() && acceleration_limit > 0.0) {
            return Err(MotionLawError::AccelerationLimit {
                value: acceleration_limit,
            });
        }
        Ok(KinematicLimits {
            speed_limit,
            acceleration_limit,
        })
    }

    /// The joint speed clamp (rad/s).
    #[must_use]
    pub fn speed_limit(&self) -> f64 {
        self.speed_limit
    }

    /// The joint acceleration clamp (rad/s^2).
    #[must_use]
    pub fn acceleration_limit(&self) -> f64 {
        self.acceleration_limit
    }

    /// One step of the commanded joint state `(q, qd)` under the accelerations `qdd`
    /// ("Newton's first-order approximation" of 5.5): `qd += dt qdd`, `q += dt qd`, with the
    /// whole acceleration scaled down to its clamp and then the whole velocity to its clamp,
    /// each keeping its direction, so that the arm slows down along its path instead of
    /// leaving it (clamping each joint on its own bends the Cartesian path: 12 mm off a 5 cm
    /// move at 0.2 rad/s) and a reference that jumps never makes the velocity jump.
    pub fn integrate(&self, qdd: &[f64], q: &mut [f64], qd: &mut [f64], dt: f64) {
        let a_scale = qdd
            .iter()
            .fold(1.0f64, |m, a| m.max(a.abs() / self.acceleration_limit));
        let mut worst: f64 = 1.0;
        for (v, a) in qd.iter().zip(qdd) {
            let next = v + dt * a / a_scale;
            worst = worst.max(next.abs() / self.speed_limit);
        }
        for ((v, p), a) in qd.iter_mut().zip(q.iter_mut()).zip(qdd) {
            let next = *v + dt * a / a_scale;
            *v = next / worst;
            *p += dt * *v;
        }
    }
}

/// What a motion law gives for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotionOutput<'a> {
    /// Position mode: the joint accelerations `qdd` (rad/s^2), to integrate.
    Acceleration(&'a [f64]),
    /// Torque mode: the joint torques `tau` (N m).
    Torque(&'a [f64]),
}

/// The integral clamps of the task-space laws (E5: 1 on the rotation part of `vec8 x_e`, 0.06
/// on the translation part).
const INTEGRAL_LIMITS: [f64; 8] = [1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06];

/// One of the motion laws the servo runs, built for a chain from its [`InnerLoop`], with its
/// state and working memory: the closed set the servo dispatches over.
#[derive(Clone, Debug)]
pub enum MotionController {
    /// The second-order kinematic controller (4.36)-(4.37) and the clamps its accelerations
    /// are integrated with (position mode).
    Kinematic {
        /// The law.
        law: Box<SecondOrderKinematic>,
        /// The joint speed and acceleration clamps.
        limits: KinematicLimits,
    },
    /// TPID (4.60) or TIDFL (4.57)-(4.59), as its [`TaskLaw`] says (torque mode).
    TaskSpace(Box<TaskSpaceController>),
    /// TAC (4.61) with the ACD adaptation (4.56) (torque mode).
    TaskAdaptive(Box<TaskAdaptive>),
}

impl MotionController {
    /// The law `inner` names, for `chain`, at rest. The kinematic law has `K_P = kp I`, `K_D =
    /// kd I` (6 x 6) and the unwinding switch (Remark 4.7); the task-space laws the uniform
    /// joint-equivalent gains of 5.4.1 with E5's integral clamps, TAC a uniform adaptation
    /// rate and ACD's return rate `Lambda = 1`. Refused, naming the key, when a gain or limit
    /// is out of its range or `initial` does not have one finite estimate per joint.
    pub fn new(inner: &InnerLoop, chain: &SerialChain) -> Result<MotionController, MotionLawError> {
        let n = chain.dof();
        let task_gains = |kp: f64, kd: f64, ki: f64| TaskGains {
            joint: JointGains::uniform(n, kp, kd, ki, 1.0),
            integral_limits: INTEGRAL_LIMITS,
        };
        let law_error =
            |law: MotionLawKind| move |cause: ParamError| MotionLawError::Law { law, cause };
        Ok(match inner {
            InnerLoop::SecondOrderKinematic {
                kp,
                kd,
                dissipation,
                speed_limit,
                acceleration_limit,
            } => {
                let limits = KinematicLimits::new(*speed_limit, *acceleration_limit)?;
                let params = SecondOrderParams {
                    gain_p: Spd6::scaled_identity(*kp).map_err(MotionLawError::Kp)?,
                    gain_d: Spd6::scaled_identity(*kd).map_err(MotionLawError::Kd)?,
                    dissipation: *dissipation,
                    unwinding_switch: true,
                    rank_tolerance: 1e-9,
                };
                params.validate().map_err(MotionLawError::Dissipation)?;
                MotionController::Kinematic {
                    law: Box::new(
                        SecondOrderKinematic::new(params, chain)
                            .map_err(law_error(MotionLawKind::SecondOrderKinematic))?,
                    ),
                    limits,
                }
            }
            InnerLoop::Tpid { kp, kd, ki } | InnerLoop::Tidfl { kp, kd, ki } => {
                joint_gains_ok(*kp, *kd, *ki)?;
                let (task_law, kind) = match inner {
                    InnerLoop::Tpid { .. } => (TaskLaw::Tpid, MotionLawKind::Tpid),
                    _ => (TaskLaw::Tidfl, MotionLawKind::Tidfl),
                };
                MotionController::TaskSpace(Box::new(
                    TaskSpaceController::new(task_law, task_gains(*kp, *kd, *ki), chain)
                        .map_err(law_error(kind))?,
                ))
            }
            InnerLoop::Tac {
                kp,
                kd,
                ki,
                alpha,
                rate,
                initial,
            } => {
                joint_gains_ok(*kp, *kd, *ki)?;
                positive(*alpha).map_err(MotionLawError::Alpha)?;
                positive(*rate).map_err(MotionLawError::Rate)?;
                if initial.len() != n {
                    return Err(MotionLawError::Initial(ParamError::WrongShape {
                        expected: (n, 1),
                        got: (initial.len(), 1),
                    }));
                }
                if let Some(bad) = initial.iter().find(|v| !v.is_finite()) {
                    return Err(MotionLawError::Initial(ParamError::OutOfRange {
                        value: *bad,
                        must_be: "finite",
                    }));
                }
                MotionController::TaskAdaptive(Box::new(
                    TaskAdaptive::new(
                        task_gains(*kp, *kd, *ki),
                        AdaptiveParams {
                            gains: JointGains::uniform(n, *kp, *kd, *ki, 1.0),
                            alpha: *alpha,
                            rates: vec![*rate; n],
                            initial: initial.clone(),
                            kind: AdaptiveKind::Acd {
                                return_rate: vec![1.0; n],
                            },
                        },
                        chain,
                    )
                    .map_err(law_error(MotionLawKind::Tac))?,
                ))
            }
        })
    }

    /// Which law it is.
    #[must_use]
    pub fn kind(&self) -> MotionLawKind {
        match self {
            MotionController::Kinematic { .. } => MotionLawKind::SecondOrderKinematic,
            MotionController::TaskSpace(c) => match c.law() {
                TaskLaw::Tpid => MotionLawKind::Tpid,
                TaskLaw::Tidfl => MotionLawKind::Tidfl,
            },
            MotionController::TaskAdaptive(_) => MotionLawKind::Tac,
        }
    }

    /// Whether the law commands torques (otherwise joint positions, through
    /// [`MotionController::step_position`]).
    #[must_use]
    pub fn is_torque(&self) -> bool {
        !matches!(self, MotionController::Kinematic { .. })
    }

    /// The position-mode clamps (`None` for a torque law).
    #[must_use]
    pub fn limits(&self) -> Option<KinematicLimits> {
        match self {
            MotionController::Kinematic { limits, .. } => Some(*limits),
            _ => None,
        }
    }

    /// One step of the law at `(q, qd)` tracking `reference`: the joint accelerations of
    /// (4.36)-(4.37) (position mode: `(q, qd)` is the commanded joint state), or the joint
    /// torques of (4.60), (4.57) or (4.61) with (4.56) (torque mode: `(q, qd)` is the filtered
    /// measurement).
    pub fn step(
        &mut self,
        chain: &SerialChain,
        q: &[f64],
        qd: &[f64],
        reference: &PoseTrajectory,
        dt: f64,
    ) -> Result<MotionOutput<'_>, MotionStepError> {
        Ok(match self {
            MotionController::Kinematic { law, .. } => {
                MotionOutput::Acceleration(law.step(chain, q, qd, reference, dt)?)
            }
            MotionController::TaskSpace(c) => {
                MotionOutput::Torque(c.step(chain, q, qd, reference, dt)?)
            }
            MotionController::TaskAdaptive(c) => {
                MotionOutput::Torque(c.step(chain, q, qd, reference, dt)?)
            }
        })
    }

    /// One position-mode cycle on the commanded joint state `(q, qd)`: the accelerations of
    /// (4.36)-(4.37) at it, integrated in place by [`KinematicLimits::integrate`]. Refused,
    /// with `(q, qd)` unchanged, when the law refuses the step or is a torque law.
    pub fn step_position(
        &mut self,
        chain: &SerialChain,
        q: &mut [f64],
        qd: &mut [f64],
        reference: &PoseTrajectory,
        dt: f64,
    ) -> Result<(), MotionStepError> {
        match self {
            MotionController::Kinematic { law, limits } => {
                let qdd = law.step(chain, q, qd, reference, dt)?;
                limits.integrate(qdd, q, qd, dt);
                Ok(())
            }
            MotionController::TaskSpace(_) | MotionController::TaskAdaptive(_) => {
                Err(MotionStepError::NotPositionMode)
            }
        }
    }

    /// Back to the state the law was built in: the task-space integral at zero, TAC's
    /// estimates at `initial`. The kinematic law keeps no state from one step to the next.
    pub fn reset(&mut self) {
        match self {
            MotionController::Kinematic { .. } => {}
            MotionController::TaskSpace(c) => c.reset(),
            MotionController::TaskAdaptive(c) => c.reset(),
        }
    }
}

/// The task-space laws' joint-equivalent gains, as `JointGains::validate` takes them, each
/// refused under its own key: `kp`, `kd` finite and `> 0`, `ki` finite and `>= 0`.
fn joint_gains_ok(kp: f64, kd: f64, ki: f64) -> Result<(), MotionLawError> {
    positive(kp).map_err(MotionLawError::Kp)?;
    positive(kd).map_err(MotionLawError::Kd)?;
    if !(ki.is_finite() && ki >= 0.0) {
        return Err(MotionLawError::Ki(ParamError::OutOfRange {
            value: ki,
            must_be: "a finite number >= 0",
        }));
    }
    Ok(())
}
