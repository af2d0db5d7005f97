//! Which message goes on which service, with which settings, and the layout hash that keeps
//! incompatible peers apart.

use core::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;

use crate::messages::{
    AdmittanceEnergy, AdmittanceGains, AdmittanceGainsInForce, CellStatus, CompliantReference,
    FtSample, Goal, Header, Heartbeat, InnerLoopConditioning, JointCommand, JointMeasurement,
    Layout, OperatorCommand, RobotState, ServoStatus, SimFault, SimPush, SupervisorCommand, Wire,
    WrenchState,
};

/// Bumped by hand when the conventions of the bus change for every message at once (the
/// meaning of the header, the clock, the service names). Part of every layout hash.
pub const PROTOCOL_VERSION: u32 = 1;

/// The service attribute that carries a service's layout hash (16 lower-case hex digits).
pub const LAYOUT_KEY: &str = "dqcell.layout";

/// Every service name starts with this, then the cell name: `dqcell/<cell>/<topic>`.
pub const SERVICE_PREFIX: &str = "dqcell";

/// The iceoryx2 settings of a topic's service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSettings {
    /// Samples a late subscriber receives on connecting (0: none).
    pub history: usize,
    /// Samples a subscriber's queue holds per publisher; when it is full the oldest sample is
    /// overwritten (safe overflow), so a slow reader loses old samples and never blocks a writer.
    pub buffer: usize,
    /// Publishers the service admits.
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
}

/// Samples a client tool's subscriber ([`crate::Process::Client`], and the gateway's) holds per
/// publisher, on every topic whose own `buffer` is smaller: 64 ms of a 1 kHz topic, so a client
/// polling every [`CLIENT_POLL_MS`] ms loses nothing at low load and wakes a few hundred times a second,
/// not thousands (each wake of a client is work for the machine the servo shares). The cell's
/// own processes keep their topic's `buffer`.
pub const CLIENT_BUFFER: usize = 64;

/// How often a client tool is meant to poll (ms): a sixteenth of [`CLIENT_BUFFER`] at 1 kHz.
pub const CLIENT_POLL_MS: u64 = 4;

/// Subscribers every topic admits: the cell's own processes plus client tools attaching.
pub const MAX_SUBSCRIBERS: usize = 16;

/// Nodes (processes, or cells in a test) that may open one service at the same time.
pub const MAX_NODES: usize = 32;

/// A message type with its own service in every cell.
pub trait Topic:
    Layout + Wire + Debug + Copy + Default + PartialEq + ZeroCopySend + 'static
{
    /// The service name's last part: the service is `dqcell/<cell>/<NAME>`.
    const NAME: &'static str;
    /// The service's settings.
    const SETTINGS: TopicSettings;
    /// The layout hash in the service's [`LAYOUT_KEY`] attribute ([`layout_hash`]).
    const LAYOUT_HASH: u64 = layout_hash::<Self>();
    /// The message's header.
    fn header(&self) -> &Header;
    /// The message's header, to fill in.
    fn header_mut(&mut self) -> &mut Header;
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

const fn fnv_bytes(mut hash: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        hash ^= bytes[i] as u64;
        hash = hash.wrapping_mul(FNV_PRIME);
        i += 1;
    }
    hash
}

const fn fnv_u64(hash: u64, value: u64) -> u64 {
    fnv_bytes(hash, &value.to_le_bytes())
}

/// The layout hash of a message type: FNV-1a (64 bit) over [`PROTOCOL_VERSION`], the iceoryx2
/// type name, size, alignment, the type's own version, and every field's name, offset and size.
///
/// Renaming, reordering, resizing, adding or removing a field changes it without anyone
/// remembering to; a change of meaning with the same layout needs the version bumped by hand.
#[must_use]
pub const fn layout_hash<T: Layout>() -> u64 {
    let mut h = fnv_u64(FNV_OFFSET, PROTOCOL_VERSION as u64);
    h = fnv_bytes(h, T::TYPE_NAME.as_bytes());
    h = fnv_u64(h, core::mem::size_of::<T>() as u64);
    h = fnv_u64(h, core::mem::align_of::<T>() as u64);
    h = fnv_u64(h, T::VERSION as u64);
    h = fnv_bytes(h, T::FIELDS.as_bytes());
    let mut i = 0;
    while i < T::OFFSETS.len() {
        h = fnv_u64(h, T::OFFSETS[i] as u64);
        i += 1;
    }
    let mut i = 0;
    while i < T::SIZES.len() {
        h = fnv_u64(h, T::SIZES[i] as u64);
        i += 1;
    }
    h
}

/// The layout hash of the event services ([`crate::Cell::notifier`]).
pub const EVENT_LAYOUT_HASH: u64 = fnv_u64(
    fnv_bytes(
        fnv_u64(FNV_OFFSET, PROTOCOL_VERSION as u64),
        b"dqcell::event",
    ),
    1,
);

/// A layout hash as the attribute value: 16 lower-case hex digits.
#[must_use]
pub fn format_hash(hash: u64) -> String {
    format!("{hash:016x}")
}

