//! The simulated robot process's core: the LWR4+ as a position-actuated arm (the FRI
//! joint-position mode) or a torque-actuated one, its wrist F/T sensor, the contact
//! environment, and the pushes a client asks for; stepped once per servo command.

use dq::{PureDualQuat, UnitDualQuat, Vec3};
use model::kinematics::forward_kinematics;
use model::{ChainData, MotorInertia, SerialChain};
use sim::{
    Environment, FtSensor, FtSensorParams, Integrator, PositionArm, PositionArmParams, TorqueArm,
    TorqueArmParams,
};

/// A push a client asked for: a wrench at the end-effector (reference frame, `[f; m]`) for a
/// time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Push {
    /// The wrench.
    pub wrench: PureDualQuat,
    /// Until this simulated time (s).
    pub until: f64,
}

/// The arm, in the mode the servo commands.
#[derive(Clone, Debug)]
enum Arm {
    Position(PositionArm),
    Torque(Box<TorqueArm>),
}

/// Why the simulated robot could not be made or stepped, or a push was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimRobotError {
    /// The arm's model refused (the initial joints, a command of the wrong size or not
    /// finite, a step that went unstable).
    Arm(sim::SimStepError),
    /// The joints are of the wrong size for the chain.
    Joints(model::SizeError),
    /// A push with a wrench that is not finite or a duration that is not positive.
    PushInvalid,
    /// A push while [`MAX_PUSHES`] are active.
    TooManyPushes,
}

impl core::fmt::Display for SimRobotError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimRobotError::Arm(e) => write!(f, "{e}"),
            SimRobotError::Joints(e) => write!(f, "{e}"),
            SimRobotError::PushInvalid => {
                f.write_str("push refused: the wrench must be finite and the duration > 0")
            }
            SimRobotError::TooManyPushes => {
                write!(f, "push refused: {MAX_PUSHES} pushes are active already")
            }
        }
    }
}

impl std::error::Error for SimRobotError {}

/// One step's outputs.
#[derive(Clone, Copy, Debug)]
pub struct SimRobotSample<'a> {
    /// The measured joints.
    pub q: &'a [f64],
    /// The wrist sensor's raw reading (sensor frame, `[f; m]`).
    pub wrench: [f64; 6],
    /// The sensor's sample counter.
    pub sensor_sequence: u64,
    /// The external wrench acting now (reference frame), for observers and tests.
    pub external: PureDualQuat,
    /// The simulated time (s).
    pub t: f64,
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct SimRobot {
    chain: SerialChain,
    data: ChainData,
    arm: Arm,
    sensor: FtSensor,
    environment: Environment,
    pushes: Vec<Push>,
    t: f64,
    sequence: u64,
    q: Vec<f64>,
    zeros: Vec<f64>,
}

/// How many pushes may be active at once.
pub const MAX_PUSHES: usize = 8;

impl SimRobot {
    /// A robot at `q0`, position-actuated (with the servo `lag`, s) unless `torque`.
    pub fn new(
        chain: &SerialChain,
        q0: &[f64],
        torque: bool,
        lag: f64,
        sensor: FtSensorParams,
        environment: Environment,
    ) -> Result<SimRobot, SimRobotError> {
        let e = SimRobotError::Arm;
        let arm = if torque {
            Arm::Torque(Box::new(
                TorqueArm::new(
                    chain,
                    TorqueArmParams {
                        motor_inertia: MotorInertia::Include,
                        friction: vec![0.0; chain.dof()],
                        integrator: Integrator::SemiImplicitEuler,
                    },
                    q0,
                )
                .map_err(e)?,
            ))
        } else {
            Arm::Position(PositionArm::new(chain, PositionArmParams { lag }, q0).map_err(e)?)
        };
        Ok(SimRobot {
            chain: chain.clone(),
            data: ChainData::new(chain),
            arm,
            sensor: FtSensor::new(sensor),
            environment,
            pushes: Vec::with_capacity(MAX_PUSHES),
            t: 0.0,
            sequence: 0,
            q: q0.to_vec(),
            zeros: vec![0.0; q0.len()],
        })
    }

