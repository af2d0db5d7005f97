//! The topics of a dqcell cell over iceoryx2 zero-copy shared memory (`docs/bus.md`).
//!
//! - [`messages`]: the `#[repr(C)]` message types, fixed size, no pointers, no padding; every
//!   one starts with a [`Header`] (sequence, `CLOCK_MONOTONIC` timestamp, validity);
//! - [`Topic`]: each message type's service `dqcell/<cell>/<topic>` and its settings (history,
//!   buffer, number of writers), and the layout hash in the service's attributes that makes a
//!   process refuse a peer built from another version of this crate;
//! - [`Cell`]: a process's node in a cell, with typed [`Publisher`]s and [`Subscriber`]s, an
//!   event pair ([`Notifier`], [`Listener`]) for wake-ups and lockstep, the list of alive nodes,
//!   and the removal of what dead processes left in shared memory;
//! - [`cause`]: what a [`CellStatus`]'s `cause` code means and its words ([`cause::cause_text`]),
//!   the vocabulary the supervisor writes and a client reads.
//!
//! # Example
//!
//! ```
//! use bus::{Cell, Process, RobotState};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let cell_name = format!("doc-{}", std::process::id());
//! let servo = Cell::open(&cell_name, Process::Servo)?;
//! let client = Cell::open(&cell_name, Process::Client)?;
//! let mut publisher = servo.publisher::<RobotState>()?;
//! let mut subscriber = client.subscriber::<RobotState>()?;
//!
//! let mut state = RobotState { n: 7, ..RobotState::default() };
//! state.q[1] = 0.5;
//! publisher.publish_stamped(&mut state, true)?;
//!
//! let received = subscriber.latest()?.ok_or("nothing received")?;
//! assert_eq!(received.q[1], 0.5);
//! assert!(received.header.is_valid() && received.all_finite());
//! # Ok(())
//! # }
//! ```

pub mod cause;
mod cell;
mod error;
pub mod messages;
mod topic;

pub use cell::{
    Cell, Listener, MAX_CELL_NAME_LEN, MAX_EVENT_NAME_LEN, MAX_EVENT_PORTS, NodeInfo, Notifier,
    Publisher, StaleCleanup, Subscriber, event_service_name, hash_attribute, node_name,
    service_name, validate_cell_name,
};
pub use error::{
    CellOpenError, EventError, NodeListError, PortError, PublishError, ReceiveError,
    StaleCleanupError,
};
pub use messages::{
    AdmittanceEnergy, AdmittanceGains, AdmittanceGainsInForce, CellStatus, CompliantReference,
    CycleStats, FtSample, Goal, Header, Heartbeat, InnerLoopConditioning, JointCommand,
    JointMeasurement, Layout, MAX_JOINTS, OperatorCommand, Process, RobotState, STATUS_TEXT_LEN,
    ServoStatus, SimFault, SimPush, SupervisorCommand, Wire, WrenchState,
};
pub use topic::{
    CLIENT_BUFFER, CLIENT_POLL_MS, EVENT_LAYOUT_HASH, LAYOUT_KEY, MAX_NODES, MAX_SUBSCRIBERS,
    NEVER_EXPORTED, PROTOCOL_VERSION, SERVICE_PREFIX, TOPICS, Topic, TopicInfo, TopicSettings,
    format_hash, layout_hash, parse_hash,
};

/// The iceoryx2 crate this one is built on, for what it does not wrap.
pub use iceoryx2;

/// `CLOCK_MONOTONIC` now, in nanoseconds: the clock of every [`Header::timestamp_ns`].
///
/// The same clock for every process of the host (unlike `std::time::Instant`, whose values
/// cannot be exchanged between processes), so a reader can compute a message's age from a
/// timestamp another process wrote. It does not jump with the wall clock and it stops during
/// suspend. Read through the vDSO (`rustix::time::clock_gettime`): about 20 ns, no system
/// call, no `unsafe`.
#[must_use]
pub fn monotonic_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    // both fields are non-negative for CLOCK_MONOTONIC; u64 nanoseconds last 584 years
    (t.tv_sec as u64)
        .wrapping_mul(1_000_000_000)
        .wrapping_add(t.tv_nsec as u64)
}
