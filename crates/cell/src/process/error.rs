//! Why a process could not start or had to end: [`ProcessError`], its variants named for what
//! the operator can do about them.

use bus::Process;

use crate::link::{LinkOpenError, SensorOpenError};
use crate::shell::SetupError;

/// Why a process of the cell could not start, or had to end.
#[derive(Debug)]
pub enum ProcessError {
    /// Its shell: the cell's shared memory, its loop, its real-time settings.
    Setup(SetupError),
    /// The robot link could not be opened (an address in use, a wrong interface).
    Link(LinkOpenError),
    /// The sensor link could not be opened.
    Sensor(SensorOpenError),
    /// A core refused its parameters: the plan validated them one by one, so the model and the
    /// laws cannot run together (the reason says which).
    Core {
        /// The process.
        process: Process,
        /// The core's own error.
        source: CoreError,
    },
    /// The simulated robot refused a step (it went unstable, or a command was not finite).
    Sim(crate::sim_robot::SimRobotError),
    /// The simulator's side of the robot link failed in a cycle.
    Mirror(crate::link::mirror::MirrorError),
    /// The gateway could not start: its interface, Zenoh, or its ports on the bus.
    Gateway(gateway::GatewayError),
}

/// A core's refusal of its parameters.
#[derive(Debug)]
pub enum CoreError {
    /// The servo's.
    Servo(crate::servo::ServoConfigError),
    /// The admittance's law.
    Admittance(crate::admittance::LawError),
    /// The admittance's start-up tare.
    Tare(wrench::TareError),
}

impl core::fmt::Display for CoreError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CoreError::Servo(e) => write!(f, "{e}"),
            CoreError::Admittance(e) => write!(f, "{e}"),
            CoreError::Tare(e) => write!(f, "{e}"),
        }
    }
}

impl core::fmt::Display for ProcessError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ProcessError::Setup(e) => write!(f, "{e}"),
            ProcessError::Link(e) => write!(f, "{e}"),
            ProcessError::Sensor(e) => write!(f, "{e}"),
            ProcessError::Core { process, source } => write!(f, "{}: {source}", process.name()),
            ProcessError::Sim(e) => write!(f, "sim: {e}"),
            ProcessError::Mirror(e) => write!(f, "{e}"),
            ProcessError::Gateway(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ProcessError {}

impl From<SetupError> for ProcessError {
    fn from(e: SetupError) -> ProcessError {
        ProcessError::Setup(e)
    }
}

impl From<LinkOpenError> for ProcessError {
    fn from(e: LinkOpenError) -> ProcessError {
        ProcessError::Link(e)
    }
}

impl From<SensorOpenError> for ProcessError {
    fn from(e: SensorOpenError) -> ProcessError {
        ProcessError::Sensor(e)
    }
}

impl From<crate::sim_robot::SimRobotError> for ProcessError {
    fn from(e: crate::sim_robot::SimRobotError) -> ProcessError {
        ProcessError::Sim(e)
    }
}
