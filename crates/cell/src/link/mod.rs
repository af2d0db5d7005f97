//! The robot-link contract, its implementations, and the simulator's side of each.
//!
//! The servo talks to one [`RobotLink`]: it receives a measurement, answers it with a command or
//! with nothing, and the link says who sets the pace ([`Pace`]). Three links implement it, chosen
//! by the plan ([`crate::plan::RobotLinkPlan`]) and never branched on by the servo's loop:
//!
//! - [`fri::FriLink`]: KUKA FRI over UDP; the cabinet paces (one answer per measurement);
//! - [`shm::PeriodicLink`]: the simulator's shared-memory topics, the servo's own periodic loop
//!   pacing;
//! - [`shm::LockstepLink`]: the same topics in lockstep, the simulator's events pacing.
//!
//! The simulator serves the mirror side of each ([`mirror`]): an FRI cabinet, or the topics
//! periodic or in lockstep. The sensor side has its own contract already, the `FtSample` topic:
//! [`sensor`] holds the Net F/T driver's thread that publishes it and the simulator's outputs.
//! `crates/cell/tests/robot_link.rs` holds every link to the same behaviour.

pub mod fri;
pub mod mirror;
pub mod sensor;
pub mod shm;

use bus::{Cell, CycleStats, JointCommand, JointMeasurement, MAX_JOINTS};

use crate::plan::{Plan, RobotLinkPlan};
use crate::shell::SetupError;

pub use self::sensor::{SensorOpenError, open_netft_driver, run_netft_driver};

/// Who sets the pace of the servo's cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pace {
    /// The robot's controller: a measurement arrives every cycle and must be answered (FRI).
    Robot,
    /// The servo's own periodic loop, which reads the newest measurement.
    Servo,
    /// The simulator's events, one step per command (lockstep): every loop runs on the
    /// simulator's clock, and ages count in cycles.
    Simulator,
}

/// One measurement as a link received it.
#[derive(Clone, Copy, Debug)]
pub struct Measurement {
    /// The joints measured: `header.sequence` is the servo's cycle, `n` the chain's joints,
    /// every value finite (a link refuses anything else).
    pub joints: JointMeasurement,
    /// The position the robot commands itself now, when the link says (FRI: the last command the
    /// cabinet applied): in position mode the servo goes on from there, so that a dropped command
    /// is not made up for by a double step.
    pub commanded: Option<[f64; MAX_JOINTS]>,
    /// Whether a command answering this measurement is carried out (FRI: CMD, quality OK or
    /// better, drives on; the simulator: a measurement it marked valid). When not, the servo holds
    /// at rest at `commanded` (or the measured joints) and the link answers with nothing.
    pub may_command: bool,
}

impl Measurement {
    /// Where the servo holds while the robot does not take commands, `None` when it does.
    #[must_use]
    pub fn link_hold(&self) -> Option<[f64; MAX_JOINTS]> {
        (!self.may_command).then(|| self.commanded.unwrap_or(self.joints.q))
    }
}

/// What [`RobotLink::receive`] got.
// returned by value each cycle: a copy of 224 bytes, no allocation
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Received {
    /// A measurement to answer.
    Measurement(Measurement),
    /// Nothing this time (no measurement within the link's wait, or one the link answered
    /// itself, such as a repeated lockstep cycle).
    Nothing,
    /// A measurement that cannot be trusted (not finite, the wrong number of joints, a wrong
    /// type): refused, counted, and answered with nothing by the link itself (FRI: a datagram
    /// that does not decode has no sequence number to answer; the cabinet counts the cycle
    /// missed). It is not a measurement: [`RobotLink::has_measured`] does not count it.
    Refused,
}

/// Why a link could not be opened.
#[derive(Debug)]
pub enum LinkOpenError {
    /// The FRI socket could not be bound (the address is in use or not this host's).
    FriBind {
        /// The address.
        local: std::net::SocketAddr,
        /// The cabinet.
        cabinet: std::net::SocketAddr,
        /// Why.
        source: ::fri::OpenError,
    },
    /// The FRI client refused its configuration.
    FriConfig(::fri::ConfigError),
    /// The simulated cabinet refused its configuration, or could not bind.
    Cabinet {
        /// The cabinet's address.
        cabinet: std::net::SocketAddr,
        /// Why.
        reason: String,
    },
    /// The chain does not have the joints the link drives.
    Joints {
        /// The joints the link drives.
        expected: usize,
        /// The chain's.
        chain: usize,
    },
    /// The simulated robot refused its first step.
    Sim(crate::sim_robot::SimRobotError),
    /// The link's topics, events, loop or real-time settings.
    Setup(SetupError),
}