/// The inverse of [`format_hash`].
#[must_use]
pub fn parse_hash(s: &str) -> Option<u64> {
    if s.len() == 16 {
        u64::from_str_radix(s, 16).ok()
    } else {
        None
    }
}

/// A topic's facts, for listings (`cellctl list`) and documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    /// [`Topic::NAME`].
    pub name: &'static str,
    /// The iceoryx2 type name.
    pub type_name: &'static str,
    /// Payload size in bytes.
    pub size: usize,
    /// [`Topic::LAYOUT_HASH`].
    pub layout_hash: u64,
    /// [`Topic::SETTINGS`].
    pub settings: TopicSettings,
}

impl TopicInfo {
    /// The facts of `T`.
    #[must_use]
    pub const fn of<T: Topic>() -> Self {
        Self {
            name: T::NAME,
            type_name: T::TYPE_NAME,
            size: core::mem::size_of::<T>(),
            layout_hash: T::LAYOUT_HASH,
            settings: T::SETTINGS,
        }
    }
}

/// Every topic of a cell.
pub const TOPICS: [TopicInfo; 18] = [
    TopicInfo::of::<JointCommand>(),
    TopicInfo::of::<JointMeasurement>(),
    TopicInfo::of::<FtSample>(),
    TopicInfo::of::<RobotState>(),
    TopicInfo::of::<WrenchState>(),
    TopicInfo::of::<CompliantReference>(),
    TopicInfo::of::<Goal>(),
    TopicInfo::of::<SupervisorCommand>(),
    TopicInfo::of::<CellStatus>(),
    TopicInfo::of::<Heartbeat>(),
    TopicInfo::of::<SimPush>(),
    TopicInfo::of::<OperatorCommand>(),
    TopicInfo::of::<AdmittanceEnergy>(),
    TopicInfo::of::<AdmittanceGains>(),
    TopicInfo::of::<SimFault>(),
    TopicInfo::of::<ServoStatus>(),
    TopicInfo::of::<AdmittanceGainsInForce>(),
    TopicInfo::of::<InnerLoopConditioning>(),
];

/// The topics that never leave the host: the robot link's raw traffic, the sensor's raw
/// samples and the supervisor's word to the servo. The Zenoh gateway neither exports them nor
/// accepts them (`remote::NEVER_EXPORTED` is this list), and the configuration refuses a rate
/// for them (`[gateway.rates]`).
pub const NEVER_EXPORTED: [&str; 4] = [
    JointMeasurement::NAME,
    JointCommand::NAME,
    FtSample::NAME,
    SupervisorCommand::NAME,
];

macro_rules! topic {
    ($ty:ty, $name:literal, history $history:literal, buffer $buffer:literal, publishers $pubs:literal) => {
        impl Topic for $ty {
            const NAME: &'static str = $name;
            const SETTINGS: TopicSettings = TopicSettings {
                history: $history,
                buffer: $buffer,
                max_publishers: $pubs,
                max_subscribers: MAX_SUBSCRIBERS,
            };
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    };
}

// One writer where the architecture has one (a second one is a misconfiguration, refused);
// several where clients or all processes write. History 1 where a late joiner needs the last
// value. Buffers: a few samples where the reader wants only the newest; more where a reader
// consumes every sample at a lower rate than the writer (F/T at up to 7 kHz read at 500 Hz,
// heartbeats from every process, goal trajectories).
topic!(JointCommand, "robot/command", history 0, buffer 4, publishers 1);
topic!(JointMeasurement, "robot/measurement", history 0, buffer 4, publishers 1);
topic!(FtSample, "ft/raw", history 0, buffer 32, publishers 1);
topic!(RobotState, "state", history 1, buffer 8, publishers 1);
topic!(WrenchState, "wrench", history 0, buffer 8, publishers 1);
topic!(CompliantReference, "reference", history 1, buffer 8, publishers 1);
topic!(Goal, "goal", history 1, buffer 32, publishers 4);
topic!(SupervisorCommand, "supervisor/command", history 1, buffer 8, publishers 1);
topic!(CellStatus, "status", history 1, buffer 8, publishers 1);
topic!(Heartbeat, "heartbeat", history 0, buffer 16, publishers 8);
topic!(SimPush, "sim/push", history 0, buffer 8, publishers 4);
topic!(OperatorCommand, "operator", history 0, buffer 8, publishers 4);
topic!(AdmittanceEnergy, "admittance/energy", history 0, buffer 16, publishers 1);
topic!(AdmittanceGains, "admittance/gains", history 1, buffer 4, publishers 4);
topic!(SimFault, "sim/fault", history 0, buffer 8, publishers 4);
topic!(ServoStatus, "servo/status", history 1, buffer 8, publishers 1);
topic!(AdmittanceGainsInForce, "admittance/gains_in_force", history 1, buffer 8, publishers 1);
topic!(InnerLoopConditioning, "servo/conditioning", history 1, buffer 8, publishers 1);
