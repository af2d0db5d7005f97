//! The servo process's core: the measured joints filtered (5.3), the inner loop on the newest
//! valid compliant reference, and the command to the robot link; a smooth hold when there is
//! nothing valid to follow.
//!
//! Position mode (the LWR4+ under FRI joint-position command, the default): the second-order
//! kinematic controller (4.36)-(4.37) gives joint accelerations, integrated twice on the
//! commanded state ("Newton's first-order approximation" of 5.5) with the joint speeds limited
//! (0.2 rad/s in the thesis's experiments) by scaling the whole joint velocity. Torque mode: TPID (4.60), TAC (4.61) or TIDFL
//! (4.57) on the filtered measurement, and a joint-space PID with gravity (4.41) on the held
//! position while holding.
//!
//! Hold: the reference older than its horizon, marked invalid, not finite, or a supervisor
//! hold. In position mode the commanded velocity is scaled down to zero along its direction, at
//! the configured deceleration and within the hold time (no jump in position or velocity, the
//! path kept), and the position kept; in torque mode the position at the
//! start of the hold is kept by the joint PID. Leaving the hold needs a fresh valid reference;
//! the admittance restarts bumpless from the measured pose, so the reference then starts where
//! the arm is.
//!
//! The inner loop is one of `control::motion::MotionController`, built from `[servo.inner]`
//! ([`InnerLoop`], re-exported from `control::motion`).

use control::ParamError;
use control::admittance::PoseTrajectory;
use control::dynamic::{JointGains, JointReference, PidGravity};
use control::filter::JointFilter;
use control::motion::{MotionController, MotionLawError, MotionOutput};
use dq::UnitDualQuat;
use model::kinematics::forward_kinematics;
use model::{ChainData, SerialChain};

pub use control::motion::InnerLoop;

/// Why the servo's parameters were refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ServoConfigError {
    /// `hold_deceleration` is not a finite number > 0 (rad/s^2).
    HoldDeceleration {
        /// The value given.
        value: f64,
    },
    /// `hold_time_s` is not a finite number > 0 (s).
    HoldTime {
        /// The value given.
        value: f64,
    },
    /// The inner loop's parameters (`[servo.inner]`) were refused; the cause names the key.
    Inner(MotionLawError),
    /// The hold's joint PID refused its gains for this chain.
    Hold(ParamError),
    /// `filter_alpha` is out of its range.
    FilterAlpha(ParamError),
}

impl core::fmt::Display for ServoConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ServoConfigError::HoldDeceleration { value } => {
                write!(f, "hold_deceleration = {value}: must be > 0 (rad/s^2)")
            }
            ServoConfigError::HoldTime { value } => {
                write!(f, "hold_time_s = {value}: must be > 0 (s)")
            }
            ServoConfigError::Inner(e) => e.fmt(f),
            ServoConfigError::Hold(e) => write!(f, "hold: {e}"),
            ServoConfigError::FilterAlpha(e) => write!(f, "filter_alpha: {e}"),
        }
    }
}

impl std::error::Error for ServoConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ServoConfigError::HoldDeceleration { .. } | ServoConfigError::HoldTime { .. } => None,
            ServoConfigError::Inner(e) => Some(e),
            ServoConfigError::Hold(e) | ServoConfigError::FilterAlpha(e) => Some(e),
        }
    }
}

/// The mode the servo is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ServoMode {
    /// No measurement yet.
    Starting = 0,
    /// Following the compliant reference.
    Tracking = 1,
    /// Holding (decelerating, or at rest).
    Holding = 2,
}

/// Why the servo holds (the newest reason).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HoldCause {
    /// No reference received yet.
    NoReference,
    /// The reference is older than its validity horizon.
    StaleReference,
    /// The reference is marked invalid or is not finite.
    InvalidReference,
    /// The supervisor commands hold or stop.
    Supervisor,
    /// The inner loop refused the step (singular, non-finite).
    InnerLoop,
    /// The robot link does not take commands now (FRI in monitor mode, quality below OK,
    /// drives off): the servo follows what the robot commands itself.
    Link,
}

/// The inputs of one servo cycle.
#[derive(Clone, Copy, Debug)]
pub struct ServoInput<'a> {
    /// The measured joints (rad).
    pub q: &'a [f64],
    /// The newest reference and whether it is fresh and valid (the runtime checks age against
    /// the horizon and the validity flag).
    pub reference: Option<(PoseTrajectory, bool)>,
    /// The supervisor commands hold.
    pub hold: bool,
    /// `Some(q)`: the robot link does not take commands now, and `q` is the position the
    /// robot commands itself (FRI's `cmd_jnt_pos + offset` in monitor mode). The servo holds
    /// there at rest, so that commanding resumes from where the robot is, without a jump.
    pub link_hold: Option<&'a [f64]>,
    /// `Some(q)`: the position the robot commands now (FRI: the last command it applied).
    /// In position mode the servo goes on from there, not from its own last command: a
    /// command the robot dropped (late, lost) is then not made up for by a double step.
    pub commanded: Option<&'a [f64]>,
}