impl core::fmt::Display for LinkOpenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkOpenError::FriBind {
                local,
                cabinet,
                source,
            } => write!(
                f,
                "fri: binding {local} for the cabinet {cabinet}: {source}"
            ),
            LinkOpenError::FriConfig(e) => write!(f, "fri: {e:?}"),
            LinkOpenError::Cabinet { cabinet, reason } => {
                write!(f, "sim: the cabinet on {cabinet}: {reason}")
            }
            LinkOpenError::Joints { expected, chain } => write!(
                f,
                "the link drives a {expected}-joint arm; the chain has {chain} joints"
            ),
            LinkOpenError::Sim(e) => write!(f, "sim: {e}"),
            LinkOpenError::Setup(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LinkOpenError {}

impl From<SetupError> for LinkOpenError {
    fn from(e: SetupError) -> LinkOpenError {
        LinkOpenError::Setup(e)
    }
}

/// Why a link failed in a cycle (it goes on: the servo counts the cycle as missing).
#[derive(Debug)]
pub enum LinkError {
    /// The FRI socket failed.
    Fri(std::io::Error),
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Fri(e) => write!(f, "fri: {e}"),
        }
    }
}

impl std::error::Error for LinkError {}

/// How a link is doing, for the servo's status (`servo/status`, [`bus::ServoStatus`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkStatus {
    /// `ServoStatus::LINK_*`: commanding, monitor, not ready, silent.
    pub state: u32,
    /// FRI's quality (0 UNACCEPTABLE .. 3 PERFECT); 3 on shared memory.
    pub quality: u32,
    /// Drops from commanding to not commanding (FRI: CMD to MON).
    pub drops: u64,
    /// Command mode asked for again after a drop.
    pub rearms: u64,
    /// Measurements missing.
    pub missing: u64,
    /// Measurements late.
    pub late: u64,
    /// Measurements refused.
    pub refused: u64,
}

/// The servo's robot link: what the real robot and the simulator both are to the servo.
pub trait RobotLink {
    /// Who sets the pace.
    fn pace(&self) -> Pace;

    /// Waits, as the pace says, for the next measurement. A [`Received::Measurement`] must be
    /// answered with [`RobotLink::answer`] before the next receive.
    fn receive(&mut self) -> Result<Received, LinkError>;

    /// Answers the measurement received with `command` (joint positions or torques, as its
    /// `mode` says; every value finite), or with nothing: the robot then keeps the position it
    /// commands itself. A link that does not take commands now answers with nothing whatever it
    /// is given.
    fn answer(&mut self, command: Option<&JointCommand>) -> Result<(), LinkError>;

    /// Whether a measurement was ever received (before it, the servo is starting); a refused
    /// one does not count.
    fn has_measured(&self) -> bool;

    /// How the link is doing: its state, its quality and its counters.
    fn status(&self) -> LinkStatus;

    /// The cycle is over (after the state and the heartbeat went out).
    fn cycle_done(&mut self);

    /// The pace's statistics: lateness of the cycle's start, its compute time.
    fn cycle_stats(&self) -> CycleStats;

    /// The servo stops: the link logs its counters (and writes what it kept).
    fn finish(&mut self);
}

/// The robot link of `plan`, on `cell`.
pub fn open(plan: &Plan, cell: &Cell) -> Result<Box<dyn RobotLink>, LinkOpenError> {
    Ok(match &plan.robot {
        RobotLinkPlan::Fri(f) => Box::new(fri::FriLink::open(plan, f, cell)?),
        RobotLinkPlan::Shm => Box::new(shm::PeriodicLink::open(plan, cell)?),
        RobotLinkPlan::Lockstep => Box::new(shm::LockstepLink::open(plan, cell)?),
    })
}
