//! The KUKA FRI 1.x UDP protocol of the LWR4+ (Fast Research Interface, datagram ids 0x2006 and
//! 0x1005), std only:
//!
//! - [`codec`]: the measurement and command datagrams, decoded and encoded field by field at
//!   their little-endian offsets, strict about length, id, size, finiteness and enumerations;
//! - [`client`]: the remote side the servo runs ([`RemoteClient`], [`RemoteSocket`]): answers
//!   every measurement, commands only in CMD with quality at least OK, never sends a
//!   non-finite or jumping joint position, counts what it drops;
//! - [`cabinet`]: the robot side the simulator runs ([`CabinetSim`], [`CabinetSocket`]): the
//!   controller cabinet's cycle, quality rating, MON/CMD switching and the arm behind it.
//!
//! The layout, the mapping to the cell's bus messages, the axis orders, the units and the state
//! machine are in `docs/fri.md`.

pub mod cabinet;
pub mod client;
pub mod codec;

pub use cabinet::{
    ArmFault, BAD_MAX_MISSES, CabinetArm, CabinetConfig, CabinetConfigError, CabinetSim,
    CabinetSocket, CabinetStats, CommandRejected, JointDrive, JointSample, OK_MAX_MISSES,
    QUALITY_WINDOW, Tick, TickError,
};
pub use client::{
    ConfigError, KRL_BOOL_DROPPED, KRL_BOOL_REQUEST_CMD, LWR4_MAX_JOINT_SPEED, OpenError, Polled,
    Received, Rejected, RemoteClient, RemoteConfig, RemoteSocket, RemoteStats, Reply, Target,
    TargetError,
};
pub use codec::{
    COMMAND_ID, COMMAND_SIZE, CommandDatagram, CommandFlags, ControlMode, DecodeError, EncodeError,
    FriState, Header, InterfaceState, JOINTS, KrlData, MEASUREMENT_ID, MEASUREMENT_SIZE,
    MeasurementDatagram, Quality, RobotCommand, RobotData, RobotState, Statistics,
};