/// The command of one cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoCommand {
    /// Position mode: the commanded joints (rad).
    pub q: Vec<f64>,
    /// Position mode: the commanded joint velocities (rad/s).
    pub qd: Vec<f64>,
    /// Torque mode: the joint torques (N m).
    pub tau: Vec<f64>,
    /// Whether `tau` is the command (torque mode) or `q` (position mode).
    pub torque: bool,
}

/// The servo's core.
#[derive(Clone, Debug)]
pub struct ServoCore {
    chain: SerialChain,
    data: ChainData,
    inner: MotionController,
    hold_pid: PidGravity,
    filter: JointFilter,
    deceleration: f64,
    command: ServoCommand,
    hold_q: Vec<f64>,
    mode: ServoMode,
    cause: Option<HoldCause>,
    pose: UnitDualQuat,
    q_hat: Vec<f64>,
    qd_hat: Vec<f64>,
    zeros: Vec<f64>,
    hold_time: f64,
    hold_qd0: Vec<f64>,
    hold_scale: f64,
    hold_ramp: f64,
}

impl ServoCore {
    /// The inner loop (its adaptive estimates, for the conditioning the servo publishes).
    #[must_use]
    pub fn inner(&self) -> &MotionController {
        &self.inner
    }

    /// The core for `chain` with `inner`, the joint filter's `alpha` (5.3) and the hold's
    /// deceleration (rad/s^2) in position mode.
    pub fn new(
        chain: &SerialChain,
        inner: &InnerLoop,
        filter_alpha: f64,
        deceleration: f64,
    ) -> Result<ServoCore, ServoConfigError> {
        let n = chain.dof();
        if !(deceleration.is_finite() && deceleration > 0.0) {
            return Err(ServoConfigError::HoldDeceleration {
                value: deceleration,
            });
        }
        let built = MotionController::new(inner, chain).map_err(ServoConfigError::Inner)?;
        let hold_pid = PidGravity::new(JointGains::uniform(n, 100.0, 20.0, 0.0, 1.0), chain)
            .map_err(ServoConfigError::Hold)?;
        Ok(ServoCore {
            chain: chain.clone(),
            data: ChainData::new(chain),
            inner: built,
            hold_pid,
            filter: JointFilter::new(n, filter_alpha).map_err(ServoConfigError::FilterAlpha)?,
            deceleration,
            command: ServoCommand {
                q: vec![0.0; n],
                qd: vec![0.0; n],
                tau: vec![0.0; n],
                torque: inner.is_torque(),
            },
            hold_q: vec![0.0; n],
            mode: ServoMode::Starting,
            cause: Some(HoldCause::NoReference),
            pose: UnitDualQuat::IDENTITY,
            q_hat: vec![0.0; n],
            qd_hat: vec![0.0; n],
            zeros: vec![0.0; n],
            hold_time: f64::INFINITY,
            hold_qd0: vec![0.0; n],
            hold_scale: 0.0,
            hold_ramp: 1.0,
        })
    }

    /// In position mode a hold brings the arm to rest within `hold_time` s (and no faster
    /// than the deceleration asks): the commanded joint velocity keeps its direction and is
    /// scaled down linearly to zero, so the arm stops along the path it was on. Refused unless
    /// finite and positive.
    pub fn with_hold_time(mut self, hold_time: f64) -> Result<ServoCore, ServoConfigError> {
        if !(hold_time.is_finite() && hold_time > 0.0) {
            return Err(ServoConfigError::HoldTime { value: hold_time });
        }
        self.hold_time = hold_time;
        Ok(self)
    }

    /// The mode after the last cycle.
    #[must_use]
    pub fn mode(&self) -> ServoMode {
        self.mode
    }

    /// Why it holds (`None` while tracking).
    #[must_use]
    pub fn hold_cause(&self) -> Option<HoldCause> {
        self.cause
    }

    /// The end-effector pose at the measured joints of the last cycle.
    #[must_use]
    pub fn pose(&self) -> &UnitDualQuat {
        &self.pose
    }

    /// The filtered joints and velocities of the last cycle.
    #[must_use]
    pub fn filtered(&self) -> (&[f64], &[f64]) {
        (&self.q_hat, &self.qd_hat)
    }