    /// Applies `wrench` (reference frame, at the end-effector) for `duration` s from now.
    /// Refused when not finite, when the duration is not positive, or when `MAX_PUSHES` are
    /// active.
    pub fn push(&mut self, wrench: PureDualQuat, duration: f64) -> Result<(), SimRobotError> {
        if !(wrench.is_finite() && duration.is_finite() && duration > 0.0) {
            return Err(SimRobotError::PushInvalid);
        }
        self.pushes.retain(|p| p.until > self.t);
        if self.pushes.len() >= MAX_PUSHES {
            return Err(SimRobotError::TooManyPushes);
        }
        self.pushes.push(Push {
            wrench,
            until: self.t + duration,
        });
        Ok(())
    }

    /// The external wrench at the end-effector now (environment plus pushes).
    fn external(&self, x: &UnitDualQuat) -> PureDualQuat {
        let mut w = self.environment.wrench(self.t, x, &Vec3::zeros());
        for p in self.pushes.iter().filter(|p| p.until > self.t) {
            w = PureDualQuat::new(w.primary + p.wrench.primary, w.dual + p.wrench.dual);
        }
        w
    }

    /// One step of `dt` under the servo's command: joint positions (position mode) or torques
    /// (torque mode). Returns the measurement and the sensor's reading at the new state.
    pub fn step(
        &mut self,
        q_cmd: &[f64],
        tau: &[f64],
        dt: f64,
    ) -> Result<SimRobotSample<'_>, SimRobotError> {
        let x = *forward_kinematics(&self.chain, &mut self.data, &self.q)
            .map_err(SimRobotError::Joints)?;
        let w = self.external(&x);
        match &mut self.arm {
            Arm::Position(a) => a.step(q_cmd, dt).map_err(SimRobotError::Arm)?,
            Arm::Torque(a) => a
                .step(&self.chain, tau, &w, dt)
                .map_err(SimRobotError::Arm)?,
        }
        self.sample_after(dt)
    }

    /// One step of `dt` with the drives off and the brakes on: the arm does not move (it is at
    /// rest where it is), the time goes on, and the sensor goes on sampling what pushes and the
    /// environment put on it.
    pub fn brake(&mut self, dt: f64) -> Result<SimRobotSample<'_>, SimRobotError> {
        match &mut self.arm {
            // commanded where it is: it stays, at rest
            Arm::Position(a) => a.step(&self.q, dt).map_err(SimRobotError::Arm)?,
            Arm::Torque(a) => {
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(SimRobotError::Arm(sim::SimStepError::BadInput));
                }
                a.set_state(&self.q, &self.zeros)
                    .map_err(SimRobotError::Arm)?;
            }
        }
        self.sample_after(dt)
    }

    /// The time `dt` on, the arm's joints taken, and the sensor's reading at the new state.
    fn sample_after(&mut self, dt: f64) -> Result<SimRobotSample<'_>, SimRobotError> {
        self.t += dt;
        self.q.copy_from_slice(match &self.arm {
            Arm::Position(a) => a.q(),
            Arm::Torque(a) => a.q(),
        });
        let x = *forward_kinematics(&self.chain, &mut self.data, &self.q)
            .map_err(SimRobotError::Joints)?;
        let external = self.external(&x);
        let wrench = self.sensor.read(&x, &external, &self.chain.gravity());
        self.sequence += 1;
        Ok(SimRobotSample {
            q: &self.q,
            wrench,
            sensor_sequence: self.sequence,
            external,
            t: self.t,
        })
    }

    /// The measured joints.
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// The joint velocities (rad/s).
    #[must_use]
    pub fn qd(&self) -> &[f64] {
        match &self.arm {
            Arm::Position(a) => a.qd(),
            Arm::Torque(a) => a.qd(),
        }
    }

    /// The simulated time (s).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.t
    }
}