    /// One cycle of `dt`: the command to send, or `None` when the measurement is unusable (wrong
    /// size or not finite: nothing is sent, the robot keeps its last command, and the supervisor
    /// sees the servo's state go invalid).
    pub fn step(&mut self, input: &ServoInput, dt: f64) -> Option<&ServoCommand> {
        let n = self.chain.dof();
        if input.q.len() != n
            || !input.q.iter().all(|v| v.is_finite())
            || !(dt.is_finite() && dt > 0.0)
        {
            return None;
        }
        if self.mode == ServoMode::Starting {
            // start on the measurement, at rest
            self.command.q.copy_from_slice(input.q);
            self.command.qd.iter_mut().for_each(|v| *v = 0.0);
            self.hold_q.copy_from_slice(input.q);
            self.filter.reset(input.q);
            self.mode = ServoMode::Holding;
        }
        if let Some(c) = input.commanded
            && !self.command.torque
            && c.len() == n
            && c.iter().all(|v| v.is_finite())
        {
            self.command.q.copy_from_slice(c);
        }
        let (q_hat, qd_hat) = self.filter.update(input.q, dt);
        self.q_hat.copy_from_slice(q_hat);
        self.qd_hat.copy_from_slice(qd_hat);
        if let Ok(x) = forward_kinematics(&self.chain, &mut self.data, input.q) {
            self.pose = *x;
        }
        if let Some(q) = input.link_hold
            && q.len() == n
            && q.iter().all(|v| v.is_finite())
        {
            // the robot is not listening: its own commanded position is the servo's, at rest
            self.command.q.copy_from_slice(q);
            self.command.qd.iter_mut().for_each(|v| *v = 0.0);
            self.hold_scale = 0.0;
            self.hold_q
                .copy_from_slice(if self.command.torque { &self.q_hat } else { q });
            if self.command.torque {
                self.command.q.copy_from_slice(&self.q_hat);
                self.command.tau.iter_mut().for_each(|t| *t = 0.0);
            }
            self.mode = ServoMode::Holding;
            self.cause = Some(HoldCause::Link);
            return Some(&self.command);
        }
        let usable = match (&input.reference, input.hold) {
            (_, true) => Err(HoldCause::Supervisor),
            (None, _) => Err(HoldCause::NoReference),
            (Some((r, fresh)), _) => {
                if !(r.x.is_finite() && r.dx.is_finite() && r.ddx.is_finite()) {
                    Err(HoldCause::InvalidReference)
                } else if !fresh {
                    Err(HoldCause::StaleReference)
                } else {
                    Ok(*r)
                }
            }
        };
        let tracked = match usable {
            Ok(reference) => self.track(&reference, dt),
            Err(cause) => Err(cause),
        };
        match tracked {
            Ok(()) => {
                self.mode = ServoMode::Tracking;
                self.cause = None;
            }
            Err(cause) => {
                if self.mode != ServoMode::Holding {
                    self.hold_q.copy_from_slice(if self.command.torque {
                        &self.q_hat
                    } else {
                        &self.command.q
                    });
                    // the ramp to rest: from the velocity now, along its direction
                    self.hold_qd0.copy_from_slice(&self.command.qd);
                    let v = self.hold_qd0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    self.hold_scale = 1.0;
                    self.hold_ramp = (v / self.deceleration).clamp(dt, self.hold_time.max(dt));
                }
                self.mode = ServoMode::Holding;
                self.cause = Some(cause);
                self.hold(dt);
            }
        }
        Some(&self.command)
    }

    fn track(&mut self, reference: &PoseTrajectory, dt: f64) -> Result<(), HoldCause> {
        if self.command.torque {
            // torque mode: the law on the filtered measurement
            match self
                .inner
                .step(&self.chain, &self.q_hat, &self.qd_hat, reference, dt)
                .map_err(|_| HoldCause::InnerLoop)?
            {
                MotionOutput::Torque(tau) => self.command.tau.copy_from_slice(tau),
                MotionOutput::Acceleration(_) => return Err(HoldCause::InnerLoop),
            }
            self.command.q.copy_from_slice(&self.q_hat);
        } else {
            // position mode: (4.36)-(4.37) on the commanded state, integrated with the speed
            // and acceleration clamps, which scale the whole joint velocity and acceleration
            // so that the arm slows down along its path instead of leaving it
            self.inner
                .step_position(
                    &self.chain,
                    &mut self.command.q,
                    &mut self.command.qd,
                    reference,
                    dt,
                )
                .map_err(|_| HoldCause::InnerLoop)?;
        }
        Ok(())
    }

    fn hold(&mut self, dt: f64) {
        if self.command.torque {
            let r = JointReference {
                q: &self.hold_q,
                qd: &self.zeros,
                qdd: &self.zeros,
            };
            match self
                .hold_pid
                .step(&self.chain, &self.q_hat, &self.qd_hat, &r, dt)
            {
                Ok(tau) => self.command.tau.copy_from_slice(tau),
                Err(_) => self.command.tau.iter_mut().for_each(|t| *t = 0.0),
            }
            self.command.q.copy_from_slice(&self.q_hat);
            return;
        }
        // position mode: the velocity scaled down to rest along its direction (the path is
        // kept), at the deceleration asked for and within the hold time; then the position
        // reached is kept
        self.hold_scale = (self.hold_scale - dt / self.hold_ramp).max(0.0);
        for ((qd, q), qd0) in self
            .command
            .qd
            .iter_mut()
            .zip(self.command.q.iter_mut())
            .zip(&self.hold_qd0)
        {
            *qd = self.hold_scale * qd0;
            *q += dt * *qd;
        }
    }
}
